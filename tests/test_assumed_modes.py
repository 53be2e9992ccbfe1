"""Assumed-mode (Lagrange/Ritz) reductions: reference matrices, Rayleigh-Ritz bounds, convergence, signals."""

import pickle

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from flexmodal import PAPER, exact_frequencies, exact_modes, fem_model
from flexmodal.reductions.assumed import assumed_modes
from flexmodal.reductions.ritz import BASES, gauss_legendre, shape_basis
from flexmodal.specs import build_model
from flexmodal.system import INPUTS, MEASUREMENTS

P = PAPER
EXACT = exact_frequencies(P, 4)


def test_clamped_free_matrices_match_typed_in_n2():
    """docs/reductions.md §1 (cantilever modes, int phi^2 = L, phi(L) = +-2); our shapes have phi_j(L) > 0."""
    s = assumed_modes(P, 2)
    sign = np.diag([1.0, 1.0, -1.0])  # the classic formula has phi_2(L) = -2
    M_typed = np.array([[0.32, 0.41945, -0.28094], [0.41945, 0.81, -0.6], [-0.28094, -0.6, 0.81]])
    np.testing.assert_allclose(sign @ s.M @ sign, M_typed, atol=6e-6)
    np.testing.assert_allclose(np.diag(s.K), [0.0, 37.087, 1456.56], rtol=1e-5, atol=1e-9)
    assert np.abs(s.K - np.diag(np.diag(s.K))).max() < 1e-9 * s.K.max()
    np.testing.assert_allclose(s.B, [[1.0, P.L, 1.0, P.L], [0.0, 2.0, 0.0, 2.0], [0.0, 2.0, 0.0, 2.0]], atol=1e-9)


@pytest.mark.parametrize("n, expected", [(1, [11.939]), (2, [11.816, 64.545]), (4, [11.802, 63.563, 195.66, 407.65])])
def test_clamped_free_frequencies_match_typed_in(n, expected):
    w = assumed_modes(P, n).natural_frequencies(n)
    np.testing.assert_allclose(w, expected, rtol=5e-5)  # the docs/reductions.md §1 values are rounded to 5 digits


@pytest.mark.parametrize("basis", BASES)
def test_rayleigh_ritz_upper_bounds_decreasing(basis):
    prev = None
    for n in range(1, 9):
        w = assumed_modes(P, n, basis).natural_frequencies(min(n, 3))
        assert np.all(w >= EXACT[: w.size] * (1 - 1e-11)), (basis, n, w)
        if prev is not None:
            k = min(prev.size, w.size)
            assert np.all(w[:k] <= prev[:k] * (1 + 1e-11)), (basis, n)
        prev = w


def test_clamped_free_converges_at_order_three():
    """Frequency error of the cantilever basis ~ n^-3 (observed 2.99 between n = 8 and 16)."""
    e = [(assumed_modes(P, n).natural_frequencies(3) - EXACT[:3]) / EXACT[:3] for n in (8, 16)]
    rate = np.log(e[0] / e[1]) / np.log(2.0)
    assert np.all((rate > 2.8) & (rate < 3.2)), rate


def test_clamped_mass_and_polynomial_converge_fast():
    w = assumed_modes(P, 4, "clamped-mass").natural_frequencies(3)
    assert np.all(np.abs(w / EXACT[:3] - 1) < 1e-6)
    w = assumed_modes(P, 8, "polynomial").natural_frequencies(3)
    assert np.all(np.abs(w / EXACT[:3] - 1) < 1e-6)


@pytest.mark.parametrize("basis", BASES)
def test_signals_and_statespace_labels(basis):
    s = assumed_modes(P, 3, basis)
    assert s.output_names == MEASUREMENTS
    ss = s.statespace()
    assert list(ss.input_labels) == list(INPUTS) and list(ss.output_labels) == list(MEASUREMENTS)
    assert s.name == f"amm:3/{basis}"


@pytest.mark.parametrize("basis", BASES)
def test_basis_admissible_and_normalized(basis):
    phi = shape_basis(P, 5, basis)
    x, w = gauss_legendre(P.L, 120)
    G = (phi(x) * w) @ phi(x).T
    np.testing.assert_allclose(np.diag(G), P.L, rtol=1e-12)
    assert np.abs(phi(0.0)).max() < 1e-12 and np.abs(phi(0.0, 1)).max() < 1e-10


def test_polynomial_basis_orthonormal_and_nested():
    phi4, phi6 = shape_basis(P, 4, "polynomial"), shape_basis(P, 6, "polynomial")
    x, w = gauss_legendre(P.L, 40)
    np.testing.assert_allclose((phi6(x) * w) @ phi6(x).T, P.L * np.eye(6), atol=1e-12)
    np.testing.assert_allclose(phi6(x)[:4], phi4(x), atol=1e-11)
    # derivatives are those of the polynomials: check phi'' against a finite difference of phi'
    h = 1e-6
    np.testing.assert_allclose((phi6(0.5 + h, 1) - phi6(0.5 - h, 1)) / (2 * h), phi6(0.5, 2), rtol=1e-6, atol=1e-6)


def test_boundary_artefacts_visible_in_measurements():
    """Cantilever modes have phi'''(L) = 0: their tip shear is identically zero; the others are not."""
    rows = {b: assumed_modes(P, 4, b).outputs["lxxx_L"].cq for b in BASES}
    scale = np.abs(rows["clamped-mass"]).max()
    assert np.abs(rows["clamped-free"]).max() < 1e-9 * scale
    assert np.abs(rows["polynomial"]).max() > 1e-2 * scale
    # clamped-mass shapes satisfy their own payload condition EI phi''' = -m w_c^2 phi at x = L
    phi = shape_basis(P, 4, "clamped-mass")
    wc = exact_frequencies(P, 4, hub="clamped")
    np.testing.assert_allclose(P.EI * phi(P.L, 3)[:, 0], -P.m * wc**2 * phi(P.L)[:, 0], rtol=1e-8)


def test_measurement_rows_come_from_the_shapes():
    s = assumed_modes(P, 3, "polynomial")
    phi = shape_basis(P, 3, "polynomial")
    np.testing.assert_allclose(s.outputs["lxx_0"].cq, np.r_[0.0, phi(0.0, 2)[:, 0]])
    np.testing.assert_allclose(s.outputs["yL"].cq, np.r_[0.0, phi(P.L)[:, 0]], atol=1e-14)
    np.testing.assert_allclose(s.outputs["lL"].cq, np.r_[P.L, phi(P.L)[:, 0]], atol=1e-14)
    np.testing.assert_allclose(s.outputs["theta"].cq, np.eye(4)[0], atol=1e-13)


def test_field_matches_measurements_and_pickles():
    s = assumed_modes(P, 4, "clamped-mass")
    q = np.array([0.3, 0.01, -0.02, 0.003, 0.001])
    y = s.field(q, [0.0, 0.5, P.L])
    assert abs(y[0]) < 1e-14
    np.testing.assert_allclose(y[-1], s.measure("yL", q, 0 * q), rtol=1e-12)
    s2 = pickle.loads(pickle.dumps(s))
    np.testing.assert_allclose(s2.field(q, [0.5]), s.field(q, [0.5]))


def test_polynomial_n2_equals_one_hermite_element():
    """One clamped cubic Hermite element spans {x^2, x^3}: the same Ritz space as amm:2/polynomial."""
    np.testing.assert_allclose(
        assumed_modes(P, 2, "polynomial").natural_frequencies(2), fem_model(P, 1).natural_frequencies(2), rtol=1e-12
    )


def test_build_model_spec():
    s = build_model("amm:3/polynomial", P)
    assert s.name == "amm:3/polynomial" and s.n_dof == 4


@pytest.mark.parametrize("n", [0, -1, 1.5, True, "2"])
def test_bad_n_modes(n):
    with pytest.raises(ValueError, match="n_modes"):
        assumed_modes(P, n)


def test_unknown_basis():
    with pytest.raises(ValueError, match="unknown assumed-mode basis 'legendre'"):
        assumed_modes(P, 2, "legendre")


def test_clamped_free_uses_cantilever_without_payload():
    """The cantilever shapes do not depend on m: same basis for m = 0 and m = 0.15."""
    a = shape_basis(P, 3, "clamped-free")
    b = shape_basis(P.with_(m=0.0), 3, "clamped-free")
    np.testing.assert_allclose(a(np.linspace(0, 1, 7)), b(np.linspace(0, 1, 7)), atol=1e-12)
    modes = exact_modes(P.with_(m=0.0), 1, hub="clamped")
    assert modes.omega[0] == pytest.approx(13.289, abs=1e-3)
