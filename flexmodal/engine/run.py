"""Closed-loop simulation of any model with any controller (docs/simulation.md)."""

from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flexmodal.disturbances import as_disturbance
from flexmodal.engine.adaptive import DEFAULT_H0, AdaptiveIntegrator, check_rtol
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.etdrk4 import DEFAULT_RTOL, AdaptiveETD
from flexmodal.engine.integrate import (
    FIXED_STEP,
    METHODS,
    Progress,
    SimulationDiverged,
    fixed_step_method,
    integrate,
    on_grid,
)
from flexmodal.engine.kernel import step_kernel
from flexmodal.engine.lazy import LazySignals
from flexmodal.engine.modal import ModalForm
from flexmodal.engine.provenance import versions
from flexmodal.engine.result import ControllerRecord, Result
from flexmodal.engine.sampled import run_sampled
from flexmodal.engine.split import affine_split, can_split
from flexmodal.engine.trbdf2a import DEFAULT_RTOL_TRBDF2, AdaptiveTRBDF2
from flexmodal.engine.trbdf2a_kernel import trbdf2a_kernel
from flexmodal.loop import Loop
from flexmodal.params import (
    check_array,
    check_bool,
    check_choice,
    check_model,
    check_positive,
    check_range,
    check_size,
)
from flexmodal.reference import as_reference

__all__ = ["ADAPTIVE", "AdaptiveMethod", "choose_method", "modal_split", "simulate"]

_MAX_FRAMES = 801
#: Largest stored y(x, t) grid.
MAX_FIELD_POINTS = 10_001
#: Smallest output step dt [s] (and so t_final).
MIN_DT = 1e-12
#: A fixed step must sample a reference's motion (its ``transition_time``) at least this often.
MIN_STEPS_PER_TRANSITION = 4
#: Largest |theta_d| [rad]: beyond it the states exceed the divergence guard of the integrator.
MAX_THETA_D = 1e6
#: Largest stored trajectory (time steps x closed-loop states x 8 bytes).
MAX_TRAJECTORY_BYTES = 2e9


def modal_split(cl: ClosedLoop, d=(0.0, 0.0)):
    """(split, ModalForm) for ``"etdrk4"``: a law with states is split around its linearization
    at the closed loop's rest point (the forcing left is second order in the distance from it:
    3x fewer steps on the paper scenario), falling back to the plain split where that
    linearization is defective.

    Raises ValueError if neither is diagonalizable.
    """
    split = affine_split(cl)
    if cl.n_xi:
        try:
            lin = split.linearized(cl.equilibrium(), d)
            return lin, ModalForm(lin)
        except ValueError:
            pass
    return split, ModalForm(split)


def choose_method(cl: ClosedLoop):
    """The method ``"auto"`` runs on ``cl``, and the modal split it needs (or None).

    ``"etdrk4"`` (adaptive, exponential, fourth order) wherever the closed loop splits into a
    diagonalizable linear part and a low-rank, non-stiff nonlinearity: every law but the
    adaptive payload estimate, on every model. Otherwise the fixed-step methods of before:
    ``"exact"`` for a linear law whose linear part is defective (the open loop's rigid mode),
    ``"trbdf2a"`` (adaptive TR-BDF2 on the split) for a state-dependent gain on the stiff tip-shear
    rate (AdaptiveBoundary: its m_hat l_xxxt(L) is stiff and explicit in "etdrk4", which then needs
    ~1e4 steps a second), ``"trbdf2"`` for that law on a folded model, ``"etd2"`` for the rest.
    """
    if can_split(cl) and not cl.controller.nonlinear_tip_rate:
        try:
            return "etdrk4", modal_split(cl)
        except ValueError:
            pass
    if can_split(cl) and cl.controller.nonlinear_tip_rate:
        return "trbdf2a", trbdf2a_split(cl)
    return fixed_step_method(cl), None


def trbdf2a_split(cl: ClosedLoop):
    """(split, ModalForm or None) for ``"trbdf2a"``: the plain split, in modal coordinates where
    its linear part is diagonalizable (Newton's matrix is then diagonal plus low rank), else in
    the closed loop's own (Newton's matrix inverted densely).
    """
    split = affine_split(cl)
    try:
        return split, ModalForm(split)
    except ValueError:
        return split, None


def simulate(
    model,
    controller,
    t_final,
    dt=5e-4,
    theta_d=0.5,
    disturbance=None,
    method="auto",
    progress=False,
    x0=None,
    n_field=51,
    rtol=None,
    loop=None,
) -> Result:
    r"""Run ``controller`` on ``model`` from rest at theta = 0 towards the set-point ``theta_d``.

    Parameters
    ----------
    model : flexmodal.system.Model
        Any simulable flexmodal model (FD, FEM, assumed-mode, Galerkin, balanced). The PDE
        itself (:class:`flexmodal.PDEModel`) has no finite state and is refused (``TypeError``).
    controller : flexmodal.controllers.Controller
    t_final : float
        Duration [s], > 0.
    dt : float
        Output grid [s], > 0 (default 5e-4, the paper's). For ``"etdrk4"`` it is only where the
        signals are reported: the steps are chosen by ``rtol``. The fixed-step methods step on it.
    theta_d : float
        Hub set-point [rad], ``|theta_d| <= 1e6``.
    disturbance : None, str, (p1, p2), callable or Disturbance
        Boundary disturbances (flexmodal.disturbances).
    method : {"auto", "etdrk4", "trbdf2a", "exact", "etd2", "trbdf2", "trapezoidal", "explicit"}
        Integrator (docs/simulation.md §3). ``"auto"`` is ``"etdrk4"`` wherever it applies
        (:func:`choose_method`); the method used is recorded in ``result.meta["method"]``.
        ``"explicit"`` (leapfrog) raises ``ValueError`` above its stability limit.
    progress : bool
        Show a progress bar on stderr.
    x0 : array, optional
        Initial plant state, finite, of the model's state size (default: rest at theta = 0).
    n_field : int
        Number of points of the stored y(x, t) grid, 2 to 10001.
    rtol : float, optional
        Relative tolerance of the adaptive methods on every signal and controller state (default
        3e-7 for ``"etdrk4"``, 5e-7 for ``"trbdf2a"``); only for those.
    loop : flexmodal.Loop, optional
        The law's implementation (sampling, delay, actuator limits, sensors; docs/simulation.md
        §7). None or ``Loop()`` is the ideal loop (this function unchanged, bit for bit); any
        other loop runs the sampled-data engine (:mod:`flexmodal.engine.sampled`, exact between
        events; ``method`` and ``rtol`` do not apply and are refused).

    Returns
    -------
    Result

    Raises
    ------
    SimulationDiverged
        If the run diverges (names the time and the signal). Inputs are validated first
        (ValueError/TypeError), so a divergence is the step or the closed loop's stability.
    """
    check_model(model)
    t_final = check_positive("t_final", t_final)
    dt = check_positive("dt", dt)
    if dt < MIN_DT:
        raise ValueError(
            f"dt = {dt:g} s is below {MIN_DT:g} s, a millionth of the fastest closed-loop time scale of "
            "the models (|lambda| ~ 1e6 1/s on FD-100); below it the step's powers underflow"
        )
    if dt > t_final:
        raise ValueError(f"dt = {dt:g} s must not exceed t_final = {t_final:g} s")
    reference = as_reference(theta_d)
    check_range("theta_d", reference.final, -MAX_THETA_D, MAX_THETA_D)
    method = check_choice("method", method, METHODS)
    progress = check_bool("progress", progress)
    n_field = check_size("n_field", n_field, MAX_FIELD_POINTS, 2)
    if rtol is not None:
        rtol = check_rtol(rtol)
    if rtol is not None and method in FIXED_STEP:
        raise ValueError(f"rtol applies to the adaptive methods 'etdrk4' and 'trbdf2a', not to method={method!r}")
    if loop is not None and not isinstance(loop, Loop):
        raise TypeError(f"loop must be a flexmodal.Loop, got {type(loop).__name__}")
    sampled = loop is not None and not loop.is_ideal
    if sampled and (method != "auto" or rtol is not None):
        raise ValueError(
            "a non-ideal Loop runs the sampled-data engine, exact between samples: method and rtol do not apply "
            f"(got method={method!r}, rtol={rtol!r})"
        )
    dist = as_disturbance(disturbance)
    cl = ClosedLoop(model, controller, reference)
    if x0 is not None:
        x0 = check_array("x0", x0, (cl.n,))
    n_steps = round(t_final / dt)
    if not math.isclose(n_steps * dt, t_final, rel_tol=1e-9):
        raise ValueError(f"t_final = {t_final:g} s is not a whole number of steps dt = {dt:g} s")
    size = 8.0 * (n_steps + 1) * cl.n_z
    if size > MAX_TRAJECTORY_BYTES:
        raise ValueError(
            f"t_final/dt = {n_steps} steps of {cl.n_z} states would store {size / 1e9:.3g} GB, over the "
            f"limit {MAX_TRAJECTORY_BYTES / 1e9:g} GB: increase dt or shorten t_final"
        )
    t = np.linspace(0.0, n_steps * dt, n_steps + 1)
    _check_sampling(reference, method, dt)
    z0 = cl.initial_state(x0)
    if loop is not None and sampled:
        if loop.sample_time is not None and loop.sample_time > t_final:
            raise ValueError(f"Loop sample_time = {loop.sample_time:g} s exceeds t_final = {t_final:g} s")
        sig, xi, X, stats = run_sampled(cl, z0, t, dist, loop, dt)
        Q = cl.fo.energy_matrix
        energy = None if Q is None else 0.5 * np.sum((X @ Q) * X, axis=1)
        return _make_result(cl, t, sig, xi, X[_frame_index(t)], energy, dist, "sampled", dt, n_field, stats, False)
    try:
        return _run(cl, z0, t, dist, method, rtol, dt, n_field, progress)
    except SimulationDiverged as exc:
        raise SimulationDiverged(
            f"{exc}. The inputs passed validation (|theta_d| = {abs(cl.theta_d):g} rad, "
            f"max |x0| = {np.abs(z0[: cl.n]).max():g}), so the likely cause is the step "
            f"dt = {dt:g} s or an unstable closed loop"
        ) from None


@dataclass(frozen=True)
class AdaptiveMethod:
    """How ``simulate`` runs one adaptive method: its integrator, the split it needs, its
    compiled step (or None), its default ``rtol`` and what it adds to ``result.meta``.
    """

    integrator: type[AdaptiveIntegrator]
    split: Callable  # ClosedLoop -> (split, ModalForm or None)
    kernel: Callable  # (split, ModalForm or None, disturbance) -> compiled step or None
    default_rtol: float
    stats: Callable = lambda ig: {}


#: The adaptive methods, by name (docs/simulation.md §3).
ADAPTIVE = {
    "etdrk4": AdaptiveMethod(AdaptiveETD, modal_split, lambda s, mf, d: step_kernel(s, d), DEFAULT_RTOL),
    "trbdf2a": AdaptiveMethod(
        AdaptiveTRBDF2,
        trbdf2a_split,
        lambda s, mf, d: None if mf is None else trbdf2a_kernel(s, d),
        DEFAULT_RTOL_TRBDF2,
        lambda ig: {"coordinates": ig.lin.name, "repeated": ig.n_repeated},
    ),
}


def _check_sampling(reference, method, dt) -> None:
    """Warn when a fixed step cannot sample the reference's motion (it would lose its impulse)."""
    tr = getattr(reference, "transition_time", None)
    if method in FIXED_STEP and tr and tr < MIN_STEPS_PER_TRANSITION * dt:
        warnings.warn(
            f"the reference ({reference.describe()}) moves on a time scale of {tr:g} s, under "
            f"{MIN_STEPS_PER_TRANSITION} steps dt = {dt:g} s: method={method!r} samples it at the steps "
            "and misses most of its motion; use dt <= "
            f"{tr / MIN_STEPS_PER_TRANSITION:g} s or an adaptive method",
            RuntimeWarning,
            stacklevel=3,
        )


def _first_step(reference) -> float:
    """The adaptive methods' first step: DEFAULT_H0, or less for a reference that moves faster."""
    tr = getattr(reference, "transition_time", None)
    return min(DEFAULT_H0, tr / 8.0) if tr else DEFAULT_H0


def _run(cl, z0, t, dist, method, rtol, dt, n_field, progress):
    modal = None
    if method == "auto":
        method, modal = choose_method(cl)
    if method in ADAPTIVE:
        how = ADAPTIVE[method]
        split, mf = modal or how.split(cl)
        rtol = how.default_rtol if rtol is None else rtol
        drive = cl.shifted(dist)
        bar = Progress(100, progress, f"{cl.fo.name} {type(cl.controller).__name__}")
        ig = how.integrator(split, drive, rtol=rtol, modal=mf, kernel=how.kernel(split, mf, dist))
        ig.run(z0, t, progress=bar.fraction, h0=_first_step(cl.reference))
        bar.done()
        sig, xi, frames, energy = _adaptive_signals(cl, ig, t, drive)
        stats = {"rtol": rtol, "steps": ig.n_steps, "rejected": ig.n_rejected}
        stats["step_kernel"] = "casadi" if ig.kernel is not None else "numpy"
        stats.update(how.stats(ig))
        return _make_result(cl, t, sig, xi, frames, energy, dist, method, dt, n_field, stats)
    drive = cl.with_time(dist) if cl.moving and not cl.is_linear else cl.shifted(dist)
    Z = integrate(cl, z0, t, drive, method=method, progress=progress)
    D = on_grid(drive, t)
    _, sig = cl.evaluate(Z.T, D)
    fo = cl.fo
    X = Z[:, : cl.n]
    energy = None
    if fo.energy_matrix is not None:
        energy = 0.5 * np.sum((X @ fo.energy_matrix) * X, axis=1)
    return _make_result(cl, t, sig, Z[:, cl.i_xi :], X[_frame_index(t)], energy, dist, method, dt, n_field)


def _frame_index(t):
    step = max(1, math.ceil((len(t) - 1) / (_MAX_FRAMES - 1)))
    return np.arange(0, len(t), step)


def _adaptive_signals(cl, ig, t, dist):
    """Signals on the output grid from the adaptive run's dense output: signals = S_z z + S_nu nu,
    with nu from the law at every output time; the frames and the energy from the state, both
    on first use.
    """
    split = ig.split
    D = on_grid(dist, t)
    Y = ig.dense(np.vstack([ig.signal_rows, ig.mf.rows(split.xi_selector)]), t)
    ns = len(split.names)
    xi = Y[:, ns:]
    if ig.bounds is not None:
        xi = np.clip(xi, ig.bounds[0], ig.bounds[1])
    rows = [split.names.index(r) for r in split.reads]
    reads = Y[:, rows].T + split.Rd @ D + split.Rc[:, None]
    nu = split.nu(reads, xi.T, D, t, outputs_only=not split.signals_read_rates)
    S = Y[:, :ns] + (split.Snu @ nu).T
    sig = {nm: S[:, i] for i, nm in enumerate(split.names)}
    idx = _frame_index(t)
    n = cl.n
    Tx = ig.mf.T[:n]

    def frames():  # the plant states at the frame times, on first use (Result.states)
        return ig.dense(Tx, t[idx])

    Q = cl.fo.energy_matrix

    def energy():
        out = np.empty(len(t))
        for a in range(0, len(t), 4096):  # in blocks: the full state is never stored
            X = ig.dense(Tx, t[a : a + 4096])
            out[a : a + 4096] = 0.5 * np.sum((X @ Q) * X, axis=1)
        return out

    return sig, xi, frames, (energy if Q is not None else None)


def _make_result(cl, t, sig, xi_states, frames, energy, dist, method, dt, n_field, stats=None, shifted=True):
    fo = cl.fo
    signals = {k: np.broadcast_to(np.asarray(v, dtype=float), t.shape).copy() for k, v in sig.items()}
    ctrl = cl.controller
    for j, nm in enumerate(ctrl.state_names):
        signals[nm] = np.ascontiguousarray(xi_states[:, j])
    ref = cl.reference_signals(t)
    th = ref.pop("theta_d", cl.theta_d)
    if cl.moving:
        if shifted:  # the engine drove the linear part's reference term as a disturbance shift
            du = cl.reference_shift(t)
            for k, (u_name, p_name) in enumerate((("tau", "p1"), ("F", "p2"))):
                signals[u_name] = signals[u_name] + du[k]
                signals[p_name] = signals[p_name] - du[k]
        signals["theta_d"] = np.asarray(th, dtype=float)
    lazy = {}
    if hasattr(ctrl, "estimates"):  # the law's estimates p1_hat, p2_hat: computed on first use
        xi = [signals[nm] for nm in ctrl.state_names]
        reads = {**ref, **{nm: signals[nm] for nm in ctrl.nl_reads()}}
        both = functools.cache(lambda: [np.asarray(v, dtype=float) for v in ctrl.estimates(xi, reads, th)])
        lazy["p1_hat"], lazy["p2_hat"] = (lambda: both()[0]), (lambda: both()[1])
    signals["e"] = signals["theta"] - th
    signals["u_alpha"] = signals["lL_t"] - signals["lxxx_L"]
    if callable(energy):
        lazy["energy"] = energy
    elif energy is not None:
        signals["energy"] = energy
    signals = LazySignals(signals, lazy)
    idx = _frame_index(t)
    xg = np.linspace(0.0, fo.p.L, n_field)
    field_y: np.ndarray | Callable  # the stored grid, or a function giving it on first use
    if not fo.has_field:
        field_y = np.full((len(idx), n_field), np.nan)
    elif callable(frames):  # deferred with the frames: evaluated from the result's own states

        def field_frames():
            states = res.states
            assert states is not None  # the result keeps the frames it was given
            return fo.field(states.T, xg).T

        field_y = field_frames
    else:
        field_y = fo.field(frames.T, xg).T
    meta = {
        "parameters": fo.p.to_dict(),
        "model": {"name": fo.name, "description": fo.description, "n_states": fo.n_states},
        "controller": ctrl.describe(),
        "disturbance": dist.describe(),
        "method": method,
        "reference": getattr(cl.reference, "describe", lambda: repr(cl.reference))(),
        "dt": dt,
        "folded_tip_rate": cl.folded,
        "versions": versions(),
    }
    if stats:
        meta.update(stats)
    res = Result(
        t,
        signals,
        cl.theta_d,
        meta,
        t[idx],
        xg,
        field_y,  # type: ignore[arg-type]  # a callable is evaluated on first access (Result's docstring)
        frames,
        tuple(fo.state_names),
        fo,
        ControllerRecord.of(ctrl, fo.p),
    )
    return res
