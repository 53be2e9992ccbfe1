r"""Exponential dense output of a sequence of ETDRK4 steps, vectorized over steps
(docs/simulation.md §3, "Dense output").

Inside step :math:`k` (start :math:`t_k`, size :math:`h_k`, modal state :math:`w_k`, forcing
:math:`g(s) = a_0 + a_1 s + a_2 s^2` with :math:`a_j = \beta_j / h_k^j`) every mode solves
:math:`\dot w = \lambda w + g(s)` exactly:

* :math:`|h_k\lambda| \ge 0.1`: the polynomial particular solution plus a free exponential,
  :math:`w(s) = q(s) + e^{s\lambda}(w_k - q_0)`, :math:`q_2 = -a_2/\lambda`,
  :math:`q_1 = (2q_2 - a_1)/\lambda`, :math:`q_0 = (q_1 - a_0)/\lambda` (cancellation at most
  :math:`\epsilon/|h\lambda|^3 \approx 2\cdot10^{-13}` relative);
* :math:`|h_k\lambda| < 0.1` (the controller states, :math:`\lambda = 0`, among them): the Taylor
  polynomial :math:`w(s) = \sum_{m \le 12} \gamma_m s^m`,
  :math:`\gamma_m = [\lambda^m w_k + \lambda^{m-1}a_0 + \lambda^{m-2}a_1 + 2\lambda^{m-3}a_2]/m!`
  (negative powers left out; remainder below :math:`0.1^{13}/13! \approx 2\cdot10^{-23}`).

An output row :math:`y = \mathrm{Re}(C w)` is then, on the points of step :math:`k`, a polynomial
in :math:`s` plus :math:`\mathrm{Re}\sum_i C_i e^{s\lambda_i}\tilde w_{k,i}`. On a uniform output
grid the points of a step are :math:`s = \bar s_k + m\,\delta`, so both parts are products of one
table (powers of :math:`e^{\delta\lambda}`, powers of :math:`m\delta`) with per-step
coefficients: steps with up to :math:`2^b` points are evaluated together in one matrix product
(a few products per run, whatever the number of steps). The steps without a slow mode (most
points of a run: its long steps) are evaluated apart, with the polynomial of degree 2 instead of
12. Other grids use one segment per point.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

__all__ = ["DEGREE", "SLOW", "dense_output"]

#: |h lambda| below which a mode is evaluated by its Taylor polynomial.
SLOW = 0.1
#: Degree of that polynomial.
DEGREE = 12

_FACT = np.array([math.factorial(m) for m in range(DEGREE + 1)], dtype=float)
_BINOM = np.array([[math.comb(l, d) for l in range(DEGREE + 1)] for d in range(DEGREE + 1)], dtype=float)
_CHUNK = 1 << 20
_LONG = 1024  # longest piece (points)
_LMD = np.clip(np.arange(DEGREE + 1)[None, :] - np.arange(DEGREE + 1)[:, None], 0, None)  # l - d
_UPPER = (np.arange(DEGREE + 1)[None, :] >= np.arange(DEGREE + 1)[:, None])[
    None
]  # l >= d  # complex entries per block of the per-segment coefficient arrays


def _segments(t_out, t0):
    """Split sorted output times into runs of equally spaced points inside one step:
    (step index, first point index, count, spacing).
    """
    K = len(t0)
    k = np.clip(np.searchsorted(t0, t_out, side="right") - 1, 0, K - 1)
    n = len(t_out)
    if n > 2:
        delta = (t_out[-1] - t_out[0]) / (n - 1)
        if delta > 0 and np.max(np.abs(np.diff(t_out) - delta)) <= 1e-9 * delta:
            first = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
            count = np.diff(np.r_[first, n])
            return k[first], first, count, delta
    return k, np.arange(n), np.ones(n, dtype=int), 0.0


def _powers(x, m):
    """x**j for j < m, rows j (x a vector; repeated doubling)."""
    out = np.empty((m, len(x)), dtype=x.dtype)
    out[0] = 1.0
    if m > 1:
        out[1] = x
    j = 2
    while j < m:
        c = min(j, m - j)
        out[j : j + c] = out[:c] * (out[j - 1] * x)  # x^(j + i) = x^i x^j
        j += c
    return out


def dense_output(lam, C, t0, h, W, B0, B1, B2, t_out):
    r"""Rows :math:`\mathrm{Re}(C\,w(t))` at the sorted times ``t_out``.

    Parameters
    ----------
    lam : complex array (n,)
        Eigenvalues of the modes kept (sorted by modulus).
    C : complex array (rows, n)
        Output rows on those modes (conjugate weights included).
    t0, h : arrays (K,)
        Start and size of each step.
    W, B0, B1, B2 : complex arrays (K, n)
        State at the start of each step and its forcing coefficients
        :math:`\beta_j = B_m c_j`.
    t_out : array
        Sorted times within the run.

    Returns
    -------
    array (len(t_out), rows)
    """
    t_out = np.asarray(t_out, dtype=float)
    rows = C.shape[0]
    out = np.zeros((len(t_out), rows))
    if len(t_out) == 0 or rows == 0:
        return out
    ks, first, count, delta = _segments(t_out, t0)
    n = len(lam)
    n_slow = np.searchsorted(np.abs(lam), SLOW / h[ks], side="left")  # lam sorted by modulus
    ns_max, ns_min = int(n_slow.max()), int(n_slow.min())
    lf = lam[ns_min:]
    lf_safe = np.where(lf == 0, 1.0, lf)
    Cf, Cs = C[:, ns_min:], C[:, :ns_max].T
    lp = _powers(lam[:ns_max], DEGREE + 1)  # lambda^m, rows m
    # pieces of at most _LONG points: powers of e^{delta lambda} below _LONG, and of
    # e^{_LONG delta lambda} for the offsets beyond (real and imaginary parts contiguous for BLAS)
    long = min(_LONG, 1 << (int(count.max()).bit_length() - 1))
    top = long.bit_length()
    if delta > 0:
        PW = _powers(np.exp(delta * lf), long)
        PWhi = _powers(np.exp(long * delta * lf), int(count.max()) // long + 1)
    else:
        PW, PWhi = np.ones((1, len(lf)), complex), np.ones((1, len(lf)), complex)
    PWr, PWi = np.ascontiguousarray(PW.real), np.ascontiguousarray(PW.imag)
    Cfr, Cfi = np.ascontiguousarray(Cf.real.T), np.ascontiguousarray(Cf.imag.T)
    VM = _powers(np.arange(long, dtype=float) * delta, DEGREE + 1).T
    # few points a step and many rows (the frames, the full state): the modal state at each point
    # and one product with C; otherwise the per-step coefficients of each row (module docstring)
    pointwise = len(t_out) < 0.6 * rows * len(ks)
    chunks: list  # of slices or of index arrays into the steps
    if pointwise:  # chunks of segments holding at most _CHUNK / n points (one segment at least)
        csum = np.cumsum(count)
        cuts = [0]
        while cuts[-1] < len(ks):
            j = int(np.searchsorted(csum, (csum[cuts[-1] - 1] if cuts[-1] else 0) + _CHUNK // n, side="right"))
            cuts.append(max(j, cuts[-1] + 1))
        chunks = [slice(a, b) for a, b in itertools.pairwise(cuts)]
    else:  # the segments with slow modes apart: the others need the quadratic only
        per = max(1, _CHUNK // max(1, n * max(rows, DEGREE + 1)))
        chunks = [
            c[a : a + per]
            for c in (np.flatnonzero(n_slow > 0), np.flatnonzero(n_slow == 0))
            for a in range(0, len(c), per)
        ]
    for seg in chunks:
        k, hk, nsl, f0 = ks[seg], h[ks[seg]][:, None], n_slow[seg], first[seg]
        lo, hi = int(nsl.min()), int(nsl.max())  # this chunk's fast modes start at lo, slow end at hi
        o = lo - ns_min
        s0 = t_out[f0] - t0[k]
        w, a0, a1, a2 = W[k], B0[k], B1[k] / hk, B2[k] / hk**2
        # fast modes: particular solution q and the free part (w - q0) e^{s0 lambda}
        lc, lcs = lf[o:], lf_safe[o:]
        q2 = -a2[:, lo:] / lcs
        q1 = (2.0 * q2 - a1[:, lo:]) / lcs
        q0 = (q1 - a0[:, lo:]) / lcs
        fast = np.arange(lo, n)[None, :] >= nsl[:, None]
        free = np.where(fast, (w[:, lo:] - q0) * np.exp(s0[:, None] * lc), 0.0)
        slow = np.arange(hi)[None, :] < nsl[:, None]
        sw, c0, c1, c2 = (np.where(slow, x[:, :hi], 0.0) for x in (w, a0, a1, a2))
        gam = []  # slow modes: Taylor coefficients gamma_m
        for m in range(DEGREE + 1 if hi else 0):
            g = lp[m, :hi] * sw
            if m >= 1:
                g = g + lp[m - 1, :hi] * c0
            if m >= 2:
                g = g + lp[m - 2, :hi] * c1
            if m >= 3:
                g = g + 2.0 * lp[m - 3, :hi] * c2
            gam.append(g / _FACT[m])
        if pointwise:
            qf = [np.where(fast, q, 0.0) for q in (q0, q1, q2)]
        else:
            deg = DEGREE if gam else 2
            coef = np.zeros((len(k), deg + 1, rows))  # polynomial in s (from the step's start)
            for j, q in enumerate((q0, q1, q2)):
                coef[:, j] = (np.where(fast, q, 0.0) @ Cf[:, o:].T).real
            for m, g in enumerate(gam):
                coef[:, m] += (g @ Cs[:hi]).real
        cnt = count[seg]
        # each segment cut into pieces: as many of _LONG points as fit, then the binary digits of
        # the rest; the pieces of one size are evaluated together, without padding
        n_long = cnt // long
        rest = cnt - n_long * long
        groups = []
        if n_long.any():
            sel = np.repeat(np.arange(len(cnt)), n_long)
            off = (np.arange(len(sel)) - np.repeat(np.cumsum(n_long) - n_long, n_long)) * long
            groups.append((long, sel, off))
        for b in range(top - 1, -1, -1):
            M = 1 << b
            if M >= long:
                continue
            sel = np.flatnonzero((rest >> b) & 1)
            if len(sel):
                groups.append((M, sel, n_long[sel] * long + ((rest[sel] >> (b + 1)) << (b + 1))))
        nf = len(lc)
        for M, sel, off in groups:
            start = f0[sel] + off
            S = len(sel)
            fr = free[sel]
            if delta > 0:  # the free part at the piece's start: e^{off delta lambda} from the tables
                fr = fr * PW[off % long, o:] * PWhi[off // long, o:]
            if pointwise:  # the modal state at every point of the pieces, then one product with C
                sp = ((t_out[start] - t0[k[sel]])[None, :] + (np.arange(M) * delta)[:, None])[:, :, None]
                V = PW[:M, None, o:] * fr[None] + (qf[0][sel] + sp * (qf[1][sel] + sp * qf[2][sel]))
                V = V.reshape(M * S, nf)
                Y = np.ascontiguousarray(V.real) @ Cfr[o:] - np.ascontiguousarray(V.imag) @ Cfi[o:]
                if gam:
                    vs = gam[-1][sel][None]
                    for g in gam[-2::-1]:  # Horner in the time since the step's start
                        vs = vs * sp + g[sel][None]
                    Y += (vs.reshape(M * S, hi) @ Cs[:hi]).real
                out[start[None, :] + np.arange(M)[:, None]] = Y.reshape(M, S, rows)
                continue
            # the polynomial re-centred at the piece's start: c'_d = sum_l binom(l, d) s^(l-d) c_l
            d1 = deg + 1
            spT = _powers(t_out[start] - t0[k[sel]], d1).T  # (S, deg + 1)
            cpoly = np.matmul(
                np.where(_UPPER[:, :d1, :d1], _BINOM[None, :d1, :d1] * spT[:, _LMD[:d1, :d1]], 0.0), coef[sel]
            )
            Y = (VM[:M, :d1] @ cpoly.transpose(1, 0, 2).reshape(d1, S * rows)).reshape(M, S, rows)
            if M >= rows:  # (powers) @ (free parts times C): the smaller elementwise product
                frr, fri = fr.real.T[:, :, None], fr.imag.T[:, :, None]
                Xr = (frr * Cfr[o:, None, :] - fri * Cfi[o:, None, :]).reshape(nf, S * rows)
                Xi = (frr * Cfi[o:, None, :] + fri * Cfr[o:, None, :]).reshape(nf, S * rows)
                Y += (PWr[:M, o:] @ Xr - PWi[:M, o:] @ Xi).reshape(M, S, rows)
            else:  # (powers times free parts) @ C
                G = (PW[:M, None, o:] * fr[None, :, :]).reshape(M * S, nf)
                Y += (np.ascontiguousarray(G.real) @ Cfr[o:] - np.ascontiguousarray(G.imag) @ Cfi[o:]).reshape(
                    M, S, rows
                )
            out[start[None, :] + np.arange(M)[:, None]] = Y
    return out
