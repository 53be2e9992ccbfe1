"""Reference trajectories: derivatives against central differences, end conditions, parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexmodal import reference as ref

SHAPES = [ref.step(0.5), ref.quintic(0.5, 2.0), ref.quintic(-1.2, 6.0), ref.filtered(0.5, 0.8),
          ref.filtered(0.5, 0.8, order=3), ref.filtered(2.0, 0.3, order=5)]


@pytest.mark.parametrize("r", SHAPES, ids=lambda r: r.describe())
def test_derivatives_match_central_differences(r):
    t = np.linspace(0.05, 7.9, 400)
    h = 1e-5
    th, th_t, th_tt = r(t)
    fd1 = (r(t + h)[0] - r(t - h)[0]) / (2 * h)
    fd2 = (r(t + h)[1] - r(t - h)[1]) / (2 * h)
    scale = max(1.0, np.abs(th_tt).max())
    assert np.abs(fd1 - th_t).max() < 1e-7 * scale
    assert np.abs(fd2 - th_tt).max() < 1e-6 * scale


@given(final=st.floats(-3, 3).filter(lambda v: abs(v) > 1e-3), T=st.floats(0.1, 20))
@settings(max_examples=40, deadline=None)
def test_quintic_is_rest_to_rest(final, T):
    q = ref.quintic(final, T)
    th, th_t, th_tt = q(np.array([0.0, T, 2 * T]))
    assert th[0] == 0.0 and th[1] == pytest.approx(final, rel=1e-14) and th[2] == pytest.approx(final, rel=1e-14)
    assert np.all(th_t == 0.0) and np.all(th_tt == 0.0)
    mid = q(np.array([T / 2]))
    assert mid[0][0] == pytest.approx(final / 2, rel=1e-12)
    assert mid[1][0] == pytest.approx(15 * final / (8 * T), rel=1e-12)  # peak speed 30/16 final/T
    assert q.settle_time == T


def test_filtered_starts_at_rest_and_settles():
    f = ref.filtered(0.5, 0.5, order=2)
    th, th_t, th_tt = f(np.array([0.0, 50.0]))
    assert th[0] == 0.0 and th_t[0] == 0.0 and th_tt[0] == pytest.approx(0.5 / 0.25)
    assert th[1] == pytest.approx(0.5, abs=1e-15) and abs(th_t[1]) < 1e-18
    # 1/(Ts+1)^2 step response at t = T: 1 - 2/e
    assert f(np.array([0.5]))[0][0] == pytest.approx(0.5 * (1 - 2 / math.e), rel=1e-14)
    assert math.isinf(f.settle_time)


def test_step_is_constant():
    s = ref.step(0.5)
    th, th_t, th_tt = s(np.linspace(0, 3, 5))
    assert np.all(th == 0.5) and not th_t.any() and not th_tt.any() and s.final == 0.5 and s.settle_time == 0.0


def test_as_reference_and_parse():
    assert ref.as_reference(0.5) == ref.step(0.5)
    q = ref.quintic(0.5, 2.0)
    assert ref.as_reference(q) is q
    assert ref.parse_reference("quintic:5", 0.5) == ref.quintic(0.5, 5.0)
    assert ref.parse_reference("filtered:0.8", 0.5) == ref.filtered(0.5, 0.8)
    assert ref.parse_reference("step", 0.5) == ref.step(0.5)


@pytest.mark.parametrize("bad, match", [
    ("ramp:2", "reference must be"), ("quintic:", "duration"), ("quintic:abc", "duration"), ("step:2", "no duration"),
    (3, "reference must be"), ("quintic:-1", "duration must be > 0"), ("filtered:nan", "time_constant must be finite"),
])
def test_parse_reference_rejects(bad, match):
    with pytest.raises(ValueError, match=match):
        ref.parse_reference(bad, 0.5)


@pytest.mark.parametrize("make, match", [
    (lambda: ref.quintic(0.5, 0.0), "duration"), (lambda: ref.filtered(0.5, 1.0, order=1), "order"),
    (lambda: ref.filtered(0.5, 1.0, order=2.0), "order"), (lambda: ref.step(float("nan")), "theta_d"),
    (lambda: ref.as_reference(lambda t: (t, t, t)), "final"), (lambda: ref.step("0.5"), "theta_d"),
])
def test_bad_references(make, match):
    with pytest.raises(ValueError, match=match):
        make()
