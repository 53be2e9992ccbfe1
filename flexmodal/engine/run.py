"""Closed-loop simulation of any model with any controller (docs/simulation.md)."""

from __future__ import annotations

import ctypes
import glob
import math
import os
import platform

import numpy as np

from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.disturbances import as_disturbance
from flexmodal.engine.integrate import METHODS, SimulationDiverged, integrate
from flexmodal.params import check_array, check_bool, check_choice, check_positive, check_range, check_size
from flexmodal.engine.result import ControllerRecord, Result
import casadi
import control
import scipy

from flexmodal._version import __version__

__all__ = ["simulate"]

_MAX_FRAMES = 801
#: Largest stored y(x, t) grid.
MAX_FIELD_POINTS = 10_001
#: Largest |theta_d| [rad]: beyond it the states exceed the divergence guard of the integrator.
MAX_THETA_D = 1e6
#: Largest stored trajectory (time steps x closed-loop states x 8 bytes).
MAX_TRAJECTORY_BYTES = 2e9
_BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def blas_info() -> dict:
    """numpy's BLAS and its thread count at run time (results differ at 1e-9 between thread
    counts), read from the loaded OpenBLAS when there is one, and the threading variables."""
    cfg = np.show_config(mode="dicts").get("Build Dependencies", {}).get("blas", {})
    info = {"name": cfg.get("name"), "version": cfg.get("version"), "threads": None,
            "environment": {k: os.environ[k] for k in _BLAS_ENV if k in os.environ}}
    for lib in glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "*openblas*")):
        handle = ctypes.CDLL(lib)  # the already loaded library: dlopen returns the same handle
        for sym in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_", "openblas_get_num_threads"):
            fn = getattr(handle, sym, None)
            if fn is not None:
                info["threads"] = int(fn())
                return info
    return info


def _versions():
    return {"flexmodal": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "control": control.__version__, "casadi": casadi.__version__, "python": platform.python_version(),
            "blas": blas_info()}


def simulate(model, controller, t_final, dt=5e-4, theta_d=0.5, disturbance=None, method="auto",
             progress=False, x0=None, n_field=51) -> Result:
    r"""Run ``controller`` on ``model`` from rest at theta = 0 towards the set-point ``theta_d``.

    Parameters
    ----------
    model : SecondOrderSystem or FirstOrderSystem
        Any flexmodal model (FD, FEM, assumed-mode, Galerkin, balanced).
    controller : flexmodal.controllers.Controller
    t_final : float
        Duration [s], > 0.
    dt : float
        Time step [s], > 0 (default 5e-4, the paper's).
    theta_d : float
        Hub set-point [rad], ``|theta_d| <= 1e6``.
    disturbance : None, str, (p1, p2), callable or Disturbance
        Boundary disturbances (flexmodal.disturbances).
    method : {"auto", "exact", "trbdf2", "trapezoidal", "explicit"}
        Integrator (flexmodal.engine.integrate): "auto" is "exact" (matrix exponential) for linear laws
        and "trbdf2" (L-stable, second order) for nonlinear ones. ``"explicit"`` (leapfrog)
        raises ``ValueError`` above its stability limit.
    progress : bool
        Show a progress bar on stderr.
    x0 : array, optional
        Initial plant state, finite, of the model's state size (default: rest at theta = 0).
    n_field : int
        Number of points of the stored y(x, t) grid, 2 to 10001.

    Returns
    -------
    Result

    Raises
    ------
    SimulationDiverged
        If the run diverges (names the time and the signal). Inputs are validated first
        (ValueError/TypeError), so a divergence is the step or the closed loop's stability.
    """
    if not hasattr(model, "first_order"):
        raise TypeError(f"model must be a flexmodal system (fd_model, fem_model, ...), got {type(model).__name__}")
    t_final = check_positive("t_final", t_final)
    dt = check_positive("dt", dt)
    if dt > t_final:
        raise ValueError(f"dt = {dt:g} s must not exceed t_final = {t_final:g} s")
    theta_d = check_range("theta_d", theta_d, -MAX_THETA_D, MAX_THETA_D)
    method = check_choice("method", method, METHODS)
    progress = check_bool("progress", progress)
    n_field = check_size("n_field", n_field, MAX_FIELD_POINTS, 2)
    dist = as_disturbance(disturbance)
    cl = ClosedLoop(model, controller, theta_d)
    if x0 is not None:
        x0 = check_array("x0", x0, (cl.n,))
    n_steps = int(round(t_final / dt))
    if not math.isclose(n_steps * dt, t_final, rel_tol=1e-9):
        raise ValueError(f"t_final = {t_final:g} s is not a whole number of steps dt = {dt:g} s")
    size = 8.0 * (n_steps + 1) * cl.n_z
    if size > MAX_TRAJECTORY_BYTES:
        raise ValueError(f"t_final/dt = {n_steps} steps of {cl.n_z} states would store {size / 1e9:.3g} GB, over the "
                         f"limit {MAX_TRAJECTORY_BYTES / 1e9:g} GB: increase dt or shorten t_final")
    t = np.linspace(0.0, n_steps * dt, n_steps + 1)
    z0 = cl.initial_state(x0)
    try:
        Z = integrate(cl, z0, t, dist, method=method, progress=progress)
    except SimulationDiverged as exc:
        raise SimulationDiverged(f"{exc}. The inputs passed validation (|theta_d| = {abs(theta_d):g} rad, "
                                 f"max |x0| = {np.abs(z0[:cl.n]).max():g}), so the likely cause is the step "
                                 f"dt = {dt:g} s or an unstable closed loop") from None
    return _make_result(cl, t, Z, dist, method, dt, n_field)


def _make_result(cl, t, Z, dist, method, dt, n_field):
    D = np.array([dist(tk) for tk in t]).T
    _, sig = cl.evaluate(Z.T, D)
    fo = cl.fo
    signals = {k: np.broadcast_to(np.asarray(v, dtype=float), t.shape).copy() for k, v in sig.items()}
    ctrl = cl.controller
    for j, nm in enumerate(ctrl.state_names):
        signals[nm] = Z[:, cl.i_xi + j].copy()
    if hasattr(ctrl, "estimates"):
        xi = [Z[:, cl.i_xi + j] for j in range(cl.n_xi)]
        p1h, p2h = ctrl.estimates(xi, {nm: signals[nm] for nm in ctrl.nl_reads()}, cl.theta_d)
        signals["p1_hat"], signals["p2_hat"] = np.asarray(p1h), np.asarray(p2h)
    signals["e"] = signals["theta"] - cl.theta_d
    signals["u_alpha"] = signals["lL_t"] - signals["lxxx_L"]
    X = Z[:, : cl.n]
    if fo.energy_matrix is not None:
        signals["energy"] = 0.5 * np.sum((X @ fo.energy_matrix) * X, axis=1)
    step = max(1, int(math.ceil((len(t) - 1) / (_MAX_FRAMES - 1))))
    idx = np.arange(0, len(t), step)
    frames = X[idx]
    xg = np.linspace(0.0, fo.p.L, n_field)
    if fo.has_field:
        field_y = fo.field(frames.T, xg).T
    else:
        field_y = np.full((len(idx), n_field), np.nan)
    meta = {
        "parameters": fo.p.to_dict(),
        "model": {"name": fo.name, "description": fo.description, "n_states": fo.n_states},
        "controller": ctrl.describe(),
        "disturbance": dist.describe(),
        "method": method,
        "dt": dt,
        "folded_tip_rate": cl.folded,
        "versions": _versions(),
    }
    return Result(t, signals, cl.theta_d, meta, t[idx], xg, field_y, frames, tuple(fo.state_names), fo,
                  ControllerRecord.of(ctrl, fo.p))
