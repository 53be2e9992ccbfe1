r"""Closed loop of any model with any controller, written once for numpy and casadi.

The plant is a model's first-order form :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du` with
:math:`u = (\tau, F, p_1, p_2)`; the controller is :math:`(\tau, F) = G(y - y_d) + u_{nl} +
(0, c\,l_{xxxt}(L))` with states :math:`\xi`. Two cases (docs/simulation.md §2):

* **direct**: the tip shear is a state function (FD, element-derivative FE, modal models). The
  law is evaluated as written; an input feedthrough in :math:`y` (a force-balance shear read by
  a law without its rate) is an algebraic loop solved exactly, :math:`(I - G D_c)u_c = \dots`.
* **folded**: the tip shear :math:`s = C_s x + d(F + p_2)` is the payload's force balance
  (consistent FE) and the law uses its rate. Then :math:`w = F + p_2` becomes a state, :math:`s`
  a state function, and the law :math:`F = g + c\dot s` defines

  .. math::  \dot s = (F - g)/c, \qquad \dot w = (\dot s - C_s\dot x)/d .

  (A consistent-mass model also feeds the hub torque through to its tip flux, with a tiny
  :math:`\kappa = D_{s\tau}/D_{sF}`; the state :math:`w = F + p_2 + \kappa(\tau + p_1)` absorbs it
  exactly.)

  This is the tip-mass relation :math:`m\dot u_\alpha = EI\,s - k u_\alpha + \dots` that the
  continuum law produces, written for the discrete model.

The same :meth:`ClosedLoop.evaluate` serves the simulation (numpy, possibly batched over time),
and the Jacobian/linearization (casadi symbols).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.linalg as sla

from flexmodal.controllers.backend import CASADI, NUMPY
from flexmodal.controllers.base import Controller, references
from flexmodal.params import check_finite, check_model
from flexmodal.reference import Step, as_reference
from flexmodal.system import INPUTS

__all__ = ["ClosedLoop"]

_TAU, _F, _P1, _P2 = range(4)


class _Drive:
    """The exogenous input the integrators see under a moving reference (:meth:`ClosedLoop.shifted`)."""

    def __init__(self, cl, disturbance, with_time):
        self.cl, self.dist, self.with_time = cl, disturbance, with_time

    def __call__(self, t):
        d = np.asarray(self.dist(t), dtype=float) + self.cl.reference_shift(t)
        return np.append(d, t) if self.with_time else d

    def on_grid(self, t, grid_of):
        """Values at every t, shape (2 or 3, n_t), from ``grid_of(disturbance, t)`` (vectorized)."""
        D = grid_of(self.dist, t) + self.cl.reference_shift(t)
        return np.vstack([D, t]) if self.with_time else D


def _clean(D: np.ndarray) -> np.ndarray:
    D = np.array(D, dtype=float)
    D[np.abs(D) < 1e-12 * max(1.0, np.abs(D).max(initial=0.0))] = 0.0
    return D


class ClosedLoop:
    """A model closed with a controller at a constant set-point ``theta_d``.

    Parameters
    ----------
    model : SecondOrderSystem or FirstOrderSystem
    controller : Controller
    theta_d : float
        Hub set-point [rad].

    Attributes
    ----------
    n_states : int
        Plant states, plus the folded tip force (if any), plus the controller states.
    folded : bool
        Whether the tip-rate term was folded into the closed loop.
    """

    def __init__(self, model, controller: Controller, theta_d=0.5):
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a flexmodal.controllers.Controller, got {type(controller).__name__}")
        self.model = check_model(model)
        self.fo = fo = model.first_order()
        self.controller = controller
        self.p = p = fo.p
        #: The reference (flexmodal.reference); ``theta_d`` is its final set-point, where the loop
        #: is linearized and has its rest point.
        self.reference = as_reference(theta_d)
        self.theta_d = check_finite("theta_d", self.reference.final)
        self.moving = not isinstance(self.reference, Step)
        self.names = tuple(fo.output_names)
        self.n = fo.n_states
        D = _clean(fo.D)
        gains = controller.gains(p)
        uses_rate = controller.uses_tip_rate(p)
        has_rate = "lxxx_L_t" in self.names
        s_feed = "lxxx_L" in self.names and D[fo.index("lxxx_L"), _F] != 0.0
        self.folded = bool(uses_rate and not has_rate and s_feed)
        reads = set(controller.reads(p))
        missing = sorted(r for r in reads if r not in self.names and not (r == "lxxx_L_t" and self.folded))
        if missing:
            raise ValueError(
                f"controller {type(controller).__name__} reads {missing}, which model "
                f"{fo.name!r} does not measure (it has {list(self.names)})"
            )
        self.c_lin = float(gains.get(("F", "lxxx_L_t"), 0.0))
        ny = len(self.names)
        G = np.zeros((2, ny))
        for (inp, sig), g in gains.items():
            if inp not in ("tau", "F"):
                raise ValueError(f"controller gain on unknown input {inp!r}")
            if self.folded and sig == "lxxx_L_t":
                continue
            G[("tau", "F").index(inp), self.names.index(sig)] += g
        refs = references(p, self.theta_d)
        r = np.array([refs.get(nm, 0.0) for nm in self.names])
        self._G = G
        if self.moving:
            alike = (
                np.array_equal(fo.B[:, _TAU], fo.B[:, _P1])
                and np.array_equal(fo.B[:, _F], fo.B[:, _P2])
                and np.array_equal(D[:, _TAU], D[:, _P1])
                and np.array_equal(D[:, _F], D[:, _P2])
            )
            if not alike:
                raise ValueError(f"a moving reference needs tau, p1 (and F, p2) to enter model {fo.name!r} alike")
        A, B, C = fo.A, fo.B, fo.C
        self.nl_rows = [self.names.index(s) for s in controller.nl_reads() if not (s == "lxxx_L_t" and self.folded)]
        self.n_xi = controller.n_states
        if self.folded:
            if not (np.array_equal(D[:, _F], D[:, _P2]) and np.array_equal(D[:, _TAU], D[:, _P1])):
                raise ValueError(f"model {fo.name!r}: folding needs F, p2 (and tau, p1) to enter alike")
            i_s = fo.index("lxxx_L")
            # w = F + p2 + kappa (tau + p1) makes every measurement a state function
            self.kappa = D[i_s, _TAU] / D[i_s, _F]
            Dw = D[:, _F]
            if np.any(np.abs(D[:, _TAU] - self.kappa * Dw) > 1e-12 * np.abs(D).max()):
                raise ValueError(f"model {fo.name!r}: input feedthrough outside the tip shear")
            self.Cs, self.d_s = C[i_s], Dw[i_s]
            self.Cy, self.Dw = C, Dw
            self.GC, self.GDw, self.Gr = G @ C, G @ Dw, G @ r
            self.A, self.B = A, B
            self.n_z = self.n + 1 + self.n_xi
        else:
            Dc, Dp = D[:, [_TAU, _F]], D[:, [_P1, _P2]]
            if self.nl_rows and np.any(Dc[self.nl_rows] != 0):
                raise ValueError(
                    f"controller {type(controller).__name__}'s nonlinear part reads a measurement "
                    f"with input feedthrough on model {fo.name!r}; not supported without the tip-rate fold"
                )
            H = np.linalg.inv(np.eye(2) - G @ Dc)
            self.Kx, self.Kp, self.kr, self.H = H @ G @ C, H @ G @ Dp, -H @ G @ r, H
            self.Cy, self.Dc, self.Dp = C, Dc, Dp
            self.A, self.Bc, self.Bp = A, B[:, [_TAU, _F]], B[:, [_P1, _P2]]
            self.n_z = self.n + self.n_xi
        self.i_xi = self.n_z - self.n_xi
        self._jac: tuple | None = None
        self._kref: np.ndarray | None = None  # reference_shift_matrix(), on first use

    # ------------------------------------------------------------------------------------------
    def initial_state(self, x0=None) -> np.ndarray:
        """Closed-loop state at rest at theta = 0 (or plant state ``x0``), controller initial."""
        z = np.zeros(self.n_z)
        if x0 is not None:
            z[: self.n] = x0
        z[self.i_xi :] = self.controller.initial_state(self.p, self.theta_d)
        return z

    def project(self, z) -> np.ndarray:
        """Clip the controller states onto the law's bounds (projection), in place; returns z."""
        b = self.controller.state_bounds(self.p)
        if b is not None:
            z[self.i_xi :] = np.clip(z[self.i_xi :], b[0], b[1])
        return z

    def equilibrium(self) -> np.ndarray:
        r"""Closed-loop rest point: theta = theta_d on the rigid mode, at rest, controller at rest.

        The rigid state :math:`x_r` (:math:`Ax_r = 0`, :math:`\theta(x_r) = 1`: rotation without
        deflection, rates 0) solves the square bordered system

        .. math:: \begin{pmatrix} A & b_\tau\\ c_\theta & 0\end{pmatrix}
                  \begin{pmatrix} x_r\\ \mu\end{pmatrix} = \begin{pmatrix}0\\ 1\end{pmatrix},

        nonsingular because the hub torque :math:`b_\tau` drives the rigid mode (so
        :math:`\mu = 0`), solved by LU after a diagonal equilibration of A. (A least-squares
        solution of :math:`[A; c_\theta]x = e` loses the θ row against A's stiff rows (8e13 on
        fem:80) and returned θ = 0 there and on fd:400.)
        """
        fo = self.fo
        n = self.n
        S = sla.matrix_balance(fo.A, permute=False, separate=True)[1][0]  # x = S x_s
        bt = fo.B[:, _TAU] / S
        c = fo.C[fo.index("theta")] * S
        K = np.zeros((n + 1, n + 1))
        K[:n, :n] = fo.A * S[None, :] / S[:, None]
        K[:n, n] = bt / np.abs(bt).max()
        K[n, :n] = c / np.abs(c).max()
        rhs = np.zeros(n + 1)
        rhs[n] = 1.0 / np.abs(c).max()
        try:
            x_r = sla.solve(K, rhs)[:n] * S
        except np.linalg.LinAlgError as exc:
            raise ValueError(
                f"model {fo.name!r}: no rigid rest state (A x = 0 with theta = 1 is singular: {exc})"
            ) from None
        z = np.zeros(self.n_z)
        z[:n] = self.theta_d * x_r
        z[self.i_xi :] = self.controller.equilibrium_state(self.p, self.theta_d)
        return z

    # ------------------------------------------------------------------------------------------
    def evaluate(self, z, d, xp=NUMPY, signals=True):
        """Right-hand side and signals at closed-loop state(s) z and disturbance(s) d = (p1, p2).

        Returns
        -------
        zdot, signals : vector, dict
            ``signals`` holds every measurement, the inputs ``tau, F, p1, p2`` and the
            controller's nonlinear outputs.
        """
        ctrl, p, th = self.controller, self.p, self.theta_d
        n, mv, col = self.n, xp.matvec, xp.column
        x = z[0:n]
        xi = [z[self.i_xi + j] for j in range(self.n_xi)]
        p1, p2 = d[0], d[1]
        rates = {}
        n_d = d.shape[0] if hasattr(d, "shape") else len(d)
        if self.moving and n_d > 2:  # d = (p1, p2, t) from with_time()
            th, th_t, th_tt = self.reference(d[2]) if xp is NUMPY else self.reference.symbolic(d[2])
            rates = {"theta_d_t": th_t, "theta_d_tt": th_tt}
        pp = xp.stack([p1, p2])
        rows = self.nl_rows
        if self.folded:
            w = z[n]
            if signals:
                y = mv(self.Cy, x) + col(self.Dw, x) * w
                sig_nl = {self.names[i]: y[i] for i in rows}
            else:
                y_nl = mv(self.Cy[rows], x) + col(self.Dw[rows], x) * w if rows else []
                sig_nl = {self.names[i]: y_nl[k] for k, i in enumerate(rows)}
        else:
            # exact on the rows the nonlinear part reads (they have no control feedthrough)
            y_nl = mv(self.Cy[rows], x) + mv(self.Dp[rows], pp) if rows else []
            sig_nl = {self.names[i]: y_nl[k] for k, i in enumerate(rows)}
        sig_nl.update(rates)
        tau_nl, F_nl, c_nl = ctrl.nl_output(xi, sig_nl, th, p, xp)
        if self.folded:
            tau = xp.dotrow(self.GC[0], x) + self.GDw[0] * w - self.Gr[0] + tau_nl
            g = xp.dotrow(self.GC[1], x) + self.GDw[1] * w - self.Gr[1] + F_nl
            F = w - p2 - self.kappa * (tau + p1)
            u = [tau, F, p1, p2]
            xdot = mv(self.A, x) + sum(col(self.B[:, k], x) * u[k] for k in range(4))
            s_rate = (F - g) / (self.c_lin + c_nl)
            parts = [xdot, (s_rate - xp.dotrow(self.Cs, xdot)) / self.d_s]
        else:
            n_F = F_nl + (c_nl * sig_nl["lxxx_L_t"] if ctrl.nonlinear_tip_rate else 0.0)
            u_c = (
                mv(self.Kx, x)
                + mv(self.Kp, pp)
                + col(self.kr, x)
                + mv(self.H, xp.stack([tau_nl + 0.0 * p1, n_F + 0.0 * p1]))
            )
            u = [u_c[0], u_c[1], p1, p2]
            if signals:
                y = mv(self.Cy, x) + mv(self.Dc, u_c) + mv(self.Dp, pp)
            parts = [mv(self.A, x) + mv(self.Bc, u_c) + mv(self.Bp, pp)]
        if self.n_xi:
            sig_xi = dict(sig_nl)
            if self.folded and "lxxx_L_t" in ctrl.nl_reads():
                sig_xi["lxxx_L_t"] = s_rate
            parts.append(ctrl.nl_state_derivative(xi, sig_xi, th, p, xp))
        zdot = xp.concat(parts, like=x)
        if not signals:
            return zdot, None
        sig = {nm: y[i] for i, nm in enumerate(self.names)}
        if self.folded:
            sig["lxxx_L_t"] = s_rate
        sig.update(zip(INPUTS, u, strict=True))
        return zdot, sig

    def rhs(self, z, d):
        """dz/dt (numpy)."""
        return self.evaluate(z, d, NUMPY, signals=False)[0]

    def affine(self):
        """(J, E, f0) with f(z, d) = J z + E d + f0, for a linear law (exact)."""
        if not self.is_linear:
            raise ValueError("affine() is exact only for linear laws")
        z0 = np.zeros(self.n_z)
        f0 = self.rhs(z0, np.zeros(2))
        E = np.column_stack([self.rhs(z0, e) - f0 for e in np.eye(2)])
        # an affine map's Jacobian, column by column from one batched evaluation (exact up to round-off)
        I = np.eye(self.n_z)
        J = self.evaluate(I, np.zeros((2, self.n_z)), NUMPY, signals=False)[0] - f0[:, None]
        return J, E, f0

    # ------------------------------------------------------------------------------------------
    def _casadi_rhs(self, n_d):
        """Symbols z, d and the right-hand side f(z, d) in casadi; d = (p1, p2), or (p1, p2, t) under
        a moving reference (its time).
        """
        z, d = ca.MX.sym("z", self.n_z), ca.MX.sym("d", n_d)
        return z, d, self.evaluate(z, [d[i] for i in range(n_d)], CASADI, signals=False)[0]

    def rhs_function(self, n_d=2):
        """Casadi Function f(z, d) of the right-hand side, d of length ``n_d`` (see
        :meth:`_casadi_rhs`); the explicit leapfrog evaluates it (flexmodal.engine.kernel).
        """
        z, d, f = self._casadi_rhs(n_d)
        return ca.Function("f", [z, d], [f])

    def casadi_functions(self):
        """Casadi Functions f(z, d) and J(z, d) = df/dz of the same closed loop."""
        if self._jac is None:
            z, d, f = self._casadi_rhs(2)
            self._jac = (ca.Function("f", [z, d], [f]), ca.Function("J", [z, d], [ca.jacobian(f, z)]))
        return self._jac

    def jacobian(self, z, d=(0.0, 0.0)) -> np.ndarray:
        """Dense Jacobian of the right-hand side at (z, d), from casadi."""
        J = self.casadi_functions()[1](np.asarray(z, dtype=float), np.asarray(d, dtype=float)[:2])
        return np.array(J.full() if hasattr(J, "full") else J)

    # --- a moving reference (docs/controllers.md (C8)) -------------------------------------------
    def reference_signals(self, t) -> dict:
        """``{"theta_d", "theta_d_t", "theta_d_tt"}`` at time(s) t for a moving reference; empty for
        a set-point or t None (the laws then see the final set-point at rest).
        """
        if not self.moving or t is None:
            return {}
        th, th_t, th_tt = self.reference(t)
        return {"theta_d": th, "theta_d_t": th_t, "theta_d_tt": th_tt}

    def reference_shift(self, t) -> np.ndarray:
        r"""The linear part's reference term beyond the final set-point,
        :math:`\Delta u(t) = -G\,(r(t) - r_f)` with :math:`r = (\theta_d, \dot\theta_d, L\theta_d,
        L\dot\theta_d)` on ``theta, theta_t, lL, lL_t``; shape (2,) or (2, n_t).

        tau enters every model like p1 and F like p2, so the engine applies it as a shift of the
        disturbance (:meth:`shifted`), which leaves every integrator and split unchanged.
        """
        th, th_t, _ = self.reference(np.asarray(t, dtype=float))
        K = self.reference_shift_matrix()
        return np.multiply.outer(K[:, 0], th - self.theta_d) + np.multiply.outer(K[:, 1], th_t)

    def reference_shift_matrix(self) -> np.ndarray:
        r""":math:`K` (2×2) with :math:`\Delta u = K\,(\theta_d - \theta_f, \dot\theta_d)`: the
        reference shift is linear in the reference (:meth:`reference_shift`).
        """
        if self._kref is not None:
            return self._kref
        K = np.zeros((2, 2))
        for j, (dth, dth_t) in enumerate(((1.0, 0.0), (0.0, 1.0))):
            r = references(self.p, dth, dth_t)
            for i, nm in enumerate(self.names):
                if nm in r:
                    K[:, j] -= self._G[:, i] * r[nm]
        self._kref = K
        return K

    def shifted(self, disturbance):
        """``t -> disturbance(t) + reference_shift(t)`` (the disturbance itself for a set-point)."""
        return disturbance if not self.moving else _Drive(self, disturbance, False)

    def with_time(self, disturbance):
        """``t -> (p1 + du_tau, p2 + du_F, t)``: the shifted disturbance and the time, for the
        fixed-step integrators of a nonlinear law under a moving reference (:meth:`evaluate` reads
        the reference at that time).
        """
        return _Drive(self, disturbance, True)

    @property
    def is_linear(self) -> bool:
        return self.controller.is_linear
