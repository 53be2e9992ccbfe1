"""Finite-difference model (docs/model.md (D1)-(D4)): convergence, structure, measurements."""

import numpy as np
import pytest
import scipy.linalg as sla

from flexmodal import fd_model
from flexmodal.params import PAPER, Manipulator
from flexmodal.pde.exact import exact_eigenvalues, exact_frequencies, exact_modes
from flexmodal.testing import assert_mode_convergence, observed_order

HUBS = ("free", "clamped")

#: observed order of the first five frequencies over n_segments 25 -> 200 (expected 2)
EXPECTED_ORDER = (1.8, 2.2)
#: observed order of lxxx_L on a smooth admissible shape: exactly 1 (leading error -(7/12) dx y'''')
EXPECTED_SHEAR_ORDER = (0.95, 1.05)

SIZES = (25, 50, 100, 200)


@pytest.mark.parametrize("hub", HUBS)
def test_frequencies_converge_at_second_order(hub):
    assert_mode_convergence(
        lambda n: fd_model(PAPER, n, tip_shear="node"), SIZES, modes=5, order=EXPECTED_ORDER, rtol=5e-4, hub=hub
    )


def test_frequencies_below_exact():
    """The lumped-mass scheme underestimates every frequency (fd:100 table in docs/model.md)."""
    w = fd_model(PAPER, 100, tip_shear="node").natural_frequencies(6)
    assert np.all(w < exact_frequencies(PAPER, 6))


def test_limit_clamped_free_beam():
    # m = 0, hub clamped: beta L = 1.87510407, 4.69409113, 7.85475744 (typed in)
    p = PAPER.with_(m=0.0)
    lam = np.sqrt(fd_model(p, 200, tip_shear="node").natural_frequencies(3, hub="clamped") / p.omega0)
    np.testing.assert_allclose(lam, [1.87510407, 4.69409113, 7.85475744], rtol=2e-4)  # O(dx^2): 1.1e-4 for mode 3
    np.testing.assert_allclose(exact_eigenvalues(p, 3, "clamped"), [1.87510407, 4.69409113, 7.85475744], atol=5e-9)


def test_limit_pinned_free_beam():
    # Im = m = 0, hub free: tan(beta L) = tanh(beta L): 3.92660231, 7.06858275 (typed in).
    # fd_model rejects Im = 0 (test below); a hub inertia 1e-9 of the beam's is the limit case: the
    # nearly massless direction theta = 1, y_i = -x_i becomes one very fast mode, far above the
    # modes checked here.
    p = PAPER.with_(m=0.0, Im=1e-9 * PAPER.rho * PAPER.L**3)
    s = fd_model(p, 200, tip_shear="node")
    lam = np.sqrt(s.natural_frequencies(2) / p.omega0)
    np.testing.assert_allclose(lam, [3.92660231, 7.06858275], rtol=1e-4)  # 6.5e-5 for mode 2


def test_zero_hub_inertia_is_rejected_with_the_reason():
    """With Im = 0 the ghost-node grid's hub node carries no mass: theta = 1, y_i = -x_i has zero
    kinetic energy and M is singular. fd_model says so instead of failing on round-off.
    """
    with pytest.raises(ValueError, match="Im > 0"):
        fd_model(PAPER.with_(Im=0.0, m=0.0), 16)


@pytest.mark.parametrize("n_segments", [4, 10, 50, 200])
def test_structure(n_segments):
    s = fd_model(PAPER, n_segments, tip_shear="node")
    M, K = s.M.toarray(), s.K.toarray()
    assert M.shape == K.shape == (n_segments + 1, n_segments + 1)
    np.testing.assert_array_equal(M, M.T)
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-12 * np.abs(K).max())
    assert np.linalg.eigvalsh(M).min() > 0
    # K: PSD with exactly one zero eigenvalue, whose eigenvector is the rigid rotation theta = 1
    np.testing.assert_array_equal(K[:, 0], 0.0)
    lam = sla.eigh(K, M, eigvals_only=True)
    scale = PAPER.omega0**2
    assert abs(lam[0]) < 1e-9 * scale
    assert lam[1] > 1.0 * scale
    # clamped hub (theta removed): K positive definite
    assert np.linalg.eigvalsh(K[1:, 1:]).min() > 0
    np.testing.assert_array_equal(s.D.toarray(), 0.0)


@pytest.mark.parametrize("n_segments", [6, 40])
def test_hub_moment_and_tip_flux_identities(n_segments):
    s = fd_model(PAPER, n_segments, tip_shear="node")
    rng = np.random.default_rng(n_segments)
    K = s.K.toarray()
    x = np.arange(n_segments + 1) * PAPER.L / n_segments  # node of dof i is x_i (dof 0: theta)
    dx = PAPER.L / n_segments
    for _ in range(5):
        q = rng.standard_normal(n_segments + 1)
        Kq = K @ q
        lxx0 = s.measure("lxx_0", q, 0 * q)
        lxxx = s.measure("lxxx_L", q, 0 * q)
        # the elastic forces have no net moment: sum_i x_i (Kq)_i = EI kappa_0 (the hub's moment)
        assert np.dot(x[1:], Kq[1:]) == pytest.approx(PAPER.EI * lxx0, rel=1e-10)
        assert lxx0 == pytest.approx(2 * q[1] / dx**2, rel=1e-13)
        # tip flux = the tip node's force balance
        assert lxxx == pytest.approx(-Kq[-1] / PAPER.EI, rel=1e-12)
        assert lxxx == pytest.approx(-(q[-1] - 2 * q[-2] + q[-3]) / dx**3, rel=1e-10)
        assert s.measure("lxxx_L_t", 0 * q, q) == pytest.approx(lxxx, rel=1e-14)


def test_tip_shear_converges_on_smooth_shape():
    """lxxx_L of an exact mode sampled at the nodes -> W'''(L), first order in dx.

    Taylor: -(y_N - 2y_{N-1} + y_{N-2})/dx^3 = y'''(L) - (7/12) dx y''''(L) + O(dx^2) when
    y''(L) = 0, so the order is exactly one (observed 0.97, 0.985, 0.993, 0.996 for mode 1 over
    25 -> 400 segments: it approaches 1 from below).
    """
    modes = exact_modes(PAPER, 1)
    k = 1  # first elastic mode
    ref, y4 = modes(PAPER.L, 3)[k, 0], modes(PAPER.L, 4)[k, 0]
    err, lead = [], []
    for n in (50, 100, 200, 400):
        s = fd_model(PAPER, n, tip_shear="node")
        x = np.arange(n + 1) * PAPER.L / n
        q = np.concatenate([[modes.hub_slope()[k]], modes.deflection(x[1:])[k]])
        e = s.measure("lxxx_L", q, 0 * q) - ref
        err.append(abs(e))
        lead.append(e / (PAPER.L / n))
    orders = observed_order((50, 100, 200, 400), err)
    assert np.all((EXPECTED_SHEAR_ORDER[0] <= orders) & (orders <= EXPECTED_SHEAR_ORDER[1])), orders
    assert lead[-1] == pytest.approx(-7 / 12 * y4, rel=2e-2)


def test_field_interpolates_nodes():
    s = fd_model(PAPER, 10, tip_shear="node")
    q = np.random.default_rng(0).standard_normal(11)
    x = np.linspace(0, 1, 11)
    np.testing.assert_allclose(s.field(q, x), np.concatenate([[0.0], q[1:]]), atol=1e-14)
    np.testing.assert_allclose(s.field(q, 0.05), 0.5 * q[1], rtol=1e-12)
    assert s.measure("yL", q, 0 * q) == q[-1]
    assert s.measure("lL", q, 0 * q) == pytest.approx(PAPER.L * q[0] + q[-1])


@pytest.mark.parametrize("bad", [3, 0, -5, 10.0, 10.5, "10", None, True])
def test_bad_n_segments(bad):
    with pytest.raises(ValueError, match="n_segments must be an integer >= 4"):
        fd_model(PAPER, bad)


def test_other_parameters():
    p = Manipulator(EI=2.0, rho=0.5, L=1.7, Im=3.0, m=4.0)
    exact = exact_frequencies(p, 3)
    np.testing.assert_allclose(fd_model(p, 200, tip_shear="node").natural_frequencies(3), exact, rtol=2e-4)
