"""Physical parameters of the flexible link (docs/model.md, Table 1)."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass

import numpy as np

from flexmodal.io import write_text

__all__ = [
    "DAMPING",
    "HUBS",
    "PAPER",
    "UNITS",
    "Manipulator",
    "check_analysable",
    "check_array",
    "check_bool",
    "check_callable",
    "check_choice",
    "check_count",
    "check_finite",
    "check_hub",
    "check_interval",
    "check_manipulator",
    "check_model",
    "check_names",
    "check_positions",
    "check_positive",
    "check_range",
    "check_size",
    "check_undamped",
    "scaled_ratio",
]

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
    is an integer.
    """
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


def check_range(name: str, value, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
    """Return ``float(value)`` if finite and within ``[lo, hi]`` (ends open on request), else raise
    ``ValueError`` stating the allowed range; ``None`` leaves an end unbounded.
    """
    v = check_finite(name, value)
    low_bad = lo is not None and (v <= lo if lo_open else v < lo)
    high_bad = hi is not None and (v >= hi if hi_open else v > hi)
    if low_bad or high_bad:
        left = "(-inf" if lo is None else ("(" if lo_open else "[") + f"{lo:g}"
        right = "inf)" if hi is None else f"{hi:g}" + (")" if hi_open else "]")
        raise ValueError(f"{name} must lie in {left}, {right}, got {value!r}")
    return v


def check_interval(name: str, value, lo=None, hi=None, lo_open=False, hi_open=False) -> tuple[float, float]:
    """Return ``(low, high)`` for a pair of numbers, each as in :func:`check_range`, with
    ``low < high``; else ``ValueError`` naming the argument (``name[0]``, ``name[1]`` for an end).
    """
    if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 2:
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    a = check_range(f"{name}[0]", value[0], lo, hi, lo_open, hi_open)
    b = check_range(f"{name}[1]", value[1], lo, hi, lo_open, hi_open)
    if not a < b:
        raise ValueError(f"{name} must be (low, high) with low < high, got {value!r}")
    return a, b


def check_callable(name: str, value, what: str = "a function"):
    """Return ``value`` if it is callable, else ``TypeError`` naming the argument and ``what`` it
    must be.
    """
    if not callable(value):
        raise TypeError(f"{name} must be {what}, got {type(value).__name__}")
    return value


def check_bool(name: str, value) -> bool:
    """Return ``value`` if it is a bool (Python or numpy), else raise ``TypeError``: no truthy
    strings or numbers (``"False"`` is not False).
    """
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_names(name: str, value, allowed, what: str = "signal") -> tuple:
    """Validate names of signals: a single string is one name, otherwise a non-empty sequence of
    distinct strings, each in ``allowed`` (``None``: membership is left to the caller). Returns a
    tuple.
    """
    allowed = None if allowed is None else tuple(allowed)
    if isinstance(value, str):
        value = (value,)
    try:
        names = tuple(value)
    except TypeError:
        raise TypeError(f"{name} must be a {what} name or a sequence of them, got {value!r}") from None
    if not names:
        raise ValueError(f"{name} is empty; choose {what}s" + ("" if allowed is None else f" from {allowed}"))
    for nm in names:
        if not isinstance(nm, str):
            raise TypeError(f"{name} must hold {what} names (strings), got {nm!r}")
        if allowed is not None and nm not in allowed:
            raise ValueError(f"unknown {what} {nm!r} in {name}; {what}s are {allowed}")
    dup = sorted({nm for nm in names if names.count(nm) > 1})
    if dup:
        raise ValueError(f"{name} names {', '.join(map(repr, dup))} more than once")
    return names


def check_size(name: str, value, limit: int, minimum: int = 1, why: str = "") -> int:
    """A count with an upper limit for sizes whose cost grows steeply (the message states the
    limit and, in ``why``, what the cost is).
    """
    v = check_count(name, value, minimum)
    if v > limit:
        raise ValueError(f"{name} = {v} exceeds the limit {limit}" + (f" ({why})" if why else ""))
    return v


def check_array(name: str, value, shape=None) -> np.ndarray:
    """A float array with only finite entries (and the given shape), else ``ValueError``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers, got {value!r}") from None
    if shape is not None and a.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        bad = np.flatnonzero(~np.isfinite(a.ravel()))
        raise ValueError(f"{name} must be finite; entry {int(bad[0])} is {a.ravel()[bad[0]]!r}")
    return a


def check_manipulator(p, name: str = "p") -> Manipulator:
    """Return ``p`` if it is a :class:`Manipulator`, else ``TypeError`` (a dict is not one:
    use ``Manipulator(**d)``).
    """
    if not isinstance(p, Manipulator):
        hint = "; build one with Manipulator(**d)" if isinstance(p, dict) else ""
        raise TypeError(f"{name} must be a flexmodal Manipulator, got {type(p).__name__}{hint}")
    return p


def check_undamped(p, what: str):
    """``p`` if its damping (kelvin_voigt, viscous, hub_damping) is zero, else ``ValueError``.

    For what is derived for the undamped beam only (the exact modes and the transcendental PDE
    model of this release); the discretizations and reductions carry the damping.
    """
    if p.damped:
        vals = ", ".join(f"{nm} = {getattr(p, nm):g}" for nm in DAMPING)
        raise ValueError(
            f"{what} is derived for the undamped beam, and this plant is damped ({vals}); use "
            "p.undamped() for the undamped reference, or a discretization (fd:N, fem:N) or reduction, "
            "which carry the damping (docs/model.md §5.5)"
        )
    return p


def check_model(model, name: str = "model"):
    """``model`` if it is a simulable flexmodal system (it has ``first_order()``), else ``TypeError``.

    The PDE model (``pde_model``) is analysable only and is refused with a message that says so.
    """
    if callable(getattr(model, "closed_loop_poles", None)) and not callable(getattr(model, "first_order", None)):
        raise TypeError(
            f"{name} is the PDE itself ({getattr(model, 'name', 'pde')}): it is analysed exactly "
            "(closed_loop_poles, frequency_response, transmission_zeros) but has no finite state to "
            "simulate or linearize; use a discretization, e.g. build_model('fd:100', p) or fem_model(p, 40)"
        )
    if not callable(getattr(model, "first_order", None)):
        raise TypeError(
            f"{name} must be a flexmodal system (fd_model, fem_model, assumed_modes, galerkin, "
            f"balanced, build_model), got {type(model).__name__}"
        )
    return model


def check_analysable(model, name: str = "model"):
    """``model`` if it is a flexmodal system or the PDE model (``pde_model``, which the analyses
    answer exactly: frequencies, frequency responses, closed-loop poles), else ``TypeError`` as
    :func:`check_model`.
    """
    if callable(getattr(model, "closed_loop_poles", None)) and callable(getattr(model, "natural_frequencies", None)):
        return model
    return check_model(model, name)


def check_positions(name: str, x, L: float) -> np.ndarray:
    """Positions along the link: a non-empty float array with every entry in [0, L]."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    if x.size == 0:
        raise ValueError(f"{name} is empty; give positions in [0, L] = [0, {L:g}] m")
    if not np.all(np.isfinite(x)) or x.min() < 0.0 or x.max() > L * (1 + 1e-12):
        raise ValueError(f"{name} must lie in [0, L] = [0, {L:g}] m, got {x.min():g} ... {x.max():g}")
    return x


def scaled_ratio(num: float, *factors) -> float:
    """``num / prod(base**power)`` for positive ``(base, power)`` factors, evaluated with logarithms
    so that no intermediate product overflows or underflows; ``inf`` if the ratio itself exceeds
    double precision, 0 if it underflows or ``num`` is 0.
    """
    if num == 0.0:
        return 0.0
    e = math.log(num) - sum(power * math.log(base) for base, power in factors)
    if e > 709.78:
        return math.inf
    return math.exp(e)


#: Units of the Manipulator's fields (for messages and TOML files).
UNITS = {
    "EI": "N m^2",
    "rho": "kg/m",
    "L": "m",
    "Im": "kg m^2",
    "m": "kg",
    "kelvin_voigt": "s",
    "viscous": "N s/m^2",
    "hub_damping": "N m s/rad",
}
#: The damping fields (default 0: the undamped beam of the paper).
DAMPING = ("kelvin_voigt", "viscous", "hub_damping")


@dataclass(frozen=True)
class Manipulator:
    r"""Single flexible link on a rotating hub with a tip payload (SI units).

    The model (docs/model.md, eq. (M1)-(M4); with damping (M1d)-(M4d)), in the inertial
    displacement :math:`l = x\theta + y`, is

    .. math::

        \rho\, l_{tt} + \mu\, l_t + EI\,(l_{xxxx} + c\, l_{xxxxt}) = 0, \qquad 0 < x < L \\
        I_m \ddot\theta + B\dot\theta - EI\,(l_{xx} + c\, l_{xxt})(0,t) = \tau + p_1 \\
        m\, l_{tt}(L,t) - EI\,(l_{xxx} + c\, l_{xxxt})(L,t) = F + p_2 \\
        l(0,t) = 0, \quad l_x(0,t) = \theta, \quad (l_{xx} + c\, l_{xxt})(L,t) = 0

    With the default c = mu = B = 0 this is the undamped model of the paper. mu acts on
    :math:`l_t = x\theta_t + y_t`, the absolute velocity, as air drag does; c is internal
    (Kelvin-Voigt) damping of the bending stress; B is joint friction.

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
    kelvin_voigt : float
        Kelvin-Voigt damping time c [s], >= 0 (default 0): mode k gets the damping ratio
        :math:`c\omega_k/2`.
    viscous : float
        Distributed viscous (air) damping mu [N s/m^2], >= 0 (default 0), on the absolute
        velocity :math:`l_t`.
    hub_damping : float
        Joint friction B [N m s/rad], >= 0 (default 0): the torque :math:`-B\dot\theta` on the hub.
    """

    EI: float
    rho: float
    L: float
    Im: float
    m: float
    kelvin_voigt: float = 0.0
    viscous: float = 0.0
    hub_damping: float = 0.0

    def __post_init__(self):
        for name in ("EI", "rho", "L"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        for name in ("Im", "m"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name), allow_zero=True))
        for name in DAMPING:
            value = check_positive(f"{name} [{UNITS[name]}]", getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)

    # derived quantities -------------------------------------------------
    @property
    def omega0(self) -> float:
        """Frequency scale sqrt(EI / (rho L^4)) [rad/s]; omega = (beta L)^2 * omega0."""
        return math.sqrt(scaled_ratio(self.EI, (self.rho, 1), (self.L, 4)))

    @property
    def mass_ratio(self) -> float:
        """Tip-mass ratio mu = m / (rho L)."""
        return scaled_ratio(self.m, (self.rho, 1), (self.L, 1))

    @property
    def inertia_ratio(self) -> float:
        """Hub-inertia ratio iota = Im / (rho L^3)."""
        return scaled_ratio(self.Im, (self.rho, 1), (self.L, 3))

    @property
    def J(self) -> float:
        """Rigid-body inertia about the hub, Im + rho L^3/3 + m L^2 [kg m^2]."""
        return self.Im + self.rho * self.L**3 / 3 + self.m * self.L**2

    @property
    def wave_speed(self) -> float:
        """C = sqrt(EI/rho) [m^2/s], the coefficient of the beam's dispersion omega = c k^2."""
        return math.sqrt(self.EI / self.rho)

    @property
    def damped(self) -> bool:
        """Whether any damping (kelvin_voigt, viscous, hub_damping) is nonzero."""
        return any(getattr(self, name) != 0.0 for name in DAMPING)

    def undamped(self) -> Manipulator:
        """The same plant without its damping (c = mu = B = 0): the paper's model."""
        return self.with_(**dict.fromkeys(DAMPING, 0.0)) if self.damped else self

    def with_(self, **changes) -> Manipulator:
        """Return a validated copy with some fields changed (pyMOR style)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_file(cls, path) -> Manipulator:
        """Read the parameters from a TOML file (the format :meth:`to_file` writes).

        The file holds the keys ``EI, rho, L, Im, m`` (SI units) at its top level, e.g.
        ``EI = 3.0``, and optionally the damping ``kelvin_voigt, viscous, hub_damping`` (0 when
        absent); each value is validated as in the constructor.

        Raises
        ------
        ValueError
            Naming the file and the unknown or missing keys, a value that is not a number, a
            TOML syntax error, or bytes that are not UTF-8 (TOML's encoding).
        """
        names = [f.name for f in dataclasses.fields(cls)]
        with open(path, "rb") as fh:
            try:
                data = tomllib.load(fh)
            except UnicodeDecodeError as exc:
                raise ValueError(
                    f"{path}: not a UTF-8 text file (TOML is UTF-8): byte {exc.object[exc.start]:#04x} at "
                    f"position {exc.start} {exc.reason}"
                ) from None
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"{path}: not a TOML file ({exc})") from None
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise ValueError(f"{path}: unknown parameter(s) {unknown}; the keys are {names}")
        missing = [n for n in names if n not in data and n not in DAMPING]
        if missing:
            raise ValueError(
                f"{path}: missing parameter(s) {missing}; the keys are {names} (the damping ones optional)"
            )
        for n in data:
            if not isinstance(data[n], (int, float)) or isinstance(data[n], bool):
                raise ValueError(f"{path}: {n} must be a number, got {data[n]!r}")
        return cls(**{n: data[n] for n in names if n in data})

    def to_file(self, path) -> str:
        """Write the parameters as TOML (read back by :meth:`from_file`), whole or not at all."""
        lines = ["# flexmodal plant parameters (SI units), docs/model.md Table 1"]
        lines += [f"{k} = {float(v)!r}  # [{UNITS[k]}]" for k, v in self.to_dict().items()]
        return write_text(path, "\n".join(lines) + "\n")


#: Table 1 of Pei et al. (2021): EI = 3 N m^2, rho = 0.21 kg/m, L = 1 m, Im = 0.1 kg m^2, m = 0.15 kg.
PAPER = Manipulator(EI=3.0, rho=0.21, L=1.0, Im=0.1, m=0.15)
