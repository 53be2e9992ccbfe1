"""Reference trajectories: derivatives against central differences, end conditions, parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexmodal import reference as ref

SHAPES = [
    ref.step(0.5),
    ref.quintic(0.5, 2.0),
    ref.quintic(-1.2, 6.0),
    ref.filtered(0.5, 0.8),
    ref.filtered(0.5, 0.8, order=3),
    ref.filtered(2.0, 0.3, order=5),
]


def assert_derivatives_match_central_differences(r, t):
    """theta_d_t and theta_d_tt of reference r against central differences of its own values on t."""
    h = 1e-5
    _th, th_t, th_tt = r(t)
    fd1 = (r(t + h)[0] - r(t - h)[0]) / (2 * h)
    fd2 = (r(t + h)[1] - r(t - h)[1]) / (2 * h)
    scale = max(1.0, np.abs(th_tt).max())
    assert np.abs(fd1 - th_t).max() < 1e-7 * scale
    assert np.abs(fd2 - th_tt).max() < 1e-6 * scale


@pytest.mark.parametrize("r", SHAPES, ids=lambda r: r.describe())
def test_derivatives_match_central_differences(r):
    assert_derivatives_match_central_differences(r, np.linspace(0.05, 7.9, 400))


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


@pytest.mark.parametrize(
    "bad, match",
    [
        ("ramp:2", "reference must be"),
        ("quintic:", "duration"),
        ("quintic:abc", "duration"),
        ("step:2", "no duration"),
        (3, "reference must be"),
        ("quintic:-1", "duration must be > 0"),
        ("filtered:nan", "time_constant must be finite"),
    ],
)
def test_parse_reference_rejects(bad, match):
    with pytest.raises(ValueError, match=match):
        ref.parse_reference(bad, 0.5)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: ref.quintic(0.5, 0.0), "duration"),
        (lambda: ref.filtered(0.5, 1.0, order=1), "order"),
        (lambda: ref.filtered(0.5, 1.0, order=2.0), "order"),
        (lambda: ref.step(float("nan")), "theta_d"),
        (lambda: ref.as_reference(lambda t: (t, t, t)), "final"),
        (lambda: ref.step("0.5"), "theta_d"),
    ],
)
def test_bad_references(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# --- the engine under a moving reference ---------------------------------------------------------
from scipy.integrate import solve_ivp  # noqa: E402

import flexmodal as fm  # noqa: E402
from flexmodal.analysis import closed_loop_poles  # noqa: E402
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD, rbf_features  # noqa: E402

LAWS = [BoundaryPD(), JointPD(), BoundaryPDRBF(), RBFNN(), AdaptiveBoundary()]


@pytest.mark.parametrize("law", LAWS, ids=lambda c: type(c).__name__)
def test_a_step_object_is_the_float_set_point_bit_for_bit(law):
    m = fm.fd_model(fm.PAPER, 10)
    a = fm.simulate(m, law, 1.0, theta_d=0.5, disturbance="constant")
    b = fm.simulate(m, law, 1.0, theta_d=ref.step(0.5), disturbance="constant")
    for nm in a.names:
        np.testing.assert_array_equal(a[nm], b[nm], err_msg=nm)
    assert "theta_d" not in a.names


def test_linear_law_tracks_like_an_independent_ode_solve():
    """BoundaryPD on amm:3 (no feedthrough): x' = (A + B G C) x - B G r(t) solved by scipy's DOP853
    from the model's own matrices and the law's gains, against the engine's modal split.
    """
    m, law, q = fm.assumed_modes(fm.PAPER, 3), BoundaryPD(), ref.quintic(0.5, 2.0)
    fo = m.first_order()
    assert not np.any(fo.D[:, :2])
    G = np.zeros((2, len(fo.output_names)))
    for (inp, sig), g in law.gains(fm.PAPER).items():
        G[("tau", "F").index(inp), fo.index(sig)] += g
    Acl = fo.A + fo.B[:, :2] @ G @ fo.C
    L = fm.PAPER.L

    def r(t):
        th, th_t, _ = q(t)
        out = np.zeros(len(fo.output_names))
        for nm, v in (("theta", th), ("theta_t", th_t), ("lL", L * th), ("lL_t", L * th_t)):
            out[fo.index(nm)] = v
        return out

    sol = solve_ivp(
        lambda t, x: Acl @ x - fo.B[:, :2] @ G @ r(t),
        (0, 4),
        np.zeros(fo.n_states),
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        dense_output=True,
        max_step=0.01,
    )
    res = fm.simulate(m, law, 4.0, dt=1e-2, theta_d=q, rtol=1e-10)
    theta = fo.C[fo.index("theta")] @ sol.sol(res.t)
    assert np.abs(res["theta"] - theta).max() < 1e-7
    tau = G[0] @ (fo.C @ sol.sol(res.t) - np.array([r(t) for t in res.t]).T)
    assert np.abs(res["tau"] - tau).max() < 1e-5 * np.abs(tau).max()


@pytest.mark.parametrize("law", [BoundaryPDRBF(), AdaptiveBoundary()], ids=lambda c: type(c).__name__)
def test_nonlinear_laws_agree_across_integrators_under_a_quintic(law):
    m, q = fm.fd_model(fm.PAPER, 6), ref.quintic(0.5, 0.8)
    a = fm.simulate(m, law, 1.0, dt=2.5e-4, theta_d=q, method="trbdf2")
    b = fm.simulate(m, law, 1.0, dt=2.5e-4, theta_d=q, method="trapezoidal")
    assert np.abs(a["theta"] - b["theta"]).max() < 2e-5
    assert np.abs(a["yL"] - b["yL"]).max() < 2e-5


@pytest.mark.parametrize("spec", ["fd:20", "fem:8", "amm:3", "galerkin:4", "balanced:8"])
def test_tracking_on_every_model_kind(spec):
    m = fm.build_model(spec, fm.PAPER)
    q = ref.quintic(0.5, 3.0)
    r = fm.simulate(m, BoundaryPDRBF(), 8.0, dt=2e-3, theta_d=q)
    th_d = q(r.t)[0]
    np.testing.assert_allclose(r["theta_d"], th_d)
    np.testing.assert_allclose(r["e"], r["theta"] - th_d)
    assert np.abs(r["theta"] - th_d).max() < 0.02  # tracks the moving set-point within 4 %
    assert abs(r["theta"][-1] - 0.5) < 2e-3
    assert r.meta["reference"] == q.describe()
    # the smooth reference asks far less of the arm than the step
    s = fm.simulate(m, BoundaryPDRBF(), 8.0, dt=2e-3, theta_d=0.5)
    assert np.abs(r["tau"]).max() < 0.1 * np.abs(s["tau"]).max()


def test_rbf_network_sees_the_reference_rates():
    law = BoundaryPDRBF()
    y = {"theta": 0.3, "theta_t": 0.7, "lL_t": 0.0, "lxxx_L": 0.0, "theta_d_t": 0.2, "theta_d_tt": -0.1}
    expect = rbf_features([0.3 - 0.4, 0.7 - 0.2, 0.4, 0.2, -0.1], width=law.width)
    got = law.estimates([1.0] * 5 + [0.0] * 5, y, 0.4)[0]
    assert got == pytest.approx(float(np.sum(expect)), rel=1e-12)


def test_linearization_stays_at_the_final_set_point():
    m = fm.fem_model(fm.PAPER, 6)
    a = closed_loop_poles(m, BoundaryPDRBF(), theta_d=0.5)
    b = closed_loop_poles(m, BoundaryPDRBF(), theta_d=ref.quintic(0.5, 4.0))
    np.testing.assert_allclose(np.sort_complex(a), np.sort_complex(b), rtol=1e-12, atol=1e-12)
