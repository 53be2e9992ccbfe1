r"""Exact natural frequencies and mode shapes of the hub-beam-payload system (docs/model.md §4).

With :math:`\lambda = \beta L`, :math:`\beta^4 = \rho\omega^2/EI`, :math:`\mu = m/(\rho L)` and
:math:`\iota = I_m/(\rho L^3)`, the characteristic equations are (docs/model.md eq. (F1), (F2))

.. math::

    F_c(\lambda) = 1 + \cos\lambda\cosh\lambda
                   + \mu\lambda(\cos\lambda\sinh\lambda - \sin\lambda\cosh\lambda) = 0
    \quad\text{(hub clamped)}

    \iota\lambda^3 F_c(\lambda) + \sin\lambda\cosh\lambda - \cos\lambda\sinh\lambda
    + 2\mu\lambda\sin\lambda\sinh\lambda = 0 \quad\text{(hub free)}

Both are divided by :math:`\cosh\lambda` (no overflow) and by a positive polynomial in
:math:`\lambda` (so every sample is O(1)); the roots are bracketed on a grid finer than the
asymptotic spacing :math:`\pi` and refined with Brent's method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from flexmodal.params import Manipulator, check_count, check_hub

__all__ = ["exact_frequencies", "exact_eigenvalues", "exact_modes", "ExactModes"]



def _char(lam, mu, iota, hub):
    """Scaled characteristic function (same sign as the true one for lam > 0)."""
    lam = np.asarray(lam, dtype=float)
    s, c, t = np.sin(lam), np.cos(lam), np.tanh(lam)
    sech = 1.0 / np.cosh(np.minimum(lam, 700.0))
    fc = sech + c + mu * lam * (c * t - s)  # F_c / cosh
    if hub == "clamped":
        return fc / (1.0 + mu * lam)
    g = s - c * t + 2.0 * mu * lam * s * t  # pinned part / cosh
    return (iota * lam**3 * fc + g) / ((1.0 + iota * lam**3) * (1.0 + mu * lam))


def exact_eigenvalues(p: Manipulator, n: int, hub: str = "free") -> np.ndarray:
    """First ``n`` roots :math:`\\lambda_k = \\beta_k L` of the characteristic equation (F1)/(F2).

    Every root is returned once, in increasing order. The bracketing grid has spacing pi/64; the
    roots of these equations are separated by at least about pi/2 for mu, iota in [0, 100].
    """
    n = check_count("n", n, 1)
    hub = check_hub(hub)
    mu, iota = p.mass_ratio, p.inertia_ratio
    roots: list[float] = []
    step = np.pi / 64
    lo = 1e-3
    while len(roots) < n:
        hi = lo + (n - len(roots) + 2) * np.pi
        grid = np.arange(lo, hi + step, step)
        f = _char(grid, mu, iota, hub)
        idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)[0]
        for j in idx:
            a, b = grid[j], grid[j + 1]
            if f[j] == 0.0:
                r = a
            elif f[j + 1] == 0.0:
                continue  # counted as the left end of the next interval
            else:
                r = brentq(_char, a, b, args=(mu, iota, hub), xtol=1e-15, rtol=4 * np.finfo(float).eps,
                           maxiter=200)
            roots.append(r)
            if len(roots) == n:
                break
        lo = grid[-1]
    return np.array(roots)


def exact_frequencies(p: Manipulator, n: int, hub: str = "free") -> np.ndarray:
    r"""First ``n`` nonzero natural frequencies [rad/s] from the characteristic equation.

    :math:`\omega_k = \lambda_k^2 \sqrt{EI/(\rho L^4)}`, with :math:`\lambda_k` the k-th root of
    (F2) for ``hub="free"`` (the rigid mode at 0 is not counted) or (F1) for ``hub="clamped"``.

    Parameters
    ----------
    p : Manipulator
    n : int
        Number of frequencies, >= 1.
    hub : {"free", "clamped"}
        Whether the hub rotates freely (tau = 0) or theta is held fixed.

    Returns
    -------
    numpy.ndarray
        Shape (n,), increasing.
    """
    return p.omega0 * exact_eigenvalues(p, n, hub) ** 2


@dataclass(frozen=True)
class ExactModes:
    r"""Exact mode shapes :math:`W_k(x)` of the inertial displacement :math:`l = x\theta + y`.

    Each shape is :math:`W(x) = a\sin\beta x + b\cos\beta x + c\,e^{-\beta x} + d\,e^{-\beta(L-x)}`
    (a bounded basis: no cosh/sinh overflow), normalised so that

    .. math::

        \int_0^L \rho W_i W_j\,dx + I_m W_i'(0) W_j'(0) + m W_i(L) W_j(L) = \delta_{ij}.

    For the free hub the rigid mode :math:`W_0 = x/\sqrt{J}` comes first (frequency 0). The hub
    angle in mode k is :math:`W_k'(0)`, and the deflection is :math:`y_k(x) = W_k(x) - x W_k'(0)`.
    """

    p: Manipulator
    hub: str
    omega: np.ndarray  # (n_modes,) rad/s, the rigid mode (if any) first with 0
    beta: np.ndarray  # (n_modes,) 1/m, 0 for the rigid mode
    coef: np.ndarray  # (n_modes, 4) coefficients of the bounded basis (rigid: slope in coef[:,0])

    @property
    def n_modes(self) -> int:
        return len(self.omega)

    def __call__(self, x, derivative: int = 0) -> np.ndarray:
        """Evaluate d^k W / dx^k at ``x``: array of shape (n_modes, len(x))."""
        if derivative not in (0, 1, 2, 3, 4):
            raise ValueError(f"derivative must be 0..4, got {derivative!r}")
        x = np.atleast_1d(np.asarray(x, dtype=float))
        L = self.p.L
        out = np.zeros((self.n_modes, x.size))
        for k in range(self.n_modes):
            b = self.beta[k]
            a1, a2, a3, a4 = self.coef[k]
            if b == 0.0:  # rigid mode a1 * x
                out[k] = a1 * x if derivative == 0 else (a1 if derivative == 1 else 0.0)
                continue
            d = derivative
            # derivatives of sin, cos cycle with period 4
            sin_d = [np.sin, np.cos, lambda z: -np.sin(z), lambda z: -np.cos(z)][d % 4]
            cos_d = [np.cos, lambda z: -np.sin(z), lambda z: -np.cos(z), np.sin][d % 4]
            bx = b * x
            out[k] = b**d * (a1 * sin_d(bx) + a2 * cos_d(bx) + a3 * (-1) ** d * np.exp(-bx)
                             + a4 * np.exp(-b * (L - x)))
        return out

    def deflection(self, x, derivative: int = 0) -> np.ndarray:
        """Rotating-frame deflection y_k(x) = W_k(x) - x W_k'(0) (and its derivatives)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        w = self(x, derivative)
        slope = self.hub_slope()[:, None]
        if derivative == 0:
            return w - x[None, :] * slope
        if derivative == 1:
            return w - slope
        return w

    def hub_slope(self) -> np.ndarray:
        """theta in each mode, W_k'(0)."""
        return self(0.0, 1)[:, 0]

    def gram(self, n_quad: int | None = None) -> np.ndarray:
        """The mass inner-product matrix <W_i, W_j> (identity up to round-off)."""
        p = self.p
        nq = n_quad or max(200, 8 * self.n_modes)
        xg, wg = np.polynomial.legendre.leggauss(nq)
        x = 0.5 * p.L * (xg + 1)
        w = 0.5 * p.L * wg
        W = self(x)
        G = p.rho * (W * w) @ W.T
        G += p.Im * np.outer(self(0.0, 1)[:, 0], self(0.0, 1)[:, 0])
        WL = self(p.L)[:, 0]
        G += p.m * np.outer(WL, WL)
        return G


def _bc_matrix(p: Manipulator, b: float, hub: str) -> np.ndarray:
    """Rows: the four boundary conditions applied to the bounded basis."""
    L, EI = p.L, p.EI
    om2 = p.EI / p.rho * b**4

    def basis(x, d):
        sin_d = [np.sin, np.cos, lambda z: -np.sin(z), lambda z: -np.cos(z)][d % 4]
        cos_d = [np.cos, lambda z: -np.sin(z), lambda z: -np.cos(z), np.sin][d % 4]
        return b**d * np.array([sin_d(b * x), cos_d(b * x), (-1) ** d * np.exp(-b * x), np.exp(-b * (L - x))])

    rows = [basis(0.0, 0)]  # W(0) = 0
    if hub == "clamped":
        rows.append(basis(0.0, 1))  # W'(0) = 0
    else:
        rows.append(EI * basis(0.0, 2) + p.Im * om2 * basis(0.0, 1))  # EI W''(0) = -Im w^2 W'(0)
    rows.append(basis(L, 2))  # W''(L) = 0
    rows.append(EI * basis(L, 3) + p.m * om2 * basis(L, 0))  # EI W'''(L) = -m w^2 W(L)
    A = np.array(rows)
    # scale each row so that the null vector is computed from O(1) entries
    return A / np.maximum(np.abs(A).max(axis=1, keepdims=True), 1e-300)


def exact_modes(p: Manipulator, n: int, hub: str = "free") -> ExactModes:
    """Exact, mass-orthonormal mode shapes (docs/model.md §4.2).

    Parameters
    ----------
    p : Manipulator
    n : int
        Number of elastic modes, >= 1. For ``hub="free"`` the rigid mode is added in front, so
        the result holds ``n + 1`` modes.
    hub : {"free", "clamped"}

    Returns
    -------
    ExactModes
    """
    n = check_count("n", n, 1)
    hub = check_hub(hub)
    lam = exact_eigenvalues(p, n, hub)
    betas = lam / p.L
    coefs = []
    for b in betas:
        A = _bc_matrix(p, b, hub)
        _, _, vt = np.linalg.svd(A)
        coefs.append(vt[-1])
    omega = p.omega0 * lam**2
    beta = betas
    coef = np.array(coefs)
    if hub == "free":
        omega = np.concatenate([[0.0], omega])
        beta = np.concatenate([[0.0], beta])
        coef = np.vstack([[1.0 / np.sqrt(p.J), 0, 0, 0], coef])
    modes = ExactModes(p, hub, omega, beta, coef)
    # normalise in the hub/tip inner product; fix the sign so that W(L) >= 0 (or W'(0) if W(L) = 0)
    g = np.sqrt(np.diag(modes.gram()))
    WL = modes(p.L)[:, 0]
    sign = np.where(np.abs(WL) > 1e-12 * np.abs(modes(p.L, 1)[:, 0]).max(), np.sign(WL), 1.0)
    coef = coef / (g * sign)[:, None]
    return ExactModes(p, hub, omega, beta, coef)
