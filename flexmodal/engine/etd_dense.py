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
(a few products per run, whatever the number of steps). Other grids use one segment per point.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["dense_output", "SLOW", "DEGREE"]

#: |h lambda| below which a mode is evaluated by its Taylor polynomial.
SLOW = 0.1
#: Degree of that polynomial.
DEGREE = 12

_FACT = np.array([math.factorial(m) for m in range(DEGREE + 1)], dtype=float)
_BINOM = np.array([[math.comb(l, d) for l in range(DEGREE + 1)] for d in range(DEGREE + 1)], dtype=float)
_CHUNK = 1 << 20
_LMD = np.clip(np.arange(DEGREE + 1)[None, :] - np.arange(DEGREE + 1)[:, None], 0, None)  # l - d
_UPPER = (np.arange(DEGREE + 1)[None, :] >= np.arange(DEGREE + 1)[:, None])[None]  # l >= d  # complex entries per block of the per-segment coefficient arrays


def _segments(t_out, t0):
    """Split sorted output times into runs of equally spaced points inside one step:
    (step index, first point index, count, spacing)."""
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
        out[j:j + c] = out[:c] * (out[j - 1] * x)  # x^(j + i) = x^i x^j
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
    top = int(count.max()).bit_length()
    PW = _powers(np.exp(delta * lam[ns_min:]), int(count.max())) if delta > 0 else np.ones((1, len(lf)), complex)
    VM = _powers(np.arange(1 << (top - 1), dtype=float) * delta, DEGREE + 1).T
    per = max(1, _CHUNK // max(1, n * max(rows, DEGREE + 1)))
    for a in range(0, len(ks), per):
        seg = slice(a, a + per)
        k, hk, nsl, f0 = ks[seg], h[ks[seg]][:, None], n_slow[seg], first[seg]
        s0 = t_out[f0] - t0[k]
        w, a0, a1, a2 = W[k], B0[k], B1[k] / hk, B2[k] / hk**2
        # fast modes: particular solution q and the free part (w - q0) e^{s0 lambda}
        q2 = -a2[:, ns_min:] / lf_safe
        q1 = (2.0 * q2 - a1[:, ns_min:]) / lf_safe
        q0 = (q1 - a0[:, ns_min:]) / lf_safe
        fast = np.arange(ns_min, n)[None, :] >= nsl[:, None]
        free = np.where(fast, (w[:, ns_min:] - q0) * np.exp(s0[:, None] * lf), 0.0)
        coef = np.zeros((len(k), DEGREE + 1, rows))  # polynomial in s (from the step's start)
        for j, q in enumerate((q0, q1, q2)):
            coef[:, j] = (np.where(fast, q, 0.0) @ Cf.T).real
        if ns_max:  # slow modes: Taylor coefficients gamma_m
            slow = np.arange(ns_max)[None, :] < nsl[:, None]
            sw, c0, c1, c2 = (np.where(slow, x[:, :ns_max], 0.0) for x in (w, a0, a1, a2))
            for m in range(DEGREE + 1):
                g = lp[m] * sw
                if m >= 1:
                    g = g + lp[m - 1] * c0
                if m >= 2:
                    g = g + lp[m - 2] * c1
                if m >= 3:
                    g = g + 2.0 * lp[m - 3] * c2
                coef[:, m] += (g @ Cs).real / _FACT[m]
        cnt = count[seg]
        # each segment cut into pieces of 2^b points (the binary digits of its count): the
        # pieces of one size are evaluated together, without padding
        for b in range(top):
            M = 1 << b
            sel = np.flatnonzero((cnt >> b) & 1)
            if not len(sel):
                continue
            off = (cnt[sel] >> (b + 1)) << (b + 1)  # the higher pieces come first
            start = f0[sel] + off
            S = len(sel)
            # the polynomial re-centred at the piece's start: c'_d = sum_l binom(l, d) s^(l-d) c_l
            spT = _powers(t_out[start] - t0[k[sel]], DEGREE + 1).T  # (S, DEGREE + 1)
            cpoly = np.matmul(np.where(_UPPER, _BINOM[None] * spT[:, _LMD], 0.0), coef[sel])
            Y = (VM[:M] @ cpoly.transpose(1, 0, 2).reshape(DEGREE + 1, S * rows)).reshape(M, S, rows)
            fr = free[sel] * PW[off] if delta > 0 else free[sel]
            Pf = PW[:M]
            if M >= rows:  # (powers) @ (free parts times C): the smaller elementwise product
                X = (fr.T[:, :, None] * Cf.T[:, None, :]).reshape(len(lf), S * rows)
                Y += (Pf.real @ X.real - Pf.imag @ X.imag).reshape(M, S, rows)
            else:  # (powers times free parts) @ C
                G = (Pf[:, None, :] * fr[None, :, :]).reshape(M * S, len(lf))
                Y += (G.real @ Cf.real.T - G.imag @ Cf.imag.T).reshape(M, S, rows)
            out[start[None, :] + np.arange(M)[:, None]] = Y
    return out
