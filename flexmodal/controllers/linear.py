r"""Any law linearized at rest, as a finite-dimensional LTI map from measurements to (tau, F).

Every :class:`~flexmodal.controllers.Controller` is (docs/controllers.md)
:math:`u = G(y - y_d) + u_{nl}(\xi, y) + (0, c(\xi)\,l_{xxxt}(L))`,
:math:`\dot\xi = g(\xi, y)`. At the closed loop's rest point (θ = θ_d, at rest, ξ at
``equilibrium_state``) its first variation is

.. math::

    \delta\dot\xi = A_K\,\delta\xi + B_K\,\delta y, \qquad
    \delta u = C_K\,\delta\xi + D_K\,\delta y, \qquad
    K(s) = C_K (sI - A_K)^{-1} B_K + D_K,

with :math:`D_K = G + \partial u_{nl}/\partial y` (the tip-rate gain included as the gain on
``lxxx_L_t``). The Jacobians come from casadi, evaluating the law's own code (the same code
:class:`flexmodal.ClosedLoop` runs), so linear laws are exact and the adaptive/RBF/observer laws are
linearized without a hand derivation. The PDE model (docs/model.md §6) closes its boundary rows
with this K(s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flexmodal.controllers.backend import CASADI, NUMPY
from flexmodal.controllers.base import Controller, references
from flexmodal.params import Manipulator, check_finite

__all__ = ["LinearLaw", "LinearizedLaw", "linearize"]


@dataclass(frozen=True, eq=False)
class LinearizedLaw:
    """K(s) = C (sI - A)^{-1} B + D from the measurements ``signals`` to (tau, F).

    Attributes
    ----------
    signals : tuple of str
        Measurement names, the columns of B and D.
    A, B, C, D : numpy.ndarray
        Shapes (n, n), (n, n_y), (2, n), (2, n_y); n = number of controller states.
    """

    signals: tuple
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def minimal(self, rtol: float = 1e-9):
        """Kalman decomposition: (the controllable and observable part, eigenvalues of the rest).

        The hidden modes (e.g. the RBF weights the linearized law never excites or reads, or the
        neutral estimate of an adaptive law) are closed-loop eigenvalues of every plant exactly;
        the minimal part has the same K(s).
        """
        if not self.n_states:
            return self, np.zeros(0, dtype=complex)
        Qc = _krylov_span(self.A, self.B, rtol)
        Nc = _complement(Qc)
        Ac, Bc, Cc = Qc.T @ self.A @ Qc, Qc.T @ self.B, self.C @ Qc
        hidden = [np.linalg.eigvals(Nc.T @ self.A @ Nc)]
        Qo = _krylov_span(Ac.T, Cc.T, rtol) if Ac.size else Qc[:0, :0]
        No = _complement(Qo) if Ac.size else Qo
        if Ac.size:
            hidden.append(np.linalg.eigvals(No.T @ Ac @ No))
            Ao, Bo, Co = Qo.T @ Ac @ Qo, Qo.T @ Bc, Cc @ Qo
        else:
            Ao, Bo, Co = Ac, Bc, Cc
        k = Ao.shape[0]
        law = LinearizedLaw(self.signals, Ao, np.reshape(Bo, (k, len(self.signals))), np.reshape(Co, (2, k)), self.D)
        return law, np.concatenate(hidden).astype(complex)

    def as_controller(self) -> LinearLaw:
        """This K(s) as a Controller (runs in ClosedLoop/simulate on any model, around its rest point)."""
        return LinearLaw(linearized=self)

    def transfer(self, s) -> np.ndarray:
        """K(s) at the points ``s``: complex array (len(s), 2, n_y)."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        K = np.broadcast_to(self.D.astype(complex), (s.size,) + self.D.shape).copy()
        if self.n_states:
            I = np.eye(self.n_states)
            X = np.linalg.solve(s[:, None, None] * I - self.A, np.broadcast_to(self.B, (s.size,) + self.B.shape))
            K += self.C @ X
        return K


@dataclass(frozen=True, eq=False)
class LinearLaw(Controller):
    r"""A :class:`LinearizedLaw` as a law: :math:`u = D_K(y - y_d) + C_K\xi`,
    :math:`\dot\xi = A_K\xi + B_K(y - y_d)` (affine, so its Jacobian is the same everywhere).
    """

    linearized: LinearizedLaw = field(kw_only=True)
    #: the law's kind (Controller.law): a linearization of another law
    law = "linearized"

    def __post_init__(self):
        if not isinstance(self.linearized, LinearizedLaw):
            raise TypeError(f"linearized must be a LinearizedLaw, got {type(self.linearized).__name__}")
        object.__setattr__(self, "state_names", tuple(f"xi_{i}" for i in range(self.linearized.n_states)))

    def gains(self, p: Manipulator) -> dict:
        L = self.linearized
        return {
            (inp, sig): float(L.D[i, j])
            for i, inp in enumerate(("tau", "F"))
            for j, sig in enumerate(L.signals)
            if L.D[i, j] != 0.0
        }

    def nl_reads(self) -> tuple:
        L = self.linearized
        return tuple(sig for j, sig in enumerate(L.signals) if L.n_states and np.any(L.B[:, j] != 0.0))

    def nl_output(self, xi, y, theta_d, p: Manipulator, xp=NUMPY):
        if not self.linearized.n_states:
            return 0.0, 0.0, 0.0
        u = xp.matvec(self.linearized.C, xp.stack(xi))
        return u[0], u[1], 0.0

    def nl_state_derivative(self, xi, y, theta_d, p: Manipulator, xp=NUMPY):
        L, refs = self.linearized, references(p, theta_d)
        if not L.n_states:
            return None
        reads = self.nl_reads()
        cols = [L.signals.index(s) for s in reads]
        dy = xp.stack([y[s] - refs.get(s, 0.0) for s in reads])
        return xp.matvec(L.A, xp.stack(xi)) + xp.matvec(L.B[:, cols], dy)


def _krylov_span(A, B, rtol):
    """Orthonormal basis of span{B, AB, A^2 B, ...} (rank decisions relative to rtol)."""
    n = A.shape[0]
    tol = rtol * max(np.abs(A).max(initial=0.0), np.abs(B).max(initial=0.0), 1e-300)
    Q = np.zeros((n, 0))
    W = B
    while Q.shape[1] < n:
        W = W - Q @ (Q.T @ W)
        if W.size == 0:
            break
        U, sv, _ = np.linalg.svd(W, full_matrices=False)
        new = U[:, sv > tol * max(1.0, np.sqrt(n))]
        if new.shape[1] == 0:
            break
        Q = np.linalg.qr(np.hstack([Q, new]))[0]
        W = A @ new
    return Q


def _complement(Q):
    """Orthonormal basis of the orthogonal complement of range(Q)."""
    n = Q.shape[0]
    if Q.shape[1] == n:
        return np.zeros((n, 0))
    if Q.shape[1] == 0:
        return np.eye(n)
    return np.linalg.qr(Q, mode="complete")[0][:, Q.shape[1] :]


def linearize(controller: Controller, p: Manipulator, theta_d: float = 0.5) -> LinearizedLaw:
    """Linearize ``controller`` at the closed loop's rest point (theta = theta_d, at rest).

    Parameters
    ----------
    controller : Controller
    p : Manipulator
        The parameters the law is evaluated with (payload mass of the tip-rate term, ...).
    theta_d : float
        Hub set-point [rad]; the operating point of the nonlinear parts.

    Returns
    -------
    LinearizedLaw
    """
    if not isinstance(controller, Controller):
        raise TypeError(f"controller must be a flexmodal.controllers.Controller, got {type(controller).__name__}")
    theta_d = check_finite("theta_d", theta_d)
    gains = controller.gains(p)
    names = set(controller.reads(p))
    if controller.nonlinear_tip_rate:
        names.add("lxxx_L_t")
    signals = tuple(sorted(names))
    D = np.zeros((2, len(signals)))
    for (inp, sig), g in gains.items():
        if inp not in ("tau", "F"):
            raise ValueError(f"controller gain on unknown input {inp!r}")
        D[("tau", "F").index(inp), signals.index(sig)] += g
    n = controller.n_states
    if controller.is_linear and not controller.nonlinear_tip_rate:
        return LinearizedLaw(signals, np.zeros((0, 0)), np.zeros((0, len(signals))), np.zeros((2, 0)), D)
    xi = ca.MX.sym("xi", n) if n else ca.MX.sym("xi", 0)
    y = ca.MX.sym("y", len(signals))
    xi_list = [xi[j] for j in range(n)]
    ydict = {nm: y[i] for i, nm in enumerate(signals)}
    tau_nl, F_nl, c_nl = controller.nl_output(xi_list, ydict, theta_d, p, CASADI)
    if controller.nonlinear_tip_rate:
        F_nl = F_nl + c_nl * ydict["lxxx_L_t"]
    u = ca.vertcat(
        ca.MX(tau_nl) if not isinstance(tau_nl, ca.MX) else tau_nl, ca.MX(F_nl) if not isinstance(F_nl, ca.MX) else F_nl
    )
    refs = references(p, theta_d)
    y0 = np.array([refs.get(nm, 0.0) for nm in signals])
    xi0 = np.asarray(controller.equilibrium_state(p, theta_d), dtype=float).reshape(n)
    outs = [ca.jacobian(u, y), ca.jacobian(u, xi)]
    if n:
        xidot = controller.nl_state_derivative(xi_list, ydict, theta_d, p, CASADI)
        outs += [ca.jacobian(xidot, xi), ca.jacobian(xidot, y)]
    f = ca.Function("lin", [xi, y], outs)
    vals = [np.array(v.full(), dtype=float) for v in f(xi0, y0)]
    Du, Cu = vals[0].reshape(2, len(signals)), vals[1].reshape(2, n)
    A = vals[2].reshape(n, n) if n else np.zeros((0, 0))
    B = vals[3].reshape(n, len(signals)) if n else np.zeros((0, len(signals)))
    return LinearizedLaw(signals, A, B, Cu, D + Du)
