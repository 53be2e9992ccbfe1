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

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from flexmodal.controllers.backend import NUMPY
from flexmodal.controllers.projection import projected_rate
from flexmodal.deferred import deferred
from flexmodal.params import Manipulator, check_bool, check_positive

control = deferred("control")  # python-control: imported on first use (flexmodal.deferred)

__all__ = ["REFERENCE_RATE_SIGNALS", "Controller", "OpenLoop", "reference_rates", "references"]

#: Keys under which the engine passes a moving reference's rates to the laws' nonlinear parts,
#: in the signal dict ``y`` (absent for a constant set-point; docs/controllers.md (C8)).
REFERENCE_RATE_SIGNALS = ("theta_d_t", "theta_d_tt")


def reference_rates(y) -> tuple:
    """(theta_d_t, theta_d_tt) [rad/s, rad/s^2] of the reference, from the signal dict ``y``;
    zero for a constant set-point.
    """
    return y.get("theta_d_t", 0.0), y.get("theta_d_tt", 0.0)


def references(p: Manipulator, theta_d, theta_d_t=0.0) -> dict:
    """Set-point of each measurement for a hub angle theta_d moving at theta_d_t (rigid rotation;
    at rest for a constant set-point); arrays give the set-points at several times.
    """
    return {"theta": theta_d, "theta_t": theta_d_t, "lL": p.L * theta_d, "lL_t": p.L * theta_d_t}


@dataclass(frozen=True)
class Controller(ABC):
    """Base class of every law.

    A law must define :meth:`gains` (its linear part; ``{}`` if it has none). A law with states
    (a non-empty ``state_names``) must also define its state equation, :meth:`nl_state_derivative`
    or :meth:`nl_all`; a law that is refused this is a ``TypeError`` when it is built.
    """

    @abstractmethod
    def gains(self, p: Manipulator) -> dict:
        """Linear gains {(input, signal): value} with input in ("tau", "F")."""

    def __init_subclass__(cls, **kwargs):
        # every law's own __post_init__ (which sets state_names) is followed by the hooks' check
        super().__init_subclass__(**kwargs)
        post = cls.__dict__.get("__post_init__")
        if post is None:
            return

        def checked(self, *args, _post=post):
            _post(self, *args)
            self._check_hooks()

        cls.__post_init__ = checked  # type: ignore[attr-defined]  # the dataclass hook, defined by laws

    def _check_hooks(self) -> None:
        """Refuse a law with states but no state equation (run after each ``__post_init__``)."""
        cls = type(self)
        own = cls.nl_state_derivative is not Controller.nl_state_derivative or cls.nl_all is not Controller.nl_all
        if self.state_names and not own:
            raise TypeError(
                f"{cls.__name__} has states {self.state_names[:3]}... but defines neither nl_state_derivative "
                "nor nl_all: a law with states must give their equation"
            )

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
        """D xi/dt; ``y`` also holds ``lxxx_L_t`` when the law asked for it."""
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

    def to_iosystem(self, model, name=None):
        r"""The law alone as a ``control.NonlinearIOSystem`` (docs/controllers.md, python-control).

        .. math::

            (\tau, F) = G\,(y - y_d(\theta_d)) + u_{nl}(\xi, y) + (0,\; c\,l_{xxxt}(L)), \qquad
            \dot\xi = g(\xi, y)

        (the controller equation of flexmodal/controllers/base.py), with the projection of
        :mod:`flexmodal.controllers.projection` on bounded states.

        Parameters
        ----------
        model : SecondOrderSystem, FirstOrderSystem or Manipulator
            The plant the law is designed for: its parameters set the gains that depend on
            them (the payload mass of the tip-rate term) and, for a model, the law's inputs are
            checked against its measurements.
        name : str, optional
            System name (default: the class name).

        Returns
        -------
        control.NonlinearIOSystem
            Inputs: the measurements the law reads (:meth:`reads`, sorted) and ``theta_d``;
            outputs ``tau, F``; states :attr:`state_names` (none for a linear law), starting
            from :meth:`initial_state`.

        Raises
        ------
        ValueError
            If the law reads a measurement the model does not have. A law feeding back the
            tip-shear rate on a model whose tip shear is the payload's force balance (consistent
            FE, ``tip_shear="flux"``) has no separate form: its rate involves the input's
            derivative, and only the closed loop folds it (docs/simulation.md §2); use
            ``flexmodal.to_iosystem(model, controller)`` there.
        """
        p = model if isinstance(model, Manipulator) else model.first_order().p
        reads = self.reads(p)
        if not isinstance(model, Manipulator):
            have = model.first_order().output_names
            missing = [s for s in reads if s not in have]
            if missing:
                hint = (
                    " (a force-balance tip shear has no rate: the tip-rate fold exists only for the closed "
                    "loop, docs/simulation.md §2; use flexmodal.to_iosystem(model, controller))"
                    if "lxxx_L_t" in missing
                    else ""
                )
                raise ValueError(
                    f"{type(self).__name__} reads {missing}, which model {model.first_order().name!r} "
                    f"does not measure{hint}"
                )
        gains = list(self.gains(p).items())
        nl, nx, rate = self.nl_reads(), self.n_states, self.nonlinear_tip_rate
        bounds = self.state_bounds(p)

        def signals(u):
            return dict(zip(reads, u[:-1], strict=True)), float(u[-1])

        def outfcn(t, xi, u, params):
            y, th = signals(u)
            ref = references(p, th)
            out = [0.0, 0.0]
            for (inp, sig), g in gains:
                out[("tau", "F").index(inp)] += g * (y[sig] - ref.get(sig, 0.0))
            tau_nl, F_nl, c_nl = self.nl_output(list(xi), {s: y[s] for s in nl}, th, p, NUMPY)
            return np.array([out[0] + tau_nl, out[1] + F_nl + (c_nl * y["lxxx_L_t"] if rate else 0.0)])

        def updfcn(t, xi, u, params):
            y, th = signals(u)
            return projected_rate(xi, self.nl_state_derivative(list(xi), {s: y[s] for s in nl}, th, p, NUMPY), bounds)

        states = {"states": list(self.state_names)} if nx else {}
        return control.nlsys(
            updfcn if nx else None,
            outfcn,
            inputs=list(reads) + ["theta_d"],
            outputs=["tau", "F"],
            name=name or type(self).__name__,
            **states,
        )

    def describe(self) -> dict:
        """Name and parameters, for result metadata."""
        d: dict[str, object] = {"controller": type(self).__name__}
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


@dataclass(frozen=True)
class OpenLoop(Controller):
    r"""No control: :math:`\tau = F = 0` (the free motion, and the law of open-loop runs)."""

    law = "open-loop"

    def gains(self, p: Manipulator) -> dict:
        """None."""
        return {}
