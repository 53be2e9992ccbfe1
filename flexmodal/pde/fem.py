r"""Cubic Hermite finite-element full model with consistent mass (docs/model.md §5.2).

Degrees of freedom :math:`q = (\theta, v_1, s_1, \dots, v_N, s_N)` (deflection and slope at the
nodes; node 0 is clamped to the hub). On each element of length h,

.. math::

    M_e = \frac{\rho h}{420}\begin{pmatrix}156 & 22h & 54 & -13h\\ 22h & 4h^2 & 13h & -3h^2\\
          54 & 13h & 156 & -22h\\ -13h & -3h^2 & -22h & 4h^2\end{pmatrix},\qquad
    K_e = \frac{EI}{h^3}\begin{pmatrix}12 & 6h & -12 & 6h\\ 6h & 4h^2 & -6h & 2h^2\\
          -12 & -6h & 12 & -6h\\ 6h & 2h^2 & -6h & 4h^2\end{pmatrix},

the hub row couples through :math:`\int\rho x N\,dx`, :math:`M_{\theta\theta} = I_m + \rho L^3/3
+ mL^2`, and the payload adds :math:`m\,b b^T` with :math:`l(L) = b^T q = L\theta + v_N`.

Tip shear (``tip_shear``):

* ``"flux"`` (default): the force the beam exerts on the payload, from the payload's own force
  balance :math:`m\ddot l(L) = EI\,l_{xxx}(L) + F + p_2`, i.e.
  :math:`l_{xxx}(L) = (m b^T\ddot q - F - p_2)/EI`. It depends on the acceleration and the input
  (a feedthrough in the state-space form) and has no rate measurement; the simulation engine folds
  the tip law's :math:`m\,l_{xxxt}(L)` term into the closed loop instead.
* ``"element"``: the third derivative of the last element's cubic (a configuration map). The naive
  choice: it destabilizes the boundary-controlled loop (docs/spillover.md).

``lxx_0`` is the second derivative of the first element at x = 0.

Damping (docs/model.md §5.5): D is the viscosity's plus
:math:`cK + (\mu/\rho)(M - I_m e_0e_0^T - m\,bb^T) + Be_0e_0^T` (:func:`flexmodal.damping.damping_matrix`);
under Kelvin-Voigt damping the element shear and ``lxx_0`` get their stress rates
(:math:`r(q + c\dot q)`), the flux shear is the force on the payload by itself.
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

__all__ = ["FEM_TIP_SHEARS", "fem_model", "hermite"]

#: ``lxxx_L`` of the Hermite mesh: the payload's force balance, or the last element's third derivative.
FEM_TIP_SHEARS = ("flux", "element")


def hermite(xi, h, derivative=0):
    """Cubic Hermite shape functions (v_a, s_a, v_b, s_b) on [0, h] at local xi in [0, 1]."""
    xi = np.asarray(xi, dtype=float)
    if derivative == 0:
        return np.stack(
            [1 - 3 * xi**2 + 2 * xi**3, h * (xi - 2 * xi**2 + xi**3), 3 * xi**2 - 2 * xi**3, h * (-(xi**2) + xi**3)]
        )
    if derivative == 1:
        return np.stack(
            [(-6 * xi + 6 * xi**2) / h, 1 - 4 * xi + 3 * xi**2, (6 * xi - 6 * xi**2) / h, -2 * xi + 3 * xi**2]
        )
    if derivative == 2:
        return np.stack([(-6 + 12 * xi) / h**2, (-4 + 6 * xi) / h, (6 - 12 * xi) / h**2, (-2 + 6 * xi) / h])
    if derivative == 3:
        one = np.ones_like(xi)
        return np.stack([12 / h**3 * one, 6 / h**2 * one, -12 / h**3 * one, 6 / h**2 * one])
    raise ValueError(f"derivative must be 0..3, got {derivative!r}")


def _element_dofs(e: int) -> list[int]:
    """Global dof indices of element e's (v_a, s_a, v_b, s_b); -1 for the clamped node 0."""
    a = [2 * e - 1, 2 * e] if e > 0 else [-1, -1]
    return a + [2 * e + 1, 2 * e + 2]


@dataclass(frozen=True)
class HermiteField(FieldMap):
    """y(x) and its x-derivatives (0..3) from the Hermite interpolation of the nodal deflections
    and slopes; the third derivative is constant on each element (at a node: the element to its
    right, the last one at x = L).
    """

    L: float
    n_elements: int
    max_derivative = 3

    @property
    def nodes(self) -> np.ndarray:
        return np.linspace(0.0, self.L, self.n_elements + 1)

    def evaluate(self, x, derivative):
        N, h = self.n_elements, self.L / self.n_elements
        x = np.clip(x, 0, self.L)
        e = np.minimum((x / h).astype(int), N - 1)
        xi = x / h - e
        Phi = np.zeros((x.size, 2 * N + 1))
        H = hermite(xi, h, derivative)
        for r in range(x.size):
            for k, d in enumerate(_element_dofs(e[r])):
                if d >= 0:
                    Phi[r, d] += H[k, r]
        return Phi


#: Largest mesh fem_model builds.
MAX_ELEMENTS = 4000


def fem_model(p: Manipulator, n_elements: int = 20, tip_shear: str = "flux", viscosity=0.0) -> SecondOrderSystem:
    """Cubic Hermite finite-element full model (docs/model.md eq. (E1)-(E3)).

    Parameters
    ----------
    p : Manipulator
    n_elements : int
        Number of equal elements, >= 1. Frequencies converge at order 4 in h.
    tip_shear : {"flux", "element"}
        How ``lxxx_L`` is measured (module docstring).
    viscosity : 0, "auto" or float
        Numerical viscosity on the top octave of the grid's spectrum (:mod:`flexmodal.pde.viscosity`,
        docs/model.md §5.4): 0 (default, D = 0), ``"auto"`` (σ = 30 1/s) or σ [1/s]. The physical
        damping of ``p`` (docs/model.md (D7), :mod:`flexmodal.damping`) is added to it.

    Returns
    -------
    SecondOrderSystem
    """
    p = check_manipulator(p)
    N = check_size(
        "n_elements",
        n_elements,
        MAX_ELEMENTS,
        1,
        "the payload term is assembled densely: 10000 elements take 14 s and 0.8 GB",
    )
    check_choice("tip_shear", tip_shear, FEM_TIP_SHEARS)
    sigma = viscosity_rate(viscosity)
    h = p.L / N
    n = 2 * N + 1
    Me = (
        p.rho
        * h
        / 420
        * np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h**2, 13 * h, -3 * h**2],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h**2, -22 * h, 4 * h**2],
            ]
        )
    )
    Ke = (
        p.EI
        / h**3
        * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h**2, -6 * h, 2 * h**2],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h**2, -6 * h, 4 * h**2],
            ]
        )
    )
    xg, wg = np.polynomial.legendre.leggauss(4)
    xi_g, w_g = 0.5 * (xg + 1), 0.5 * wg * h
    Hg = hermite(xi_g, h)  # (4, n_gauss)
    rows, cols, mv, kv = [], [], [], []
    m_theta = np.zeros(n)
    for e in range(N):
        dofs = _element_dofs(e)
        coup = p.rho * Hg @ (w_g * (e * h + xi_g * h))  # int rho x N_k dx
        for a, da in enumerate(dofs):
            if da < 0:
                continue
            m_theta[da] += coup[a]
            for b, db in enumerate(dofs):
                if db < 0:
                    continue
                rows.append(da)
                cols.append(db)
                mv.append(Me[a, b])
                kv.append(Ke[a, b])
    M = sp.coo_matrix((mv, (rows, cols)), shape=(n, n)).tolil()
    K = sp.coo_matrix((kv, (rows, cols)), shape=(n, n)).tocsr()
    M[0, 0] = p.Im + p.rho * p.L**3 / 3
    M[0, :] = M[0, :] + m_theta[None, :]
    M[:, 0] = M[:, 0] + m_theta[:, None]
    M[0, 0] = p.Im + p.rho * p.L**3 / 3
    theta = np.zeros(n)
    theta[0] = 1.0
    yL = np.zeros(n)
    yL[2 * N - 1] = 1.0
    b_tip = p.L * theta + yL  # l(L) = L theta + y(L): where the payload and F act
    M = sp.csr_matrix(M) + p.m * sp.csr_matrix(np.outer(b_tip, b_tip))
    lxx0 = np.zeros(n)
    H2 = hermite(np.array([0.0]), h, 2)[:, 0]
    for k, d in enumerate(_element_dofs(0)):
        if d >= 0:
            lxx0[d] = H2[k]
    if tip_shear == "element":
        lxxx = np.zeros(n)
        H3 = hermite(np.array([1.0]), h, 3)[:, 0]
        for k, d in enumerate(_element_dofs(N - 1)):
            if d >= 0:
                lxxx[d] += H3[k]
        outputs = mechanical_outputs(n, theta, yL, lxxx, lxx0, p.L, kelvin_voigt=p.kelvin_voigt)
    else:
        outputs = payload_balance_outputs(n, theta, yL, lxx0, p, b_tip)
    D, visc, visc_text = damping(M, K, sigma)
    D = with_damping(D, p, M, K, b_tip)  # (D7): c K + (mu/rho)(M - Im e0 e0^T - m b b^T) + B e0 e0^T
    return SecondOrderSystem(
        M=M,
        D=D,
        K=K,
        B=input_matrix(n, theta, b_tip),
        outputs=outputs,
        p=p,
        name=f"fem:{N}" + ("" if tip_shear == "flux" else f"/{tip_shear}") + visc,
        description=f"cubic Hermite FE, consistent mass, {N} elements, tip shear: {tip_shear}"
        + visc_text
        + damping_text(p),
        field_map=HermiteField(p.L, N),
        tip_shear=tip_shear,
    )
