r"""Linear-time-invariant algebra on (A, B, C, D): frequency responses and transmission zeros.

Every flexmodal model reaches this module through its first-order form, so the analyses, the
reductions and the studies share one implementation (docs/reductions.md §4).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from flexmodal.params import check_array, check_finite, check_model, check_names
from flexmodal.system import INPUTS

__all__ = ["frequency_response", "transmission_zeros", "sort_complex", "abcd", "equilibrate"]


def sort_complex(z: np.ndarray) -> np.ndarray:
    z = np.asarray(z, dtype=complex)
    return z[np.lexsort((z.imag, z.real, np.abs(z)))]


def transmission_zeros(A, B, C, D) -> np.ndarray:
    r"""Finite generalized eigenvalues of the Rosenbrock pencil (eq. (R11)), square systems.

    The state coordinates are first equilibrated with a diagonal similarity (LAPACK ``gebal``, as
    in :func:`frequency_response`), which does not change the zeros but makes QZ far more
    accurate for the badly scaled FE/FD realizations (on ``fem:80``, ``tau -> lL``, the first zero
    pair comes out as -41.30/+42.27 without it and ±42.28 with it). An eigenvalue
    :math:`\alpha/\beta` counts as infinite when :math:`|\beta| \le 100\,\epsilon|\alpha|`.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (A, B, C, D))
    if B.shape[1] != C.shape[0]:
        raise ValueError(f"transmission zeros need as many inputs as outputs, got {B.shape[1]} and {C.shape[0]}")
    A, B, C = equilibrate(A, B, C)
    n, m = A.shape[0], B.shape[1]
    P = np.block([[A, B], [C, D]])
    E = sla.block_diag(np.eye(n), np.zeros((m, m)))
    alpha, beta = sla.eig(P, E, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 100 * np.finfo(float).eps * np.abs(alpha)
    return sort_complex(alpha[finite] / beta[finite])


def abcd(system, inputs=None, outputs=None):
    """(A, B, C, D) of a model's first-order form on the named channels, or of a tuple."""
    if isinstance(system, tuple):
        A, B, C, D = (np.atleast_2d(np.asarray(a, dtype=float)) for a in system)
        return A, B, C, D
    fo = check_model(system, "system").first_order()
    iu = [INPUTS.index(nm) for nm in (INPUTS if inputs is None else check_names("inputs", inputs, INPUTS, "input"))]
    iy = [fo.index(nm) for nm in (fo.output_names if outputs is None else check_names("outputs", outputs, None))]
    return fo.A, fo.B[:, iu], fo.C[iy], fo.D[np.ix_(iy, iu)]


def equilibrate(A, B, C):
    """Diagonal similarity that equilibrates A's rows and columns (LAPACK gebal, scaling only)."""
    _, (scale, _) = sla.matrix_balance(A, permute=False, separate=True)
    return A * scale[None, :] / scale[:, None], B / scale[:, None], C * scale[None, :]


def frequency_response(system, omega, inputs=None, outputs=None, sigma: float = 0.0) -> np.ndarray:
    r"""Frequency response :math:`H(s) = C(sI - A)^{-1}B + D` at :math:`s = \sigma + j\omega`.

    Uses the complex Schur form :math:`A = ZTZ^H` once, then a back substitution with the
    triangular :math:`sI - T`, vectorized over the frequencies (robust for the defective
    rigid-mode eigenvalue and for hundreds of states; no eigenvector matrix is inverted).

    Parameters
    ----------
    system : model or tuple (A, B, C, D)
    omega : array_like
        Frequencies [rad/s].
    inputs, outputs : sequence of str, optional
        Channels of a model (default: all).
    sigma : float
        Real part of s (default 0: the imaginary axis). A small sigma > 0 evaluates an undamped
        model as the limit of light damping, which fixes the direction of its phase jumps.

    Returns
    -------
    numpy.ndarray
        Complex, shape (n_outputs, n_inputs, len(omega)).
    """
    omega = np.atleast_1d(check_array("omega", omega))
    sigma = check_finite("sigma", sigma)
    A, B, C, D = abcd(system, inputs, outputs)
    A, B, C = equilibrate(A, B, C)
    T, Z = sla.schur(A.astype(complex), output="complex")
    s = sigma + 1j * omega  # (n_w,)
    n, m = B.shape
    # back substitution of (s I - T) Y = Z^H B for all frequencies at once: n vectorized steps
    # (few large BLAS calls instead of one small solve per frequency)
    rhs = Z.conj().T @ B  # (n, m)
    Y = np.empty((n, omega.size, m), dtype=complex)
    for i in range(n - 1, -1, -1):
        acc = rhs[i][None, :] + np.tensordot(T[i, i + 1:], Y[i + 1:], axes=(0, 0))
        Y[i] = acc / (s - T[i, i])[:, None]
    H = np.tensordot(C @ Z, Y, axes=(1, 0))  # (p, n_w, m)
    return np.transpose(H, (0, 2, 1)) + D[:, :, None]


