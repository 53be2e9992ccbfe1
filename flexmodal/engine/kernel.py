r"""The ETDRK4 step as one compiled casadi function (docs/simulation.md §3, "Step kernel").

:meth:`flexmodal.engine.etdrk4.AdaptiveETD.attempt` spends its time in Python: five evaluations
of the law's nonlinear part, each a few dozen small numpy operations, and the reference and
disturbance at each stage time. Here the same step, with the same formulas in the same order, is
one casadi ``Function``: the modal arrays are constant matrices of an MX graph, the law (its
casadi form, the one its linearizations use), the disturbance and the reference are one SX
function of (readouts, t) called five times inside it. casadi's virtual machine evaluates it
through a buffer bound to numpy memory (no copies, no C compiler), and the step-size control
stays in Python.

Complex modal vectors are passed as their interleaved real view (re, im, re, im, ...), so the
integrator's complex arrays are the kernel's buffers.

The kernel applies when the disturbance and the reference have a symbolic form
(``symbolic(t)``: the built-in ones); :func:`step_kernel` returns None otherwise and the
integrator keeps its numpy step.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from flexmodal.engine import symbolic
from flexmodal.engine.symbolic import bind_arg, bind_res, cadd, cmul, forcing_function, interleave, pair, re_rows

__all__ = ["CompiledRHS", "StepKernel", "compiled_rhs", "step_kernel"]


def step_kernel(split, disturbance):
    """A :class:`StepKernel` for the split closed loop under ``disturbance``, or None when the
    disturbance or the reference has no symbolic form.
    """
    nu = forcing_function(split, disturbance)
    return None if nu is None else StepKernel(nu)


class StepKernel:
    """:meth:`AdaptiveETD.attempt` as one casadi function.

    Parameters
    ----------
    nu : casadi.Function
        (readouts and controller states, t) -> the integrator's forcing
        (:meth:`flexmodal.engine.split.AffineSplit.forcing_symbolic`).
    """

    name = "casadi"

    def __init__(self, nu):
        self.nu = nu

    def start(self, ig):
        """Build the step for integrator ``ig`` (its modes, forcing columns, readout and monitor
        rows, projection and tolerance).
        """
        n, r = ig.n_used, ig.Bm.shape[1]
        Bm, P, mon = ig.Bm, ig.readout_rows, ig.monitor
        n_mon, n_xi = mon.shape[0], ig.n_xi
        w_in, nu0, th = ca.MX.sym("w", 2 * n), ca.MX.sym("nu0", r), ca.MX.sym("th", 2)
        tab_in, ymax = ca.MX.sym("tab", 24 * n), ca.MX.sym("ymax", n_mon)
        t, h = th[0], th[1]
        w = pair(w_in, n)
        tab = [pair(tab_in[2 * n * j : 2 * n * (j + 1)], n) for j in range(12)]
        E, hP1, hP2, hP3, E2, Q1, R0, R1, R2, R3, K1, K2 = tab
        # constant matrices as MX nodes made once: a DM in each product would be a node of its own,
        # copied into the work vector at every evaluation
        Br, Bi, Pr, Pi, Mr, Mi = (ca.MX(ca.DM(x)) for x in (Bm.real, Bm.imag, P.real, P.imag, mon.real, mon.imag))

        def B(v):
            return ca.mtimes(Br, v), ca.mtimes(Bi, v)

        def f(z, tt):
            return self.nu(re_rows(Pr, Pi, z), tt)

        def re_mon(z):
            return re_rows(Mr, Mi, z)

        Ew2, b0, t_half = cmul(E2, w), B(nu0), t + 0.5 * h  # each used twice, built once
        a = cadd(Ew2, cmul(Q1, b0))
        nua = f(a, t_half)
        b = cadd(Ew2, cmul(Q1, B(nua)))
        nub = f(b, t_half)
        c = cadd(cmul(E2, a), cmul(Q1, B(2.0 * nub - nu0)))
        nuc = f(c, t + h)
        c1 = -3.0 * nu0 + 2.0 * (nua + nub) - nuc
        c2 = 2.0 * (nu0 - nua - nub + nuc)
        b1, b2 = B(c1), B(c2)
        w1 = cadd(cmul(E, w), cmul(hP1, b0), cmul(hP2, b1), cmul(hP3, b2))
        y1 = ca.fabs(re_mon(w1))
        if ig.bounds is not None:
            X = ig.Txi
            xi = ca.mtimes(ca.DM(X.real), w1[0]) - ca.mtimes(ca.DM(X.imag), w1[1])
            dx = ca.fmin(ca.fmax(xi, ca.DM(ig.bounds[0])), ca.DM(ig.bounds[1])) - xi
            Ti = ig.Txi_inv
            w1 = (w1[0] + ca.mtimes(ca.DM(Ti.real), dx), w1[1] + ca.mtimes(ca.DM(Ti.imag), dx))
        nu1 = f(w1, t + h)
        wq = cadd(cmul(R0, w), cmul(R1, b0), cmul(R2, b1), cmul(R3, b2))
        kap = (-64.0 / 3.0) * (f(wq, t + 0.75 * h) - (nu0 + 0.75 * c1 + 0.5625 * c2))
        est = re_mon(cadd(cmul(K1, B(nu1 - nuc)), cmul(K2, B(kap))))
        scale = ig.rtol * ca.fmax(ca.fmax(ymax, y1), 1e-300)
        err = ca.mmax(ca.fabs(est) / scale) if n_mon else ca.MX(0.0)
        # a diverging step reports err = inf: a signal at 1e12 or more, or a non-finite state (NaN and
        # inf carry through the sum into err)
        finite = 0.0 * (ca.sum1(w1[0]) + ca.sum1(w1[1]))
        err = ca.if_else(ca.mmax(y1) < 1e12, err + finite, ca.inf) if n_mon else err + finite
        if n_xi:
            y1 = ca.vertcat(y1[: n_mon - n_xi], ca.repmat(ca.mmax(y1[n_mon - n_xi :]), n_xi, 1))
        beta = ca.vertcat(*[interleave(x, n) for x in (b0, b1, b2)])
        self.fn = ca.Function("etdrk4_step", [w_in, nu0, th, tab_in, ymax], [interleave(w1, n), beta, nu1, err, y1])
        self._buf, self._eval = self.fn.buffer()
        self._n, self._r, self._n_mon = n, r, n_mon
        # the kernel's own buffers, bound once: the state w, the forcing, times, table and scale in;
        # w1, beta, nu1, err, y1 out (complex vectors as their interleaved real view)
        self._w, self._w1, self._beta = np.zeros(n, complex), np.zeros(n, complex), np.zeros((3, n), complex)
        self._nu0, self._th, self._ymax, self._err = np.zeros(r), np.zeros(2), np.zeros(n_mon), np.zeros(1)
        self._nu1, self._y1 = np.zeros(r), np.zeros(n_mon)
        buf = self._buf
        for i, a in ((0, self._w.view(np.float64)), (1, self._nu0), (2, self._th), (4, self._ymax)):
            bind_arg(buf, i, a)
        for i, a in (
            (0, self._w1.view(np.float64)),
            (1, self._beta.view(np.float64).reshape(-1)),
            (2, self._nu1),
            (3, self._err),
            (4, self._y1),
        ):
            bind_res(buf, i, a)
        self._tab = None
        self._P = P

    def load(self, w):
        """Set the state the next attempts step from (complex, kept modes)."""
        self._w[:] = w

    @property
    def w1(self) -> np.ndarray:
        """The last attempt's new state (a view of the kernel's buffer)."""
        return self._w1

    def accept(self, w1_out, beta_out):
        """Keep the last attempt: its state and forcing coefficients copied out, and its state the
        one the next attempts step from.
        """
        w1_out[:] = self._w1
        beta_out[:] = self._beta
        self._w[:] = self._w1

    def forcing(self, w, t):
        """The forcing at modal state w (complex, kept modes) and time t (numpy)."""
        u = (self._P @ w).real
        return np.ascontiguousarray(np.asarray(self.nu(u, t), dtype=float).ravel())

    def attempt(self, nu0, t, h, tab, ymax):
        """:meth:`AdaptiveETD.attempt` from the loaded state: the new state and beta stay in the
        kernel (:attr:`w1`, :meth:`accept`); returns (err, nu1, |monitor w1| grouped), err = inf for
        a diverging step.
        """
        self._nu0[:] = nu0
        self._ymax[:] = ymax
        th = self._th
        th[0], th[1] = t, h
        if tab is not self._tab:
            self._tab = tab
            bind_arg(self._buf, 3, tab.view(np.float64).reshape(-1))
        self._eval()
        err = float(self._err[0])
        return (err if err == err else float("inf")), self._nu1.copy(), self._y1.copy()


def compiled_rhs(cl, n_d):
    """:class:`CompiledRHS` of the closed loop ``cl`` for disturbance vectors of length ``n_d`` (2, or
    3 with the time of a moving reference), or None when that reference has no symbolic form.
    """
    if not symbolic.HAS_BUFFER or (n_d > 2 and not hasattr(cl.reference, "symbolic")):
        return None
    return CompiledRHS(cl, n_d)


class CompiledRHS:
    """``ClosedLoop.rhs(z, d)`` as one casadi function (the same ``evaluate``, casadi symbols)
    called through a buffer: the right-hand side of the explicit leapfrog, which evaluates it once a
    step (40 000 times in a 20 s paper run).
    """

    def __init__(self, cl, n_d):
        self.fn = cl.rhs_function(n_d)
        self._z, self._d, self._f = np.zeros(cl.n_z), np.zeros(n_d), np.zeros(cl.n_z)
        self._buf, self._eval = self.fn.buffer()
        bind_arg(self._buf, 0, self._z)
        bind_arg(self._buf, 1, self._d)
        bind_res(self._buf, 0, self._f)

    def __call__(self, z, d) -> np.ndarray:
        self._z[:] = z
        self._d[:] = d
        self._eval()
        return self._f.copy()
