"""The ``flexmodal`` command line: ``flexmodal modes | eig | lyapunov | spillover | loop | reproduce``.

One module per command, each with ``add_arguments(parser)`` and ``run(args) -> exit status``; the
library modules hold no argparse.
"""

from __future__ import annotations

import argparse
import sys

from flexmodal.cli import eig, loop, lyapunov, modes, reproduce, spillover
from flexmodal.sweep import Interrupted, SweepFailed, interruptible

__all__ = ["COMMANDS", "build_parser", "main"]

#: (name, module, help) of every command.
COMMANDS = (
    ("modes", modes, "natural frequencies of models against the exact ones"),
    ("eig", eig, "open-loop eigenvalues, convergence and Bode figures of several models"),
    ("lyapunov", lyapunov, "Lyapunov gain conditions eps1-eps5 (printed and corrected)"),
    ("spillover", spillover, "spillover studies, closed-loop eigenvalues, decay against grid size"),
    ("loop", loop, "the loop as built: each law's PDE delay margin and largest sample time against Kelvin-Voigt c"),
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
    """Run one command; exit status 0 (or the command's own), 1 when every point of a sweep failed
    (:class:`flexmodal.sweep.SweepFailed`, its message says why), 2 for bad input, 128 + signal
    number after SIGINT (130) or SIGTERM (143), with worker processes stopped and no temporary
    files left (docs/architecture.md, "Validation and interruption rules").
    """
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        with interruptible():
            return int(args.func(args) or 0)
    except SweepFailed as exc:  # every point of a sweep failed: say why
        print(f"flexmodal {args.command}: {exc}", file=sys.stderr)
        return 1
    except (ValueError, TypeError) as exc:
        print(f"flexmodal {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Interrupted as exc:
        print(f"flexmodal {args.command}: {exc}; workers stopped, temporary files removed", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        print(f"flexmodal {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
