"""The public field map of every system type: ``model.field(q, x, derivative=0..3)``,
``FirstOrderSystem.field_rate`` and ``field_nodes`` (flexmodal/system.py; docs/simulation.md §4).

Independent references: a cubic y(x) that the Hermite interpolation reproduces exactly, finite
differences in x and in t, the rotating-frame clamp y'(0) = 0, the free end's y''(L) = 0 of the
exact modes, and the model's own tip measurements.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

import flexmodal
from flexmodal import PAPER
from flexmodal.system import FirstOrderSystem, PlainField, SecondOrderSystem

MODELS = {
    "fd:12": lambda: flexmodal.fd_model(PAPER, 12),
    "fem:5": lambda: flexmodal.fem_model(PAPER, 5),
    "amm:3/polynomial": lambda: flexmodal.assumed_modes(PAPER, 3, "polynomial"),
    "amm:3/clamped-mass": lambda: flexmodal.assumed_modes(PAPER, 3, "clamped-mass"),
    "galerkin:4": lambda: flexmodal.galerkin(PAPER, 4),
    "galerkin:3(fem:5)": lambda: flexmodal.galerkin(flexmodal.fem_model(PAPER, 5), 3),
}


def _q(model, seed=0):
    return np.random.default_rng(seed).standard_normal(model.n_dof)


def _inside_cells(model, n=23):
    """Points off the model's grid nodes (where a piecewise polynomial is smooth)."""
    x = np.linspace(0.013, PAPER.L - 0.017, n)
    nodes = model.field_nodes
    if nodes is not None:
        assert np.min(np.abs(x[:, None] - nodes[None, :])) > 1e-3
    return x


@pytest.mark.parametrize("name", MODELS)
def test_slope_is_the_x_derivative_of_the_deflection(name):
    model = MODELS[name]()
    q, x, h = _q(model), _inside_cells(model), 1e-6
    slope = model.field(q, x, derivative=1)
    fd = (model.field(q, x + h) - model.field(q, x - h)) / (2 * h)
    np.testing.assert_allclose(slope, fd, rtol=1e-6, atol=1e-6 * np.abs(slope).max())


@pytest.mark.parametrize("name", [n for n in MODELS if not n.startswith("fd")])
@pytest.mark.parametrize("d", [2, 3])
def test_higher_derivatives_are_x_derivatives_of_the_lower_ones(name, d):
    model = MODELS[name]()
    q, x, h = _q(model), _inside_cells(model), 1e-5
    hi = model.field(q, x, derivative=d)
    fd = (model.field(q, x + h, derivative=d - 1) - model.field(q, x - h, derivative=d - 1)) / (2 * h)
    np.testing.assert_allclose(hi, fd, rtol=1e-5, atol=1e-5 * np.abs(hi).max())


def test_hermite_field_reproduces_a_cubic_exactly():
    """Nodal values and slopes of y = 0.3 x^2 - 0.2 x^3 (y(0) = y'(0) = 0): the FE field is y itself."""
    N = 4
    model = flexmodal.fem_model(PAPER, N)
    xn = np.linspace(0, PAPER.L, N + 1)[1:]
    q = np.zeros(model.n_dof)
    q[1::2], q[2::2] = 0.3 * xn**2 - 0.2 * xn**3, 0.6 * xn - 0.6 * xn**2
    x = np.linspace(0, PAPER.L, 41)
    exact = [0.3 * x**2 - 0.2 * x**3, 0.6 * x - 0.6 * x**2, 0.6 - 1.2 * x, -1.2 + 0 * x]
    for d, y in enumerate(exact):
        np.testing.assert_allclose(model.field(q, x, derivative=d), y, rtol=0, atol=1e-12)


def test_fd_slope_is_the_segment_slope():
    model = flexmodal.fd_model(PAPER, 10)
    q = _q(model, 3)
    y = np.concatenate([[0.0], q[1:]])
    xm = (np.arange(10) + 0.4) * PAPER.L / 10
    np.testing.assert_allclose(model.field(q, xm, derivative=1), np.diff(y) / (PAPER.L / 10), rtol=1e-12)
    np.testing.assert_allclose(model.field_nodes, np.linspace(0, PAPER.L, 11))
    with pytest.raises(ValueError, match="derivative must be <= 1"):
        model.field(q, xm, derivative=2)


@pytest.mark.parametrize("name", [n for n in MODELS if not n.startswith("fd")])
def test_rotating_frame_clamp_and_tip_values(name):
    model = MODELS[name]()
    q = _q(model, 1)
    assert model.field(q, 0.0, derivative=1)[0] == pytest.approx(0.0, abs=1e-9)  # y'(0) = 0
    assert model.field(q, PAPER.L)[0] == pytest.approx(model.measure("yL", q, 0 * q), rel=1e-10)


def test_exact_free_modes_have_no_curvature_at_the_free_end():
    model = flexmodal.galerkin(PAPER, 4)
    for k in range(1, 5):
        q = np.eye(5)[k]
        scale = np.abs(model.field(q, np.linspace(0, PAPER.L, 50), derivative=2)).max()
        assert abs(model.field(q, PAPER.L, derivative=2)[0]) < 1e-9 * scale


@pytest.mark.parametrize("name", ["fd:12", "fem:5", "galerkin:4"])
def test_field_rate_is_the_time_derivative_of_the_field(name):
    """Central difference in t of the field along the free motion x(t) = expm(A t) x0."""
    fo = MODELS[name]().first_order()
    rng = np.random.default_rng(2)
    x0 = 1e-3 * rng.standard_normal(fo.n_states)
    dt = 1e-6
    xp, xm = sla.expm(fo.A * dt) @ x0, sla.expm(-fo.A * dt) @ x0
    x = np.linspace(0.05, PAPER.L, 9)
    rate = fo.field_rate(x0, x)
    fd = (fo.field(xp, x) - fo.field(xm, x)) / (2 * dt)
    np.testing.assert_allclose(rate, fd, rtol=1e-5, atol=1e-6 * np.abs(rate).max())
    # the tip's rate is the model's own measurement yL_t
    assert fo.field_rate(x0, PAPER.L)[0] == pytest.approx(fo.C[fo.index("yL_t")] @ x0, rel=1e-10)
    np.testing.assert_allclose(
        fo.field_rate(x0, x, derivative=1),
        (fo.field(xp, x, 1) - fo.field(xm, x, 1)) / (2 * dt),
        rtol=1e-4,
        atol=1e-6 * np.abs(fo.field_rate(x0, x, 1)).max(),
    )


def test_models_without_a_field_or_with_an_input_driven_one():
    red = flexmodal.balanced(flexmodal.fem_model(PAPER, 8), 6)
    assert not red.has_field and red.field_nodes is None
    with pytest.raises(ValueError, match="has no field"):
        red.field(np.zeros(red.n_states), [0.5], derivative=1)
    with pytest.raises(ValueError, match="has no field"):
        red.field_rate(np.zeros(red.n_states), [0.5])
    # y = x1 with x1' = u: the rate needs the input
    fo = FirstOrderSystem(
        np.zeros((1, 1)),
        np.ones((1, 4)),
        np.ones((1, 1)),
        np.zeros((1, 4)),
        ("theta",),
        PAPER,
        field_rows=lambda x: np.ones((len(x), 1)),
    )
    assert fo.field(np.array([2.0]), [0.1, 0.2]).tolist() == [2.0, 2.0]
    with pytest.raises(ValueError, match="responds to the input"):
        fo.field_rate(np.array([2.0]), [0.1])


def test_a_plain_callable_field_map_gives_the_deflection_only():
    fd = flexmodal.fd_model(PAPER, 8)
    s = SecondOrderSystem(fd.M, fd.D, fd.K, fd.B, fd.outputs, PAPER, field_map=lambda x: fd.field_map(x))
    assert isinstance(s.field_map, PlainField) and s.field_nodes is None
    q = _q(fd)
    np.testing.assert_array_equal(s.field(q, [0.3, 0.7]), fd.field(q, [0.3, 0.7]))
    with pytest.raises(ValueError, match="derivative must be <= 0"):
        s.field(q, [0.3], derivative=1)


@pytest.mark.parametrize("bad", [-1, 1.0, True, "1", 4])
def test_bad_derivative_is_rejected(bad):
    fem = flexmodal.fem_model(PAPER, 3)
    with pytest.raises(ValueError, match="derivative"):
        fem.field(np.zeros(fem.n_dof), [0.5], derivative=bad)
