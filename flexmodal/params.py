"""Physical parameters of the flexible link (docs/model.md, Table 1)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass

import numpy as np

from flexmodal.io import write_text

__all__ = ["Manipulator", "PAPER", "check_positive", "check_finite", "check_count", "check_choice", "check_hub",
           "HUBS"]

#: Hub conditions of the exact modes: a free hub (inertia Im) or a clamped one.
HUBS = ("free", "clamped")


def check_finite(name: str, value) -> float:
    """Return ``float(value)`` or raise ``ValueError`` naming the quantity."""
    if isinstance(value, (str, bytes, bool)) or value is None:
        raise ValueError(f"{name} must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def check_positive(name: str, value, allow_zero: bool = False) -> float:
    """Return ``float(value)`` if finite and > 0 (or >= 0), else raise ``ValueError``."""
    v = check_finite(name, value)
    if allow_zero and v < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    if not allow_zero and v <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def check_count(name: str, value, minimum: int = 1) -> int:
    """Return ``int(value)`` for an integer (Python or numpy, not bool) >= ``minimum``, else raise
    ``ValueError`` naming the argument. Integral floats such as ``3.0`` are refused too: a count
    is an integer."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_choice(name: str, value, choices) -> str:
    """Return ``value`` if it is one of ``choices`` (exact match, no truthy strings), else raise."""
    if not isinstance(value, str) or value not in choices:
        names = [repr(c) for c in choices]
        allowed = " or ".join(names) if len(names) <= 2 else "one of " + ", ".join(names)
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return value


def check_hub(hub) -> str:
    """Validate a hub condition, ``"free"`` or ``"clamped"``."""
    return check_choice("hub", hub, HUBS)


@dataclass(frozen=True)
class Manipulator:
    r"""Single flexible link on a rotating hub with a tip payload (SI units).

    The model (docs/model.md, eq. (M1)-(M4)) is

    .. math::

        \rho (x\ddot\theta + y_{tt}) = -EI\, y_{xxxx}, \qquad 0 < x < L \\
        I_m \ddot\theta - EI\, y_{xx}(0,t) = \tau + p_1 \\
        m (L\ddot\theta + y_{tt}(L,t)) - EI\, y_{xxx}(L,t) = F + p_2 \\
        y(0,t) = y_x(0,t) = 0, \quad y_{xx}(L,t) = 0

    Parameters
    ----------
    EI : float
        Flexural rigidity [N m^2], > 0.
    rho : float
        Mass per unit length [kg/m], > 0.
    L : float
        Link length [m], > 0.
    Im : float
        Hub inertia [kg m^2], >= 0.
    m : float
        Tip payload mass [kg], >= 0.
    """

    EI: float
    rho: float
    L: float
    Im: float
    m: float

    def __post_init__(self):
        for name in ("EI", "rho", "L"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("Im", "m"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), allow_zero=True))

    # derived quantities -------------------------------------------------
    @property
    def omega0(self) -> float:
        """Frequency scale sqrt(EI / (rho L^4)) [rad/s]; omega = (beta L)^2 * omega0."""
        return math.sqrt(self.EI / (self.rho * self.L**4))

    @property
    def mass_ratio(self) -> float:
        """Tip-mass ratio mu = m / (rho L)."""
        return self.m / (self.rho * self.L)

    @property
    def inertia_ratio(self) -> float:
        """Hub-inertia ratio iota = Im / (rho L^3)."""
        return self.Im / (self.rho * self.L**3)

    @property
    def J(self) -> float:
        """Rigid-body inertia about the hub, Im + rho L^3/3 + m L^2 [kg m^2]."""
        return self.Im + self.rho * self.L**3 / 3 + self.m * self.L**2

    @property
    def wave_speed(self) -> float:
        """c = sqrt(EI/rho) [m^2/s], the coefficient of the beam's dispersion omega = c k^2."""
        return math.sqrt(self.EI / self.rho)

    def with_(self, **changes) -> "Manipulator":
        """Return a validated copy with some fields changed (pyMOR style)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_file(cls, path) -> "Manipulator":
        """Read the five parameters from a TOML file (the format :meth:`to_file` writes).

        The file holds exactly the keys ``EI, rho, L, Im, m`` (SI units) at its top level, e.g.
        ``EI = 3.0``; each value is validated as in the constructor.

        Raises
        ------
        ValueError
            Naming the file and the unknown or missing keys, a value that is not a number, or
            a TOML syntax error.
        """
        names = [f.name for f in dataclasses.fields(cls)]
        with open(path, "rb") as fh:
            try:
                data = tomllib.load(fh)
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"{path}: not a TOML file ({exc})") from None
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"{path}: unknown parameter(s) {unknown}; the keys are {names}")
        missing = [n for n in names if n not in data]
        if missing:
            raise ValueError(f"{path}: missing parameter(s) {missing}; the keys are {names}")
        for n in names:
            if not isinstance(data[n], (int, float)) or isinstance(data[n], bool):
                raise ValueError(f"{path}: {n} must be a number, got {data[n]!r}")
        return cls(**{n: data[n] for n in names})

    def to_file(self, path) -> str:
        """Write the parameters as TOML (read back by :meth:`from_file`), whole or not at all."""
        units = {"EI": "N m^2", "rho": "kg/m", "L": "m", "Im": "kg m^2", "m": "kg"}
        lines = ["# flexmodal plant parameters (SI units), docs/model.md Table 1"]
        lines += [f"{k} = {float(v)!r}  # [{units[k]}]" for k, v in self.to_dict().items()]
        return write_text(path, "\n".join(lines) + "\n")


#: Table 1 of Pei et al. (2021): EI = 3 N m^2, rho = 0.21 kg/m, L = 1 m, Im = 0.1 kg m^2, m = 0.15 kg.
PAPER = Manipulator(EI=3.0, rho=0.21, L=1.0, Im=0.1, m=0.15)
