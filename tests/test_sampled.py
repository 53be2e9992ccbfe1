"""The exact lifting of the sampled, delayed loop (flexmodal.analysis.sampled), checked against
textbook poles, the continuous closed loop as T -> 0, a sample-by-sample simulation with an ODE
solver, and the continuous delay margin.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexmodal as fm
from flexmodal.analysis import closed_loop_poles, delay_margin, max_sample_time, sampled_poles
from flexmodal.analysis.sampled import Loop, lift, loop_of
from flexmodal.controllers import build_controller
from flexmodal.controllers.linear import LinearizedLaw, linearize
from flexmodal.specs import build_model

P = fm.PAPER


def _scalar(a, b, k):
    """The scalar loop x' = a x + b u, u = -k x (sampled)."""
    law = LinearizedLaw(("x",), np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), np.array([[-k], [0.0]]))
    return Loop(np.array([[a]]), np.array([[b, 0.0]]), np.array([[1.0]]), np.zeros((1, 2)), np.zeros((1, 2)), law)


def _nonzero(z):
    return np.sort_complex(z[np.abs(z) > 1e-12])


def test_scalar_zoh_textbook_pole():
    a, b, k, T = 0.7, 2.0, 1.5, 0.3
    z = _nonzero(np.linalg.eigvals(lift(_scalar(a, b, k), T)))
    assert z.size == 1
    assert z[0] == pytest.approx(np.exp(a * T) - (np.exp(a * T) - 1) * b * k / a, rel=1e-12)


def test_scalar_foh_poles_by_hand():
    """Causal FOH, u = v_k + (t - kT)(v_k - v_{k-1})/T: x_{k+1} = (e^{aT} - k(F1 + F2/T)) x_k - (F2/T) v_{k-1}."""
    a, b, k, T = -0.4, 1.3, 2.2, 0.25
    F1 = (np.exp(a * T) - 1) * b / a
    F2 = b * (np.exp(a * T) - 1 - a * T) / a**2
    M = np.array([[np.exp(a * T) - k * (F1 + F2 / T), -F2 / T], [-k, 0.0]])
    mine = _nonzero(np.linalg.eigvals(lift(_scalar(a, b, k), T, hold="foh")))
    np.testing.assert_allclose(mine, _nonzero(np.linalg.eigvals(M)), rtol=1e-12)


@pytest.mark.parametrize(
    "spec, name, gains",
    [
        ("fd:6/node", "BoundaryPD", {}),
        ("galerkin:3", "BoundaryPDRBF", {}),  # the law's own states, ZOH-discretized
        ("fd:6", "BoundaryPD", {"tip_rate_term": False}),  # a measurement with input feedthrough
    ],
)
def test_small_sample_time_converges_to_the_continuous_poles_at_first_order(spec, name, gains):
    model, law = build_model(spec, P), build_controller(name, **gains)
    lam = closed_loop_poles(model, law)
    lam = lam[np.argsort(np.abs(lam))][:6]  # the slow poles (|lambda| T << 1)
    errs = []
    for T in (1e-4, 5e-5, 2.5e-5):
        c = sampled_poles(model, law, T).continuous()
        errs.append(max(np.min(np.abs(c - x)) for x in lam))
    assert errs[-1] < 1.0
    assert 0.4 < errs[1] / errs[0] < 0.6 and 0.4 < errs[2] / errs[1] < 0.6


def _simulate(model, law, T, h, hold, n, seed=0):
    """The sampled loop stepped sample by sample with an ODE solver; returns the lifted states
    (x_k, xi_k, v_{k-1}, ..., v_{k-N}) before each sample.
    """
    fo = model.first_order()
    K, _ = linearize(law, fo.p).minimal()
    iy = [fo.index(s) for s in K.signals]
    A, B, C, D = fo.A, fo.B[:, :2], fo.C[iy], fo.D[np.ix_(iy, [0, 1])]
    d = math.floor(h / T + 1e-9)
    tau = h - d * T
    N = d + (1 if hold == "zoh" else 2)
    x = np.random.default_rng(seed).standard_normal(A.shape[0]) * 1e-3
    xi = np.zeros(K.n_states)
    v = {}

    def w(j, sigma):  # the held output of sample j at local time sigma in [0, T]
        vj, vm = v.get(j, np.zeros(2)), v.get(j - 1, np.zeros(2))
        return vj if hold == "zoh" else vj + sigma / T * (vj - vm)

    states = []
    for k in range(n):
        states.append(np.concatenate([x, xi] + [v.get(k - j, np.zeros(2)) for j in range(1, N + 1)]))
        # u(kT^-): sample k-d-1 at local time T - tau
        y = C @ x + D @ w(k - d - 1, T - tau)
        v[k] = K.C @ xi + K.D @ y
        if K.n_states:
            law_rhs = lambda t, z, y=y: K.A @ z + K.B @ y
            xi = solve_ivp(law_rhs, (0, T), xi, method="DOP853", rtol=1e-12, atol=1e-15).y[:, -1]
        cuts = [(0.0, tau, k - d - 1, T - tau), (tau, T, k - d, -tau)] if tau > 0 else [(0.0, T, k - d, 0.0)]
        for t0, t1, j, shift in cuts:
            x = solve_ivp(
                lambda t, xx, j=j, shift=shift, k=k: A @ xx + B @ w(j, t - k * T + shift),
                (k * T + t0, k * T + t1),
                x,
                method="DOP853",
                rtol=1e-11,
                atol=1e-16,
            ).y[:, -1]
    return np.array(states)


BRUTE = [
    ("fd:6", "BoundaryPD", {"tip_rate_term": False}, 1e-3, 1.7e-3, "zoh"),
    ("fd:6", "BoundaryPD", {"tip_rate_term": False}, 1e-3, 1.7e-3, "foh"),
    ("galerkin:3", "BoundaryPDRBF", {}, 4e-3, 2.3e-3, "zoh"),
    ("galerkin:3", "BoundaryPDRBF", {}, 4e-3, 2.3e-3, "foh"),
    ("galerkin:3", "BoundaryPD", {}, 2e-3, 4e-3, "zoh"),  # a whole number of samples
]


@pytest.mark.parametrize("spec, name, gains, T, h, hold", BRUTE)
def test_lifting_matches_a_sample_by_sample_simulation(spec, name, gains, T, h, hold):
    model, law = build_model(spec, P), build_controller(name, **gains)
    X = _simulate(model, law, T, h, hold, 300)
    M = lift(loop_of(model, law), T, h, hold)
    assert M.shape[0] == X.shape[1]
    pred = X[:-1] @ M.T
    scale = np.linalg.norm(X, axis=1)[1:, None]
    assert np.max(np.abs(pred - X[1:]) / scale) < 1e-7


@pytest.mark.parametrize("spec, T, h, hold", [("galerkin:3", 2e-3, 4e-3, "zoh"), ("fd:6/node", 1e-3, 2.7e-3, "foh")])
def test_growth_of_the_simulated_series_is_the_largest_modulus(spec, T, h, hold):
    """Both cases have a dominant complex pair; the area X_k ^ X_(k+1) that pair spans grows by
    exactly |z|^2 per sample (no oscillation of the estimate).
    """
    model, law = build_model(spec, P), build_controller("BoundaryPD")
    r = sampled_poles(model, law, T, h, hold=hold)
    assert r.eigenvalues[0].imag != 0 and r.moduli[2] < 0.985 * r.moduli[0]
    X = _simulate(model, law, T, h, hold, 402)

    def area(k):
        a, b = X[k], X[k + 1]
        return math.sqrt(max(0.0, (a @ a) * (b @ b) - (a @ b) ** 2))

    rate = (area(400) / area(200)) ** (1 / 400)
    assert rate == pytest.approx(r.max_modulus, rel=5e-4)  # next modulus is 1.5 % lower


def test_delayed_sampled_loop_meets_the_continuous_delay_margin():
    """With T = h*/200 the ZOH adds about T/2 of delay: stable at 0.95 h*, unstable at 1.05 h*."""
    model, law = build_model("fd:6/node", P), build_controller("BoundaryPD")
    h = delay_margin(model, law).delay
    T = h / 200
    assert sampled_poles(model, law, T, 0.95 * h).stable
    assert not sampled_poles(model, law, T, 1.05 * h).stable


def test_fractional_delay_is_continuous_across_whole_samples():
    model, law = build_model("galerkin:3", P), build_controller("BoundaryPD")
    T = 1e-3
    at = sampled_poles(model, law, T, 2 * T).max_modulus
    for h in (2 * T * (1 - 1e-7), 2 * T * (1 + 1e-7)):
        assert sampled_poles(model, law, T, h).max_modulus == pytest.approx(at, rel=1e-5)
    r = sampled_poles(model, law, T, 2.5 * T)
    assert r.delay_samples == 2 and r.fraction == pytest.approx(0.5)


@pytest.mark.parametrize(
    "spec, name, delay, hold",
    [
        ("fd:6/node", "BoundaryPD", 0.0, "zoh"),
        ("galerkin:3", "BoundaryPDRBF", 0.0, "foh"),
        ("galerkin:3", "BoundaryPD", 1e-3, "zoh"),
    ],
)
def test_max_sample_time_is_the_first_loss_of_stability(spec, name, delay, hold):
    model, law = build_model(spec, P), build_controller(name)
    Tm = max_sample_time(model, law, delay, hold=hold)
    assert 0 < Tm < math.inf
    assert not sampled_poles(model, law, 1.001 * Tm, delay, hold=hold).stable
    for T in np.geomspace(max(1e-6, delay / 50), 0.999 * Tm, 8):
        assert sampled_poles(model, law, T, delay, hold=hold).stable


def test_zoh_roughly_doubles_as_half_a_sample_of_delay():
    """A ZOH acts like a delay of about T/2: max sample time near twice the delay margin."""
    model, law = build_model("fd:6/node", P), build_controller("BoundaryPD")
    ratio = max_sample_time(model, law) / delay_margin(model, law).delay
    assert 1.5 < ratio < 2.5


def test_unmeasured_rate_is_refused_or_differenced():
    model, law = build_model("fd:6", P), build_controller("BoundaryPD")
    with pytest.raises(ValueError, match="tip_shear='node'"):
        sampled_poles(model, law, 1e-4)
    with pytest.raises(ValueError, match="tip_shear='node'"):
        max_sample_time(model, law)
    # the backward difference feeds m d_s (v_{k-1} - v_{k-2})/T back: a pole near m d_s / T
    fo = model.first_order()
    md = P.m * fo.D[fo.index("lxxx_L"), 1]
    T = 1e-6
    z = sampled_poles(model, law, T, tip_rate="difference").eigenvalues[0]
    assert z.real == pytest.approx(md / T, rel=2e-2)
    assert max_sample_time(model, law, tip_rate="difference") == 0.0


def test_differenced_rate_on_a_measuring_model_converges_to_the_measured_one():
    model, law = build_model("fd:6/node", P), build_controller("BoundaryPD")
    T = 1e-5
    a = np.sort_complex(sampled_poles(model, law, T).continuous())
    b = sampled_poles(model, law, T, tip_rate="difference").continuous()
    slow = a[np.argsort(np.abs(a))][:6]
    assert max(np.min(np.abs(b - x)) for x in slow) < 0.05


def test_hidden_free_estimate_is_kept_but_not_counted():
    model, law = build_model("fd:6/node", P), build_controller("AdaptiveBoundary")
    r = sampled_poles(model, law, 1e-4)
    assert np.min(np.abs(r.eigenvalues - 1.0)) == 0.0
    assert r.max_modulus < 1.0 and r.stable


def test_arguments_are_checked():
    model, law = build_model("fd:6/node", P), build_controller("BoundaryPD")
    with pytest.raises(TypeError, match="converged_sample_time"):
        sampled_poles(fm.pde_model(P), law, 1e-3)
    with pytest.raises(TypeError, match="converged_sample_time"):
        max_sample_time(fm.pde_model(P), law)
    for bad in (0.0, -1e-3, float("nan"), float("inf"), "1e-3"):
        with pytest.raises(ValueError, match="sample_time"):
            sampled_poles(model, law, bad)
    for bad in (-1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="delay"):
            sampled_poles(model, law, 1e-3, bad)
        with pytest.raises(ValueError, match="delay"):
            max_sample_time(model, law, bad)
    with pytest.raises(ValueError, match="hold"):
        sampled_poles(model, law, 1e-3, hold="triangle")
    with pytest.raises(ValueError, match="tip_rate"):
        sampled_poles(model, law, 1e-3, tip_rate="exact")
    with pytest.raises(ValueError, match="exceeds the limit"):
        sampled_poles(model, law, 1e-6, delay=1e-3)
    with pytest.raises(ValueError, match="theta_d"):
        sampled_poles(model, law, 1e-3, theta_d=float("inf"))


def test_marginal_loop_is_refused_not_guessed():
    """JointPD leaves the top modes of fd:100/node decaying at ~2e-10 1/s: |z| - 1 ~ 1e-18 at small
    T, below round-off, so max_sample_time refuses instead of reporting 0 or a guess.
    """
    model, law = build_model("fd:100/node", P), build_controller("JointPD")
    assert not sampled_poles(model, law, 1e-8).decided
    with pytest.raises(ValueError, match="marginal"):
        max_sample_time(model, law)
