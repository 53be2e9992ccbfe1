r"""Exact natural frequencies and mode shapes of the hub-beam-payload system (docs/model.md §4).

With :math:`\lambda = \beta L`, :math:`\beta^4 = \rho\omega^2/EI`, :math:`\mu = m/(\rho L)` and
:math:`\iota = I_m/(\rho L^3)`, the characteristic equations are (docs/model.md eq. (F1), (F2))

.. math::

    F_c(\lambda) = 1 + \cos\lambda\cosh\lambda
                   + \mu\lambda(\cos\lambda\sinh\lambda - \sin\lambda\cosh\lambda) = 0
    \quad\text{(hub clamped)}

    \iota\lambda^3 F_c(\lambda) + \sin\lambda\cosh\lambda - \cos\lambda\sinh\lambda
    + 2\mu\lambda\sin\lambda\sinh\lambda = 0 \quad\text{(hub free)}

The root search works in these nondimensional numbers only. Each equation is divided by
:math:`\cosh\lambda` and written with the bounded weights :math:`v = 1/(1+\mu\lambda)`,
:math:`\bar v = \mu\lambda/(1+\mu\lambda)`, :math:`w = \iota\lambda^3/(1+\iota\lambda^3)`:

.. math::

    f_c = v\,(\operatorname{sech}\lambda + \cos\lambda) + \bar v\,A(\lambda), \qquad
    f = w\,f_c + (1-w)\,\big(-v\,A(\lambda) + 2\bar v\sin\lambda\tanh\lambda\big),

with :math:`A = \cos\lambda\tanh\lambda - \sin\lambda` (a Taylor series below
:math:`\lambda = 1`, where it cancels to :math:`-\tfrac23\lambda^3`). Every sample is O(1) for
any :math:`\mu, \iota \in [0, \infty]`, and the limits are exact: :math:`\iota \to \infty`
(:math:`w = 1`) is the clamped hub, :math:`\mu \to \infty` (:math:`v = 0`) a pinned tip. The
roots are bracketed on a grid (geometric below :math:`\lambda = 1`, where a heavy hub and
payload put the slowest mode at :math:`\lambda_1^4 \approx 3(1/\mu + 1/\iota)`, then spacing
:math:`\pi/64`), counted, and refined with Brent's method under an iteration cap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from flexmodal.params import Manipulator, check_hub, check_manipulator, check_size, check_undamped

__all__ = ["ExactModes", "exact_eigenvalues", "exact_frequencies", "exact_modes"]

#: Largest number of roots (10000 take about 2 s) and of mode shapes (400 take about 3 s; the
#: orthonormalization's quadrature grows like n^3).
MAX_ROOTS = 10_000
MAX_SHAPES = 400
#: Brent iterations per root; the bracket shrinks at least geometrically, so 200 is never reached
#: for a continuous function.
MAX_BRENT_ITER = 200
#: Below this lambda the slowest mode cannot be represented (lambda^3 of the hub weight underflows);
#: finite mu, iota < 1.8e308 keep lambda_1 above 1e-77, so only overflowing ratios reach it.
_LAM_FLOOR = 1e-90
# d^k/dz^k of (sin z, cos z), k = 0..3 (they cycle with period 4)
_TRIG_DERIVATIVES = (
    lambda z: (np.sin(z), np.cos(z)),
    lambda z: (np.cos(z), -np.sin(z)),
    lambda z: (-np.sin(z), -np.cos(z)),
    lambda z: (-np.cos(z), np.sin(z)),
)
# Taylor coefficients of (cos x sinh x - sin x cosh x): sum_j (-1)^(j+1) 4^(j+1) x^(4j+3) / (4j+3)!
_A_SERIES = [(-1) ** (j + 1) * 4 ** (j + 1) / math.factorial(4 * j + 3) for j in range(7)]


def _weights(q):
    """(1/(1+q), q/(1+q)) for q in [0, inf], without inf/inf."""
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        return 1.0 / (1.0 + q), np.where(q <= 1.0, q / (1.0 + q), 1.0 / (1.0 + 1.0 / q))


def _a(lam):
    """A(lam) = cos(lam) tanh(lam) - sin(lam), to full relative precision also for small lam."""
    x4 = lam**4
    series = lam**3 * np.polyval(_A_SERIES[::-1], x4) / np.cosh(np.minimum(lam, 1.0))
    return np.where(lam < 1.0, series, np.cos(lam) * np.tanh(lam) - np.sin(lam))


def _char(lam, mu, iota, hub):
    """Scaled characteristic function (same sign as the true one for lam > 0), bounded by 4."""
    lam = np.asarray(lam, dtype=float)
    s, c, t = np.sin(lam), np.cos(lam), np.tanh(lam)
    sech = 1.0 / np.cosh(np.minimum(lam, 700.0))
    a = _a(lam)
    with np.errstate(over="ignore"):
        q_tip, q_hub = mu * lam, iota * lam**3
    v, vbar = _weights(q_tip)
    fc = v * (sech + c) + vbar * a
    if hub == "clamped":
        return fc
    w0, w1 = _weights(q_hub)
    return w1 * fc + w0 * (-v * a + 2.0 * vbar * s * t)


def _search_start(mu, iota, hub) -> float:
    """A lambda below the first root: 0.2 min(1, (1/mu + 1/iota)^(1/4)) (clamped hub: 1/iota = 0)."""
    with np.errstate(divide="ignore"):
        soft = (1.0 / mu if mu > 0 else math.inf) + (
            0.0 if hub == "clamped" else (1.0 / iota if iota > 0 else math.inf)
        )
    return 0.2 * min(1.0, soft**0.25)


def exact_eigenvalues(p: Manipulator, n: int, hub: str = "free") -> np.ndarray:
    r"""First ``n`` roots :math:`\\lambda_k = \\beta_k L` of the characteristic equation (F1)/(F2).

    Every root is returned once, in increasing order. The brackets are the sign changes of the
    scaled function on a grid up to :math:`(n + 3)\\pi` (the roots approach a spacing of
    :math:`\\pi` from above, so at least ``n`` lie there); finding fewer raises ``ValueError``.

    Raises
    ------
    ValueError
        If the mass ratios put the slowest mode below what double precision resolves (both
        :math:`\\mu` and :math:`\\iota` beyond about 1e300), or fewer than ``n`` roots are bracketed.
    """
    p = check_undamped(check_manipulator(p), "the exact modes (characteristic equations (F1)/(F2))")
    n = check_size("n", n, MAX_ROOTS, 1, "about 2 s for 10000 roots")
    hub = check_hub(hub)
    mu, iota = p.mass_ratio, p.inertia_ratio
    lo = _search_start(mu, iota, hub)
    if lo < _LAM_FLOOR:
        raise ValueError(
            f"mass ratios mu = m/(rho L) = {mu:.3g} and iota = Im/(rho L^3) = {iota:.3g} put the slowest "
            f"mode at beta L < {_LAM_FLOOR:g} (a zero-frequency limit: both ratios overflow double precision); "
            "reduce m or Im relative to rho L"
        )
    hi = (n + 3) * np.pi
    near = np.geomspace(lo, 1.0, max(2, math.ceil(math.log(1.0 / lo) / math.log(1.02)) + 1))
    grid = np.concatenate([near[:-1], np.arange(1.0, hi + np.pi / 64, np.pi / 64)])
    f = _char(grid, mu, iota, hub)
    if not np.all(np.isfinite(f)):
        raise ValueError(f"characteristic function not finite for mu = {mu:.3g}, iota = {iota:.3g}")
    idx = np.nonzero(np.sign(f[:-1]) * np.sign(f[1:]) <= 0)[0]
    roots: list[float] = []
    for j in idx:
        if f[j + 1] == 0.0 and j + 1 < len(f) - 1:
            continue  # counted as the left end of the next interval
        if f[j] == 0.0:
            roots.append(grid[j])
        else:
            try:
                roots.append(
                    brentq(
                        _char,
                        grid[j],
                        grid[j + 1],
                        args=(mu, iota, hub),
                        xtol=1e-300,
                        rtol=4 * np.finfo(float).eps,
                        maxiter=MAX_BRENT_ITER,
                    )
                )
            except RuntimeError as exc:
                raise ValueError(
                    f"root {len(roots) + 1} did not converge in {MAX_BRENT_ITER} Brent iterations "
                    f"(mu = {mu:.3g}, iota = {iota:.3g}): {exc}"
                ) from None
        if len(roots) == n:
            return np.array(roots)
    raise ValueError(
        f"found {len(roots)} of the {n} roots in (0, {hi:.4g}] for mu = {mu:.3g}, iota = {iota:.3g}: "
        "the characteristic function is not resolved in double precision there"
    )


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
    lam = exact_eigenvalues(p, n, hub)
    return _omega0(p) * lam**2


def _omega0(p: Manipulator) -> float:
    w0 = p.omega0
    if not 0.0 < w0 < math.inf:
        raise ValueError(
            f"the frequency scale sqrt(EI/(rho L^4)) = {w0:g} rad/s of EI = {p.EI:g}, rho = {p.rho:g}, "
            f"L = {p.L:g} is outside double precision"
        )
    return w0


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
            bx = b * x
            sin_d, cos_d = _TRIG_DERIVATIVES[d % 4](bx)
            out[k] = b**d * (a1 * sin_d + a2 * cos_d + a3 * (-1) ** d * np.exp(-bx) + a4 * np.exp(-b * (L - x)))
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
        """Theta in each mode, W_k'(0)."""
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
    p = check_undamped(check_manipulator(p), "the exact modes (characteristic equations (F1)/(F2))")
    n = check_size("n", n, MAX_SHAPES, 1, "the normalization quadrature grows like n^3: 400 modes take about 3 s")
    hub = check_hub(hub)
    lam = exact_eigenvalues(p, n, hub)
    omega = _omega0(p) * lam**2
    betas = lam / p.L
    coefs = []
    for b in betas:
        with np.errstate(over="ignore", invalid="ignore"):
            A = _bc_matrix(p, b, hub)
        if not np.all(np.isfinite(A)):
            raise ValueError(
                f"the boundary conditions of mode beta = {b:.3g} 1/m overflow double precision for "
                f"EI = {p.EI:g}, rho = {p.rho:g}, L = {p.L:g}, Im = {p.Im:g}, m = {p.m:g}; "
                "exact_frequencies still applies"
            )
        _, _, vt = np.linalg.svd(A)
        coefs.append(vt[-1])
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
    if not np.all(np.isfinite(coef)):
        raise ValueError(
            f"exact mode shapes are not finite for EI = {p.EI:g}, rho = {p.rho:g}, L = {p.L:g}, "
            f"Im = {p.Im:g}, m = {p.m:g}: the boundary terms exceed double precision"
        )
    return ExactModes(p, hub, omega, beta, coef)
