"""What every command shares: the plant-parameter options, lists of model specs, exclusive flags."""

from __future__ import annotations

import argparse

from flexmodal.params import DAMPING, PAPER, UNITS, Manipulator
from flexmodal.specs import parse_spec

__all__ = ["add_params", "exclusive", "one_spec", "params_from", "spec_list"]

_NAMES = ("EI", "rho", "L", "Im", "m") + DAMPING

#: What the damping flags set (docs/model.md §3), and their metavars.
_DAMPING_HELP = {
    "kelvin_voigt": ("Kelvin-Voigt damping time c", "C"),
    "viscous": ("viscous (air) damping mu on the absolute velocity", "MU"),
    "hub_damping": ("hub (joint) damping B", "B"),
}


def add_params(ap: argparse.ArgumentParser) -> None:
    """Add ``--params FILE``, ``--EI --rho --L --Im --m`` (default: Table 1) and the damping
    ``--kelvin-voigt --viscous --hub-damping`` (default 0).

    The file (TOML, :meth:`Manipulator.from_file`) replaces Table 1; a flag replaces one value of
    either.
    """
    g = ap.add_argument_group("parameters (default: Table 1, undamped)")
    g.add_argument(
        "--params",
        metavar="FILE",
        default=None,
        help="TOML file with EI, rho, L, Im, m and optionally kelvin_voigt, viscous, hub_damping "
        "(see Manipulator.to_file); flags override its values",
    )
    for name in _NAMES:
        what, metavar = _DAMPING_HELP.get(name, (name, None))
        g.add_argument(
            "--" + name.replace("_", "-"),
            dest=name,
            metavar=metavar,
            type=float,
            default=None,
            help=f"{what} [{UNITS[name]}] (default {getattr(PAPER, name):g})",
        )


def params_from(args) -> Manipulator:
    """The Manipulator of the parsed options: ``--params FILE`` (or Table 1) with the flags' values
    replaced.
    """
    path = getattr(args, "params", None)
    try:
        base = PAPER if path is None else Manipulator.from_file(path)
    except OSError as exc:
        raise ValueError(f"--params {path}: {exc.strerror or exc}") from None
    vals = {n: getattr(args, n, None) for n in _NAMES}
    return base.with_(**{n: v for n, v in vals.items() if v is not None})


def spec_list(flag: str, text: str, extra=()) -> list[str]:
    """The comma-separated model specs of option ``flag``, each checked by
    :func:`flexmodal.specs.parse_spec` (or one of the words ``extra``); an empty list, an empty
    entry or a repeated spec is a ``ValueError`` naming the option.
    """
    items = [s.strip() for s in text.split(",")]
    if not any(items):
        raise ValueError(f"{flag} is empty: give comma-separated model specs such as fem:40,amm:4")
    if not all(items):
        raise ValueError(f"{flag} {text!r} has an empty entry: give comma-separated model specs")
    dup = sorted({s for s in items if items.count(s) > 1})
    if dup:
        raise ValueError(f"{flag} names {', '.join(dup)} more than once")
    for s in items:
        if s not in extra:
            try:
                parse_spec(s)
            except ValueError as exc:
                raise ValueError(f"{flag}: {exc}") from None
    return items


def one_spec(flag: str, text: str) -> str:
    """The single model spec of option ``flag`` (not empty, not a list), checked by parse_spec."""
    if "," in text:
        raise ValueError(f"{flag} takes one model spec, got {text!r}")
    return spec_list(flag, text)[0]


def exclusive(args, *flags: str) -> None:
    """Refuse two of ``flags`` (option names such as ``"--workers"``) given together."""
    given = [f for f in flags if getattr(args, f.lstrip("-").replace("-", "_")) not in (None, False)]
    if len(given) > 1:
        raise ValueError(f"{' and '.join(given)} exclude each other: give one of them")
