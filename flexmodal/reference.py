r"""Hub-angle references :math:`\theta_d(t)` with their first two derivatives (docs/controllers.md §8).

Every law tracks :math:`e = \theta - \theta_d(t)`, :math:`\dot e = \dot\theta - \dot\theta_d(t)`,
and the RBF laws feed :math:`(\theta_d, \dot\theta_d, \ddot\theta_d)` to their network, as the
paper writes its input vector :math:`x = [e, \dot e, \theta_d, \dot\theta_d, \ddot\theta_d]`. A
reference is any object with

* ``__call__(t)`` → ``(theta_d, theta_d_t, theta_d_tt)``, each an array shaped like ``t`` [rad,
  rad/s, rad/s²], and
* ``final`` → the set-point it settles at [rad] (linearizations and closed-loop poles are taken
  there), and ``settle_time`` → the time from which it equals ``final`` [s] (``0`` for a step,
  ``inf`` for an exponential filter), and optionally
* ``transition_time`` → the time scale of its motion [s] (``0`` for a step, the duration of a
  quintic, the time constant of a filter): ``simulate`` starts the adaptive methods with a step
  below it and warns when a fixed step is too coarse to sample it.

The shapes here also have ``symbolic(t)``: the same triple as casadi expressions of a
symbol ``t`` (the same formulas, on the casadi backend of :mod:`flexmodal.controllers.backend`),
so that the adaptive integrator can evaluate the whole step in one compiled function
(docs/simulation.md §3); a reference without it runs on the numpy path.

Three set-point shapes (eq. (C8a)–(C8c) of docs/controllers.md), and one cycle out and back
(:class:`OutBack`, the motion of the paper's experiment, docs/reproduction.md §9):

.. math::

    \text{step:}\quad \theta_d = \theta_f, \qquad
    \text{quintic:}\quad \theta_d = \theta_f\,(10\sigma^3 - 15\sigma^4 + 6\sigma^5),\ \sigma = \min(t/T, 1),

    \text{filtered (order } n\text{):}\quad \theta_d = \theta_f\Big(1 - e^{-t/T}\sum_{k=0}^{n-1}\frac{(t/T)^k}{k!}\Big),

the last one the step response of :math:`1/(Ts + 1)^n`; with :math:`q(\sigma) = 10\sigma^3 -
15\sigma^4 + 6\sigma^5`,

.. math::

    \text{out and back:}\quad \theta_d = A\,\big(q(\sigma_1) - q(\sigma_2)\big),\quad
    \sigma_1 = \mathrm{clip}(t/T_o, 0, 1),\ \sigma_2 = \mathrm{clip}((t - T_o - T_h)/T_b, 0, 1),

out to A in :math:`T_o`, a hold of :math:`T_h`, back to 0 in :math:`T_b`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmodal.controllers.backend import CASADI, NUMPY
from flexmodal.params import check_count, check_finite, check_positive

__all__ = [
    "OUTBACK_FORM",
    "REFERENCE_KINDS",
    "Filtered",
    "OutBack",
    "Quintic",
    "Step",
    "as_reference",
    "filtered",
    "out_and_back",
    "parse_outback",
    "parse_reference",
    "quintic",
    "step",
]

#: The shapes accepted by :func:`parse_reference` (``flexmodal reproduce --reference``): set-points
#: to a given final angle. The out-and-back cycle has its own string form, :func:`parse_outback`.
REFERENCE_KINDS = ("step", "quintic", "filtered")
#: The string form of :class:`OutBack` (``flexmodal reproduce --experiment --reference``).
OUTBACK_FORM = "outback:A,T_out,T_hold,T_back"


def _t(t) -> np.ndarray:
    return np.asarray(t, dtype=float)


@dataclass(frozen=True)
class Step:
    r"""A constant set-point reached at t = 0: :math:`\\theta_d = \\theta_f`, both derivatives zero."""

    final: float

    def __post_init__(self):
        object.__setattr__(self, "final", check_finite("theta_d", self.final))

    settle_time = 0.0
    transition_time = 0.0

    def __call__(self, t):
        t = _t(t)
        z = np.zeros_like(t)
        return z + self.final, z, z.copy()

    def symbolic(self, t):
        """(theta_d, theta_d_t, theta_d_tt) as casadi expressions of t."""
        return self.final + 0.0 * t, 0.0 * t, 0.0 * t

    def describe(self) -> str:
        return f"step to {self.final:g} rad"


@dataclass(frozen=True)
class Quintic:
    """Rest-to-rest quintic from 0 to ``final`` over ``duration`` seconds (eq. (C8b)); zero velocity
    and acceleration at both ends.
    """

    final: float
    duration: float

    def __post_init__(self):
        object.__setattr__(self, "final", check_finite("theta_d", self.final))
        object.__setattr__(self, "duration", check_positive("duration", self.duration))

    @property
    def settle_time(self) -> float:
        return self.duration

    @property
    def transition_time(self) -> float:
        return self.duration

    def __call__(self, t):
        return self._shape(_t(t), NUMPY)

    def symbolic(self, t):
        """(theta_d, theta_d_t, theta_d_tt) as casadi expressions of t."""
        return self._shape(t, CASADI)

    def _shape(self, t, xp):
        T = self.duration
        s = xp.clip(t / T, 0.0, 1.0)
        inside = xp.logical_and(t > 0, t < T)
        th = self.final * s**3 * (10 - 15 * s + 6 * s**2)
        th_t = xp.where(inside, self.final * 30 * s**2 * (1 - s) ** 2 / T, 0.0)
        th_tt = xp.where(inside, self.final * 60 * s * (1 - s) * (1 - 2 * s) / T**2, 0.0)
        return th, th_t, th_tt

    def describe(self) -> str:
        return f"quintic to {self.final:g} rad over {self.duration:g} s"


@dataclass(frozen=True)
class Filtered:
    r"""Step through the filter :math:`1/(T s + 1)^n` (eq. (C8c)); ``order`` >= 2 keeps
    :math:`\\dot\\theta_d` continuous at t = 0.
    """

    final: float
    time_constant: float
    order: int = 2

    def __post_init__(self):
        object.__setattr__(self, "final", check_finite("theta_d", self.final))
        object.__setattr__(self, "time_constant", check_positive("time_constant", self.time_constant))
        object.__setattr__(self, "order", check_count("order", self.order, 2))

    settle_time = math.inf

    @property
    def transition_time(self) -> float:
        return self.time_constant

    def __call__(self, t):
        return self._shape(_t(t), NUMPY)

    def symbolic(self, t):
        """(theta_d, theta_d_t, theta_d_tt) as casadi expressions of t."""
        return self._shape(t, CASADI)

    def _shape(self, t, xp):
        T, n = self.time_constant, self.order
        x = xp.maximum(t, 0.0) / T
        e = xp.exp(-x)
        partial = sum(x**k / math.factorial(k) for k in range(n))
        th = self.final * (1.0 - e * partial)
        # d/dt of 1 - e^{-x} sum_{k<n} x^k/k! is e^{-x} x^{n-1} / ((n-1)! T)
        th_t = self.final * e * x ** (n - 1) / (math.factorial(n - 1) * T)
        th_tt = self.final * e * x ** (n - 2) * ((n - 1) - x) / (math.factorial(n - 1) * T**2)
        pre = t < 0
        return xp.where(pre, 0.0, th), xp.where(pre, 0.0, th_t), xp.where(pre, 0.0, th_tt)

    def describe(self) -> str:
        return f"step to {self.final:g} rad through 1/({self.time_constant:g} s + 1)^{self.order}"


class _Scalar:
    """The one operation :class:`OutBack` needs, on floats."""

    @staticmethod
    def clip(x, lo, hi):
        return min(max(x, lo), hi)


_SCALAR = _Scalar()


def _q(s, xp):
    """The quintic q(s) = 10s³ − 15s⁴ + 6s⁵ and its first two derivatives in s."""
    return s**3 * (10 - 15 * s + 6 * s**2), 30 * s**2 * (1 - s) ** 2, 60 * s * (1 - s) * (1 - 2 * s)


@dataclass(frozen=True)
class OutBack:
    r"""One cycle out and back: from rest at 0 to ``amplitude`` in ``out`` seconds, held for
    ``hold`` seconds, back to 0 in ``back`` seconds, each leg a rest-to-rest quintic (eq. (C8b));
    velocity and acceleration are zero at 0 and at both ends of every leg.

    Parameters
    ----------
    amplitude : float
        A [rad], the angle of the far end (nonzero).
    out, back : float
        Durations of the two legs [s], > 0.
    hold : float
        Time at A between the legs [s], >= 0.

    Notes
    -----
    ``final`` is 0 (the set-point it comes back to: linearizations and closed-loop poles are taken
    there), ``settle_time`` is ``out + hold + back`` and ``transition_time`` the shorter leg.
    """

    amplitude: float
    out: float
    hold: float
    back: float

    def __post_init__(self):
        a = check_finite("amplitude", self.amplitude)
        if a == 0:
            raise ValueError("amplitude must be nonzero (an out-and-back of 0 rad does not move)")
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "out", check_positive("out", self.out))
        object.__setattr__(self, "hold", check_positive("hold", self.hold, allow_zero=True))
        object.__setattr__(self, "back", check_positive("back", self.back))

    final = 0.0

    @property
    def settle_time(self) -> float:
        return self.out + self.hold + self.back

    @property
    def transition_time(self) -> float:
        return min(self.out, self.back)

    @property
    def back_start(self) -> float:
        """When the back leg starts [s]: ``out + hold``."""
        return self.out + self.hold

    def __call__(self, t):
        if np.ndim(t) == 0:  # one instant (a sampled loop asks once per sample): plain floats
            return tuple(np.float64(v) for v in self._shape(float(t), _SCALAR))
        return self._shape(_t(t), NUMPY)

    def symbolic(self, t):
        """(theta_d, theta_d_t, theta_d_tt) as casadi expressions of t."""
        return self._shape(t, CASADI)

    def _shape(self, t, xp):
        # q' and q'' vanish at s = 0 and 1, so the clipped forms need no masks
        q1, d1, dd1 = _q(xp.clip(t / self.out, 0.0, 1.0), xp)
        q2, d2, dd2 = _q(xp.clip((t - self.back_start) / self.back, 0.0, 1.0), xp)
        A = self.amplitude
        th = A * (q1 - q2)
        th_t = A * (d1 / self.out - d2 / self.back)
        th_tt = A * (dd1 / self.out**2 - dd2 / self.back**2)
        return th, th_t, th_tt

    def describe(self) -> str:
        return (
            f"out and back: 0 to {self.amplitude:g} rad in {self.out:g} s, hold {self.hold:g} s, back to 0 in "
            f"{self.back:g} s (quintic legs)"
        )


def step(final: float) -> Step:
    """A step to ``final`` [rad] at t = 0 (today's default reading of the paper)."""
    return Step(final)


def quintic(final: float, duration: float) -> Quintic:
    """A rest-to-rest quintic to ``final`` [rad] over ``duration`` [s]."""
    return Quintic(final, duration)


def filtered(final: float, time_constant: float, order: int = 2) -> Filtered:
    """A step to ``final`` [rad] through ``1/(time_constant s + 1)^order``."""
    return Filtered(final, time_constant, order)


def out_and_back(amplitude: float, out: float, hold: float, back: float) -> OutBack:
    """0 to ``amplitude`` [rad] in ``out`` [s], held ``hold`` [s], back to 0 in ``back`` [s]."""
    return OutBack(amplitude, out, hold, back)


def as_reference(theta_d):
    """A float becomes :class:`Step`; an object with ``final`` and ``__call__`` is returned as is."""
    if isinstance(theta_d, (Step, Quintic, Filtered, OutBack)):
        return theta_d
    if callable(theta_d) and hasattr(theta_d, "final"):
        check_finite("theta_d.final", theta_d.final)
        return theta_d
    if callable(theta_d):
        raise ValueError(
            "a reference trajectory must give (theta_d, theta_d_t, theta_d_tt) at t and have a "
            "'final' set-point; use flexmodal.reference.step/quintic/filtered/out_and_back"
        )
    return Step(theta_d)


def parse_reference(text: str, final: float):
    """``"step"``, ``"quintic:T"`` or ``"filtered:T"`` (T in seconds) to a reference to ``final``.

    The out-and-back cycle is not a set-point to ``final``: its string form is read by
    :func:`parse_outback`.
    """
    if not isinstance(text, str):
        raise ValueError(f"reference must be 'step', 'quintic:T' or 'filtered:T', got {text!r}")
    kind, _, arg = text.strip().partition(":")
    if kind == "outback":
        raise ValueError(
            f"reference must be 'step', 'quintic:T' or 'filtered:T', got {text!r}: an out-and-back cycle "
            f"({OUTBACK_FORM!r}) returns to 0, it is not a set-point to {final:g} rad (read it with parse_outback)"
        )
    if kind not in REFERENCE_KINDS:
        raise ValueError(f"reference must be 'step', 'quintic:T' or 'filtered:T', got {text!r}")
    if kind == "step":
        if arg:
            raise ValueError(f"reference 'step' takes no duration, got {text!r}")
        return Step(final)
    try:
        T = float(arg)
    except ValueError:
        raise ValueError(f"reference {text!r}: the duration after ':' must be a number of seconds") from None
    return Quintic(final, T) if kind == "quintic" else Filtered(final, T)


def parse_outback(text: str) -> OutBack:
    """``"outback:A,T_out,T_hold,T_back"`` (A in rad, the times in s) to an :class:`OutBack`."""
    if not isinstance(text, str) or text.strip().partition(":")[0] != "outback":
        raise ValueError(f"an out-and-back reference is {OUTBACK_FORM!r}, got {text!r}")
    parts = text.strip().partition(":")[2].split(",")
    if len(parts) != 4:
        raise ValueError(f"reference {text!r}: give four numbers, {OUTBACK_FORM!r}")
    try:
        a, t_out, t_hold, t_back = (float(v) for v in parts)
    except ValueError:
        raise ValueError(
            f"reference {text!r}: A, T_out, T_hold and T_back must be numbers ({OUTBACK_FORM!r})"
        ) from None
    return OutBack(a, t_out, t_hold, t_back)
