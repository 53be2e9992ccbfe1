"""The Lyapunov functional along simulations: flexmodal.lyapunov.functional, verify_decay,
energy_balance and p_term_drift (docs/lyapunov.md §9).

Every run is short (FD-20/40, a few seconds at the paper's dt = 5e-4, exact integration of the
linear closed loop). Independent checks: W1 and W_alpha recomputed from the FD nodal values by
hand, the observed decay rate against the closed-loop eigenvalues, the drift of the paper's
p-term against the rest balance of the payload.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flexmodal
from flexmodal import PAPER
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.lyapunov import (
    DecayCheck,
    Functional,
    conditions,
    energy_balance,
    functional,
    p_term_drift,
    verify_decay,
)

KP, KD, K = 60.0, 30.0, 20.0
LAW = BoundaryPD(KP, KD, K)


@pytest.fixture(scope="module")
def run20():
    return flexmodal.simulate(flexmodal.fd_model(PAPER, 20, tip_shear="node"), LAW, 4.0)


@pytest.fixture(scope="module")
def run40():
    return flexmodal.simulate(flexmodal.fd_model(PAPER, 40, tip_shear="node"), LAW, 4.0)


@pytest.fixture(scope="module")
def run_p2():
    """Constant tip disturbance p2 = -2 N, no hub disturbance (E4, docs/lyapunov.md §9)."""
    return flexmodal.simulate(flexmodal.fd_model(PAPER, 20, tip_shear="node"), LAW, 8.0, disturbance=(0.0, -2.0))


def _slowest_physical_pole(model):
    cl = ClosedLoop(model, LAW)
    ev = np.linalg.eigvals(cl.jacobian(cl.equilibrium()))
    phys = ev[np.abs(ev) < 2000.0]  # the grid modes of FD-20 sit at |lambda| ~ 5e3-6e3 rad/s
    return phys[np.argmax(phys.real)]


# ------------------------------------------------------------------------------------------------
# the functional itself
# ------------------------------------------------------------------------------------------------
def test_functional_at_rest_start_is_half_kp_e0_squared(run20):
    F = functional(run20, 0.5)
    assert isinstance(F, Functional) and F.variant == "corrected"
    np.testing.assert_allclose(F.t, run20.t_frames)
    # theta = 0, at rest, theta_d = 0.5: only kp e^2/2 = 60*0.25/2 = 7.5 J; W_alpha(0) = 0
    assert F.value[0] == pytest.approx(7.5, abs=1e-12)
    assert F.W1[0] == pytest.approx(0.0, abs=1e-12) and F.Walpha[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(F.value, F.W1 + F.W2c + F.Walpha, rtol=0, atol=1e-14)
    assert F.V is F.value and F.weights is None
    assert F.certificate.feasible and F.certificate.decay_rate == pytest.approx(0.30)
    assert any("frame times" in n for n in F.notes) and any("no RBF weights" in n for n in F.notes)


def test_W1_and_Walpha_by_hand_on_the_fd_nodes(run20):
    """W1 from the nodal sums (trapezoid weights, ghost-node curvatures), W_alpha by another quadrature."""
    N, alpha = 20, 0.5
    dx = PAPER.L / N
    x = np.arange(N + 1) * dx
    F = functional(run20, alpha)
    X = run20.states  # the plant state (q, qdot) at the frames
    q, qd = X[:, : N + 1], X[:, N + 1 :]
    th, th_t = q[:, 0], qd[:, 0]
    y = np.hstack([np.zeros((len(q), 1)), q[:, 1:]])
    y_t = np.hstack([np.zeros((len(q), 1)), qd[:, 1:]])
    l_t = x[None, :] * th_t[:, None] + y_t
    w = np.full(N + 1, dx)
    w[0] = w[-1] = dx / 2
    kappa = np.empty((len(q), N))
    kappa[:, 0] = 2 * y[:, 1] / dx**2
    kappa[:, 1:] = (y[:, 2:] - 2 * y[:, 1:-1] + y[:, :-2]) / dx**2
    W1 = 0.5 * PAPER.rho * (l_t**2 * w).sum(1) + 0.5 * PAPER.EI * (kappa**2 * w[:N]).sum(1)
    np.testing.assert_allclose(F.W1, W1, rtol=1e-9, atol=1e-12 * W1.max())
    # W_alpha: segment midpoints, slope (y_{i+1} - y_i)/dx, mean of the end values of l_t; the
    # integrand x * (linear) * (constant) is quadratic, so Simpson on each segment is exact
    e = th - run20.theta_d
    slope = np.diff(y, axis=1) / dx
    xm = 0.5 * (x[1:] + x[:-1])
    lm = 0.5 * (l_t[:, 1:] + l_t[:, :-1])
    f = lambda xx, ll: xx * ll * (e[:, None] + slope)
    integral = dx / 6 * (f(x[:-1], l_t[:, :-1]) + 4 * f(xm, lm) + f(x[1:], l_t[:, 1:])).sum(1)
    Walpha = alpha * PAPER.rho * integral + alpha * PAPER.Im * e * th_t
    np.testing.assert_allclose(F.Walpha, Walpha, rtol=1e-9, atol=1e-12 * np.abs(Walpha).max())


def test_alpha_zero_and_paper_variant_without_disturbance(run20):
    F0 = functional(run20, 0.0)
    np.testing.assert_allclose(F0.value, F0.W1 + F0.W2c)
    assert F0.certificate is None
    Hp = functional(run20, 0.5, "paper")  # p1 = p2 = 0: the printed H equals V
    np.testing.assert_allclose(Hp.value, functional(run20, 0.5).value, rtol=0, atol=1e-14)
    assert not Hp.certificate.feasible


# ------------------------------------------------------------------------------------------------
# energy identity: W1 + W2c is non-increasing along BoundaryPD
# ------------------------------------------------------------------------------------------------
def test_W1_plus_W2c_nonincreasing_and_identity_residual_is_order_dx(run20, run40):
    b20, b40 = energy_balance(run20), energy_balance(run40)
    for b in (b20, b40):
        assert b.nonincreasing and b.max_increase <= 0.0
        assert b.W[0] == pytest.approx(7.5)
        assert np.all(b.rate <= 1e-12)  # -kd e_t^2 - k u_alpha^2 - EI y_xxx(L)^2
        assert b.relative_residual < 2e-4
    # the FD tip node carries half a cell of beam mass, rho*dx/2: the residual is O(dx)
    assert 1.6 < b20.relative_residual / b40.relative_residual < 2.4


def test_energy_identity_is_exact_on_the_consistent_fe_model():
    r = flexmodal.simulate(flexmodal.fem_model(PAPER, 8), LAW, 2.0)
    b = energy_balance(r)
    assert b.nonincreasing
    assert b.relative_residual < 1e-5  # time quadrature only (Simpson, dt = 5e-4)


# ------------------------------------------------------------------------------------------------
# the certificate along a BoundaryPD run
# ------------------------------------------------------------------------------------------------
def test_corrected_V_decays_at_least_at_the_certified_rate(run20):
    c = verify_decay(run20, alpha=0.5)
    assert isinstance(c, DecayCheck) and c.applies and c.certified
    assert c.certified_rate == pytest.approx(conditions(PAPER, KP, KD, K, 0.5, "corrected").decay_rate)
    assert c.certified_rate == pytest.approx(0.30)
    # tolerance: the run's own energy-identity residual (O(dx), from the FD tip node), here 7e-5 V(0)
    assert c.atol == pytest.approx(energy_balance(run20).max_residual)
    assert c.atol < 1e-4 * c.V0
    env = c.V0 * np.exp(-c.certified_rate * c.t)
    assert np.all(c.V <= env + c.atol)
    assert c.holds and c.holds_strict and c.worst_violation < 0
    assert c.local_holds and c.min_local_rate > c.certified_rate
    assert c.V_min > 0
    assert 0 < c.walpha_ratio < c.report.alpha1  # eq. (L4): |W_alpha| <= alpha1 (W1 + W2c)


def test_observed_rate_is_twice_the_slowest_physical_pole(run20):
    """V is quadratic: along the run it decays like exp(2 Re(lambda_slow) t)."""
    c = verify_decay(run20, alpha=0.5)
    pole = _slowest_physical_pole(flexmodal.fd_model(PAPER, 20, tip_shear="node"))
    assert abs(pole.imag) < 1e-9 and pole.real == pytest.approx(-1.730, abs=2e-3)
    assert c.fitted_rate == pytest.approx(-2 * pole.real, rel=0.01)
    assert c.certified_rate < c.guaranteed_rate < c.fitted_rate


def test_best_alpha_and_the_paper_variant(run20):
    best = verify_decay(run20)  # alpha from best_decay
    assert best.alpha == pytest.approx(0.999, abs=1e-6)
    assert best.certified_rate == pytest.approx(0.44977, abs=1e-4)
    assert best.holds
    paper = verify_decay(run20, variant="paper")
    assert not paper.certified and paper.holds is None and paper.certified_rate is None
    assert paper.alpha == pytest.approx(0.25)
    assert np.isnan(paper.worst_violation) and paper.fitted_rate > 3
    json.dumps(best.to_dict()), json.dumps(paper.to_dict())
    assert "holds" in str(best) and "no certificate" in str(paper)


def test_a_grid_mode_of_the_fd_model_breaks_the_pde_certificate():
    """The certificate is about the PDE. FD-60's highest grid mode decays at only 0.117 1/s
    (amplitude), so V decays at 0.234 1/s < 0.30: reported as a violation, not hidden.
    """
    model = flexmodal.fd_model(PAPER, 60, tip_shear="node")
    cl = ClosedLoop(model, LAW, 0.0)
    ev, vec = np.linalg.eig(cl.jacobian(cl.equilibrium()))
    i = int(np.argmax(ev.real))
    assert abs(ev[i].imag) > 1e4 and -0.2 < ev[i].real < -0.05  # a spurious grid mode
    x0 = np.real(vec[: cl.n, i])
    r = flexmodal.simulate(model, LAW, 6.0, theta_d=0.0, x0=1e-3 * x0 / np.abs(x0).max())
    c = verify_decay(r, alpha=0.5)
    assert c.certified and not c.holds and not c.holds_strict
    assert c.fitted_rate == pytest.approx(-2 * ev[i].real, rel=0.02)
    assert c.fitted_rate < c.certified_rate
    assert c.worst_violation > 0.3 and c.t_worst == pytest.approx(c.t[-1])
    assert any("fails between frames" in n for n in c.notes)


# ------------------------------------------------------------------------------------------------
# E4 (docs/lyapunov.md §9): the paper's H with its p-terms is not bounded below
# ------------------------------------------------------------------------------------------------
def test_paper_H_with_constant_p2_decreases_without_bound(run_p2):
    d = p_term_drift(run_p2)
    EI, p2 = PAPER.EI, -2.0
    # at rest the payload balance EI l_xxx + k l_xxx + p2 = 0 leaves u_alpha = p2/(EI + k) != 0
    assert d.u_alpha_late == pytest.approx(p2 / (EI + K), rel=1e-3)
    assert d.slope_predicted == pytest.approx(-(p2**2) / (EI + K))
    assert d.slope_observed == pytest.approx(d.slope_predicted, rel=1e-3)
    # the paper's computation (W1 + W2)_t = -kd e_t^2 - k u_alpha^2 - EI y_xxx^2 <= 0 does hold
    # (to the FD residual), so H keeps decreasing ... and goes negative, linearly in t
    assert d.max_increase <= 1e-4 * d.H[0]
    assert d.t_negative is not None and d.H_min < 0 and d.H[-1] == pytest.approx(d.H_min)
    late = d.t > 6.0
    assert np.polyfit(d.t[late], d.H[late], 1)[0] == pytest.approx(d.slope_predicted, rel=0.01)
    # the corrected V of the same run stays positive (it settles at the offset equilibrium)
    V = functional(run_p2, 0.25).value
    assert V.min() > 0
    assert "negative from" in str(d)


def test_p_terms_of_the_paper_functional_by_hand(run_p2):
    H = functional(run_p2, 0.25, "paper")
    idx = np.searchsorted(run_p2.t, run_p2.t_frames)
    Iu = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(run_p2.t) * (run_p2["u_alpha"][1:] + run_p2["u_alpha"][:-1]))])
    # Simpson (the code) against the trapezoid (here): they differ by < 1e-6 m during the first,
    # fast milliseconds of the transient; the integral reaches -0.65 m by t = 8 s
    np.testing.assert_allclose(H.u_alpha_integral, Iu[idx], rtol=0, atol=1e-6)
    assert H.u_alpha_integral[-1] < -0.5
    np.testing.assert_allclose(H.p_terms, 2.0 * H.u_alpha_integral)  # -p1 e - p2 int u_alpha, p1 = 0, p2 = -2
    np.testing.assert_allclose(H.value, H.W1 + H.W2c + H.p_terms + H.Walpha, atol=1e-14)
    c = verify_decay(run_p2, 0.5)
    assert not c.applies and any("disturbance" in n for n in c.notes)


# ------------------------------------------------------------------------------------------------
# adaptive law: the weight term
# ------------------------------------------------------------------------------------------------
def test_weight_term_needs_w_star():
    law = BoundaryPDRBF(KP, KD, K)
    r = flexmodal.simulate(flexmodal.fd_model(PAPER, 20, tip_shear="node"), law, 0.25, disturbance="constant")
    F = functional(r, 0.5)
    assert F.weights is None and any("W* are unknown" in n for n in F.notes)
    Fw = functional(r, 0.5, w_star=np.zeros(10))
    What = np.stack([r[f"W{i}_{j}"] for i in (1, 2) for j in range(5)], axis=1)
    idx = np.searchsorted(r.t, r.t_frames)
    expected = (What**2).sum(1)[idx] / (2 * law.learning_rate)
    assert expected[-1] > 0
    np.testing.assert_allclose(Fw.weights, expected)
    np.testing.assert_allclose(Fw.value - F.value, expected, atol=1e-14)
    assert not verify_decay(r, 0.5).applies


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(alpha=-0.1), "alpha"),
        (dict(alpha=float("nan")), "alpha"),
        (dict(alpha="0.5"), "alpha"),
        (dict(alpha=0.5, variant="printed"), "variant"),
        (dict(alpha=0.5, n_cells=0), "n_cells"),
        (dict(alpha=0.5, w_star=np.zeros(10)), "no RBF weights"),
        (dict(alpha=0.5, variant="paper", delta1=0.5), "delta1"),
    ],
)
def test_functional_bad_input(run20, kwargs, match):
    with pytest.raises(ValueError, match=match):
        functional(run20, **kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=0.5, floor=0.0), "floor"),
        (dict(alpha=0.5, atol=-1.0), "atol"),
        (dict(alpha=0.5, variant=None), "variant"),
    ],
)
def test_verify_decay_bad_input(run20, kwargs, match):
    with pytest.raises(ValueError, match=match):
        verify_decay(run20, **kwargs)


def test_a_loaded_result_with_its_model_gives_the_same_functional(run20, tmp_path):
    path = run20.save(tmp_path / "run")
    back = flexmodal.load_result(path, model=flexmodal.fd_model(PAPER, 20, tip_shear="node"))
    np.testing.assert_array_equal(functional(back, 0.5).value, functional(run20, 0.5).value)
    c, c_live = verify_decay(back, alpha=0.5), verify_decay(run20, alpha=0.5)
    assert c.applies and c.holds and c.fitted_rate == c_live.fitted_rate


def test_results_the_functional_cannot_use(run20, tmp_path):
    loaded = flexmodal.load_result(run20.save(tmp_path / "run"))  # no model: no field map
    with pytest.raises(ValueError, match=r"plant states.*load_result\(path, model=...\)"):
        functional(loaded, 0.5)
    # the energy identity needs only the signals
    assert energy_balance(loaded).relative_residual == pytest.approx(energy_balance(run20).relative_residual)
    balanced = flexmodal.simulate(flexmodal.balanced(flexmodal.fem_model(PAPER, 8), 6), LAW, 0.05)
    with pytest.raises(ValueError, match="has no field"):
        functional(balanced, 0.5)
    joint = flexmodal.simulate(flexmodal.fd_model(PAPER, 20, tip_shear="node"), JointPD(KP, KD), 0.05)
    assert functional(joint, 0.5).certificate is None  # kp only: V evaluates, no certificate
    with pytest.raises(ValueError, match="no gain"):
        verify_decay(joint, 0.5)
    at_rest = flexmodal.simulate(flexmodal.fd_model(PAPER, 20, tip_shear="node"), LAW, 0.05, theta_d=0.0)
    with pytest.raises(ValueError, match="V\\(0\\)"):
        verify_decay(at_rest, 0.5)
    with pytest.raises(TypeError, match=r"flexmodal.Result"):
        functional({"t": [0, 1]}, 0.5)
    with pytest.raises(TypeError, match=r"flexmodal.Result"):
        verify_decay(None)
