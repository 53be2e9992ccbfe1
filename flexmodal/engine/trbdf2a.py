r"""Adaptive TR-BDF2 on the closed loop's affine split, with low-rank Newton solves and cubic
Hermite dense output (docs/simulation.md §3, method ``"trbdf2a"``).

For the laws whose nonlinearity is stiff (the adaptive payload estimate's
:math:`\hat m\,l_{xxxt}(L)`, explicit in ``"etdrk4"``), the step must be implicit. On the split
:math:`\dot z = f(z, t) = Az + B_N\nu(Pz, t)` (:mod:`flexmodal.engine.split`; :math:`P` stacks
the readouts and the controller states) one step of size :math:`h` is TR-BDF2
(:math:`\gamma = 2 - \sqrt2`, :math:`a = \gamma h/2`),

.. math::

    z_\gamma - a f(z_\gamma, t_n + \gamma h) &= z_n + a f_n, \\
    z_{n+1} - a f(z_{n+1}, t_{n+1}) &= \frac{z_\gamma}{\gamma(2-\gamma)}
        - \frac{(1-\gamma)^2}{\gamma(2-\gamma)} z_n,

the same method as the fixed-step ``"trbdf2"``. Newton's matrix
:math:`I - a(A + B_N J_\nu P)` is the matrix :math:`M = I - aA` of the linear part plus a rank-k
correction (k = readouts + controller states, 4 for the adaptive law) solved by the Woodbury
identity with a k x k matrix; :math:`J_\nu = \partial\nu/\partial(Pz)` comes from central
differences at the start of each step, so every step runs a near-exact Newton iteration. Where
the split's linear part is diagonalizable the integrator runs in its modal coordinates
:math:`z = Tw` (:class:`flexmodal.engine.modal.ModalForm`, one mode of each conjugate pair):
:math:`M = I - a\Lambda` is inverted elementwise; otherwise in the closed loop's own
coordinates, :math:`M^{-1}` computed once per step size (sizes are quantized to
:math:`2^{j/4}` so they recur). In modal coordinates the step can run as one compiled casadi
function (:mod:`flexmodal.engine.trbdf2a_kernel`), the numpy step repeating an attempt whose
fixed number of Newton iterations did not converge.

Error estimate (Hosea & Shampine 1996): the third-order quadrature
:math:`\hat z_{n+1} = z_n + h[\tfrac{1-w}3 f_n + \tfrac{3w+1}3 f_\gamma + \tfrac d3 f_{n+1}]`,
:math:`w = \sqrt2/4`, :math:`d = \gamma/2`, minus :math:`z_{n+1}`, filtered by Newton's matrix
(which damps its stiff components, as in Shampine's filtering for stiff problems). It is
measured on every signal (but the tip force and shear rate, as ``"etdrk4"``) and controller
state against ``rtol`` times the signal's running maximum (max norm). Steps with
:math:`\varepsilon > 1` are rejected; the step is resized by :math:`0.9\varepsilon^{-1/3}`
within [0.2, 4].

Dense output: on each step the cubic Hermite interpolant of :math:`(z_n, f_n, z_{n+1},
f_{n+1})` (fourth order, above the method's third-order local error), evaluated on the output
grid. Controller states are projected onto the law's bounds after every step, as the fixed-step
methods do.
"""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np

from flexmodal.engine.adaptive import DEFAULT_H0, MAX_ATTEMPTS, AdaptiveIntegrator, StepSizeController, too_many_steps
from flexmodal.engine.integrate import check_state
from flexmodal.engine.modal import KeptModes

__all__ = ["DEFAULT_RTOL_TRBDF2", "EMBEDDED", "GAMMA", "NEWTON_TOL", "STAGE2", "AdaptiveTRBDF2"]

#: Default relative tolerance of ``method="trbdf2a"`` (docs/simulation.md §6: no less accurate
#: in theta, y(L) and F than the fixed-step ``"trbdf2"`` at dt = 5e-4 on the paper scenario).
DEFAULT_RTOL_TRBDF2 = 5e-7

#: Signals left out of the error norm (as in flexmodal.engine.etdrk4).
UNMONITORED = ("lxxx_L_t", "F", "lxxx_L", "lL_t")

#: TR-BDF2's gamma = 2 - sqrt(2): the first stage ends at t + gamma h.
GAMMA = 2.0 - math.sqrt(2.0)
#: (1 / (gamma(2 - gamma)), (1 - gamma)^2 / (gamma(2 - gamma))): the second stage's right-hand side.
STAGE2 = (1.0 / (GAMMA * (2.0 - GAMMA)), (1.0 - GAMMA) ** 2 / (GAMMA * (2.0 - GAMMA)))
_W = math.sqrt(2.0) / 4.0
#: Weights of f_n, f_gamma, f_n+1 in the embedded third-order quadrature.
EMBEDDED = ((1.0 - _W) / 3.0, (3.0 * _W + 1.0) / 3.0, GAMMA / 6.0)
#: Newton's tolerance: the last update at most NEWTON_TOL (1 + max|state|).
NEWTON_TOL = 1e-10
_QUANT = 4  # step sizes h_ref 2^(j/_QUANT)
_MAX_NEWTON = 8
_MAX_EVENT_REJECTIONS = 4


class AdaptiveTRBDF2(AdaptiveIntegrator):
    """Integrate a split closed loop adaptively with TR-BDF2; states on any grid.

    Parameters
    ----------
    split : flexmodal.engine.split.AffineSplit
    disturbance : callable
        t -> (p1, p2) (the shifted disturbance of a moving reference, ClosedLoop.shifted).
    rtol : float
        Relative tolerance on every monitored signal and controller state, in
        :data:`flexmodal.engine.adaptive.RTOL_RANGE`.
    h_max : float, optional
        Largest step [s].
    modal : flexmodal.engine.modal.ModalForm, optional
        Integrate in these modal coordinates (None: the closed loop's own).
    kernel : flexmodal.engine.trbdf2a_kernel.TRBDF2Kernel, optional
        The step as one compiled function (modal coordinates only); None: numpy.
    """

    method = "trbdf2a"
    error_order = 2

    def __init__(self, split, disturbance, rtol=DEFAULT_RTOL_TRBDF2, h_max=None, modal=None, kernel=None):
        super().__init__(split, disturbance, rtol, h_max, modal, kernel)
        self.cl = cl = split.cl
        self.n_xi = split.n_xi
        P, self.q = split.input_rows, split.R.shape[0]
        keep = [i for i, nm in enumerate(split.names) if nm not in UNMONITORED]
        monitor = np.vstack([split.Sz[keep], split.xi_selector])
        self.lin = lin = _Dense(split) if modal is None else _Modal(split, modal)
        # T and rows(C) on all modal coordinates: the outputs of a run are formed like those of "etdrk4"
        self.mf: Any = cast(Any, lin if modal is None else modal)  # a _Dense or a ModalForm: both have T, rows
        self.P, self.monitor, self.xi = lin.on(P), lin.on(monitor), lin.xi
        self.bounds = cl.controller.state_bounds(cl.p)
        if self.bounds is not None:  # within rounding of a bound counts as at it
            b0, b1 = (np.asarray(b, dtype=float) for b in self.bounds)
            tol = 1e-12 * np.maximum(1.0, np.maximum(np.abs(b0), np.abs(b1)))
            self._near = (b0 + tol, b1 - tol)
        self.signal_rows = self.mf.rows(split.Sz)
        if kernel is not None:
            if modal is None:
                raise ValueError("the compiled TR-BDF2 step runs in modal coordinates: pass modal")
            kernel.start(self)
        self._held = None
        self._cache = {}  # quantized step index -> factors of Newton's matrix
        self._accepted = self.n_factor = 0
        self.n_repeated = 0  # compiled attempts repeated by the numpy step (Newton not converged)

    # --- the split's right-hand side and Newton's matrix --------------------------------------
    def _d(self, t):
        return np.asarray(self.dist(t), dtype=float)[:2]

    def _u(self, w):
        """The law's inputs (readouts without offsets, controller states) from the state w."""
        return (self.P @ w).real

    def f(self, w, t, d):
        """f(w, t) = A w + B_N nu(P w, t) (in the integrator's coordinates, :attr:`lin`), with the
        rates of the controller states held at a bound zeroed (the projection).
        """
        v = self.split.forcing_from(self._u(w), self.q, d, t)
        if self._held is not None:
            v[2 : 2 + self.n_xi][self._held] = 0.0
        return self.lin.apply(w, v)

    def _at_bounds(self, z):
        """Masks of the controller states at their lower and upper bounds (to rounding)."""
        xi = z[self.xi].real
        return xi <= self._near[0], xi >= self._near[1]

    def _hold(self, z, t, d):
        """Controller states at a bound whose rate points outwards are held for the step."""
        self._held = None
        if self.bounds is None:
            return
        lo, hi = self._at_bounds(z)
        if (lo | hi).any():
            rate = self.split.forcing_from(self._u(z), self.q, d, t)[2 : 2 + self.n_xi]
            held = (lo & (rate < 0)) | (hi & (rate > 0))
            self._held = held if held.any() else None

    def _jac_nu(self, z, t, d):
        """D nu / d (P z) at z by central differences (one batched evaluation of the law)."""
        u0 = self._u(z)
        k = len(u0)
        eps = 1e-6 * np.maximum(1.0, np.abs(u0))
        U = np.repeat(u0[:, None], 2 * k, axis=1)
        U[np.arange(k), np.arange(k)] += eps
        U[np.arange(k), k + np.arange(k)] -= eps
        D = np.repeat(d[:, None], 2 * k, axis=1)
        sp, q = self.split, self.q
        F = sp.forcing(U[:q] + sp.Rd @ D + sp.Rc[:, None], U[q:], D, None if t is None else np.full(2 * k, t))
        J = (F[:, :k] - F[:, k:]) / (2 * eps)
        if self._held is not None:
            J[2 : 2 + self.n_xi][self._held] = 0.0
        return J

    def _factors(self, j, h):
        if j not in self._cache:
            self._cache[j] = self.lin.factor(GAMMA * h / 2, self.P)
            self.n_factor += 1
        return self._cache[j]

    def _solver(self, fac, Jnu, a):
        """X -> (I - a(A + B_N J_nu P))^-1 x by the Woodbury identity on M^-1 = (I - aA)^-1."""
        Minv, W, PW = fac
        WJ = a * (W @ Jnu)
        C = np.linalg.inv(np.eye(Jnu.shape[1]) - a * (PW @ Jnu))
        P, minv = self.P, self.lin.minv

        def solve(x):  # the readouts P y are real (in modal coordinates: to rounding, taken real so
            y = minv(Minv, x)  # that a conjugate-antisymmetric rounding error is not fed back)
            return y + WJ @ (C @ (P @ y).real)

        return solve

    def _newton(self, solve, a, r, guess, t, d, scale):
        """Solve z - a f(z, t) = r by Newton (``solve`` applies the inverse of its matrix);
        returns z or None.
        """
        z = guess
        for _ in range(_MAX_NEWTON):
            dz = solve(z - a * self.f(z, t, d) - r)
            z = z - dz
            size = np.abs(dz).max()
            if not math.isfinite(size):
                return None
            if size <= NEWTON_TOL * scale:
                return z
        return None

    # --- one step ------------------------------------------------------------------------------
    def _attempt(self, z, fz, t, d, h, fac):
        """One step from (z, fz) at t: (z1, f1, the monitored rows of the error estimate, d(t + h)),
        or None where Newton does not converge. The compiled step where there is one (its Newton
        iterations fixed in number, checked after), the numpy step otherwise or where it did not
        converge.
        """
        scale = 1.0 + np.abs(z).max()
        if self.kernel is not None:
            out = self.kernel.attempt(z, fz, t, h, fac[0], self._held, scale)
            if out is not None:
                return (*out, self._d(t + h))
            self.n_repeated += 1
        out = self._step(z, fz, t, h, fac, self._jac_nu(z, t, d), scale)
        return None if out is None else (out[0], out[1], (self.monitor @ out[2]).real, out[3])

    def _step(self, z, fz, t, h, fac, Jnu, scale):
        a = GAMMA * h / 2
        tg, t1 = t + GAMMA * h, t + h
        dg, d1 = self._d(tg), self._d(t1)
        solve = self._solver(fac, Jnu, a)
        r1 = z + a * fz
        zg = self._newton(solve, a, r1, z + GAMMA * h * fz, tg, dg, scale)
        if zg is None:
            return None
        fg = (zg - r1) / a
        r2 = STAGE2[0] * zg - STAGE2[1] * z
        z1 = self._newton(solve, a, r2, zg + (1 - GAMMA) * h * fg, t1, d1, scale)
        if z1 is None:
            return None
        f1 = (z1 - r2) / a
        est = h * (EMBEDDED[0] * fz + EMBEDDED[1] * fg + EMBEDDED[2] * f1) - (z1 - z)
        return z1, f1, solve(est), d1  # the estimate filtered by Newton's matrix

    def _project(self, z):
        """Clip the controller states; returns (z, mask of clipped states)."""
        if self.bounds is None:
            return z, None
        xi = z[self.xi].real
        c = np.minimum(np.maximum(xi, self.bounds[0]), self.bounds[1])
        hit = c != xi
        if hit.any():
            z = z.copy()
            z[self.xi] = c
            return z, hit
        return z, None

    def _event_error(self, z1, raw, hit, t1, d1, h, floor):
        """Error of the projection over a step, in units of rtol: the overshoot of a state that
        reached its bound inside the step, and the motion a held state would have had if it was
        released inside the step (its rate at the end points inwards). Either is O(h), so the
        steps shrink onto the instant the projection switches (at most ``_MAX_EVENT_REJECTIONS``
        times in a row: where the rate chatters at the bound, with the grid modes in
        l_xxxt(L), the step is then accepted).
        """
        if self.bounds is None or (hit is None and self._held is None):
            return 0.0
        ev = np.zeros(self.n_xi)
        if hit is not None:
            ev = np.where(hit, np.abs(raw - z1[self.xi].real), 0.0)
        if self._held is not None:
            rate = self.split.forcing_from(self._u(z1), self.q, d1, t1)[2 : 2 + self.n_xi]
            lo, hi = self._at_bounds(z1)
            inward = (lo & (rate > 0)) | (hi & (rate < 0))
            ev = np.maximum(ev, np.where(self._held & inward, np.abs(rate) * h, 0.0))
        return float(np.max(ev / floor)) / self.rtol

    def run(self, z0, t_out, progress=None, h0=None):
        """Integrate from t_out[0] to t_out[-1]; returns self (outputs on any grid: :meth:`dense`).

        Raises SimulationDiverged if a state exceeds 1e12 or the run needs more than
        ``MAX_ATTEMPTS`` attempts.
        """
        t_out = self.output_times(t_out)
        h0 = DEFAULT_H0 if h0 is None else float(h0)
        self._accepted = self.n_rejected = self.n_repeated = 0
        t, t_end = float(t_out[0]), float(t_out[-1])
        h_max = self.h_max or (t_end - t) / 8
        z = self.lin.from_state(np.asarray(z0, dtype=float))
        d = self._d(t)
        fz = self.f(z, t, d)
        T, Zs, Fs = [t], [z], [fz]
        mon = self.monitor
        peak = np.abs((mon @ z).real)
        h_ref = 1e-6
        j = math.floor(_QUANT * math.log2(h0 / h_ref))
        n_ev = 0  # consecutive rejections for the projection's switch
        while t < t_end:
            if self._accepted + self.n_rejected >= MAX_ATTEMPTS:
                raise too_many_steps(self.method, t, h_ref * 2 ** (j / _QUANT), MAX_ATTEMPTS)
            h = h_ref * 2.0 ** (j / _QUANT)
            last = t + h >= t_end - 1e-12 * max(1.0, t_end)
            if last:
                h = t_end - t
            jj = ("end", h) if last else j
            fac = self._factors(jj, h)
            held = self._held
            self._hold(z, t, d)
            if held is not None or self._held is not None:
                fz = self.f(z, t, d)
            out = self._attempt(z, fz, t, d, h, fac)
            if out is None:
                self.n_rejected += 1
                j -= 2 * _QUANT  # Newton failed: a quarter of the step
                continue
            z1, f1, em, d1 = out
            if self._held is not None:  # held states stay exactly where they are
                held_at = self.xi[self._held]
                z1[held_at] = z[held_at]
            raw = z1[self.xi].real
            z1, hit = self._project(z1)
            m1 = np.abs((mon @ z1).real)
            floor = np.maximum(peak, m1)
            floor = np.maximum(np.maximum(floor, 1e-3 * floor.max()), 1e-300)
            err = np.abs(em / floor).max() / self.rtol
            ev = self._event_error(z1, raw, hit, t + h, d1, h, floor[len(floor) - self.n_xi :])
            if n_ev >= _MAX_EVENT_REJECTIONS:
                ev = 0.0  # a chattering projection: accept rather than chase every switch
            if max(err, ev) > 1.0:
                self.n_rejected += 1
                n_ev = n_ev + 1 if ev > 1.0 else 0
                # the smaller of the error's factor and the projection event's (its error is O(h))
                fct = min(self.controller.factor(err), max(StepSizeController.SHRINK, 0.9 / max(ev, 1e-300)))
                j += min(-1, math.floor(_QUANT * math.log2(fct)))
                continue
            if hit is not None:
                f1 = self.f(z1, t + h, d1)
            if not np.isfinite(z1).all() or np.abs(z1).max() >= 1e12:
                check_state(self.cl, self.lin.to_state(z1), t + h, self.lin.to_state(z))
            t, z, fz, d = t + h, z1, f1, d1
            n_ev = 0
            peak = np.maximum(peak, m1)
            T.append(t)
            Zs.append(z)
            Fs.append(fz)
            self._accepted += 1
            if progress is not None:
                progress((t - t_out[0]) / (t_end - t_out[0]))
            fct = self.controller.factor(err)
            j += math.floor(_QUANT * math.log2(fct))
            j = min(j, math.floor(_QUANT * math.log2(h_max / h_ref)))
        self.t_steps, self._Z, self._F = np.array(T), np.array(Zs), np.array(Fs)
        return self

    @property
    def n_steps(self) -> int:
        return self._accepted

    def dense(self, C, t_out):
        """Real outputs C w on the times t_out (within the run) from the cubic Hermite dense
        output, shape (n_t, rows of C); C is on all modal coordinates (``mf.rows``).
        """
        C = self.lin.restrict(np.atleast_2d(C))
        return hermite(self.t_steps, (self._Z @ C.T).real, (self._F @ C.T).real, t_out)


class _Dense:
    """The linear part in the closed loop's own coordinates (z = w): Newton's matrix
    I - aA inverted densely, once per step size.
    """

    name = "state"

    def __init__(self, split):
        n = split.A.shape[0]
        self.A, self.B, self.T = split.A, split.BN, np.eye(n)
        self.xi = np.arange(split.i_xi, n)

    @staticmethod
    def rows(C):
        return C

    on = restrict = rows

    @staticmethod
    def from_state(z):
        return z.copy()

    @staticmethod
    def to_state(w):
        return w

    def apply(self, w, v):
        return self.A @ w + self.B @ v

    def factor(self, a, P):
        """(M^-1, M^-1 B_N, P M^-1 B_N) for M = I - aA."""
        Minv = np.linalg.inv(np.eye(len(self.A)) - a * self.A)
        W = Minv @ self.B
        return Minv, W, P @ W

    @staticmethod
    def minv(Minv, x):
        return Minv @ x


class _Modal:
    r"""The linear part in modal coordinates z = T w (:class:`flexmodal.engine.modal.ModalForm`),
    one mode of each conjugate pair carried (its partner is its conjugate; the rows reading the
    state weight it twice): A is the diagonal :math:`\Lambda`, so :math:`I - a\Lambda` is inverted
    elementwise and a Newton iteration costs O(n k) instead of O(n^2). The controller states keep
    their own coordinates (the modal form leaves the states on which A is zero alone).
    """

    name = "modal"

    def __init__(self, split, mf):
        self._km = km = KeptModes(mf)
        self.lam, self.B = km.lam, km.Bm
        self.on, self.restrict = km.rows, km.restrict  # rows of the state / of all modal coordinates
        sel = mf.T[split.i_xi :]  # rows of the controller states: unit vectors of the modal form
        xi_full = np.abs(sel).argmax(axis=1)
        if (
            not np.array_equal(sel[np.arange(len(xi_full)), xi_full], np.ones(len(xi_full)))
            or np.count_nonzero(sel) != len(xi_full)
            or not np.isin(xi_full, km.index).all()
        ):
            raise ValueError("the modal form does not keep the controller states as coordinates")
        self.xi = np.searchsorted(km.index, xi_full)

    def from_state(self, z):
        return self._km.Tinv @ z

    def to_state(self, w):
        return (self._km.T @ w).real

    def apply(self, w, v):
        return self.lam * w + self.B @ v

    def factor(self, a, P):
        """(1 / (1 - a lambda), its product with B_m, P times that: real but for rounding)."""
        dinv = 1.0 / (1.0 - a * self.lam)
        W = dinv[:, None] * self.B
        return dinv, W, (P @ W).real

    @staticmethod
    def minv(dinv, x):
        return dinv * x


def hermite(T, Z, F, t_out):
    """Cubic Hermite interpolation of the states Z (slopes F) at the step times T onto t_out
    (sorted): per step one product of the (points x 4) basis with its 4 end values.
    """
    t_out = np.asarray(t_out, dtype=float)
    k = np.clip(np.searchsorted(T, t_out, side="right") - 1, 0, len(T) - 2)
    out = np.empty((len(t_out), Z.shape[1]))
    edges = np.flatnonzero(np.diff(k)) + 1
    for a, b in zip(np.concatenate([[0], edges]), np.concatenate([edges, [len(k)]]), strict=True):
        j = k[a]
        h = T[j + 1] - T[j]
        s = (t_out[a:b] - T[j]) / h
        s2, s3 = s * s, s * s * s
        basis = np.column_stack([2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, 3 * s2 - 2 * s3, (s3 - s2) * h])
        out[a:b] = basis @ np.vstack([Z[j], F[j], Z[j + 1], F[j + 1]])
    return out
