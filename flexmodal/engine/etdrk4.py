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

Step sizes are quantized (:func:`quantized`) so that the phi-tables of a size are computed once
(:func:`step_table`, cached). The step itself runs in numpy (:meth:`AdaptiveETD.attempt`) or as
one compiled casadi function (:mod:`flexmodal.engine.kernel`), with the same formulas.

Dense output (:mod:`flexmodal.engine.etd_dense`): inside a step the same forcing polynomial is
integrated exactly to any time, mode by mode. The output grid is therefore independent of the
step: ``dt`` only says where the signals are reported.
"""

from __future__ import annotations

import math

import numpy as np

from flexmodal.engine.adaptive import DEFAULT_H0, MAX_ATTEMPTS, AdaptiveIntegrator, too_many_steps
from flexmodal.engine.etd_dense import dense_output
from flexmodal.engine.integrate import SimulationDiverged, check_state
from flexmodal.engine.modal import KeptModes, ModalForm, phi_functions

__all__ = ["DEFAULT_RTOL", "AdaptiveETD", "quantized", "step_table"]

#: Default relative tolerance of ``method="etdrk4"`` (docs/simulation.md §6: meets the accuracy
#: of scipy Radau at rtol = 1e-4 on the paper scenario).
DEFAULT_RTOL = 3e-7

#: Signals left out of the error norm: the tip-shear rate and the tip force that feeds it back
#: carry the stiff tip relation and the grid modes; their accuracy follows from the others
#: (docs/simulation.md §6 measures it).
UNMONITORED = ("lxxx_L_t", "F")


class _Step:
    """One accepted step: start t0, size h, modal state w at the start (all coordinates)."""

    __slots__ = ("h", "t0", "w")

    def __init__(self, t0, h, w):
        self.t0, self.h, self.w = t0, h, w


def quantized(h):
    """The step size used for a proposal h: the largest 2^(j/8) s <= h (integer j), so that
    steps repeat and their phi-function tables are computed once (a step at most 9 % below the
    proposal).
    """
    return 2.0 ** (math.floor(8.0 * math.log2(h) + 1e-9) / 8.0)


def step_table(lam, h):
    """The step's coefficient arrays on the modes lam (complex, rows):
    E, h phi1, h phi2, 2h phi3 (at h lam); E2, (h/2) phi1 (at h lam / 2); R0, s R1, 0.75 s R2,
    1.125 s R3 (at s lam, s = 3h/4); h(4 phi3 - phi2), h(6 phi4 - 3 phi3 + phi2 / 2).
    """
    m = len(lam)
    x = np.concatenate([h * lam, 0.5 * h * lam, 0.75 * h * lam])
    E, P1, P2, P3, P4 = (p.reshape(3, m) for p in phi_functions(x, kmax=4))  # one call for all three
    s4 = 0.75 * h
    E2, Q1 = E[1], P1[1]
    R0, R1, R2, R3 = E[2], P1[2], P2[2], P3[2]
    E, P1, P2, P3, P4 = E[0], P1[0], P2[0], P3[0], P4[0]
    return np.array(
        [
            E,
            h * P1,
            h * P2,
            2.0 * h * P3,
            E2,
            0.5 * h * Q1,
            R0,
            s4 * R1,
            0.75 * s4 * R2,
            1.125 * s4 * R3,
            h * (4.0 * P3 - P2),
            h * (6.0 * P4 - 3.0 * P3 + 0.5 * P2),
        ]
    )


class AdaptiveETD(AdaptiveIntegrator):
    """Integrate a split closed loop adaptively; evaluate any linear output on any grid.

    Only one mode of each conjugate pair is carried (its partner is its conjugate), so every
    array below is over the ``n_used`` modes kept.

    Parameters
    ----------
    split : flexmodal.engine.split.AffineSplit
    disturbance : callable
        t -> (p1, p2).
    rtol : float
        Relative tolerance on every signal and controller state (scaled by its running maximum),
        in :data:`flexmodal.engine.adaptive.RTOL_RANGE`.
    modal : ModalForm, optional
        Reuse a decomposition.
    h_max : float, optional
        Largest step [s].
    kernel : StepKernel or None
        The step as one compiled function (:mod:`flexmodal.engine.kernel`); None: numpy.
    """

    method = "etdrk4"
    error_order = 3

    def __init__(self, split, disturbance, rtol=DEFAULT_RTOL, modal=None, h_max=None, kernel=None):
        super().__init__(split, disturbance, rtol, h_max, modal, kernel)
        self.mf = mf = modal or ModalForm(split)
        self.kept = km = KeptModes(mf)
        self.lam, self.Bm = km.lam, km.Bm
        self.n_used = len(km.index)
        self.rows = rows = km.rows  # rows C of the original coordinates on the kept modes
        n_xi, i_xi = split.n_xi, split.i_xi
        sel = split.xi_selector
        self.i_xi, self.n_xi = i_xi, n_xi
        self.Rw = rows(split.R)  # readouts on the modal state
        self.Txi = rows(sel)  # controller states on the modal state
        self.readout_rows = rows(split.input_rows)  # readouts and controller states in one product
        self.n_reads = self.Rw.shape[0]
        self.Txi_inv = km.Tinv[:, i_xi:]
        self.signal_rows = mf.rows(split.Sz)  # every signal (original modal columns, for dense)
        keep = [i for i, nm in enumerate(split.names) if nm not in UNMONITORED]
        self.monitor = rows(np.vstack([split.Sz[keep], sel]))  # the error is measured on these
        self.n_nu = 0
        self.bounds = split.cl.controller.state_bounds(split.cl.p)
        self._tables = {}

    # ------------------------------------------------------------------------------------------
    def table(self, h):
        """:func:`step_table` for step h (cached)."""
        tab = self._tables.get(h)
        if tab is None:
            if len(self._tables) > 512:
                self._tables.clear()
            tab = self._tables[h] = step_table(self.lam, h)
        return tab

    def _nu(self, w, t):
        self.n_nu += 1
        d = np.asarray(self.dist(t), dtype=float)
        u = (self.readout_rows @ w).real
        return self.split.forcing_from(u, self.n_reads, d, t)

    def _project(self, w):
        if self.bounds is not None:
            xi = (self.Txi @ w).real
            clipped = np.clip(xi, self.bounds[0], self.bounds[1])
            if np.any(clipped != xi):
                w = w + self.Txi_inv @ (clipped - xi)
        return w

    def group(self, y):
        """Controller states share one scale (weights of one network are one vector)."""
        if self.n_xi:
            y = y.copy()
            y[-self.n_xi :] = y[-self.n_xi :].max()
        return y

    def full(self, w) -> np.ndarray:
        """All modal coordinates from the kept ones (partners conjugate)."""
        out = np.empty(self.mf.n, dtype=complex)
        out[self.kept.index] = w
        rest = np.setdiff1d(np.arange(self.mf.n), self.kept.index)
        out[rest] = np.conj(out[self.kept.partner[rest]])
        return out

    def state(self, w) -> np.ndarray:
        """Closed-loop state z = Re(T w) (w on all modal coordinates)."""
        return (self.mf.T @ w).real

    def _diverged(self, w, w_prev, t):
        check_state(self.split.cl, self.state(self.full(w)), t, self.state(self.full(w_prev)))
        raise SimulationDiverged(f"simulation diverged at t = {t:.6g} s: the adaptive step collapsed")

    def attempt(self, w, nu0, t, h, tab, ymax):
        """One ETDRK4 step of size h from (t, w) with nu0 = nu(w, t) (numpy): returns
        (err, w1, (beta0, beta1, beta2), nu1, |monitor w1| grouped).
        """
        Bm = self.Bm
        E, hP1, hP2, hP3, E2, Q1, R0, R1, R2, R3, K1, K2 = tab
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
        w1 = E * w + hP1 * beta[0] + hP2 * beta[1] + hP3 * beta[2]
        y1 = np.abs((self.monitor @ w1).real)
        if not np.all(np.isfinite(w1)) or y1.max(initial=0.0) >= 1e12:
            return math.inf, w1, beta, None, y1
        w1 = self._project(w1)
        nu1 = self._nu(w1, t + h)
        # the forcing at 3/4 of the step (state from the dense output) against its quadratic:
        # a cubic correction k s(s - 1/2)(s - 1), k = -64/3 (nu(3/4) - p(3/4))
        wq = R0 * w + R1 * beta[0] + R2 * beta[1] + R3 * beta[2]
        kap = (-64.0 / 3.0) * (self._nu(wq, t + 0.75 * h) - (nu0 + 0.75 * c1 + 0.5625 * c2))
        est = (self.monitor @ (K1 * (Bm @ (nu1 - nuc)) + K2 * (Bm @ kap))).real
        scale = self.rtol * np.maximum(np.maximum(ymax, y1), 1e-300)
        err = float(np.max(np.abs(est) / scale)) if est.size else 0.0
        return err, w1, beta, nu1, self.group(y1)

    def run(self, z0, t_out, progress=None, h0=None, fixed_h=None):
        """Integrate from z0 at ``t_out[0]`` to ``t_out[-1]``; keeps the dense-output data of every
        step. ``fixed_h`` switches the step control off (every step of that size is accepted: for
        order checks); otherwise steps are :func:`quantized`.

        Raises SimulationDiverged (naming the time and the signal) if a signal exceeds 1e12, the
        step size collapses or the run needs more than ``MAX_ATTEMPTS`` attempts.
        """
        t_out = self.output_times(t_out)
        w = self.mf.to_modal(np.asarray(z0, dtype=float))[self.kept.index]
        t, T = float(t_out[0]), float(t_out[-1])
        span = T - t
        h = min(fixed_h or h0 or DEFAULT_H0, span)
        self.n_rejected = 0
        if self.h_max:
            h = min(h, self.h_max)
        kern = self.kernel
        if kern is not None:
            kern.start(self)
        nu0 = self._nu(w, t) if kern is None else kern.forcing(w, t)
        ymax = self.group(np.abs((self.monitor @ w).real))
        # storage of the steps: start states W[k] (W[k + 1] is the attempt's result) and forcing
        # coefficients B[k]
        cap, n = 256, self.n_used
        Wst, Bst = np.empty((cap + 1, n), dtype=complex), np.empty((cap, 3, n), dtype=complex)
        Wst[0] = w
        t0s, hs, k = [], [], 0
        if kern is not None:
            kern.load(w)
        n_att = 0
        while t < T * (1 - 1e-14):
            if n_att >= MAX_ATTEMPTS:
                raise too_many_steps(self.method, t, h, MAX_ATTEMPTS)
            n_att += 1
            hq = fixed_h or quantized(h)
            if hq >= T - t:
                hq = T - t
            tab = self.table(hq)
            if kern is None:
                err, Wst[k + 1], Bst[k], nu1, y1 = self.attempt(Wst[k], nu0, t, hq, tab, ymax)
            else:
                err, nu1, y1 = kern.attempt(nu0, t, hq, tab, ymax)
                if not math.isfinite(err) or err > 1.0:
                    Wst[k + 1] = kern.w1  # for the divergence report
            if not math.isfinite(err):
                self._diverged(Wst[k + 1], Wst[k], t + hq)
            if fixed_h:
                err = 0.0
            if err <= 1.0:
                if kern is not None:
                    kern.accept(Wst[k + 1], Bst[k])
                t0s.append(t)
                hs.append(hq)
                t += hq
                k += 1
                nu0 = nu1
                ymax = np.maximum(ymax, y1)
                if k == cap:  # full: twice the room
                    Wst = np.concatenate([Wst, np.empty((cap, n), dtype=complex)])
                    Bst = np.concatenate([Bst, np.empty((cap, 3, n), dtype=complex)])
                    cap *= 2
                if progress is not None:
                    progress(1.0 - (T - t) / span)
                fac = 1.0 if fixed_h else self.controller.factor(err)
            else:
                self.n_rejected += 1
                fac = self.controller.factor(err)
                if hq * fac < 1e-12 * max(T, 1.0):
                    self._diverged(Wst[k + 1], Wst[k], t + hq)
            h = hq * fac
            if self.h_max:
                h = min(h, self.h_max)
        self.t0, self.h = np.array(t0s), np.array(hs)
        self.W = Wst[:k]
        self.B = (Bst[:k, 0], Bst[:k, 1], Bst[:k, 2])
        self.w_final = Wst[k].copy()
        return self

    # ------------------------------------------------------------------------------------------
    def dense(self, C_modal, t_out):
        r"""Real outputs :math:`\mathrm{Re}(C_m w(t))` at the sorted times ``t_out`` (within the run),
        shape (len(t_out), rows of C_m), from the steps' exact forcing polynomials
        (:func:`flexmodal.engine.etd_dense.dense_output`); ``C_m`` is on all modal coordinates.
        """
        C = self.kept.restrict(C_modal)
        out = np.zeros((len(np.atleast_1d(t_out)), C.shape[0]))
        nz = np.abs(C) > 0
        rows, cols = np.flatnonzero(nz.any(axis=1)), np.flatnonzero(nz.any(axis=0))
        if not (len(rows) and len(cols)):
            return out
        B0, B1, B2 = self.B
        if len(cols) == self.n_used:  # every mode: the step arrays as they are (no copies)
            lam, W = self.lam, self.W
        else:  # only the modes the rows read (the controller states of a plain split read 10 of 114)
            lam, W, B0, B1, B2 = self.lam[cols], self.W[:, cols], B0[:, cols], B1[:, cols], B2[:, cols]
        out[:, rows] = dense_output(lam, C[np.ix_(rows, cols)], self.t0, self.h, W, B0, B1, B2, t_out)
        return out

    @property
    def steps(self) -> list:
        """The accepted steps (t0, h, w on all modal coordinates)."""
        return [_Step(t, h, self.full(w)) for t, h, w in zip(self.t0, self.h, self.W, strict=True)]

    @property
    def n_steps(self) -> int:
        return len(self.t0)
