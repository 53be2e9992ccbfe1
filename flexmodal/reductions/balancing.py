r"""Balanced truncation of a full model, with the hub's rigid mode kept exactly (docs/reductions.md §3).

A hub-beam model has a double integrator (the rigid rotation) and, undamped, purely imaginary
elastic poles; balanced truncation needs neither. The model is therefore split in its modal
coordinates :math:`q = V\eta` (all mass-normalized eigenvectors, :mod:`flexmodal.reductions.modal`):

.. math::

    \ddot\eta_0 = b_0^Tu \quad\text{(rigid, kept exactly)}, \qquad
    \ddot\eta_k + 2\zeta\omega_k\dot\eta_k + \omega_k^2\eta_k = b_k^Tu \quad (k \ge 1), \tag{R8}

with :math:`b_k^T = V_k^TB` and the modal damping :math:`\zeta` added to the elastic modes
(``method="damped"``). A source with physical damping (docs/model.md (D7)) keeps it: the modal
equations carry :math:`V^TDV` and ``zeta`` adds :math:`2\zeta\omega_k` to its elastic diagonal
(the two are additive; with a stiffness-proportional Kelvin-Voigt source the ratios add,
:math:`c\omega_k/2 + \zeta`, and ``zeta = 0`` is allowed when the source's damping makes every
elastic mode decay). If the source's damping acts on the rigid mode (viscous or hub damping), the
rigid angle enters only its own rate; with :math:`w` the other states,
:math:`\dot\eta_0 = c_ww`, :math:`\dot w = A_ww + B_wu`, and the shifted angle

.. math::

    \tilde\eta_0 = \eta_0 - c_wA_w^{-1}w,\qquad \dot{\tilde\eta}_0 = -c_wA_w^{-1}B_w\,u
    \tag{R8b}

is a single integrator kept exactly, while :math:`w` (the rigid rate, slowed to about
:math:`-B/J`, with the elastic modes) is the stable part that is balanced. The elastic part, in the energy
coordinates :math:`z_k = (\omega_k\eta_k, \dot\eta_k)` (which keep the Lyapunov equations well
scaled), is :math:`\dot z = A_ez + B_eu`, :math:`y = C_ez + (\ldots)` with *every* named
measurement as an output and all four inputs. Its Gramians

.. math::

    A_eP + PA_e^T + B_eB_e^T = 0, \qquad A_e^TQ + QA_e + C_e^TC_e = 0, \tag{R9}

are factored :math:`P = L_pL_p^T`, :math:`Q = L_qL_q^T`, and the square-root algorithm takes the
SVD :math:`L_q^TL_p = U\Sigma W^T` (Hankel singular values :math:`\sigma_i = \Sigma_{ii}`) and
projects with :math:`T_l = \Sigma_r^{-1/2}U_r^TL_q^T`, :math:`T_r = L_pW_r\Sigma_r^{-1/2}`:
:math:`A_r = T_lA_eT_r`, :math:`B_r = T_lB_e`, :math:`C_r = C_eT_r`. The classical bound

.. math::

    \|G_e - G_{e,r}\|_{\mathcal H_\infty} \le 2\sum_{i > r}\sigma_i \tag{R10}

holds for the elastic part; the rigid part and the feedthrough :math:`D` (the FE "flux" tip shear
has :math:`D \ne 0`) are carried over unchanged, so the full error obeys the same bound.

``method="lqg"`` replaces (R9) by the control and filter Riccati equations
:math:`A^TX + XA - XBB^TX + C^TC = 0`, :math:`AY + YA^T - YC^TCY + BB^T = 0`, balanced the same way
(LQG characteristic values :math:`\mu_i`); it needs no stability, so ``zeta = 0`` is allowed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexmodal.lti import frequency_response
from flexmodal.params import check_count, check_finite
from flexmodal.reductions.modal import galerkin
from flexmodal.system import FirstOrderSystem, SecondOrderSystem

__all__ = ["BACKENDS", "METHODS", "BalancedTruncation", "ModalSplit", "balanced", "modal_split"]

METHODS = ("damped", "lqg")
BACKENDS = ("scipy", "slycot")


@dataclass(frozen=True)
class ModalSplit:
    r"""A model's modal realization, split into the rigid pair and the elastic part (eq. (R8)).

    Attributes
    ----------
    A_rigid, B_rigid, C_rigid : numpy.ndarray
        The rigid double integrator in :math:`(\eta_0, \dot\eta_0)`, or, when the source's damping
        acts on the rigid mode, the single integrator :math:`\tilde\eta_0` of eq. (R8b).
    A, B, C : numpy.ndarray
        The elastic part in :math:`z = (\omega\eta, \dot\eta)` (with the rigid rate
        :math:`\dot\eta_0` in the single-integrator case).
    D : numpy.ndarray
        Feedthrough of the whole model (unchanged by the transformation).
    omega : numpy.ndarray
        Elastic natural frequencies [rad/s].
    output_names : tuple of str
    """

    A_rigid: np.ndarray
    B_rigid: np.ndarray
    C_rigid: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    omega: np.ndarray
    output_names: tuple


def check_zeta(zeta) -> float:
    """Validate a modal damping ratio (>= 0, < 1)."""
    z = check_finite("zeta", zeta)
    if not 0.0 <= z < 1.0:
        raise ValueError(f"zeta must be a damping ratio in [0, 1), got {zeta!r}")
    return z


def modal_split(model: SecondOrderSystem, zeta: float = 0.0) -> ModalSplit:
    """Modal decomposition of ``model`` with damping ``zeta`` added to its elastic modes.

    The model's own damping :math:`V^TDV` is kept and ``zeta`` added to it (eq. (R8)). If that
    damping acts on the rigid mode (viscous or hub damping), the rigid part is the single
    integrator of eq. (R8b) instead of the double one.

    Raises
    ------
    TypeError
        If ``model`` is not a SecondOrderSystem.
    ValueError
        If the model's damping acts on the rigid mode but leaves no simple integrator (the
        remaining part is singular).
    """
    if not isinstance(model, SecondOrderSystem):
        raise TypeError(
            f"balanced truncation needs a SecondOrderSystem (fd_model, fem_model, assumed_modes, "
            f"galerkin), got {type(model).__name__}"
        )
    zeta = check_zeta(zeta)
    modal = galerkin(model, model.n_dof - 1)
    omega = np.sqrt(np.diag(modal.K))
    Dm = np.asarray(modal.D, dtype=float) + np.diag(2.0 * zeta * omega)
    fo = dataclasses.replace(modal, D=Dm, _cache={}).first_order()
    n = modal.n_dof
    if np.abs(Dm[0]).max() <= 1e-12 * max(1.0, np.abs(Dm).max()):
        rigid = np.array([0, n])
        elastic = np.r_[1:n, n + 1 : 2 * n]
        s = np.r_[1.0 / omega[1:], np.ones(n - 1)]  # x_elastic = diag(s) z
        A = fo.A[np.ix_(elastic, elastic)] * s[None, :] / s[:, None]
        return ModalSplit(
            fo.A[np.ix_(rigid, rigid)],
            fo.B[rigid],
            fo.C[:, rigid],
            A,
            fo.B[elastic] / s[:, None],
            fo.C[:, elastic] * s[None, :],
            fo.D,
            omega[1:],
            fo.output_names,
        )
    # (R8b): eta_0 enters only its own rate, so with w = x[1:], eta_0' = c_w w and w' = A_w w + B_w u;
    # the shifted angle eta_0 - c_w A_w^-1 w integrates r u, r = -c_w A_w^-1 B_w, and A_w is the rest
    Aw, cw, Bw = fo.A[1:, 1:], fo.A[0, 1:], fo.B[1:]
    try:
        g = sla.solve(Aw.T, cw)  # c_w A_w^-1 as a row
    except (np.linalg.LinAlgError, sla.LinAlgWarning):
        raise ValueError(
            f"the damping of {model.name!r} acts on the rigid mode without leaving it a simple integrator"
        ) from None
    s = np.r_[1.0 / omega[1:], np.ones(n)]  # w = diag(s) z: (eta_1.., eta_0', eta_1'..)
    C0 = fo.C[:, :1]
    return ModalSplit(
        np.zeros((1, 1)),
        -(g @ Bw)[None, :],
        C0,
        Aw * s[None, :] / s[:, None],
        Bw / s[:, None],
        (fo.C[:, 1:] + C0 * g[None, :]) * s[None, :],
        fo.D,
        omega[1:],
        fo.output_names,
    )


def _psd_factor(X: np.ndarray) -> np.ndarray:
    """L with X = L L^T for a symmetric positive semidefinite X (eigenvalues below 0 clipped)."""
    w, U = np.linalg.eigh(0.5 * (X + X.T))
    return U * np.sqrt(np.clip(w, 0.0, None))


def _gramians(split: ModalSplit, method: str, Cw: np.ndarray):
    A, B = split.A, split.B
    if method == "damped":
        P = sla.solve_continuous_lyapunov(A, -B @ B.T)
        Q = sla.solve_continuous_lyapunov(A.T, -Cw.T @ Cw)
    else:
        Q = sla.solve_continuous_are(A, B, Cw.T @ Cw, np.eye(B.shape[1]))
        P = sla.solve_continuous_are(A.T, Cw.T, B @ B.T, np.eye(Cw.shape[0]))
    return P, Q


def _slycot_ab09ad():
    try:
        from slycot import ab09ad
    except ImportError:
        raise ImportError("backend='slycot' needs slycot: pip install flexmodal[slycot]") from None
    return ab09ad


class BalancedTruncation:
    r"""Reductor: balances the elastic part of a model once; :meth:`reduce` truncates it.

    Parameters
    ----------
    model : SecondOrderSystem
        Full model with one rigid mode (``fd_model``, ``fem_model``, ...).
    zeta : float
        Modal damping ratio added to every elastic mode, in [0, 1), on top of the model's own
        damping. ``method="damped"`` needs ``zeta > 0``, unless the model's physical damping
        makes every elastic mode decay.
    method : {"damped", "lqg"}
        Lyapunov (R9) or LQG (Riccati) balancing of the elastic part.
    backend : {"scipy", "slycot"}
        ``"scipy"``: square-root algorithm on scipy's Bartels-Stewart / Riccati solvers.
        ``"slycot"``: SLICOT AB09AD (balanced square-root, Hammarling factors; ``method="damped"``
        only; ``pip install flexmodal[slycot]``).
    output_scale : mapping str -> float, optional
        Divide a measurement by this scale *for the balancing only* (to weight, e.g., ``theta``
        and ``lL`` against the large curvature outputs); the reduced model's outputs stay physical.

    Attributes
    ----------
    split : ModalSplit
    hsv : numpy.ndarray
        Hankel singular values (``damped``) or LQG characteristic values (``lqg``), decreasing.
    """

    def __init__(
        self,
        model: SecondOrderSystem,
        zeta: float = 0.005,
        method: str = "damped",
        backend: str = "scipy",
        output_scale=None,
    ):
        if method not in METHODS:
            raise ValueError(f"unknown balancing method {method!r}; choose one of {METHODS}")
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; choose one of {BACKENDS}")
        if backend == "slycot" and method != "damped":
            raise ValueError("backend='slycot' implements method='damped' only")
        zeta = check_zeta(zeta)
        undamped = not isinstance(model, SecondOrderSystem) or not model.p.damped
        if method == "damped" and zeta == 0.0 and undamped:
            raise ValueError(
                "method='damped' needs zeta > 0: undamped modes have infinite Hankel singular "
                "values (use method='lqg' for zeta = 0)"
            )
        self.source, self.zeta, self.method, self.backend = model, zeta, method, backend
        self.split = modal_split(model, zeta)
        if method == "damped" and zeta == 0.0:
            lam = np.linalg.eigvals(self.split.A)
            if lam.real.max() >= -1e-12 * np.abs(lam).max():
                raise ValueError(
                    f"method='damped' with zeta = 0 needs every elastic mode of {model.name!r} damped by its "
                    f"own damping; the slowest decays at {-lam.real.max():.3g} 1/s (give zeta > 0 or use method='lqg')"
                )
        self._weights = self._output_weights(output_scale)
        Cw = self._weights[:, None] * self.split.C
        if backend == "slycot":
            self._Lp = self._Lq = None
            self.hsv = self._slycot(Cw, 1)[-1]
        else:
            P, Q = _gramians(self.split, method, Cw)
            self._Lp, self._Lq = _psd_factor(P), _psd_factor(Q)
            self._U, self.hsv, Wt = np.linalg.svd(self._Lq.T @ self._Lp)
            self._W = Wt.T

    def _output_weights(self, output_scale) -> np.ndarray:
        names = self.split.output_names
        w = np.ones(len(names))
        for nm, s in (output_scale or {}).items():
            if nm not in names:
                raise ValueError(f"output_scale names unknown measurement {nm!r}; measurements are {names}")
            w[names.index(nm)] = 1.0 / check_finite(f"output_scale[{nm!r}]", s)
        return w

    def _slycot(self, Cw, r):
        A, B = self.split.A, self.split.B
        return _slycot_ab09ad()("C", "B", "N", A.shape[0], B.shape[1], Cw.shape[0], A, B, Cw, nr=r, tol=0.0)

    @property
    def n_elastic(self) -> int:
        """Order of the full elastic part (2 x number of elastic modes)."""
        return self.split.A.shape[0]

    def error_bound(self, n_states: int) -> float:
        r"""Twice the sum of the neglected values: the :math:`\mathcal H_\infty` bound (R10) for ``damped``.

        For ``lqg`` the corresponding bound :math:`2\sum\mu_i/\sqrt{1+\mu_i^2}` applies to the
        normalized coprime factors, not to the transfer function; it is returned in that case.
        """
        tail = self.hsv[check_count("n_states", n_states, 0) :]
        if self.method == "lqg":
            tail = tail / np.sqrt(1.0 + tail**2)
        return 2.0 * float(np.sum(tail))

    def sampled_error(self, n_states: int, omega=None) -> float:
        r""":math:`\max_\omega \sigma_{max}(G_e(j\omega) - G_{e,r}(j\omega))` on a frequency grid.

        The default grid is 4000 log-spaced points over 0.1 ... 10 max(omega_k) plus every
        natural frequency of the full and the reduced elastic part (where the peaks are).
        """
        Ar, Br, Cr = self.elastic_reduced(n_states)
        sp_ = self.split
        if omega is None:
            peaks = np.abs(np.r_[np.linalg.eigvals(sp_.A).imag, np.linalg.eigvals(Ar).imag])
            omega = np.r_[np.logspace(-1, np.log10(10 * sp_.omega.max()), 4000), peaks[peaks > 0]]
        omega = np.unique(np.asarray(omega, dtype=float))
        zero = np.zeros((sp_.C.shape[0], sp_.B.shape[1]))
        d = frequency_response((sp_.A, sp_.B, sp_.C, zero), omega) - frequency_response((Ar, Br, Cr, zero), omega)
        return float(np.linalg.svd(np.moveaxis(d, 2, 0), compute_uv=False).max())

    def elastic_reduced(self, n_states: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_r, B_r, C_r) of the truncated elastic part, physical (unweighted) outputs."""
        r = check_count("n_states", n_states, 1)
        if r > self.n_elastic:
            raise ValueError(f"n_states = {r} exceeds the {self.n_elastic} elastic states of {self.source.name!r}")
        sp_ = self.split
        if self.backend == "slycot":
            nr, Ar, Br, Cr, _ = self._slycot(self._weights[:, None] * sp_.C, r)
            if nr != r:
                raise ValueError(
                    f"slycot kept {nr} states instead of {r} (the elastic part is numerically of lower order)"
                )
            return Ar, Br, Cr / self._weights[:, None]
        sr = self.hsv[:r]
        assert self._Lp is not None and self._Lq is not None  # set with the Gramians (scipy backend)
        if sr[-1] <= 0:
            raise ValueError(f"n_states = {r} exceeds the numerical rank of the Gramians")
        Tl = (self._U[:, :r] / np.sqrt(sr)).T @ self._Lq.T
        Tr = self._Lp @ (self._W[:, :r] / np.sqrt(sr))
        return Tl @ sp_.A @ Tr, Tl @ sp_.B, sp_.C @ Tr

    def reduce(self, n_states: int) -> FirstOrderSystem:
        """The rigid pair (one integrator under rigid damping, eq. (R8b)) plus ``n_states`` balanced
        states, as a FirstOrderSystem.
        """
        Ar, Br, Cr = self.elastic_reduced(n_states)
        sp_ = self.split
        own = self.source.p.damped
        damping = (
            f"modal damping zeta = {self.zeta:g} added to the elastic modes of the "
            + ("source, on top of its physical damping" if own else "undamped source")
            if self.zeta > 0
            else ("the source's physical damping, no damping added" if own else "no damping added")
        )
        rigid = ("rigid", "rigid_t")[: sp_.A_rigid.shape[0]]
        return FirstOrderSystem(
            A=sla.block_diag(sp_.A_rigid, Ar),
            B=np.vstack([sp_.B_rigid, Br]),
            C=np.hstack([sp_.C_rigid, Cr]),
            D=sp_.D.copy(),
            output_names=sp_.output_names,
            p=self.source.p,
            name=f"balanced:{n_states}({self.source.name})",
            description=(
                f"{self.method} balanced truncation ({self.backend}) of {self.source.name}: rigid mode "
                f"kept exactly + {n_states} balanced elastic states; {damping}"
            ),
            field_rows=None,
            energy_matrix=None,
            state_names=rigid + tuple(f"b{i + 1}" for i in range(n_states)),
        )


def balanced(
    model: SecondOrderSystem,
    n_states: int,
    zeta: float = 0.005,
    method: str = "damped",
    backend: str = "scipy",
    output_scale=None,
) -> FirstOrderSystem:
    r"""Balanced truncation of ``model``'s elastic part; the rigid mode is kept exactly.

    Parameters
    ----------
    model : SecondOrderSystem
        Full model (``fem_model(p, 40)``, ``fd_model(p, 100)``, ...).
    n_states : int
        Number of **elastic** states kept, >= 1 (a lightly damped mode takes two). The returned
        system has ``n_states + 2`` states: the rigid pair :math:`(\eta_0, \dot\eta_0)` first
        (``n_states + 1`` if the source's damping acts on the rigid mode: its single integrator,
        eq. (R8b)).
    zeta : float
        Modal damping ratio added to the elastic modes (default 0.005; stated in the model's
        description), on top of the source's own physical damping.
    method, backend, output_scale
        See :class:`BalancedTruncation`.

    Returns
    -------
    FirstOrderSystem
        All of the source's measurements and the four inputs, the source's feedthrough D;
        ``field_rows=None`` (its states have no shape: ``field()`` raises ValueError).

    Raises
    ------
    ValueError
        For ``n_states < 1`` or above the elastic order, ``zeta`` outside [0, 1), ``zeta = 0`` with
        ``method="damped"``, an unknown method or backend.
    ImportError
        For ``backend="slycot"`` without slycot installed.
    """
    check_count("n_states", n_states, 1)
    return BalancedTruncation(model, zeta, method, backend, output_scale).reduce(n_states)
