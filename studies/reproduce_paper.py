"""The paper reproduction (docs/reproduction.md): Figures 3-7 and Table 2 of Pei et al. (2021) on
the full model and on reduced models.

A thin wrapper over :func:`flexmodal.reproduce.run`; the command line equivalent is
``flexmodal reproduce [--out DIR] [--grid paper|coarse] [--disturbance ...] [--t-final T]
[--quick] [--workers 2] [--reference R]``, except that the study's reference defaults to the
library's ``"step"`` (the command's is ``quintic:6.6``). Writes ``table2.md/json``,
``report.md``, ``fig3..7_<law>.png`` and ``runs/*.npz`` into ``out`` and returns, per
controller, the full model's metrics (response time, max deformation rate, mean M, mean tau,
...), the "at least 30 % faster" check and the runs that failed.

    python studies/reproduce_paper.py --out results/repro                  # paper grid fd:100/node, 20 s
    python studies/reproduce_paper.py --quick --t-final 1 --out /tmp/r     # a smoke run (tests)
"""

from __future__ import annotations

import argparse
import json

from flexmodal import reproduce


def main(
    quick: bool = False,
    out: str = "results",
    t_final: float | None = None,
    disturbance: str = "constant",
    grid: str | None = None,
    workers: int = 2,
    progress: bool = False,
    reference: str = "step",
) -> dict:
    """Run the reproduction into ``out``; return the key numbers (see module docstring).

    ``grid`` None is the paper's grid (the coarse one with ``quick``); ``t_final`` None is 20 s
    (with ``quick``, the reference's end plus 6 s): :func:`flexmodal.reproduce.scenario`.
    """
    r = reproduce.run(
        out=out,
        grid=grid,
        disturbance=disturbance,
        t_final=t_final,
        quick=quick,
        workers=workers,
        progress=progress,
        reference=reference,
    )
    scn = r["scenario"]
    full = scn.full.spec
    metrics = {s["controller"]: s["metrics"] for s in r["summaries"] if s["spec"] == full and "metrics" in s}
    return {
        "out": out,
        "full_model": full,
        "t_final": scn.t_final,
        "reference": scn.reference,
        "disturbance": scn.disturbance,
        "metrics": metrics,
        "faster_claim": [f for f in r["faster"] if f["model"] == scn.full.name],
        "failed": [
            {k: s[k] for k in ("controller", "model", "method", "error")} for s in r["summaries"] if "error" in s
        ],
        "elapsed": r["elapsed"],
    }


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results")
    ap.add_argument("--t-final", dest="t_final", type=float, default=None)
    ap.add_argument("--disturbance", default="constant", choices=("constant", "sinusoidal", "none"))
    ap.add_argument("--grid", default=None, choices=("paper", "coarse"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reference", default="step", help="step, quintic:T or filtered:T (default step)")
    res = main(progress=True, **vars(ap.parse_args()))
    print(json.dumps({k: res[k] for k in ("full_model", "metrics", "faster_claim", "failed")}, indent=1, default=str))
