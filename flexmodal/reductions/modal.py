r"""Galerkin (modal) reductions: onto the exact modes of the PDE, or onto a full model's own modes.

Two sources (docs/reductions.md §2):

* a :class:`~flexmodal.params.Manipulator`: the inertial displacement is expanded in the
  unconstrained (hub free) modes, :math:`l(x,t) = \sum_{k=0}^{n} W_k(x)\eta_k(t)`, rigid mode
  :math:`W_0 = x/\sqrt J` first (docs eq. (R5)). With the exact modes, orthonormal in
  :math:`\langle W_i, W_j\rangle = \int\rho W_iW_j + I_mW_i'(0)W_j'(0) + mW_i(L)W_j(L) = \delta_{ij}`,

  .. math::

      \ddot\eta_k + \omega_k^2\eta_k = W_k'(0)(\tau + p_1) + W_k(L)(F + p_2), \qquad
      \theta = \sum_k W_k'(0)\eta_k, \quad y(L) = \sum_k (W_k(L) - LW_k'(0))\eta_k,        \tag{R6}

  :math:`l_{xxx}(L) = \sum_k W_k'''(L)\eta_k`, :math:`l_{xx}(0) = \sum_k W_k''(0)\eta_k`.
  ``basis="pinned-free"`` uses instead the unconstrained modes of the bare beam
  (:math:`I_m = m = 0`, :math:`\tan\beta L = \tanh\beta L`), which do not depend on the hub or the
  payload; the matrices are then the Ritz matrices (R3) of :mod:`flexmodal.reductions.ritz`.

* a :class:`~flexmodal.system.SecondOrderSystem` (``galerkin(fem_model(p, 100), 6)``): projection
  onto its lowest mass-normalized eigenvectors :math:`V` (docs eq. (R7)),

  .. math::

      q = V\eta, \quad V^TMV = I, \quad V^TKV = \Omega^2, \quad
      \ddot\eta + V^TDV\dot\eta + \Omega^2\eta = V^TBu, \quad
      y = c_qV\eta + c_vV\dot\eta + c_aV\ddot\eta + d_u u.

In every case ``n_modes`` counts the **elastic** modes; the rigid mode is always included, so
the reduced model has ``n_modes + 1`` degrees of freedom.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexmodal.params import Manipulator, check_count, check_size
from flexmodal.pde.exact import exact_modes
from flexmodal.reductions.ritz import default_quadrature, ritz_matrices, ritz_system
from flexmodal.system import DerivedField, FieldMap, Output, SecondOrderSystem, as_field_map

__all__ = ["GALERKIN_BASES", "ProjectedField", "galerkin", "lowest_modes"]

#: Bases of :func:`galerkin` for a Manipulator source.
GALERKIN_BASES = ("exact", "pinned-free")

_DENSE_LIMIT = 1500  # dense generalized eigh up to this many dofs, shift-invert Lanczos above


@dataclass(frozen=True)
class ProjectedField(DerivedField):
    """Field rows of a source model composed with the reduction basis: y(x) = Phi(x) V eta
    (every derivative and the nodes of the source's field map).
    """

    fmap: FieldMap
    V: np.ndarray

    def evaluate(self, x, derivative) -> np.ndarray:
        return self.fmap(x, derivative) @ self.V


def _dense(a) -> np.ndarray:
    return a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)


def lowest_modes(model: SecondOrderSystem, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    r"""The rigid mode and the lowest ``n_modes`` elastic modes of :math:`(K, M)`.

    Returns
    -------
    lam : numpy.ndarray
        (n_modes + 1,) eigenvalues :math:`\omega_k^2` [rad²/s²], the rigid one set to exactly 0.
    V : numpy.ndarray
        (n_dof, n_modes + 1) eigenvectors with :math:`V^TMV = I`, each signed so that its tip
        displacement :math:`l(L)` is >= 0 (the convention of :func:`~flexmodal.pde.exact.exact_modes`).

    Raises
    ------
    ValueError
        If ``n_modes`` exceeds the model's elastic degrees of freedom, or the model has no rigid
        mode (its lowest eigenvalue is not ~0).
    """
    n_dof = model.n_dof
    k = n_modes + 1
    if k > n_dof:
        raise ValueError(f"n_modes = {n_modes} exceeds the {n_dof - 1} elastic modes of {model.name!r}")
    scale = model.p.omega0**2
    if n_dof <= _DENSE_LIMIT:
        lam, V = sla.eigh(_dense(model.K), _dense(model.M), subset_by_index=[0, k - 1])
    else:
        lam, V = spla.eigsh(sp.csc_matrix(model.K), k=k, M=sp.csc_matrix(model.M), sigma=-1e-2 * scale, which="LM")
        order = np.argsort(lam)
        lam, V = lam[order], V[:, order]
        V = V / np.sqrt(np.einsum("ik,ik->k", V, model.M @ V))
    if abs(lam[0]) > 1e-6 * scale:
        raise ValueError(f"model {model.name!r} has no rigid mode (lowest eigenvalue {lam[0]:.3g})")
    lam = lam.copy()
    lam[0] = 0.0
    tip = model.outputs["lL"].cq @ V
    V = V * np.where(tip < 0, -1.0, 1.0)
    return lam, V


def _project_output(o: Output, V: np.ndarray) -> Output:
    return Output(o.cq @ V, o.cv @ V, None if o.ca is None else o.ca @ V, o.du)


def _galerkin_system(model: SecondOrderSystem, n: int) -> SecondOrderSystem:
    lam, V = lowest_modes(model, n)
    Dr = V.T @ (model.D @ V)
    outputs = {nm: _project_output(o, V) for nm, o in model.outputs.items()}
    base = as_field_map(model.field_map)
    fmap = None if base is None else ProjectedField(base, V)
    return SecondOrderSystem(
        M=np.eye(n + 1),
        D=0.5 * (Dr + Dr.T),
        K=np.diag(lam),
        B=V.T @ model.B,
        outputs=outputs,
        p=model.p,
        name=f"galerkin:{n}({model.name})",
        description=f"Galerkin projection of {model.name} onto its rigid + {n} lowest elastic modes",
        field_map=fmap,
        tip_shear=model.tip_shear,
    )


def _galerkin_exact(p: Manipulator, n: int) -> SecondOrderSystem:
    modes = exact_modes(p.undamped(), n, hub="free")  # the undamped modes; the damping enters through D
    return ritz_system(
        p,
        modes,
        np.eye(n + 1),
        np.diag(modes.omega**2),
        name=f"galerkin:{n}",
        description=f"Galerkin on the exact unconstrained modes: rigid + {n} elastic",
    )


def _galerkin_pinned_free(p: Manipulator, n: int) -> SecondOrderSystem:
    modes = exact_modes(p.undamped().with_(Im=0.0, m=0.0), n, hub="free")
    M, K = ritz_matrices(p, modes, default_quadrature(n + 1))
    return ritz_system(
        p,
        modes,
        M,
        K,
        name=f"galerkin:{n}/pinned-free",
        description=f"Galerkin/Ritz on the bare beam's pinned-free modes: rigid + {n} elastic",
    )


#: Largest number of PDE modes galerkin() projects onto.
MAX_GALERKIN_MODES = 200


def galerkin(source, n_modes: int, basis: str = "exact") -> SecondOrderSystem:
    r"""Galerkin reduction onto the rigid mode plus ``n_modes`` elastic modes.

    Parameters
    ----------
    source : Manipulator or SecondOrderSystem
        A Manipulator is projected onto unconstrained PDE modes (eq. (R6)); a full model
        (``fd_model``, ``fem_model``, any SecondOrderSystem with a rigid mode) onto its own lowest
        mass-normalized eigenvectors (eq. (R7)).
    n_modes : int
        Number of **elastic** modes, >= 1. The rigid (hub) mode is always included, so the model
        has ``n_modes + 1`` degrees of freedom and ``2 n_modes + 2`` states.
    basis : {"exact", "pinned-free"}
        For a Manipulator: ``"exact"`` (M = I, K = diag(omega²), the exact frequencies) or
        ``"pinned-free"`` (the bare beam's modes, a Rayleigh-Ritz model with upper-bound
        frequencies). For a SecondOrderSystem only ``"exact"`` (its own modes) is meaningful.

    Returns
    -------
    SecondOrderSystem
        Same inputs and measurements as the source (for a system source its measurement rows are
        projected, feedthroughs kept); ``field`` is the source's field composed with V. The damping
        is the source's projected, :math:`V^TDV`, or for a damped Manipulator (D7) of
        docs/model.md on the undamped modes.

    Raises
    ------
    ValueError
        If ``n_modes < 1``, exceeds the source's elastic modes, or the basis is unknown.
    """
    n = check_count("n_modes", n_modes, 1)
    if basis not in GALERKIN_BASES:
        raise ValueError(f"unknown Galerkin basis {basis!r}; choose one of {GALERKIN_BASES}")
    if isinstance(source, Manipulator):
        n = check_size(
            "n_modes",
            n,
            MAX_GALERKIN_MODES,
            1,
            "the exact modes and their quadrature grow like n^3: 200 modes take under 1 s",
        )
    if isinstance(source, SecondOrderSystem):
        if basis != "exact":
            raise ValueError("a SecondOrderSystem is projected onto its own modes: use basis='exact'")
        return _galerkin_system(source, n)
    if isinstance(source, Manipulator):
        return _galerkin_exact(source, n) if basis == "exact" else _galerkin_pinned_free(source, n)
    raise TypeError(f"galerkin() needs a Manipulator or a SecondOrderSystem, got {type(source).__name__}")
