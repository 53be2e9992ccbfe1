"""``flexmodal spillover``: the spillover study from the command line (docs/spillover.md)."""

from __future__ import annotations

from flexmodal.cli.common import add_params, params_from
from flexmodal.io import check_out_dir
from flexmodal.spillover.report import run_study

__all__ = ["add_arguments", "run"]


def add_arguments(ap):
    ap.add_argument("--design", default=None, help="comma-separated design models (default amm:1..4,galerkin:1..4)")
    ap.add_argument("--truth", default=None, help="truth model: a spec, or pde for the PDE itself (default fem:40)")
    ap.add_argument("--out", default="results/spillover", help="output folder (default results/spillover)")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes for the sweeps")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (needs flexmodal[dask])")
    ap.add_argument("--sensor-noise", type=float, default=1e-4, help="Kalman sensor-noise intensity (default 1e-4)")
    ap.add_argument("--quick", action="store_true", help="small models and sets (under a minute)")
    add_params(ap)
    return ap


def run(args) -> int:
    check_out_dir(args.out)
    designs = [s.strip() for s in args.design.split(",")] if args.design else None
    s = run_study(args.out, designs=designs, truth=args.truth, quick=args.quick, workers=args.workers,
                  scheduler=args.scheduler, sensor_noise=args.sensor_noise, p=params_from(args))
    print(f"wrote {s['out']}: spillover.json, boundary_laws.csv/json, decay.csv/json, {', '.join(s['figures'])}")
    for d, a, b in s["spillover_cases"]:
        print(f"  spillover: design on {d} stable (max Re {a:.3g}), unstable on {s['truth']} (max Re {b:.3g})")
    for m, c in s["unstable_laws"]:
        print(f"  unstable boundary law: {c} on {m}")
    return 0
