r"""Adaptive fourth-order exponential integrator on the closed loop's modal split, with
exponential dense output onto the output grid (docs/simulation.md §3, method ``"etdrk4"``).

On :math:`\dot w = \Lambda w + B_m\nu(w, t)` (modal coordinates, :mod:`flexmodal.engine.modal`)
one step of size :math:`h` is Cox & Matthews' ETDRK4 (2002),

.. math::

    a &= e^{h\Lambda/2}w_n + \tfrac h2\varphi_1(\tfrac{h\Lambda}2) B_m\nu_n, \quad
    b = e^{h\Lambda/2}w_n + \tfrac h2\varphi_1(\tfrac{h\Lambda}2) B_m\nu_a, \\
    c &= e^{h\Lambda/2}a + \tfrac h2\varphi_1(\tfrac{h\Lambda}2) B_m(2\nu_b - \nu_n), \\
    w_{n+1} &= e^{h\Lambda}w_n + h\,[\varphi_1 B_m c_0 + \varphi_2 B_m c_1 + 2\varphi_3 B_m c_2],

with :math:`\nu(\sigma) = c_0 + c_1\sigma + c_2\sigma^2` the quadratic through :math:`\nu_n`,
:math:`(\nu_a + \nu_b)/2` and :math:`\nu_c` at :math:`\sigma = 0, \tfrac12, 1`: the step is the
exact solution for that forcing. The error estimate has two parts: replacing :math:`\nu_c` by
:math:`\nu(w_{n+1})` (which the next step needs anyway) changes the step by
:math:`h(4\varphi_3 - \varphi_2)B_m(\nu_{n+1} - \nu_c)`; and the forcing evaluated at
:math:`\sigma = 3/4` (state from the dense output) against the quadratic gives a cubic
correction :math:`\kappa\,\sigma(\sigma - \tfrac12)(\sigma - 1)` whose effect is
:math:`h(6\varphi_4 - 3\varphi_3 + \tfrac12\varphi_2)B_m\kappa` (this part sees a forcing that
depends on time only, such as a disturbance). The sum is measured on every signal (but the tip
force and shear rate, see ``UNMONITORED``) and controller state against ``rtol`` times the
signal's running maximum. Steps are rejected
when :math:`\|\varepsilon\| > 1` and resized by :math:`0.9\,\|\varepsilon\|^{-1/4}` (within
[0.2, 4]). The linear part, stiff or not, is exact at any step, so the step follows the
nonlinearity only (a few hundred steps for the paper's 20 s run).

Dense output: inside a step the same forcing polynomial is integrated exactly to any time,
mode by mode: :math:`\varphi`-series for the slow modes (:math:`|h\lambda| < 1`), the
polynomial particular solution plus a free exponential for the others. The output grid is
therefore independent of the step: ``dt`` only says where the signals are reported.
"""

from __future__ import annotations

import math

import numpy as np

from flexmodal.engine.integrate import SimulationDiverged, check_state
from flexmodal.engine.modal import ModalForm, phi_functions

__all__ = ["AdaptiveETD", "DEFAULT_RTOL"]

#: Default relative tolerance of ``method="etdrk4"`` (docs/simulation.md §6: meets the accuracy
#: of scipy Radau at rtol = 1e-4 on the paper scenario).
DEFAULT_RTOL = 3e-7

#: Signals left out of the error norm: the tip-shear rate and the tip force that feeds it back
#: carry the stiff tip relation and the grid modes; their accuracy follows from the others
#: (docs/simulation.md §6 measures it).
UNMONITORED = ("lxxx_L_t", "F")

_SAFETY, _GROW, _SHRINK = 0.9, 4.0, 0.2
_MAX_STEPS = 200_000


class _Step:
    """Dense-output data of one accepted step: w(t0 + s) for 0 <= s <= h."""

    __slots__ = ("t0", "h", "w", "beta")

    def __init__(self, t0, h, w, beta):
        self.t0, self.h, self.w, self.beta = t0, h, w, beta


def _exp_grid(s, lam):
    """exp(s_j lam_i) for sorted times s; where s is uniform, from exp(s_0 lam) by repeated
    doubling of the block of powers of exp(ds lam) (log2(len(s)) products, no long recursion)."""
    m = len(s)
    if m > 2:
        ds = (s[-1] - s[0]) / (m - 1)
        if np.max(np.abs(np.diff(s) - ds)) <= 1e-9 * ds:
            out = np.empty((m, len(lam)), dtype=complex)
            out[0] = np.exp(s[0] * lam)
            k = 1
            while k < m:
                j = min(k, m - k)
                out[k:k + j] = out[:j] * np.exp((k * ds) * lam)
                k += j
            return out
    return np.exp(np.outer(s, lam))


def _conjugate_weights(lam, T):
    """Modes to evaluate and their weights: real modes once, one of each conjugate pair twice."""
    n = len(lam)
    used, weight = np.ones(n, bool), np.ones(n)
    i = 0
    while i < n:
        if lam[i].imag > 0 and i + 1 < n and lam[i + 1] == np.conj(lam[i]) \
                and np.array_equal(T[:, i + 1], np.conj(T[:, i])):
            used[i + 1], weight[i] = False, 2.0
            i += 2
        else:
            i += 1
    return used, weight


class AdaptiveETD:
    """Integrate a split closed loop adaptively; evaluate any linear output on any grid.

    Parameters
    ----------
    split : flexmodal.engine.split.AffineSplit
    disturbance : callable
        t -> (p1, p2).
    rtol : float
        Relative tolerance on every signal and controller state (scaled by its running maximum).
    modal : ModalForm, optional
        Reuse a decomposition.
    """

    def __init__(self, split, disturbance, rtol=DEFAULT_RTOL, modal=None, h_max=None):
        if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 1e-13 <= rtol <= 1e-1):
            raise ValueError(f"rtol must be a number in [1e-13, 0.1], got {rtol!r}")
        self.split, self.dist, self.rtol = split, disturbance, float(rtol)
        self.mf = mf = modal or ModalForm(split)
        self.lam, self.Bm = mf.lam, mf.Bm
        self.Rw = mf.rows(split.R)  # readouts on the modal state
        n_xi, i_xi = split.n_xi, split.i_xi
        sel = np.zeros((n_xi, mf.n))
        sel[:, i_xi:] = np.eye(n_xi)
        self.i_xi, self.n_xi = i_xi, n_xi
        self.Txi = mf.rows(sel)  # controller states on the modal state
        self._P = np.vstack([self.Rw, self.Txi])  # readouts and controller states in one product
        self._q = self.Rw.shape[0]
        self.Txi_inv = mf.Tinv[:, i_xi:]
        self.signal_rows = mf.rows(split.Sz)  # every signal, for the dense output
        keep = [i for i, nm in enumerate(split.names) if nm not in UNMONITORED]
        self.monitor = mf.rows(np.vstack([split.Sz[keep], sel]))  # the error is measured on these
        self.steps, self.n_rejected, self.n_nu = [], 0, 0
        self.h_max = h_max
        self._used, self._weight = _conjugate_weights(self.lam, mf.T)
        self._zero = self.lam == 0
        bounds = split.cl.controller.state_bounds(split.cl.p)
        self.bounds = bounds

    # ------------------------------------------------------------------------------------------
    def _nu(self, w, t):
        self.n_nu += 1
        d = np.asarray(self.dist(t), dtype=float)
        u = (self._P @ w).real
        return self.split.forcing_from(u, self._q, d, t)

    def _project(self, w):
        if self.bounds is not None:
            xi = (self.Txi @ w).real
            clipped = np.clip(xi, self.bounds[0], self.bounds[1])
            if np.any(clipped != xi):
                w = w + self.Txi_inv @ (clipped - xi)
        return w

    def _group(self, y):
        """Controller states share one scale (weights of one network are one vector)."""
        if self.n_xi:
            y = y.copy()
            y[-self.n_xi:] = y[-self.n_xi:].max()
        return y

    def state(self, w) -> np.ndarray:
        """Closed-loop state z = Re(T w)."""
        return (self.mf.T @ w).real

    def _diverged(self, w, w_prev, t):
        check_state(self.split.cl, self.state(w), t, self.state(w_prev))
        raise SimulationDiverged(f"simulation diverged at t = {t:.6g} s: the adaptive step collapsed")

    def run(self, z0, t_final, h0=None, progress=None, fixed_h=None):
        """Integrate from z0 at t = 0 to t_final; keeps the dense-output data of every step.
        ``fixed_h`` switches the step control off (every step of that size is accepted: for
        order checks).

        Raises SimulationDiverged (naming the time and the signal) if a signal exceeds 1e12 or
        the step size collapses."""
        lam, Bm = self.lam, self.Bm
        w = self.mf.to_modal(np.asarray(z0, dtype=float))
        t, T = 0.0, float(t_final)
        h = min(fixed_h or h0 or 1e-3, T)
        if self.h_max:
            h = min(h, self.h_max)
        nu0 = self._nu(w, 0.0)
        ymax = self._group(np.abs((self.monitor @ w).real))
        steps = self.steps
        while t < T * (1 - 1e-14):
            if len(steps) + self.n_rejected > _MAX_STEPS:
                raise RuntimeError(f"more than {_MAX_STEPS} steps before t = {t:g} s")
            h = min(h, T - t)
            mf = self.mf
            E, P1, P2, P3, P4 = phi_functions(h * lam, kmax=4, n_small=mf.n_small(h))
            E2, Q1 = phi_functions(0.5 * h * lam, kmax=1, n_small=mf.n_small(0.5 * h))
            Q1 = 0.5 * h * Q1
            Ew2 = E2 * w
            a = Ew2 + Q1 * (Bm @ nu0)
            nua = self._nu(a, t + 0.5 * h)
            b = Ew2 + Q1 * (Bm @ nua)
            nub = self._nu(b, t + 0.5 * h)
            c = E2 * a + Q1 * (Bm @ (2.0 * nub - nu0))
            nuc = self._nu(c, t + h)
            c1 = -3.0 * nu0 + 2.0 * (nua + nub) - nuc
            c2 = 2.0 * (nu0 - nua - nub + nuc)
            beta = (Bm @ nu0, Bm @ c1, Bm @ c2)
            w1 = E * w + h * (P1 * beta[0] + P2 * beta[1] + 2.0 * P3 * beta[2])
            if not np.all(np.isfinite(w1)) or np.abs(self.monitor @ w1).max(initial=0.0) >= 1e12:
                self._diverged(w1, w, t + h)
            w1 = self._project(w1)
            nu1 = self._nu(w1, t + h)
            # the forcing at 3/4 of the step (state from the dense output) against its quadratic:
            # a cubic correction k s(s - 1/2)(s - 1), k = -64/3 (nu(3/4) - p(3/4))
            R0, R1, R2, R3 = phi_functions(0.75 * h * lam, n_small=mf.n_small(0.75 * h))
            s4 = 0.75 * h
            wq = R0 * w + s4 * (R1 * beta[0] + 0.75 * R2 * beta[1] + 2.0 * 0.5625 * R3 * beta[2])
            kap = (-64.0 / 3.0) * (self._nu(wq, t + s4) - (nu0 + 0.75 * c1 + 0.5625 * c2))
            est_w = h * ((4.0 * P3 - P2) * (Bm @ (nu1 - nuc)) + (6.0 * P4 - 3.0 * P3 + 0.5 * P2) * (Bm @ kap))
            est = (self.monitor @ est_w).real
            y1 = np.abs((self.monitor @ w1).real)
            scale = self.rtol * np.maximum(np.maximum(ymax, y1), 1e-300)
            err = float(np.max(np.abs(est) / scale)) if est.size else 0.0
            if fixed_h:
                err = 0.0
            if err <= 1.0:
                steps.append(_Step(t, h, w, beta))
                t += h
                w, nu0 = w1, nu1
                ymax = np.maximum(ymax, self._group(y1))
                if progress is not None:
                    progress(t / T)
                fac = 1.0 if fixed_h else _GROW if err == 0.0 else min(_GROW, _SAFETY * err ** -0.25)
            else:
                self.n_rejected += 1
                fac = max(_SHRINK, _SAFETY * err ** -0.25)
                if h * fac < 1e-12 * max(T, 1.0):
                    self._diverged(w1, w, t + h)
            h *= fac
            if self.h_max:
                h = min(h, self.h_max)
        self.w_final = w
        return self

    # ------------------------------------------------------------------------------------------
    def dense(self, C_modal, t_out):
        r"""Real outputs :math:`\mathrm{Re}(C_m w(t))` at the sorted times ``t_out`` (within the run),
        shape (len(t_out), rows of C_m), from the steps' exact forcing polynomials."""
        t_out = np.asarray(t_out, dtype=float)
        out = np.empty((len(t_out), C_modal.shape[0]))
        starts = np.array([s.t0 for s in self.steps])
        k = np.clip(np.searchsorted(starts, t_out, side="left") - 1, 0, len(self.steps) - 1)
        _, first_idx = np.unique(k, return_index=True)
        ends = np.append(first_idx[1:], len(t_out))
        for a, b in zip(first_idx, ends):
            st = self.steps[k[a]]
            out[a:b] = self._dense_step(st, C_modal, t_out[a:b] - st.t0)
        return out

    def _dense_step(self, st, C, s):
        lam, h, w = self.lam, st.h, st.w
        b0, b1, b2 = st.beta
        res = np.zeros((len(s), C.shape[0]), dtype=complex)
        s = np.asarray(s, dtype=float)
        s1 = s[:, None]
        zero, wgt = self._zero, self._weight
        if zero.any():  # lambda = 0 (controller states): the forcing polynomial integrated
            g = w[zero] + s1 * b0[zero] + (s1**2 / (2 * h)) * b1[zero] + (s1**3 / (3 * h**2)) * b2[zero]
            res += g @ C[:, zero].T
        x = np.abs(h * lam)
        slow = self._used & ~zero & (x < 1e-2)
        if slow.any():  # |h lambda| < 1e-2: phi series
            P0, P1, P2, P3 = phi_functions(np.outer(s, lam[slow]))
            g = (P0 * w[slow] + s1 * P1 * b0[slow] + (s1**2 / h) * P2 * b1[slow]
                 + 2.0 * (s1**3 / h**2) * P3 * b2[slow])
            res += g @ (C[:, slow] * wgt[slow]).T
        fast = self._used & (x >= 1e-2)
        if fast.any():  # particular solution of the polynomial forcing plus a free exponential
            lf = lam[fast]
            a0, a1, a2 = b0[fast], b1[fast] / h, b2[fast] / h**2
            q2 = -a2 / lf
            q1 = -(a1 + 2.0 * a2 / lf) / lf
            q0 = (q1 - a0) / lf
            Cf = C[:, fast] * wgt[fast]
            E, M = _exp_grid(s, lf), (Cf * (w[fast] - q0)).T
            res += E.real @ M.real - E.imag @ M.imag  # the real part is all that is kept
            res += (Cf @ q0)[None, :] + s1 * (Cf @ q1)[None, :] + s1**2 * (Cf @ q2)[None, :]
        return res.real

    @property
    def n_steps(self) -> int:
        return len(self.steps)
