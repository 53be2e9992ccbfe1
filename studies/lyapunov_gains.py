"""Lyapunov certificate of the boundary PD law for Table 1: printed against corrected conditions.

Writes ``lyapunov_region.png`` (certified decay rate over (kp, kd), corrected and printed sets) and,
unless ``write_json=False``, ``lyapunov_table1.json`` (the Table 1 reports) into ``out``. The docs
figure is made with::

    python studies/lyapunov_gains.py --out docs/figures --no-json

See docs/lyapunov.md.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from matplotlib.figure import Figure
from scipy.optimize import brentq

from flexmodal import PAPER
from flexmodal.io import atomic_savefig, write_text
from flexmodal.lyapunov import best_decay, conditions, feasible_alpha, region_plot

GAINS = dict(kp=60.0, kd=30.0, k=20.0)


def critical_length(EI: float = PAPER.EI) -> float:
    """Arm length [m] below which the printed eps1/alpha = 3/2 - 2L^2 - 2L^3/EI is positive."""
    return brentq(lambda L: 1.5 - 2 * L**2 - 2 * L**3 / EI, 1e-6, 10.0, xtol=1e-14)


def main(quick: bool = False, out="results/lyapunov", write_json: bool = True) -> dict:
    """Compute the Table 1 certificates, draw the (kp, kd) region and return the key numbers."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    reports = {"paper@0.25": conditions(PAPER, **GAINS, alpha=0.25, variant="paper")}
    reports.update(
        {f"corrected@{a:g}": conditions(PAPER, **GAINS, alpha=a, variant="corrected") for a in (0.25, 0.5, 0.9)}
    )
    best = {
        "paper": best_decay(PAPER, **GAINS, variant="paper"),
        "corrected_alpha": best_decay(PAPER, **GAINS),
        "corrected_alpha_deltas": best_decay(PAPER, **GAINS, free=("alpha", "delta1", "delta2")),
        "corrected_sup": best_decay(PAPER, **GAINS, free=("alpha", "delta1", "delta2"), alpha1_margin=1e-9),
        "paper_L0.6": best_decay(PAPER.with_(L=0.6), **GAINS, variant="paper"),
    }
    fa = {
        "paper": feasible_alpha(PAPER, **GAINS, variant="paper"),
        "corrected": feasible_alpha(PAPER, **GAINS, variant="corrected"),
        "paper_L0.6": feasible_alpha(PAPER.with_(L=0.6), **GAINS, variant="paper"),
    }

    n = 25 if quick else 120
    fig = Figure(figsize=(12.0, 4.8), layout="constrained")
    for ax, variant in zip(fig.subplots(1, 2), ("corrected", "paper"), strict=True):
        region_plot(PAPER, (1.0, 120.0), (1.0, 60.0), GAINS["k"], variant, n=n, ax=ax)
    figure = out / "lyapunov_region.png"
    atomic_savefig(fig, figure, dpi=110 if quick else 150)

    numbers = {
        "paper_eps1_at_0.25": reports["paper@0.25"].eps1,
        "paper_lambda_at_0.25": reports["paper@0.25"].decay_rate,
        "paper_binding": fa["paper"].binding,
        "corrected_lambda": {a: reports[f"corrected@{a:g}"].decay_rate for a in (0.25, 0.5, 0.9)},
        "corrected_alpha_interval": fa["corrected"].intervals,
        "best_corrected_alpha": (best["corrected_alpha"].decay_rate, best["corrected_alpha"].alpha),
        "best_corrected_alpha_deltas": {
            k: getattr(best["corrected_alpha_deltas"], k) for k in ("decay_rate", "alpha", "delta1", "delta2")
        },
        "sup_corrected": best["corrected_sup"].decay_rate,
        "paper_L0.6_interval": fa["paper_L0.6"].intervals,
        "paper_L0.6_best": best["paper_L0.6"].decay_rate,
        "critical_length_printed": critical_length(),
        "critical_length_without_E2": math.sqrt(0.75),
        "figure": str(figure),
    }
    if write_json:
        blob = {
            "reports": {k: r.to_dict() for k, r in reports.items()},
            "best_decay": {k: b.to_dict() for k, b in best.items()},
            "feasible_alpha": {k: f.to_dict() for k, f in fa.items()},
            "numbers": {k: v for k, v in numbers.items() if k != "figure"},
        }
        write_text(out / "lyapunov_table1.json", json.dumps(blob, indent=2, default=str))
    return numbers


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/lyapunov")
    ap.add_argument("--no-json", dest="write_json", action="store_false")
    for key, value in main(**vars(ap.parse_args())).items():
        print(f"{key}: {value}")
