"""``flexmodal reproduce``: the paper reproduction (docs/reproduction.md)."""

from __future__ import annotations

import sys

from flexmodal.cli.common import add_params, params_from
from flexmodal.io import check_out_dir
from flexmodal.reproduce import DEFAULT_REFERENCE
from flexmodal.reproduce import run as reproduce
from flexmodal.reproduce.audit_report import AuditFailed, run_audit
from flexmodal.reproduce.experiment import experiment_scenario, run_experiment
from flexmodal.reproduce.runs import FULL_MODELS, QUICK_MODELS, QUICK_SETTLE

__all__ = ["AUDIT_REFUSES", "DEFAULT_REFERENCE", "EXPERIMENT_REFUSES", "add_arguments", "run"]

#: Options of the reproduction that ``--audit`` does not use (it searches the reference and the
#: disturbance itself and runs on its own models): given with ``--audit`` they are refused.
AUDIT_REFUSES = (("grid", "--grid"), ("disturbance", "--disturbance"), ("reference", "--reference"))
#: Options of the reproduction that ``--experiment`` does not use (it runs its own motion, loop,
#: model and length, without a disturbance): given with ``--experiment`` they are refused, and so
#: is ``--kelvin-voigt`` (the experiment sweeps the damping itself).
EXPERIMENT_REFUSES = (
    ("grid", "--grid"),
    ("disturbance", "--disturbance"),
    ("t_final", "--t-final"),
    ("kelvin_voigt", "--kelvin-voigt"),
)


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
        "docs/reproduction.md §5); with --experiment the cycle outback:A,T_out,T_hold,T_back (default "
        "outback:0.5,6.6,3,6.6)",
    )
    rp.add_argument(
        "--audit",
        action="store_true",
        help="search the paper's unknowns against Table 2 instead (writes audit.json, audit.md, figures); "
        "uses --out, --quick, --t-final, --workers and the plant options, and refuses the others",
    )
    rp.add_argument(
        "--experiment",
        action="store_true",
        help="the paper's experiment (its §5, Fig. 9, Table 3) instead: one cycle out and back through a sampled "
        "loop (T = 1 ... 20 ms, latency T, encoder, torque limit) on the undamped and damped beam (writes "
        "report.md, experiment.json, fig9_torque.png; docs/reproduction.md §9); uses --out, --quick, --workers, "
        "--reference (outback:...) and the plant options except --kelvin-voigt, and refuses the others",
    )
    add_params(rp)


def run(args) -> int:
    if getattr(args, "experiment", False):
        return _experiment(args)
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
    if args.reference is not None and args.reference.strip().partition(":")[0] == "outback":
        raise ValueError(
            f"--reference {args.reference!r}: an out-and-back cycle is the motion of --experiment; the Table 2 "
            "reproduction runs step, quintic:T or filtered:T to 0.5 rad"
        )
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


def _experiment(args) -> int:
    """``--experiment``: the flags it refuses first, then the scenario (checked before any work)."""
    if args.audit:
        raise ValueError("--experiment and --audit are two different runs: give one of them")
    given = [flag for name, flag in EXPERIMENT_REFUSES if getattr(args, name, None) is not None]
    if given:
        raise ValueError(
            f"--experiment does not use {', '.join(given)}: it runs its own motion, loop, model and length, "
            "without a disturbance, and sweeps the Kelvin-Voigt damping itself (docs/reproduction.md §9)"
        )
    if args.reference is not None and args.reference.strip().partition(":")[0] != "outback":
        raise ValueError(
            f"--experiment runs one cycle out and back: --reference must be outback:A,T_out,T_hold,T_back, "
            f"got {args.reference!r}"
        )
    p = params_from(args)
    experiment_scenario(args.quick, args.reference, p)  # every check before any work
    check_out_dir(args.out)
    run_experiment(args.out, quick=args.quick, workers=args.workers, p=p, reference=args.reference)
    return 0
