r"""pyMOR reductions as flexmodal models (docs/reductions.md §8).

:func:`from_pymor` turns a pyMOR ``LTIModel`` or ``SecondOrderModel`` (a model's own
``to_pymor()``, or any reduction of it) back into a flexmodal system with the named inputs and
measurements of ``like``, so every analysis, controller and simulation runs on it.

:func:`pymor_reduce` applies pyMOR's reductors with the hub's rigid mode kept exactly, as
:func:`flexmodal.balanced` does (docs/reductions.md §3): the model is split in its modal
coordinates into the rigid double integrator and the elastic part with modal damping
:math:`\zeta` (eq. (R8)); pyMOR reduces the elastic part only,

.. math::

    \dot z = A_e z + B_e u, \quad y = C_e z \qquad\text{(BT, LQG-BT, IRKA: } r \text{ states)}, \\
    \ddot\eta + 2\zeta\Omega\dot\eta + \Omega^2\eta = b\,u, \quad y = C_p\eta + C_v\dot\eta
    \qquad\text{(SOBT: } r/2 \text{ degrees of freedom)},

and the rigid pair and the feedthrough are carried over unchanged. (Unsplit, the double
integrator has no Gramians, and the undamped elastic modes none either.)
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from flexmodal.params import check_choice, check_count
from flexmodal.pymor_models import lti_model, pymor_iosys, pymor_reductors, second_order_model
from flexmodal.reductions.balancing import modal_split
from flexmodal.system import INPUTS, FirstOrderSystem, Output, SecondOrderSystem

__all__ = ["from_pymor", "pymor_reduce", "PYMOR_METHODS"]

#: Reductors of :func:`pymor_reduce`.
PYMOR_METHODS = ("bt", "lqgbt", "irka", "sobt")


def _dense(a) -> np.ndarray:
    if a is None:
        return None
    return a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)


def _is_mechanical(M, E, K) -> bool:
    sym = all(np.allclose(X, X.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(X).max())) for X in (M, E, K))
    if not sym:
        return False
    try:
        np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return False
    return True


def from_pymor(rom, like, name: str | None = None):
    r"""A flexmodal system from a pyMOR model with ``like``'s signals.

    Parameters
    ----------
    rom : pymor.models.iosys.LTIModel or SecondOrderModel
        Four inputs (``tau, F, p1, p2``) and ``like``'s outputs, in ``like.output_names`` order
        (as ``like.to_pymor()`` and any pyMOR reduction of it have).
    like : SecondOrderSystem or FirstOrderSystem
        The model the signal names and parameters come from.
    name : str, optional
        Default ``pymor:<rom.name>``.

    Returns
    -------
    SecondOrderSystem or FirstOrderSystem
        A ``SecondOrderModel`` with symmetric :math:`M, E, K` and positive definite :math:`M`
        becomes a SecondOrderSystem (outputs :math:`C_p q + C_v\dot q + Du`); any other (a
        Petrov-Galerkin reduction such as SOBT's) and an ``LTIModel`` become a
        FirstOrderSystem (:math:`E^{-1}` applied where :math:`E \ne I`). The states have no
        shape: ``field()`` raises ValueError.

    Raises
    ------
    TypeError
        If ``rom`` is not one of these pyMOR models.
    ValueError
        If its numbers of inputs or outputs differ from ``like``'s.
    """
    iosys = pymor_iosys()
    fo = like.first_order()
    names, p = fo.output_names, fo.p
    if not isinstance(rom, (iosys.LTIModel, iosys.SecondOrderModel)):
        raise TypeError(f"rom must be a pymor LTIModel or SecondOrderModel, got {type(rom).__name__}")
    if rom.dim_input != len(INPUTS) or rom.dim_output != len(names):
        raise ValueError(f"rom has {rom.dim_input} inputs and {rom.dim_output} outputs; {fo.name!r} has "
                         f"{len(INPUTS)} inputs {INPUTS} and {len(names)} outputs {names}")
    name = name or f"pymor:{rom.name}"
    desc = f"pyMOR {type(rom).__name__} {rom.name!r} with the signals of {fo.name}"
    if isinstance(rom, iosys.SecondOrderModel):
        M, E, K, B, Cp, Cv, D = (_dense(a) for a in rom.to_matrices())
        Cv = np.zeros_like(Cp) if Cv is None else Cv
        D = np.zeros((len(names), len(INPUTS))) if D is None else D
        if _is_mechanical(M, E, K):
            outputs = {nm: Output(Cp[i], Cv[i], None, D[i] if np.any(D[i]) else None) for i, nm in enumerate(names)}
            return SecondOrderSystem(M, E, K, B, outputs, p, name=name, description=desc,
                                     tip_shear=getattr(like, "tip_shear", "flux"))
        n = M.shape[0]
        lu = sla.lu_factor(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-sla.lu_solve(lu, K), -sla.lu_solve(lu, E)]])
        B, C = np.vstack([np.zeros((n, B.shape[1])), sla.lu_solve(lu, B)]), np.hstack([Cp, Cv])
    else:
        A, B, C, D, E = (_dense(a) for a in rom.to_matrices())
        D = np.zeros((len(names), len(INPUTS))) if D is None else D
        if E is not None and not np.array_equal(E, np.eye(E.shape[0])):
            lu = sla.lu_factor(E)
            A, B = sla.lu_solve(lu, A), sla.lu_solve(lu, B)
    return FirstOrderSystem(A, B, C, D, names, p, name=name, description=desc)


def _elastic_second_order(split):
    """The split's elastic part as eta'' + E eta' + K eta = b u (z = (omega eta, eta'))."""
    ne, w = len(split.omega), split.omega
    E, K = -split.A[ne:, ne:], -split.A[ne:, :ne] * w[None, :]
    Cp, Cv = split.C[:, :ne] * w[None, :], split.C[:, ne:]
    return second_order_model(np.eye(ne), E, K, split.B[ne:], Cp, Cv, None, name="elastic")


def pymor_reduce(model: SecondOrderSystem, n_states: int, method: str = "bt", zeta: float = 0.005,
                 **reduce_options) -> FirstOrderSystem:
    """A pyMOR reduction of ``model``'s elastic part, the rigid mode kept exactly.

    Parameters
    ----------
    model : SecondOrderSystem
        Full model with one rigid mode.
    n_states : int
        Elastic states kept (even for ``"sobt"``: ``n_states / 2`` degrees of freedom); the
        result has ``n_states + 2`` states, as ``balanced(model, n_states)``.
    method : {"bt", "lqgbt", "irka", "sobt"}
        pyMOR's ``BTReductor``, ``LQGBTReductor``, ``IRKAReductor`` or ``SOBTReductor``.
    zeta : float
        Modal damping added to the elastic modes (as :func:`flexmodal.balanced`).
    reduce_options
        Passed to the reductor's ``reduce`` (e.g. ``conv_crit``, ``maxit`` for IRKA).

    Returns
    -------
    FirstOrderSystem
        States ``rigid, rigid_t, e1..``; all of the model's measurements and inputs.
    """
    method = check_choice("method", method, PYMOR_METHODS)
    r = check_count("n_states", n_states, 1)
    split = modal_split(model, zeta)
    if r > split.A.shape[0]:
        raise ValueError(f"n_states = {r} exceeds the {split.A.shape[0]} elastic states of {model.name!r}")
    bt, lqgbt, irka, sobt = pymor_reductors()
    if method == "sobt":
        if r % 2:
            raise ValueError(f"method='sobt' keeps whole degrees of freedom: n_states must be even, got {r}")
        rom = sobt(_elastic_second_order(split)).reduce(r // 2, **reduce_options).to_lti()
    else:
        zero = np.zeros((split.C.shape[0], split.B.shape[1]))
        elastic = lti_model(split.A, split.B, split.C, zero, name="elastic")
        reductor = {"bt": bt, "lqgbt": lqgbt, "irka": irka}[method](elastic)
        rom = reductor.reduce(r, **reduce_options)
    el = from_pymor(rom, FirstOrderSystem(split.A, split.B, split.C, split.D, split.output_names, model.p))
    return FirstOrderSystem(
        A=sla.block_diag(split.A_rigid, el.A), B=np.vstack([split.B_rigid, el.B]), C=np.hstack([split.C_rigid, el.C]),
        D=split.D + el.D, output_names=split.output_names, p=model.p,
        name=f"pymor-{method}:{r}({model.name})",
        description=(f"pyMOR {method} of the elastic part of {model.name} (modal damping zeta = {zeta:g} added), "
                     f"rigid mode kept exactly"),
        state_names=("rigid", "rigid_t") + tuple(f"e{i + 1}" for i in range(r)))
