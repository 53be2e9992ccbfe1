"""Robustness of the reproduction's three laws to the plant: response time and peak tip deflection
over perturbed plants (docs/simulation.md §6).

Each plant draws EI, rho, Im and m independently and uniformly within +-20 % of Table 1
(``flexmodal.PAPER``, seeded); every law (the proposed BoundaryPDRBF, RBFNN, AdaptiveBoundary,
Table 1 / default gains) runs the paper scenario on every plant (theta_d = 0.5 rad, disturbance
"constant", 20 s) through :func:`flexmodal.sweep.simulate_many`, reported on a 2 ms grid. Writes
``robustness.json`` (per law: quantiles, the plants that never settle, wall time) and
``robustness.png`` (the two distributions).

    python studies/robustness.py --out results/robustness --workers 2            # 1000 plants
    python studies/robustness.py --quick --out /tmp/rob                           # tests
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from matplotlib.figure import Figure

from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPDRBF
from flexmodal.io import atomic_savefig, write_json
from flexmodal.params import PAPER
from flexmodal.sweep import simulate_many

LAWS = {"BoundaryPDRBF": BoundaryPDRBF(), "RBFNN": RBFNN(), "AdaptiveBoundary": AdaptiveBoundary()}
PERTURBED = ("EI", "rho", "Im", "m")


def plants(n, spread=0.2, seed=11) -> list:
    """N plants with EI, rho, Im, m uniform in [1 - spread, 1 + spread] x Table 1."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(1 - spread, 1 + spread, size=(n, len(PERTURBED)))
    return [{k: float(getattr(PAPER, k) * fi) for k, fi in zip(PERTURBED, row, strict=True)} for row in f]


def _summary(runs, wall):
    ok = [r for r in runs if "error" not in r]
    rt = np.array([r["response_time"] for r in ok])
    pk = np.array([r["peak_tip_deflection"] for r in ok])
    fin = rt[np.isfinite(rt)]
    q = lambda a: {p: float(np.percentile(a, p)) for p in (0, 5, 50, 95, 100)} if len(a) else {}
    return {
        "runs": len(runs),
        "failed": [r["error"] for r in runs if "error" in r],
        "never_settled": int(np.sum(~np.isfinite(rt))),
        "response_time": q(fin),
        "peak_tip_deflection": q(pk),
        "methods": sorted({r["method"] for r in ok}),
        "wall_time": wall,
        "mean_run_time": float(np.mean([r["wall_time"] for r in runs])),
    }


def figure(results, path, model="fd:100/node", t_final=20.0):
    """Per law (columns): the response-time and the peak-deflection histograms (rows)."""
    names = list(results)
    fig = Figure(figsize=(4 * len(names), 6.5), constrained_layout=True)
    axes = fig.subplots(2, len(names), squeeze=False)
    for j, name in enumerate(names):
        ok = [r for r in results[name]["runs"] if "error" not in r]
        rt = np.array([r["response_time"] for r in ok])
        pk = 1e3 * np.array([r["peak_tip_deflection"] for r in ok])
        fin = rt[np.isfinite(rt)]
        n_fail = len(results[name]["runs"]) - len(ok)
        if len(fin):
            axes[0, j].hist(fin, bins=40, color=f"C{j}")
        axes[0, j].set_title(
            f"{name}\n{len(ok)} plants, {len(rt) - len(fin)} never settle, {n_fail} failed", fontsize=9
        )
        axes[0, j].set_xlabel("response time (2 % band) [s]")
        axes[1, j].hist(pk, bins=40, color=f"C{j}")
        axes[1, j].set_xlabel("peak tip deflection |y(L)| [mm]")
        for ax in axes[:, j]:
            ax.set_ylabel("plants")
            ax.grid(True, alpha=0.3)
    fig.suptitle(
        f"{model}: EI, ρ, I_m, m uniform within ±20 % of Table 1; θ_d = 0.5 rad, constant disturbance, {t_final:g} s"
    )
    return atomic_savefig(fig, path)


def main(
    quick=False,
    out="results/robustness",
    n=1000,
    model="fd:100/node",
    workers=2,
    laws=None,
    t_final=20.0,
    progress=False,
    n_law=None,
) -> dict:
    """Run the study into ``out``; return per law its summary and the figure path. ``n_law``
    ({law: n}) runs a law on the first n plants only (AdaptiveBoundary's implicit steps make its
    runs about 5x slower than the others').
    """
    if quick:
        n, model, t_final = 6, "fd:10/node", 4.0
    os.makedirs(out, exist_ok=True)
    pl = plants(n)
    results = {}
    for name in laws or LAWS:
        t0 = time.perf_counter()
        n_this = min(n, (n_law or {}).get(name, n))
        runs = simulate_many(model, LAWS[name], pl[:n_this], workers=workers, t_final=t_final)
        wall = time.perf_counter() - t0
        results[name] = {"runs": runs, "summary": _summary(runs, wall)}
        if progress:
            s = results[name]["summary"]
            print(
                f"{name:17s} {n_this} plants on {model}: {wall:6.1f} s wall ({workers} workers), "
                f"methods {s['methods']}, "
                f"never settled {s['never_settled']}, response time median "
                f"{s['response_time'].get(50, math.nan):.3g} s, peak deflection median "
                f"{1e3 * s['peak_tip_deflection'].get(50, math.nan):.3g} mm",
                flush=True,
            )
    fig = figure(results, os.path.join(out, "robustness.png"), model, t_final)
    summary = {k: v["summary"] for k, v in results.items()}
    per_run = {
        k: [{m: r.get(m) for m in ("response_time", "peak_tip_deflection", "final_error", "error")} for r in v["runs"]]
        for k, v in results.items()
    }
    write_json(
        os.path.join(out, "robustness.json"),
        {
            "model": model,
            "n": n,
            "t_final": t_final,
            "perturbed": PERTURBED,
            "spread": 0.2,
            "laws": summary,
            "plants": pl,
            "runs": per_run,
        },
    )
    return {"model": model, "n": n, "laws": summary, "figure": fig}


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/robustness")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--model", default="fd:100/node")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--laws", default=",".join(LAWS), help="comma-separated subset of " + ", ".join(LAWS))
    ap.add_argument("--n-law", default="", help="per-law plant counts, e.g. AdaptiveBoundary=100")
    a = ap.parse_args()
    n_law = {k: int(v) for k, v in (kv.split("=") for kv in a.n_law.split(",") if kv)}
    main(
        quick=a.quick,
        out=a.out,
        n=a.n,
        model=a.model,
        workers=a.workers,
        laws=a.laws.split(","),
        progress=True,
        n_law=n_law,
    )
