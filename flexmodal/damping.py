r"""Physical damping of the link: the damping matrix of every mechanical model, and damping ratios
(docs/model.md §3, eq. (M1d)-(M4d), and §5.5).

With Kelvin-Voigt damping c [s], air damping μ [N·s/m²] on the absolute velocity
:math:`l_t = x\theta_t + y_t` and joint friction B [N·m·s/rad] (the fields ``kelvin_voigt``,
``viscous``, ``hub_damping`` of :class:`~flexmodal.params.Manipulator`), the link obeys

.. math::

    \rho l_{tt} + \mu l_t + EI(l_{xxxx} + c\,l_{xxxxt}) = 0, \qquad
    I_m\theta_{tt} + B\theta_t - EI(l_{xx} + c\,l_{xxt})(0) = \tau + p_1,

    m\,l_{tt}(L) - EI(l_{xxx} + c\,l_{xxxt})(L) = F + p_2, \qquad
    l(0) = 0,\quad (l_{xx} + c\,l_{xxt})(L) = 0 .

These are Lagrange's equations of the kinetic and strain energies with the Rayleigh dissipation
function

.. math::

    R = \tfrac12 c\,EI\!\int_0^L l_{xxt}^2\,dx + \tfrac12\mu\!\int_0^L l_t^2\,dx + \tfrac12 B\theta_t^2 ,

so a model whose energies are :math:`\tfrac12\dot q^TM\dot q` and :math:`\tfrac12 q^TKq` gets
its damping from the same discretization of R:

.. math::

    D = c\,K + \frac{\mu}{\rho}\big(M - I_m t t^T - m\,b b^T\big) + B\,t t^T,
    \qquad \theta = t^Tq,\quad l(L) = b^Tq .                                  \tag{D7}

This is exact for the energy-based models here, because of two facts about how M and K are built
(both checked in tests/test_damping.py on FD, FE, assumed modes and Galerkin):

* K is the beam's bending stiffness :math:`EI\int\kappa^2` alone: the hub and the payload add no
  stiffness (a rigid rotation has Kq = 0). So :math:`\tfrac12 c\,\dot q^TK\dot q` is the
  discretized :math:`\tfrac12 cEI\int l_{xxt}^2`, and :math:`cK` carries the stress rate into
  every boundary term (the hub moment and the tip force become :math:`EI(l_{xx} + c\,l_{xxt})(0)`
  and :math:`EI(l_{xxx} + c\,l_{xxxt})(L)`).
* M is the beam's :math:`\rho\int l_t^2` plus the hub's :math:`I_m\theta_t^2` plus the payload's
  :math:`m\,l_t(L)^2`, each a separate term (FD: :math:`P^T\mathrm{diag}(\rho w)P + I_m e_0e_0^T
  + m\,b b^T`; FE and Ritz: the quadrature of :math:`\rho\int l_t^2` plus the two point masses;
  the exact-mode Galerkin model: :math:`I = \langle W_i, W_j\rangle`, whose beam part is
  :math:`\rho\int W_iW_j`). So :math:`M - I_mtt^T - m\,bb^T` is the beam's kinetic form alone,
  and :math:`\mu/\rho` times it the discretized :math:`\tfrac12\mu\int l_t^2` (for a rigid
  rotation it gives :math:`\rho L^3/3`).

The ratios of the damped modes (:func:`damped_modes`) come from the eigenvalues of the
first-order form in the undamped modes' energy coordinates, which are well scaled: a stiff model's
plain first-order form :math:`(q, \dot q)` loses the small real parts of its low modes.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from flexmodal.params import Manipulator, check_count, check_manipulator, check_size

__all__ = [
    "MAX_DAMPED_DOF",
    "damped_modes",
    "damping_matrix",
    "damping_text",
    "first_ratios",
    "oscillatory",
    "with_damping",
]

#: Largest model whose damped modes are computed (dense eigenvalues of 2 n_dof states).
MAX_DAMPED_DOF = 2000


def _row(v, n: int, name: str) -> np.ndarray:
    """A dof index or a row of length n, as a float row."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        if not 0 <= v < n:
            raise ValueError(f"{name} = {v} is not a dof index in [0, {n})")
        r = np.zeros(n)
        r[int(v)] = 1.0
        return r
    r = np.asarray(v, dtype=float).ravel()
    if r.shape != (n,):
        raise ValueError(f"{name} must be a dof index or a row of length {n}, got shape {r.shape}")
    return r


def damping_matrix(p: Manipulator, M, K, tip, hub=0):
    r"""The physical damping matrix (D7) of a model with mass M and stiffness K.

    Parameters
    ----------
    p : Manipulator
        Its ``kelvin_voigt`` c, ``viscous`` μ and ``hub_damping`` B are used.
    M, K : numpy.ndarray or scipy sparse matrix
        The model's mass and stiffness matrices (module docstring: K the beam's bending stiffness
        alone, M the beam's, the hub's and the payload's kinetic forms).
    tip : array_like
        The row b of the tip displacement, :math:`l(L) = b^Tq`.
    hub : int or array_like
        The hub angle's dof index (0 for FD, FE and assumed modes), or its row t,
        :math:`\theta = t^Tq` (the exact-mode Galerkin model: :math:`t_k = W_k'(0)`).

    Returns
    -------
    numpy.ndarray or scipy.sparse.csr_matrix
        D, symmetric positive semi-definite; sparse if M is.
    """
    p = check_manipulator(p)
    n = M.shape[0]
    t, b = _row(hub, n, "hub"), _row(tip, n, "tip")
    c, mu, B = p.kelvin_voigt, p.viscous, p.hub_damping
    if sp.issparse(M):
        ts, bs = sp.csr_matrix(t[:, None]), sp.csr_matrix(b[:, None])
        tt, bb = ts @ ts.T, bs @ bs.T
        beam = sp.csr_matrix(M) - p.Im * tt - p.m * bb
        return sp.csr_matrix(c * sp.csr_matrix(K) + (mu / p.rho) * beam + B * tt)
    tt, bb = np.outer(t, t), np.outer(b, b)
    beam = np.asarray(M, dtype=float) - p.Im * tt - p.m * bb
    D = c * np.asarray(K, dtype=float) + (mu / p.rho) * beam + B * tt
    return 0.5 * (D + D.T)


def with_damping(D0, p: Manipulator, M, K, tip, hub=0):
    """``D0`` (a model's other damping, e.g. the numerical viscosity) plus :func:`damping_matrix`;
    ``D0`` itself, unchanged, for an undamped ``p``.
    """
    if not p.damped:
        return D0
    D = damping_matrix(p, M, K, tip, hub)
    return sp.csr_matrix(D0 + D) if sp.issparse(D0) or sp.issparse(D) else D0 + D


def damping_text(p: Manipulator) -> str:
    """The description suffix of a damped model (empty for an undamped ``p``)."""
    parts = [
        f"{what} {v:g} {unit}"
        for what, v, unit in (
            ("Kelvin-Voigt c =", p.kelvin_voigt, "s"),
            ("viscous mu =", p.viscous, "N s/m^2"),
            ("hub damping B =", p.hub_damping, "N m s/rad"),
        )
        if v != 0.0
    ]
    return (", physical damping: " + ", ".join(parts)) if parts else ""


def oscillatory(lam) -> tuple[np.ndarray, np.ndarray]:
    r"""(natural frequencies :math:`|\lambda|`, damping ratios :math:`-\mathrm{Re}\lambda/|\lambda|`)
    of the oscillatory eigenvalues (Im λ > 0) among ``lam``, lowest :math:`|\lambda|` first. Real
    eigenvalues (the rigid mode, overdamped modes) have no ratio and are left out.
    """
    lam = np.asarray(lam, dtype=complex)
    lam = lam[lam.imag > 0]
    w = np.abs(lam)
    order = np.argsort(w, kind="stable")
    return w[order], -lam.real[order] / w[order]


def damped_modes(M, D, K) -> tuple[np.ndarray, np.ndarray]:
    r"""(natural frequencies [rad/s], damping ratios) of the oscillatory modes of
    :math:`M\ddot q + D\dot q + Kq = 0`, lowest first (:func:`oscillatory`).

    The eigenvalues are those of the first-order form in the undamped modes' energy coordinates
    :math:`z = (\Omega\eta, \dot\eta)`, :math:`q = V\eta`, :math:`V^TMV = I`,
    :math:`V^TKV = \Omega^2`:

    .. math::  \dot z = \begin{pmatrix}0 & \Omega\\ -\Omega & -V^TDV\end{pmatrix} z,

    whose characteristic polynomial is :math:`\det(\lambda^2 + \lambda V^TDV + \Omega^2)`. Dense:
    one ``eigh`` of (K, M) and one ``eig`` of twice the size, n_dof <= :data:`MAX_DAMPED_DOF`.
    """
    check_size("n_dof", M.shape[0], MAX_DAMPED_DOF, why="dense eigenvalues of 2 n_dof states")
    dense = lambda a: a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)
    w2, V = sla.eigh(dense(K), dense(M))
    om = np.sqrt(np.maximum(w2, 0.0))
    Dm = V.T @ (dense(D) @ V)
    n = len(om)
    A = np.block([[np.zeros((n, n)), np.diag(om)], [-np.diag(om), -0.5 * (Dm + Dm.T)]])
    return oscillatory(np.linalg.eigvals(A))


def first_ratios(zeta: np.ndarray, n: int, name: str) -> np.ndarray:
    """The first ``n`` of ``zeta`` (n >= 1), or ValueError if model ``name`` has fewer oscillatory modes."""
    n = check_count("n", n, 1)
    if len(zeta) < n:
        raise ValueError(f"n = {n} exceeds the {len(zeta)} oscillatory modes of {name!r} (the others are overdamped)")
    return zeta[:n]
