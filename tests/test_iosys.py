"""flexmodal models, laws and closed loops as python-control I/O systems (flexmodal/iosys.py).

The reference is flexmodal's own engine, reached through a different path: python-control
connects the plant and the law by signal name and integrates them with scipy's LSODA/RK45, while
``simulate`` uses the closed loop's own integrators (matrix exponential, TR-BDF2, ETD2) on a
fixed grid. Agreement to 1e-6 rad checks the law's separate form (references, gains, the
nonlinear part, the projection of bounded states) against the closed loop's.
"""

import warnings

import control
import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis import closed_loop_matrix
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.reference import quintic

LAWS = [BoundaryPD(), JointPD(), BoundaryPDRBF(), AdaptiveBoundary(), RBFNN()]
IDS = [type(c).__name__ for c in LAWS]
DIST = (0.1, 0.05)
THETA_D = 0.5


@pytest.fixture(scope="module")
def fd20():
    # the node shear: a configuration map with its own rate, so that every law has a separate form
    # (on the default force-balance shear the tip-rate laws exist only as closed loops, below)
    return fm.fd_model(fm.PAPER, 20, tip_shear="node")


def _interconnected_theta(model, law, t):
    plant, ctl = fm.to_iosystem(model), law.to_iosystem(model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # unused plant outputs
        sys = control.interconnect([plant, ctl], inplist=["p1", "p2", "theta_d"], outlist=["theta", "tau", "F"])
    z0 = np.concatenate([np.zeros(plant.nstates), law.initial_state(model.p, THETA_D)])
    U = np.vstack([np.full_like(t, DIST[0]), np.full_like(t, DIST[1]), np.full_like(t, THETA_D)])
    method = "RK45" if law.n_states else "LSODA"
    resp = control.input_output_response(
        sys, t, U, z0, solve_ivp_method=method, solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10)
    )
    return resp.outputs[0]


def _compare(model, law, t_final):
    r = fm.simulate(model, law, t_final, dt=1e-4, theta_d=THETA_D, disturbance=DIST)
    t = r.t[::25]
    theta = _interconnected_theta(model, law, t)
    ref = r.signals["theta"][::25]
    assert np.abs(ref).max() > 1e-2  # the hub has moved: the comparison is not of zeros
    np.testing.assert_allclose(theta, ref, rtol=0, atol=1e-6)
    return r


@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_interconnect_of_plant_and_law_reproduces_simulate(fd20, law):
    _compare(fd20, law, 0.05)


@pytest.mark.slow
@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_interconnect_reproduces_simulate_over_one_second(fd20, law):
    r = _compare(fd20, law, 1.0)
    if isinstance(law, AdaptiveBoundary):
        # the payload estimate reaches both projection bounds: the projection is exercised
        assert r.signals["m_hat"].min() == pytest.approx(0.01) and r.signals["m_hat"].max() == pytest.approx(1.0)


@pytest.mark.parametrize("spec", ["fd:20", "fem:8"])
@pytest.mark.parametrize("law", LAWS, ids=IDS)
def test_linearize_of_closed_loop_equals_closed_loop_matrix(spec, law):
    model = fm.build_model(spec, fm.PAPER)
    sys = fm.to_iosystem(model, law, theta_d=THETA_D)
    cl = ClosedLoop(model, law, THETA_D)
    J = closed_loop_matrix(model, law, THETA_D)
    A1 = control.linearize(sys, cl.equilibrium(), [0.0, 0.0], eps=1e-6).A
    if law.is_linear:  # python-control differences the right-hand side: exact for an affine one
        assert np.abs(A1 - J).max() <= 1e-12 * np.abs(J).max()
    else:
        # forward differences err by O(eps): the adaptive law's bilinear m_hat' = -gamma u_alpha s_t
        # (zero gradient at rest) gives eps gamma (d u_alpha)(d s_t), 1.4 % of max|J| on the folded
        # fem:8. One Richardson step (eps, eps/10) removes the O(eps) term.
        A2 = control.linearize(sys, cl.equilibrium(), [0.0, 0.0], eps=1e-7).A
        assert np.abs((10.0 * A2 - A1) / 9.0 - J).max() <= 1e-10 * np.abs(J).max()
    assert sys.nstates == cl.n_z


def test_closed_loop_names_and_fold():
    fem = fm.fem_model(fm.PAPER, 8)
    sys = fm.to_iosystem(fem, BoundaryPDRBF())
    assert sys.input_labels == ["p1", "p2"]
    assert sys.output_labels[-2:] == ["tau", "F"] and "lxxx_L_t" in sys.output_labels  # folded rate
    assert "w_tip" in sys.state_labels and sys.state_labels[-10:] == list(BoundaryPDRBF().state_names)
    # the folded closed loop as a python-control system matches simulate
    law = BoundaryPD()
    r = fm.simulate(fem, law, 0.05, dt=1e-4, theta_d=THETA_D, disturbance=DIST)
    cl = ClosedLoop(fem, law, THETA_D)
    t = r.t[::25]
    sysc = fm.to_iosystem(fem, law, theta_d=THETA_D)
    resp = control.input_output_response(
        sysc,
        t,
        np.vstack([np.full_like(t, DIST[0]), np.full_like(t, DIST[1])]),
        cl.initial_state(),
        solve_ivp_method="LSODA",
        solve_ivp_kwargs=dict(rtol=1e-8, atol=1e-10),
    )
    i = sysc.output_labels.index("theta")
    np.testing.assert_allclose(resp.outputs[i], r.signals["theta"][::25], rtol=0, atol=1e-6)
    np.testing.assert_allclose(
        resp.outputs[sysc.output_labels.index("F")],
        r.signals["F"][::25],
        rtol=0,
        atol=1e-4 * np.abs(r.signals["F"]).max(),
    )  # LSODA's tolerance on the stiff tip


def test_plant_is_the_models_statespace():
    fem = fm.fem_model(fm.PAPER, 6)
    sys = fm.to_iosystem(fem)
    assert sys.input_labels == list(fm.INPUTS) and sys.output_labels == list(fem.output_names)
    ss = fem.statespace()
    x = np.random.default_rng(0).standard_normal(sys.nstates)
    u = np.array([0.3, -0.2, 0.1, 0.05])
    np.testing.assert_allclose(sys.updfcn(0, x, u, {}), ss.A @ x + ss.B @ u)
    np.testing.assert_allclose(sys.outfcn(0, x, u, {}), ss.C @ x + ss.D @ u)
    lin = control.linearize(sys, np.zeros(sys.nstates), np.zeros(4))
    np.testing.assert_allclose(lin.A, ss.A, rtol=1e-9, atol=1e-9 * np.abs(ss.A).max())


def test_law_alone_signals_and_equation():
    law = BoundaryPD(kp=60, kd=30, k=20)
    sys = law.to_iosystem(fm.PAPER)
    assert sys.input_labels == ["lL_t", "lxxx_L", "lxxx_L_t", "theta", "theta_t", "theta_d"]
    assert sys.output_labels == ["tau", "F"] and sys.nstates == 0
    y = dict(lL_t=0.2, lxxx_L=-0.3, lxxx_L_t=1.5, theta=0.1, theta_t=0.4)
    u = np.array([y[s] for s in sys.input_labels[:-1]] + [0.5])
    tau, F = sys.outfcn(0, np.zeros(0), u, {})
    # eq. (C1): tau = -kp e - kd e_t, F = -k (lL_t - lxxx_L) + m lxxx_L_t
    assert tau == pytest.approx(-60 * (0.1 - 0.5) - 30 * 0.4)
    assert F == pytest.approx(-20 * (0.2 + 0.3) + fm.PAPER.m * 1.5)


def test_adaptive_projection_stops_at_the_bounds():
    law = AdaptiveBoundary()
    sys = law.to_iosystem(fm.PAPER)
    names = sys.input_labels
    y = dict(lL_t=1.0, lxxx_L=0.0, lxxx_L_t=1.0, theta=0.0, theta_t=0.0, theta_d=0.5)
    u = np.array([y[s] for s in names])
    # m_hat' = -gamma u_alpha lxxx_L_t < 0: moving down inside, held at the lower bound
    assert sys.updfcn(0, np.array([0.5]), u, {})[0] == pytest.approx(-200.0)
    assert sys.updfcn(0, np.array([0.01]), u, {})[0] == 0.0
    assert sys.updfcn(0, np.array([1.0]), u, {})[0] == pytest.approx(-200.0)


def test_law_on_force_balance_shear_names_the_fold():
    fem = fm.fem_model(fm.PAPER, 8)
    with pytest.raises(ValueError, match=r"lxxx_L_t.*fold.*to_iosystem\(model, controller\)"):
        BoundaryPD().to_iosystem(fem)
    # without the rate the law has a separate form on the same model
    assert BoundaryPD(tip_rate_term=False).to_iosystem(fem).ninputs == 5


def _moving_compare(model, law, t_final):
    """python-control's LSODA/RK45 on the exported closed loop against simulate, quintic reference."""
    ref = quintic(THETA_D, 0.3)
    r = fm.simulate(model, law, t_final, dt=1e-3, theta_d=ref, disturbance=DIST, rtol=1e-10)
    sys = fm.to_iosystem(model, law, theta_d=ref)
    t = r.t
    resp = control.input_output_response(
        sys,
        t,
        np.vstack([np.full_like(t, DIST[0]), np.full_like(t, DIST[1])]),
        ClosedLoop(model, law, ref).initial_state(),
        solve_ivp_method="LSODA" if law.n_states == 0 else "RK45",
        solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12, max_step=1e-2),
    )
    out = {nm: resp.outputs[sys.output_labels.index(nm)] for nm in ("theta", "tau", "F", "theta_d", "theta_d_t")}
    return r, out


@pytest.mark.parametrize(
    "spec, law",
    [("galerkin:3", BoundaryPD()), ("fem:4", BoundaryPD()), ("galerkin:3", BoundaryPDRBF())],
    ids=["galerkin3-BoundaryPD", "fem4-BoundaryPD-folded", "galerkin3-BoundaryPDRBF"],
)
def test_moving_reference_is_carried_by_the_closed_loop(spec, law):
    # measured: |d theta| <= 2e-11 rad, |d tau|, |d F| <= 3e-8 of their peaks (both integrators
    # at rtol 1e-10); the step the export used to take instead is 0.29 rad away here
    model = fm.build_model(spec, fm.PAPER)
    r, out = _moving_compare(model, law, 0.5)
    np.testing.assert_allclose(out["theta_d"], r["theta_d"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(out["theta_d_t"], quintic(THETA_D, 0.3)(r.t)[1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(out["theta"], r["theta"], rtol=0, atol=1e-8)
    for u in ("tau", "F"):
        np.testing.assert_allclose(out[u], r[u], rtol=0, atol=1e-6 * np.abs(r[u]).max())
    step = fm.simulate(model, law, 0.5, dt=1e-3, theta_d=THETA_D, disturbance=DIST)
    assert np.abs(step["theta"] - r["theta"]).max() > 0.1  # the reference matters: a step is far off


def test_moving_reference_outputs_and_set_point_outputs():
    g3 = fm.galerkin(fm.PAPER, 3)
    fixed = fm.to_iosystem(g3, BoundaryPD())
    moving = fm.to_iosystem(g3, BoundaryPD(), theta_d=quintic(THETA_D, 0.3))
    assert moving.output_labels == fixed.output_labels + ["theta_d", "theta_d_t", "theta_d_tt"]
    assert moving.input_labels == fixed.input_labels == ["p1", "p2"]
