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

The three shapes here also have ``symbolic(t)``: the same triple as casadi expressions of a
symbol ``t`` (the same formulas, on the casadi backend of :mod:`flexmodal.controllers.backend`),
so that the adaptive integrator can evaluate the whole step in one compiled function
(docs/simulation.md §3); a reference without it runs on the numpy path.

Three shapes (eq. (C8a)–(C8c) of docs/controllers.md):

.. math::

    \text{step:}\quad \theta_d = \theta_f, \qquad
    \text{quintic:}\quad \theta_d = \theta_f\,(10\sigma^3 - 15\sigma^4 + 6\sigma^5),\ \sigma = \min(t/T, 1),

    \text{filtered (order } n\text{):}\quad \theta_d = \theta_f\Big(1 - e^{-t/T}\sum_{k=0}^{n-1}\frac{(t/T)^k}{k!}\Big),

the last one the step response of :math:`1/(Ts + 1)^n`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexmodal.controllers.backend import CASADI, NUMPY
from flexmodal.params import check_count, check_finite, check_positive

__all__ = [
    "REFERENCE_KINDS",
    "Filtered",
    "Quintic",
    "Step",
    "as_reference",
    "filtered",
    "parse_reference",
    "quintic",
    "step",
]

#: The shapes accepted by :func:`parse_reference` (``flexmodal reproduce --reference``).
REFERENCE_KINDS = ("step", "quintic", "filtered")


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


def step(final: float) -> Step:
    """A step to ``final`` [rad] at t = 0 (today's default reading of the paper)."""
    return Step(final)


def quintic(final: float, duration: float) -> Quintic:
    """A rest-to-rest quintic to ``final`` [rad] over ``duration`` [s]."""
    return Quintic(final, duration)


def filtered(final: float, time_constant: float, order: int = 2) -> Filtered:
    """A step to ``final`` [rad] through ``1/(time_constant s + 1)^order``."""
    return Filtered(final, time_constant, order)


def as_reference(theta_d):
    """A float becomes :class:`Step`; an object with ``final`` and ``__call__`` is returned as is."""
    if isinstance(theta_d, (Step, Quintic, Filtered)):
        return theta_d
    if callable(theta_d) and hasattr(theta_d, "final"):
        check_finite("theta_d.final", theta_d.final)
        return theta_d
    if callable(theta_d):
        raise ValueError(
            "a reference trajectory must give (theta_d, theta_d_t, theta_d_tt) at t and have a "
            "'final' set-point; use flexmodal.reference.step/quintic/filtered"
        )
    return Step(theta_d)


def parse_reference(text: str, final: float):
    """``"step"``, ``"quintic:T"`` or ``"filtered:T"`` (T in seconds) to a reference to ``final``."""
    if not isinstance(text, str):
        raise ValueError(f"reference must be 'step', 'quintic:T' or 'filtered:T', got {text!r}")
    kind, _, arg = text.strip().partition(":")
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
