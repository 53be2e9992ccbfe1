r"""What the adaptive integrators share (docs/simulation.md §3): one interface, one step-size
controller, one tolerance range, one exception.

Both adaptive methods, ``"etdrk4"`` (:class:`flexmodal.engine.etdrk4.AdaptiveETD`) and
``"trbdf2a"`` (:class:`flexmodal.engine.trbdf2a.AdaptiveTRBDF2`), are an
:class:`AdaptiveIntegrator`: built on a closed loop's affine split, they integrate with
``run(z0, t_out, progress=None)`` from ``t_out[0]`` to ``t_out[-1]`` (returning themselves) and
then evaluate any linear output on any grid within the run with ``dense(C, t_out)``. A step of
size h whose error estimate ε (in units of ``rtol``, max norm) exceeds 1 is rejected; either way
the next size is h times

.. math::  \min\bigl(4,\ \max(0.2,\ 0.9\,\varepsilon^{-1/(q+1)})\bigr)

with q the order of the method's error estimate (:class:`StepSizeController`). Every run starts
with the step :data:`DEFAULT_H0` unless told otherwise, gives up after :data:`MAX_ATTEMPTS`
attempted steps, and raises :class:`flexmodal.SimulationDiverged` for every failure (a signal
beyond 1e12, a step that collapsed, too many attempts).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from flexmodal.engine.integrate import SimulationDiverged
from flexmodal.params import check_range

__all__ = [
    "DEFAULT_H0",
    "MAX_ATTEMPTS",
    "RTOL_RANGE",
    "AdaptiveIntegrator",
    "StepSizeController",
    "check_rtol",
    "too_many_steps",
]

#: The one range of ``rtol`` for both adaptive methods: below 1e-12 the error estimates meet the
#: round-off of the stiffest closed loops (|lambda| ~ 1e6 1/s); above 0.1 they are no estimates.
RTOL_RANGE = (1e-12, 1e-1)

#: The first step tried [s] (then grown by at most 4x a step).
DEFAULT_H0 = 1e-4

#: Attempted steps (accepted and rejected) after which a run gives up.
MAX_ATTEMPTS = 400_000


def check_rtol(rtol) -> float:
    """``rtol`` as a float if it is a number in :data:`RTOL_RANGE`, else ``ValueError``/``TypeError``."""
    return check_range("rtol", rtol, *RTOL_RANGE)


def too_many_steps(method: str, t: float, h: float, limit: int = MAX_ATTEMPTS) -> SimulationDiverged:
    """The exception for a run that reached ``limit`` attempts at time ``t`` with step ``h``."""
    return SimulationDiverged(
        f"{method}: more than {limit} attempted steps by t = {t:.6g} s (the step fell to {h:.3g} s)"
    )


class StepSizeController:
    """The elementary controller both methods use: the next step is h · :meth:`factor` (ε).

    Parameters
    ----------
    order : int
        Order q of the error estimate (its local error is O(h^(q+1))): 3 for ETDRK4's, 2 for
        TR-BDF2's.
    """

    SAFETY, GROW, SHRINK = 0.9, 4.0, 0.2

    def __init__(self, order: int):
        self.exponent = -1.0 / (order + 1)

    def factor(self, err: float) -> float:
        """Step-size factor for the error ``err`` (in units of rtol) of the last attempt."""
        if err == 0.0:
            return self.GROW
        return min(self.GROW, max(self.SHRINK, self.SAFETY * err**self.exponent))


class AdaptiveIntegrator(ABC):
    """Base of the adaptive integrators (module docstring).

    Parameters
    ----------
    split : flexmodal.engine.split.AffineSplit
        The closed loop as a linear part driven by a few nonlinear signals.
    disturbance : callable
        t -> (p1, p2) (the shifted disturbance of a moving reference, ``ClosedLoop.shifted``).
    rtol : float
        Relative tolerance on every monitored signal and controller state, in :data:`RTOL_RANGE`.
    h_max : float, optional
        Largest step [s].
    modal : flexmodal.engine.modal.ModalForm, optional
        The split's modal form, where the method uses one (computed if needed and not given).
    kernel : optional
        The method's step as one compiled casadi function, or None (the numpy step).
    """

    #: The method's name (``simulate(..., method=...)``) and the order of its error estimate.
    method: str = ""
    error_order: int = 1

    def __init__(self, split, disturbance, rtol, h_max=None, modal=None, kernel=None):
        self.split, self.dist, self.kernel = split, disturbance, kernel
        self.rtol = check_rtol(rtol)
        self.h_max = None if h_max is None else float(h_max)
        self.controller = StepSizeController(self.error_order)
        self.n_rejected = 0  # rejected attempts of the last run (``n_steps``: accepted ones)

    @staticmethod
    def output_times(t_out) -> np.ndarray:
        """``t_out`` as an increasing float array of at least two times (the run's span)."""
        t = np.atleast_1d(np.asarray(t_out, dtype=float))
        if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("t_out must be at least two finite, increasing times [s]")
        return t

    @abstractmethod
    def run(self, z0, t_out, progress=None, h0=None):
        """Integrate from ``z0`` at ``t_out[0]`` to ``t_out[-1]``; returns self.

        ``progress``: called with the fraction done after each accepted step. ``h0``: the first
        step tried (default :data:`DEFAULT_H0`).
        """

    @property
    @abstractmethod
    def n_steps(self) -> int:
        """Accepted steps of the last run."""

    @abstractmethod
    def dense(self, C, t_out) -> np.ndarray:
        """Real outputs ``C w`` at the sorted times ``t_out`` within the run, shape (len(t_out), rows of C)."""
