"""The ``flexmodal`` command line: ``flexmodal modes | eig | lyapunov | spillover | reproduce``.

One module per command, each with ``add_arguments(parser)`` and ``run(args) -> exit status``; the
library modules hold no argparse.
"""

from __future__ import annotations

import argparse
import sys

from flexmodal.cli import eig, lyapunov, modes, reproduce, spillover

__all__ = ["main", "build_parser", "COMMANDS"]

#: (name, module, help) of every command.
COMMANDS = (
    ("modes", modes, "natural frequencies of models against the exact ones"),
    ("eig", eig, "open-loop eigenvalues, convergence and Bode figures of several models"),
    ("lyapunov", lyapunov, "Lyapunov gain conditions eps1-eps5 (printed and corrected)"),
    ("spillover", spillover, "spillover studies, closed-loop eigenvalues, decay against grid size"),
    ("reproduce", reproduce, "the paper reproduction: Figs. 3-7 and Table 2, full and reduced models"),
)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="flexmodal", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for name, module, helptext in COMMANDS:
        sp = sub.add_parser(name, help=helptext)
        module.add_arguments(sp)
        sp.set_defaults(func=module.run)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ValueError as exc:
        print(f"flexmodal {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
