r"""The closed loop as a linear system driven by a few nonlinear signals (docs/simulation.md §3).

Every law of flexmodal is :math:`u = G(y - y_d) + u_{nl}(\xi, y) + (0, c\,l_{xxxt}(L))`,
:math:`\dot\xi = g(\xi, y)`, where the nonlinear part reads a handful of measurements. So the
closed loop of :class:`~flexmodal.engine.closed_loop.ClosedLoop` is

.. math::

    \dot z = A z + B_N\,\nu(z, t), \qquad
    \text{signals} = S_z z + S_\nu \nu, \qquad
    \nu = (\tau_{nl}, F_{nl}, \dot\xi, p_1, p_2, 1),

with :math:`\nu` a function of the few readouts :math:`R z + R_d (p_1, p_2)` and of
:math:`\xi`. :func:`affine_split` builds :math:`A, B_N, S_z, S_\nu` by evaluating the closed loop
of the law's *linear part* (same gains, same fold, same states) and of constant probes of its
nonlinear outputs, so the split never restates the closed-loop equations and holds on direct and
folded models alike. A law whose tip-rate gain is a state (``nonlinear_tip_rate``, the adaptive
payload estimate) is split around a frozen gain :math:`c_0`: the linear part carries
:math:`c_0\,l_{xxxt}(L)`, :math:`\nu` the rest :math:`(\hat m - c_0)\,l_{xxxt}(L)` (direct models
only: on a folded model the rate is not a readout).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flexmodal.controllers.backend import CASADI, NUMPY
from flexmodal.controllers.base import Controller
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.system import INPUTS

__all__ = ["AffineSplit", "affine_split", "can_split"]


@dataclass(frozen=True)
class _Frozen(Controller):
    """The linear part of ``base`` (its gains, states and tip-rate fold), with the nonlinear
    outputs held at the constants ``out`` and an extra tip-rate gain ``c0``: an affine law.
    """

    base: Controller = field(kw_only=True)
    out: tuple = (0.0, 0.0)
    c0: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "state_names", self.base.state_names)

    def gains(self, p):
        g = dict(self.base.gains(p))
        if self.c0:
            g[("F", "lxxx_L_t")] = g.get(("F", "lxxx_L_t"), 0.0) + self.c0
        return g

    @property
    def is_linear(self) -> bool:
        return True

    def uses_tip_rate(self, p) -> bool:
        return self.base.uses_tip_rate(p) or self.c0 != 0.0

    def initial_state(self, p, theta_d):
        return self.base.initial_state(p, theta_d)

    def nl_output(self, xi, y, theta_d, p, xp=NUMPY):
        return self.out[0], self.out[1], 0.0

    def nl_state_derivative(self, xi, y, theta_d, p, xp=NUMPY):
        return np.zeros((self.n_states,) + np.shape(xi[0])) if self.n_states else None


def can_split(cl: ClosedLoop) -> bool:
    """Whether :func:`affine_split` applies: every law except a state-dependent tip-rate gain on a
    folded model.
    """
    return not (cl.controller.nonlinear_tip_rate and cl.folded)


@dataclass
class AffineSplit:
    r""":math:`\\dot z = Az + B_N\\nu`, signals :math:`= S_z z + S_\\nu\\nu` (module docstring).

    Attributes
    ----------
    A, BN, Sz, Snu : numpy.ndarray
    names : tuple of str
        Signal names, the rows of ``Sz`` and ``Snu``.
    n_nl : int
        Columns of ``BN`` before the disturbance and constant columns (tau_nl, F_nl, xi dot).
    c0 : float
        Frozen tip-rate gain (0 unless the law's tip-rate gain is a state).
    """

    cl: ClosedLoop
    A: np.ndarray
    BN: np.ndarray
    Sz: np.ndarray
    Snu: np.ndarray
    names: tuple
    c0: float = 0.0
    n_nl: int = 0
    reads: tuple = field(default=())
    J: np.ndarray | None = None
    A0: np.ndarray | None = None

    def __post_init__(self):
        cl = self.cl
        if self.A0 is None:
            self.A0 = self.A  # the plain split's linear part
        self.i_xi, self.n_xi = cl.i_xi, cl.n_xi
        rows = [self.names.index(s) for s in self.reads]
        self.R, self.Rd = self.Sz[rows], self.Snu[rows][:, self.n_nl : self.n_nl + 2]
        self.Rc = self.Snu[rows][:, self.n_nl + 2]  # set-point offsets of the readouts
        if np.any(self.Snu[rows][:, : self.n_nl]):
            raise ValueError("the law's nonlinear part reads a signal with feedthrough of its own outputs")
        ctrl, p, th = cl.controller, cl.p, cl.theta_d
        self._ctrl, self._p, self._th = ctrl, p, th
        self._rate = ctrl.nonlinear_tip_rate
        self.r = self.BN.shape[1]

    @property
    def signals_read_rates(self) -> bool:
        """Whether a signal reads the controller-state rates in nu (a nonzero column of S_nu);
        if not, the signals need only the law's outputs (:meth:`nu` with ``outputs_only``).
        """
        return bool(np.any(self.Snu[:, 2 : 2 + self.n_xi]))

    @property
    def xi_selector(self) -> np.ndarray:
        """Rows reading the controller states off the closed-loop state, shape (n_xi, n_z)."""
        sel = np.zeros((self.n_xi, self.A.shape[0]))
        sel[:, self.i_xi :] = np.eye(self.n_xi)
        return sel

    @property
    def input_rows(self) -> np.ndarray:
        """Rows reading the law's inputs u = (R z, xi) of :meth:`forcing_from` off the
        closed-loop state: the readouts without their offsets, then the controller states.
        """
        return np.vstack([self.R, self.xi_selector])

    def nu(self, s, xi, d, t=None, outputs_only=False):
        r"""Nonlinear inputs :math:`\nu` from the readouts ``s`` (values of ``reads``), the
        controller states ``xi`` and the disturbance ``d`` at time(s) ``t``; batched if ``s`` has
        columns. A moving reference enters here, through t (its linear-part term is already in
        the shifted disturbance ``d``, :meth:`ClosedLoop.shifted`). ``outputs_only``: the
        controller-state rates are left at zero (the signals :math:`S_\nu\nu` do not read them).
        """
        sig = self.cl.reference_signals(t)
        th = sig.pop("theta_d", self._th)
        sig.update(zip(self.reads, s, strict=True))
        ctrl, nx = self._ctrl, self.n_xi
        if nx and not outputs_only:
            tau_nl, F_nl, c_nl, xidot = ctrl.nl_all(xi, sig, th, self._p, NUMPY)
        else:
            (tau_nl, F_nl, c_nl), xidot = ctrl.nl_output(xi, sig, th, self._p, NUMPY), 0.0
        if self._rate:
            F_nl = F_nl + (c_nl - self.c0) * sig["lxxx_L_t"]
        out = np.empty((self.r,) + np.shape(s)[1:])
        out[0], out[1], out[2 : 2 + nx], out[2 + nx : 4 + nx], out[4 + nx] = tau_nl, F_nl, xidot, d, 1.0
        return out

    def forcing(self, s, xi, d, t=None):
        """The integrator's nonlinear input: nu, less its linearization where the split was
        re-centred (:meth:`linearized`).
        """
        v = self.nu(s, xi, d, t)
        if self.J is not None:
            v = v - self.J @ np.concatenate([s - self.Rd @ d - self.Rc, xi])
        return v

    def forcing_from(self, u, q, d, t=None):
        """:meth:`forcing` from u = (R z, xi) (readouts without their offsets, then the states)."""
        s = u[:q] + self.Rd @ d + self.Rc
        v = self.nu(s, u[q:], d, t)
        return v if self.J is None else v - self.J @ u

    def forcing_symbolic(self, u, d, ref=None):
        """:meth:`forcing_from` in casadi symbols: ``u`` = (R z, xi) (a vector), ``d`` the shifted
        disturbance (2), ``ref`` the reference triple (theta_d, theta_d_t, theta_d_tt) of a moving
        reference (None: the set-point).
        """
        q, nx = len(self.reads), self.n_xi
        s = u[:q] + ca.mtimes(ca.DM(self.Rd), d) + ca.DM(self.Rc)
        sig = {nm: s[i] for i, nm in enumerate(self.reads)}
        th = self._th
        if ref is not None:
            th = ref[0]
            sig.update(theta_d_t=ref[1], theta_d_tt=ref[2])
        ctrl = self._ctrl
        xi = [u[q + j] for j in range(nx)]
        if nx:
            tau_nl, F_nl, c_nl, xidot = ctrl.nl_all(xi, sig, th, self._p, CASADI)
        else:
            (tau_nl, F_nl, c_nl), xidot = ctrl.nl_output(xi, sig, th, self._p, CASADI), []
        if self._rate:
            F_nl = F_nl + (c_nl - self.c0) * sig["lxxx_L_t"]
        out = ca.vertcat(tau_nl, F_nl, *([xidot] if nx else []), d[0], d[1], 1.0)
        return out if self.J is None else out - ca.mtimes(ca.DM(self.J), u)

    def linearized(self, z, d) -> AffineSplit:
        r"""The same closed loop with :math:`\partial\nu/\partial(s, \xi)` at (z, d) moved into the
        linear part, :math:`A' = A + B_N J P`, :math:`\nu' = \nu - J P z` (an exact rewriting:
        :math:`\dot z = A'z + B_N\nu'`); the forcing left is then second order in the distance
        from z. Central differences on the readouts and controller states.
        """
        s0 = self.readouts(z, d)
        x0 = np.asarray(z[self.i_xi :], dtype=float)
        v0 = np.concatenate([s0, x0])
        k = len(v0)
        eps = 1e-6 * np.maximum(1.0, np.abs(v0))
        V = np.repeat(v0[:, None], 2 * k, axis=1)
        V[np.arange(k), np.arange(k)] += eps
        V[np.arange(k), k + np.arange(k)] -= eps
        q = len(s0)
        D = np.repeat(np.asarray(d, dtype=float)[:, None], 2 * k, axis=1)
        F = self.nu(V[:q], V[q:], D)
        J = (F[:, :k] - F[:, k:]) / (2 * eps)
        P = np.zeros((k, self.A.shape[0]))
        P[:q] = self.R
        P[q:, self.i_xi :] = np.eye(self.n_xi)
        # nu is always the law's own, so J and A' are relative to the plain split
        A = self.A0 + self.BN @ J @ P
        return AffineSplit(
            self.cl,
            A,
            self.BN,
            self.Sz,
            self.Snu,
            self.names,
            c0=self.c0,
            n_nl=self.n_nl,
            reads=self.reads,
            J=J,
            A0=self.A0,
        )

    def readouts(self, z, d):
        """Values of the signals the law reads, at closed-loop state(s) z and disturbance(s) d."""
        return self.R @ z + self.Rd @ d + (self.Rc if np.ndim(z) == 1 else self.Rc[:, None])


def _affine_parts(cl: ClosedLoop):
    """(J, signal map S, f0, s0) of an affine closed loop from one batched evaluation."""
    n = cl.n_z
    Z = np.hstack([np.zeros((n, 1)), np.eye(n), np.zeros((n, 2))])
    D = np.zeros((2, n + 3))
    D[0, n + 1], D[1, n + 2] = 1.0, 1.0
    F, sig = cl.evaluate(Z, D, NUMPY, signals=True)
    names = tuple(sig)
    S = np.array([np.broadcast_to(np.asarray(sig[k], dtype=float), (n + 3,)) for k in names])
    return F, S, names


def affine_split(cl: ClosedLoop, c0: float | None = None) -> AffineSplit:
    """Split ``cl`` into its affine part and a low-rank nonlinear forcing (module docstring).

    Parameters
    ----------
    cl : ClosedLoop
    c0 : float, optional
        Frozen tip-rate gain for a law whose gain is a state (default: its initial value).
    """
    ctrl = cl.controller
    if not can_split(cl):
        raise ValueError(
            f"{type(ctrl).__name__} on {cl.fo.name!r}: a state-dependent tip-rate gain on a folded "
            "model is not a readout; use method='trbdf2'"
        )
    if ctrl.nonlinear_tip_rate:
        c0 = float(cl.initial_state()[cl.i_xi :][0] if c0 is None else c0)
    else:
        c0 = 0.0
    model = cl.model
    base = ClosedLoop(model, _Frozen(base=ctrl, c0=c0), cl.theta_d)
    if base.folded != cl.folded or base.n_z != cl.n_z:
        raise ValueError("the linear part of the law does not fold like the law")  # pragma: no cover
    F, S, names = _affine_parts(base)
    n = cl.n_z
    f0, s0 = F[:, 0], S[:, 0]
    A, Sz = F[:, 1 : n + 1] - f0[:, None], S[:, 1 : n + 1] - s0[:, None]
    E, Sd = F[:, n + 1 :] - f0[:, None], S[:, n + 1 :] - s0[:, None]
    cols_f, cols_s = [], []
    for out in ((1.0, 0.0), (0.0, 1.0)):  # columns of tau_nl and F_nl
        Fp, Sp, names_p = _affine_parts(ClosedLoop(model, _Frozen(base=ctrl, out=out, c0=c0), cl.theta_d))
        assert names_p == names
        cols_f.append(Fp[:, 0] - f0)
        cols_s.append(Sp[:, 0] - s0)
    nx = cl.n_xi
    Bxi = np.zeros((n, nx))
    Bxi[cl.i_xi :, :] = np.eye(nx)
    BN = np.column_stack(cols_f + [Bxi, E, f0])
    Snu = np.column_stack(cols_s + [np.zeros((len(names), nx)), Sd, s0])
    if np.abs(A[:, cl.i_xi :]).max(initial=0.0) or np.abs(A[cl.i_xi :]).max(initial=0.0):
        raise ValueError("controller states enter the law's linear part")  # pragma: no cover
    reads = tuple(ctrl.nl_reads())
    for s in reads:
        if s not in names:
            raise ValueError(f"the law reads {s!r}, which the closed loop does not produce")
    if not set(INPUTS) <= set(names):  # pragma: no cover - ClosedLoop always reports its inputs
        raise ValueError("the closed loop does not report its inputs")
    return AffineSplit(cl, A, BN, Sz, Snu, names, c0=c0, n_nl=2 + nx, reads=reads)
