r"""Loop delay on the PDE, exactly: the delayed closed loop's roots in a box and the delay margin
(docs/model.md §6.7, docs/spillover.md §10).

Both law outputs (τ, F) are delayed by h: the law's :math:`K(s)` becomes :math:`e^{-sh}K(s)` and
the closed-loop determinant (P3) becomes (eq. (P5))

.. math::

    \Delta_h(s) = \det\begin{pmatrix} P(s) - e^{-sh}E D_K Y(s) & -e^{-sh}E C_K\\
    -B_K Y(s) & sI - A_K\end{pmatrix}
    = \Delta_{\text{plant}}(s)\,\det(sI - A_K)\,\det\big(I - e^{-sh}L(s)\big),

with the 2×2 loop transfer :math:`L(s) = K(s)G(s)`, G the exact plant response from (τ, F) to the
law's signals (:meth:`PDEModel.transfer`).

**The right bound.** A root needs an eigenvalue μ of L(s) with :math:`e^{sh} = \mu`, so
:math:`e^{h\,\mathrm{Re}\,s} \le \|L(s)\|_2`. On the half-strip
:math:`H = \{\mathrm{Re}\,s \ge \sigma_R, |\mathrm{Im}\,s| \le \omega_{\max}\}` the function
:math:`\log\|e^{-sh}L(s)\|_2` is subharmonic (L is analytic there: the plant's poles have
Re s ≤ 0, the law's are left of :math:`\sigma_R`) and tends to −∞ as Re s → ∞ (L grows at most
like a power of s), so by the Phragmén–Lindelöf principle its supremum over H is its supremum on
the boundary of H: the segment Re s = σ_R and the two rays Im s = ±ω_max. :func:`right_bound`
chooses σ_R with :math:`e^{-\sigma_R h}\|L\|_2 \le 1/2` on a dense sample of that boundary
(the segment at steps of min(σ_R/4, ω_max/64), the rays log-spaced out to σ_R + 60/h, beyond
which :math:`e^{-60}` outweighs any power of s): no root lies in H.

**The count.** The argument principle on the rectangle
:math:`[\mathrm{re}_{\min}, \sigma_R]\times[-\omega_{\max}, \omega_{\max}]` counts the roots of
:math:`\Delta_h`, its first samples placed by the phase-rate bound
:math:`h + 1/(2\sqrt{\omega_0|s|})` (no 2π aliasing); Newton (from the undelayed roots, the
neutral chains :math:`s = (\mathrm{Log}\,\mu(s) + 2\pi i k)/h` and a lattice over the box) must
find as many; where it does not, deficient cells of the box, each counted, are halved and
searched (:func:`_fill_deficits`), and failing that an error is raised. The Kelvin–Voigt beam's singular
point s = −1/c (where its spectrum accumulates) must lie left of re_min.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from flexmodal.controllers.linear import linearize
from flexmodal.margins import Crossing, DelayMargin, crossing_function, first_crossing_margin
from flexmodal.params import check_finite, check_range
from flexmodal.pde.boundary import basis_values, closed_loop_block, lam_of, log_det
from flexmodal.pde.roots import distinct, newton, winding_rectangle, with_conjugates, with_multiplicity

__all__ = [
    "MAX_BOX_ROOTS",
    "box_roots",
    "delay_margin",
    "delayed_characteristic",
    "loop_gain",
    "no_margin",
    "right_bound",
]

#: Largest number of roots :func:`box_roots` resolves (its Newton pool and count).
MAX_BOX_ROOTS = 2000
_TAIL = 60.0  # the rays of the half-strip are sampled out to sigma_R + _TAIL / h


def delayed_characteristic(p, law, h: float):
    """Log Δ_h(s) of eq. (P5), vectorized (``law`` a LinearizedLaw)."""

    def logf(s):
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        V, lf = basis_values(lam_of(p, s))
        g = np.exp(-s * h) if h else None
        return log_det(closed_loop_block(p, law, V, s, g), lf)

    return logf


def loop_gain(model, law, s) -> np.ndarray:
    """L(s) = K(s) G(s) at the points s: (n, 2, 2), inputs (τ, F) to law outputs (τ, F)."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    if not law.signals:
        return np.zeros((s.size, 2, 2), dtype=complex)
    G = np.transpose(model.transfer(s, ("tau", "F"), law.signals), (2, 0, 1))  # (n, n_sig, 2)
    K = np.broadcast_to(law.D.astype(complex), (s.size, *law.D.shape)).copy()
    if law.n_states:
        eye = np.eye(law.n_states)
        X = np.linalg.solve(s[:, None, None] * eye - law.A, np.broadcast_to(law.B, (s.size, *law.B.shape)))
        K += law.C @ X
    return K @ G


def _norm2(L):
    return np.linalg.norm(L, ord=2, axis=(-2, -1))


def right_bound(model, law, h: float, omega_max: float) -> float:
    """σ_R with no root of Δ_h in Re s ≥ σ_R, |Im s| ≤ ω_max (module docstring)."""
    law_poles = np.linalg.eigvals(law.A).real if law.n_states else np.zeros(0)
    floor = max(0.0, float(law_poles.max(initial=0.0))) + 1e-3 / h

    def worst(sig):
        w = np.linspace(0.0, omega_max, int(min(20000, max(65, 4 * omega_max / sig, 64 + 1))))
        seg = sig + 1j * w
        ray = np.geomspace(sig, sig + _TAIL / h, 200) + 1j * omega_max
        pts = np.concatenate([seg, ray])
        pts = pts[pts != 0]
        return float(np.max(np.exp(-pts.real * h) * _norm2(loop_gain(model, law, pts))))

    sig = floor + 1.0 / h
    while worst(sig) > 0.5:
        sig *= 2.0
        if sig > floor + 1e4 / h:
            raise RuntimeError(f"no right bound found for the delayed loop up to Re s = {sig:.4g} 1/s")
    for _ in range(12):  # shrink towards the smallest bound that still holds
        trial = max(floor, 0.7 * sig)
        if trial >= sig or worst(trial) > 0.5:
            break
        sig = trial
    return sig


def _chain_seeds(model, law, h, omega_max, re_min, sig_r):
    """Roots of e^{sh} = μ_j(s) by fixed-point iteration s ← (Log μ_j(s) + 2πik)/h, k ≥ 0."""
    k = np.arange(0, int(omega_max * h / (2 * np.pi)) + 2)
    out = []
    for j in (0, 1):
        s = 2j * np.pi * k / h + 1e-3 / h
        for _ in range(8):
            s = s + (s == 0) * 1e-6
            mu = np.linalg.eigvals(loop_gain(model, law, s))
            mu = mu[np.arange(s.size), np.argsort(-np.abs(mu), axis=1)[:, j]]
            with np.errstate(divide="ignore", invalid="ignore"):
                new = (np.log(mu) + 2j * np.pi * k) / h
            ok = np.isfinite(new)
            s = np.where(ok, new, s)
            s = np.clip(s.real, re_min, sig_r) + 1j * s.imag
        out.append(s)
    return np.concatenate(out)


def _lattice(re_min, sig_r, omega_max, h, level):
    nx = 12 * 2**level
    dy = min(np.pi / h, omega_max / 64) / 2**level
    x = np.linspace(re_min, min(sig_r, 5.0 / h), nx + 2)[1:-1]
    y = np.concatenate([[0.0], np.arange(dy / 2, omega_max, dy)])  # the real axis too: real roots
    return (x[None, :] + 1j * y[:, None]).ravel()


def box_roots(model, law, h: float, box, undelayed=(), known=()) -> np.ndarray:
    """Every root of Δ_h in ``box`` = (re_min, omega_max), counted (module docstring).

    ``undelayed`` are starting guesses (the undelayed loop's roots); ``known`` are roots of the
    law's hidden modes (not zeros of Δ_h), added where they lie in the box.
    """
    re_min, omega_max = box
    p = model.p
    if p.kelvin_voigt and re_min <= -1.0 / p.kelvin_voigt:
        raise ValueError(
            f"box: re_min = {re_min:.6g} is left of s = -1/c = {-1.0 / p.kelvin_voigt:.6g} 1/s, where the "
            f"Kelvin-Voigt beam's spectrum accumulates (kelvin_voigt = {p.kelvin_voigt:g} s): use re_min > -1/c"
        )
    sig_r = right_bound(model, law, h, omega_max)
    logf = delayed_characteristic(p, law, h)
    w0 = p.omega0

    def rate(s):  # a bound on |d arg Δ_h/ds|: e^{-sh} turns at h, the beam's e^{±iλ} at dλ/d|s|
        return h + 0.5 / np.sqrt(w0 * np.maximum(np.abs(s), w0))

    edge = re_min
    for attempt in range(3):  # an edge through a root: move it by a hair
        try:
            count = winding_rectangle(logf, edge, sig_r, -omega_max, omega_max, rate=rate)
            break
        except ValueError:
            if attempt == 2:
                raise
            edge = re_min + (1e-7 * (attempt + 1)) * max(abs(re_min), 1.0)
    if count > MAX_BOX_ROOTS:
        raise ValueError(
            f"the box holds {count} roots, more than {MAX_BOX_ROOTS}: use a smaller omega_max or a larger re_min"
        )
    known = np.asarray(known, dtype=complex)
    known = known[(known.real > edge) & (np.abs(known.imag) < omega_max)]

    def inside(z):
        return (z.real > edge) & (z.real < sig_r) & (np.abs(z.imag) < omega_max)

    pool = np.zeros(0, dtype=complex)
    base = np.concatenate([np.asarray(undelayed, dtype=complex), _chain_seeds(model, law, h, omega_max, edge, sig_r)])
    rect = (edge, sig_r, omega_max)
    found = pool
    for level in range(4):
        if level < 2:  # plain Newton from every seed at once: the base seeds, then a lattice over the box
            g = np.concatenate([base, _lattice(edge, sig_r, omega_max, h, 0)]) if level else base
            g = g[g.imag >= 0]
            r, ok = newton(logf, g)
            new = distinct(r[ok])
        else:  # then where the count says roots are missing: cells of the box, each counted and searched
            new = _fill_deficits(logf, rect, found, level - 2, rate)
        new = new[_inside(new, rect)]
        pool = distinct(np.concatenate([pool, new.real + 1j * np.abs(new.imag)]))
        found = with_conjugates(with_multiplicity(logf, pool, conjugates=True))
        found = found[_inside(found, rect)]
        if found.size == count:
            allr = np.concatenate([found, known])
            return allr[np.lexsort((-allr.imag, allr.real))][::-1]
    raise RuntimeError(
        f"PDE delayed loop (h = {h:.6g} s): the argument principle counts {count} roots in the box "
        f"[{edge:.6g}, {sig_r:.6g}] x [-{omega_max:.6g}, {omega_max:.6g}], Newton found {found.size}"
    )


def _inside(z, rect):
    edge, sig_r, omega_max = rect
    return (z.real > edge) & (z.real < sig_r) & (np.abs(z.imag) < omega_max)


def _count(logf, x0, x1, y0, y1, rate):
    """Roots in a cell (None where an edge passes through a root: the cell is then searched anyway)."""
    try:
        return winding_rectangle(logf, x0, x1, y0, y1, n_start=512, rate=rate)
    except ValueError:
        return None


def _fill_deficits(logf, rect, found, refine: int, rate):
    """New roots from the cells of the box whose count exceeds the roots found in them.

    The box is cut into 8 columns in Re s; a deficient cell is halved along its longer side (at
    0.5137 of it, so the real axis is never an edge) and each half counted, down to cells whose
    height is at most twice their width (or 12 halvings); in each deficient leaf Newton runs from a
    local lattice (10 × 10, doubled with ``refine``) on Δ_h deflated by the roots found near it.
    Cells in the lower half plane are skipped (their roots are the conjugates of the upper ones).
    """
    edge, sig_r, omega_max = rect
    xs = edge + (sig_r - edge) * (np.linspace(0.0, 1.0, 9) + 1e-3 * np.sin(np.arange(9.0)))  # off-grid edges
    xs[0], xs[-1] = edge, sig_r
    k = 10 * 2**refine
    out: list = []

    def search(x0, x1, y0, y1, depth, n=None):
        if y1 <= 0.0:
            return
        have = found[(found.real > x0) & (found.real < x1) & (found.imag > y0) & (found.imag < y1)]
        m = _count(logf, x0, x1, y0, y1, rate) if n is None else n
        if m is not None and m <= have.size:
            return
        w, hgt = x1 - x0, y1 - y0
        if depth < 12 and hgt > 2 * w:
            ym = y0 + 0.5137 * hgt
            search(x0, x1, y0, ym, depth + 1)
            search(x0, x1, ym, y1, depth + 1)
            return
        if depth < 12 and w > 2 * hgt:
            xm = x0 + 0.5137 * w
            search(x0, xm, y0, y1, depth + 1)
            search(xm, x1, y0, y1, depth + 1)
            return
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        near = found[(np.abs(found.real - cx) < w) & (np.abs(found.imag - cy) < hgt)]
        gx = np.linspace(x0, x1, k + 2)[1:-1]
        gy = np.linspace(max(y0, 0.0), y1, k + 2)[1:-1]
        g = (gx[None, :] + 1j * gy[:, None]).ravel()
        g = np.concatenate([g, gx.astype(complex)]) if y0 < 0.0 < y1 else g
        r, ok = newton(_deflate(logf, near) if near.size else logf, g)
        out.append(r[ok])

    for x0, x1 in itertools.pairwise(xs):
        search(x0, x1, -omega_max, omega_max, 0)
    return distinct(np.concatenate(out)) if out else np.zeros(0, dtype=complex)


def _deflate(logf, roots):
    """Log of f(s)/Π(s − r) over ``roots`` (with their multiplicities), vectorized."""
    roots = np.asarray(roots, dtype=complex)

    def defl(s):
        s = np.atleast_1d(s)
        with np.errstate(divide="ignore", invalid="ignore"):
            return logf(s) - np.log(s[:, None] - roots[None, :]).sum(axis=1)

    return defl


def no_margin(mechanism: str, max_real: float, gain=math.inf) -> DelayMargin:
    """The DelayMargin of a loop that no delay h > 0 leaves stable."""
    return DelayMargin(0.0, math.inf, mechanism, (), gain, (0.0, 0.0), 0, 0.0, max_real)


def _resonances(model, omega_top):
    """(ω_k, a_k): the open-loop resonances below ``omega_top`` [rad/s] and their decay rates: the
    damped roots where the circle count allows (|s| < 0.3/c), above that the undamped frequencies
    with a_k = cω_k²/2 + μ/(2ρ) (stiffness- and mass-proportional damping; B adds little up there).
    """
    p = model.p
    w_und = []
    n = 8
    while True:
        w_und = model.natural_frequencies(n)
        if w_und[-1] >= omega_top or n >= 4096:
            break
        n *= 2
    w_und = w_und[w_und < omega_top]
    a_und = p.kelvin_voigt * w_und**2 / 2 + p.viscous / (2 * p.rho)
    lim = 0.3 / p.kelvin_voigt if p.kelvin_voigt else math.inf
    n_low = int(np.sum(w_und < min(lim, omega_top)))
    low = np.zeros(0, dtype=complex)
    if n_low:
        try:
            low = model.poles(min(2 * n_low + 2, 400))
        except (ValueError, RuntimeError):
            low = np.zeros(0, dtype=complex)
    low = low[low.imag > 0]
    w = np.concatenate([low.imag, w_und[len(low) :]])
    a = np.concatenate([-low.real, a_und[len(low) :]])
    return w, np.maximum(a, 1e-12 * w)


def _grid(model, omega_hi, res_w, res_a):
    """The scan's frequencies: 400 per decade from 1e-3 ω0 to ``omega_hi``, 96 per period π of the
    undamped wavenumber λ = sqrt(ω/ω0) up to the last resonance, and around every resonance
    ω_k ± a_k t, t log-spaced from 1e-3 to 1e3 (30 per side).
    """
    w0 = model.p.omega0
    base = np.geomspace(1e-3 * w0, omega_hi, int(400 * math.log10(omega_hi / (1e-3 * w0))) + 2)
    top = res_w.max() if res_w.size else w0
    lam = np.arange(0.05, math.sqrt(1.5 * top / w0), np.pi / 96)
    t = np.geomspace(1e-3, 1e3, 30)
    local = (res_w[:, None] + res_a[:, None] * np.concatenate([-t, [0.0], t])[None, :]).ravel()
    g = np.concatenate([base, w0 * lam**2, res_w, local])
    g = np.unique(g[(g > 0) & (g <= omega_hi)])
    return g


def _mu(model, law, w):
    out = np.empty((w.size, 2), dtype=complex)
    for i in range(0, w.size, 4096):
        out[i : i + 4096] = np.linalg.eigvals(loop_gain(model, law, 1j * w[i : i + 4096]))
    return out


def _crossing_list(model, law, w, mu):
    """The crossings |μ| = 1 between grid points: sign changes of Π tanh ln|μ_k|
    (:func:`~flexmodal.margins.crossing_function`), refined by Brent's method, as Crossing records.
    """
    fv = crossing_function(mu)

    def f(x):
        return float(crossing_function(_mu(model, law, np.array([x])))[0])

    out = []
    for i in np.flatnonzero(np.sign(fv[:-1]) * np.sign(fv[1:]) < 0):
        x = brentq(f, w[i], w[i + 1], xtol=1e-14 * w[i], rtol=1e-15)
        m2 = _mu(model, law, np.array([x * (1 - 1e-7), x, x * (1 + 1e-7)]))
        k = int(np.argmin(np.abs(np.log(np.abs(m2[1])))))
        m = m2[1, k]
        # the same eigenvalue at both sides: the one nearest in the complex plane
        lo = m2[0, np.argmin(np.abs(m2[0] - m))]
        hi = m2[2, np.argmin(np.abs(m2[2] - m))]
        destab = abs(hi) < abs(lo)  # |mu| decreasing through 1: the root enters Re s > 0
        h0 = (np.angle(m) % (2 * np.pi)) / x
        out.append(Crossing(float(x), float(h0), float(2 * np.pi / x), bool(destab), complex(m)))
    return out


def _tail(w, mu, omega_hi):
    """(value, slope) of max_k ln|μ_k| at ω_hi and its slope in ln ω, fitted over the top decade."""
    sel = w >= omega_hi / 10
    y = np.max(np.log(np.abs(mu[sel])), axis=1)
    x = np.log(w[sel])
    b, a = np.polyfit(x, y, 1)
    return float(a + b * math.log(omega_hi)), float(b)


def delay_margin(model, controller, theta_d: float = 0.5, omega_hi=None) -> DelayMargin:
    """The delay margin of ``controller`` on the PDE ``model`` (:meth:`PDEModel.delay_margin`,
    docs/spillover.md §10).
    """
    law, hidden = linearize(controller, model.p, theta_d).minimal()
    poles0 = _lowest(model, controller, theta_d)
    if poles0 is None:
        raise ValueError("delay_margin: the undelayed loop's lowest roots could not be counted (see closed_loop_poles)")
    # a hidden mode of the law exactly at 0 (AdaptiveBoundary's neutral estimate) is no instability
    for _ in range(int(np.sum(np.asarray(hidden) == 0))):
        poles0 = np.delete(poles0, np.flatnonzero(poles0 == 0)[:1])
    return _margin(model, law, poles0, omega_hi)


def _lowest(model, controller, theta_d):
    """The undelayed loop's lowest roots (:meth:`PDEModel.countable_poles`, up to 40), or None."""
    try:
        return model.countable_poles(controller, 40, theta_d)
    except (ValueError, RuntimeError):
        return None


def box_poles(model, controller, theta_d, delay, box, max_poles):
    """:meth:`PDEModel.closed_loop_poles` with a box (and a delay)."""
    re_min, omega_max = box
    corner = abs(complex(re_min, omega_max))
    if not delay:
        n = 20
        while True:
            r = model.closed_loop_poles(controller, n, theta_d)
            if np.abs(r).max() > corner or n == max_poles:
                break
            n = min(2 * n, max_poles)
        if np.abs(r).max() <= corner:
            raise ValueError(f"box: more than {max_poles} roots lie within |s| <= {corner:.6g}; use a smaller box")
        r = r[(r.real > re_min) & (np.abs(r.imag) < omega_max)]
        return r[np.lexsort((-r.imag, r.real))][::-1]
    law, hidden = linearize(controller, model.p, theta_d).minimal()
    undelayed = _lowest(model, controller, theta_d)
    return box_roots(model, law, delay, box, np.zeros(0, dtype=complex) if undelayed is None else undelayed, hidden)


def _margin(model, law, poles0, omega_hi=None) -> DelayMargin:
    """The delay margin of the loop with the LinearizedLaw ``law``; ``poles0`` the undelayed loop's
    lowest roots (stable: max Re < 0).
    """
    p = model.p
    mr = float(np.max(poles0.real)) if poles0.size else -math.inf
    if not mr < 0:
        raise ValueError(
            f"the undelayed PDE loop is not stable (max Re lambda = {mr:.4g} 1/s); a delay margin needs a "
            "stable loop at h = 0"
        )
    if not law.signals:
        return DelayMargin(
            math.inf, math.nan, "the law reads no signal: no loop to delay", (), 0.0, (0.0, 0.0), 0, 0.0, mr
        )
    if p.kelvin_voigt == 0.0 and p.viscous == 0.0:
        return no_margin(
            "no material damping (kelvin_voigt = viscous = 0): the beam's resonances s = i omega_k approach the "
            "imaginary axis without bound, L(i omega) has a pole at each, so |mu| = 1 is crossed next to every "
            "resonance, at delays h <= 2 pi/omega_k -> 0: roots enter Re s > 0 for every delay h > 0 "
            "(Datko 1988)",
            mr,
        )
    if omega_hi is None:
        omega_hi = max(1e8, 1e5 / p.kelvin_voigt) if p.kelvin_voigt else 1e7
    res_w, res_a = _resonances(model, min(omega_hi, 2.0 / p.kelvin_voigt if p.kelvin_voigt else 1e6))
    w = _grid(model, omega_hi, res_w, res_a)
    mu = _mu(model, law, w)
    top, slope = _tail(w, mu, omega_hi)
    crossings = _crossing_list(model, law, w, mu)
    rng = (float(w[0]), float(w[-1]))
    common: dict[str, Any] = dict(omega_range=rng, n_frequencies=int(w.size), accuracy=0.0, max_real_undelayed=mr)
    if top >= -1e-3:
        return DelayMargin(
            0.0,
            math.inf,
            f"high-frequency chain: max |mu(i omega)| = {math.exp(top):.4g} >= 1 at the top of the scan "
            f"(omega = {omega_hi:.3g} rad/s), growing like omega^{slope:.3g} over its top decade: the roots of "
            "exp(s h) = mu(s) there have Re s = ln|mu|/h > 0, for every delay h > 0 (a neutral loop whose "
            "high-frequency gain is not contractive; Logemann, Rebarber & Weiss 1996)",
            tuple(crossings),
            math.exp(top),
            **common,
        )
    if not crossings:
        return DelayMargin(
            math.inf,
            math.nan,
            f"no crossing of |mu| = 1 on [{rng[0]:.3g}, {rng[1]:.3g}] rad/s and |mu| = {math.exp(top):.3g} < 1 "
            f"at its top, falling like omega^{slope:.3g}: stable for every delay",
            (),
            math.exp(top),
            **common,
        )
    note = f"; above the scan (to {rng[1]:.3g} rad/s) |mu| <= {math.exp(top):.3g}, falling like omega^{slope:.3g}"
    return first_crossing_margin(crossings, "PDE", note, gain_at_infinity=math.exp(top), **common)


def check_box(box, delay):
    """(re_min, omega_max) of a box argument, checked (ValueError naming it)."""
    if box is None:
        raise ValueError(
            f"closed_loop_poles with delay = {delay:g} s needs box=(re_min, omega_max): a delayed loop has "
            "root chains far to the left, so the n smallest are no useful set"
        )
    try:
        re_min, omega_max = box
    except (TypeError, ValueError):
        raise ValueError(f"box must be (re_min, omega_max), got {box!r}") from None
    re_min = check_finite("box re_min", re_min)
    omega_max = check_range("box omega_max", omega_max, 0.0, 1e9, lo_open=True)
    return re_min, omega_max
