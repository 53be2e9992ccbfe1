"""Exact frequencies and modes, checked against root finders and quadratures written here.

Nothing in this file reuses flexmodal's characteristic function: the boundary-condition
determinant, the unscaled equations (F1)/(F2) of docs/model.md and the sign-change scans are typed
in below, from the boundary conditions (M2)-(M4).
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq

from flexmodal import fem_model
from flexmodal.params import PAPER, Manipulator
from flexmodal.pde.exact import exact_eigenvalues, exact_frequencies, exact_modes

HUBS = ("free", "clamped")


# --- independent characteristic functions (lam = beta L, mu = m/(rho L), iota = Im/(rho L^3)) ---
def bc_determinant(lam, mu, iota, hub):
    """Det of the 4x4 boundary-condition matrix for W = A sin + B cos + C sinh + D cosh (beta x).

    Rows, divided by EI beta^k: W(0) = 0; free hub EI W''(0) + Im w^2 W'(0) = 0 (clamped W'(0) = 0);
    W''(L) = 0; EI W'''(L) + m w^2 W(L) = 0, using w^2 = EI beta^4 / rho. Accurate for moderate
    lam only: the entries grow like cosh(lam) and cancel in the determinant.
    """
    s, c, sh, ch = np.sin(lam), np.cos(lam), np.sinh(lam), np.cosh(lam)
    a = iota * lam**3
    hub_row = [a, -1.0, a, 1.0] if hub == "free" else [1.0, 0.0, 1.0, 0.0]
    A = np.array(
        [
            [0.0, 1.0, 0.0, 1.0],
            hub_row,
            [-s, -c, sh, ch],
            [-c + mu * lam * s, s + mu * lam * c, ch + mu * lam * sh, sh + mu * lam * ch],
        ]
    )
    return np.linalg.det(A)


def char_unscaled(lam, mu, iota, hub):
    """(F1) clamped / (F2) free, exactly as in docs/model.md §4.1, no scaling (fine for lam <~ 30)."""
    s, c, sh, ch = np.sin(lam), np.cos(lam), np.sinh(lam), np.cosh(lam)
    fc = 1 + c * ch + mu * lam * (c * sh - s * ch)
    if hub == "clamped":
        return fc
    return iota * lam**3 * fc + (s * ch - c * sh + 2 * mu * lam * s * sh)


def char_cosh_scaled(lam, mu, iota, hub):
    """(F1)/(F2) divided by cosh(lam) (the large-lam form exact_eigenvalues uses, docs/model.md §4.1)."""
    s, c, t = np.sin(lam), np.cos(lam), np.tanh(lam)
    fc = 1 / np.cosh(lam) + c + mu * lam * (c * t - s)
    if hub == "clamped":
        return fc
    return iota * lam**3 * fc + (s - c * t + 2 * mu * lam * s * t)


def char_any(lam, mu, iota, hub):
    lam = np.asarray(lam, dtype=float)
    return np.where(lam <= 30, char_unscaled(np.minimum(lam, 30), mu, iota, hub), char_cosh_scaled(lam, mu, iota, hub))


def sign_change_brackets(f, lo, hi, step):
    """Intervals [x_j, x_{j+1}] of a uniform grid on which f changes sign."""
    x = np.arange(lo, hi + step, step)
    y = f(x)
    j = np.nonzero(np.signbit(y[:-1]) != np.signbit(y[1:]))[0]
    return x[j], x[j + 1]


def roots_by_scan(f, n, hi, step):
    a, b = sign_change_brackets(f, 1e-4, hi, step)
    return np.array([brentq(f, u, v, xtol=1e-15, rtol=1e-15) for u, v in zip(a[:n], b[:n], strict=True)])


# --- Table 1 -----------------------------------------------------------------------------------
MU, IOTA = PAPER.mass_ratio, PAPER.inertia_ratio

# typed in from the reference table of docs/model.md §4.3: beta L and omega [rad/s] of the first six modes
TABLE_MODES = {
    "free": (
        [1.766849, 4.096207, 7.163311, 10.275799, 13.402239, 16.534420],
        [11.7991, 63.4183, 193.9450, 399.1005, 678.8998, 1033.3059],
    ),
    "clamped": (
        [1.332461, 4.065574, 7.157629, 10.273871, 13.401369, 16.533957],
        [6.7106, 62.4734, 193.6375, 398.9507, 678.8117, 1033.2480],
    ),
}


@pytest.mark.parametrize("hub", HUBS)
def test_closed_form_is_the_bc_determinant(hub):
    """(F1)/(F2) are the boundary-condition determinant: det = 2 F for every lam, mu, iota."""
    for mu, iota in ((MU, IOTA), (0.0, 0.0), (3.0, 10.0), (100.0, 0.01)):
        for lam in (0.3, 1.1, 2.5, 5.2, 9.9):
            assert bc_determinant(lam, mu, iota, hub) == pytest.approx(2 * char_unscaled(lam, mu, iota, hub), rel=1e-9)


@pytest.mark.parametrize("hub", HUBS)
def test_table1_against_bc_determinant(hub):
    # the determinant is evaluated in double precision with cosh-sized entries, so it is only
    # trusted for moderate lam (< 12: the first four modes, cancellation error ~ eps cosh(12))
    ref = roots_by_scan(lambda x: np.vectorize(bc_determinant)(x, MU, IOTA, hub), 4, 12.0, np.pi / 200)
    assert ref[-1] < 12
    got = exact_eigenvalues(PAPER, 4, hub)
    np.testing.assert_allclose(got, ref, rtol=1e-10)


@pytest.mark.parametrize("hub", HUBS)
def test_table1_against_unscaled_equation(hub):
    ref = roots_by_scan(lambda x: char_unscaled(x, MU, IOTA, hub), 10, 35.0, np.pi / 500)
    np.testing.assert_allclose(exact_eigenvalues(PAPER, 10, hub), ref, rtol=1e-10)
    np.testing.assert_allclose(exact_frequencies(PAPER, 10, hub), PAPER.omega0 * ref**2, rtol=1e-10)


@pytest.mark.parametrize("hub", HUBS)
def test_table1_typed_in_values(hub):
    lam, omega = TABLE_MODES[hub]
    np.testing.assert_allclose(exact_eigenvalues(PAPER, 6, hub), lam, atol=5e-7)
    np.testing.assert_allclose(exact_frequencies(PAPER, 6, hub), omega, atol=5e-5)


# --- limit cases with textbook answers ---------------------------------------------------------
CLAMPED_FREE = [1.87510407, 4.69409113, 7.85475744, 10.99554073, 14.13716839, 17.27875953]
PINNED_FREE = [3.92660231, 7.06858275, 10.21017612, 13.35176878]  # tan(lam) = tanh(lam)


def test_no_tip_mass_clamped_hub_is_clamped_free_beam():
    p = PAPER.with_(m=0.0)
    np.testing.assert_allclose(exact_eigenvalues(p, 6, "clamped"), CLAMPED_FREE, atol=5e-9)
    # the hub inertia plays no role once the hub is clamped
    np.testing.assert_allclose(exact_eigenvalues(p.with_(Im=0.0), 3, "clamped"), CLAMPED_FREE[:3], atol=5e-9)
    # docs/model.md §4.1: omega = 13.289, 83.283, 233.194 rad/s with Table 1 EI and rho
    np.testing.assert_allclose(exact_frequencies(p, 3, "clamped"), [13.289, 83.283, 233.194], atol=5e-4)


def test_no_hub_inertia_no_tip_mass_free_hub_is_pinned_free_beam():
    p = PAPER.with_(m=0.0, Im=0.0)
    lam = exact_eigenvalues(p, 4, "free")
    np.testing.assert_allclose(lam, PINNED_FREE, atol=5e-9)
    np.testing.assert_allclose(np.tan(lam), np.tanh(lam), atol=1e-12)


def test_huge_hub_inertia_recovers_clamped_hub():
    p = PAPER.with_(Im=1e9)
    np.testing.assert_allclose(exact_eigenvalues(p, 5, "free"), exact_eigenvalues(p, 5, "clamped"), rtol=1e-8)


@pytest.mark.parametrize("mu, iota", [(MU, IOTA), (0.0, 0.0), (5.0, 0.0), (0.0, 5.0)])
def test_free_hub_function_vanishes_like_lambda_cubed(mu, iota):
    """Near lam = 0, (F2) = lam^3 (2 iota + 2/3 + 2 mu) + O(lam^7): a triple zero, not lam^7.

    A factor lam^7 (the rigid mode read as a seventh-order zero) would be wrong; docs/model.md §4.1.
    """
    lead = 2 * iota + 2 / 3 + 2 * mu
    for lam in (1e-2, 3e-3, 1e-3):
        assert char_unscaled(lam, mu, iota, "free") / lam**3 == pytest.approx(lead, rel=1e-4)


# --- properties over the parameter range -------------------------------------------------------
ratios = st.floats(min_value=0.0, max_value=100.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mu=ratios, iota=ratios, n=st.integers(1, 50), hub=st.sampled_from(HUBS))
@example(mu=0.0, iota=0.0, n=50, hub="free")
@example(mu=100.0, iota=100.0, n=50, hub="free")
@example(mu=100.0, iota=0.0, n=50, hub="free")
@example(mu=0.0, iota=100.0, n=50, hub="free")
@example(mu=100.0, iota=0.0, n=50, hub="clamped")
@example(mu=MU, iota=IOTA, n=50, hub="free")
def test_roots_are_all_the_sign_changes(mu, iota, n, hub):
    p = Manipulator(EI=1.0, rho=1.0, L=1.0, Im=iota, m=mu)
    lam = exact_eigenvalues(p, n, hub)
    assert lam.shape == (n,)
    assert np.all(lam > 0)
    assert np.all(np.diff(lam) > 1e-3), "roots must be strictly increasing, no duplicates"
    f = lambda x: char_any(x, mu, iota, hub)
    # each root is a sign change of the (independently written) characteristic function
    d = 1e-8 * np.maximum(lam, 1.0)
    assert np.all(np.signbit(f(lam - d)) != np.signbit(f(lam + d)))
    # counting: a pi/2000 scan finds exactly n sign changes up to lam_n, one bracket per root
    a, b = sign_change_brackets(f, 1e-4, lam[-1] + 1.0, np.pi / 2000)
    k = np.searchsorted(a, lam[-1], side="right")  # brackets starting at or before lam_n
    assert k == n, f"scan found {k} sign changes in (0, lam_n], exact_eigenvalues returned {n}"
    assert np.all((a[:n] <= lam) & (lam <= b[:n]))


@settings(max_examples=25, deadline=None)
@given(mu=ratios, iota=ratios, hub=st.sampled_from(HUBS))
@example(mu=100.0, iota=0.0, hub="free")
@example(mu=0.0, iota=0.0, hub="free")
@example(mu=100.0, iota=100.0, hub="clamped")
def test_first_three_roots_match_fine_fem(mu, iota, hub):
    p = Manipulator(EI=1.0, rho=1.0, L=1.0, Im=iota, m=mu)
    w_exact = exact_frequencies(p, 3, hub)
    w_fem = fem_model(p, 40).natural_frequencies(3, hub=hub)
    np.testing.assert_allclose(w_fem, w_exact, rtol=1e-5)


# --- exact modes -------------------------------------------------------------------------------
MODE_CASES = [
    (PAPER, "free"),
    (PAPER, "clamped"),
    (PAPER.with_(m=0.0, Im=0.0), "free"),
    (Manipulator(EI=2.0, rho=0.5, L=1.7, Im=3.0, m=4.0), "free"),
]


def _quad_inner(modes, i, j):
    p = modes.p
    fi = lambda x: modes(x)[i, 0] * modes(x)[j, 0]
    integral, _ = quad(fi, 0.0, p.L, epsabs=1e-13, epsrel=1e-12, limit=200)
    return (
        p.rho * integral + p.Im * modes(0.0, 1)[i, 0] * modes(0.0, 1)[j, 0] + p.m * modes(p.L)[i, 0] * modes(p.L)[j, 0]
    )


@pytest.mark.parametrize("p, hub", MODE_CASES)
def test_modes_orthonormal_by_adaptive_quadrature(p, hub):
    modes = exact_modes(p, 5, hub)
    n = modes.n_modes
    assert n == (6 if hub == "free" else 5)
    G = np.array([[_quad_inner(modes, i, j) for j in range(n)] for i in range(n)])
    np.testing.assert_allclose(G, np.eye(n), atol=1e-10)
    np.testing.assert_allclose(modes.gram(), np.eye(n), atol=1e-10)


@pytest.mark.parametrize("p, hub", MODE_CASES)
def test_modes_satisfy_pde_and_boundary_conditions(p, hub):
    modes = exact_modes(p, 6, hub)
    L, EI = p.L, p.EI
    x = np.linspace(0, L, 41)
    W = [modes(x, d) for d in range(5)]
    w0 = [modes(0.0, d)[:, 0] for d in range(4)]
    wL = [modes(L, d)[:, 0] for d in range(4)]
    for k in range(modes.n_modes):
        b, om2 = modes.beta[k], modes.omega[k] ** 2
        scale = np.abs(W[0][k]).max()
        assert om2 == pytest.approx(EI / p.rho * b**4, rel=1e-12)
        # PDE EI W'''' = rho w^2 W, i.e. W'''' = beta^4 W
        np.testing.assert_allclose(W[4][k], b**4 * W[0][k], atol=1e-8 * max(b**4, 1.0) * scale)
        tol = lambda d, b=b, scale=scale: 1e-8 * max(b, 1.0) ** d * scale  # size of a d-th derivative of the mode
        assert abs(w0[0][k]) <= tol(0)  # W(0) = 0
        if hub == "clamped":
            assert abs(w0[1][k]) <= tol(1)
        else:  # EI W''(0) = -Im w^2 W'(0)
            assert abs(EI * w0[2][k] + p.Im * om2 * w0[1][k]) <= EI * tol(2) + p.Im * om2 * tol(1)
        assert abs(wL[2][k]) <= tol(2)  # W''(L) = 0
        assert abs(EI * wL[3][k] + p.m * om2 * wL[0][k]) <= EI * tol(3) + p.m * om2 * tol(0)


def test_rigid_mode_and_deflection():
    modes = exact_modes(PAPER, 3, "free")
    assert modes.omega[0] == 0.0 and np.all(np.diff(modes.omega) > 0)
    x = np.linspace(0, PAPER.L, 7)
    np.testing.assert_allclose(modes(x)[0], x / np.sqrt(PAPER.J), rtol=1e-14)
    theta = modes.hub_slope()
    np.testing.assert_allclose(theta, modes(0.0, 1)[:, 0])
    np.testing.assert_allclose(modes.deflection(x), modes(x) - np.outer(theta, x), atol=1e-14)
    np.testing.assert_allclose(modes.deflection(x)[0], 0.0, atol=1e-14)  # rigid: no deflection
    np.testing.assert_allclose(modes.deflection(0.0, 1), 0.0, atol=1e-12)  # y_x(0) = 0
    np.testing.assert_allclose(modes.omega[1:], exact_frequencies(PAPER, 3), rtol=1e-14)


# --- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [0, -1, 2.5, "3", "three", None, float("nan"), float("inf"), True, [3]])
@pytest.mark.parametrize("func", [exact_frequencies, exact_eigenvalues, exact_modes])
def test_bad_n(func, bad):
    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        func(PAPER, bad)


@pytest.mark.parametrize("bad", ["pinned", "Free", "", None])
@pytest.mark.parametrize("func", [exact_frequencies, exact_eigenvalues, exact_modes])
def test_bad_hub(func, bad):
    with pytest.raises(ValueError, match="hub must be 'free' or 'clamped'"):
        func(PAPER, 3, hub=bad)


def test_bad_derivative():
    with pytest.raises(ValueError, match=r"derivative must be 0..4"):
        exact_modes(PAPER, 2)(0.5, 5)
