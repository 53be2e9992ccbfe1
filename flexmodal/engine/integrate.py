r"""Time integrators for closed loops (docs/simulation.md §3).

The fixed-step methods; the default of :func:`flexmodal.simulate` is the adaptive ``"etdrk4"``
(flexmodal.engine.etdrk4) wherever it applies.

* ``"auto"`` (here): ``"exact"`` for a linear law; ``"trbdf2"`` where the nonlinearity reaches
  the stiff tip dynamics (a folded tip rate, or an adaptive gain on the tip-shear rate); ``"etd2"``
  otherwise (the RBF compensators on FD and modal models).
* ``"exact"``: linear laws only. The closed loop is affine, :math:`\dot z = Jz + Ed(t) + f_0`;
  one matrix exponential of the augmented system gives the exact step for disturbances linear
  over each step (first-order hold). Stiffness costs nothing.
* ``"etd2"``: exponential time differencing (ETD2RK): exact for the linear part at the start,
  explicit second order for the rest. Accurate only where the nonlinearity is not stiff: on
  FD-100 with BoundaryPDRBF it matches a dt/8 run to 2e-6 rad, but on a folded FE model the
  compensator enters the folded tip force with a large gain and y(L) errs by 5e-4 m.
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

from flexmodal.disturbances import Constant
from flexmodal.engine.kernel import compiled_rhs
from flexmodal.engine.split import affine_split

__all__ = [
    "FIXED_STEP",
    "METHODS",
    "Progress",
    "SimulationDiverged",
    "check_state",
    "explicit_step_limit",
    "fixed_step_method",
    "integrate",
    "on_grid",
]

METHODS = ("auto", "etdrk4", "trbdf2a", "exact", "etd2", "trbdf2", "trapezoidal", "explicit")
#: The methods of this module: fixed steps on the output grid (``"etdrk4"`` and ``"trbdf2a"``
#: are adaptive, flexmodal.engine.etdrk4 and flexmodal.engine.trbdf2a).
FIXED_STEP = ("exact", "etd2", "trbdf2", "trapezoidal", "explicit")
_GAMMA = 2.0 - math.sqrt(2.0)


class SimulationDiverged(RuntimeError):
    """A run produced non-finite or exploding values; the message names the time and the signal."""


class Progress:
    """A progress bar on stderr: ``update(k)`` of ``total`` steps, or ``fraction(f)`` of the span
    (the adaptive methods), ``done()`` at the end.
    """

    def __init__(self, total: int, enabled: bool, label: str = ""):
        self.total, self.enabled, self.label = total, enabled, label
        self.last, self.finished = -1, False
        self.t0 = time.perf_counter()

    def fraction(self, f: float):
        self.update(f * self.total)

    def done(self):
        self.update(self.total)

    def update(self, k):
        if not self.enabled or self.finished:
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
            self.finished = True


def explicit_step_limit(closed_loop) -> float:
    """Leapfrog stability limit 2/omega_max of the model's undamped dynamics [s]."""
    fo = closed_loop.fo
    n = closed_loop.model.n_dof
    # the acceleration block of the first-order form is -M^{-1}K
    MiK = -fo.A[n:, :n]
    w2 = np.abs(np.linalg.eigvals(MiK)).max()
    return 2.0 / math.sqrt(w2)


def check_state(cl, z, t, z_prev):
    """Raise :class:`SimulationDiverged` naming the time and the signal if z is non-finite or
    exploding (|z| >= 1e12).
    """
    if np.all(np.isfinite(z)) and np.abs(z).max() < 1e12:
        return
    # name the signal that blew up: the first non-finite one, else the largest
    with np.errstate(all="ignore"):
        _, sig = cl.evaluate(z, np.zeros(2))
    vals = {nm: float(np.asarray(v)) for nm, v in sig.items() if nm not in ("p1", "p2")}
    bad = [nm for nm, v in vals.items() if not math.isfinite(v)]
    worst = bad[0] if bad else max(vals, key=lambda nm: abs(vals[nm]))
    raise SimulationDiverged(
        f"simulation diverged at t = {t:.6g} s: signal {worst!r} = {vals[worst]:.3g} "
        f"(state norm {np.abs(z_prev).max():.3g} one step before); reduce dt, use an "
        "implicit method, or check the closed loop's stability and the inputs (x0, gains) "
        "(flexmodal.analysis.closed_loop_poles)"
    )


def fixed_step_method(cl) -> str:
    """The fixed-step method for ``cl``: ``"exact"`` for a linear law, ``"trbdf2"`` where the
    nonlinearity reaches the stiff tip dynamics (a folded tip rate or a state-dependent tip-rate
    gain), ``"etd2"`` otherwise.
    """
    if cl.is_linear:
        return "exact"
    if cl.folded or cl.controller.nonlinear_tip_rate:
        return "trbdf2"
    return "etd2"


def on_grid(dist, t):
    """Disturbance on the grid, shape (2, n_t) (3 with the time row of ClosedLoop.with_time):
    vectorized for the closed loop's drive and a constant, pointwise otherwise.
    """
    if hasattr(dist, "on_grid"):
        return dist.on_grid(t, on_grid)
    if isinstance(dist, Constant):
        return np.repeat(np.asarray(dist(0.0), dtype=float)[:, None], len(t), axis=1)
    return np.array([dist(tk) for tk in t]).T


def integrate(cl, z0, t, disturbance, method="auto", progress=False, newton_tol=1e-9, max_newton=10):
    """Integrate the closed loop ``cl`` on the uniform grid ``t`` with a fixed-step method (the
    grid's step); returns the states (n_t, n_z). ``"auto"`` here chooses among the fixed-step
    methods only (:func:`flexmodal.simulate` chooses ``"etdrk4"`` where it applies).
    """
    if method not in METHODS or method in ("etdrk4", "trbdf2a"):
        raise ValueError(f"method must be one of {('auto',) + FIXED_STEP}, got {method!r}")
    h = float(t[1] - t[0])
    nt = len(t)
    Z = np.empty((nt, len(z0)))
    Z[0] = z0
    D = np.ascontiguousarray(on_grid(disturbance, np.asarray(t, dtype=float)).T)  # (p1, p2[, t]): ClosedLoop.with_time
    bar = Progress(nt - 1, progress, f"{cl.fo.name} {type(cl.controller).__name__}")
    if method == "explicit":
        _leapfrog(cl, Z, D, t, h, bar)
        return Z
    if method == "auto":
        method = fixed_step_method(cl)
    if method == "etd2":
        _etd2(cl, Z, D, t, h, disturbance, bar)
        return Z
    if method == "exact":
        if not cl.is_linear:
            raise ValueError(
                f"method='exact' needs a linear law; {type(cl.controller).__name__} is nonlinear (use 'trbdf2')"
            )
        _exact(cl, Z, D, t, h, bar)
        return Z
    stepper = _Implicit(cl, method, newton_tol, max_newton)
    for k in range(nt - 1):
        prev = Z[k - 1] if k > 0 else None
        Z[k + 1] = cl.project(stepper.advance(Z[k], prev, t[k], h, disturbance, D[k], D[k + 1]))
        check_state(cl, Z[k + 1], t[k + 1], Z[k])
        bar.update(k + 1)
    return Z


class _Implicit:
    """TR-BDF2 or trapezoidal steps by simplified Newton, one LU per step size, with step halving
    (down to h/64) where Newton does not converge (a non-smooth or fast adaptation law).
    """

    MAX_HALVINGS = 6

    def __init__(self, cl, method, tol, max_newton):
        self.cl, self.method, self.tol, self.max_newton = cl, method, tol, max_newton
        self.linear = cl.is_linear
        if self.linear:  # f(z, d) = J z + E d + f0 exactly
            J, E, f0 = cl.affine()
            self.f = lambda z, d: J @ z + E @ d + f0
        else:
            self.f = cl.rhs
        self.lu = {}  # step size -> (LU, age)

    def _a(self, h):
        return _GAMMA * h / 2 if self.method == "trbdf2" else h / 2

    def _factor(self, h, z, d):
        J = self.cl.jacobian(z, d)
        self.lu[h] = [sla.lu_factor(np.eye(len(z)) - self._a(h) * J, check_finite=False), 0]

    def _solve(self, h, rhs, guess, d):
        """Z - a f(z, d) = rhs; returns (z, iterations) or None if Newton does not converge."""
        lu, a, z = self.lu[h][0], self._a(h), guess
        prev = np.inf
        for it in range(self.max_newton):
            dz = sla.lu_solve(lu, z - a * self.f(z, d) - rhs, check_finite=False)
            z = z - dz
            size, scale = np.abs(dz).max(), 1.0 + np.abs(z).max()
            if not np.isfinite(size):
                return None
            if self.linear or size <= self.tol * scale or (it >= 2 and size <= 1e3 * self.tol * scale):
                return z, it + 1
            if it >= 3 and size > 0.9 * prev:
                return None
            prev = size
        return None

    def _step(self, z, prev_step, t, h, dist, d0, d1, fresh=False):
        if h not in self.lu or fresh or (not self.linear and self.lu[h][1] >= 2000):
            self._factor(h, z, d0)
        a = self._a(h)
        fz = self.f(z, d0)
        if self.method == "trapezoidal":
            out = self._solve(h, z + a * fz, z + prev_step, d1)
        else:
            zg = self._solve(h, z + a * fz, z + _GAMMA * prev_step, dist(t + _GAMMA * h))
            out = None
            if zg is not None:
                c1 = 1.0 / (_GAMMA * (2.0 - _GAMMA))
                c0 = (1.0 - _GAMMA) ** 2 / (_GAMMA * (2.0 - _GAMMA))
                out = self._solve(h, c1 * zg[0] - c0 * z, z + prev_step, d1)
                if out is not None:
                    out = (out[0], max(out[1], zg[1]))
        if out is not None:
            self.lu[h][1] += 1
            if out[1] > 5:
                self.lu[h][1] = 10**9  # slow convergence: fresh Jacobian next time
        return out

    def advance(self, z, z_prev, t, h, dist, d0, d1, depth=0):
        prev_step = (z - z_prev) if z_prev is not None else np.zeros_like(z)
        out = self._step(z, prev_step, t, h, dist, d0, d1)
        if out is None and not self.linear:
            out = self._step(z, prev_step, t, h, dist, d0, d1, fresh=True)
        if out is not None:
            return out[0]
        if self.linear or depth >= self.MAX_HALVINGS:
            raise SimulationDiverged(
                f"Newton iteration did not converge at t = {t:.6g} s even with the step "
                f"divided by {2**depth} (dt = {h:g} s); the closed loop may be "
                "unstable or the adaptation law non-smooth there"
            )
        hh = h / 2
        dm = dist(t + hh)
        zm = self.cl.project(self.advance(z, None, t, hh, dist, d0, dm, depth + 1))
        return self.advance(zm, None, t + hh, hh, dist, dm, d1, depth + 1)


def exact_step(J, E, f0, h):
    r"""Exact one-step map of :math:`\dot z = Jz + Ed(t) + f_0` with d linear over the step.

    Returns (Phi, g, Gd, Gs) with :math:`z^+ = \Phi z + g + G_d d_n + G_s (d_{n+1} - d_n)`, from
    one matrix exponential of the augmented system (first-order hold).
    """
    n, m = J.shape[0], E.shape[1]
    Ma = np.zeros((n + 1 + 2 * m, n + 1 + 2 * m))
    Ma[:n, :n], Ma[:n, n], Ma[:n, n + 1 : n + 1 + m] = J, f0, E
    Ma[n + 1 : n + 1 + m, n + 1 + m :] = np.eye(m) / h
    Ea = sla.expm(Ma * h)
    return Ea[:n, :n], Ea[:n, n], Ea[:n, n + 1 : n + 1 + m], Ea[:n, n + 1 + m :]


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
            check_state(cl, z_new, t[k + 1], z)
        Z[k + 1] = z = z_new
        if k % every == 0:
            bar.update(k + 1)
    bar.update(len(t) - 1)


def phi_blocks(A, W):
    """(e^A, phi1(A) W, phi2(A) W) from one exponential of the (n + 2r) block matrix
    [[A, W, 0], [0, 0, I], [0, 0, 0]]: augmenting with W's r columns (not an n x n identity)
    keeps the exponential accurate when A is stiff.
    """
    n, r = W.shape
    M = np.zeros((n + 2 * r, n + 2 * r))
    M[:n, :n], M[:n, n : n + r], M[n : n + r, n + r :] = A, W, np.eye(r)
    E = sla.expm(M)
    return E[:n, :n], E[:n, n : n + r], E[:n, n + r :]


def _etd2(cl, Z, D, t, h, disturbance, bar):
    r"""Exponential time differencing, ETD2RK (Cox & Matthews 2002).

    With the closed loop split as :math:`\dot z = Az + B_N\nu(z, t)` (the law's linear part in A,
    its nonlinear part, the controller states' derivatives and the disturbances in
    :math:`\nu`: :func:`flexmodal.engine.split.affine_split`, the split of the adaptive methods),

    .. math::  a = e^{hA}z_n + h\varphi_1(hA)B_N\,\nu_n, \qquad
               z_{n+1} = a + h\varphi_2(hA)B_N\,(\nu(a, t_{n+1}) - \nu_n).

    Exact for the (stiff) linear part, second order in the rest, which is explicit: for laws whose
    nonlinear part is not stiff (the RBF compensators). A folded closed loop is split around its
    Jacobian at the start instead.
    """
    if cl.folded:
        J0 = cl.jacobian(Z[0], D[0])
        f = cl.rhs
        A, BN = J0, np.eye(len(Z[0]))
        nu = lambda z, d: f(z, d) - J0 @ z
    else:
        split = affine_split(cl)
        A, BN = split.A, split.BN
        P, q = split.input_rows, split.R.shape[0]
        nu = lambda z, d: split.forcing_from(P @ z, q, d[:2], d[2] if len(d) > 2 else None)
    Phi, G1, G2 = phi_blocks(h * A, h * BN)
    z = Z[0]
    v = nu(z, D[0])
    every = max(1, (len(t) - 1) // 100)
    for k in range(len(t) - 1):
        a = cl.project(Phi @ z + G1 @ v)
        va = nu(a, D[k + 1])
        z_new = cl.project(a + G2 @ (va - v))
        if not np.isfinite(z_new).all() or np.abs(z_new).max() >= 1e12:
            check_state(cl, z_new, t[k + 1], z)
        Z[k + 1] = z = z_new
        v = nu(z, D[k + 1])
        if k % every == 0:
            bar.update(k + 1)
    bar.update(len(t) - 1)


def _leapfrog(cl, Z, D, t, h, bar):
    """Central differences in time on the mechanical coordinates, forward Euler on the rest."""
    model = cl.model
    if not hasattr(model, "n_dof"):
        raise ValueError(
            f"method='explicit' needs a second-order model (M q'' + D q' + K q = B u); {cl.fo.name!r} is first-order"
        )
    limit = explicit_step_limit(cl)
    if h > limit:
        raise ValueError(
            f"dt = {h:g} s exceeds the explicit (leapfrog) stability limit 2/omega_max = "
            f"{limit:.4g} s of model {cl.fo.name!r}; use dt <= {limit:.4g} s or method='trbdf2'"
        )
    n = model.n_dof
    q_prev = Z[0, :n].copy()
    rhs = compiled_rhs(cl, D.shape[1]) or cl.rhs  # the same right-hand side, compiled where it can be
    for k in range(len(t) - 1):
        z = Z[k].copy()
        f = rhs(z, D[k])
        z_new = z + h * f  # Euler for the extra states
        q = z[:n]
        q_next = 2 * q - q_prev + h * h * f[n : 2 * n] if k > 0 else q + h * z[n : 2 * n] + 0.5 * h * h * f[n : 2 * n]
        z_new[:n] = q_next
        z_new[n : 2 * n] = (q_next - q) / h
        cl.project(z_new)
        q_prev = q
        check_state(cl, z_new, t[k + 1], z)
        Z[k + 1] = z_new
        bar.update(k + 1)
