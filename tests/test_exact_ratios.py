"""Exact frequencies across extreme mass ratios (docs/model.md §4): against the FE model, against
the unscaled characteristic equation typed in here, and against the textbook limits.
"""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq
from test_exact import char_unscaled  # (F1)/(F2) as printed, typed in there

from flexmodal import fem_model
from flexmodal.params import PAPER, Manipulator
from flexmodal.pde.exact import exact_eigenvalues, exact_frequencies

# roots of tan(lam) = tanh(lam) (clamped-pinned beam), typed in
CLAMPED_PINNED = [3.926602312047919, 7.068582745628732, 10.21017612281303]


def roots_unscaled(mu, iota, hub, n):
    """First n roots by a sign scan of the unscaled equation (fine for lam <= 30) on a
    geometric-then-uniform grid.
    """
    f = lambda x: char_unscaled(x, mu, iota, hub) / max(1.0, mu) / max(1.0, iota)
    x = np.concatenate([np.geomspace(1e-4, 1.0, 2000)[:-1], np.arange(1.0, 20.0, 1e-3)])
    y = f(x)
    j = np.nonzero(np.signbit(y[:-1]) != np.signbit(y[1:]))[0][:n]
    return np.array([brentq(f, x[i], x[i + 1], xtol=1e-300, rtol=1e-15) for i in j])


def ratios_params(log_mu, log_iota):
    return Manipulator(EI=1.0, rho=1.0, L=1.0, Im=10.0**log_iota, m=10.0**log_mu)


@settings(max_examples=40, deadline=None)
@given(log_mu=st.floats(-6, 12), log_iota=st.floats(-6, 12), hub=st.sampled_from(["free", "clamped"]))
@example(log_mu=12, log_iota=12, hub="free")
@example(log_mu=12, log_iota=-6, hub="free")
@example(log_mu=-6, log_iota=12, hub="clamped")
@example(log_mu=12, log_iota=12, hub="clamped")
def test_extreme_ratios_against_fem_and_the_unscaled_equation(log_mu, log_iota, hub):
    p = ratios_params(log_mu, log_iota)
    mu, iota = p.mass_ratio, p.inertia_ratio
    w = exact_frequencies(p, 3, hub)
    # the typed-in equation, to round-off (its sin/cos cancellation costs eps/lam^2 near lam -> 0)
    np.testing.assert_allclose(np.sqrt(w / p.omega0), roots_unscaled(mu, iota, hub, 3), rtol=1e-9)
    # FE-20: discretization error 1.6e-5 (measured), plus the FE eigensolver's round-off, which
    # grows with the mass ratio (measured 2.1e-14 max(mu, iota) relative at mu = 4.7e11)
    try:
        w_fem = fem_model(p, 20).natural_frequencies(3, hub=hub)
    except ValueError as exc:  # the FE mass matrix is numerically indefinite: only at extreme ratios
        assert "not resolved in double precision" in str(exc)
        assert max(mu, iota) / max(min(mu, iota), 1e-300) > 1e12, str(exc)
        return
    np.testing.assert_allclose(w_fem, w, rtol=1e-4 + 5e-14 * max(mu, iota))


@pytest.mark.parametrize("Im", [1e9, 1e305, 1e307])
def test_huge_hub_inertia_is_the_clamped_hub(Im):
    np.testing.assert_allclose(
        exact_frequencies(PAPER.with_(Im=Im), 3),
        exact_frequencies(PAPER, 3, "clamped"),
        rtol=1e-8 if Im < 1e100 else 1e-13,
    )


def test_huge_payload_pins_the_tip():
    # mu -> inf with a free hub: iota lam^3 (cos sinh - sin cosh) + 2 sin sinh = 0
    iota = PAPER.inertia_ratio
    f = lambda x: iota * x**3 * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x)) + 2 * np.sin(x) * np.sinh(x)
    x = np.arange(0.5, 12.0, 1e-3)
    j = np.nonzero(np.signbit(f(x[:-1])) != np.signbit(f(x[1:])))[0][:3]
    ref = [brentq(f, x[i], x[i + 1], xtol=1e-15) for i in j]
    np.testing.assert_allclose(exact_eigenvalues(PAPER.with_(m=1e307), 3), ref, rtol=1e-12)


@pytest.mark.parametrize("rho", [1e-200, 1e-300])
def test_massless_beam_limit(rho):
    """Rho -> 0: payload and hub on a massless beam, w1^2 = (3 EI/L^3)(1/m + L^2/Im), then the
    clamped-pinned beam (its modes carry no payload motion).
    """
    p = PAPER.with_(rho=rho)
    w1 = math.sqrt(3 * p.EI / p.L**3 * (1 / p.m + p.L**2 / p.Im))
    lam = exact_eigenvalues(p, 4)
    assert exact_frequencies(p, 1)[0] == pytest.approx(w1, rel=1e-12)
    np.testing.assert_allclose(lam[1:], CLAMPED_PINNED, rtol=1e-12)


def test_heavy_hub_and_payload_slow_mode():
    p = PAPER.with_(m=1e300, Im=1e300)
    w1 = math.sqrt(3 * p.EI / p.L**3 * (1 / p.m + p.L**2 / p.Im))
    assert exact_frequencies(p, 1)[0] == pytest.approx(w1, rel=1e-12)
