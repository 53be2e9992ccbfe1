r"""flexmodal models and closed loops as python-control I/O systems.

:func:`to_iosystem` hands a model, or a model closed with a flexmodal law, to python-control
(``input_output_response``, ``interconnect``, ``find_eqpt``, ``linearize``); the law alone is
``controller.to_iosystem(model)`` (flexmodal/controllers/base.py). The equations are the
engine's own (docs/simulation.md §2): the plant is the model's first-order form

.. math::  \dot x = Ax + Bu, \qquad y = Cx + Du, \qquad u = (\tau, F, p_1, p_2),

and the closed loop is :class:`flexmodal.ClosedLoop`'s :math:`\dot z = f(z, d)` with
:math:`z = (x, [w], \xi)` and :math:`d = (p_1, p_2)`, evaluated by the same code as
:func:`flexmodal.simulate`, the tip-rate fold included. A moving reference
(:mod:`flexmodal.reference`) is carried as ``simulate`` carries it: the linear part's reference
term :math:`-G(r(t) - r_f)` as a shift of :math:`d` (:meth:`ClosedLoop.reference_shift`), and
:math:`\theta_d, \dot\theta_d, \ddot\theta_d` at time t for the law's nonlinear part (the keys of
``flexmodal.controllers.base.REFERENCE_RATE_SIGNALS``). Bounded controller states (the payload
estimate of AdaptiveBoundary) use the continuous projection of
:mod:`flexmodal.controllers.projection` (the limit of the engine's clip-after-step).

Plant and law can also be connected in python-control (``control.interconnect([plant, law])``
connects them by signal name), except where the fold is needed: a law that feeds back the
tip-shear rate on a force-balance tip shear (``tip_shear="flux"``, the default of FD and FE) has no
separate law system, and ``controller.to_iosystem`` raises ``ValueError`` saying so.
"""

from __future__ import annotations

import numpy as np

from flexmodal.controllers.base import REFERENCE_RATE_SIGNALS, Controller
from flexmodal.controllers.projection import projected_rate
from flexmodal.deferred import deferred
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.run import MAX_THETA_D
from flexmodal.params import check_model, check_range
from flexmodal.reference import as_reference
from flexmodal.system import INPUTS

control = deferred("control")  # python-control: imported on first use (flexmodal.deferred)

__all__ = ["closed_loop_state_names", "to_iosystem"]

#: Name of the folded tip-force state w = F + p2 (+ kappa (tau + p1)) in a closed loop's states.
FOLD_STATE = "w_tip"

#: Set-point [rad] of an exported closed loop when ``theta_d`` is not given.
DEFAULT_THETA_D = 0.5

#: Outputs a closed loop under a moving reference adds after ``tau, F``: the reference and the
#: rates its laws read (flexmodal.controllers.base.REFERENCE_RATE_SIGNALS).
REFERENCE_OUTPUTS = ("theta_d", *REFERENCE_RATE_SIGNALS)


def closed_loop_state_names(cl: ClosedLoop) -> list:
    """Names of the closed-loop state z = (x, [w], xi): the model's states, ``w_tip`` if folded,
    then the controller's states.
    """
    if not isinstance(cl, ClosedLoop):
        raise TypeError(f"cl must be a flexmodal ClosedLoop, got {type(cl).__name__}")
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

    return control.nlsys(
        updfcn,
        outfcn,
        inputs=list(INPUTS),
        outputs=list(fo.output_names),
        states=list(fo.state_names),
        name=name or fo.name,
    )


def _closed_loop(model, controller, theta_d, name):
    cl = ClosedLoop(model, controller, theta_d)
    bounds = controller.state_bounds(cl.p)
    outputs = list(cl.names) + (["lxxx_L_t"] if cl.folded else []) + ["tau", "F"]
    n_out = len(outputs)
    i = cl.i_xi
    moving = cl.moving

    def drive(t, d):
        # as flexmodal.simulate drives a moving reference: the linear part's reference term is a
        # shift of the disturbance (tau enters like p1, F like p2), and the time lets the
        # nonlinear part read theta_d, theta_d_t, theta_d_tt (ClosedLoop.evaluate)
        if not moving:
            return d
        du = cl.reference_shift(t)
        return np.array([d[0] + du[0], d[1] + du[1], t], dtype=float)

    def updfcn(t, z, d, params):
        zdot = cl.rhs(z, drive(t, d))
        if bounds is not None:
            zdot[i:] = projected_rate(z[i:], zdot[i:], bounds)
        return zdot

    def outfcn(t, z, d, params):
        sig = cl.evaluate(z, drive(t, d))[1]
        y = np.array([sig[nm] for nm in outputs], dtype=float)
        if not moving:
            return y
        y[n_out - 2 : n_out] += cl.reference_shift(t)  # the inputs the plant receives
        return np.concatenate([y, cl.reference(float(t))])

    return control.nlsys(
        updfcn,
        outfcn,
        inputs=["p1", "p2"],
        outputs=outputs + (list(REFERENCE_OUTPUTS) if moving else []),
        states=closed_loop_state_names(cl),
        name=name or f"{cl.fo.name}+{type(controller).__name__}",
    )


def to_iosystem(model, controller: Controller | None = None, theta_d=None, name: str | None = None):
    r"""A flexmodal model, or a closed loop, as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    model : SecondOrderSystem or FirstOrderSystem
        Any flexmodal model.
    controller : flexmodal.controllers.Controller, optional
        Without: the open-loop plant. With: the closed loop tracking ``theta_d``.
    theta_d : float or reference, optional
        Hub set-point [rad], |theta_d| <= 1e6 (default 0.5), or a moving reference of
        :mod:`flexmodal.reference` (``quintic``, ``filtered``, or any object with ``final`` and
        ``__call__(t) -> (theta_d, theta_d_t, theta_d_tt)``), carried inside the closed loop as
        :func:`flexmodal.simulate` carries it. Only with a controller (the plant alone has no
        reference; the law alone takes it as an input).
    name : str, optional
        System name (default: the model's name, with ``+<Controller>`` for a closed loop).

    Returns
    -------
    control.NonlinearIOSystem
        *Plant*: inputs ``tau, F, p1, p2``, outputs the model's measurements, states the
        model's state names; :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du`.
        *Closed loop*: inputs ``p1, p2``; outputs every measurement (a folded model's
        ``lxxx_L_t`` included) and ``tau, F`` (the inputs the plant receives), then, under a
        moving reference, ``theta_d, theta_d_t, theta_d_tt``; states
        :func:`closed_loop_state_names`. Its right-hand side is ``ClosedLoop(model, controller,
        theta_d).rhs`` (the same function :func:`flexmodal.simulate` integrates, the tip-rate
        fold included, docs/simulation.md §2), a moving reference entering as in ``simulate``:
        its linear-part term as a shift of the disturbance (``ClosedLoop.reference_shift``),
        the reference and its rates read by the law's nonlinear part at time t. Its rest point
        (at the final set-point) is ``ClosedLoop.equilibrium()``, and the initial state of a
        run from rest is ``ClosedLoop.initial_state()``.

    Raises
    ------
    TypeError
        ``model`` not a flexmodal model, ``controller`` not a Controller, ``name`` not a string.
    ValueError
        A set-point outside [-1e6, 1e6] rad or not finite, a ``theta_d`` given without a
        controller, or as :class:`flexmodal.ClosedLoop` (a law reading
        a measurement the model lacks).
    """
    check_model(model)
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a string or None, got {type(name).__name__}")
    if controller is None:
        if theta_d is not None:
            raise ValueError("theta_d is the closed loop's reference: give a controller, or leave theta_d out")
        return _plant(model, name)
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a flexmodal Controller or None, got {type(controller).__name__}")
    theta_d = DEFAULT_THETA_D if theta_d is None else theta_d
    check_range("theta_d", as_reference(theta_d).final, -MAX_THETA_D, MAX_THETA_D)
    return _closed_loop(model, controller, theta_d, name)
