r"""Roots of an entire function given by its logarithm, and their count (docs/model.md §6.3).

The functions here take ``logf(s) -> log f(s)`` (vectorized; the phase may be returned modulo
2π) for an entire function :math:`f`:

* :func:`newton` refines guesses with Newton's method, the derivative from a central difference
  of ratios :math:`f(s\pm h)/f(s) = e^{\log f(s\pm h) - \log f(s)}` (no phase unwrapping);
* :func:`winding_number` counts the zeros inside the circle :math:`|s - c| = R` by the argument
  principle, :math:`N = \frac{1}{2\pi}\oint d\arg f`, sampling the circle until every phase
  increment is below 0.5 rad (bisecting only where needed);
* :func:`ray_seeds` gives starting guesses on rays from the origin along which f is real up to a
  constant phase (sign changes bracket the roots on the ray; minima of |f| flag roots near it).

Every tolerance is relative to |s| (floored at :data:`TINY` for s = 0 only), so roots of any
modulus are resolved alike: a pair at 1e-15 1/s (a hub law with gains of 1e-30) as well as one
at 1e4 1/s.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "REAL_RTOL",
    "TINY",
    "distinct",
    "fan_seeds",
    "gap_radius",
    "newton",
    "newton_distinct",
    "ray_seeds",
    "winding_number",
    "winding_rectangle",
    "with_conjugates",
    "with_multiplicity",
]

#: Floor of |s| in the relative tolerances, reached only at s = 0 exactly.
TINY = 1e-300
#: A root with |Im s| <= REAL_RTOL |s| is real: its conjugate is not resolved apart from it (two
#: roots closer than about sqrt(eps) |s| are one double root in double precision).
REAL_RTOL = 1e-7


def _scale(x):
    return np.maximum(np.abs(x), TINY)


def _deflated(logf, roots):
    """Log of f(s) / prod(s - r) over ``roots`` (NaN where s is one of them: no step there)."""

    def defl(s):
        with np.errstate(divide="ignore", invalid="ignore"):
            return logf(s) - sum(np.log(s - w) for w in roots)

    return defl


def newton(logf, guesses, rtol=1e-12, maxiter=40, mult=1):
    """Newton iteration on f for all guesses at once (step times ``mult``: quadratic convergence
    to a root of that multiplicity).

    Returns
    -------
    roots : numpy.ndarray (complex)
    converged : numpy.ndarray (bool)
        A step fell below rtol |s|, or the last step (after ``maxiter``, round-off jitter) is below
        1e3 rtol |s|; diverged iterations are False. A root at s = 0 exactly converges only where
        f(0) = 0 exactly (e.g. from the seed 0).
    """
    s = np.array(guesses, dtype=complex).ravel()
    done = np.zeros(s.size, dtype=bool)
    ok = np.zeros(s.size, dtype=bool)
    last = np.full(s.size, np.inf)
    for _ in range(maxiter):
        act = np.nonzero(~done)[0]
        if act.size == 0:
            break
        x = s[act]
        h = 1e-6 * _scale(x)
        l0, lp, lm = np.split(logf(np.concatenate([x, x + h, x - h])), 3)
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            dlog = (np.exp(lp - l0) - np.exp(lm - l0)) / (2 * h)  # f'/f
            step = -np.broadcast_to(mult, s.shape)[act] / dlog
        exact = ~np.isfinite(l0.real) & (l0.real < 0)  # f = 0 exactly
        step[exact] = 0.0
        bad = ~np.isfinite(step)
        step[bad] = 0.0
        lim = 0.5 * _scale(x)  # damp wild steps (Newton halves |s| towards a root cluster far inside)
        big = np.abs(step) > lim
        step[big] *= lim[big] / np.abs(step[big])
        s[act] = x + step
        last[act] = np.abs(step) / _scale(x)
        fin = np.abs(step) <= rtol * _scale(x)
        done[act[fin | bad]] = True
        ok[act[fin & ~bad]] = True  # a step of 0 from f'/f = 0 or NaN is no convergence
    ok |= ~done & (last <= 1e3 * rtol)  # ran out of iterations on round-off jitter only
    return s, ok


def newton_distinct(logf, guesses, known=(), rtol=1e-7):
    """Newton from every guess; a guess that lands on a root already found is retried on the
    deflated function f(s)/prod(s - r_k) (over the roots near it), so close or multiple roots are
    all found. ``known`` roots are deflated from the start. Returns the new distinct roots.
    """
    roots = list(np.asarray(known, dtype=complex))
    n_known = len(roots)
    r, ok = newton(logf, guesses)
    for g, z, good in zip(np.ravel(guesses), r, ok, strict=True):
        for _ in range(4):  # at most a four-fold cluster per guess
            if good and all(abs(z - w) > rtol * max(abs(z), abs(w)) for w in roots):
                roots.append(complex(z))
                break
            near = [w for w in roots if abs(w - g) <= 0.05 * abs(g)]
            if not near:  # (also a guess at 0: a multiple root there is counted, not deflated)
                break
            defl = _deflated(logf, near)
            zz, oo = newton(defl, [g * (1 + 1e-5) + 1e-5j * abs(g)])
            z, good = zz[0], bool(oo[0])
    return np.array(roots[n_known:], dtype=complex)


def fan_seeds(logf, r_max: float, decades: int = 160, every: int = 4) -> np.ndarray:
    """Roots of small modulus from a fan of seeds s = r e^{iπ/4}, r e^{3iπ/4}, r = r_max 10^(-k),
    k = 0, every, ..., decades: Newton halves |s| towards a cluster far inside a seed and grows it
    by half from far below, so each root cluster down to r_max 10^(-decades) is reached. Returns
    the distinct converged points (roots, not yet counted).
    """
    r = r_max * 10.0 ** -np.arange(0.0, decades + 1.0, every)
    z, ok = newton(logf, np.concatenate([r * np.exp(0.25j * np.pi), r * np.exp(0.75j * np.pi)]))
    return distinct(z[ok])


def with_multiplicity(logf, roots, conjugates: bool = False):
    """Each distinct root repeated by its multiplicity (winding number on a circle of radius
    1e-3 |z| around it, at most 0.4 times the distance to any other root); multiple roots
    re-refined with the multiplicity-weighted Newton step. Roots with winding number 0 (not roots)
    are dropped, and so are points where f is not resolved on the small circle (4096 samples; a
    Newton "root" on round-off noise).

    ``conjugates=True``: ``roots`` hold one of each conjugate pair, and the conjugate of every
    non-real root (|Im z| > REAL_RTOL |z|) is a root too, which bounds its circle (without it a
    pair near 0 is counted twice).
    """
    roots = np.asarray(roots, dtype=complex)
    mirror = roots[np.abs(roots.imag) > REAL_RTOL * np.abs(roots)].conj() if conjugates else roots[:0]
    out = []
    for i, z in enumerate(roots):
        others = np.concatenate([np.delete(roots, i), mirror])
        others = others[others != z]
        if abs(z) > 0:
            rho = 1e-3 * abs(z)
        else:  # a root at 0 exactly: the nearest other root sets the scale
            nz = np.abs(others[others != 0])
            rho = 1e-3 * nz.min() if nz.size else 1e-3
        if others.size:
            rho = min(rho, 0.4 * np.abs(others - z).min())
        try:  # a simple root needs ~100 samples: a phase that 4096 do not resolve is noise, no root
            m = winding_number(logf, rho, center=z, n_start=64, max_points=4096)
        except ValueError:
            m = 0
        if m > 1:
            zz, ok = newton(logf, [z], mult=m)
            z = zz[0] if ok[0] and abs(zz[0] - z) < rho else z
        out += [z] * max(m, 0)
    return np.array(out, dtype=complex)


def _phases(logf, t, center, radius):
    return logf(center + radius * np.exp(1j * t)).imag


def _wind(phase, t, max_step, max_points, where, hint):
    """Total phase change / 2π of ``phase(t)`` over the sorted samples t, bisecting every interval
    whose increment exceeds ``max_step`` (ValueError if not finite or not resolved).
    """
    ph = phase(t)
    while True:
        if not np.all(np.isfinite(ph)):
            raise ValueError(f"the function vanishes or is not resolved in double precision on {where}; {hint}")
        d = np.angle(np.exp(1j * np.diff(ph)))
        coarse = np.abs(d) > max_step
        if not np.any(coarse):
            return int(np.rint(d.sum() / (2 * np.pi)))
        if t.size > max_points:
            raise ValueError(f"argument principle: phase not resolved with {t.size} points on {where}")
        idx = np.nonzero(coarse)[0]
        tm = 0.5 * (t[idx] + t[idx + 1])
        pm = phase(tm)
        t = np.insert(t, idx + 1, tm)
        ph = np.insert(ph, idx + 1, pm)


def winding_number(logf, radius, center=0.0, n_start=1024, max_step=0.5, max_points=2_000_000):
    """Number of zeros of f inside |s - center| < radius (argument principle).

    Raises
    ------
    ValueError
        If f vanishes on the circle (a root on the contour) or the sampling does not resolve the
        phase within ``max_points`` samples.
    """
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius!r}")
    t = np.linspace(0.0, 2 * np.pi, n_start + 1)
    return _wind(
        lambda tt: _phases(logf, tt, center, radius),
        t,
        max_step,
        max_points,
        f"the circle |s - {center}| = {radius}",
        "choose another radius",
    )


def _side_samples(a, b, n_min, rate):
    """Points t in [0, 1) on the segment a -> b, at least n_min, and dense enough that the phase
    rate bound ``rate(s)`` [rad per unit |ds|] turns by at most 0.25 rad between neighbours.
    """
    if rate is None:
        return np.linspace(0.0, 1.0, n_min, endpoint=False)
    u = np.linspace(0.0, 1.0, 4097)
    dens = rate(a + u * (b - a)) * abs(b - a) / 0.25  # samples per unit u
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(u))])
    n = max(n_min, int(np.ceil(cum[-1])))
    return np.interp(np.arange(n) * cum[-1] / n, cum, u)


def winding_rectangle(
    logf, re_min, re_max, im_min, im_max, n_start=4096, max_step=0.5, max_points=4_000_000, rate=None
):
    """Number of zeros of f inside the rectangle re_min < Re s < re_max, im_min < Im s < im_max
    (argument principle on its boundary, sampled as :func:`winding_number` samples a circle).

    ``n_start`` samples are spread over the perimeter by length (at least 64 per side). The
    bisection only sees phase steps modulo 2π, so the first samples must be dense enough that no
    step exceeds π: ``rate(s)`` (vectorized), a bound on |d arg f/ds|, makes them at most 0.25 rad
    apart (e.g. h + dλ/d|s| for a delayed beam).
    """
    if not (re_max > re_min and im_max > im_min):
        raise ValueError(f"empty rectangle [{re_min}, {re_max}] x [{im_min}, {im_max}]")
    corners = np.array(
        [
            complex(re_min, im_min),
            complex(re_max, im_min),
            complex(re_max, im_max),
            complex(re_min, im_max),
            complex(re_min, im_min),
        ]
    )
    sides = np.abs(np.diff(corners))

    def path(tt):  # t in [0, 4]: side k for t in [k, k + 1]
        k = np.minimum(np.floor(tt).astype(int), 3)
        return corners[k] + (tt - k) * (corners[k + 1] - corners[k])

    n_min = [max(64, int(n_start * sides[k] / sides.sum())) for k in range(4)]
    t = np.concatenate(
        [k + _side_samples(corners[k], corners[k + 1], n_min[k], rate) for k in range(4)] + [np.array([4.0])]
    )
    where = f"the boundary of the rectangle [{re_min:.6g}, {re_max:.6g}] x [{im_min:.6g}, {im_max:.6g}]"
    return _wind(lambda tt: logf(path(tt)).imag, t, max_step, max_points, where, "move an edge")


def with_conjugates(roots, rtol=REAL_RTOL) -> np.ndarray:
    """Upper-half-plane roots -> all roots: real ones (|Im| <= rtol |s|) once, the others with their
    conjugates (in the order given).
    """
    both: list[complex] = []
    for z in roots:
        if abs(z.imag) <= rtol * abs(z):
            both.append(complex(z.real, 0.0))
        else:
            both += [complex(z.real, abs(z.imag)), complex(z.real, -abs(z.imag))]
    return np.array(both, dtype=complex)


def distinct(roots, rtol=1e-7) -> np.ndarray:
    """Drop duplicates (|a - b| <= rtol max(|a|, |b|)), keeping the first occurrence."""
    out: list[complex] = []
    for z in roots:
        if all(abs(z - w) > rtol * max(abs(z), abs(w)) for w in out):
            out.append(z)
    return np.array(out, dtype=complex)


def gap_radius(moduli, n):
    """A radius between the n-th and the next larger distinct modulus (geometric mean; half the next
    one when the n-th is 0), or None.
    """
    m = np.sort(np.asarray(moduli, dtype=float))
    if m.size <= n:
        return None
    lo = m[n - 1]
    nxt = m[n:][m[n:] > lo * (1 + 1e-9)]
    if nxt.size == 0:
        return None
    return float(np.sqrt(lo * nxt[0])) if lo > 0 else 0.5 * float(nxt[0])  # roots at 0: halfway out


def ray_seeds(logf, points) -> np.ndarray:
    r"""Starting guesses for the roots on or near a ray of points s_0, s_1, ... (ordered outwards).

    Where f is real on the ray up to a constant phase (an entire function with real Taylor
    coefficients in :math:`s^2`, on the real or the imaginary axis), a sign change between
    :math:`s_k` and :math:`s_{k+1}` brackets a root: its seed is the linear interpolation
    :math:`s_k + (s_{k+1} - s_k)|f_k|/(|f_k| + |f_{k+1}|)`. A local minimum of
    :math:`\log|f|` without a sign change may be a root off the ray (or a close pair on it): it
    is seeded off the ray by 1e-3 |s_k| on both sides. Points where f = 0 exactly are seeds
    themselves. The seeds are only guesses: the caller refines and counts them.
    """
    s = np.asarray(points, dtype=complex).ravel()
    if s.size < 3:
        raise ValueError(f"ray_seeds needs at least 3 points on the ray, got {s.size}")
    lf = logf(s)
    zero = ~np.isfinite(lf.real) & (lf.real < 0)
    seeds = [s[zero]]
    ok = ~zero
    s, lf = s[ok], lf[ok]
    u = np.exp(1j * (lf.imag - lf.imag[0]))  # the phase relative to the first point: +-1 on the ray
    change = np.nonzero(np.real(u[1:] * np.conj(u[:-1])) < 0)[0]
    t = 1.0 / (1.0 + np.exp(np.clip(lf.real[change + 1] - lf.real[change], -700.0, 700.0)))
    seeds.append(s[change] + t * (s[change + 1] - s[change]))
    a = lf.real
    k = 1 + np.nonzero((a[1:-1] < a[:-2]) & (a[1:-1] < a[2:]))[0]
    k = k[~np.isin(k, change) & ~np.isin(k - 1, change)]
    normal = 1j * (s[k + 1] - s[k - 1]) / np.abs(s[k + 1] - s[k - 1])  # perpendicular to the ray
    off = 1e-3 * np.abs(s[k]) * normal
    seeds += [s[k] + off, s[k] - off]
    return np.concatenate(seeds)
