"""Exact delay margins of the ODE models (flexmodal.analysis.delay), checked against a textbook
formula, the delayed loop's own rightmost roots (a Chebyshev discretization of the delay equation,
built here from the model's matrices) and Newton solves of the characteristic equation.
"""

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.special import lambertw

import flexmodal as fm
from flexmodal.analysis import closed_loop_poles, delay_margin
from flexmodal.analysis.delay import Loop, loop_delay_margin, loop_of, undelayed_matrix
from flexmodal.controllers import build_controller
from flexmodal.controllers.linear import LinearizedLaw, linearize
from flexmodal.specs import build_model

P = fm.PAPER


def _static(gains):
    """A static law K = gains (2 x n_y) on signals s0, s1, ..."""
    g = np.atleast_2d(np.asarray(gains, dtype=float))
    sig = tuple(f"s{j}" for j in range(g.shape[1]))
    return LinearizedLaw(sig, np.zeros((0, 0)), np.zeros((0, len(sig))), np.zeros((2, 0)), g)


def _scalar_loop(a, k, d=0.0):
    """X' = -a x + k u, y = x + d u, u = -y delayed: L(s) = -k/(s + a) - d."""
    return Loop(
        np.array([[-a]]),
        np.array([[k, 0.0]]),
        np.array([[1.0]]),
        np.array([[d, 0.0]]),
        np.zeros((1, 2)),
        _static([[-1.0], [0.0]]),
    )


def _cheb(M):
    x = np.cos(np.pi * np.arange(M + 1) / M)
    c = np.r_[2.0, np.ones(M - 1), 2.0] * (-1.0) ** np.arange(M + 1)
    dX = x[:, None] - x[None, :]
    D = np.outer(c, 1 / c) / (dX + np.eye(M + 1))
    return D - np.diag(D.sum(axis=1)), x


def _delayed_roots(model, law, h, M=30):
    """Rightmost roots of the loop with u(t) = v(t - h), from the Chebyshev discretization of its
    infinitesimal generator (Breda, Maset & Vermiglio) on [-h, 0], written as a delay
    differential-algebraic system in (x, xi, u): x' = Ax + Bu, xi' = A_K xi + B_K(Cx + Du),
    u(t) = C_K xi(t-h) + D_K(C x(t-h) + D u(t-h)) (neutral if D_K D != 0). Only for models that
    measure every signal the law reads.
    """
    fo = model.first_order()
    K = linearize(law, fo.p)
    iy = [fo.index(s) for s in K.signals]
    A, B, C, Dm = fo.A, fo.B[:, :2], fo.C[iy], fo.D[np.ix_(iy, [0, 1])]
    n, nk = A.shape[0], K.n_states
    N = n + nk + 2
    Dc, _ = _cheb(M)
    Z = np.kron(Dc * 2.0 / h, np.eye(N))  # node 0 is theta = 0, node M is theta = -h
    E = np.eye((M + 1) * N)
    Z[:N] = 0.0
    last = M * N
    Z[:n, :n], Z[:n, n + nk : N] = A, B
    Z[n : n + nk, :n], Z[n : n + nk, n : n + nk], Z[n : n + nk, n + nk : N] = K.B @ C, K.A, K.B @ Dm
    Z[n + nk : N, n + nk : N] = -np.eye(2)
    Z[n + nk : N, last : last + n] = K.D @ C
    Z[n + nk : N, last + n : last + n + nk] = K.C
    Z[n + nk : N, last + n + nk : last + N] = K.D @ Dm
    E[n + nk : N] = 0.0
    lam = sla.eig(Z, E, right=False)
    return lam[np.isfinite(lam)]


@pytest.mark.parametrize("a, k", [(1.0, 3.0), (0.5, 2.0), (-0.2, 1.5)])
def test_scalar_first_order_plant_textbook_margin(a, k):
    """X' = -a x - k x(t - h): h* = arccos(-a/k)/sqrt(k^2 - a^2) at omega = sqrt(k^2 - a^2)."""
    r = loop_delay_margin(_scalar_loop(a, k))
    assert r.delay == pytest.approx(math.acos(-a / k) / math.sqrt(k * k - a * a), rel=1e-10)
    assert r.omega == pytest.approx(math.sqrt(k * k - a * a), rel=1e-10)
    assert len(r.crossings) == 1 and r.crossings[0].destabilizing
    assert r.mechanism.startswith("finite-frequency crossing")


def test_scalar_gain_below_one_is_stable_for_every_delay():
    r = loop_delay_margin(_scalar_loop(2.0, 1.0))  # |L(i omega)| <= 1/2
    assert r.delay == math.inf and not r.crossings and "every delay" in r.mechanism


def test_neutral_loop_with_gain_above_one_at_infinity_has_zero_margin():
    """L(s) = -1/(s + 1) - 2: stable at h = 0, L(inf) = -2, so e^{sh} = -2 for every h > 0."""
    loop = _scalar_loop(1.0, 1.0, d=2.0)
    assert max(np.linalg.eigvals(undelayed_matrix(loop)).real) < 0
    r = loop_delay_margin(loop)
    assert r.delay == 0.0 and r.gain_at_infinity == pytest.approx(2.0)
    assert "neutral" in r.mechanism
    # a root in Re s > 0 for a small delay, by Newton from the chain's asymptote
    h = 1e-3
    s = (math.log(2.0) + 1j * 41 * math.pi) / h
    for _ in range(50):
        f = 1 + np.exp(-s * h) * (1 / (s + 1) + 2)
        df = -h * np.exp(-s * h) * (1 / (s + 1) + 2) - np.exp(-s * h) / (s + 1) ** 2
        s -= f / df
    assert abs(1 + np.exp(-s * h) * (1 / (s + 1) + 2)) < 1e-12
    assert s.real > 0.5 * math.log(2.0) / h


def test_unstable_undelayed_loop_is_refused():
    with pytest.raises(ValueError, match="not stable"):
        loop_delay_margin(_scalar_loop(-1.0, 0.5))
    with pytest.raises(ValueError, match="not stable"):
        delay_margin(build_model("fem:4/element", P), build_controller("BoundaryPD"))


CASES = [
    ("fd:6/node", "BoundaryPD", {}),
    ("galerkin:3", "BoundaryPD", {}),
    ("galerkin:3", "BoundaryPDRBF", {}),
    ("fd:6", "BoundaryPD", {"tip_rate_term": False}),  # neutral: shear feedthrough, |L(inf)| = 0.70
]


@pytest.mark.parametrize("spec, name, gains", CASES)
def test_margin_matches_the_delayed_loops_rightmost_roots(spec, name, gains):
    """Stable just below the margin, a root with Re s > 0 just above, and a root at i omega* at h*."""
    model, law = build_model(spec, P), build_controller(name, **gains)
    r = delay_margin(model, law)
    assert 0 < r.delay < math.inf
    below = _delayed_roots(model, law, 0.97 * r.delay)
    above = _delayed_roots(model, law, 1.03 * r.delay)
    at = _delayed_roots(model, law, r.delay)
    assert below.real.max() < 0
    assert above.real.max() > 0
    hit = at[np.argmin(np.abs(at - 1j * r.omega))]
    assert abs(hit - 1j * r.omega) < 1e-6 * r.omega


@pytest.mark.parametrize("spec, name, gains", CASES[:1] + CASES[2:])
def test_undelayed_loop_of_the_pieces_is_the_engines_closed_loop(spec, name, gains):
    model, law = build_model(spec, P), build_controller(name, **gains)
    loop = loop_of(model, law)
    mine = np.concatenate([np.linalg.eigvals(undelayed_matrix(loop)), loop.hidden])
    ref = closed_loop_poles(model, law)
    assert mine.size == ref.size
    scale = np.abs(ref).max()
    for lam in ref:
        assert np.min(np.abs(mine - lam)) < 1e-7 * scale


@pytest.mark.parametrize("spec", ["fd:6", "fem:4"])
def test_rate_term_on_a_force_balance_shear_gives_zero_margin(spec):
    """M l_xxxt(L) with a shear feedthrough: L grows like s, roots in Re s > 0 for every h > 0."""
    model, law = build_model(spec, P), build_controller("BoundaryPD")
    r = delay_margin(model, law)
    assert r.delay == 0.0 and r.gain_at_infinity == math.inf and "advanced type" in r.mechanism
    # independent: Newton on det(I - e^{-sh} K G(s)) with G from direct solves, the rate row s * shear
    fo = model.first_order()
    K = linearize(law, P)
    A, B = fo.A, fo.B[:, :2]
    rows = ["lxxx_L" if s == "lxxx_L_t" else s for s in K.signals]
    C, D = fo.C[[fo.index(s) for s in rows]], fo.D[np.ix_([fo.index(s) for s in rows], [0, 1])]
    j = K.signals.index("lxxx_L_t")
    c = P.m * D[j, 1]  # L ~ m d_s s on F -> F

    def f(s, h):
        G = C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D
        G[j] *= s
        return np.linalg.det(np.eye(2) - np.exp(-s * h) * (K.D @ G))

    for h in (1e-4, 1e-6):
        s = complex(-lambertw(-h / c, 3) / h)
        for _ in range(60):
            ds = 1e-7 * abs(s)
            s -= f(s, h) / ((f(s + ds, h) - f(s - ds, h)) / (2 * ds))
        assert abs(f(s, h)) < 1e-8
        assert s.real > 0


@pytest.mark.parametrize("spec", ["fd:6", "fem:4"])
def test_without_the_rate_term_the_force_balance_loop_is_neutral_with_a_finite_margin(spec):
    model = build_model(spec, P)
    law = build_controller("BoundaryPD", tip_rate_term=False)
    r = delay_margin(model, law)
    fo = model.first_order()
    d_s = fo.D[fo.index("lxxx_L"), 1]
    assert r.gain_at_infinity == pytest.approx(law.k * abs(d_s), rel=1e-6)  # L(inf) = k d_s on F -> F
    assert 0 < r.gain_at_infinity < 1
    assert 0 < r.delay < math.inf


@pytest.mark.parametrize(
    "spec, name, gains",
    [
        ("fd:20/node", "BoundaryPD", {"tip_rate_term": False}),
        ("galerkin:3", "BoundaryPDRBF", {}),  # a pair 1 rad/s apart near 301 rad/s, between two grid points
    ],
)
def test_every_crossing_of_a_dense_scan_is_found(spec, name, gains):
    """The adapted grid finds every sign change a 400 000-point uniform-plus-log scan finds."""
    model, law = build_model(spec, P), build_controller(name, **gains)
    r = delay_margin(model, law)
    loop = loop_of(model, law)
    lo, hi = r.omega_range
    w = np.unique(np.concatenate([np.linspace(lo, hi, 300_000), np.geomspace(lo, hi, 100_000)]))
    L = np.concatenate([loop.transfer(1j * w[i : i + 50_000]) for i in range(0, w.size, 50_000)])
    mu = np.linalg.eigvals(L)
    f = np.prod(np.abs(mu) - 1.0, axis=1)
    dense = w[np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0)]
    found = np.array([c.omega for c in r.crossings])
    assert dense.size >= 4
    for wd in dense:
        assert np.min(np.abs(found - wd)) < 1e-3 * wd
    for c in r.crossings:
        assert 0 <= c.delay < c.period
        mu_c = np.linalg.eigvals(loop.transfer(1j * c.omega)[0])
        assert np.min(np.abs(np.abs(mu_c) - 1.0)) < 1e-8
        # direction: the root enters Re s > 0 where |mu| decreases through 1
        eps = 1e-7 * c.omega
        up = np.linalg.eigvals(loop.transfer(1j * (c.omega + eps))[0])
        dn = np.linalg.eigvals(loop.transfer(1j * (c.omega - eps))[0])
        j_up, j_dn = np.argmin(np.abs(up - c.mu)), np.argmin(np.abs(dn - c.mu))
        assert c.destabilizing == (abs(up[j_up]) < abs(dn[j_dn]))


def test_arguments_are_checked():
    model, law = build_model("fd:6/node", P), build_controller("BoundaryPD")
    pde = delay_margin(fm.pde_model(P), law)  # the PDE answers with its own exact margin
    assert pde.delay == 0.0 and "no material damping" in pde.mechanism
    with pytest.raises(ValueError, match="theta_d"):
        delay_margin(model, law, theta_d=float("nan"))
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="omega_max"):
            delay_margin(model, law, omega_max=bad)
    with pytest.raises(TypeError, match="Controller"):
        delay_margin(model, "BoundaryPD")
    with pytest.raises(TypeError, match="flexmodal system"):
        delay_margin(object(), law)


def test_omega_max_limits_the_scan():
    model, law = build_model("fd:6/node", P), build_controller("BoundaryPD")
    full = delay_margin(model, law)
    part = delay_margin(model, law, omega_max=400.0)
    assert part.omega_range[1] == 400.0
    assert all(c.omega <= 400.0 for c in part.crossings)
    assert part.delay >= full.delay


def test_weakly_coupled_resonances_are_resolved_in_their_own_coordinate():
    """JointPD barely couples the top modes of fd:100/node: their crossings sit 1e-13 to 1e-11
    omega_k from the resonance, where a brute-force zoom in delta = omega - omega_k finds the same
    ones; the modes whose residue is below the round-off level are reported, not used.
    """
    model, law = build_model("fd:100/node", P), build_controller("JointPD")
    r = delay_margin(model, law)
    loop = loop_of(model, law)
    lam = loop.modal()[3]
    assert r.unresolved and "not resolved" in r.mechanism
    assert min(r.unresolved) > 0.5 * max(lam.imag)  # only the top of the spectrum
    found = np.array([c.omega for c in r.crossings])
    resolved = [k for k in np.flatnonzero(lam.imag > 0) if np.min(np.abs(np.array(r.unresolved) - lam[k].imag)) > 1.0]
    zoomed = 0
    for k in sorted(resolved, key=lambda k: -lam[k].imag)[:3]:
        w0 = lam[k].imag
        for sgn in (-1.0, 1.0):
            d = np.sort(sgn * np.geomspace(1e-16 * w0, 1e-6 * w0, 40_000))
            L = loop.transfer(None, False, k, d)
            tr, det = L[:, 0, 0] + L[:, 1, 1], np.linalg.det(L)
            q = np.sqrt(tr * tr / 4 - det)
            big = np.where(np.abs(tr / 2 + q) >= np.abs(tr / 2 - q), tr / 2 + q, tr / 2 - q)  # no cancellation
            f = (np.abs(big) - 1.0) * (np.abs(det / big) - 1.0)
            for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
                zoomed += 1
                assert abs(d[i]) < 1e-10 * w0  # far inside what a plain omega grid resolves
                assert np.min(np.abs(found - (w0 + d[i]))) <= abs(d[i + 1] - d[i]) + 1e-15 * w0
    assert zoomed >= 4
    assert len(r.crossings) >= 2 * (100 - len(r.unresolved)) - 10


@pytest.mark.slow
def test_fd100_margin_by_newton_continuation_of_the_delayed_root():
    """The 6.7e-9 s margin of BoundaryPD without m l_xxxt on fd:100/node: the closed-loop root at the
    crossing, followed in h by Newton on det(I - e^{-sh} K G(s)) with G from LU solves, crosses
    Re s = 0 between 0.99 h* and 1.01 h*.
    """
    model, law = build_model("fd:100/node", P), build_controller("BoundaryPD", tip_rate_term=False)
    r = delay_margin(model, law)
    fo = model.first_order()
    K = linearize(law, P)
    iy = [fo.index(s) for s in K.signals]
    _, (S, _) = sla.matrix_balance(fo.A, permute=False, separate=True)
    A, B, C = fo.A * S[None, :] / S[:, None], fo.B[:, :2] / S[:, None], fo.C[iy] * S[None, :]
    n = A.shape[0]

    def f(s, h):
        return np.linalg.det(np.eye(2) - np.exp(-s * h) * (K.D @ (C @ np.linalg.solve(s * np.eye(n) - A, B))))

    lam = closed_loop_poles(model, law)
    s = lam[np.argmin(np.abs(lam - 1j * r.omega))]
    seen = {}
    hs = np.linspace(0.0, 1.01 * r.delay, 203)[1:]
    for h in hs:
        for _ in range(30):
            ds = 1e-9 * abs(s)
            step = f(s, h) / ((f(s + ds, h) - f(s - ds, h)) / (2 * ds))
            s -= step
            if abs(step) < 1e-13 * abs(s):
                break
        seen[h] = s
    below = seen[hs[np.argmin(np.abs(hs - 0.99 * r.delay))]]
    assert below.real < 0 < s.real
    assert abs(s.imag - r.omega) < 1e-6 * r.omega
