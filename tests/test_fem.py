"""Cubic Hermite FE model (docs/model.md (E1)-(E3)): convergence, structure, tip shear."""

import numpy as np
import pytest
import scipy.linalg as sla

from flexmodal import fem_model
from flexmodal.params import PAPER, Manipulator
from flexmodal.pde.exact import exact_frequencies
from flexmodal.system import INPUTS
from flexmodal.testing import assert_mode_convergence

HUBS = ("free", "clamped")

#: observed order of the first five frequencies over 4 -> 32 elements (theory: h^4)
EXPECTED_MIN_ORDER = 3.5
#: errors below this are not used for orders: the dense generalized eigensolver leaves a
#: round-off floor of about 1e-9 relative on mode 1 (eps times the condition of K, ~ (omega_max /
#: omega_1)^2), reached from 32 elements on (mode 1: 1.9e-10 at 32, 4.7e-9 at 64 -- it *grows*);
#: 10x above that floor, every pair of levels is in the asymptotic range.
ROUNDOFF_FLOOR = 1e-8

SIZES = (4, 8, 16, 32)


@pytest.mark.parametrize("hub", HUBS)
def test_frequencies_converge_at_fourth_order(hub):
    # every mode has at least one measured order; orders whose finer error is below round-off
    # are not used
    s = assert_mode_convergence(
        lambda n: fem_model(PAPER, n), SIZES, modes=5, order=EXPECTED_MIN_ORDER, hub=hub, floor=ROUNDOFF_FLOOR
    )
    # modes 2-5 are above the floor on every level: the full window 4 -> 32 applies to them
    assert s.usable[:, 1:].all()


@pytest.mark.parametrize("hub", HUBS)
def test_forty_elements_match_exact(hub):
    w = fem_model(PAPER, 40).natural_frequencies(5, hub)
    np.testing.assert_allclose(w, exact_frequencies(PAPER, 5, hub), rtol=2e-5)
    # consistent mass: from above, to within the eigensolver's round-off floor (mode 1 sits on it:
    # +8.5e-10 on one machine, -1.2e-9 on another; docs/model.md §5.3)
    assert np.all(w >= exact_frequencies(PAPER, 5, hub) * (1 - ROUNDOFF_FLOOR))


def test_limit_clamped_free_beam():
    p = PAPER.with_(m=0.0)
    lam = np.sqrt(fem_model(p, 40).natural_frequencies(3, hub="clamped") / p.omega0)
    np.testing.assert_allclose(lam, [1.87510407, 4.69409113, 7.85475744], rtol=1e-6)


def test_limit_pinned_free_beam():
    p = PAPER.with_(m=0.0, Im=0.0)
    lam = np.sqrt(fem_model(p, 40).natural_frequencies(2) / p.omega0)
    np.testing.assert_allclose(lam, [3.92660231, 7.06858275], rtol=1e-6)


@pytest.mark.parametrize("n_elements", [1, 3, 10, 50])
@pytest.mark.parametrize("p", [PAPER, PAPER.with_(Im=0.0, m=0.0)])
def test_structure(n_elements, p):
    s = fem_model(p, n_elements)
    M, K = s.M.toarray(), s.K.toarray()
    n = 2 * n_elements + 1
    assert M.shape == K.shape == (n, n)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15 * np.abs(M).max())
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-15 * np.abs(K).max())
    assert np.linalg.cholesky(M) is not None  # raises if M is not positive definite
    np.testing.assert_array_equal(K[:, 0], 0.0)  # theta = 1 is a rigid rotation
    lam = sla.eigh(K, M, eigvals_only=True)
    scale = p.omega0**2
    assert abs(lam[0]) < 1e-9 * scale
    assert lam[1] > 1.0 * scale
    assert np.linalg.eigvalsh(K[1:, 1:]).min() > 0
    assert M[0, 0] == pytest.approx(p.J, rel=1e-14)


def _cubic_on_last_element(q, n_elements, L):
    """Coefficients of y(s) = c0 + c1 s + c2 s^2 + c3 s^3 on the last element, s = x - x_{N-1}."""
    h = L / n_elements
    dofs = [2 * n_elements - 3, 2 * n_elements - 2, 2 * n_elements - 1, 2 * n_elements]
    va, sa, vb, sb = (q[d] if d >= 1 else 0.0 for d in dofs)
    A = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [1, h, h**2, h**3], [0, 1, 2 * h, 3 * h**2]], dtype=float)
    return np.linalg.solve(A, [va, sa, vb, sb])


@pytest.mark.parametrize("n_elements", [1, 2, 7])
def test_element_shear_is_third_derivative_of_last_element(n_elements):
    s = fem_model(PAPER, n_elements, tip_shear="element")
    assert s.tip_shear == "element" and s.name.endswith("/element")
    rng = np.random.default_rng(n_elements)
    for _ in range(4):
        q = rng.standard_normal(2 * n_elements + 1)
        c = _cubic_on_last_element(q, n_elements, PAPER.L)
        assert s.measure("lxxx_L", q, 0 * q) == pytest.approx(6 * c[3], rel=1e-10)
        assert s.measure("lxxx_L_t", 0 * q, q) == pytest.approx(6 * c[3], rel=1e-10)
        assert s.measure("yL", q, 0 * q) == q[2 * n_elements - 1]


@pytest.mark.parametrize("n_elements", [1, 5])
def test_hub_curvature_is_second_derivative_of_first_element(n_elements):
    s = fem_model(PAPER, n_elements)
    h = PAPER.L / n_elements
    q = np.random.default_rng(1).standard_normal(2 * n_elements + 1)
    # first element: y(0) = y'(0) = 0, so y = c2 s^2 + c3 s^3 with y(h) = q1, y'(h) = q2
    c2, _c3 = np.linalg.solve([[h**2, h**3], [2 * h, 3 * h**2]], [q[1], q[2]])
    assert s.measure("lxx_0", q, 0 * q) == pytest.approx(2 * c2, rel=1e-12)


@pytest.mark.parametrize("n_elements", [1, 4, 20])
def test_static_tip_load_shear(n_elements):
    """Cantilever statics: hub held by tau = -L F, tip force F; both shears give -F/EI exactly."""
    F = 0.7
    u = np.zeros(len(INPUTS))
    u[INPUTS.index("tau")], u[INPUTS.index("F")] = -PAPER.L * F, F
    for shear in ("flux", "element"):
        s = fem_model(PAPER, n_elements, tip_shear=shear)
        K, B = s.K.toarray(), s.B
        q = np.zeros(s.n_dof)
        q[0] = 0.3  # any hub angle: the load is self-equilibrated
        q[1:] = np.linalg.solve(K[1:, 1:], (B @ u)[1:])
        np.testing.assert_allclose(K @ q, B @ u, atol=1e-13 * np.abs(K).max() * np.abs(q).max())  # equilibrium
        # the Hermite cubic is exact for the cantilever: y(L) = F L^3 / (3 EI)
        assert s.field(q, PAPER.L)[0] == pytest.approx(F * PAPER.L**3 / (3 * PAPER.EI), rel=1e-12)
        fo = s.first_order()
        c, d = fo.row("lxxx_L")
        x = np.concatenate([q, np.zeros(s.n_dof)])
        assert c @ x + d @ u == pytest.approx(-F / PAPER.EI, rel=1e-9), shear


def test_flux_shear_has_feedthrough_and_no_rate():
    s = fem_model(PAPER, 6)
    assert s.tip_shear == "flux"
    assert "lxxx_L_t" not in s.output_names
    out = s.outputs["lxxx_L"]
    np.testing.assert_array_equal(out.du, [0, -1 / PAPER.EI, 0, -1 / PAPER.EI])
    with pytest.raises(ValueError, match="depends on the input"):
        s.measure("lxxx_L", np.zeros(s.n_dof), np.zeros(s.n_dof))
    # D = (m b' M^-1 B - [0, 1, 0, 1]) / EI with b the row of l(L)
    b = s.outputs["lL"].cq
    Minv_B = np.linalg.solve(s.M.toarray(), s.B)
    _, d = s.first_order().row("lxxx_L")
    np.testing.assert_allclose(d, (PAPER.m * b @ Minv_B - np.array([0, 1, 0, 1])) / PAPER.EI, rtol=1e-10, atol=1e-14)
    assert abs(d[INPUTS.index("F")]) > 0
    # payload balance m l_tt(L) = EI lxxx_L + F + p2 along any motion
    rng = np.random.default_rng(3)
    fo = s.first_order()
    xs, u = rng.standard_normal(fo.n_states), rng.standard_normal(4)
    qdd = (fo.A @ xs + fo.B @ u)[s.n_dof :]
    lxxx = fo.C[fo.index("lxxx_L")] @ xs + fo.D[fo.index("lxxx_L")] @ u
    assert PAPER.m * b @ qdd == pytest.approx(PAPER.EI * lxxx + u[1] + u[3], rel=1e-9)


@pytest.mark.parametrize("bad", [0, -1, 2.0, 2.5, "4", None, False])
def test_bad_n_elements(bad):
    with pytest.raises(ValueError, match="n_elements must be an integer >= 1"):
        fem_model(PAPER, bad)


@pytest.mark.parametrize("bad", ["Flux", "shape", None])
def test_bad_tip_shear(bad):
    with pytest.raises(ValueError, match="tip_shear must be"):
        fem_model(PAPER, 4, tip_shear=bad)


def test_other_parameters():
    p = Manipulator(EI=2.0, rho=0.5, L=1.7, Im=3.0, m=4.0)
    for hub in HUBS:
        np.testing.assert_allclose(
            fem_model(p, 40).natural_frequencies(4, hub), exact_frequencies(p, 4, hub), rtol=1e-5
        )
