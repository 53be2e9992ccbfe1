"""Spillover study (docs/spillover.md): observer-based designs on reduced models closed on a full
model, the boundary laws on every model, and the closed-loop decay rate against discretization.

A thin wrapper over :func:`flexmodal.spillover.run_study`; the command line equivalent is
``flexmodal spillover [--quick] [--out DIR] [--workers N]``. Writes ``spillover.json``,
``boundary_laws.csv/json``, ``decay.csv/json`` and the figures into ``out``, and returns the
summary: ``spillover_cases`` (design, max Re on the design model, max Re on the truth model) and
``unstable_laws`` ((model, law) pairs), among others.

    python studies/spillover.py --out docs/figures/spillover --workers 2     # the docs figures
    python studies/spillover.py --quick                                      # tests/test_studies.py
"""

from __future__ import annotations

import argparse

from flexmodal.spillover import run_study


def main(quick: bool = False, out: str = "results/spillover", workers=None, truth=None, designs=None) -> dict:
    """Run the study into ``out``; return its summary (see module docstring)."""
    s = run_study(out, designs=designs, truth=truth, quick=quick, workers=workers, progress=None)
    s["spillover_cases"] = [list(c) for c in s["spillover_cases"]]
    s["unstable_laws"] = [list(c) for c in s["unstable_laws"]]
    return s


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/spillover")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--truth", default=None, help="truth model spec (default fem:40, quick fem:20)")
    res = main(**vars(ap.parse_args()))
    print(f"truth model {res['truth']}, certified decay rate {res['certified_decay_rate']:.4g} 1/s")
    for d, a, b in res["spillover_cases"]:
        print(f"  spillover: design on {d}: max Re {a:.3g} on its model, {b:.3g} on {res['truth']}")
    for m, c in res["unstable_laws"]:
        print(f"  unstable boundary law: {c} on {m}")
    print("wrote", res["out"] + ":", ", ".join(res["figures"]))
