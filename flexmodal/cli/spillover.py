"""``flexmodal spillover``: the spillover study from the command line (docs/spillover.md)."""

from __future__ import annotations

from flexmodal.cli.common import add_params, exclusive, one_spec, params_from, spec_list
from flexmodal.io import check_out_dir
from flexmodal.spillover.report import run_study

__all__ = ["add_arguments", "run"]


def add_arguments(ap):
    ap.add_argument(
        "--design",
        default=None,
        help="comma-separated design models (default amm:1..4,galerkin:1..4; with --quick amm:1,amm:2,galerkin:2)",
    )
    ap.add_argument(
        "--truth",
        default=None,
        help="truth model: one spec, or pde for the PDE itself (default fem:40; fem:20 with --quick)",
    )
    ap.add_argument("--out", default="results/spillover", help="output folder (default results/spillover)")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes for the sweeps")
    ap.add_argument(
        "--scheduler", default=None, help="Dask scheduler address for the sweeps, not with --workers (flexmodal[dask])"
    )
    ap.add_argument("--sensor-noise", type=float, default=1e-4, help="Kalman sensor-noise intensity (default 1e-4)")
    ap.add_argument("--quick", action="store_true", help="small models and sets (under a minute)")
    add_params(ap)
    return ap


def run(args) -> int:
    """Run the study; 0 when it was written, 2 for bad input (refused before anything is built)."""
    check_out_dir(args.out)
    designs = None if args.design is None else spec_list("--design", args.design)
    truth = None if args.truth is None else one_spec("--truth", args.truth)
    exclusive(args, "--workers", "--scheduler")
    if args.scheduler is not None and not args.scheduler.strip():
        raise ValueError("--scheduler is empty: give a Dask scheduler address such as tcp://host:8786")
    s = run_study(
        args.out,
        designs=designs,
        truth=truth,
        quick=args.quick,
        workers=args.workers,
        scheduler=args.scheduler,
        sensor_noise=args.sensor_noise,
        p=params_from(args),
    )
    print(f"wrote {s['out']}: spillover.json, boundary_laws.csv/json, decay.csv/json, {', '.join(s['figures'])}")
    for d, a, b in s["spillover_cases"]:
        print(f"  spillover: design on {d} stable (max Re {a:.3g}), unstable on {s['truth']} (max Re {b:.3g})")
    for m, c in s["unstable_laws"]:
        print(f"  unstable boundary law: {c} on {m}")
    return 0
