"""Result types and shared algebra of delay margins, for the ODE models (``flexmodal.analysis.delay``)
and the PDE (``flexmodal.pde.delayed``); docs/spillover.md §9-§10.

A delay h on both law outputs gives the characteristic equation det(I − e^{−sh}L(s)) = 0 with the
2×2 loop transfer L = K G; on s = iω a root needs an eigenvalue μ of L(iω) with |μ| = 1
(:func:`eig2`, :func:`crossing_function`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Crossing", "DelayMargin", "crossing_function", "eig2", "first_crossing_margin"]


@dataclass(frozen=True)
class Crossing:
    """One frequency where an eigenvalue μ of L(iω) has |μ| = 1.

    Attributes
    ----------
    omega : float
        [rad/s].
    delay : float
        Smallest h >= 0 with a root at iω [s]; the next ones are ``delay + j * period``.
    period : float
        2π/ω [s].
    destabilizing : bool
        Whether the root moves into Re s > 0 as h grows (|μ| decreasing through 1).
    mu : complex
    """

    omega: float
    delay: float
    period: float
    destabilizing: bool
    mu: complex


@dataclass(frozen=True)
class DelayMargin:
    """Result of a delay-margin analysis (``analysis.delay_margin``, ``PDEModel.delay_margin``).

    Attributes
    ----------
    delay : float
        The largest h [s] such that every delay in [0, h) keeps the loop's roots in Re s < 0;
        ``inf`` when no crossing exists (stable for every delay), 0.0 for the high-frequency
        mechanisms.
    omega : float
        The crossing frequency that sets it [rad/s] (``inf`` for the high-frequency mechanisms,
        NaN when there is no crossing).
    mechanism : str
        A sentence: the finite-frequency crossing or the high-frequency reason.
    crossings : tuple of Crossing
        Every crossing found, by frequency.
    gain_at_infinity : float
        Spectral radius of L(∞) (``inf`` for a loop that grows like s).
    omega_range : tuple
        The scanned (ω_lo, ω_hi) [rad/s]; (0, 0) when the high-frequency limit decides.
    n_frequencies : int
        Size of the frequency grid.
    accuracy : float
        Largest relative difference of the modal G(iω) against direct solves at test frequencies
        (0.0 on the PDE, whose responses are evaluated exactly).
    max_real_undelayed : float
        max Re λ of the loop at h = 0 [1/s].
    unresolved : tuple of float
        Resonances [rad/s] whose residue in L and damping are both below the round-off of the
        plant's eigenvalues (:attr:`Loop.eigenvalue_noise`): a root stays within that of the axis
        and its crossing, if any, is not resolved; the margin is that of the other modes.
    """

    delay: float
    omega: float
    mechanism: str
    crossings: tuple
    gain_at_infinity: float
    omega_range: tuple
    n_frequencies: int
    accuracy: float
    max_real_undelayed: float
    unresolved: tuple = ()


def eig2(L, dL=None):
    """Both eigenvalues of 2×2 matrices (…, 2, 2), the larger by the quadratic formula and the
    smaller as det/larger (no cancellation next to a resonance); with dL also their derivatives.
    """
    tr = L[..., 0, 0] + L[..., 1, 1]
    det = L[..., 0, 0] * L[..., 1, 1] - L[..., 0, 1] * L[..., 1, 0]
    r = np.sqrt(tr * tr / 4 - det)
    sgn = np.where(np.abs(tr / 2 + r) >= np.abs(tr / 2 - r), 1.0, -1.0)
    big = tr / 2 + sgn * r
    with np.errstate(divide="ignore", invalid="ignore"):
        small = np.where(big != 0, det / np.where(big != 0, big, 1.0), 0.0)
        mu = np.stack([big, small], axis=-1)
        if dL is None:
            return mu
        dtr = dL[..., 0, 0] + dL[..., 1, 1]
        ddet = dL[..., 0, 0] * L[..., 1, 1] + L[..., 0, 0] * dL[..., 1, 1] - dL[..., 0, 1] * L[..., 1, 0]
        ddet = ddet - L[..., 0, 1] * dL[..., 1, 0]
        dbig = dtr / 2 + sgn * (tr * dtr / 2 - ddet) / (2 * r)
        dsmall = np.where(big != 0, (ddet * big - det * dbig) / np.where(big != 0, big, 1.0) ** 2, 0.0)
    return mu, np.stack([dbig, dsmall], axis=-1)


def crossing_function(mu, dmu=None):
    """prod_k tanh(ln|mu_k|) = prod_k (|mu_k|² - 1)/(|mu_k|² + 1): zero iff some |mu_k| = 1;
    with dmu = dmu/dω also df/dω (NaN where the two eigenvalues meet).
    """
    a = np.abs(mu) ** 2
    with np.errstate(over="ignore", invalid="ignore"):
        t = np.where(np.isfinite(a), (a - 1.0) / (a + 1.0), 1.0)
        if dmu is None:
            return np.prod(t, axis=-1)
        dt = np.where(np.isfinite(a), 4.0 * np.real(np.conj(mu) * dmu) / (a + 1.0) ** 2, 0.0)
    return np.prod(t, axis=-1), dt[..., 0] * t[..., 1] + t[..., 0] * dt[..., 1]


def first_crossing_margin(crossings, who: str, note: str = "", **fields) -> DelayMargin:
    """The margin of the smallest crossing delay (which must be destabilizing: the undelayed loop
    is stable, so its first crossing moves a root to the right; RuntimeError otherwise, a crossing
    was missed). ``note`` ends the mechanism sentence; ``fields`` are DelayMargin's other fields.
    """
    first = min(crossings, key=lambda c: c.delay)
    if not first.destabilizing:
        raise RuntimeError(
            f"{who}: the first crossing (omega = {first.omega:.6g} rad/s, h = {first.delay:.6g} s) "
            "moves a root to the left although the undelayed loop is stable: a crossing was missed"
        )
    mechanism = (
        f"finite-frequency crossing at omega = {first.omega:.6g} rad/s (|mu| = 1, arg mu = "
        f"{np.angle(first.mu):.4f} rad): a root enters Re s > 0 at h = {first.delay:.6g} s" + note
    )
    return DelayMargin(first.delay, first.omega, mechanism, tuple(crossings), **fields)
