r"""Modal coordinates of a split closed loop and the exponential functions on them
(docs/simulation.md §3).

The plant block of :math:`A` (the closed loop's linear part, :mod:`flexmodal.engine.split`) is
diagonalized after a diagonal balancing, :math:`A_p = S V \Lambda V^{-1} S^{-1}`; the controller
states, on which :math:`A` is zero, keep their own coordinates (:math:`\lambda = 0`). In these
coordinates :math:`e^{hA}` and the :math:`\varphi_k(hA)` are elementwise, so a step costs
:math:`O(n)` for any step size, and the nonlinear forcing :math:`B_N\nu` enters through the few
columns of :math:`V^{-1}S^{-1}B_N`.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

__all__ = ["MAX_CONDITION", "KeptModes", "ModalForm", "conjugate_weights", "phi_functions"]

#: Largest accepted condition number of the (balanced, column-normalized) eigenvector matrix;
#: above it (a defective or nearly defective plant block, e.g. an open-loop rigid mode) the modal
#: form is refused.
MAX_CONDITION = 1e10

_N_SERIES = 18  # Taylor terms of phi_k for |x| < 1: 1/18! = 1.6e-16
_COEF = np.array([[1.0 / math.factorial(j + k) for k in range(5)] for j in range(_N_SERIES)])


def phi_functions(x, kmax=3):
    r""":math:`[\varphi_0(x), \dots, \varphi_{k_{max}}(x)]` elementwise (``kmax`` <= 4, x of any
    shape), :math:`\varphi_0 = e^x`, :math:`\varphi_{k+1}(x) = (\varphi_k(x) - 1/k!)/x`,
    :math:`\varphi_k(0) = 1/k!`.

    The recurrence is used for :math:`|x| \ge 1`, the Taylor series
    :math:`\varphi_k(x) = \sum_j x^j/(j+k)!` below (no cancellation anywhere).
    """
    x = np.asarray(x, dtype=complex)
    small = np.abs(x) < 1.0
    xl = np.where(small, 1.0, x)  # the recurrence's divisor (its small entries are overwritten below)
    out = [np.exp(x)]
    for k in range(kmax):
        out.append((out[-1] - 1.0 / math.factorial(k)) / xl)
    if small.any():
        xs = x[small]
        powers = np.empty((len(xs), _N_SERIES), dtype=complex)
        powers[:, 0] = 1.0
        powers[:, 1:] = xs[:, None]
        series = np.cumprod(powers, axis=1) @ _COEF[:, : kmax + 1]
        for k in range(kmax + 1):
            out[k][small] = series[:, k]
    return out


def conjugate_weights(lam, T):
    """Modes to carry and their weights: real modes once, one of each conjugate pair twice (its
    partner is its conjugate). Returns (mask of the modes kept, weights, index of each mode's
    kept partner).
    """
    n = len(lam)
    used, weight = np.ones(n, bool), np.ones(n)
    partner = np.arange(n)
    i = 0
    while i < n:
        if (
            lam[i].imag > 0
            and i + 1 < n
            and lam[i + 1] == np.conj(lam[i])
            and np.array_equal(T[:, i + 1], np.conj(T[:, i]))
        ):
            used[i + 1], weight[i] = False, 2.0
            partner[i + 1] = i
            i += 2
        else:
            i += 1
    return used, weight, partner


class KeptModes:
    """The modes an integrator carries: one of each conjugate pair of a :class:`ModalForm` (its
    partner is its conjugate, :func:`conjugate_weights`), and rows on them with the pairs'
    weight 2 included, so that a real output is Re(rows w).

    Attributes
    ----------
    index, weight, partner : arrays
        Kept modes (indices into the modal form), their weights, each mode's kept partner.
    lam, Bm : complex arrays
        Eigenvalues and forcing columns of the kept modes.
    T, Tinv : complex arrays
        z = Re(T w) and w = Tinv z on the kept modes (T with the weights).
    """

    def __init__(self, mf):
        used, weight, self.partner = conjugate_weights(mf.lam, mf.T)
        self.index = np.flatnonzero(used)
        self.weight = weight[self.index]
        self.lam, self.Bm = mf.lam[self.index], mf.Bm[self.index]
        self.T, self.Tinv = mf.T[:, self.index] * self.weight, mf.Tinv[self.index]

    def rows(self, C):
        """Rows C of the closed loop's coordinates on the kept modes."""
        return C @ self.T

    def restrict(self, Cm):
        """Rows on all modal coordinates (:meth:`ModalForm.rows`) on the kept modes."""
        return Cm[:, self.index] * self.weight


class ModalForm:
    r"""The split closed loop in modal coordinates :math:`z = T w`.

    Parameters
    ----------
    split : flexmodal.engine.split.AffineSplit

    Attributes
    ----------
    lam : complex array (n_z,)
        Eigenvalues (zeros for the controller states).
    T, Tinv : arrays
        :math:`z = T w`, :math:`w = T^{-1} z` (block diagonal: plant, controller states).
    Bm : complex array (n_z, r)
        :math:`T^{-1} B_N`.
    condition : float
        Condition number of the plant block's eigenvector matrix (balanced, unit columns).

    Raises
    ------
    ValueError
        If the plant block is defective or its eigenvectors are ill-conditioned (condition above
        :data:`MAX_CONDITION`).
    """

    def __init__(self, split):
        A = split.A
        n = A.shape[0]
        # states on which A is zero (row and column: the controller states of the plain split)
        # keep their coordinates; the rest is diagonalized
        idle = ~(np.abs(A).max(axis=0) > 0) & ~(np.abs(A).max(axis=1) > 0)
        act = np.flatnonzero(~idle)
        Ap = A[np.ix_(act, act)]
        Ab, (scale, _) = sla.matrix_balance(Ap, permute=False, separate=True)
        lam_p, Vb = np.linalg.eig(Ab)
        # by |lambda|, conjugate pairs kept adjacent (positive imaginary part first): the modes
        # with |h lambda| < 1 are then a prefix
        key = np.lexsort((-lam_p.imag, np.abs(lam_p)))
        lam_p, Vb = lam_p[key], Vb[:, key]
        Vb = Vb / np.linalg.norm(Vb, axis=0)
        try:
            Vb_inv = np.linalg.inv(Vb)  # getri: two thirds of a solve with the identity
        except np.linalg.LinAlgError:  # exactly singular: defective
            Vb_inv = np.full((len(lam_p),) * 2, np.inf)
        # the 2-norm condition is at most ||V||_F ||V^-1||_F (= sqrt(n) ||V^-1||_F, unit columns);
        # the SVD is needed only when that bound does not already pass
        with np.errstate(over="ignore"):  # an overflowing norm is a failed bound (inf)
            bound = math.sqrt(len(lam_p)) * float(np.linalg.norm(Vb_inv))
        self._Vb, self._cond = Vb, None
        cond = bound if np.isfinite(bound) and bound <= MAX_CONDITION else self.condition
        if not np.isfinite(cond) or cond > MAX_CONDITION:
            raise ValueError(
                f"the closed loop's linear part is (nearly) defective: eigenvector condition "
                f"{cond:.3g} > {MAX_CONDITION:g}; use method='exact' or 'trbdf2'"
            )
        Vp = scale[:, None] * Vb
        Vp_inv = Vb_inv / scale[None, :]
        self.n = n
        idle_idx = np.flatnonzero(idle)
        ni, na = len(idle_idx), len(act)
        # modal order: the idle states (lambda = 0) first, then the plant modes by |lambda|
        self.lam = np.concatenate([np.zeros(ni), lam_p])
        self.T = np.zeros((n, n), dtype=complex)
        self.Tinv = np.zeros((n, n), dtype=complex)
        self.T[idle_idx, np.arange(ni)] = 1.0
        self.Tinv[np.arange(ni), idle_idx] = 1.0
        self.T[np.ix_(act, ni + np.arange(na))] = Vp
        self.Tinv[np.ix_(ni + np.arange(na), act)] = Vp_inv
        self.Bm = self.Tinv @ split.BN
        self._check = (Ap, Vp, lam_p)

    @property
    def residual(self) -> float:
        """max|A_p V - V Lambda| relative to max|A_p| max|V| (computed on first use)."""
        Ap, Vp, lam_p = self._check
        return float(np.abs(Ap @ Vp - Vp * lam_p).max() / max(np.abs(Ap).max(), 1e-300) / max(np.abs(Vp).max(), 1e-300))

    @property
    def condition(self) -> float:
        """2-norm condition number of the plant block's eigenvector matrix (balanced, unit columns)."""
        if self._cond is None:
            self._cond = float(np.linalg.cond(self._Vb))
        return self._cond

    def to_modal(self, z):
        return self.Tinv @ z

    def rows(self, C):
        """Rows C of the original coordinates as rows on the modal state (C T)."""
        return C @ self.T
