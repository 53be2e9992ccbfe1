r"""Finite-difference (method-of-lines) full model with the ghost-node closure (docs/model.md §5.1).

The scheme is derived from a discrete Lagrangian, which makes M and K symmetric and the discrete
energy exact. With nodes :math:`x_i = i\Delta x`, :math:`q = (\theta, y_1, \dots, y_N)`,
trapezoid weights :math:`w_0 = w_N = \Delta x/2`, :math:`w_i = \Delta x`, and the curvatures

.. math::

    \kappa_0 = 2y_1/\Delta x^2 \;(\text{ghost } y_{-1} = y_1), \qquad
    \kappa_i = (y_{i+1} - 2y_i + y_{i-1})/\Delta x^2, \qquad
    \kappa_N = 0 \;(\text{ghost } y_{N+1} = 2y_N - y_{N-1}),

.. math::

    T = \tfrac12 I_m\dot\theta^2 + \tfrac12\sum_i w_i\rho\,(x_i\dot\theta + \dot y_i)^2
        + \tfrac12 m (L\dot\theta + \dot y_N)^2, \qquad
    V = \tfrac12 EI \sum_{i<N} w_i \kappa_i^2 .

Its Euler-Lagrange equations are exactly the ghost-node stencils (interior
:math:`\rho\ddot l_i = -EI\,\delta^4 y_i/\Delta x^4`, :math:`\delta^4 y_1 = y_3 - 4y_2 + 7y_1`), the
tip node :math:`(m + \rho\Delta x/2)\ddot l_N = -(Kq)_N + F + p_2` and the hub
:math:`I_m\ddot\theta = \tau + p_1 + EI\kappa_0`.

Measurements: ``lxxx_L`` (``tip_shear="flux"``, the default) is the payload's force balance
:math:`l_{xxx}(L) = (m\ddot l_N - F - p_2)/EI` (docs/model.md eq. (D5)), second order, as
``fem_model``'s flux shear; with ``tip_shear="node"`` (the literature's closure, spec
``fd:N/node``) it is the tip node's own force balance
:math:`-(Kq)_N/EI = -(y_N - 2y_{N-1} + y_{N-2})/\Delta x^3`: the force on the node, which carries
:math:`m + \rho\Delta x/2`, so it is the shear half a cell inside the beam and only first-order
accurate at x = L (boundary-law closed loops converge at order 1 to the PDE's); ``lxx_0`` is
:math:`\kappa_0 = 2y_1/\Delta x^2`, the moment the discrete beam exerts on the hub
(:math:`\sum_i x_i (Kq)_i = EI\kappa_0`).

Damping (docs/model.md §5.5): D is the viscosity's plus
:math:`cK + (\mu/\rho)P^T\mathrm{diag}(\rho w)P + B e_0e_0^T`
(:func:`flexmodal.damping.damping_matrix`); under Kelvin-Voigt damping ``lxx_0`` is
:math:`\kappa_0 + c\dot\kappa_0` and the node shear :math:`-(Kq + cK\dot q)_N/EI` (force and
moment over EI), the flux shear is that force by itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from flexmodal.damping import damping_text, with_damping
from flexmodal.outputs import input_matrix, mechanical_outputs, payload_balance_outputs
from flexmodal.params import Manipulator, check_choice, check_manipulator, check_size
from flexmodal.pde.viscosity import damping, viscosity_rate
from flexmodal.system import FieldMap, SecondOrderSystem

__all__ = ["FD_TIP_SHEARS", "fd_model"]

#: ``lxxx_L`` of the FD grid: the tip node's force balance, or the payload's (docs/model.md §5.1).
FD_TIP_SHEARS = ("flux", "node")


@dataclass(frozen=True)
class NodalField(FieldMap):
    """y(x) by linear interpolation of the nodal deflections (y_0 = 0), and its slope.

    ``derivative=1`` is the segment slope (y_{i+1} - y_i)/dx, exact for the interpolant; at a node
    it is the slope of the segment to its right (of the last segment at x = L). Higher derivatives
    of a piecewise-linear field vanish inside every segment, so ``max_derivative`` is 1.
    """

    L: float
    n_segments: int
    max_derivative = 1

    @property
    def nodes(self) -> np.ndarray:
        return np.linspace(0.0, self.L, self.n_segments + 1)

    def evaluate(self, x, derivative):
        N = self.n_segments
        s = np.clip(x / self.L * N, 0, N)
        i = np.minimum(np.floor(s).astype(int), N - 1)
        f = s - i
        if derivative == 1:
            left, right = np.full(s.size, -N / self.L), np.full(s.size, N / self.L)
        else:
            left, right = 1 - f, f
        Phi = np.zeros((s.size, N + 1))
        rows = np.arange(s.size)
        # node j is dof j (theta is dof 0 and node 0 is clamped: y_0 = 0 contributes nothing)
        inner = i > 0
        np.add.at(Phi, (rows[inner], i[inner]), left[inner])
        Phi[rows, i + 1] += right
        return Phi


#: Largest grid fd_model builds (1 s to assemble).
MAX_SEGMENTS = 100_000


def fd_model(p: Manipulator, n_segments: int = 100, tip_shear: str = "flux", viscosity=0.0) -> SecondOrderSystem:
    """Finite-difference full model on ``n_segments`` equal segments (docs/model.md eq. (D1)-(D5)).

    Parameters
    ----------
    p : Manipulator
    n_segments : int
        Number of segments N >= 4; dx = L/N. Second-order accurate in dx (open loop).
    tip_shear : {"flux", "node"}
        ``"flux"`` (default): the payload's force balance (D5), with a feedthrough and no rate,
        folded by the engine like ``fem_model``'s; closed loops with boundary laws converge at
        second order to the PDE's (docs/reductions.md §7). ``"node"`` (the literature's closure,
        spec ``fd:N/node``): ``lxxx_L = -(Kq)_N/EI``, a configuration map with a rate
        ``lxxx_L_t``; closed loops converge at first order.
    viscosity : 0, "auto" or float
        Numerical viscosity on the top octave of the grid's spectrum (:mod:`flexmodal.pde.viscosity`,
        docs/model.md §5.4): 0 (default, D = 0), ``"auto"`` (σ = 30 1/s) or σ [1/s]. The physical
        damping of ``p`` (docs/model.md (D7), :mod:`flexmodal.damping`) is added to it.

    Returns
    -------
    SecondOrderSystem
        q = (theta, y_1, ..., y_N); M, K, D sparse symmetric.
    """
    p = check_manipulator(p)
    N = check_size(
        "n_segments",
        n_segments,
        MAX_SEGMENTS,
        4,
        "larger grids take minutes to integrate; dx = L/1e5 is already far below the model's accuracy",
    )
    check_choice("tip_shear", tip_shear, FD_TIP_SHEARS)
    sigma = viscosity_rate(viscosity)
    if p.Im == 0.0:
        raise ValueError(
            "fd_model needs Im > 0: the ghost-node grid carries no mass at the hub node, so "
            "with Im = 0 the motion theta = 1, y_i = -x_i has no kinetic energy and M is "
            "singular; use fem_model (which allows Im = 0) or a small positive Im"
        )
    dx = p.L / N
    n = N + 1
    x = np.arange(N + 1) * dx
    w = np.full(N + 1, dx)
    w[0] = w[-1] = dx / 2
    # l_i = x_i theta + y_i, i = 0..N  (y_0 = 0)
    P = sp.lil_matrix((N + 1, n))
    P[:, 0] = x[:, None]
    for i in range(1, N + 1):
        P[i, i] = 1.0
    P = P.tocsr()
    lmass = p.rho * w
    lmass[-1] += p.m
    M = sp.csr_matrix(P.T @ sp.diags(lmass) @ P)
    M[0, 0] += p.Im
    # curvatures kappa_0..kappa_{N-1} as maps of q
    G = sp.lil_matrix((N, n))
    G[0, 1] = 2.0
    for i in range(1, N):
        G[i, i + 1] += 1.0
        G[i, i] += -2.0
        if i - 1 >= 1:
            G[i, i - 1] += 1.0
    G = G.tocsr() / dx**2
    K = sp.csr_matrix(p.EI * (G.T @ sp.diags(w[:N]) @ G))
    theta = np.zeros(n)
    theta[0] = 1.0
    yL = np.zeros(n)
    yL[N] = 1.0
    lxx0 = G[0].toarray().ravel()
    b = p.L * theta + yL
    if tip_shear == "node":
        node = -K[N].toarray().ravel() / p.EI
        outputs = mechanical_outputs(n, theta, yL, node, lxx0, p.L, kelvin_voigt=p.kelvin_voigt)
    else:  # (D5): m l_tt(L) = EI l_xxx(L) + F + p2, the node's extra rho dx/2 left out
        outputs = payload_balance_outputs(n, theta, yL, lxx0, p, b)
    D, visc, visc_text = damping(M, K, sigma)
    D = with_damping(D, p, M, K, b)  # (D7): c K + (mu/rho) P^T diag(rho w) P + B e0 e0^T
    return SecondOrderSystem(
        M=M,
        D=D,
        K=K,
        B=input_matrix(n, theta, b),
        outputs=outputs,
        p=p,
        name=f"fd:{N}" + ("" if tip_shear == "flux" else f"/{tip_shear}") + visc,
        description=f"finite differences, ghost-node closure, {N} segments (dx = {dx:g} m), tip shear: {tip_shear}"
        + visc_text
        + damping_text(p),
        field_map=NodalField(p.L, N),
        tip_shear=tip_shear,
    )
