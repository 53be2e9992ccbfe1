r"""Boundary-row algebra of the PDE (M1)-(M4) in the Laplace domain, in a scaled basis
(docs/model.md §6.1-§6.2).

With :math:`l(x,t) = \varphi(x)e^{st}`, :math:`\hat x = x/L` and
:math:`\lambda = \sqrt{-is/\omega_0}` (:math:`\omega_0 = \sqrt{EI/(\rho L^4)}`, so
:math:`\lambda^4 = -s^2/\omega_0^2` and :math:`s = i\omega_0\lambda^2`), (M1) is
:math:`\varphi'''' = \lambda^4\varphi` in :math:`\hat x`. Two bases of its solutions are used:

* **Krylov** (:math:`|\lambda| \le 2`): :math:`c_k(\hat x) = \sum_n \lambda^{4n}\hat x^{4n+k}/(4n+k)!`,
  :math:`c_k^{(d)}(0) = \delta_{kd}`; entire in :math:`s`, no cancellation for small λ.
* **scaled exponentials** (:math:`|\lambda| > 2`): :math:`\psi_j = e^{\kappa_j(\hat x - \hat x_j)}`,
  :math:`\kappa_j = i^j\lambda`, :math:`\hat x_j = 1` if :math:`\mathrm{Re}\,\kappa_j > 0` else 0, so
  :math:`|\psi_j| \le 1` on [0, 1] for every λ: no cosh/sinh overflow or cancellation.

Both give the boundary values ``V[end, d, j]`` = :math:`d^d\psi_j/d\hat x^d` at
:math:`\hat x \in \{0, 1\}`. For any matrix :math:`M(s)` whose first four columns act on the
basis coefficients, the **Krylov-normalised determinant**
:math:`\Delta(s) = \det M_{\text{Krylov}}(s)` is entire in :math:`s` (it does not depend on the
branch of λ) and, in the exponential basis,

.. math::

    \Delta(s) = \det M_{\exp}(s)\;\frac{\exp(\sum_j \kappa_j \hat x_j)}{\prod_{i<j}(\kappa_j - \kappa_i)} .

:func:`log_det` returns :math:`\log\Delta` (phase mod 2π) from row-equilibrated matrices, which is
what the root finder and the argument-principle count use.
"""

from __future__ import annotations

import math

import numpy as np

from flexmodal.params import Manipulator

__all__ = ["KRYLOV_RADIUS", "lam_of", "basis_values", "measurement_rows", "plant_rows", "log_det", "SIGNALS"]

#: |lambda| below which the Krylov power series is used.
KRYLOV_RADIUS = 2.0
_N_SERIES = 14  # terms: |lambda|^(4n)/(4n)! < 1e-20 for |lambda| <= 2, n = 14

#: Measurements of the PDE model: (end, derivative, x-power, times s). ``yL`` is handled apart.
SIGNALS = ("theta", "theta_t", "yL", "yL_t", "lL", "lL_t", "lxxx_L", "lxxx_L_t", "lxx_0")
_BASE = {"theta": (0, 1), "lL": (1, 0), "lxxx_L": (1, 3), "lxx_0": (0, 2)}


def lam_of(p: Manipulator, s) -> np.ndarray:
    """lambda = sqrt(-i s / omega0) (principal branch), complex array."""
    return np.sqrt(-1j * np.asarray(s, dtype=complex) / p.omega0)


def basis_values(lam):
    r"""Boundary values of the basis and the log of its normalisation factor.

    Parameters
    ----------
    lam : array_like, complex, shape (n,)

    Returns
    -------
    V : numpy.ndarray
        Shape (n, 2, 4, 4): ``V[i, end, d, j]`` = d-th x̂-derivative of basis function j at
        x̂ = end.
    log_factor : numpy.ndarray
        Shape (n,): log of exp(Σκ_j x̂_j)/Π_{i<j}(κ_j − κ_i) (0 in the Krylov range), so that
        log Δ = log det M + log_factor.
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=complex))
    n = lam.size
    V = np.empty((n, 2, 4, 4), dtype=complex)
    logf = np.zeros(n, dtype=complex)
    kry = np.abs(lam) <= KRYLOV_RADIUS
    if np.any(kry):
        l4 = lam[kry] ** 4
        c = np.zeros((l4.size, 4), dtype=complex)  # c_m(1), m = 0..3
        term = np.ones_like(l4)
        for k in range(_N_SERIES):
            for m in range(4):
                c[:, m] += term / math.factorial(4 * k + m)
            term = term * l4
        Vk = np.zeros((l4.size, 2, 4, 4), dtype=complex)
        Vk[:, 0] = np.eye(4)
        for d in range(4):
            for j in range(4):
                Vk[:, 1, d, j] = c[:, j - d] if j >= d else l4 * c[:, j - d + 4]
        V[kry] = Vk
    ex = ~kry
    if np.any(ex):
        lm = lam[ex]
        kap = lm[:, None] * np.array([1, 1j, -1, -1j])[None, :]  # (m, 4)
        xj = (kap.real > 0).astype(float)
        for e in (0, 1):
            psi = np.exp(kap * (e - xj))
            for d in range(4):
                V[ex, e, d, :] = kap**d * psi
        vander = np.ones(lm.size, dtype=complex)
        for i in range(4):
            for j in range(i + 1, 4):
                vander *= kap[:, j] - kap[:, i]
        logf[ex] = (kap * xj).sum(axis=1) - np.log(vander)
    return V, logf


def measurement_rows(p: Manipulator, V, s, names) -> np.ndarray:
    """Rows y = R a of the named measurements on the basis coefficients a [m]: (n, len(names), 4).

    theta = φ'(0), l(L) = φ(L), y(L) = φ(L) − Lφ'(0), l_xxx(L) = φ'''(L), l_xx(0) = φ''(0);
    a ``_t`` name is s times its base (docs/model.md §1).
    """
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    L = p.L
    rows = np.empty((s.size, len(names), 4), dtype=complex)
    for k, nm in enumerate(names):
        base, rate = (nm[:-2], True) if nm.endswith("_t") else (nm, False)
        if base == "yL":
            r = V[:, 1, 0] - V[:, 0, 1]
        elif base in _BASE:
            e, d = _BASE[base]
            r = V[:, e, d] / L**d
        else:
            raise ValueError(f"unknown measurement {nm!r}; the PDE model measures {SIGNALS}")
        rows[:, k] = r * s[:, None] if rate else r
    return rows


def plant_rows(p: Manipulator, V, s) -> np.ndarray:
    r"""The four boundary rows (M2)-(M4) acting on a, physical units: (n, 4, 4).

    Row 0: φ(0) = 0; row 1: I_m s²φ'(0) − EIφ''(0) (= τ + p1); row 2: φ''(L) = 0;
    row 3: m s²φ(L) − EIφ'''(L) (= F + p2).
    """
    s = np.atleast_1d(np.asarray(s, dtype=complex))[:, None]
    L, EI = p.L, p.EI
    P = np.empty((V.shape[0], 4, 4), dtype=complex)
    P[:, 0] = V[:, 0, 0]
    P[:, 1] = p.Im * s**2 * V[:, 0, 1] / L - EI * V[:, 0, 2] / L**2
    P[:, 2] = V[:, 1, 2]
    P[:, 3] = p.m * s**2 * V[:, 1, 0] - EI * V[:, 1, 3] / L**3
    return P


def log_det(M, log_factor) -> np.ndarray:
    """log Δ = log det M + log_factor, with M's rows equilibrated first (exact: the scales are
    positive and added back to the modulus). M: (n, k, k)."""
    scale = np.abs(M).max(axis=2)
    scale[scale == 0.0] = 1.0
    sign, logabs = np.linalg.slogdet(M / scale[:, :, None])
    with np.errstate(divide="ignore"):
        out = np.log(sign.astype(complex)) + logabs + np.log(scale).sum(axis=1)
    return out + log_factor
