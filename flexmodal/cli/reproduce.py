"""``flexmodal reproduce``: the paper reproduction (docs/reproduction.md)."""

from __future__ import annotations

from flexmodal.cli.common import add_params, params_from
from flexmodal.io import check_out_dir
from flexmodal.reproduce import run as reproduce
from flexmodal.reproduce.audit_report import run_audit

__all__ = ["add_arguments", "run", "DEFAULT_REFERENCE"]

#: The reading of the paper's reference that ``flexmodal reproduce`` runs by default: the rest-to-rest
#: quintic of the best Table 2 audit reading (docs/reproduction.md §5); ``--reference step`` is the
#: step reading of before.
DEFAULT_REFERENCE = "quintic:6.6"


def add_arguments(rp) -> None:
    """Add the ``reproduce`` options to ``rp``."""
    rp.add_argument("--out", default="results", help="output folder (default results)")
    rp.add_argument("--grid", choices=("paper", "coarse"), default="paper",
                    help="full model: paper = FD dx = 0.01 (100 segments), coarse = 20 segments")
    rp.add_argument("--disturbance", choices=("constant", "sinusoidal", "none"), default="constant")
    rp.add_argument("--t-final", type=float, default=None, help="simulated time [s] (default 20; 4 with --quick)")
    rp.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    rp.add_argument("--quick", action="store_true", help="coarse grid and 4 s runs; still writes every file")
    rp.add_argument("--reference", default=DEFAULT_REFERENCE,
                    help=f"hub reference to 0.5 rad: step, quintic:T or filtered:T, T in s (default {DEFAULT_REFERENCE}; "
                         "docs/reproduction.md §5)")
    rp.add_argument("--audit", action="store_true",
                    help="search the paper's unknowns against Table 2 instead (writes audit.json, audit.md, figures)")
    add_params(rp)


def run(args) -> int:
    check_out_dir(args.out)
    if args.audit:
        run_audit(args.out, quick=args.quick, workers=args.workers, p=params_from(args), t_final=args.t_final)
        return 0
    t_final = args.t_final if args.t_final is not None else (4.0 if args.quick else 20.0)
    res = reproduce(args.out, grid="coarse" if args.quick else args.grid, disturbance=args.disturbance, t_final=t_final,
              quick=args.quick, workers=args.workers, p=params_from(args), reference=args.reference)
    failed = [s for s in res["summaries"] if "error" in s]
    return 1 if failed and len(failed) == len(res["summaries"]) else 0
