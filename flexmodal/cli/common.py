"""What every command shares: the plant-parameter options."""

from __future__ import annotations

import argparse

from flexmodal.params import PAPER, Manipulator

__all__ = ["add_params", "params_from"]

_NAMES = ("EI", "rho", "L", "Im", "m")


def add_params(ap: argparse.ArgumentParser) -> None:
    """Add ``--EI --rho --L --Im --m`` (default: Table 1)."""
    g = ap.add_argument_group("parameters (default: Table 1)")
    for name in _NAMES:
        g.add_argument(f"--{name}", type=float, default=None, help=f"{name} (default {getattr(PAPER, name):g})")


def params_from(args) -> Manipulator:
    """The Manipulator of the parsed options: Table 1 with the given values replaced."""
    vals = {n: getattr(args, n, None) for n in _NAMES}
    return PAPER.with_(**{n: v for n, v in vals.items() if v is not None})
