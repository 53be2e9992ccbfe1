r"""flexmodal models and closed loops as python-control I/O systems.

:func:`to_iosystem` hands a model, or a model closed with a flexmodal law, to python-control
(``input_output_response``, ``interconnect``, ``find_eqpt``, ``linearize``); the law alone is
``controller.to_iosystem(model)`` (flexmodal/controllers/base.py). The equations are the
engine's own (docs/simulation.md §2): the plant is the model's first-order form

.. math::  \dot x = Ax + Bu, \qquad y = Cx + Du, \qquad u = (\tau, F, p_1, p_2),

and the closed loop is :class:`flexmodal.ClosedLoop`'s :math:`\dot z = f(z, d)` with
:math:`z = (x, [w], \xi)` and :math:`d = (p_1, p_2)`, evaluated by the same code as
:func:`flexmodal.simulate`, the tip-rate fold included. Bounded controller states (the payload
estimate of AdaptiveBoundary) use the continuous projection of
:mod:`flexmodal.controllers.projection` (the limit of the engine's clip-after-step).

Plant and law can also be connected in python-control (``control.interconnect([plant, law])``
connects them by signal name), except where the fold is needed: a law that feeds back the
tip-shear rate on a force-balance tip shear (consistent FE, ``tip_shear="flux"``) has no
separate law system, and ``controller.to_iosystem`` raises ``ValueError`` saying so.
"""

from __future__ import annotations

import numpy as np

from flexmodal.deferred import deferred
from flexmodal.controllers.base import Controller
from flexmodal.controllers.projection import projected_rate
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.system import INPUTS

control = deferred("control")  # python-control: imported on first use (flexmodal.deferred)

__all__ = ["to_iosystem", "closed_loop_state_names"]

#: Name of the folded tip-force state w = F + p2 (+ kappa (tau + p1)) in a closed loop's states.
FOLD_STATE = "w_tip"


def closed_loop_state_names(cl: ClosedLoop) -> list:
    """Names of the closed-loop state z = (x, [w], xi): the model's states, ``w_tip`` if folded,
    then the controller's states."""
    names = list(cl.fo.state_names)
    if cl.folded:
        names.append(FOLD_STATE)
    return names + list(cl.controller.state_names)


def _plant(model, name):
    fo = model.first_order()
    A, B, C, D = fo.A, fo.B, fo.C, fo.D

    def updfcn(t, x, u, params):
        return A @ x + B @ u

    def outfcn(t, x, u, params):
        return C @ x + D @ u

    return control.nlsys(updfcn, outfcn, inputs=list(INPUTS), outputs=list(fo.output_names),
                         states=list(fo.state_names), name=name or fo.name)


def _closed_loop(model, controller, theta_d, name):
    cl = ClosedLoop(model, controller, theta_d)
    bounds = controller.state_bounds(cl.p)
    outputs = list(cl.names) + (["lxxx_L_t"] if cl.folded else []) + ["tau", "F"]
    i = cl.i_xi

    def updfcn(t, z, d, params):
        zdot = cl.rhs(z, d)
        if bounds is not None:
            zdot[i:] = projected_rate(z[i:], zdot[i:], bounds)
        return zdot

    def outfcn(t, z, d, params):
        sig = cl.evaluate(z, d)[1]
        return np.array([sig[nm] for nm in outputs], dtype=float)

    return control.nlsys(updfcn, outfcn, inputs=["p1", "p2"], outputs=outputs,
                         states=closed_loop_state_names(cl),
                         name=name or f"{cl.fo.name}+{type(controller).__name__}")


def to_iosystem(model, controller: Controller | None = None, theta_d: float = 0.5, name: str | None = None):
    r"""A flexmodal model, or a closed loop, as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    model : SecondOrderSystem or FirstOrderSystem
        Any flexmodal model.
    controller : flexmodal.controllers.Controller, optional
        Without: the open-loop plant. With: the closed loop at the set-point ``theta_d``.
    theta_d : float
        Hub set-point [rad] of the closed loop (ignored without a controller; the law alone
        takes it as an input).
    name : str, optional
        System name (default: the model's name, with ``+<Controller>`` for a closed loop).

    Returns
    -------
    control.NonlinearIOSystem
        *Plant*: inputs ``tau, F, p1, p2``, outputs the model's measurements, states the
        model's state names; :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du`.
        *Closed loop*: inputs ``p1, p2``; outputs every measurement (a folded model's
        ``lxxx_L_t`` included) and ``tau, F``; states :func:`closed_loop_state_names`. Its
        right-hand side is ``ClosedLoop(model, controller, theta_d).rhs`` (the same function
        :func:`flexmodal.simulate` integrates, the tip-rate fold included, docs/simulation.md
        §2); its rest point is ``ClosedLoop.equilibrium()``, and the initial state of a run
        from rest is ``ClosedLoop.initial_state()``.

    Raises
    ------
    TypeError, ValueError
        As :class:`flexmodal.ClosedLoop` (a law reading a measurement the model lacks).
    """
    if controller is None:
        return _plant(model, name)
    return _closed_loop(model, controller, theta_d, name)
