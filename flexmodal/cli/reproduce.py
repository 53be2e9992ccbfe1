"""``flexmodal reproduce``: the paper reproduction (docs/reproduction.md)."""

from __future__ import annotations

import sys

from flexmodal.cli.common import add_params, params_from
from flexmodal.io import check_out_dir
from flexmodal.reproduce import DEFAULT_REFERENCE
from flexmodal.reproduce import run as reproduce
from flexmodal.reproduce.audit_report import AuditFailed, run_audit
from flexmodal.reproduce.runs import FULL_MODELS, QUICK_MODELS, QUICK_SETTLE

__all__ = ["AUDIT_REFUSES", "DEFAULT_REFERENCE", "add_arguments", "run"]

#: Options of the reproduction that ``--audit`` does not use (it searches the reference and the
#: disturbance itself and runs on its own models): given with ``--audit`` they are refused.
AUDIT_REFUSES = (("grid", "--grid"), ("disturbance", "--disturbance"), ("reference", "--reference"))


def add_arguments(rp) -> None:
    """Add the ``reproduce`` options to ``rp``."""
    rp.add_argument("--out", default="results", help="output folder (default results)")
    rp.add_argument(
        "--grid",
        choices=tuple(FULL_MODELS),
        default=None,
        help=f"full model: paper = {FULL_MODELS['paper']} (dx = 0.01, the paper's grid), coarse = "
        f"{FULL_MODELS['coarse']}; both the literature's node-shear closure (default paper; coarse with --quick)",
    )
    rp.add_argument(
        "--disturbance", choices=("constant", "sinusoidal", "none"), default=None, help="preset (default constant)"
    )
    rp.add_argument(
        "--t-final",
        type=float,
        default=None,
        help=f"simulated time [s] (default 20; with --quick the reference's end plus {QUICK_SETTLE:g} s; "
        "with --audit 20, 8 with --quick)",
    )
    rp.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    rp.add_argument(
        "--quick",
        action="store_true",
        help=f"the coarse grid (unless --grid), of the other models only {', '.join(QUICK_MODELS)}, and runs until "
        f"the reference's end plus {QUICK_SETTLE:g} s (unless --t-final); still writes every file. With --audit: a "
        "small search",
    )
    rp.add_argument(
        "--reference",
        default=None,
        help=f"hub reference to 0.5 rad: step, quintic:T or filtered:T, T in s (default {DEFAULT_REFERENCE}; "
        "docs/reproduction.md §5)",
    )
    rp.add_argument(
        "--audit",
        action="store_true",
        help="search the paper's unknowns against Table 2 instead (writes audit.json, audit.md, figures); "
        "uses --out, --quick, --t-final, --workers and the plant options, and refuses the others",
    )
    add_params(rp)


def run(args) -> int:
    if args.audit:
        given = [flag for name, flag in AUDIT_REFUSES if getattr(args, name) is not None]
        if given:
            raise ValueError(
                f"--audit does not use {', '.join(given)}: the audit searches the reference and the disturbance "
                "itself and runs on its own models (docs/reproduction.md §5)"
            )
        check_out_dir(args.out)
        try:
            run_audit(args.out, quick=args.quick, workers=args.workers, p=params_from(args), t_final=args.t_final)
        except AuditFailed as exc:
            print(f"flexmodal reproduce --audit: failed: {exc}", file=sys.stderr)
            return 1
        return 0
    check_out_dir(args.out)
    res = reproduce(
        args.out,
        grid=args.grid,
        disturbance="constant" if args.disturbance is None else args.disturbance,
        t_final=args.t_final,
        quick=args.quick,
        workers=args.workers,
        p=params_from(args),
        reference=DEFAULT_REFERENCE if args.reference is None else args.reference,
    )
    failed = [s for s in res["summaries"] if "error" in s]
    if failed and len(failed) == len(res["summaries"]):
        first = failed[0]
        print(
            f"flexmodal reproduce: failed: every one of the {len(failed)} runs failed, so there is no result to "
            f"compare; the first: {first['controller']} on {first['model']} ({first['method']}): "
            f"{first['error']} (all of them in {args.out}/report.md)",
            file=sys.stderr,
        )
        return 1
    return 0
