"""What every command shares: the plant-parameter options."""

from __future__ import annotations

import argparse

from flexmodal.params import PAPER, Manipulator

__all__ = ["add_params", "params_from"]

_NAMES = ("EI", "rho", "L", "Im", "m")


def add_params(ap: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` and ``--EI --rho --L --Im --m`` (default: Table 1).

    The file (TOML, :meth:`Manipulator.from_file`) replaces Table 1; a flag replaces one value of
    either.
    """
    g = ap.add_argument_group("parameters (default: Table 1)")
    g.add_argument("--params", metavar="FILE", default=None,
                   help="TOML file with EI, rho, L, Im, m (see Manipulator.to_file); flags override its values")
    for name in _NAMES:
        g.add_argument(f"--{name}", type=float, default=None, help=f"{name} (default {getattr(PAPER, name):g})")


def params_from(args) -> Manipulator:
    """The Manipulator of the parsed options: ``--params FILE`` (or Table 1) with the flags' values
    replaced."""
    path = getattr(args, "params", None)
    try:
        base = PAPER if path is None else Manipulator.from_file(path)
    except OSError as exc:
        raise ValueError(f"--params {path}: {exc.strerror or exc}") from None
    vals = {n: getattr(args, n, None) for n in _NAMES}
    return base.with_(**{n: v for n, v in vals.items() if v is not None})
