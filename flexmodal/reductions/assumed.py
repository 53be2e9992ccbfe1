r"""Assumed-mode (Lagrange / Rayleigh-Ritz) reduction of the hub-beam-payload model (docs/reductions.md §1).

The deflection is expanded in ``n`` admissible shapes that satisfy the geometric boundary
conditions :math:`\phi_j(0) = \phi_j'(0) = 0`,

.. math::

    y(x, t) = \sum_{j=1}^{n} \phi_j(x)\, q_j(t), \qquad q = (\theta, q_1, \dots, q_n),
    \qquad l(x, t) = x\theta + y(x, t),                                      \tag{R1}

and Lagrange's equations of the kinetic and potential energies of docs/model.md give
:math:`M_q\ddot q + K_q q = B u` with (docs/reductions.md eq. (R2))

.. math::

    M_{\theta\theta} = I_m + \rho L^3/3 + mL^2, \quad
    M_{\theta j} = \int_0^L \rho x\phi_j\,dx + mL\phi_j(L), \quad
    M_{ij} = \int_0^L \rho\phi_i\phi_j\,dx + m\phi_i(L)\phi_j(L),

    K_{ij} = \int_0^L EI\,\phi_i''\phi_j''\,dx, \qquad
    B = \begin{pmatrix} 1 & L \\ 0 & \phi_1(L) \\ \vdots & \vdots \\ 0 & \phi_n(L)\end{pmatrix}
    \text{ for } (\tau, F) \text{ (and the same columns for } p_1, p_2).

Both are one case of the Ritz matrices of *inertial* shapes :math:`\psi_k` with
:math:`l = \sum_k \psi_k\eta_k` (here :math:`\psi_0 = x`, :math:`\psi_j = \phi_j`), docs eq. (R3):

.. math::

    M_{kl} = I_m\psi_k'(0)\psi_l'(0) + \int_0^L\rho\psi_k\psi_l\,dx + m\psi_k(L)\psi_l(L), \qquad
    K_{kl} = \int_0^L EI\,\psi_k''\psi_l''\,dx,

which :func:`~flexmodal.reductions.ritz.ritz_matrices` assembles with Gauss-Legendre quadrature and which
:mod:`flexmodal.reductions.modal` reuses. Measurements come from the shapes (docs eq. (R4)):
:math:`\theta = \sum\psi_k'(0)\eta_k`, :math:`y(L) = \sum(\psi_k(L) - L\psi_k'(0))\eta_k`,
:math:`l_{xxx}(L) = \sum\psi_k'''(L)\eta_k`, :math:`l_{xx}(0) = \sum\psi_k''(0)\eta_k`. Whatever
the basis gets wrong at the boundary is therefore visible in the measurements: the clamped-free
cantilever modes have :math:`\phi_j'''(L) = 0`, so their ``lxxx_L`` vanishes identically (to
round-off), although the true tip shear :math:`-m\ddot l(L)/EI` does not.
"""

from __future__ import annotations

from flexmodal.params import Manipulator, check_manipulator, check_size
from flexmodal.reductions.ritz import RigidPlusBasis, default_quadrature, ritz_matrices, ritz_system, shape_basis
from flexmodal.system import SecondOrderSystem

__all__ = ["assumed_modes"]


#: Largest number of assumed shapes (assumed_modes(p, 200) takes about 1 s).
MAX_MODES = 200


def assumed_modes(p: Manipulator, n_modes: int, basis: str = "clamped-free") -> SecondOrderSystem:
    r"""Assumed-mode model :math:`M_q\ddot q + K_q q = Bu` in :math:`q = (\theta, q_1, \dots, q_n)`.

    Lagrange's equations of (R1) with the matrices of docs/reductions.md eq. (R2). Being a
    Rayleigh-Ritz model of a conservative system, its frequencies are upper bounds of the exact
    ones and decrease monotonically with ``n_modes`` (nested bases).

    Parameters
    ----------
    p : Manipulator
    n_modes : int
        Number of elastic shapes n >= 1; the model has n + 1 degrees of freedom (theta first).
    basis : {"clamped-free", "clamped-mass", "polynomial"}
        See :func:`shape_basis`.

    Returns
    -------
    SecondOrderSystem
        Named ``amm:n/basis``; ``field(q, x)`` gives :math:`y = \sum\phi_j(x)q_j`; ``tip_shear`` is
        ``"basis"`` (:math:`\sum\phi_j'''(L)q_j`, identically 0 for ``clamped-free``). A damped
        ``p`` adds :math:`D\dot q` (docs/model.md (D7), from these M and K; the shapes stay the
        undamped beam's).

    Raises
    ------
    ValueError
        If ``n_modes < 1`` or the basis is unknown.
    """
    p = check_manipulator(p)
    n = check_size("n_modes", n_modes, MAX_MODES, 1, "the Ritz quadrature grows like n^3: 200 shapes take about 1.3 s")
    phi = shape_basis(p, n, basis)
    shapes = RigidPlusBasis(phi)
    M, K = ritz_matrices(p, shapes, default_quadrature(n))
    return ritz_system(
        p,
        shapes,
        M,
        K,
        name=f"amm:{n}/{basis}",
        description=f"assumed modes, {n} {basis} shapes (Lagrange/Ritz, theta + y = sum phi_j q_j)",
    )
