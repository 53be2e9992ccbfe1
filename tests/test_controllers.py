"""Unit tests of the control laws (docs/controllers.md): every law against values evaluated by hand,
numpy and casadi backends alike, the closed-loop assembly, and parameter validation.

The hand values use one measurement point throughout (PAPER parameters, theta_d = 0.5 rad):

    theta = 0.3, theta_t = 0.7, lL = 0.35, lL_t = 0.4, lxxx_L = -0.25, lxxx_L_t = 2.0
    => e = theta - theta_d = -0.2, e_t = 0.7, u_alpha = lL_t - lxxx_L = 0.65
"""

import math

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.controllers import (
    RBF_CENTRES,
    RBFNN,
    AdaptiveBoundary,
    BoundaryPD,
    BoundaryPDRBF,
    Controller,
    JointPD,
    OpenLoop,
    rbf_features,
)
from flexmodal.controllers.backend import CASADI, NUMPY
from flexmodal.controllers.base import references
from flexmodal.engine.closed_loop import ClosedLoop

P = fm.PAPER  # EI 3, m 0.15, Im 0.1, L 1, rho 0.21
TH_D = 0.5
Y = {"theta": 0.3, "theta_t": 0.7, "lL": 0.35, "lL_t": 0.4, "lxxx_L": -0.25, "lxxx_L_t": 2.0}
E, E_T, U_ALPHA = -0.2, 0.7, 0.65
W1 = [0.1, 0.2, 0.3, 0.4, 0.5]
W2 = [-0.5, 0.4, -0.3, 0.2, -0.1]

# phi_j = exp(-|x_nn - c_j|^2 / (2 b^2)) with b = 0.5, i.e. exp(-2 |x_nn - c_j|^2), at
# x_nn = (e, e_t, theta_d, 0, 0) = (-0.2, 0.7, 0.5, 0, 0); centre j is column j of docs/controllers.md (C2).
#   c1 = (-2.5, -2, -1.5, -1, -0.5):   d = ( 2.3,  2.7,  2.0,  1.0,  0.5) -> |d|^2 = 5.29 + 7.29 + 4 + 1 + 0.25 = 17.83
#   c2 = (-1.5, -1, -0.75, -0.5, -0.25): d = (1.3, 1.7, 1.25, 0.5, 0.25) -> 1.69 + 2.89 + 1.5625 + 0.25 + 0.0625 = 6.455
#   c3 = 0:                              d = (-0.2, 0.7, 0.5, 0, 0)      -> 0.04 + 0.49 + 0.25 = 0.78
#   c4 = (1.5, 1, 0.75, 0.5, 0.25):      d = (-1.7, -0.3, -0.25, -0.5, -0.25)
#                                        -> 2.89 + 0.09 + 0.0625 + 0.25 + 0.0625 = 3.355
#   c5 = (2.5, 2, 1.5, 1, 0.5):          d = (-2.7, -1.3, -1.0, -1.0, -0.5) -> 7.29 + 1.69 + 1 + 1 + 0.25 = 11.23
PHI = [math.exp(-2 * 17.83), math.exp(-2 * 6.455), math.exp(-2 * 0.78), math.exp(-2 * 3.355), math.exp(-2 * 11.23)]
P1_HAT = sum(w * f for w, f in zip(W1, PHI, strict=True))  # = 0.3 exp(-1.56) + 0.4 exp(-6.71) + ... ~ 0.0636
P2_HAT = sum(w * f for w, f in zip(W2, PHI, strict=True))


def law(ctrl, y, xi=(), theta_d=TH_D, p=P, xp=NUMPY):
    """(tau, F) of a controller at measurements y, from its declared gains and nonlinear hooks.

    u = G (y - y_d) + u_nl + (0, c_nl l_xxxt(L)), the interface of flexmodal.controllers.base.
    """
    ref = references(p, theta_d)
    u = {"tau": 0.0, "F": 0.0}
    for (inp, sig), g in ctrl.gains(p).items():
        u[inp] = u[inp] + g * (y[sig] - ref.get(sig, 0.0))
    tau_nl, F_nl, c_nl = ctrl.nl_output(list(xi), y, theta_d, p, xp)
    tip = c_nl * y["lxxx_L_t"] if c_nl is not None and not (np.isscalar(c_nl) and c_nl == 0.0) else 0.0
    return u["tau"] + tau_nl, u["F"] + F_nl + tip


# ------------------------------------------------------------------------------------------------
# the RBF features
# ------------------------------------------------------------------------------------------------
def test_rbf_centres_are_the_documented_table():
    assert RBF_CENTRES.shape == (5, 5)
    np.testing.assert_array_equal(RBF_CENTRES[:, 2], 0.0)  # neuron 3 sits at the origin
    np.testing.assert_array_equal(RBF_CENTRES[0], [-2.5, -1.5, 0, 1.5, 2.5])  # row i = input i
    np.testing.assert_array_equal(RBF_CENTRES[:, 4], [2.5, 2, 1.5, 1, 0.5])  # column j = centre j


def test_rbf_features_by_hand():
    phi = rbf_features([E, E_T, TH_D, 0.0, 0.0], width=0.5)
    np.testing.assert_allclose(phi, PHI, rtol=1e-13, atol=0)
    assert phi[2] == pytest.approx(0.2101361, rel=1e-6)  # exp(-1.56)
    # width b enters as 2 b^2: b = 1 gives exp(-|d|^2 / 2), a quarter of every exponent at b = 0.5
    phi1 = rbf_features([E, E_T, TH_D, 0.0, 0.0], width=1.0)
    np.testing.assert_allclose(phi1, np.power(PHI, 0.25), rtol=1e-12)


def test_rbf_features_batched_over_time():
    e = np.array([-0.5, -0.2, 0.0])
    et = np.array([0.0, 0.7, 1.0])
    phi = rbf_features([e, et, TH_D + 0 * e, 0 * e, 0 * e])
    for k in range(3):
        np.testing.assert_allclose([f[k] for f in phi], rbf_features([e[k], et[k], TH_D, 0.0, 0.0]), rtol=1e-14)


# ------------------------------------------------------------------------------------------------
# linear laws
# ------------------------------------------------------------------------------------------------
def test_joint_pd_by_hand():
    c = JointPD(kp=60, kd=30)
    assert c.gains(P) == {("tau", "theta"): -60.0, ("tau", "theta_t"): -30.0}
    tau, F = law(c, Y)
    # tau = -kp e - kd e_t = -60 (-0.2) - 30 (0.7) = 12 - 21 = -9
    assert tau == pytest.approx(-9.0, abs=1e-14)
    assert F == 0.0
    assert c.is_linear and not c.uses_tip_rate(P)


def test_boundary_pd_gains_and_values_by_hand():
    c = BoundaryPD(kp=60, kd=30, k=20)
    assert c.gains(P) == {
        ("tau", "theta"): -60.0,
        ("tau", "theta_t"): -30.0,
        ("F", "lL_t"): -20.0,
        ("F", "lxxx_L"): 20.0,
        ("F", "lxxx_L_t"): 0.15,
    }  # m = 0.15 kg
    tau, F = law(c, Y)
    assert tau == pytest.approx(-9.0, abs=1e-14)
    # F = -k u_alpha + m l_xxxt(L) = -20 (0.65) + 0.15 (2.0) = -13 + 0.3 = -12.7
    assert F == pytest.approx(-12.7, abs=1e-13)
    assert c.uses_tip_rate(P) and c.tip_rate_gain(P) == 0.15
    assert set(c.reads(P)) == {"theta", "theta_t", "lL_t", "lxxx_L", "lxxx_L_t"}


def test_boundary_pd_without_tip_rate_term():
    c = BoundaryPD(tip_rate_term=False)
    assert ("F", "lxxx_L_t") not in c.gains(P)
    # F = -20 (0.65) = -13
    assert law(c, Y)[1] == pytest.approx(-13.0, abs=1e-13)
    assert not c.uses_tip_rate(P)


def test_boundary_pd_tip_rate_gain_is_the_models_payload():
    p = P.with_(m=0.4)
    assert BoundaryPD().gains(p)[("F", "lxxx_L_t")] == 0.4
    # F = -13 + 0.4 * 2 = -12.2
    assert law(BoundaryPD(), Y, p=p)[1] == pytest.approx(-12.2, abs=1e-13)


def test_zero_controller():
    with pytest.raises(TypeError, match="abstract"):
        Controller()  # the base has no gains: a law must define them
    c = OpenLoop()
    assert c.gains(P) == {} and c.n_states == 0 and c.is_linear
    assert law(c, Y) == (0.0, 0.0)


# ------------------------------------------------------------------------------------------------
# the proposed law: boundary PD + RBF compensator
# ------------------------------------------------------------------------------------------------
def test_boundary_pd_rbf_output_consistent_sign():
    c = BoundaryPDRBF()  # kp 60, kd 30, k 20, lambda 200, sigma 0.01, alpha 0, b 0.5
    p1, p2 = c.estimates(W1 + W2, Y, TH_D)
    assert p1 == pytest.approx(P1_HAT, rel=1e-13) and p2 == pytest.approx(P2_HAT, rel=1e-13)
    assert P1_HAT == pytest.approx(
        0.1 * math.exp(-35.66)
        + 0.2 * math.exp(-12.91)
        + 0.3 * math.exp(-1.56)
        + 0.4 * math.exp(-6.71)
        + 0.5 * math.exp(-22.46),
        rel=1e-14,
    )
    assert P1_HAT == pytest.approx(0.063528782, abs=1e-9)  # dominated by neuron 3: 0.3 * 0.2101361
    tau, F = law(c, Y, W1 + W2)
    # tau = -kp e - kd e_t - p1_hat = -9 - p1_hat;  F = -k u_alpha + m l_xxxt - p2_hat = -12.7 - p2_hat
    assert tau == pytest.approx(-9.0 - P1_HAT, abs=1e-13)
    assert F == pytest.approx(-12.7 - P2_HAT, abs=1e-13)


def test_boundary_pd_rbf_output_paper_sign():
    c = BoundaryPDRBF(paper_sign=True)
    tau, F = law(c, Y, W1 + W2)
    # the printed law: tau = ... + p1_hat, F = ... + p2_hat
    assert tau == pytest.approx(-9.0 + P1_HAT, abs=1e-13)
    assert F == pytest.approx(-12.7 + P2_HAT, abs=1e-13)


@pytest.mark.parametrize("alpha", [0.0, 0.25])
def test_boundary_pd_rbf_weight_law(alpha):
    lam, sig = 200.0, 0.01
    c = BoundaryPDRBF(learning_rate=lam, sigma=sig, regressor_alpha=alpha)
    d = np.asarray(c.nl_state_derivative(W1 + W2, Y, TH_D, P))
    # W1_t = lambda [phi (e_t + alpha e) - sigma W1],  W2_t = lambda [phi u_alpha - sigma W2]
    r1 = E_T + alpha * E  # 0.7 (alpha 0) or 0.7 - 0.05 = 0.65 (alpha 0.25)
    want1 = [lam * (f * r1 - sig * w) for f, w in zip(PHI, W1, strict=True)]
    want2 = [lam * (f * U_ALPHA - sig * w) for f, w in zip(PHI, W2, strict=True)]
    np.testing.assert_allclose(d, want1 + want2, rtol=1e-12, atol=1e-14)
    # neuron 3, alpha 0: 200 (exp(-1.56) 0.7 - 0.01 0.3) = 200 (0.147095 - 0.003) = 28.819
    if alpha == 0.0:
        assert d[2] == pytest.approx(200 * (math.exp(-1.56) * 0.7 - 0.003), rel=1e-12)
        assert d[2] == pytest.approx(28.819, abs=1e-3)


def test_boundary_pd_rbf_paper_sign_flips_the_regressor_not_the_leak():
    """paper_sign=True is the consistent law with the network estimating -p_i (W' = -W): the
    regressor term changes sign, the sigma-leak stays a leak (-lambda sigma W').
    """
    lam, sig = 200.0, 0.01
    c = BoundaryPDRBF(paper_sign=True)
    d = np.asarray(c.nl_state_derivative(W1 + W2, Y, TH_D, P))
    want = [-lam * f * E_T - lam * sig * w for f, w in zip(PHI, W1, strict=True)]
    want += [-lam * f * U_ALPHA - lam * sig * w for f, w in zip(PHI, W2, strict=True)]
    np.testing.assert_allclose(d, want, rtol=1e-12, atol=1e-14)
    # mirror symmetry: (W, consistent) and (-W, paper) give the same inputs and opposite rates
    cc = BoundaryPDRBF()
    negW = [-w for w in W1 + W2]
    np.testing.assert_allclose(law(c, Y, negW), law(cc, Y, W1 + W2), rtol=1e-14)
    np.testing.assert_allclose(
        c.nl_state_derivative(negW, Y, TH_D, P), -np.asarray(cc.nl_state_derivative(W1 + W2, Y, TH_D, P)), rtol=1e-13
    )


def test_boundary_pd_rbf_states_and_initial_weights():
    c = BoundaryPDRBF()
    assert c.state_names == tuple(f"W1_{j}" for j in range(5)) + tuple(f"W2_{j}" for j in range(5))
    np.testing.assert_array_equal(c.initial_state(P, TH_D), np.zeros(10))  # "initial compensation 0"
    assert not c.is_linear and c.uses_tip_rate(P)


# ------------------------------------------------------------------------------------------------
# reconstruction of ref. [5]: adaptive payload estimate with projection
# ------------------------------------------------------------------------------------------------
def test_adaptive_boundary_by_hand():
    c = AdaptiveBoundary(kp=60, kd=30, k=20, gamma=200, m_hat0=0.1, m_bounds=(0.01, 1.0))
    assert c.gains(P) == {
        ("tau", "theta"): -60.0,
        ("tau", "theta_t"): -30.0,
        ("F", "lL_t"): -20.0,
        ("F", "lxxx_L"): 20.0,
    }  # the tip-rate gain is the state m_hat, not m
    np.testing.assert_array_equal(c.initial_state(P, TH_D), [0.1])
    tau, F = law(c, Y, [0.1])
    assert tau == pytest.approx(-9.0, abs=1e-14)
    # F = -k u_alpha + m_hat l_xxxt = -13 + 0.1 (2.0) = -12.8
    assert F == pytest.approx(-12.8, abs=1e-13)
    # m_hat_t = -gamma u_alpha l_xxxt = -200 (0.65) (2.0) = -260
    d = np.asarray(c.nl_state_derivative([0.1], Y, TH_D, P))
    np.testing.assert_allclose(d, [-260.0], rtol=1e-14)
    assert c.uses_tip_rate(P) and c.nonlinear_tip_rate


def test_adaptive_boundary_projection():
    c = AdaptiveBoundary(m_hat0=0.15, m_bounds=(0.1, 0.2))
    lo, hi = c.state_bounds(P)
    np.testing.assert_array_equal(lo, [0.1])
    np.testing.assert_array_equal(hi, [0.2])
    cl = ClosedLoop(fm.fd_model(P, 8), c, TH_D)
    for raw, want in ((-5.0, 0.1), (0.17, 0.17), (7.0, 0.2)):
        z = cl.initial_state()
        z[cl.i_xi] = raw
        assert cl.project(z)[cl.i_xi] == want
    # along a run m_hat is driven onto its bounds and stays inside them
    r = fm.simulate(fm.fd_model(P, 8), c, 1.0, dt=1e-3)
    mh = r["m_hat"]
    assert mh.min() >= 0.1 - 1e-15 and mh.max() <= 0.2 + 1e-15
    assert np.any(np.isclose(mh, 0.1)) or np.any(np.isclose(mh, 0.2))  # the bound was active


# ------------------------------------------------------------------------------------------------
# reconstruction of ref. [8]: NN backstepping on (theta, l(L))
# ------------------------------------------------------------------------------------------------
def test_rbfnn_gains_by_hand():
    c = RBFNN(k1=(2.0, 2.0), k2=(30.0, 20.0), gamma=200.0, sigma=0.01)
    # u_i = -z1_i - K2_i (xi_t_i + K1_i z1_i): theta gain -(1 + 30*2) = -61, l(L) gain -(1 + 20*2) = -41
    assert c.gains(P) == {("tau", "theta"): -61.0, ("tau", "theta_t"): -30.0, ("F", "lL"): -41.0, ("F", "lL_t"): -20.0}


def test_rbfnn_values_by_hand():
    c = RBFNN()
    Wt, WF = W1, W2
    tau, F = law(c, Y, Wt + WF)
    # z1 = (theta - theta_d, lL - L theta_d) = (-0.2, -0.15); z2 = xi_t + K1 z1 = (0.7 - 0.4, 0.4 - 0.3) = (0.3, 0.1)
    # u = -z1 - K2 z2 + W^T S: tau = 0.2 - 30 (0.3) + W_tau.S = -8.8 + ..., F = 0.15 - 20 (0.1) = -1.85 + ...
    S = PHI  # same Gaussians, Z = (e, e_t, theta_d, 0, 0)
    assert tau == pytest.approx(-8.8 + sum(w * s for w, s in zip(Wt, S, strict=True)), abs=1e-13)
    assert F == pytest.approx(-1.85 + sum(w * s for w, s in zip(WF, S, strict=True)), abs=1e-13)
    # W_i_t = -Gamma (S z2_i + sigma W_i)
    d = np.asarray(c.nl_state_derivative(Wt + WF, Y, TH_D, P))
    want = [-200 * (s * 0.3 + 0.01 * w) for s, w in zip(S, Wt, strict=True)] + [
        -200 * (s * 0.1 + 0.01 * w) for s, w in zip(S, WF, strict=True)
    ]
    np.testing.assert_allclose(d, want, rtol=1e-12, atol=1e-14)
    assert not c.uses_tip_rate(P)


# ------------------------------------------------------------------------------------------------
# numpy and casadi backends give the same numbers
# ------------------------------------------------------------------------------------------------
NONLINEAR = [BoundaryPDRBF(), BoundaryPDRBF(paper_sign=True, regressor_alpha=0.25), AdaptiveBoundary(), RBFNN()]


@pytest.mark.parametrize("ctrl", NONLINEAR, ids=lambda c: type(c).__name__)
def test_numpy_and_casadi_hooks_agree(ctrl):
    import casadi as ca

    n = ctrl.n_states
    xi_num = (W1 + W2)[:n] if n == 10 else [0.1]
    names = sorted(Y)
    xs = ca.SX.sym("xi", n)
    ys = {nm: ca.SX.sym(nm) for nm in names}
    out = ctrl.nl_output([xs[j] for j in range(n)], ys, TH_D, P, CASADI)
    der = ctrl.nl_state_derivative([xs[j] for j in range(n)], ys, TH_D, P, CASADI)
    f = ca.Function("f", [xs] + [ys[nm] for nm in names], [ca.vertcat(*[ca.SX(o) for o in out]), der])
    o_ca, d_ca = f(np.array(xi_num), *[Y[nm] for nm in names])
    o_np = ctrl.nl_output(xi_num, Y, TH_D, P, NUMPY)
    d_np = ctrl.nl_state_derivative(xi_num, Y, TH_D, P, NUMPY)
    np.testing.assert_allclose(np.array(o_ca.full()).ravel(), np.array(o_np, dtype=float), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.array(d_ca.full()).ravel(), np.asarray(d_np, dtype=float), rtol=1e-13, atol=1e-15)


MODELS = {"fd": lambda: fm.fd_model(P, 8), "fem-flux": lambda: fm.fem_model(P, 4)}
ALL = [JointPD(), BoundaryPD(), BoundaryPD(tip_rate_term=False)] + NONLINEAR


@pytest.mark.parametrize("model", list(MODELS), ids=str)
@pytest.mark.parametrize("ctrl", ALL, ids=lambda c: type(c).__name__)
def test_closed_loop_numpy_and_casadi_agree(model, ctrl):
    cl = ClosedLoop(MODELS[model](), ctrl, TH_D)
    rng = np.random.default_rng(3)
    z = cl.initial_state() + 0.1 * rng.standard_normal(cl.n_z)
    d = np.array([0.3, -0.2])
    f_ca = np.array(cl.casadi_functions()[0](z, d).full()).ravel()
    np.testing.assert_allclose(f_ca, cl.rhs(z, d), rtol=1e-10, atol=1e-9 * np.abs(f_ca).max())


@pytest.mark.parametrize("model", list(MODELS), ids=str)
@pytest.mark.parametrize("ctrl", ALL, ids=lambda c: type(c).__name__)
def test_closed_loop_applies_the_law(model, ctrl):
    """The closed loop's inputs are the law applied to the closed loop's own signals (on the folded
    FE model lxxx_L_t is the folded shear rate, and F = -k u_alpha + m s_t - p2_hat holds exactly).
    """
    cl = ClosedLoop(MODELS[model](), ctrl, TH_D)
    rng = np.random.default_rng(5)
    z = cl.initial_state() + 0.1 * rng.standard_normal(cl.n_z)
    _, sig = cl.evaluate(z, np.array([0.3, -0.2]))
    y = {k: float(v) for k, v in sig.items()}
    xi = list(z[cl.i_xi :])
    tau, F = law(ctrl, y, xi)
    assert y["tau"] == pytest.approx(tau, rel=1e-9, abs=1e-9)
    assert y["F"] == pytest.approx(F, rel=1e-9, abs=1e-9)


def test_closed_loop_batched_evaluation_equals_pointwise():
    cl = ClosedLoop(fm.fem_model(P, 4), BoundaryPDRBF(), TH_D)
    rng = np.random.default_rng(7)
    Z = cl.initial_state()[:, None] + 0.1 * rng.standard_normal((cl.n_z, 5))
    D = np.vstack([np.linspace(0, 1, 5), -np.linspace(0, 1, 5)])
    zd, sig = cl.evaluate(Z, D)
    for k in range(5):
        zk, sk = cl.evaluate(Z[:, k], D[:, k])
        np.testing.assert_allclose(zd[:, k], zk, rtol=1e-12, atol=1e-12 * np.abs(zk).max())
        for nm in ("tau", "F", "lxxx_L_t", "theta"):
            assert np.asarray(sig[nm])[k] == pytest.approx(float(sk[nm]), rel=1e-12, abs=1e-12)


# ------------------------------------------------------------------------------------------------
# bad parameters
# ------------------------------------------------------------------------------------------------
BAD = [
    (JointPD, dict(kp=-1.0), "kp"),
    (JointPD, dict(kd=0.0), "kd"),
    (JointPD, dict(kp=float("nan")), "kp"),
    (JointPD, dict(kp="60"), "kp"),
    (BoundaryPD, dict(k=0.0), "k"),
    (BoundaryPD, dict(k=float("inf")), "k"),
    (BoundaryPDRBF, dict(learning_rate=0.0), "learning_rate"),
    (BoundaryPDRBF, dict(sigma=-0.1), "sigma"),
    (BoundaryPDRBF, dict(regressor_alpha=-0.25), "regressor_alpha"),
    (BoundaryPDRBF, dict(width=0.0), "width"),
    (BoundaryPDRBF, dict(kd=-30.0), "kd"),
    (AdaptiveBoundary, dict(gamma=0.0), "gamma"),
    (AdaptiveBoundary, dict(m_bounds=(0.5, 0.1), m_hat0=0.3), "m_bounds"),
    (AdaptiveBoundary, dict(m_bounds=(0.0, 1.0)), "m_bounds"),
    (AdaptiveBoundary, dict(m_hat0=2.0), "m_hat0"),
    (RBFNN, dict(k1=(2.0,)), "k1"),
    (RBFNN, dict(k2=(30.0, -20.0)), "k2"),
    (RBFNN, dict(gamma=-1.0), "gamma"),
    (RBFNN, dict(sigma=-0.01), "sigma"),
]


@pytest.mark.parametrize("cls,kw,name", BAD, ids=[f"{c.__name__}-{n}" for c, _, n in BAD])
def test_bad_parameters_raise_value_error(cls, kw, name):
    with pytest.raises(ValueError, match=name):
        cls(**kw)


def test_zero_sigma_is_allowed():
    assert BoundaryPDRBF(sigma=0.0).sigma == 0.0
    assert RBFNN(sigma=0.0).sigma == 0.0


def test_closed_loop_rejects_non_controllers_and_bad_set_points():
    with pytest.raises(TypeError, match="Controller"):
        ClosedLoop(fm.fd_model(P, 8), "BoundaryPD", TH_D)
    for bad in (float("nan"), float("inf"), "0.5", None):
        with pytest.raises(ValueError, match="theta_d"):
            ClosedLoop(fm.fd_model(P, 8), BoundaryPD(), bad)


def test_describe_lists_the_parameters():
    d = BoundaryPDRBF(kp=50).describe()
    assert d["controller"] == "BoundaryPDRBF" and d["kp"] == 50.0 and d["learning_rate"] == 200.0
    assert d["paper_sign"] is False and "state_names" not in d
    assert AdaptiveBoundary().describe()["m_bounds"] == repr((0.01, 1.0))
