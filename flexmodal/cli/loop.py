"""``flexmodal loop``: the loop as it is built, each law's delay margin on the PDE and its largest
stable sample time, against the beam's Kelvin–Voigt damping (docs/spillover.md §10).

Prints the table of :func:`flexmodal.analysis.implementation.implementation_table` as markdown,
with a header on the plant and the definitions and, below it, one line per row with the margin's
mechanism and the sample-time note (or, with ``--json``, all of it as strict JSON). With ``--out
DIR`` it also writes ``DIR/loop.md`` (what is printed, without the closing "wrote" line) and
``DIR/loop.json`` (what ``--json`` prints), each whole or not at all.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os

from flexmodal.analysis.implementation import KELVIN_VOIGT, default_laws, implementation_table, table_markdown
from flexmodal.cli.common import add_params, params_from
from flexmodal.io import check_out_dir, to_jsonable, write_text
from flexmodal.params import UNITS, check_positive
from flexmodal.pde.fem import MAX_ELEMENTS

__all__ = ["add_arguments", "run"]

DEFAULT_SIZES = "10,20"

#: The rest point the laws are linearized at (implementation_table's default) [rad].
THETA_D = 0.5

_EPILOG = (
    "Kelvin-Voigt damping: without --kelvin-voigt (and with no nonzero kelvin_voigt in the --params "
    f"file) the table covers c = {', '.join(f'{c:g}' for c in KELVIN_VOIGT)} s, one row per law and c; "
    "with --kelvin-voigt C (or a nonzero kelvin_voigt in the file) it is for that c alone. The "
    "viscous and hub damping of the plant are kept in every row. The delay margin is exact on the "
    "PDE with both law outputs (tau, F) delayed by the same h; the sample time is the largest stable "
    "ZOH sample time on fem:N for N in --sizes. 'tip rate: difference' means the sampled law takes "
    "the tip-shear rate as a backward difference of the sampled force-balance shear."
)


def add_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``flexmodal loop`` to ``parser``."""
    parser.description = (
        "Each law's delay margin on the PDE and its largest stable sample time, against the beam's "
        "Kelvin-Voigt damping (docs/spillover.md §10)."
    )
    parser.epilog = _EPILOG
    parser.add_argument(
        "--law",
        default=None,
        metavar="NAMES",
        help=f"comma-separated laws, of {', '.join(default_laws())} (default all); BoundaryPD/no-m is "
        "BoundaryPD without the m*lxxxt(L) term, BoundaryPDRBF is linearized at rest",
    )
    parser.add_argument(
        "--sizes",
        default=DEFAULT_SIZES,
        metavar="N,N,...",
        help="element counts N of the fem:N models on which the largest sample time is refined: at least "
        f"two increasing integers >= 2 (default {DEFAULT_SIZES}; implementation_table's is 10,20,40)",
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of the table")
    parser.add_argument(
        "--out", default=None, metavar="DIR", help="also write DIR/loop.md and DIR/loop.json (default: none)"
    )
    add_params(parser)
    return parser


def _law_list(text, laws: dict) -> dict:
    """The laws of ``--law`` (all when None); empty, unknown or repeated names are a ValueError."""
    if text is None:
        return laws
    allowed = f"the laws are {', '.join(laws)}"
    items = [s.strip() for s in text.split(",")]
    if not any(items):
        raise ValueError(f"--law is empty: give comma-separated law names; {allowed}")
    if not all(items):
        raise ValueError(f"--law {text!r} has an empty entry; {allowed}")
    unknown = [s for s in items if s not in laws]
    if unknown:
        raise ValueError(f"--law: unknown law(s) {', '.join(map(repr, unknown))}; {allowed}")
    dup = sorted({s for s in items if items.count(s) > 1})
    if dup:
        raise ValueError(f"--law names {', '.join(dup)} more than once; {allowed}")
    return {s: laws[s] for s in items}


def _sizes(text: str) -> tuple[int, ...]:
    """The element counts of ``--sizes``: at least two increasing integers in [2, MAX_ELEMENTS]."""
    hint = "give at least two increasing integers >= 2, such as 10,20"
    sizes = []
    for item in (s.strip() for s in text.split(",")):
        try:
            sizes.append(int(item))
        except ValueError:
            raise ValueError(f"--sizes {text!r}: {item!r} is not an integer; {hint}") from None
    if len(sizes) < 2 or sizes[0] < 2 or any(b <= a for a, b in itertools.pairwise(sizes)):
        raise ValueError(f"--sizes {text!r}: {hint}")
    if sizes[-1] > MAX_ELEMENTS:
        raise ValueError(f"--sizes {text!r}: fem:{sizes[-1]} exceeds the limit {MAX_ELEMENTS} elements")
    return tuple(sizes)


def _header(p, cs, sizes) -> list[str]:
    kv = ", ".join(f"{c:g}" for c in cs)
    kv = f"Kelvin-Voigt c = {kv} s" + (" (a row per law and c)" if len(cs) > 1 else "")
    n = ", ".join(map(str, sizes))
    return [
        f"flexmodal loop: EI={p.EI:g} {UNITS['EI']}, rho={p.rho:g} {UNITS['rho']}, L={p.L:g} {UNITS['L']}, "
        f"Im={p.Im:g} {UNITS['Im']}, m={p.m:g} {UNITS['m']}; damping: {kv}, viscous mu={p.viscous:g} "
        f"{UNITS['viscous']}, hub B={p.hub_damping:g} {UNITS['hub_damping']}",
        f"delay margin: exact on the PDE, both law outputs (tau, F) delayed by the same h; laws linearized "
        f"at rest at theta_d = {THETA_D:g} rad; zeta1: mode 1's open-loop damping ratio",
        f"max sample time: largest stable ZOH sample time on fem:N, N = {n}, the finest grid's value "
        "(converged: the last two grids agree to 2 %; else an upper bound on the PDE's)",
        "tip rate: difference = the sampled law takes the tip-shear rate l_xxxt(L) as a backward difference "
        "of the sampled force-balance shear (all a rig has); not read = the law does not read that rate",
    ]


def run(args) -> int:
    """Print the table (or JSON), write ``--out``; 2 for bad input, refused before any work."""
    if args.out is not None:
        check_out_dir(args.out)
    laws = _law_list(args.law, default_laws())
    sizes = _sizes(args.sizes)
    if args.kelvin_voigt is not None:  # name the option, not the field
        check_positive("--kelvin-voigt", args.kelvin_voigt, allow_zero=True)
    p = params_from(args)
    cs = (p.kelvin_voigt,) if args.kelvin_voigt is not None or p.kelvin_voigt != 0.0 else KELVIN_VOIGT
    rows = implementation_table(p, laws=laws, kelvin_voigt=cs, sizes=sizes, theta_d=THETA_D)
    doc = {
        "params": p.to_dict(),
        "kelvin_voigt": list(cs),
        "sizes": list(sizes),
        "rows": [r.as_dict() for r in rows],
    }
    text_json = json.dumps(to_jsonable(doc), indent=2, allow_nan=False) + "\n"
    notes = [f"- {r.law}, c = {r.kelvin_voigt:g} s: {r.mechanism}; sample time: {r.sample_note}" for r in rows]
    text_md = "\n".join(_header(p, cs, sizes) + ["", table_markdown(rows), ""] + notes) + "\n"
    files = []
    if args.out is not None:
        files = [
            write_text(os.path.join(args.out, "loop.md"), text_md),
            write_text(os.path.join(args.out, "loop.json"), text_json),
        ]
    if args.json:
        print(text_json, end="")
    else:
        print(text_md, end="")
        if files:
            print("wrote " + ", ".join(files))
    return 0
