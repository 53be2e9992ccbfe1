"""Galerkin reductions: exact unconstrained modes, the bare beam's modes, and projections of full models."""

import pickle

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from flexmodal import PAPER, exact_frequencies, exact_modes, fd_model, fem_model
from flexmodal.reductions.modal import galerkin, lowest_modes
from flexmodal.reductions.ritz import default_quadrature, ritz_matrices
from flexmodal.specs import build_model
from flexmodal.system import INPUTS, MEASUREMENTS

P = PAPER
EXACT = exact_frequencies(P, 8)


@pytest.fixture(scope="module")
def fem10():
    return fem_model(P, 10)


def test_exact_basis_reproduces_exact_frequencies():
    g = galerkin(P, 6)
    np.testing.assert_allclose(g.natural_frequencies(6), EXACT[:6], rtol=1e-10)
    assert g.n_dof == 7 and np.array_equal(g.M, np.eye(7))


def test_exact_modes_are_orthonormal_under_ritz_quadrature():
    """The Ritz matrices (R3) of the exact modes are I and diag(omega^2): checks both modules."""
    modes = exact_modes(P, 6)
    M, K = ritz_matrices(P, modes, default_quadrature(7))
    np.testing.assert_allclose(M, np.eye(7), atol=1e-10)
    np.testing.assert_allclose(K / modes.omega[-1] ** 2, np.diag(modes.omega**2) / modes.omega[-1] ** 2, atol=1e-10)


def test_exact_basis_rows():
    """Modal input rows [W'(0), W(L)]; theta, yL, tip shear and hub curvature from the modes."""
    n = 4
    g, modes = galerkin(P, n), exact_modes(P, n)
    slope, tip = modes.hub_slope(), modes(P.L)[:, 0]
    np.testing.assert_allclose(g.B, np.column_stack([slope, tip, slope, tip]))
    np.testing.assert_allclose(g.outputs["theta"].cq, slope)
    np.testing.assert_allclose(g.outputs["yL"].cq, tip - P.L * slope)
    np.testing.assert_allclose(g.outputs["lxx_0"].cq, modes(0.0, 2)[:, 0])
    # the exact modes satisfy the payload condition: EI W'''(L) = -m w^2 W(L)
    np.testing.assert_allclose(P.EI * g.outputs["lxxx_L"].cq, -P.m * modes.omega**2 * tip, atol=1e-8)
    np.testing.assert_allclose(g.B[0], [1 / np.sqrt(P.J), P.L / np.sqrt(P.J)] * 2)


def test_pinned_free_basis_is_rayleigh_ritz():
    prev = None
    for n in range(1, 9):
        w = galerkin(P, n, basis="pinned-free").natural_frequencies(min(n, 3))
        assert np.all(w >= EXACT[: w.size] * (1 - 1e-11))
        if prev is not None:
            k = min(w.size, prev.size)
            assert np.all(w[:k] <= prev[:k] * (1 + 1e-11))
        prev = w


def test_pinned_free_converges_at_order_one():
    """Its shapes have W''(0) = 0, so the hub moment is missing: error ~ 1/n (observed 0.98-1.02)."""
    e = [(galerkin(P, n, "pinned-free").natural_frequencies(2) - EXACT[:2]) / EXACT[:2] for n in (8, 16)]
    rate = np.log(e[0] / e[1]) / np.log(2.0)
    assert np.all((rate > 0.9) & (rate < 1.1)), rate


def test_pinned_free_boundary_artefacts():
    """The bare beam's modes carry no hub moment and no tip shear: both measurements vanish."""
    g = galerkin(P, 5, basis="pinned-free")
    ref = np.abs(galerkin(P, 5).outputs["lxx_0"].cq).max()
    assert np.abs(g.outputs["lxx_0"].cq).max() < 1e-9 * ref
    assert np.abs(g.outputs["lxxx_L"].cq).max() < 1e-9 * ref


def test_galerkin_of_fem_keeps_its_frequencies_and_signals(fem10):
    g = galerkin(fem10, 5)
    np.testing.assert_allclose(g.natural_frequencies(5), fem10.natural_frequencies(5), rtol=1e-10)
    assert g.output_names == fem10.output_names
    assert list(g.statespace().input_labels) == list(INPUTS)
    _lam, V = lowest_modes(fem10, 5)
    np.testing.assert_allclose(V.T @ (fem10.M @ V), np.eye(6), atol=1e-10)
    np.testing.assert_allclose(g.B, V.T @ fem10.B)
    # the flux tip shear keeps its acceleration row and its input feedthrough
    o, of = g.outputs["lxxx_L"], fem10.outputs["lxxx_L"]
    np.testing.assert_allclose(o.ca, of.ca @ V)
    np.testing.assert_array_equal(o.du, of.du)


def test_galerkin_of_fem_field_reproduces_fem_field(fem10):
    g = galerkin(fem10, 4)
    _, V = lowest_modes(fem10, 4)
    eta = np.array([0.2, 0.01, -0.003, 0.002, 5e-4])
    x = np.linspace(0, P.L, 13)
    np.testing.assert_allclose(g.field(eta, x), fem10.field(V @ eta, x), atol=1e-14)
    g2 = pickle.loads(pickle.dumps(g))
    np.testing.assert_allclose(g2.field(eta, x), g.field(eta, x))


def test_galerkin_of_fine_fem_approaches_exact_galerkin():
    """Modes of fem:40 and the exact modes give nearly the same reduced model (signs aligned)."""
    gf, ge = galerkin(fem_model(P, 40), 3), galerkin(P, 3)
    np.testing.assert_allclose(gf.natural_frequencies(3), EXACT[:3], rtol=1e-6)
    np.testing.assert_allclose(gf.B[:, :2], ge.B[:, :2], rtol=1e-4, atol=1e-4)
    x = np.linspace(0, P.L, 5)
    np.testing.assert_allclose(gf.field(np.eye(4)[2], x), ge.field(np.eye(4)[2], x), atol=1e-4)


def test_galerkin_of_fd_model():
    g = galerkin(fd_model(P, 20, tip_shear="node"), 3)
    assert g.output_names == MEASUREMENTS
    assert g.natural_frequencies(3) == pytest.approx(
        fd_model(P, 20, tip_shear="node").natural_frequencies(3), rel=1e-10
    )


def test_build_model_spec():
    g = build_model("galerkin:4", P)
    assert g.n_dof == 5 and g.output_names == MEASUREMENTS


@pytest.mark.parametrize("n", [0, -2, 2.5, None])
def test_bad_n_modes(n, fem10):
    with pytest.raises(ValueError, match="n_modes"):
        galerkin(P, n)
    with pytest.raises(ValueError, match="n_modes"):
        galerkin(fem10, n)


def test_bad_basis_and_source(fem10):
    with pytest.raises(ValueError, match="unknown Galerkin basis"):
        galerkin(P, 3, basis="clamped")
    with pytest.raises(ValueError, match="its own modes"):
        galerkin(fem10, 3, basis="pinned-free")
    with pytest.raises(ValueError, match="exceeds the 20 elastic modes"):
        galerkin(fem10, 21)
    with pytest.raises(TypeError, match="Manipulator or a SecondOrderSystem"):
        galerkin("fem:10", 3)
