r"""Linear-time-invariant algebra on (A, B, C, D): frequency responses and transmission zeros.

Every flexmodal model reaches this module through its first-order form, so the analyses, the
reductions and the studies share one implementation (docs/reductions.md §4).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from flexmodal.params import check_array, check_finite, check_model, check_names
from flexmodal.system import INPUTS

__all__ = ["abcd", "check_omega", "equilibrate", "frequency_response", "sort_complex", "transmission_zeros"]


def check_omega(omega, name: str = "omega") -> np.ndarray:
    """Frequencies [rad/s]: a real scalar or a non-empty 1-D array of finite reals, as a 1-D float array.

    Raises
    ------
    TypeError
        For complex values (give the real part as ``sigma``), booleans, strings and other
        non-numbers.
    ValueError
        For an empty array, more than one dimension, or a NaN or infinite entry.
    """
    try:
        a = np.asarray(omega)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be real frequencies [rad/s], got {type(omega).__name__}") from None
    if a.dtype == bool or a.dtype.kind not in "iuf":
        if a.dtype.kind == "c":
            raise TypeError(
                f"{name} must be real frequencies [rad/s], got complex values; s = sigma + j omega takes "
                "its real part from the argument sigma"
            )
        raise TypeError(f"{name} must be real frequencies [rad/s] (numbers), got {a.dtype} values")
    if a.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {a.shape}")
    a = np.atleast_1d(a).astype(float)
    if a.size == 0:
        raise ValueError(f"{name} is empty; give at least one frequency [rad/s]")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise ValueError(f"{name} must be finite; entry {int(bad[0])} is {float(a[bad[0]])!r}")
    return a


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
    A, B, C, D = _matrices((A, B, C, D))
    if B.shape[1] != C.shape[0]:
        raise ValueError(f"transmission zeros need as many inputs as outputs, got {B.shape[1]} and {C.shape[0]}")
    A, B, C = equilibrate(A, B, C)
    n, m = A.shape[0], B.shape[1]
    P = np.block([[A, B], [C, D]])
    E = sla.block_diag(np.eye(n), np.zeros((m, m)))
    alpha, beta = sla.eig(P, E, right=False, homogeneous_eigvals=True)
    finite = np.abs(beta) > 100 * np.finfo(float).eps * np.abs(alpha)
    return sort_complex(alpha[finite] / beta[finite])


def _matrices(system) -> tuple:
    """(A, B, C, D) as finite 2-D float arrays of consistent shapes, else ``ValueError``."""
    if len(system) != 4:
        raise ValueError(f"system as a tuple must be (A, B, C, D), got {len(system)} entries")
    A, B, C, D = (np.atleast_2d(check_array(f"system's {nm}", a)) for nm, a in zip("ABCD", system, strict=True))
    n = A.shape[0]
    if A.ndim != 2 or A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
        raise ValueError(
            f"system (A, B, C, D) has shapes {A.shape}, {B.shape}, {C.shape}, {D.shape}; they must be "
            "n x n, n x m, p x n and p x m"
        )
    return A, B, C, D


def abcd(system, inputs=None, outputs=None):
    """(A, B, C, D) of a model's first-order form on the named channels, or of a tuple (checked:
    finite, consistent shapes; a tuple has no channel names, so ``inputs``/``outputs`` must be None).
    """
    if isinstance(system, tuple):
        if inputs is not None or outputs is not None:
            raise ValueError("inputs and outputs name a model's channels; a tuple (A, B, C, D) has none")
        return _matrices(system)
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

    Raises
    ------
    ValueError
        For frequencies that are not finite reals (:func:`check_omega`), and where s is a pole of
        the model (e.g. s = 0, the rigid body's), at which H is not finite.
    """
    omega = check_omega(omega)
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
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for i in range(n - 1, -1, -1):
            acc = rhs[i][None, :] + np.tensordot(T[i, i + 1 :], Y[i + 1 :], axes=(0, 0))
            Y[i] = acc / (s - T[i, i])[:, None]
        H = np.transpose(np.tensordot(C @ Z, Y, axes=(1, 0)), (0, 2, 1)) + D[:, :, None]  # (p, m, n_w)
    bad = np.flatnonzero(~np.all(np.isfinite(H), axis=(0, 1)))
    if bad.size:
        k = int(bad[0])
        raise ValueError(
            f"the frequency response is not finite at omega[{k}] = {float(omega[k])!r} rad/s (sigma = {sigma!r}): "
            "s = sigma + j omega is a pole of the model there (s = 0: the rigid body's); move omega or sigma"
        )
    return H
