r"""Exact delay margin of any ODE model closed with any law (docs/spillover.md, "Delay and sampling
on the ODE models").

Both law outputs (τ, F) are delayed by h: :math:`u(t) = (K y)(t - h)`. With the plant
:math:`G(s) = C(sI - A)^{-1}B + D` from (τ, F) to the signals the law reads and the law's
linearization :math:`K(s)` (:func:`flexmodal.controllers.linear.linearize`), the loop transfer is
:math:`L(s) = K(s)G(s)` (2×2) and the characteristic equation

.. math::  \det\big(I - e^{-sh} L(s)\big) = 0 .

On :math:`s = i\omega` a root needs :math:`e^{-i\omega h} = 1/\mu` for an eigenvalue μ of
:math:`L(i\omega)`: a crossing is an ω with :math:`|\mu(\omega)| = 1`, at the delays
:math:`h = (\arg\mu \bmod 2\pi)/\omega + 2\pi j/\omega`. Differentiating :math:`e^{sh} = \mu(s)`,
the root moves with :math:`\mathrm{Re}\,ds/dh = -\omega\,b/((a - h)^2 + b^2)`,
:math:`a = d\arg\mu/d\omega`, :math:`b = d\ln|\mu|/d\omega`: it enters Re s > 0 where |μ|
*decreases* through 1. The delay margin is the smallest crossing delay (the loop at h = 0 must be
stable; then the first crossing is necessarily a destabilizing one, which is checked).

A rate the model does not measure. On a model whose tip shear is the payload's force balance,
:math:`l_{xxx}(L) = c_s x + d_s u` has an input feedthrough and there is no ``lxxx_L_t`` row; the
engine folds the law's :math:`m\,l_{xxxt}(L)` term (docs/simulation.md §2). In the transfer domain
the rate is exactly s times the shear:

.. math::  G_{\dot s}(s) = s\,G_s(s) = c_s A (sI - A)^{-1} B + c_s B + s\,d_s ,

so :math:`L(s) = L_p(s) + s\,K_{\dot s}\,d_s` with a proper :math:`L_p`. If the law's gain on the
rate meets a nonzero :math:`d_s`, L grows like s: the delayed loop
:math:`F(t) = \dots + m d_s \dot F(t - h)` is of advanced type and has roots in Re s > 0 for every
h > 0, so the margin is 0 (Datko 1988; Logemann, Rebarber & Weiss 1996: the criterion is the
loop's high-frequency gain). A proper loop with :math:`\rho(L(\infty)) \ge 1` (a neutral loop
whose difference part :math:`u(t) = L(\infty)u(t - h) + \dots` is not contractive) has the root
chains :math:`\mathrm{Re}\,s = \ln|\mu_\infty|/h \ge 0` for every h > 0: margin 0 too.

How ω is covered (:func:`loop_delay_margin`). The plant is block-diagonalized once (complex
Schur form; the eigenvalues near zero, the rigid mode's Jordan block, kept as a small block; the
rest diagonalized after a Sylvester decoupling), so L(iω) costs O(n) per frequency
(:meth:`Loop.plant`), checked against LU solves at 9 frequencies (refused beyond a relative
:data:`ACCURACY_LIMIT`). The grid: 200 points per decade from :math:`10^{-4}` times the smallest
nonzero pole modulus (plant, law, closed loop) to past the spectrum; around every plant resonance
:math:`\omega_k` offsets log-spaced (24 per decade) out to half the gap to the next pole, and at
the predicted crossing offsets :math:`|\omega - \omega_k| \approx |\rho_k|`
(:math:`\rho_k` the mode's residue in L); around the law's poles likewise. Within
:math:`\min(10^{-6}\omega_k, \text{half the gap})` of a resonance the scan runs in its own
coordinate :math:`\delta = \omega - \omega_k`, with the mode's term evaluated as
:math:`1/(i\delta - \mathrm{Re}\,\lambda_k)`, down to :math:`\delta = 10^{-16}\omega_k`: a mode the
loop barely couples (JointPD's upper modes on ``fd:100/node`` cross at
:math:`|\delta| \approx 10^{-13}\omega_k`) is resolved. A resonance whose residue in L and
damping are both below :attr:`Loop.eigenvalue_noise` (:math:`10^4\epsilon\|A\|`) is not: it
is reported in ``DelayMargin.unresolved`` and left out of the margin. Crossings are the zeros of
:math:`f = \prod_k \tanh\ln|\mu_k|` (symmetric in the two eigenvalues, so no branch
tracking): the sign changes between grid points, and the pairs hidden between two points of one
sign (a dip of |μ| through 1, e.g. at a zero of L between two resonances), flagged where the
cubic Hermite interpolant of f and df/dω comes halfway to zero and pushed through it by a bounded
minimization; each is refined by Brent's method. The scan's upper end is raised until the bound
:math:`\|L(i\omega) - L(\infty)\| \le \sum_k \|R_k\|/(\omega - |\lambda_k|)` (with the law's
and the small block's terms) is below :math:`\min_{|z|=1}\sigma_{\min}(zI - L(\infty))`:
beyond it no eigenvalue of L reaches the unit circle.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from flexmodal.analysis.linearize import closed_loop_poles, max_real
from flexmodal.analysis.sampled import Loop, check_ode_model, loop_of
from flexmodal.controllers.base import Controller
from flexmodal.lti import equilibrate
from flexmodal.margins import Crossing, DelayMargin, crossing_function, eig2, first_crossing_margin
from flexmodal.params import check_finite, check_positive

__all__ = ["Crossing", "DelayMargin", "Loop", "delay_margin", "loop_delay_margin", "loop_of", "undelayed_matrix"]

#: relative accuracy of the modal evaluation of G(iω) against a direct solve below which a result is refused
ACCURACY_LIMIT = 1e-4


def delay_margin(model, law: Controller, theta_d: float = 0.5, omega_max=None) -> DelayMargin:
    """Delay margin of ``law`` on an ODE ``model``: both outputs τ and F delayed by the same h.

    Parameters
    ----------
    model : SecondOrderSystem, FirstOrderSystem or PDEModel
        Any model; the PDE model answers with its own exact ``delay_margin``
        (:mod:`flexmodal.pde.delayed`).
    law : Controller
        Any law; linearized at rest at ``theta_d`` (exact for the linear laws).
    theta_d : float
        Hub set-point [rad].
    omega_max : float, optional
        Scan crossings only up to this frequency [rad/s]; by default past the spectrum, up to
        where the tail bound proves there is none (module docstring).

    Returns
    -------
    DelayMargin

    Raises
    ------
    ValueError
        If the loop is not stable at h = 0 (max Re λ >= 0, an exactly-zero hidden pole of the law
        excepted), or the modal evaluation is not accurate in double precision.
    """
    theta_d = check_finite("theta_d", theta_d)
    if omega_max is not None:
        omega_max = check_positive("omega_max", omega_max)
    if callable(getattr(model, "delay_margin", None)):  # the PDE answers exactly (docs/spillover.md §10)
        return model.delay_margin(law, theta_d, omega_max)
    model = check_ode_model(model)
    loop = loop_of(model, law, theta_d)
    poles = closed_loop_poles(model, law, theta_d)
    return loop_delay_margin(loop, omega_max=omega_max, poles0=poles)


def undelayed_matrix(loop: Loop) -> np.ndarray:
    """The undelayed closed loop on (x, ξ) of a loop without a derived rate:
    u = Δ(C_K ξ + D_K C x), Δ = (I - D_K D)^{-1}.
    """
    if np.any(loop.E != 0.0):
        raise ValueError(
            "a rate derived from a shear feedthrough has no proper closed loop here; "
            "use flexmodal.analysis.closed_loop_poles(model, law) (the fold)"
        )
    K = loop.law
    Dl = np.linalg.inv(np.eye(2) - K.D @ loop.D)
    Ux, Uk = Dl @ K.D @ loop.C, Dl @ K.C  # u = Ux x + Uk xi
    top = np.hstack([loop.A + loop.B @ Ux, loop.B @ Uk])
    bot = np.hstack([K.B @ (loop.C + loop.D @ Ux), K.A + K.B @ loop.D @ Uk])
    return np.vstack([top, bot])


def loop_delay_margin(loop: Loop, omega_max=None, poles0=None) -> DelayMargin:
    """The delay margin of a :class:`Loop` (the core of :func:`delay_margin`).

    ``poles0`` are the undelayed closed-loop eigenvalues (default: of :func:`undelayed_matrix`
    and the hidden law modes).
    """
    if poles0 is None:
        poles0 = np.concatenate([np.linalg.eigvals(undelayed_matrix(loop)), loop.hidden])
    poles0 = np.asarray(poles0, dtype=complex)
    mr = max_real(poles0) if poles0.size else -math.inf
    if not mr < 0:
        raise ValueError(
            f"the undelayed loop {loop.name} is not stable (max Re lambda = {mr:.4g} 1/s); "
            "a delay margin needs a stable loop at h = 0"
        )
    common: dict = dict(max_real_undelayed=mr, unresolved=())
    if np.any(loop.law.D @ loop.E != 0.0):  # L(s) grows like s
        g = loop.law.D @ loop.E
        slope = float(np.abs(np.linalg.eigvals(g)).max())
        return DelayMargin(
            0.0,
            math.inf,
            f"L(s) grows like s (the law's gain on the tip-shear rate times the shear's input "
            f"feedthrough, |s| coefficient {slope:.3g} s): the delayed loop is of advanced type, "
            "with roots in Re s > 0 for every delay h > 0",
            (),
            math.inf,
            (0.0, 0.0),
            0,
            0.0,
            **common,
        )
    Linf = loop.law.D @ loop.D  # L(inf) of a proper loop
    rho_inf = float(np.abs(np.linalg.eigvals(Linf)).max())
    if rho_inf >= 1.0 - 1e-12:
        return DelayMargin(
            0.0,
            math.inf,
            f"neutral loop with spectral radius of L(inf) = {rho_inf:.4g} >= 1: the roots of "
            "det(I - exp(-sh) L(inf)) = 0 chain along Re s = ln|mu_inf|/h >= 0 for every delay h > 0",
            (),
            rho_inf,
            (0.0, 0.0),
            0,
            0.0,
            **common,
        )
    crossings, lo, hi, n_w, accuracy, unres = _scan(loop, poles0, Linf, omega_max)
    common["unresolved"] = unres
    note = (
        f"; {len(unres)} resonances ({min(unres):.4g} to {max(unres):.4g} rad/s) couple to the loop below "
        "the round-off of their eigenvalues: their roots stay that close to the axis and are not resolved"
        if unres
        else ""
    )
    if not crossings:
        return DelayMargin(
            math.inf,
            math.nan,
            f"no crossing of |mu| = 1 on [{lo:.3g}, {hi:.3g}] rad/s and |mu(inf)| = {rho_inf:.3g} < 1: "
            "stable for every delay" + note,
            (),
            rho_inf,
            (lo, hi),
            n_w,
            accuracy,
            **common,
        )
    return first_crossing_margin(
        crossings,
        loop.name,
        note,
        gain_at_infinity=rho_inf,
        omega_range=(lo, hi),
        n_frequencies=n_w,
        accuracy=accuracy,
        **common,
    )


def _scan(loop: Loop, poles0, Linf, omega_max):
    """Every crossing (module docstring): a log grid with local grids around the poles of the
    plant and of the law; within ``min(1e-6 ω_k, half the gap)`` of a plant resonance ω_k the
    scan runs in the resonance's own coordinate δ = ω - ω_k (:meth:`Loop.plant`), down to
    δ = 1e-16 ω_k; a resonance whose residue in L and damping are both below
    :attr:`Loop.eigenvalue_noise` is left out as unresolved. Returns (crossings, ω_lo, ω_hi,
    grid size, accuracy, unresolved resonances).
    """
    T11, _, _, lam, CV, WB = loop.modal()
    law = loop.law
    lam_k = np.linalg.eigvals(law.A) if law.n_states else np.zeros(0, dtype=complex)
    mod = np.abs(np.concatenate([lam, np.linalg.eigvals(T11) if T11.size else [], lam_k, poles0]))
    spec = float(mod.max(initial=1.0))
    lo = 1e-4 * float(mod[mod > 1e-9 * spec].min(initial=spec))
    hi = float(omega_max) if omega_max is not None else _tail_end(loop, Linf, 10.0 * spec)
    hi = max(hi, 2 * lo)
    grids = [np.geomspace(lo, hi, max(int(200 * math.log10(hi / lo)), 200))]
    up = np.flatnonzero((lam.imag > lo) & (lam.imag < hi))
    wk = lam.imag[up]
    allw = np.sort(np.r_[0.0, wk, np.abs(lam_k.imag[np.abs(lam_k.imag) > lo])])
    gap = np.array([_gap(allw, w) for w in wk])
    win = np.minimum(1e-6 * wk, 0.5 * gap)
    if up.size:  # residues in L (the resonance crossing sits near |omega - omega_k| = |rho_k|)
        rho = np.abs(np.einsum("kj,kji,ik->k", WB[up], law.transfer(1j * wk), CV[:, up]))
    for w, g, d, r in zip(wk, gap, win, rho if up.size else [], strict=True):
        top = max(0.5 * g, 2 * d)
        off = np.r_[np.geomspace(d, top, 24 * max(int(math.log10(top / d)), 1) + 2), r * np.geomspace(0.25, 4, 17)]
        grids += [w - off[off >= d], w + off[off >= d]]
    for w in np.abs(lam_k.imag[np.abs(lam_k.imag) > lo]):
        off = w * np.geomspace(1e-9, 0.5, 200)
        grids += [w - off, w + off]
    omega = _merge(np.concatenate(grids), 1e-13)
    inside = np.zeros(omega.size, dtype=bool)
    for w, d in zip(wk, win, strict=True):
        inside |= np.abs(omega - w) < d * (1 - 1e-9)
    omega = omega[~inside & (omega >= lo) & (omega <= hi)]
    out = _crossings(loop, omega, None, 0.0)
    n_w = omega.size
    noise = loop.eigenvalue_noise
    unresolved = []
    for k, w, d, r in zip(up, wk, win, rho if up.size else [], strict=True):
        if r < noise and abs(lam[k].real) < noise:  # residue and damping both round-off
            unresolved.append(float(w))
            continue
        delta = np.geomspace(1e-16 * w, d, 24 * int(math.log10(d / (1e-16 * w))) + 2)
        out += _crossings(loop, -delta[::-1], k, w) + _crossings(loop, delta, k, w)
        n_w += 2 * delta.size
    accuracy = _accuracy(loop, np.geomspace(lo, hi, 9) * (1 + 1e-3 * np.pi))
    out = sorted(out, key=lambda c: c.omega)
    keep = [c for i, c in enumerate(out) if not i or not _same(c, out[i - 1])]  # coincident poles
    return keep, lo, hi, n_w, accuracy, tuple(unresolved)


def _same(a, b):
    return abs(a.omega - b.omega) <= 1e-12 * a.omega and abs(a.delay - b.delay) <= 1e-9 * a.delay


def _gap(allw, w):
    """Distance from w to the nearest other entry of the sorted allw."""
    d = np.abs(allw - w)
    return float(d[d > 1e-9 * w].min(initial=w))


def _merge(x, rtol):
    """Sorted x without the points within rtol (relative) of the previous kept one."""
    x = np.sort(x)
    if x.size < 2:
        return x
    keep = np.r_[True, np.diff(x) > rtol * x[1:]]
    return x[keep]


def _tail_end(loop: Loop, Linf, start: float) -> float:
    """An ω_hi beyond which no eigenvalue of L(iω) reaches the unit circle (tail bound)."""
    T11, C1, B1, lam, CV, WB = loop.modal()
    K = loop.law
    z = np.exp(1j * np.linspace(0.0, 2 * np.pi, 3601)[:-1])
    gamma = min(float(np.linalg.svd(zz * np.eye(2) - Linf, compute_uv=False)[-1]) for zz in z) - 2e-3 * (
        1.0 + np.abs(Linf).max()
    )
    rk = np.linalg.norm(CV, axis=0) * np.linalg.norm(WB, axis=1)
    n11 = np.linalg.norm(T11, 2) if T11.size else 0.0
    c11 = np.linalg.norm(C1, 2) * np.linalg.norm(B1, 2) if T11.size else 0.0
    nK = np.linalg.norm(K.A, 2) if K.n_states else 0.0
    cK = np.linalg.norm(K.C, 2) * np.linalg.norm(K.B, 2) if K.n_states else 0.0
    nD, nKD = np.linalg.norm(loop.D, 2), np.linalg.norm(K.D, 2)
    top = max(np.abs(lam).max(initial=0.0), n11, nK)
    w = max(start, 2.0 * top)
    for _ in range(40):
        dG = float(np.sum(rk / (w - np.abs(lam)))) + (c11 / (w - n11) if c11 else 0.0)
        dK = cK / (w - nK) if cK else 0.0
        if dK * (nD + dG) + nKD * dG < 0.5 * gamma:
            return w
        w *= 4.0
    raise ValueError(
        f"{loop.name}: no frequency bound beyond which |mu| stays below 1 (L(inf) is within "
        f"{gamma:.3g} of the unit circle); give omega_max"
    )


def _accuracy(loop: Loop, omega) -> float:
    """Max relative difference of the modal G(iω) against LU solves of the equilibrated (iωI - A)."""
    A, B, C = equilibrate(loop.A, loop.B, loop.C)
    G = loop.plant(1j * omega) - loop.D - 1j * omega[:, None, None] * loop.E
    err = 0.0
    n = A.shape[0]
    for w, Gm in zip(omega, G, strict=True):
        Gd = C @ np.linalg.solve(1j * w * np.eye(n) - A, B)
        err = max(err, float(np.abs(Gm - Gd).max() / max(np.abs(Gd).max(), 1e-300)))
    if err > ACCURACY_LIMIT:
        raise ValueError(
            f"{loop.name}: the modal frequency response differs from a direct solve by {err:.2g} "
            f"(relative; limit {ACCURACY_LIMIT:g}): the model is not resolved in double precision here"
        )
    return err


def _crossings(loop: Loop, x, pole, w0) -> list:
    """Crossings on the sorted grid x (ω, or δ = ω - w0 near the pole k = ``pole``): sign changes
    of f between grid points, and pairs hidden between two of them (|f| has a local minimum
    inside, e.g. around a zero of L, flagged by the cubic Hermite interpolant of f and df/dx; a
    bounded minimization pushes it through zero), each refined by Brent's method.
    """

    def vals(x_, derivative):
        if pole is None:
            r = loop.transfer(1j * x_, derivative)
        else:
            r = loop.transfer(None, derivative, pole, x_)
        return crossing_function(*eig2(r[0], 1j * r[1])) if derivative else crossing_function(eig2(r))

    fv, fp = np.empty(x.size), np.empty(x.size)
    for i0 in range(0, x.size, 4096):
        fv[i0 : i0 + 4096], fp[i0 : i0 + 4096] = vals(x[i0 : i0 + 4096], True)

    def f(x_):
        return float(vals(np.array([x_]), False)[0])

    sg = np.sign(fv)
    change = sg[:-1] * sg[1:] < 0
    brackets = [(x[i], x[i + 1], fv[i]) for i in np.flatnonzero(change)]
    # a dip between two points of one sign: the cubic Hermite interpolant of (f, df/dx) at the ends
    # comes halfway to zero from the nearer end (or a derivative is undefined)
    t = np.linspace(0.0, 1.0, 17)[1:-1, None]
    hx = np.diff(x)
    with np.errstate(invalid="ignore", over="ignore"):
        cubic = (2 * t**3 - 3 * t**2 + 1) * fv[:-1] + (t**3 - 2 * t**2 + t) * hx * fp[:-1]
        cubic += (-2 * t**3 + 3 * t**2) * fv[1:] + (t**3 - t**2) * hx * fp[1:]
        near = (sg[:-1] * cubic).min(axis=0) < 0.5 * np.minimum(np.abs(fv[:-1]), np.abs(fv[1:]))
    near |= ~np.isfinite(fp[:-1]) | ~np.isfinite(fp[1:])
    for i in np.flatnonzero(~change & near):
        a, b = x[i], x[i + 1]
        opt = minimize_scalar(
            lambda x_, s_=sg[i]: s_ * f(x_), bounds=(a, b), method="bounded", options={"xatol": 1e-13 * abs(b)}
        )
        if opt.fun < 0:
            brackets += [(a, opt.x, fv[i]), (opt.x, b, -fv[i])]
    out = []
    for a, b, fa in brackets:
        xr = brentq(f, a, b, xtol=1e-15 * max(abs(a), abs(b)), rtol=4 * np.finfo(float).eps, maxiter=200)
        L = loop.transfer(1j * xr) if pole is None else loop.transfer(None, False, pole, xr)
        mu = eig2(L)[0]
        w = float(xr + w0)
        j = int(np.argmin(np.abs(np.abs(mu) - 1.0)))
        if not abs(abs(mu[j]) - 1.0) < 1e-6:  # a jump of the computed f (round-off), not a root
            continue
        # sign(|mu| - 1) at a is sign(f(a)) * sign(|mu_other| - 1): |mu| increases iff that is < 0
        increasing = np.sign(fa) * np.sign(np.abs(mu[1 - j]) - 1.0) < 0
        h = float(np.mod(np.angle(mu[j]), 2 * np.pi) / w)
        out.append(Crossing(w, h, float(2 * np.pi / w), bool(not increasing), complex(mu[j])))
    return out
