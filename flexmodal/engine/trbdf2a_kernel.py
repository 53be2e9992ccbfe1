r"""The TR-BDF2 step of ``"trbdf2a"`` in modal coordinates as one compiled casadi function
(docs/simulation.md §3.2, "Step kernel").

:meth:`flexmodal.engine.trbdf2a.AdaptiveTRBDF2._step` spends its time in Python: a central-
difference Jacobian of the law (a batched evaluation) and, per Newton iteration, the law's
forcing and a dozen small numpy operations, about two iterations per stage. Here the whole step
is one casadi ``Function``, with the formulas of the numpy step: the Jacobian
:math:`J_\nu = \partial\nu/\partial u` by casadi's differentiation of the law's casadi form
(rows of held controller states zeroed), Newton's matrix
:math:`I - a(\Lambda + B_m J_\nu P)` applied as :math:`(I - a\Lambda)^{-1}` (elementwise) plus
the rank-q Woodbury correction, a fixed number (:data:`NEWTON_ITERATIONS`) of Newton iterations
per stage, and the embedded error estimate filtered by Newton's matrix, on the monitored rows.
The last update of each stage is returned: where it is above the numpy step's tolerance
(:data:`flexmodal.engine.trbdf2a.NEWTON_TOL`) or not finite, the integrator repeats the attempt
with the numpy step, which iterates to that tolerance or rejects. The step-size control, the
projection and the dense output stay in Python.

Complex modal vectors are passed as their interleaved real view, as in :mod:`flexmodal.engine.kernel`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from flexmodal.engine.symbolic import (
    add,
    bind_arg,
    bind_res,
    cadd,
    cmul,
    cscale,
    csub,
    forcing_function,
    interleave,
    mul,
    pair,
    re_rows,
)
from flexmodal.engine.trbdf2a import EMBEDDED, GAMMA, NEWTON_TOL, STAGE2

__all__ = ["NEWTON_ITERATIONS", "TRBDF2Kernel", "trbdf2a_kernel"]

#: Newton iterations per stage inside the compiled step (the numpy step needs about two to its
#: tolerance; a third costs one more evaluation of the law and settles the rest).
NEWTON_ITERATIONS = 3


def trbdf2a_kernel(split, disturbance):
    """A :class:`TRBDF2Kernel` for the split closed loop under ``disturbance``, or None when the
    disturbance or the reference has no symbolic form (or casadi has no buffers).
    """
    fns = forcing_function(split, disturbance, jacobian=True)
    return None if fns is None else TRBDF2Kernel(*fns)


class TRBDF2Kernel:
    """:meth:`AdaptiveTRBDF2._step` (modal coordinates) as one casadi function.

    Parameters
    ----------
    nu, jnu : casadi.Function
        (readouts and controller states, t) -> the integrator's forcing, and its Jacobian in them
        (:func:`flexmodal.engine.symbolic.forcing_function`).
    """

    name = "casadi"

    def __init__(self, nu, jnu):
        self.nu, self.jnu = nu, jnu

    def start(self, ig):
        """Build the step for integrator ``ig`` (its modes, forcing columns, readout and monitor
        rows).
        """
        lin = ig.lin
        n, r = len(lin.lam), lin.B.shape[1]
        P, mon = ig.P, ig.monitor
        q, n_mon = P.shape[0], mon.shape[0]
        w_in, f_in, dinv_in = ca.MX.sym("w", 2 * n), ca.MX.sym("f", 2 * n), ca.MX.sym("dinv", 2 * n)
        th, keep, scl = ca.MX.sym("th", 2), ca.MX.sym("keep", r), ca.MX.sym("scale")
        t, h = th[0], th[1]
        a = GAMMA / 2 * h
        w, fw, dinv = pair(w_in, n), pair(f_in, n), pair(dinv_in, n)
        lam = (ca.MX(ca.DM(lin.lam.real)), ca.MX(ca.DM(lin.lam.imag)))
        Br, Bi, Pr, Pi, Mr, Mi = (ca.MX(ca.DM(x)) for x in (lin.B.real, lin.B.imag, P.real, P.imag, mon.real, mon.imag))

        def readout(z):  # the real readouts P z
            return re_rows(Pr, Pi, z)

        def f(z, tt):
            v = mul(keep, self.nu(readout(z), tt))
            return cadd(cmul(lam, z), (ca.mtimes(Br, v), ca.mtimes(Bi, v)))

        # Newton's matrix at the step's start: (I - a Lambda)^-1 and the Woodbury correction
        J = ca.mtimes(ca.diag(keep), self.jnu(readout(w), t))  # (r, q), held rates' rows zeroed
        Dr, Di = ca.diag(dinv[0]), ca.diag(dinv[1])
        Wr, Wi = ca.mtimes(Dr, Br) - ca.mtimes(Di, Bi), ca.mtimes(Dr, Bi) + ca.mtimes(Di, Br)
        PW = ca.mtimes(Pr, Wr) - ca.mtimes(Pi, Wi)  # real (to rounding, its real part)
        C = ca.inv(ca.MX.eye(q) - a * ca.mtimes(PW, J))
        WJr, WJi = a * ca.mtimes(Wr, J), a * ca.mtimes(Wi, J)

        def solve(x):
            y = cmul(dinv, x)
            c = ca.mtimes(C, readout(y))
            return add(y[0], ca.mtimes(WJr, c)), add(y[1], ca.mtimes(WJi, c))

        def newton(z, rhs, tt):
            for _ in range(NEWTON_ITERATIONS):
                dz = solve(csub(csub(z, cscale(a, f(z, tt))), rhs))
                z = csub(z, dz)
            return z, ca.mmax(ca.sqrt(add(mul(dz[0], dz[0]), mul(dz[1], dz[1]))))

        r1 = cadd(w, cscale(a, fw))
        zg, s1 = newton(cadd(w, cscale(GAMMA * h, fw)), r1, t + GAMMA * h)
        fg = cscale(1.0 / a, csub(zg, r1))
        r2 = csub(cscale(STAGE2[0], zg), cscale(STAGE2[1], w))
        z1, s2 = newton(cadd(zg, cscale((1.0 - GAMMA) * h, fg)), r2, t + h)
        f1 = cscale(1.0 / a, csub(z1, r2))
        est = csub(
            cscale(h, cadd(cscale(EMBEDDED[0], fw), cscale(EMBEDDED[1], fg), cscale(EMBEDDED[2], f1))), csub(z1, w)
        )
        e = solve(est)
        em = re_rows(Mr, Mi, e)
        conv = ca.fmax(s1, s2) / scl
        self.fn = ca.Function(
            "trbdf2_step", [w_in, f_in, th, dinv_in, keep, scl], [interleave(z1, n), interleave(f1, n), em, conv]
        )
        self._buf, self._eval = self.fn.buffer()
        # the kernel's own buffers, bound once (complex vectors as their interleaved real view)
        self._w, self._f, self._z1, self._f1 = (np.zeros(n, complex) for _ in range(4))
        self._th, self._keep, self._scl = np.zeros(2), np.ones(r), np.zeros(1)
        self._em, self._conv = np.zeros(n_mon), np.zeros(1)
        buf = self._buf
        for i, x in (
            (0, self._w.view(np.float64)),
            (1, self._f.view(np.float64)),
            (2, self._th),
            (4, self._keep),
            (5, self._scl),
        ):
            bind_arg(buf, i, x)
        for i, x in ((0, self._z1.view(np.float64)), (1, self._f1.view(np.float64)), (2, self._em), (3, self._conv)):
            bind_res(buf, i, x)
        self._dinv = None
        self._rates = slice(2, 2 + ig.n_xi)  # the controller-state rates in nu

    def attempt(self, z, fz, t, h, dinv, held, scale):
        """One step from (z, fz) at t of size h, with (I - a Lambda)^-1 = ``dinv`` and the
        controller states ``held`` (mask or None): (z1, f1, monitored error rows), or None where
        Newton's last update is above its tolerance or not finite.
        """
        self._w[:] = z
        self._f[:] = fz
        self._th[0], self._th[1] = t, h
        self._scl[0] = scale
        keep = self._keep
        keep[:] = 1.0
        if held is not None:
            keep[self._rates][held] = 0.0
        if dinv is not self._dinv:
            self._dinv = dinv
            bind_arg(self._buf, 3, dinv.view(np.float64))
        self._eval()
        if not self._conv[0] <= NEWTON_TOL:  # NaN too
            return None
        return self._z1.copy(), self._f1.copy(), self._em.copy()
