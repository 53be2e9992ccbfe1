"""Eigenstructure of the full models and their ODE reductions (docs/reductions.md).

Writes, into ``out``: ``convergence.png`` / ``.md`` / ``.json`` (first three frequencies against
model size for every basis), ``eigenvalues.png``, ``bode_tau_theta.png``, ``bode_tau_lL.png``,
``bode_tau_lxxx_L.png``, ``frequencies.md`` / ``.json`` and ``summary.json`` (zeros, balanced
truncation error against its bound). Returns the key numbers.

    python studies/eigen_plots.py --out docs/figures/reductions      # the figures in the docs
    python studies/eigen_plots.py --quick                            # a smoke run (tests/test_analysis_modal.py):
                                                                     # smaller models, one Bode plot
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from flexmodal import PAPER, exact_frequencies, fd_model, fem_model
from flexmodal.analysis import (
    bode_compare,
    convergence_plot,
    convergence_study,
    eigen_plot,
    exact_tip_zeros,
    frequency_table,
    poles_zeros,
)
from flexmodal.io import atomic_savefig, write_text
from flexmodal.reductions.assumed import assumed_modes
from flexmodal.reductions.balancing import BalancedTruncation
from flexmodal.reductions.modal import galerkin


def _sizes(quick: bool) -> dict:
    if quick:
        return {"modal": [1, 2, 4], "fem": [1, 2, 4], "fd": [10, 20], "pinned": [1, 2, 4]}
    return {
        "modal": [1, 2, 3, 4, 6, 8, 12],
        "fem": [1, 2, 4, 8, 16, 32],
        "fd": [10, 20, 40, 80, 160],
        "pinned": [1, 2, 4, 8, 16, 32],
    }


def convergence(p, quick: bool):
    """Convergence of the first three frequencies for every basis and both full models."""
    s = _sizes(quick)
    families = {f"amm:{{n}}/{b}": s["modal"] for b in ("clamped-free", "clamped-mass", "polynomial")}
    families["galerkin:{n}"] = s["modal"][:4]
    families["galerkin:{n}/pinned-free"] = [galerkin(p, n, "pinned-free") for n in s["pinned"]]
    families["fem:{n}"] = s["fem"]
    families["fd:{n}"] = s["fd"]
    return convergence_study(p, families, n=3)


def showcase_models(p, quick: bool) -> tuple[dict, BalancedTruncation]:
    """Full models and one of each reduction, for the eigenvalue and Bode figures."""
    fem = fem_model(p, 10 if quick else 40)
    bt = BalancedTruncation(fem, zeta=0.005)
    models = [
        fd_model(p, 20 if quick else 100, tip_shear="node"),
        fem,
        assumed_modes(p, 4),
        assumed_modes(p, 4, "polynomial"),
        galerkin(p, 4 if quick else 6),
        bt.reduce(8 if quick else 12),
    ]
    return {m.name: m for m in models}, bt


def zeros_summary(models: dict, p, cutoff: float = 2500.0) -> dict:
    """Zeros below ``cutoff`` [1/s]: tau -> theta against the clamped-hub frequencies, tau -> lL
    against the exact real pairs of :func:`~flexmodal.analysis.exact_tip_zeros`.
    """
    out = {
        "clamped_hub_exact": exact_frequencies(p, 3, hub="clamped").tolist(),
        "tip_zeros_exact": exact_tip_zeros(p, 3).tolist(),
        "models": {},
    }
    for nm, m in models.items():
        _, zt = poles_zeros(m, "tau", "theta")
        _, zl = poles_zeros(m, "tau", "lL")
        zt = zt[np.abs(zt) < cutoff]
        rhp = zl[(zl.real > 1e-6) & (np.abs(zl) < cutoff)]
        rhp = rhp[np.argsort(np.abs(rhp))][:3]
        out["models"][nm] = {
            "tau_theta_zeros_imag": np.sort(zt.imag[zt.imag > 1e-6])[:3].tolist(),
            "tau_theta_max_rel_real": float(np.max(np.abs(zt.real) / np.abs(zt))),
            "tau_lL_rhp_zeros": [[float(z.real), float(z.imag)] for z in rhp],
        }
    return out


def _save(fig, path: Path) -> str:
    atomic_savefig(fig, path, dpi=120)
    return str(path)


def main(quick: bool = False, out: str = "results/eig") -> dict:
    """Run the study; return the key numbers (see module docstring)."""
    p = PAPER
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    files = []
    study = convergence(p, quick)
    write_text(outdir / "convergence.md", study.to_markdown() + "\n")
    write_text(outdir / "convergence.json", json.dumps(study.to_dict(), indent=2))
    files += [_save(convergence_plot(study), outdir / "convergence.png")]

    models, bt = showcase_models(p, quick)
    table = frequency_table(models, 6)
    write_text(outdir / "frequencies.md", table.to_markdown() + "\n")
    write_text(outdir / "frequencies.json", table.to_json())
    files.append(_save(eigen_plot(models, n_error=6, max_freq=2.0 * table.exact[-1]), outdir / "eigenvalues.png"))
    channels = (("tau", "lL"),) if quick else (("tau", "theta"), ("tau", "lL"), ("tau", "lxxx_L"))
    for u, y in channels:
        files.append(_save(bode_compare(models, u, y), outdir / f"bode_{u}_{y}.png"))

    r = 8 if quick else 12
    balanced = {
        "source": bt.source.name,
        "n_states": r,
        "zeta": bt.zeta,
        "error": bt.sampled_error(r),
        "bound": bt.error_bound(r),
        "sigma_next": float(bt.hsv[r]),
        "hsv": bt.hsv[:12].tolist(),
    }
    summary = {"balanced": balanced, "zeros": zeros_summary(models, p)}
    write_text(outdir / "summary.json", json.dumps(summary, indent=2))
    result = {nm: {"omega": table.omega[nm].tolist(), "rel_error": table.rel_error[nm].tolist()} for nm in models}
    result.update(summary)
    result["convergence"] = study.to_dict()
    result["files"] = files
    return result


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/eig")
    a = ap.parse_args()
    res = main(quick=a.quick, out=a.out)
    print(json.dumps({k: res[k] for k in ("balanced", "zeros")}, indent=2))
    print("wrote", ", ".join(res["files"]))
