"""Balanced truncation: H-infinity bound, exact rigid mode, feedthrough, signals, errors."""

import sys

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from flexmodal import PAPER, FirstOrderSystem, exact_frequencies, fd_model, fem_model
from flexmodal.analysis import frequency_response
from flexmodal.reductions.balancing import BalancedTruncation, balanced
from flexmodal.specs import build_model

P = PAPER


@pytest.fixture(scope="module")
def fem10():
    return fem_model(P, 10)  # flux tip shear: D != 0


@pytest.fixture(scope="module")
def bt(fem10):
    return BalancedTruncation(fem10, zeta=0.005)


def hinf_error(sys_a, sys_b):
    """max_w sigma_max(G_a - G_b) on a dense log grid plus every pole frequency of both."""
    peaks = np.abs(np.concatenate([np.linalg.eigvals(sys_a[0]).imag, np.linalg.eigvals(sys_b[0]).imag]))
    om = np.unique(np.r_[np.logspace(-1, 5, 3000), peaks[peaks > 0]])
    d = frequency_response(sys_a, om) - frequency_response(sys_b, om)
    return np.linalg.svd(np.moveaxis(d, 2, 0), compute_uv=False).max()


@pytest.mark.parametrize("r", [4, 9])
def test_elastic_error_within_hankel_bound(bt, r):
    s = bt.split
    zero = np.zeros((s.C.shape[0], s.B.shape[1]))
    Ar, Br, Cr = bt.elastic_reduced(r)
    err = hinf_error((s.A, s.B, s.C, zero), (Ar, Br, Cr, zero))
    assert err <= bt.error_bound(r)
    assert err >= bt.hsv[r] * (1 - 1e-3)  # no approximation beats sigma_{r+1}: the grid caught the peak


def test_hankel_values_decrease_and_come_in_pairs(bt):
    h = bt.hsv
    assert np.all(np.diff(h) <= 1e-12 * h[0])
    assert h[1] / h[0] > 0.99  # each lightly damped mode gives two nearly equal values


def test_rigid_mode_kept_exactly(bt, fem10):
    red = bt.reduce(6)
    assert isinstance(red, FirstOrderSystem) and red.n_states == 8
    lam = np.linalg.eigvals(red.A)
    assert np.sum(np.abs(lam) < 1e-12) == 2
    np.testing.assert_array_equal(red.A[:2, :2], [[0.0, 1.0], [0.0, 0.0]])
    assert np.all(red.A[:2, 2:] == 0) and np.all(red.A[2:, :2] == 0)
    sJ = np.sqrt(P.J)  # rigid mode: theta = 1/sqrt(J), l(L) = L/sqrt(J)
    np.testing.assert_allclose(red.B[1], [1 / sJ, P.L / sJ, 1 / sJ, P.L / sJ], rtol=1e-10)
    np.testing.assert_allclose(red.B[0], 0.0)
    np.testing.assert_allclose(red.row("theta")[0][:2], [1 / sJ, 0.0], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(red.row("theta_t")[0][:2], [0.0, 1 / sJ], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(red.row("lL")[0][:2], [P.L / sJ, 0.0], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(red.row("yL")[0][:2], 0.0, atol=1e-12)


def test_feedthrough_preserved(bt, fem10):
    red = bt.reduce(6)
    D = fem10.first_order().D
    assert np.abs(D).max() > 0
    np.testing.assert_allclose(red.D, D, rtol=1e-12, atol=1e-16)


def test_elastic_poles_stable_and_close(bt):
    red = bt.reduce(8)
    lam = np.linalg.eigvals(red.A)
    assert np.all(lam.real[np.abs(lam) > 1e-9] < 0)
    w = red.natural_frequencies(4)
    np.testing.assert_allclose(w, exact_frequencies(P, 4), rtol=2e-3)


def test_signals_field_and_description(bt, fem10):
    red = bt.reduce(4)
    assert red.output_names == fem10.output_names
    ss = red.statespace()
    assert list(ss.state_labels) == ["rigid", "rigid_t", "b1", "b2", "b3", "b4"]
    assert list(ss.output_labels) == list(fem10.output_names)
    assert "zeta = 0.005" in red.description and "rigid mode kept exactly" in red.description
    with pytest.raises(ValueError, match="no field"):
        red.field(np.zeros(6), [0.5])


def test_build_model_spec_and_fd_source():
    red = build_model("balanced:6", P)
    assert red.n_states == 8 and "fem:40" in red.name
    red = balanced(fd_model(P, 20), 4)
    assert red.output_names == fd_model(P, 20).output_names  # includes lxxx_L_t


def test_lqg_method(fem10):
    """LQG balancing: with damping it truncates well; at zeta = 0 it runs (no stability needed)."""
    bl = BalancedTruncation(fem10, zeta=0.005, method="lqg")
    red = bl.reduce(8)
    assert "lqg" in red.description
    np.testing.assert_allclose(red.natural_frequencies(3), exact_frequencies(P, 3), rtol=5e-3)
    undamped = BalancedTruncation(fem10, zeta=0.0, method="lqg")
    assert undamped.hsv.min() > 0.9  # a lossless model: every characteristic value is about 1
    assert balanced(fem10, 4, zeta=0.0, method="lqg").n_states == 6


def test_slycot_backend_matches_scipy(bt, fem10):
    pytest.importorskip("slycot")
    bs = BalancedTruncation(fem10, zeta=0.005, backend="slycot")
    np.testing.assert_allclose(bs.hsv[:10], bt.hsv[:10], rtol=1e-6)
    s = bs.split
    zero = np.zeros((s.C.shape[0], 4))
    Ar, Br, Cr = bs.elastic_reduced(6)
    assert hinf_error((s.A, s.B, s.C, zero), (Ar, Br, Cr, zero)) <= bs.error_bound(6)


def test_scipy_backend_needs_no_slycot(fem10, monkeypatch):
    monkeypatch.setitem(sys.modules, "slycot", None)  # import slycot -> ImportError
    assert balanced(fem10, 4).n_states == 6
    with pytest.raises(ImportError, match=r"pip install flexmodal\[slycot\]"):
        balanced(fem10, 4, backend="slycot")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"n_states": 0}, "n_states"),
        ({"n_states": 41}, "exceeds the 40 elastic states"),
        ({"n_states": 4, "zeta": -0.1}, "zeta"),
        ({"n_states": 4, "zeta": 1.0}, "zeta"),
        ({"n_states": 4, "zeta": 0.0}, "zeta > 0"),
        ({"n_states": 4, "method": "modal"}, "unknown balancing method"),
        ({"n_states": 4, "backend": "matlab"}, "unknown backend"),
        ({"n_states": 4, "backend": "slycot", "method": "lqg"}, "damped"),
        ({"n_states": 4, "output_scale": {"tip": 1.0}}, "unknown measurement 'tip'"),
    ],
)
def test_bad_input(fem10, kwargs, match):
    with pytest.raises(ValueError, match=match):
        balanced(fem10, **kwargs)


def test_needs_second_order_source():
    with pytest.raises(TypeError, match="SecondOrderSystem"):
        balanced(P, 4)
