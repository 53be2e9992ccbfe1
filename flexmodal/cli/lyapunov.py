"""``flexmodal lyapunov``: the Lyapunov gain conditions from the command line (docs/lyapunov.md)."""

from __future__ import annotations

import argparse
import json
import sys

from flexmodal.cli.common import add_params, params_from
from flexmodal.lyapunov import VARIANTS, ConditionReport, DecayOptimum, best_decay, compare_table, conditions
from flexmodal.lyapunov.algebra import check_params, damping_refusal, get_variant

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``flexmodal lyapunov`` to ``parser``."""
    specs = [
        (("--kp",), dict(type=float, default=60.0, help="hub proportional gain [N m/rad] (default 60)")),
        (("--kd",), dict(type=float, default=30.0, help="hub derivative gain [N m s/rad] (default 30)")),
        (("--k",), dict(type=float, default=20.0, help="tip gain (default 20)")),
        (("--alpha",), dict(type=float, default=None, help="alpha [1/s]; default: the best alpha (best_decay)")),
        (
            ("--variant",),
            dict(choices=VARIANTS, default=None, help="conditions to check; default: paper, with corrected beside it"),
        ),
        (("--delta1",), dict(type=float, default=None, help="corrected variant's delta1 [1/m^2] (1/(2L^2))")),
        (("--delta2",), dict(type=float, default=None, help="corrected variant's delta2 (default 1)")),
        (("--json",), dict(action="store_true", help="print JSON instead of tables")),
    ]
    for flags, kw in specs:
        parser.add_argument(*flags, **kw)
    add_params(parser)
    return parser


def _cli_one(p, args, variant):
    # with no --variant, --delta1/--delta2 go to the corrected set only; with --variant paper they
    # are passed on, so that conditions() rejects them
    own = variant == "corrected" or args.variant == variant
    deltas = (args.delta1, args.delta2) if own else (None, None)
    if args.alpha is not None:
        return conditions(p, args.kp, args.kd, args.k, args.alpha, variant, *deltas)
    return best_decay(p, args.kp, args.kd, args.k, variant, ("alpha",), *deltas)


def _cli_report(r):
    return r if isinstance(r, ConditionReport) else r.report


def run(args) -> int:
    """Run ``flexmodal lyapunov``; 0 if certified, 1 if not, 2 for bad input.

    With no ``--variant`` the paper's printed conditions decide the exit status and the corrected
    ones are printed beside them. The printed set is the undamped beam's: for a plant with
    viscous or hub damping it does not apply (said so, and in the JSON as ``{"applies": false,
    "reason": ...}``), and the corrected set decides (docs/lyapunov.md §1.2). With no ``--alpha``
    the best alpha is used (:func:`best_decay`).
    """
    try:
        p = check_params(params_from(args))
        variants: tuple[str, ...] = (args.variant,) if args.variant else VARIANTS
        skipped: dict[str, str] = {}
        if args.variant is None:
            skipped = {v: why for v in variants if (why := damping_refusal(get_variant(v), p)) is not None}
            variants = tuple(v for v in variants if v not in skipped)
        results = {v: _cli_one(p, args, v) for v in variants}
    except ValueError as exc:
        print(f"flexmodal lyapunov: error: {exc}", file=sys.stderr)
        return 2
    primary = _cli_report(results[variants[0]])
    if args.json:
        out = {v: r.to_dict() for v, r in results.items()}
        out.update({v: {"applies": False, "reason": why} for v, why in skipped.items()})
        print(json.dumps(out, indent=2))
    else:
        for r in results.values():
            print(r)
            print()
        if len(results) > 1:
            print(compare_table([_cli_report(r) for r in results.values()]))
            print()
        for v, why in skipped.items():
            print(f"{v} variant: does not apply: {why}")
        verdict = (
            "certified"
            if primary.feasible
            else f"NOT certified: {primary.failing[0] if args.alpha is not None else _binding(results[variants[0]])}"
        )
        print(f"{primary.variant} variant: {verdict}")
    return 0 if primary.feasible else 1


def _binding(r) -> str:
    if isinstance(r, DecayOptimum) and not r.feasible:
        return f"no alpha works; binding: {r.binding}: {r.reason}"
    return _cli_report(r).failing[0]
