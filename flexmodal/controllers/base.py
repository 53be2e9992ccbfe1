r"""The controller interface: a linear part (gains on named measurements) and an optional
nonlinear/adaptive part with its own states.

A law is

.. math::

    u = (\tau, F) = G\,(y - y_d) + u_{nl}(\xi, y) + (0,\; c(\xi)\, l_{xxxt}(L)), \qquad
    \dot\xi = g(\xi, y)

where :math:`y_d` is the reference of each signal (theta_d for ``theta``, L theta_d for ``lL``,
zero otherwise). The tip-rate term :math:`c\,l_{xxxt}(L)` is declared separately (gain
``("F", "lxxx_L_t")`` or :meth:`Controller.tip_rate_gain`) because on a model whose tip shear is
the payload's force balance the simulation engine folds it into the closed loop
(docs/simulation.md §2); controllers never branch on the model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexmodal.params import Manipulator, check_bool, check_positive
from flexmodal.controllers.backend import NUMPY

__all__ = ["Controller", "references"]


def references(p: Manipulator, theta_d: float) -> dict:
    """Set-point of each measurement for a constant hub angle theta_d (rigid rotation, at rest)."""
    return {"theta": theta_d, "lL": p.L * theta_d}


@dataclass(frozen=True)
class Controller:
    """Base class. Subclasses set ``gains`` and, if they have states, override the nonlinear hooks."""

    def gains(self, p: Manipulator) -> dict:
        """Linear gains {(input, signal): value} with input in ("tau", "F")."""
        return {}

    # --- nonlinear / adaptive part ---------------------------------------------------------
    state_names: tuple = field(default=(), init=False)

    def nl_reads(self) -> tuple:
        """Signals the nonlinear part reads (besides its own states)."""
        return ()

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def is_linear(self) -> bool:
        return self.n_states == 0 and not self.nl_reads()

    def initial_state(self, p: Manipulator, theta_d: float) -> np.ndarray:
        return np.zeros(self.n_states)

    def equilibrium_state(self, p: Manipulator, theta_d: float) -> np.ndarray:
        """Controller states at the closed loop's rest point (for linearization)."""
        return self.initial_state(p, theta_d)

    def nl_output(self, xi, y: dict, theta_d, p: Manipulator, xp=NUMPY):
        """(tau_nl, F_nl, c_nl): nonlinear inputs and the state-dependent tip-rate gain."""
        return 0.0, 0.0, 0.0

    def nl_state_derivative(self, xi, y: dict, theta_d, p: Manipulator, xp=NUMPY):
        """d xi/dt; ``y`` also holds ``lxxx_L_t`` when the law asked for it."""
        return xp.stack([]) if self.n_states else None

    def nl_all(self, xi, y: dict, theta_d, p: Manipulator, xp=NUMPY):
        """(tau_nl, F_nl, c_nl, d xi/dt) in one call; laws override it to share work between the two."""
        return (*self.nl_output(xi, y, theta_d, p, xp), self.nl_state_derivative(xi, y, theta_d, p, xp))

    def state_bounds(self, p: Manipulator):
        """(lower, upper) bounds of the states, or None; the integrator projects onto them."""
        return None

    def tip_rate_gain(self, p: Manipulator) -> float:
        return self.gains(p).get(("F", "lxxx_L_t"), 0.0)

    #: True when the nonlinear part returns a state-dependent tip-rate gain c_nl (adaptive payload).
    nonlinear_tip_rate = False

    #: The law's kind: which equation of docs/controllers.md it implements ("joint-pd" (C0),
    #: "boundary-pd" (C1), "boundary-pd-rbf" (C3)-(C4), "adaptive-boundary" (C5), "rbf-nn" (C6),
    #: "observer-lqr" (C7); "custom" otherwise). Each law sets it next to its equation; results
    #: record it, and analyses that hold for one law only (the Lyapunov certificate of (C1))
    #: recognise the law by it, not by its class name. A subclass that changes the equations must
    #: set its own kind.
    law = "custom"

    def uses_tip_rate(self, p: Manipulator) -> bool:
        """Whether the law feeds back the tip-shear rate l_xxxt(L)."""
        return self.tip_rate_gain(p) != 0.0 or self.nonlinear_tip_rate

    def reads(self, p: Manipulator) -> tuple:
        """Every measurement the law needs from the model."""
        names = {s for (_, s) in self.gains(p)} | set(self.nl_reads())
        return tuple(sorted(names))

    def describe(self) -> dict:
        """Name and parameters, for result metadata."""
        d = {"controller": type(self).__name__}
        for k, v in self.__dict__.items():
            if k != "state_names":
                d[k] = v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)
        return d


#: Largest gain or rate a law accepts: beyond it the closed loop's fastest eigenvalue exceeds
#: what a double-precision step resolves (kp = 1e300 is an input error, not a stiff problem).
MAX_GAIN = 1e12


def positive(name, value, allow_zero=False):
    """A finite number in (0, MAX_GAIN] (or [0, MAX_GAIN]), else ``ValueError`` stating the range."""
    v = check_positive(name, value, allow_zero)
    if v > MAX_GAIN:
        raise ValueError(f"{name} = {value!r} exceeds {MAX_GAIN:g}: the closed loop would be too stiff to resolve")
    return v


def boolean(name, value):
    """A bool (no truthy strings: "False" is refused), else ``TypeError``."""
    return check_bool(name, value)
