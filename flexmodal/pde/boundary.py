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

__all__ = [
    "KRYLOV_RADIUS",
    "SIGNALS",
    "balance_weights",
    "basis_values",
    "closed_loop_block",
    "hub_inertia",
    "lam_of",
    "log_det",
    "measurement_rows",
    "plant_rows",
    "response_rows",
    "stress_factor",
]

#: |lambda| below which the Krylov power series is used.
KRYLOV_RADIUS = 2.0
_N_SERIES = 14  # terms: |lambda|^(4n)/(4n)! < 1e-20 for |lambda| <= 2, n = 14

#: Measurements of the PDE model: (end, derivative, x-power, times s). ``yL`` is handled apart.
SIGNALS = ("theta", "theta_t", "yL", "yL_t", "lL", "lL_t", "lxxx_L", "lxxx_L_t", "lxx_0")
_BASE = {"theta": (0, 1), "lL": (1, 0), "lxxx_L": (1, 3), "lxx_0": (0, 2)}


def lam_of(p: Manipulator, s) -> np.ndarray:
    r"""Lambda with :math:`\lambda^4 = -(s^2 + (\mu/\rho)s)/(\omega_0^2(1 + cs))`, complex array (eq. (P1d)).

    Undamped: :math:`\lambda = \sqrt{-is/\omega_0}` (principal branch). Damped (Kelvin–Voigt c,
    viscous μ): a fourth root of that; every Krylov-normalised determinant depends on
    :math:`\lambda^4` only, so the branch does not matter. :math:`s = -1/c` is the Kelvin–Voigt
    beam's singular point (:math:`\lambda^4 = \infty`), where the spectrum accumulates.
    """
    s = np.asarray(s, dtype=complex)
    if p.kelvin_voigt == 0.0 and p.viscous == 0.0:
        return np.sqrt(-1j * s / p.omega0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = np.sqrt(s * (s + p.viscous / p.rho)) / np.sqrt(1.0 + p.kelvin_voigt * s)
    return np.sqrt(-1j * q / p.omega0)


def stress_factor(p: Manipulator, s) -> np.ndarray:
    """1 + c s: the Kelvin–Voigt beam's EI(1 + cs) in the Laplace domain (1 when undamped)."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    return 1.0 + p.kelvin_voigt * s if p.kelvin_voigt else np.ones(s.shape, dtype=complex)


def hub_inertia(p: Manipulator, s) -> np.ndarray:
    """I_m s² + B s: the hub row's coefficient of θ (joint friction B)."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    return p.Im * s**2 + p.hub_damping * s if p.hub_damping else p.Im * s**2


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

    theta = φ'(0), l(L) = φ(L), y(L) = φ(L) − Lφ'(0), l_xxx(L) = φ'''(L), l_xx(0) = φ''(0) (under
    Kelvin–Voigt damping (1 + cs) times these two: the force/EI and the moment/EI the beam exerts,
    as on every model, docs/model.md §5.5); a ``_t`` name is s times its base (docs/model.md §1).
    """
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    L = p.L
    rows = np.empty((s.size, len(names), 4), dtype=complex)
    kv = stress_factor(p, s)[:, None] if p.kelvin_voigt else None
    for k, nm in enumerate(names):
        base, rate = (nm[:-2], True) if nm.endswith("_t") else (nm, False)
        if base == "yL":
            r = V[:, 1, 0] - V[:, 0, 1]
        elif base in _BASE:
            e, d = _BASE[base]
            r = V[:, e, d] / L**d
            if kv is not None and d >= 2:  # Kelvin-Voigt: moment/EI and force/EI (docs/model.md §5.5)
                r = r * kv
        else:
            raise ValueError(f"unknown measurement {nm!r}; the PDE model measures {SIGNALS}")
        rows[:, k] = r * s[:, None] if rate else r
    return rows


def plant_rows(p: Manipulator, V, s) -> np.ndarray:
    r"""The four boundary rows (M2)-(M4) acting on a, physical units: (n, 4, 4).

    Row 0: φ(0) = 0; row 1: I_m s²φ'(0) − EIφ''(0) (= τ + p1); row 2: φ''(L) = 0;
    row 3: m s²φ(L) − EIφ'''(L) (= F + p2). Damped ((M1d)-(M4d), eq. (P1d)): I_m s² + B s in
    row 1 and EI(1 + cs) in rows 1 and 3; row 2 is (1 + cs)φ''(L) = 0, kept as φ''(L) = 0 (the
    factor would add a root at s = −1/c).
    """
    s = np.atleast_1d(np.asarray(s, dtype=complex))[:, None]
    L, EI = p.L, p.EI
    P = np.empty((V.shape[0], 4, 4), dtype=complex)
    P[:, 0] = V[:, 0, 0]
    if p.damped:
        EIs = EI * stress_factor(p, s[:, 0])[:, None]
        P[:, 1] = hub_inertia(p, s[:, 0])[:, None] * V[:, 0, 1] / L - EIs * V[:, 0, 2] / L**2
        P[:, 2] = V[:, 1, 2]
        P[:, 3] = p.m * s**2 * V[:, 1, 0] - EIs * V[:, 1, 3] / L**3
        return P
    P[:, 1] = p.Im * s**2 * V[:, 0, 1] / L - EI * V[:, 0, 2] / L**2
    P[:, 2] = V[:, 1, 2]
    P[:, 3] = p.m * s**2 * V[:, 1, 0] - EI * V[:, 1, 3] / L**3
    return P


_E = np.zeros((4, 2))  # (tau, F) -> hub and tip rows
_E[1, 0] = _E[3, 1] = 1.0


def closed_loop_block(p: Manipulator, law, V, s, gain=None) -> np.ndarray:
    """The closed-loop matrix of eq. (P3) at the points s: (n, 4 + n_K, 4 + n_K).

    ``law`` is a :class:`~flexmodal.controllers.linear.LinearizedLaw` (A, B, C, D, signals,
    n_states); ``gain`` (n,), if given, multiplies the law's outputs (τ, F): e^{−sh} for a loop
    delay h (eq. (P5)).
    """
    nk = law.n_states
    P = plant_rows(p, V, s)
    Y = measurement_rows(p, V, s, law.signals) if law.signals else np.zeros((s.size, 0, 4))
    M = np.zeros((s.size, 4 + nk, 4 + nk), dtype=complex)
    if gain is None:
        M[:, :4, :4] = P - _E @ (law.D @ Y)
    else:
        M[:, :4, :4] = P - gain[:, None, None] * (_E @ (law.D @ Y))
    if nk:
        M[:, :4, 4:] = -_E @ law.C if gain is None else -gain[:, None, None] * (_E @ law.C)
        M[:, 4:, :4] = -law.B @ Y
        M[:, 4:, 4:] = s[:, None, None] * np.eye(nk) - law.A
    return M


def _share(q):
    """(1/(1+q), q/(1+q)) for q in [0, inf] (overflowed ratios included)."""
    with np.errstate(over="ignore", divide="ignore"):
        return 1.0 / (1.0 + q), np.where(q <= 1.0, q / (1.0 + q), 1.0 / (1.0 + 1.0 / q))


def _over_one_plus(x: float, y: np.ndarray) -> np.ndarray:
    """The ratio x / (1 + x y) for x, y >= 0, finite also for x = 0 and an overflowing x y."""
    if x == 0.0:
        return np.zeros_like(y)
    with np.errstate(over="ignore", divide="ignore"):
        return 1.0 / (1.0 / x + y)


def _ratio_powers(lam):
    """|λ|³ min(1, |λ|) and |λ| min(1, |λ|)³: the hub and tip ratios per unit ι and μ."""
    a = np.abs(np.atleast_1d(np.asarray(lam, dtype=complex)))
    small = np.minimum(a, 1.0)
    with np.errstate(over="ignore"):
        return a**3 * small, a * small**3


def balance_weights(p: Manipulator, lam):
    r"""Shares of the inertia term in the hub and the tip row of (P1): ``(w_h, w_t)``, each (n,).

    :math:`w = q/(1+q)` with the scaled ratio q of the inertia term to the elastic one,
    :math:`q_h = \iota|\lambda|^3\min(1, |\lambda|)` for :math:`I_m s^2\varphi'(0)` against
    :math:`EI\varphi''(0)` and :math:`q_t = \mu|\lambda|\min(1, |\lambda|)^3` for
    :math:`m s^2\varphi(L)` against :math:`EI\varphi'''(L)`: the weights of (F1)/(F2), with the
    powers of the Krylov range below :math:`|\lambda| = 1` (docs/model.md §6.5).
    """
    qh, qt = _ratio_powers(lam)
    with np.errstate(over="ignore", invalid="ignore"):
        return _share(p.inertia_ratio * qh)[1], _share(p.mass_ratio * qt)[1]


def _damped_blend(p: Manipulator, lam, s):
    r"""The blend coefficients of :func:`response_rows` on a damped plant.

    The hub balance is :math:`h(s)\theta - EI\,M_0 = u_h` with :math:`h = I_m s^2 + Bs` and
    :math:`M_0 = (1 + cs)\varphi''(0)` (moment/EI), the tip's :math:`m s^2 l(L) - EI\,S_L = u_t`
    with :math:`S_L = (1 + cs)\varphi'''(L)` (force/EI). The inertia shares are those of
    :func:`balance_weights` with the damped terms, :math:`q_h = |h|L/(EI|1 + cs|\max(1, |\lambda|))`
    and :math:`q_t = m|s|^2L^3/(EI|1 + cs|\max(1, |\lambda|)^3)`.

    Returns
    -------
    tuple
        w_h, w_t, and c = w/h, d = (1 − w)h/EI for the hub, then the same for the tip.
    """
    EI, L = p.EI, p.L
    a = np.maximum(np.abs(np.atleast_1d(lam)), 1.0)
    h, t = hub_inertia(p, s), p.m * s**2
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        e = EI * np.abs(stress_factor(p, s))
        wh0, w_h = _share(np.abs(h) * L / (e * a))
        wt0, w_t = _share(np.abs(t) * L**3 / (e * a**3))
        c_h = np.where(h == 0, 0.0, w_h / h)
        c_t = np.where(t == 0, 0.0, w_t / t)
    return w_h, w_t, c_h, wh0 * h / EI, c_t, wt0 * t / EI


def response_rows(p: Manipulator, V, lam, s, names):
    r"""Rows :math:`y = R a + G u_b` of the named measurements on a *solution* a of (P1).

    :math:`u_b = (\tau + p_1, F + p_2)` are the right-hand sides of the hub and the tip row. Each
    boundary quantity is read twice, from the basis and from its boundary's force balance
    :math:`I_m s^2\theta - EI\,l_{xx}(0) = u_h`, :math:`m s^2 l(L) - EI\,l_{xxx}(L) = u_t`, and the
    two readings are blended with :func:`balance_weights`: the inertia term's share w goes to the
    balance for θ and l(L), to the direct reading for :math:`l_{xx}(0)` and :math:`l_{xxx}(L)`.
    Both are exact on an exact solution. On a computed one, the direct reading of a quantity
    that the dominant term makes small (θ under a heavy hub, l(L) under a heavy payload, the
    curvature at a light hub, the shear at a light tip) cancels to a relative error of order εq,
    the balance to ε/q, the blend to ε for every μ, ι and λ (docs/model.md §6.5). The blend is
    :math:`R_{\text{direct}} - G E^T P`: ``R + G[:, :, [b]] @ P[:, [row b]]`` is the direct row again.

    Returns
    -------
    R : numpy.ndarray
        (n, len(names), 4), on the basis coefficients.
    G : numpy.ndarray
        (n, len(names), 2), on :math:`u_b`.
    """
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    n, L, EI = s.size, p.L, p.EI
    if p.damped:
        w_h, w_t, c_h, d_h, c_t, d_t = _damped_blend(p, lam, s)
    else:
        qh, qt = _ratio_powers(lam)
        w_h, w_t = balance_weights(p, lam)
        with np.errstate(over="ignore", invalid="ignore"):
            c_h = qh / (1.0 + p.inertia_ratio * qh) / (p.rho * L**3 * s**2)  # w_h / (I_m s^2)
            d_h = _over_one_plus(p.inertia_ratio, qh) * p.rho * L**3 * s**2 / EI  # (1 - w_h) I_m s^2 / EI
            c_t = qt / (1.0 + p.mass_ratio * qt) / (p.rho * L * s**2)  # w_t / (m s^2)
            d_t = _over_one_plus(p.mass_ratio, qt) * p.rho * L * s**2 / EI  # (1 - w_t) m s^2 / EI
    c_h[s == 0], c_t[s == 0] = 0.0, 0.0  # s = 0: w = 0, no inertia term, the balance reads nothing
    theta, curv = V[:, 0, 1] / L, V[:, 0, 2] / L**2  # theta = phi'(0), lxx_0 = phi''(0), direct
    tip, shear = V[:, 1, 0], V[:, 1, 3] / L**3  # lL = phi(L), lxxx_L = phi'''(L), direct
    if p.kelvin_voigt:  # the moment/EI and force/EI: (1 + cs) times the curvature and the shear
        kv = stress_factor(p, s)[:, None]
        curv, shear = curv * kv, shear * kv
    zero = np.zeros(n)
    base = {  # name: (R (n, 4), G (n, 2))
        "theta": ((1 - w_h)[:, None] * theta + (EI * c_h)[:, None] * curv, np.stack([c_h, zero], 1)),
        "lxx_0": (w_h[:, None] * curv + d_h[:, None] * theta, np.stack([-(1 - w_h) / EI, zero], 1)),
        "lL": ((1 - w_t)[:, None] * tip + (EI * c_t)[:, None] * shear, np.stack([zero, c_t], 1)),
        "lxxx_L": (w_t[:, None] * shear + d_t[:, None] * tip, np.stack([zero, -(1 - w_t) / EI], 1)),
    }
    base["yL"] = tuple(x - L * y for x, y in zip(base["lL"], base["theta"], strict=True))
    R = np.empty((n, len(names), 4), dtype=complex)
    G = np.empty((n, len(names), 2), dtype=complex)
    for k, nm in enumerate(names):
        b, rate = (nm[:-2], True) if nm.endswith("_t") else (nm, False)
        if b not in base:
            raise ValueError(f"unknown measurement {nm!r}; the PDE model measures {SIGNALS}")
        r, g = base[b]
        R[:, k], G[:, k] = (r * s[:, None], g * s[:, None]) if rate else (r, g)
    return R, G


def log_det(M, log_factor) -> np.ndarray:
    """Log Δ = log det M + log_factor, with M's rows equilibrated first (exact: the scales are
    positive and added back to the modulus). M: (n, k, k).

    An exactly singular M is a root (log Δ = -inf) in the Krylov range (``log_factor`` = 0), where
    the entries are polynomials in s (s = 0: the rigid body's root). In the exponential range it is
    an underflow: the determinant needs entries of size e^(-|Re κ|) that double precision has
    lost (|Re κ| > 708: the real axis beyond |λ| ≈ 1000 on zero problems with three conditions at
    one end), and log Δ is NaN there (not resolved), never a spurious root.
    """
    scale = np.abs(M).max(axis=2)
    scale[scale == 0.0] = 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        sign, logabs = np.linalg.slogdet(M / scale[:, :, None])
        out = np.log(sign.astype(complex)) + logabs + np.log(scale).sum(axis=1)
    out = out + log_factor
    out[(sign == 0) & (np.asarray(log_factor) != 0)] = np.nan
    return out
