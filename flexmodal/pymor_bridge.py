r"""pyMOR reductions as flexmodal models (docs/reductions.md §8).

:func:`from_pymor` turns a pyMOR ``LTIModel`` or ``SecondOrderModel`` (a model's own
``to_pymor()``, or any reduction of it) back into a flexmodal system with the named inputs and
measurements of ``like``, so every analysis, controller and simulation runs on it. It refuses a
``rom`` that is not ``like`` or a reduction of it, as far as ``rom`` shows it: its numbers of
inputs, outputs and states, the model its name says it was made from, and, where it has
``like``'s number of states, ``like``'s matrices (and with them its parameters).

:func:`pymor_reduce` applies pyMOR's reductors with the hub's rigid mode kept exactly, as
:func:`flexmodal.balanced` does (docs/reductions.md §3): the model is split in its modal
coordinates into the rigid double integrator and the elastic part with modal damping
:math:`\zeta` (eq. (R8)); pyMOR reduces the elastic part only,

.. math::

    \dot z = A_e z + B_e u, \quad y = C_e z \qquad\text{(BT, LQG-BT, IRKA: } r \text{ states)}, \\
    \ddot\eta + 2\zeta\Omega\dot\eta + \Omega^2\eta = b\,u, \quad y = C_p\eta + C_v\dot\eta
    \qquad\text{(SOBT: } r/2 \text{ degrees of freedom)},

and the rigid pair and the feedthrough are carried over unchanged. (Unsplit, the double
integrator has no Gramians, and the undamped elastic modes none either.) IRKA starts from the
mirror images :math:`-\lambda_i` of the :math:`r` lowest poles of the elastic part, with their
residue directions as tangential directions, so its result depends on the model only (not on
random numbers, nor on the rounding of a multi-threaded BLAS through a long, wandering
iteration). Every reduction is checked: an elastic part with a pole in the closed right
half-plane is refused with ValueError, an IRKA that stops at ``maxit`` unconverged is warned
about.
"""

from __future__ import annotations

import inspect
import warnings

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from flexmodal.params import check_choice, check_count, check_positive
from flexmodal.pymor_models import lti_model, pymor_iosys, pymor_reductors, second_order_model
from flexmodal.reductions.balancing import ModalSplit, modal_split
from flexmodal.system import INPUTS, FirstOrderSystem, Output, SecondOrderSystem

__all__ = ["PYMOR_METHODS", "from_pymor", "pymor_reduce"]

#: Reductors of :func:`pymor_reduce`.
PYMOR_METHODS = ("bt", "lqgbt", "irka", "sobt")

#: Suffixes pyMOR appends to a model's name (``to_lti()``, a reductor's ``reduce()``).
PYMOR_NAME_SUFFIXES = ("_reduced", "_first_order")

#: Smallest damping ratio -Re(lambda)/|lambda| of the elastic part that pymor_reduce accepts:
#: below it the poles are on the imaginary axis to rounding, and Gramians and IRKA's shifts break.
MIN_DAMPING_RATIO = 1e-9

# matrices of rom and like agree if |X_rom - X_like| <= RTOL |X_like| + ATOL max|X_like|: the
# difference between two factorizations of the same matrices (LU of pyMOR's E, Cholesky of M)
_RTOL, _ATOL = 1e-8, 1e-10


def _dense(a):
    """A dense float array of a matrix (numpy or scipy.sparse), None for None."""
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


def _source_name(name: str) -> str:
    """The name of the model a pyMOR model was made from: its name without pyMOR's suffixes."""
    while name.endswith(PYMOR_NAME_SUFFIXES):
        name = next(name[: -len(s)] for s in PYMOR_NAME_SUFFIXES if name.endswith(s))
    return name


def _check_like(rom, like, iosys) -> None:
    """Sizes and name of ``rom`` against ``like`` (before anything is converted)."""
    fo = like.first_order()
    names = fo.output_names
    if rom.dim_input != len(INPUTS) or rom.dim_output != len(names):
        raise ValueError(
            f"rom has {rom.dim_input} inputs and {rom.dim_output} outputs; like {fo.name!r} has "
            f"{len(INPUTS)} inputs {INPUTS} and {len(names)} outputs {names}"
        )
    n_rom = 2 * rom.order if isinstance(rom, iosys.SecondOrderModel) else rom.order
    if n_rom > fo.n_states:
        raise ValueError(
            f"rom has {n_rom} states, more than the {fo.n_states} of like {fo.name!r}: it is neither like "
            f"nor a reduction of it; pass the model rom was made from as like"
        )
    source = _source_name(rom.name)
    if source not in (type(rom).__name__, "LTIModel", "SecondOrderModel") and source != like.name:
        raise ValueError(
            f"rom {rom.name!r} was made from the model {source!r}, not from like {like.name!r}; pass the "
            f"model rom was made from as like (or rename rom with rom.with_(name=...) if it is a model of like)"
        )


def _difference(X, Y) -> float:
    """0 if X and Y agree to the tolerance of two factorizations, else their largest difference
    relative to the largest entry of Y (inf for other shapes).
    """
    X, Y = _dense(X), _dense(Y)
    if X.shape != Y.shape:
        return np.inf
    scale = max(np.abs(Y).max(initial=0.0), np.finfo(float).tiny)
    d = np.abs(X - Y)
    if np.all(d <= _RTOL * np.abs(Y) + _ATOL * scale):
        return 0.0
    return float(d.max() / scale)


def _check_same_model(out, like) -> None:
    """``out`` (converted from a rom with like's number of states) must have like's matrices."""
    fo, fl = out.first_order(), like.first_order()
    if isinstance(out, SecondOrderSystem) and isinstance(like, SecondOrderSystem):
        pairs = [
            ("the mass matrix M (rho, L, Im, m)", out.M, like.M),
            ("the damping matrix D", out.D, like.D),
            ("the stiffness matrix K (EI, L)", out.K, like.K),
            ("the input matrix B", out.B, like.B),
        ]
    else:
        pairs = [("the state matrix A", fo.A, fl.A), ("the input matrix B", fo.B, fl.B)]
    pairs += [(f"the measurement {nm!r} (row of C)", fo.C[i], fl.C[i]) for i, nm in enumerate(fl.output_names)]
    pairs += [("the feedthrough D", fo.D, fl.D)]
    for what, X, Y in pairs:
        d = _difference(X, Y)
        if d:
            raise ValueError(
                f"rom has the {fl.n_states} states of like {like.name!r} but not its matrices: {what} differs "
                f"(largest difference {d:.3g} of its largest entry): rom is not like ({like.p}) in another form, "
                f"it has other parameters, another discretization or other coordinates; pass the model rom was "
                f"made from as like"
            )


def _convert(rom, names, p, name: str, desc: str, tip_shear: str, iosys):
    """The flexmodal system of a pyMOR model, with output names ``names`` and parameters ``p``."""
    if isinstance(rom, iosys.SecondOrderModel):
        M, E, K, B, Cp, Cv, D = (_dense(a) for a in rom.to_matrices())
        Cv = np.zeros_like(Cp) if Cv is None else Cv
        D = np.zeros((len(names), len(INPUTS))) if D is None else D
        if _is_mechanical(M, E, K):
            outputs = {nm: Output(Cp[i], Cv[i], None, D[i] if np.any(D[i]) else None) for i, nm in enumerate(names)}
            return SecondOrderSystem(M, E, K, B, outputs, p, name=name, description=desc, tip_shear=tip_shear)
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


def from_pymor(rom, like, name: str | None = None):
    r"""A flexmodal system from a pyMOR model with ``like``'s signals.

    Parameters
    ----------
    rom : pymor.models.iosys.LTIModel or SecondOrderModel
        Four inputs (``tau, F, p1, p2``) and ``like``'s outputs, in ``like.output_names`` order
        (as ``like.to_pymor()`` and any pyMOR reduction of it have).
    like : SecondOrderSystem or FirstOrderSystem
        The model ``rom`` was made from: the signal names and parameters come from it.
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
        If ``rom`` is not one of these pyMOR models, or ``like`` not a flexmodal system.
    ValueError
        If ``rom`` is not ``like`` or a reduction of it, as far as it shows: its numbers of
        inputs or outputs differ from ``like``'s; it has more states than ``like``; its name
        (without pyMOR's suffixes ``_reduced``, ``_first_order``; pyMOR's default names
        ``LTIModel``, ``SecondOrderModel`` aside) is not ``like.name``; or it has ``like``'s
        number of states but not ``like``'s matrices (other parameters, another discretization,
        or other coordinates). The message names what differs.
    """
    iosys = pymor_iosys()
    if not isinstance(rom, (iosys.LTIModel, iosys.SecondOrderModel)):
        raise TypeError(f"rom must be a pymor LTIModel or SecondOrderModel, got {type(rom).__name__}")
    if not isinstance(like, (SecondOrderSystem, FirstOrderSystem)):
        raise TypeError(f"like must be a SecondOrderSystem or FirstOrderSystem, got {type(like).__name__}")
    _check_like(rom, like, iosys)
    fo = like.first_order()
    desc = f"pyMOR {type(rom).__name__} {rom.name!r} with the signals of {fo.name}"
    tip_shear = getattr(like, "tip_shear", "flux")
    out = _convert(rom, fo.output_names, fo.p, name or f"pymor:{rom.name}", desc, tip_shear, iosys)
    if out.first_order().n_states == fo.n_states:
        _check_same_model(out, like)
    return out


def _elastic_second_order(split):
    """The split's elastic part as eta'' + E eta' + K eta = b u (z = (omega eta, eta'))."""
    ne, w = len(split.omega), split.omega
    E, K = -split.A[ne:, ne:], -split.A[ne:, :ne] * w[None, :]
    Cp, Cv = split.C[:, :ne] * w[None, :], split.C[:, ne:]
    return second_order_model(np.eye(ne), E, K, split.B[ne:], Cp, Cv, None, name="elastic")


def _reduce_options(reductor, method: str, options: dict) -> dict:
    """``options`` checked against the keywords of the reductor's ``reduce`` (its first argument,
    the order or IRKA's initial data, is set by pymor_reduce).
    """
    params = list(inspect.signature(reductor.reduce).parameters.values())[1:]  # without self
    first, allowed = params[0].name, {p.name: p.default for p in params[1:]}
    for key in options:
        if key == first:
            raise TypeError(f"reduce_options: {key!r} is set by pymor_reduce (from n_states and the model)")
        if key not in allowed:
            raise TypeError(
                f"reduce_options: {key!r} is not an option of pyMOR's {reductor.__name__}.reduce "
                f"(method={method!r}); its options are {', '.join(allowed)}"
            )
    if method == "irka":
        options = dict(options)
        options["tol"] = check_positive("reduce_options tol", options.get("tol", allowed["tol"]))
        options["maxit"] = check_count("reduce_options maxit", options.get("maxit", allowed["maxit"]), 1)
    return options


def _elastic_poles(split: ModalSplit, model_name: str):
    """Poles and eigenvectors of the elastic part, lowest |lambda| first; refused if not damped."""
    lam, X = np.linalg.eig(split.A)
    order = np.lexsort((lam.imag, np.abs(lam)))
    lam, X = lam[order], X[:, order]
    ratio = -lam.real / np.abs(lam)
    i = int(np.argmin(ratio))
    if not ratio[i] > MIN_DAMPING_RATIO:
        raise ValueError(
            f"the elastic part of {model_name!r} is not asymptotically stable: its pole {lam[i]:.6g} has the "
            f"damping ratio {ratio[i]:.3g} <= {MIN_DAMPING_RATIO:g}; pymor_reduce needs damped modes: zeta > 0"
        )
    return lam, X


def _irka_start(split: ModalSplit, lam, X, r: int) -> dict:
    """IRKA's initial data: the mirror images of the r lowest elastic poles (conjugate pairs
    whole) and their residue directions b_i = (X^-1 B)_i, c_i = (C X)_i.
    """
    b, c = np.linalg.solve(X, split.B), (split.C @ X).T
    sigma: list[complex] = []
    bs: list[np.ndarray] = []
    cs: list[np.ndarray] = []
    for z, bi, ci in zip(lam, b, c, strict=True):
        if len(sigma) == r:
            break
        if z.imag < 0:
            continue  # the partner of a pole with z.imag > 0, added with it
        if z.imag == 0:
            sigma.append(complex(-z.real))
            bs.append(bi.real.astype(complex))
            cs.append(ci.real.astype(complex))
            continue
        if len(sigma) == r - 1:
            raise ValueError(
                f"method='irka' starts from the {r} lowest poles of the elastic part with conjugate pairs whole, "
                f"and the {r}th splits the pair {z:.6g} and its conjugate: choose n_states = {r - 1} or {r + 1}"
            )
        sigma += [-z, -np.conj(z)]
        bs += [bi, np.conj(bi)]
        cs += [ci, np.conj(ci)]
    return {"sigma": np.array(sigma), "b": np.array(bs), "c": np.array(cs)}


def pymor_reduce(
    model: SecondOrderSystem, n_states: int, method: str = "bt", zeta: float = 0.005, **reduce_options
) -> FirstOrderSystem:
    """A pyMOR reduction of ``model``'s elastic part, the rigid mode kept exactly.

    Parameters
    ----------
    model : SecondOrderSystem
        Full model with one rigid mode.
    n_states : int
        Elastic states kept (even for ``"sobt"``: ``n_states / 2`` degrees of freedom; for
        ``"irka"`` fewer than the elastic part's, and not splitting a pair of complex poles,
        i.e. even for a lightly damped model); the result has ``n_states + 2`` states, as
        ``balanced(model, n_states)``.
    method : {"bt", "lqgbt", "irka", "sobt"}
        pyMOR's ``BTReductor``, ``LQGBTReductor``, ``IRKAReductor`` or ``SOBTReductor``.
        IRKA starts from the mirror images of the ``n_states`` lowest elastic poles with their
        residue directions (docs/reductions.md §8), so its result depends on the model only.
    zeta : float
        Modal damping added to the elastic modes (as :func:`flexmodal.balanced`); the elastic
        part must end up damped (zeta > 0, or the model's own damping).
    reduce_options
        Passed to the reductor's ``reduce`` (e.g. ``conv_crit``, ``tol``, ``maxit`` for IRKA);
        an option it does not have is a TypeError.

    Returns
    -------
    FirstOrderSystem
        States ``rigid, rigid_t, e1..``; all of the model's measurements and inputs.

    Raises
    ------
    ValueError
        For a wrong argument; an undamped elastic part; and a reduction whose elastic part has
        a pole with real part >= 0 (the full elastic part is stable, so such a model
        misrepresents it; BT keeps stability).

    Warns
    -----
    RuntimeWarning
        If IRKA stops at ``maxit`` iterations with its convergence criterion above ``tol``.
    """
    method = check_choice("method", method, PYMOR_METHODS)
    r = check_count("n_states", n_states, 1)
    bt, lqgbt, irka, sobt = pymor_reductors()
    reductor_cls = {"bt": bt, "lqgbt": lqgbt, "irka": irka, "sobt": sobt}[method]
    options = _reduce_options(reductor_cls, method, reduce_options)
    split = modal_split(model, zeta)
    n_el = split.A.shape[0]
    if r > n_el or (method == "irka" and r == n_el):
        bound = f"fewer than the {n_el}" if method == "irka" else f"at most the {n_el}"
        raise ValueError(f"n_states = {r}: method={method!r} keeps {bound} elastic states of {model.name!r}")
    if method == "sobt" and r % 2:
        raise ValueError(f"method='sobt' keeps whole degrees of freedom: n_states must be even, got {r}")
    lam, X = _elastic_poles(split, model.name)
    if method == "sobt":
        rom = sobt(_elastic_second_order(split)).reduce(r // 2, **options).to_lti()
    else:
        zero = np.zeros((split.C.shape[0], split.B.shape[1]))
        reductor = reductor_cls(lti_model(split.A, split.B, split.C, zero, name="elastic"))
        first = _irka_start(split, lam, X, r) if method == "irka" else r
        rom = reductor.reduce(first, **options)
        if method == "irka" and not reductor.conv_crit[-1] < options["tol"]:
            warnings.warn(
                f"pyMOR's IRKA on {model.name!r} (n_states = {r}) stopped after {len(reductor.conv_crit)} "
                f"iterations with its convergence criterion at {reductor.conv_crit[-1]:.3g} > tol = "
                f"{options['tol']:g}: the model interpolates at the last shifts but is not H2-optimal",
                RuntimeWarning,
                stacklevel=2,
            )
    el = _convert(rom, split.output_names, model.p, "elastic", "", "flux", pymor_iosys())
    poles = np.linalg.eigvals(el.A)
    if not poles.real.max() < 0:
        bad = np.sort_complex(poles[poles.real >= 0])
        raise ValueError(
            f"pyMOR's {method} reduction of {model.name!r} to n_states = {r} is unstable: its elastic part has "
            f"the poles {', '.join(f'{z:.6g}' for z in bad[:4])}{' ...' if len(bad) > 4 else ''} with real part "
            f">= 0, where the full elastic part decays (slowest {lam.real.max():.3g} 1/s); choose another "
            f"n_states, or method='bt' (it keeps stability)"
        )
    return FirstOrderSystem(
        A=sla.block_diag(split.A_rigid, el.A),
        B=np.vstack([split.B_rigid, el.B]),
        C=np.hstack([split.C_rigid, el.C]),
        D=split.D + el.D,
        output_names=split.output_names,
        p=model.p,
        name=f"pymor-{method}:{r}({model.name})",
        description=(
            f"pyMOR {method} of the elastic part of {model.name} (modal damping zeta = {zeta:g} added), "
            f"rigid mode kept exactly"
        ),
        state_names=("rigid", "rigid_t") + tuple(f"e{i + 1}" for i in range(r)),
    )
