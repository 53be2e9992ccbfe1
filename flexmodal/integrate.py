r"""Time integrators for closed loops (docs/simulation.md §3).

* ``"auto"`` (default): ``"exact"`` for a linear law, ``"trbdf2"`` otherwise.
* ``"exact"``: linear laws only. The closed loop is affine, :math:`\dot z = Jz + Ed(t) + f_0`;
  one matrix exponential of the augmented system gives the exact step for disturbances linear
  over each step (first-order hold). Stiffness costs nothing.
* ``"trbdf2"``: TR-BDF2, second order and L-stable. Both stages solve
  :math:`z - \tfrac{\gamma h}{2} f(z) = r` with :math:`\gamma = 2 - \sqrt2`, so one LU
  factorization of :math:`I - \tfrac{\gamma h}{2}J` serves the whole run of a linear law, and is
  refreshed only when a simplified-Newton iteration converges slowly for a nonlinear one.
  Stiff modes (the tip-rate law puts one near :math:`10^6` rad/s on FD-100) are damped, not rung.
* ``"trapezoidal"``: implicit trapezoidal rule, second order, A-stable and energy-conserving
  for the undamped open loop (its stiff modes ring with factor near -1 per step).
* ``"explicit"``: the literature's leapfrog :math:`q^{n+1} = 2q^n - q^{n-1} + h^2\ddot q^n` with
  backward-difference rates, for comparison. Refuses a step above its stability limit.
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
import scipy.linalg as sla

__all__ = ["METHODS", "SimulationDiverged", "integrate", "explicit_step_limit"]

METHODS = ("auto", "exact", "trbdf2", "trapezoidal", "explicit")
_GAMMA = 2.0 - math.sqrt(2.0)


class SimulationDiverged(RuntimeError):
    """A run produced non-finite or exploding values; the message names the time and the signal."""


class _Progress:
    def __init__(self, total: int, enabled: bool, label: str = ""):
        self.total, self.enabled, self.label = total, enabled, label
        self.last = -1
        self.t0 = time.perf_counter()

    def update(self, k: int):
        if not self.enabled:
            return
        pct = int(100 * k / self.total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4) + "-" * (25 - pct // 4)
            el = time.perf_counter() - self.t0
            sys.stderr.write(f"\r{self.label} [{bar}] {pct:3d}% {el:6.1f} s")
            sys.stderr.flush()
            if k >= self.total:
                sys.stderr.write("\n")


def explicit_step_limit(closed_loop) -> float:
    """Leapfrog stability limit 2/omega_max of the model's undamped dynamics [s]."""
    fo = closed_loop.fo
    n = closed_loop.model.n_dof
    # the acceleration block of the first-order form is -M^{-1}K
    MiK = -fo.A[n:, :n]
    w2 = np.abs(np.linalg.eigvals(MiK)).max()
    return 2.0 / math.sqrt(w2)


def _check_finite_state(cl, z, t, z_prev):
    if np.all(np.isfinite(z)) and np.abs(z).max() < 1e12:
        return
    # name the worst signal at the last good state and the bad one
    _, sig = cl.evaluate(np.nan_to_num(z, nan=np.inf), np.zeros(2))
    worst, val = None, 0.0
    for nm, v in sig.items():
        v = float(np.asarray(v))
        if not math.isfinite(v) or abs(v) > val:
            worst, val = nm, v
            if not math.isfinite(v):
                break
    raise SimulationDiverged(f"simulation diverged at t = {t:.6g} s: signal {worst!r} = {val:.3g} "
                             f"(state norm {np.abs(z_prev).max():.3g} one step before); reduce dt, use an "
                             "implicit method, or check the closed loop's stability (closed_loop_poles)")


def integrate(cl, z0, t, disturbance, method="auto", progress=False, newton_tol=1e-10, max_newton=8):
    """Integrate the closed loop ``cl`` on the uniform grid ``t``; returns the states (n_t, n_z)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    h = float(t[1] - t[0])
    nt = len(t)
    Z = np.empty((nt, len(z0)))
    Z[0] = z0
    D = np.array([disturbance(tk) for tk in t]).reshape(nt, 2)
    bar = _Progress(nt - 1, progress, f"{cl.fo.name} {type(cl.controller).__name__}")
    if method == "explicit":
        _leapfrog(cl, Z, D, t, h, bar)
        return Z
    a = _GAMMA * h / 2 if method == "trbdf2" else h / 2
    if method == "auto":
        method = "exact" if cl.is_linear else "trbdf2"
    if method == "exact":
        if not cl.is_linear:
            raise ValueError(f"method='exact' needs a linear law; {type(cl.controller).__name__} is nonlinear "
                             "(use 'trbdf2')")
        _exact(cl, Z, D, t, h, bar)
        return Z
    state = {"lu": None, "age": 0}
    linear = cl.is_linear
    if linear:  # f(z, d) = J z + E d + f0 exactly: no need to evaluate the law term by term
        J, E, f0 = cl.affine()
        f = lambda z, d: J @ z + E @ d + f0
    else:
        f = cl.rhs

    def factor(z, d):
        J = cl.jacobian(z, d)
        state["lu"] = sla.lu_factor(np.eye(len(z)) - a * J, check_finite=False)
        state["age"] = 0

    def solve(rhs, guess, d, tk):
        """z - a f(z, d) = rhs by simplified Newton (stops at convergence or at round-off stagnation)."""
        z = guess
        prev = np.inf
        for it in range(max_newton):
            r = z - a * f(z, d) - rhs
            dz = sla.lu_solve(state["lu"], r, check_finite=False)
            z = z - dz
            size = np.abs(dz).max()
            scale = 1.0 + np.abs(z).max()
            if linear or size <= newton_tol * scale or (size > 0.5 * prev and size <= 1e3 * newton_tol * scale):
                return z, it + 1
            prev = size
        raise SimulationDiverged(f"Newton iteration did not converge at t = {tk:.6g} s "
                                 f"(last correction {size:.3g}); the step dt = {h:g} s may be too large "
                                 "for the controller's adaptation")

    factor(z0, D[0])
    c1 = 1.0 / (_GAMMA * (2.0 - _GAMMA))
    c0 = (1.0 - _GAMMA) ** 2 / (_GAMMA * (2.0 - _GAMMA))
    for k in range(nt - 1):
        z = Z[k]
        if not linear and state["age"] >= 200:
            factor(z, D[k])
        fz = f(z, D[k])
        try:
            if method == "trapezoidal":
                z_new, its = solve(z + a * fz, z + h * fz, D[k + 1], t[k + 1])
            else:
                dg = disturbance(t[k] + _GAMMA * h)
                zg, i1 = solve(z + a * fz, z + _GAMMA * h * fz, dg, t[k] + _GAMMA * h)
                z_new, i2 = solve(c1 * zg - c0 * z, zg + (1 - _GAMMA) * h * fz, D[k + 1], t[k + 1])
                its = max(i1, i2)
        except SimulationDiverged:
            if linear:
                raise
            factor(z, D[k])  # fresh Jacobian, then one more try
            if method == "trapezoidal":
                z_new, its = solve(z + a * fz, z, D[k + 1], t[k + 1])
            else:
                dg = disturbance(t[k] + _GAMMA * h)
                zg, _ = solve(z + a * fz, z, dg, t[k] + _GAMMA * h)
                z_new, its = solve(c1 * zg - c0 * z, zg, D[k + 1], t[k + 1])
        state["age"] += 1
        if not linear and its > 3:
            state["age"] = 10**9  # refactor at the next step
        _check_finite_state(cl, z_new, t[k + 1], z)
        Z[k + 1] = z_new
        bar.update(k + 1)
    return Z


def exact_step(J, E, f0, h):
    r"""Exact one-step map of :math:`\dot z = Jz + Ed(t) + f_0` with d linear over the step.

    Returns (Phi, g, Gd, Gs) with :math:`z^+ = \Phi z + g + G_d d_n + G_s (d_{n+1} - d_n)`, from
    one matrix exponential of the augmented system (first-order hold).
    """
    n, m = J.shape[0], E.shape[1]
    Ma = np.zeros((n + 1 + 2 * m, n + 1 + 2 * m))
    Ma[:n, :n], Ma[:n, n], Ma[:n, n + 1:n + 1 + m] = J, f0, E
    Ma[n + 1:n + 1 + m, n + 1 + m:] = np.eye(m) / h
    Ea = sla.expm(Ma * h)
    return Ea[:n, :n], Ea[:n, n], Ea[:n, n + 1:n + 1 + m], Ea[:n, n + 1 + m:]


def _exact(cl, Z, D, t, h, bar):
    """A linear law: exact discretization (matrix exponential), one matrix-vector product a step."""
    J, E, f0 = cl.affine()
    Phi, g, Gd, Gs = exact_step(J, E, f0, h)
    forcing = g + D[:-1] @ Gd.T + (D[1:] - D[:-1]) @ Gs.T
    z = Z[0]
    every = max(1, (len(t) - 1) // 100)
    for k in range(len(t) - 1):
        z_new = Phi @ z + forcing[k]
        if not np.isfinite(z_new).all() or np.abs(z_new).max() >= 1e12:
            _check_finite_state(cl, z_new, t[k + 1], z)
        Z[k + 1] = z = z_new
        if k % every == 0:
            bar.update(k + 1)
    bar.update(len(t) - 1)


def _leapfrog(cl, Z, D, t, h, bar):
    """Central differences in time on the mechanical coordinates, forward Euler on the rest."""
    model = cl.model
    if not hasattr(model, "n_dof"):
        raise ValueError("method='explicit' needs a second-order model (M q'' + D q' + K q = B u); "
                         f"{cl.fo.name!r} is first-order")
    limit = explicit_step_limit(cl)
    if h > limit:
        raise ValueError(f"dt = {h:g} s exceeds the explicit (leapfrog) stability limit 2/omega_max = "
                         f"{limit:.4g} s of model {cl.fo.name!r}; use dt <= {limit:.4g} s or method='trbdf2'")
    n = model.n_dof
    q_prev = Z[0, :n].copy()
    for k in range(len(t) - 1):
        z = Z[k].copy()
        f = cl.rhs(z, D[k])
        z_new = z + h * f  # Euler for the extra states
        q = z[:n]
        q_next = 2 * q - q_prev + h * h * f[n:2 * n] if k > 0 else q + h * z[n:2 * n] + 0.5 * h * h * f[n:2 * n]
        z_new[:n] = q_next
        z_new[n:2 * n] = (q_next - q) / h
        q_prev = q
        _check_finite_state(cl, z_new, t[k + 1], z)
        Z[k + 1] = z_new
        bar.update(k + 1)
