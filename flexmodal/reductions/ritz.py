r"""The Ritz machinery every reduction of the link is built on (docs/reductions.md §1–§2).

Gauss–Legendre quadrature on [0, L], the admissible deflection bases (clamped-free and
clamped-mass exact shapes, Legendre polynomials, the rigid mode beside them), the Ritz mass and
stiffness matrices (R3) and the second-order system they define, with measurements from the shapes
(R4). :mod:`flexmodal.reductions.assumed` and :mod:`flexmodal.reductions.modal` both use them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre as leg

from flexmodal.damping import damping_text, with_damping
from flexmodal.outputs import input_matrix, mechanical_outputs
from flexmodal.params import Manipulator, check_count
from flexmodal.pde.exact import ExactModes, exact_modes
from flexmodal.system import FieldMap, SecondOrderSystem

__all__ = [
    "BASES",
    "ExactShapeBasis",
    "InertialField",
    "PolynomialBasis",
    "RigidPlusBasis",
    "default_quadrature",
    "gauss_legendre",
    "ritz_matrices",
    "ritz_system",
    "shape_basis",
]

#: Admissible deflection bases of :func:`flexmodal.assumed_modes`.
BASES = ("clamped-free", "clamped-mass", "polynomial")


# --- quadrature --------------------------------------------------------------------------------
def gauss_legendre(L: float, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, L] (exact for polynomials of degree 2 n_nodes - 1)."""
    xg, wg = leg.leggauss(n_nodes)
    return 0.5 * L * (xg + 1.0), 0.5 * L * wg


def default_quadrature(n_shapes: int) -> int:
    """Enough nodes for products of second derivatives of shapes with about n_shapes half-waves."""
    return 64 + 8 * n_shapes


# --- bases ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ExactShapeBasis:
    r"""Deflection shapes :math:`\phi_j = s_j\,(W_j(x) - xW_j'(0))` taken from exact modes.

    ``modes`` are clamped-hub modes of some (possibly modified) manipulator, ``scale`` the factors
    :math:`s_j` that make :math:`\int_0^L\phi_j^2\,dx = L`.
    """

    modes: ExactModes
    scale: np.ndarray

    @property
    def n(self) -> int:
        return len(self.scale)

    def __call__(self, x, derivative: int = 0) -> np.ndarray:
        return self.scale[:, None] * self.modes.deflection(x, derivative)


@dataclass(frozen=True)
class PolynomialBasis:
    r"""Polynomial deflection shapes, orthonormal in :math:`\tfrac1L\int_0^L\phi_i\phi_j\,dx`.

    :math:`\phi_j = \sum_k c_{jk} P_k(s)`, :math:`s = 2x/L - 1`, a Legendre series; the rows of
    ``coef`` are a lower-triangular recombination of :math:`\xi^2 P_{j-1}(s)`,
    :math:`\xi = x/L`, so the first n shapes span :math:`\{x^2, \dots, x^{n+1}\}` for every n
    (nested Ritz spaces).
    """

    L: float
    coef: np.ndarray  # (n, n + 2) Legendre coefficients in s

    @property
    def n(self) -> int:
        return self.coef.shape[0]

    def __call__(self, x, derivative: int = 0) -> np.ndarray:
        if derivative not in (0, 1, 2, 3, 4):
            raise ValueError(f"derivative must be 0..4, got {derivative!r}")
        s = 2.0 * np.atleast_1d(np.asarray(x, dtype=float)) / self.L - 1.0
        c = leg.legder(self.coef, m=derivative, scl=2.0 / self.L, axis=1) if derivative else self.coef
        return leg.legval(s, c.T)


@dataclass(frozen=True)
class RigidPlusBasis:
    r"""Inertial shapes of the assumed-mode coordinates: :math:`\psi_0 = x` (theta), :math:`\psi_j = \phi_j`."""

    basis: Callable  # (x, derivative) -> rows of the basis functions

    def __call__(self, x, derivative: int = 0) -> np.ndarray:
        x = np.atleast_1d(np.asarray(x, dtype=float))
        rigid = x if derivative == 0 else np.full_like(x, 1.0 if derivative == 1 else 0.0)
        return np.vstack([rigid[None, :], self.basis(x, derivative)])


@dataclass(frozen=True)
class InertialField(FieldMap):
    r"""Deflection rows :math:`y(x) = \sum_k (\psi_k(x) - x\psi_k'(0))\eta_k` of inertial shapes,
    and their x-derivatives (0..3, from the shapes' own derivatives; smooth, so ``nodes`` is None).
    """

    shapes: Callable  # (x, derivative) -> rows of the inertial shapes

    def evaluate(self, x, derivative) -> np.ndarray:
        rows = self.shapes(x, derivative)
        if derivative == 0:
            rows = rows - np.outer(self.shapes(0.0, 1)[:, 0], x)
        elif derivative == 1:
            rows = rows - self.shapes(0.0, 1)[:, 0][:, None]
        return rows.T


def _unit_l2(basis_values_at_quad: np.ndarray, w: np.ndarray, L: float) -> np.ndarray:
    """Factors making int phi_j^2 dx = L."""
    return np.sqrt(L / ((basis_values_at_quad**2) @ w))


def _exact_basis(p: Manipulator, n: int, payload: bool) -> ExactShapeBasis:
    """Clamped-hub exact modes, with (``clamped-mass``) or without (``clamped-free``) the payload."""
    base = p.undamped()  # the shapes are the undamped beam's; the damping enters through D
    modes = exact_modes(base if payload else base.with_(m=0.0), n, hub="clamped")
    x, w = gauss_legendre(p.L, default_quadrature(n))
    return ExactShapeBasis(modes, _unit_l2(modes.deflection(x), w, p.L))


def _polynomial_basis(L: float, n: int) -> PolynomialBasis:
    """Legendre-based x^2 P_k shapes, Cholesky-orthonormalized (Gram-Schmidt in L2)."""
    raw = np.zeros((n, n + 2))
    xi2 = leg.poly2leg([0.25, 0.5, 0.25])  # xi^2 = (s + 1)^2 / 4 as a Legendre series in s
    for j in range(n):
        pj = np.zeros(j + 1)
        pj[j] = 1.0
        prod = leg.legmul(xi2, pj)
        raw[j, : prod.size] = prod
    x, w = gauss_legendre(L, n + 4)
    vals = leg.legval(2 * x / L - 1, raw.T)
    gram = (vals * w) @ vals.T / L
    chol = np.linalg.cholesky(gram)  # gram = chol chol^T, chol lower triangular
    return PolynomialBasis(L, np.linalg.solve(chol, raw))


def shape_basis(p: Manipulator, n: int, basis: str = "clamped-free"):
    r"""The first ``n`` admissible deflection shapes of a named basis, with :math:`\int\phi_j^2 = L`.

    Parameters
    ----------
    p : Manipulator
    n : int
        Number of shapes, >= 1.
    basis : {"clamped-free", "clamped-mass", "polynomial"}
        * ``"clamped-free"``: cantilever modes without payload,
          :math:`\phi_j = \cosh\beta_jx - \cos\beta_jx - \sigma_j(\sinh\beta_jx - \sin\beta_jx)`,
          :math:`1 + \cos\beta_jL\cosh\beta_jL = 0`; they satisfy :math:`\phi''(L) = \phi'''(L) = 0`.
        * ``"clamped-mass"``: cantilever modes with the payload
          (:math:`EI\phi'''(L) = -m\omega_j^2\phi(L)`), the clamped-hub exact modes.
        * ``"polynomial"``: :math:`x^2, \dots, x^{n+1}`, orthonormalized; no natural boundary
          condition holds.

    Returns
    -------
    callable
        ``basis(x, derivative)`` -> array (n, len(x)). Signs: exact-mode shapes have
        :math:`\phi_j(L) > 0` (the classic cantilever formula alternates, :math:`(-1)^{j+1}2`).
    """
    n = check_count("n", n, 1)
    if basis == "clamped-free":
        return _exact_basis(p, n, payload=False)
    if basis == "clamped-mass":
        return _exact_basis(p, n, payload=True)
    if basis == "polynomial":
        return _polynomial_basis(p.L, n)
    raise ValueError(f"unknown assumed-mode basis {basis!r}; choose one of {BASES}")


# --- Ritz assembly -------------------------------------------------------------------------------
def ritz_matrices(p: Manipulator, shapes, n_quad: int) -> tuple[np.ndarray, np.ndarray]:
    r"""Mass and stiffness matrices (docs eq. (R3)) of inertial shapes :math:`\psi_k`.

    Parameters
    ----------
    p : Manipulator
    shapes : callable
        ``shapes(x, derivative)`` -> (n_dof, len(x)), with :math:`\psi_k(0) = 0`.
    n_quad : int
        Gauss-Legendre nodes on [0, L].

    Returns
    -------
    M, K : numpy.ndarray
        Symmetric (n_dof, n_dof) [kg, N/m in the units of the coordinates].
    """
    x, w = gauss_legendre(p.L, n_quad)
    psi, psi2 = shapes(x), shapes(x, 2)
    slope0, tip = shapes(0.0, 1)[:, 0], shapes(p.L)[:, 0]
    M = p.rho * (psi * w) @ psi.T + p.Im * np.outer(slope0, slope0) + p.m * np.outer(tip, tip)
    K = p.EI * (psi2 * w) @ psi2.T
    return 0.5 * (M + M.T), 0.5 * (K + K.T)


def ritz_system(p: Manipulator, shapes, M, K, name: str, description: str) -> SecondOrderSystem:
    r"""A :class:`SecondOrderSystem` in the coordinates of inertial shapes :math:`\psi_k` (eq. (R4)).

    B and the measurements are read off the shapes at the boundary: a hub torque works on
    :math:`\theta = \sum\psi_k'(0)\eta_k`, a tip force on :math:`l(L) = \sum\psi_k(L)\eta_k`;
    ``lxxx_L`` :math:`= \sum\psi_k'''(L)\eta_k` and ``lxx_0`` :math:`= \sum\psi_k''(0)\eta_k` are
    the basis' own boundary derivatives (under Kelvin-Voigt damping with their stress rates,
    :math:`r(\eta + c\dot\eta)`). D is the physical damping of ``p``
    (:func:`flexmodal.damping.damping_matrix` with these rows of theta and l(L); 0 undamped).
    """
    n = M.shape[0]
    theta, lL = shapes(0.0, 1)[:, 0], shapes(p.L)[:, 0]
    lxxx, lxx0 = shapes(p.L, 3)[:, 0], shapes(0.0, 2)[:, 0]
    outputs = mechanical_outputs(n, theta, lL - p.L * theta, lxxx, lxx0, p.L, kelvin_voigt=p.kelvin_voigt)
    return SecondOrderSystem(
        M=M,
        D=with_damping(np.zeros((n, n)), p, M, K, lL, theta),
        K=K,
        B=input_matrix(n, theta, lL),
        outputs=outputs,
        p=p,
        name=name,
        description=description + damping_text(p),
        field_map=InertialField(shapes),
        tip_shear="basis",
    )
