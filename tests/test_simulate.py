"""Closed-loop simulation (docs/simulation.md): every law on every model type, convergence at the
paper's step, energy conservation and the closed-loop energy identity, the explicit method's
limit, divergence reports, input validation, results and files, disturbances.

The default run excludes ``@pytest.mark.slow`` (full-length versions of the same checks).
"""

import json
import math
import os
import re

import numpy as np
import pytest
import scipy.linalg as sla

import flexmodal as fm
import flexmodal.engine.result
from flexmodal import ClosedLoop, Result, SimulationDiverged, load_result, simulate
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD, OpenLoop
from flexmodal.disturbances import PRESETS, Constant, FromCallable, Sinusoidal, as_disturbance
from flexmodal.engine.integrate import explicit_step_limit
from flexmodal.engine.result import SETTLING_BAND
from flexmodal.system import FirstOrderSystem

P = fm.PAPER
TH_D = 0.5
DT = 5e-4  # the paper's step


def _assumed_modes():
    return fm.assumed_modes


def _galerkin():
    return fm.galerkin


def _balanced():
    return fm.balanced


def max_real_part(model, ctrl, theta_d=TH_D):
    """Largest real part of the closed loop's eigenvalues, linearized at its rest point."""
    cl = ClosedLoop(model, ctrl, theta_d)
    lam = np.linalg.eigvals(cl.jacobian(cl.equilibrium()))
    return lam.real.max(), np.abs(lam).max()


# ------------------------------------------------------------------------------------------------
# every controller on every model type
# ------------------------------------------------------------------------------------------------
COARSE = {
    "fd": lambda: fm.fd_model(P, 10, tip_shear="node"),
    "fem": lambda: fm.fem_model(P, 4),
    "assumed-modes": lambda: _assumed_modes()(P, 3),
    "galerkin": lambda: _galerkin()(P, 3),
    "balanced": lambda: _balanced()(fm.fem_model(P, 8), 6),
}
CONTROLLERS = [
    JointPD(),
    BoundaryPD(),
    BoundaryPD(tip_rate_term=False),
    BoundaryPDRBF(),
    BoundaryPDRBF(paper_sign=True),
    AdaptiveBoundary(),
    RBFNN(),
]
CTRL_IDS = [
    "JointPD",
    "BoundaryPD",
    "BoundaryPD-no-tip-rate",
    "BoundaryPDRBF",
    "BoundaryPDRBF-paper-sign",
    "AdaptiveBoundary",
    "RBFNN",
]


@pytest.mark.parametrize("kind", list(COARSE))
@pytest.mark.parametrize("ctrl", CONTROLLERS, ids=CTRL_IDS)
def test_every_controller_runs_on_every_model_type(kind, ctrl):
    model = COARSE[kind]()
    re_max, scale = max_real_part(model, ctrl)
    # all these coarse closed loops are stable or marginal (JointPD leaves vibration undamped,
    # the adaptive payload estimate is a neutral direction at rest)
    assert re_max <= 1e-9 * scale, f"{model.name} + {type(ctrl).__name__}: max Re = {re_max:g}"
    r = simulate(model, ctrl, 0.3, dt=1e-3, disturbance="constant")
    for nm in ("theta", "theta_t", "yL", "lL", "lxxx_L", "tau", "F", "p1", "p2", "e", "u_alpha"):
        assert np.all(np.isfinite(r[nm])), nm
    assert r["theta"].shape == r.t.shape == (301,)
    assert 0.0 < r["theta"][-1] < 1.0  # on its way to theta_d
    assert r["tau"][0] == pytest.approx(ctrl_initial_torque(ctrl), rel=1e-9)
    for nm in ctrl.state_names:
        assert nm in r
    assert r.meta["controller"]["controller"] == type(ctrl).__name__


def ctrl_initial_torque(ctrl):
    """tau(0) from rest at theta = 0: -kp (0 - theta_d), plus the NN terms (zero weights)."""
    if isinstance(ctrl, RBFNN):
        return (1 + ctrl.k2[0] * ctrl.k1[0]) * TH_D  # -(1 + K2 K1) z1 with z1 = -theta_d
    return ctrl.kp * TH_D


# docs/architecture.md ("The tip shear is part of each model's equations"): the boundary laws are dissipative
# only if the shear they feed back is the force the discrete beam actually exerts on the payload. A shape-function
# derivative (FE "element" shear, a polynomial assumed-mode basis) is not, and the loop is unstable.
UNSTABLE = [
    ("fem-element", lambda: fm.fem_model(P, 8, tip_shear="element"), BoundaryPD()),
    ("fem-element", lambda: fm.fem_model(P, 8, tip_shear="element"), BoundaryPD(tip_rate_term=False)),
    ("fem-element", lambda: fm.fem_model(P, 8, tip_shear="element"), BoundaryPDRBF()),
    ("fem-element", lambda: fm.fem_model(P, 8, tip_shear="element"), AdaptiveBoundary()),
    ("amm-polynomial", lambda: _assumed_modes()(P, 4, basis="polynomial"), BoundaryPD()),
    ("amm-polynomial", lambda: _assumed_modes()(P, 4, basis="polynomial"), BoundaryPDRBF()),
    ("amm-polynomial", lambda: _assumed_modes()(P, 4, basis="polynomial"), AdaptiveBoundary()),
]


@pytest.mark.parametrize(
    "name,build,ctrl", UNSTABLE, ids=[f"{n}-{type(c).__name__}-{i}" for i, (n, _, c) in enumerate(UNSTABLE)]
)
def test_naive_tip_shear_destabilizes_the_boundary_laws(name, build, ctrl):
    model = build()
    re_max, _ = max_real_part(model, ctrl)
    assert re_max > 0.1, f"{model.name} + {type(ctrl).__name__}: max Re = {re_max:g}"


@pytest.mark.parametrize(
    "build",
    [lambda: fm.fem_model(P, 8, tip_shear="element"), lambda: _assumed_modes()(P, 4, basis="polynomial")],
    ids=["fem-element", "amm-poly"],
)
def test_unstable_pair_diverges_with_a_clear_error(build):
    # with the m l_xxxt term the element shear puts a pole near +8e3 1/s (polynomial basis +5e2):
    # the run blows up within a few hundredths of a second
    with pytest.raises(SimulationDiverged, match=r"diverged at t = "):
        simulate(build(), BoundaryPD(), 1.0, dt=DT)


@pytest.mark.parametrize(
    "build",
    [lambda: fm.fem_model(P, 8, tip_shear="element"), lambda: _assumed_modes()(P, 4, basis="polynomial")],
    ids=["fem-element", "amm-poly"],
)
def test_laws_without_shear_feedback_stay_stable_on_naive_shear_models(build):
    # RBFNN and JointPD never read lxxx_L, so the naive shear cannot hurt them
    for ctrl in (RBFNN(), JointPD()):
        re_max, scale = max_real_part(build(), ctrl)
        assert re_max <= 1e-9 * scale


# ------------------------------------------------------------------------------------------------
# reaching the set-point (Table 1, no disturbance)
# ------------------------------------------------------------------------------------------------
FULL = {
    "fd-100": lambda: fm.fd_model(P, 100, tip_shear="node"),
    "fem-20": lambda: fm.fem_model(P, 20),
    "amm-4": lambda: _assumed_modes()(P, 4),
    "galerkin-8": lambda: _galerkin()(P, 8),
}
_RUNS = {}


def boundary_pd_run(kind, t_final=8.0):
    """BoundaryPD on a named model (exact integrator), cached across tests."""
    key = (kind, t_final)
    if key not in _RUNS:
        _RUNS[key] = simulate(FULL[kind](), BoundaryPD(), t_final, dt=DT)
    return _RUNS[key]


def assert_reaches(r, t_final):
    th = r["theta"]
    assert abs(th[-1] - TH_D) <= SETTLING_BAND * TH_D, f"theta({t_final}) = {th[-1]:.5f}"
    rt = r.metrics()["response_time"]
    assert rt < t_final
    return rt


@pytest.mark.parametrize("kind", list(FULL))
def test_boundary_pd_reaches_theta_d(kind):
    r = boundary_pd_run(kind)
    rt = assert_reaches(r, 8.0)
    if kind == "amm-4":
        # the clamped-free cantilever shapes have phi'''(L) = 0, so lxxx_L = 0 identically on this
        # model: only -k l_t(L) acts at the tip, and the settling is slower (about 5.9 s)
        assert rt < 7.0
    else:
        assert 1.5 < rt < 3.0  # about 2.2 s on FD-100, FEM-20, Galerkin-8
        assert abs(r["theta"][-1] - TH_D) < 1e-5


@pytest.mark.parametrize("kind", list(FULL))
def test_joint_pd_reaches_theta_d(kind):
    r = simulate(FULL[kind](), JointPD(), 8.0, dt=DT)
    assert_reaches(r, 8.0)


@pytest.mark.parametrize("ctrl", [BoundaryPDRBF(), AdaptiveBoundary(), RBFNN()], ids=lambda c: type(c).__name__)
def test_nonlinear_laws_reach_theta_d_on_galerkin_8(ctrl):
    r = simulate(FULL["galerkin-8"](), ctrl, 8.0, dt=2e-3)
    assert_reaches(r, 8.0)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["fd-100", "fem-20", "amm-4"])
@pytest.mark.parametrize("ctrl", [BoundaryPDRBF(), AdaptiveBoundary(), RBFNN()], ids=lambda c: type(c).__name__)
def test_nonlinear_laws_reach_theta_d_full_models(kind, ctrl):
    # BoundaryPDRBF on the clamped-free assumed-mode model settles only after ~16 s (slowest
    # closed-loop pole -0.13 1/s: no shear feedback there), hence the longer run
    t_final = 20.0 if kind == "amm-4" else 8.0
    r = simulate(FULL[kind](), ctrl, t_final, dt=2e-3)
    assert_reaches(r, t_final)


def test_paper_sign_is_the_mirror_of_the_consistent_law():
    """paper_sign=True is the consistent law with the network estimating -p: same closed loop,
    weights of opposite sign (docs/controllers.md (C3)-(C4), "The sign").
    """
    m = fm.fd_model(P, 10, tip_shear="node")
    a = simulate(m, BoundaryPDRBF(), 1.0, dt=1e-3, disturbance="constant")
    b = simulate(m, BoundaryPDRBF(paper_sign=True), 1.0, dt=1e-3, disturbance="constant")
    np.testing.assert_allclose(a["theta"], b["theta"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a["W1_2"], -b["W1_2"], rtol=0, atol=1e-12)
    assert np.abs(a["W1_2"]).max() > 1e-3


# ------------------------------------------------------------------------------------------------
# convergence at the paper's step
# ------------------------------------------------------------------------------------------------
def _step_convergence(model, t_final, disturbance="constant", method="auto"):
    ctrl = BoundaryPDRBF()
    assert ctrl.uses_tip_rate(P)  # the full proposed law, m l_xxxt(L) included
    r1 = simulate(model, ctrl, t_final, dt=DT, disturbance=disturbance, method=method)
    r8 = simulate(model, ctrl, t_final, dt=DT / 8, disturbance=disturbance, method=method)
    return (np.abs(r1["theta"] - r8["theta"][::8]).max(), np.abs(r1["yL"] - r8["yL"][::8]).max())


@pytest.mark.parametrize("kind,t_final,method", [("fd-100", 0.6, "etd2"), ("fem-20", 0.25, "trbdf2")])
def test_paper_step_converged(kind, t_final, method):
    # the fixed-step methods at the paper's step against dt/8 (the adaptive default reports on the
    # dt grid, so dt and dt/8 agree by construction: its accuracy is tested against tight
    # references in tests/test_integrate_adaptive.py). The spans cover the largest differences: on
    # FEM-20 (folded tip rate) theta at the 30 N m torque step (t ~ 4 ms) and y(L) at t ~ 0.04 s; on
    # FD-100 both around t ~ 0.4-0.55 s. Measured: FD-100 9.7e-7 rad, 5.0e-7 m; FEM-20 1.1e-6 rad,
    # 1.7e-6 m (the same over 20 s, test_paper_step_converged_full_length)
    d_theta, d_yL = _step_convergence(FULL[kind](), t_final, method=method)
    assert d_theta < 1e-4 and d_yL < 1e-4, (d_theta, d_yL)


def test_paper_step_converged_trbdf2_fd_100():
    d_theta, d_yL = _step_convergence(FULL["fd-100"](), 0.25, method="trbdf2")
    assert d_theta < 1e-5 and d_yL < 1e-5, (d_theta, d_yL)


@pytest.mark.parametrize("kind", ["fd-10", "fd-100"])
def test_etd2_is_exact_for_a_linear_law(kind):
    """With a linear law and a constant disturbance the ETD2 step reduces to
    z+ = e^{hA} z + h phi1(hA) B_N nu (nu constant), i.e. the exact step: it must agree with
    method='exact' to round-off. Regression test: with phi1, phi2 from a 3n x 3n augmented
    exponential (n x n identity blocks), the e^{hA} block was inaccurate on the stiff FD-100
    closed loop (|lambda| ~ 1e6): theta off by 2.8e-6 rad, y(L) by 4.2e-5 m at dt = 5e-4, growing to
    3.3e-5 rad / 4.8e-4 m at dt/16 (docs/simulation.md §3).
    """
    model = fm.fd_model(P, int(kind.split("-")[1]), tip_shear="node")
    a = simulate(model, BoundaryPD(), 0.6, dt=DT, disturbance="constant", method="etd2")
    b = simulate(model, BoundaryPD(), 0.6, dt=DT, disturbance="constant", method="exact")
    # round-off floor of the stiff exponentials: 1e-9 ... 1.2e-8 rad, 1.5e-8 m (BLAS-threading
    # dependent; exact at dt and dt/8 differ by 3e-9 rad, 5e-8 m); the defect was 2.8e-6 / 4.2e-5
    assert np.abs(a["theta"] - b["theta"]).max() < 1e-7
    assert np.abs(a["yL"] - b["yL"]).max() < 1e-6


def test_etd2_is_second_order_with_a_state_dependent_tip_gain():
    """ETD2 on the adaptive methods' split, whose linear part holds the initial gain m_hat0 on the
    stiff l_xxxt(L) (the rest explicit): errors against a tight trbdf2a reference fall ~4x per
    halved step (Galerkin-4, 0.3 s; measured 12.6x and 4.1x in theta, 8.9x and 4.9x in y(L) from
    dt = 2e-3 to 5e-4).
    """
    model = fm.galerkin(P, 4)
    ref = simulate(model, AdaptiveBoundary(), 0.3, dt=1e-3, disturbance="constant", method="trbdf2a", rtol=1e-10)
    err = []
    for dt, k in ((1e-3, 1), (5e-4, 2)):
        r = simulate(model, AdaptiveBoundary(), 0.3, dt=dt, disturbance="constant", method="etd2")
        err.append([np.abs(r[nm][::k] - ref[nm]).max() for nm in ("theta", "yL")])
    assert err[0][0] < 1e-6 and err[0][1] < 3e-5, err
    assert err[0][0] > 3 * err[1][0] and err[0][1] > 3 * err[1][1], err


@pytest.mark.slow
@pytest.mark.parametrize("kind,method", [("fd-100", "etd2"), ("fem-20", "trbdf2")])
def test_paper_step_converged_full_length(kind, method):
    d_theta, d_yL = _step_convergence(FULL[kind](), 20.0, method=method)
    assert d_theta < 1e-4 and d_yL < 1e-4, (d_theta, d_yL)


# ------------------------------------------------------------------------------------------------
# open loop, undamped: energy conservation
# ------------------------------------------------------------------------------------------------
def _free_state(model, amplitude=0.05):
    """First elastic mode (tip deflection ~ amplitude) plus a rigid rotation at 1 rad/s."""
    K, M = model.K.toarray(), model.M.toarray()
    _, V = sla.eigh(K, M)
    v = V[:, 1] / np.abs(V[:, 1]).max() * amplitude
    qd = np.zeros(model.n_dof)
    qd[np.flatnonzero(model.outputs["theta"].cq)[0]] = 1.0  # theta_t = 1, y_t = 0
    return np.concatenate([v, qd])


def _energy_drift(model, method, n_steps=100_000):
    r = simulate(model, OpenLoop(), n_steps * DT, dt=DT, method=method, x0=_free_state(model))
    E = r["energy"]
    assert len(E) == n_steps + 1
    assert r["tau"].max() == r["F"].max() == 0.0
    assert r["theta"][-1] > 0.9 * n_steps * DT  # still rotating
    return np.abs(E - E[0]).max() / E[0]


@pytest.mark.parametrize("method", ["trapezoidal", "exact"])
def test_open_loop_energy_drift(method):
    # measured: 1e-13 (trapezoidal, exactly conservative for a linear undamped system up to
    # round-off) and 4e-13 (exact, matrix exponential) over 1e5 steps on FEM-4
    assert _energy_drift(fm.fem_model(P, 4), method) < 1e-9


def roundoff_drift_bound(model, n_steps=100_000, dt=DT):
    r"""Round-off bound of the energy drift of an exact-in-exact-arithmetic step.

    Both steps (the matrix exponential e^{hA} by scaling and squaring, and the trapezoidal
    Cayley map (I - hA/2)^{-1}(I + hA/2)) conserve the energy exactly in exact arithmetic. In
    floating point each step has a relative error of order eps ||hA|| = eps h omega_max in the
    energy norm (the squarings of e^{hA}, the conditioning of I - hA/2), and the error of the
    computed propagator is the same at every step, so it adds up linearly: the relative energy
    drift after N steps is at most about 2 N eps max(1, h omega_max) (the energy is quadratic:
    twice the relative state error).
    """
    w_max = np.sqrt(sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True)[-1])
    return 2 * n_steps * np.finfo(float).eps * max(1.0, dt * w_max)


@pytest.mark.slow
@pytest.mark.parametrize("n", [20, 100])
@pytest.mark.parametrize("method", ["trapezoidal", "exact"])
def test_open_loop_energy_drift_fd(n, method):
    # measured over 1e5 steps: FD-20 (h omega_max = 3.0, bound 1.3e-10): 8.8e-13 (trapezoidal),
    # 4.0e-12 (exact); FD-100 (h omega_max = 75.6, bound 3.4e-9): 2.6e-10 (trapezoidal),
    # 0.9e-9 ... 1.0e-9 (exact, depending on the BLAS threading)
    model = fm.fd_model(P, n, tip_shear="node")
    assert _energy_drift(model, method) < roundoff_drift_bound(model)


# ------------------------------------------------------------------------------------------------
# the closed-loop energy identity d/dt (W1 + W2) = -kd e_t^2 - k u_alpha^2 - EI l_xxx(L)^2
# ------------------------------------------------------------------------------------------------
def energy_identity(r, ctrl, p=P):
    """(W(t) - W(0) + int_0^t (kd e_t^2 + k u_alpha^2 + EI s^2) dt) / W(0), trapezoid in time."""
    e, et, u, s = r["e"], r["theta_t"], r["u_alpha"], r["lxxx_L"]
    W1 = r["energy"] - 0.5 * p.Im * r["theta_t"] ** 2 - 0.5 * p.m * r["lL_t"] ** 2
    W2 = 0.5 * p.Im * et**2 + 0.5 * ctrl.kp * e**2 + 0.5 * p.m * u**2
    W = W1 + W2
    g = ctrl.kd * et**2 + ctrl.k * u**2 + p.EI * s**2
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(r.t))])
    return (W - W[0] + dissipated) / W[0], W[0], dissipated[-1]


@pytest.mark.parametrize("kind", ["fd-100", "fem-20"])
def test_closed_loop_energy_identity(kind):
    r = boundary_pd_run(kind)
    res, W0, diss = energy_identity(r, BoundaryPD())
    assert W0 == pytest.approx(0.5 * 60 * TH_D**2)  # 7.5 J, all in the hub spring at t = 0
    assert diss == pytest.approx(W0, rel=1e-3)  # nearly everything dissipated in 8 s
    # measured: 1.4e-5 (FD-100) and 1.2e-5 (FEM-20, which is 3e-8 at dt = 2.5e-5: quadrature)
    assert np.abs(res).max() < 1e-2
    assert np.abs(res).max() < 1e-4


def test_fd_energy_identity_residual_is_the_half_cell_of_beam_mass():
    """On the FD grid the tip node carries m + rho dx/2, while the law's m l_xxxt term uses m: the
    identity then has the extra term int (rho dx/2) l_tt(L) s dt. Removing it closes the balance.
    """
    model = fm.fd_model(P, 20, tip_shear="node")
    r = simulate(model, BoundaryPD(), 2.0, dt=2.5e-5)
    res, W0, _ = energy_identity(r, BoundaryPD())
    dx = P.L / 20
    acc = np.gradient(r["lL_t"], r.t)
    g = P.rho * dx / 2 * acc * r["lxxx_L"]
    extra = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(r.t))]) / W0
    assert 1e-5 < np.abs(res).max() < 1e-3  # 7e-5 of W(0) on FD-20 (1.4e-5 on FD-100)
    assert np.abs(res - extra).max() < 0.05 * np.abs(res).max()


# ------------------------------------------------------------------------------------------------
# reduced and FE models track the FD reference
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind,tol", [("fem-20", 1e-4), ("galerkin-8", 1e-3)])
def test_theta_tracks_fd_100(kind, tol):
    ref = boundary_pd_run("fd-100")
    r = boundary_pd_run(kind)
    d = np.abs(r["theta"] - ref["theta"]).max()
    # measured: 6.8e-6 rad (FEM-20), 3.8e-4 rad (Galerkin-8)
    assert d < 1e-2
    assert d < tol


# ------------------------------------------------------------------------------------------------
# explicit (leapfrog) method
# ------------------------------------------------------------------------------------------------
def test_explicit_above_limit_raises():
    m = fm.fd_model(P, 10, tip_shear="node")
    limit = explicit_step_limit(ClosedLoop(m, BoundaryPD(), TH_D))
    assert limit == pytest.approx(1.354e-3, rel=1e-3)  # docs/simulation.md §3; an open-loop estimate: 1.353e-3
    dt = 1.01 * limit
    with pytest.raises(ValueError) as exc:
        simulate(m, BoundaryPD(), 200 * dt, dt=dt, method="explicit")
    msg = str(exc.value)
    assert f"{dt:g}" in msg and f"{limit:.4g}" in msg


def test_explicit_fd_100_at_the_paper_step_raises():
    m = fm.fd_model(P, 100, tip_shear="node")
    with pytest.raises(ValueError, match=r"dt = 0.0005 s exceeds .* 1\.32\de-05 s"):
        simulate(m, BoundaryPD(), 0.01, dt=DT, method="explicit")


@pytest.mark.parametrize("ctrl", [BoundaryPD(), BoundaryPDRBF()], ids=lambda c: type(c).__name__)
def test_explicit_below_limit_agrees_with_implicit(ctrl):
    m = fm.fd_model(P, 10, tip_shear="node")
    limit = explicit_step_limit(ClosedLoop(m, ctrl, TH_D))
    dt = 0.5 * limit
    n = round(0.5 / dt)
    lf = simulate(m, ctrl, n * dt, dt=dt, method="explicit")
    im = simulate(m, ctrl, n * dt, dt=dt, method="trbdf2")
    # leapfrog with backward-difference rates is first order: 3e-4 rad at dt = 0.5 limit
    assert np.abs(lf["theta"] - im["theta"]).max() < 1e-3
    assert np.abs(lf["yL"] - im["yL"]).max() < 1e-3
    lf2 = simulate(m, ctrl, n * dt, dt=dt / 2, method="explicit")
    im2 = simulate(m, ctrl, n * dt, dt=dt / 2, method="trbdf2")
    ratio = np.abs(lf["theta"] - im["theta"]).max() / np.abs(lf2["theta"] - im2["theta"]).max()
    assert 1.6 < ratio < 2.5  # first order


def test_explicit_limit_is_the_open_loop_one():
    """explicit_step_limit is 2/omega_max of the undamped model. The tip law's m l_xxxt(L) term
    makes the closed loop stricter (docs/simulation.md §3: 2.0e-6 s instead of 1.3e-5 s on FD-100), so a step
    just under the reported limit still diverges with that term, and runs without it.
    """
    m = fm.fd_model(P, 20, tip_shear="node")
    limit = explicit_step_limit(ClosedLoop(m, BoundaryPD(), TH_D))
    dt = 0.9 * limit
    n = round(0.2 / dt)
    simulate(m, BoundaryPD(tip_rate_term=False), n * dt, dt=dt, method="explicit")
    with pytest.raises(SimulationDiverged):
        simulate(m, BoundaryPD(), n * dt, dt=dt, method="explicit")


def test_explicit_needs_a_second_order_model():
    bal = _balanced()(fm.fem_model(P, 8), 6)
    with pytest.raises(ValueError, match="second-order"):
        simulate(bal, BoundaryPD(), 0.01, dt=1e-4, method="explicit")


# ------------------------------------------------------------------------------------------------
# divergence
# ------------------------------------------------------------------------------------------------
_DIVERGED = re.compile(r"diverged at t = (?P<t>[-+0-9.e]+) s: signal '(?P<sig>\w+)' = (?P<val>\S+)")


@pytest.mark.parametrize("case", ["fem-element", "amm-polynomial", "explicit-fd"])
def test_divergence_names_time_and_signal(case):
    if case == "fem-element":
        model, ctrl, kw = fm.fem_model(P, 8, tip_shear="element"), BoundaryPD(), dict(dt=DT)
    elif case == "amm-polynomial":
        model, ctrl, kw = _assumed_modes()(P, 4, basis="polynomial"), BoundaryPD(), dict(dt=DT)
    else:  # leapfrog at 0.9 x the open-loop limit with the tip-rate term (see above)
        model, ctrl = fm.fd_model(P, 10, tip_shear="node"), BoundaryPD()
        kw = dict(dt=0.9 * explicit_step_limit(ClosedLoop(model, ctrl, TH_D)), method="explicit")
    t_final = kw["dt"] * round(3.0 / kw["dt"])
    with pytest.raises(SimulationDiverged) as exc:
        simulate(model, ctrl, t_final, **kw)
    m = _DIVERGED.search(str(exc.value))
    assert m, str(exc.value)
    assert 0.0 < float(m["t"]) <= t_final
    names = set(ClosedLoop(model, ctrl, TH_D).fo.output_names) | {"tau", "F", "lxxx_L_t"}
    assert m["sig"] in names, str(exc.value)
    val = float(m["val"])
    # the named signal is the one that blew up (not some finite bystander)
    assert not math.isfinite(val) or abs(val) > 1e6, str(exc.value)


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(t_final=0.0), "t_final"),
        (dict(t_final=-1.0), "t_final"),
        (dict(t_final=float("nan")), "t_final"),
        (dict(t_final="1"), "t_final"),
        (dict(dt=0.0), "dt"),
        (dict(dt=-5e-4), "dt"),
        (dict(dt=float("inf")), "dt"),
        (dict(dt=2.0), "dt"),
        (dict(dt=3e-4), "whole number"),
        (dict(theta_d=float("nan")), "theta_d"),
        (dict(theta_d=float("inf")), "theta_d"),
        (dict(method="rk4"), "method"),
        (dict(disturbance="gusty"), "preset"),
        (dict(disturbance=(1.0, 2.0, 3.0)), "disturbance"),
    ],
)
def test_bad_input_rejected(kw, match):
    args = dict(t_final=1.0, dt=DT)
    args.update(kw)
    with pytest.raises(ValueError, match=match):
        simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPD(), args.pop("t_final"), **args)


def _subset(model, drop):
    fo = model.first_order()
    keep = [i for i, nm in enumerate(fo.output_names) if nm not in drop]
    return FirstOrderSystem(
        fo.A,
        fo.B,
        fo.C[keep],
        fo.D[keep],
        tuple(fo.output_names[i] for i in keep),
        fo.p,
        name="fd-subset",
        field_rows=fo.field_rows,
        energy_matrix=fo.energy_matrix,
    )


@pytest.mark.parametrize(
    "drop,ctrl,missing",
    [
        (("lxxx_L_t",), BoundaryPD(), "lxxx_L_t"),
        (("lxxx_L_t",), AdaptiveBoundary(), "lxxx_L_t"),
        (("lxxx_L", "lxxx_L_t"), BoundaryPD(tip_rate_term=False), "lxxx_L"),
        (("lL",), RBFNN(), "lL"),
    ],
)
def test_controller_reading_a_missing_signal_is_rejected(drop, ctrl, missing):
    model = _subset(fm.fd_model(P, 10, tip_shear="node"), drop)
    with pytest.raises(ValueError, match=rf"reads .*'{missing}'.*does not measure"):
        simulate(model, ctrl, 0.1, dt=1e-3)


def test_subset_model_still_runs_laws_it_serves():
    model = _subset(fm.fd_model(P, 10, tip_shear="node"), ("lxxx_L_t",))
    r = simulate(model, BoundaryPD(tip_rate_term=False), 0.1, dt=1e-3)
    assert np.isfinite(r["theta"]).all()


# ------------------------------------------------------------------------------------------------
# Result: metrics, files, plots, field
# ------------------------------------------------------------------------------------------------
def _synthetic(theta, t, theta_d=TH_D):
    sig = {
        "theta": theta,
        "yL": 0.1 * np.sin(t),
        "yL_t": 0.1 * np.cos(t) - 0.3 * (t > 5) * (t < 5.02),
        "tau": 2.0 + 0 * t,
        "F": t.copy(),
    }
    return Result(t, sig, theta_d, {}, t[::10], np.linspace(0, 1, 3), np.zeros((len(t[::10]), 3)))


def test_metrics_definitions_on_a_synthetic_response():
    t = np.linspace(0.0, 10.0, 1001)
    theta = TH_D * (1 - np.exp(-t)) + 0.1 * np.exp(-3 * (t - 2) ** 2)  # overshoots to 0.532 near t = 2
    m = _synthetic(theta, t).metrics()
    assert set(m) == {
        "response_time",
        "peak_tip_deflection",
        "max_deformation_rate",
        "mean_tau",
        "mean_F",
        "final_error",
        "overshoot",
    }
    # response time: first grid time after which |theta - theta_d| <= 2 % theta_d = 0.01 to the end
    err = np.abs(theta - TH_D)
    last_out = np.flatnonzero(err > 0.01)[-1]
    assert m["response_time"] == t[last_out + 1]
    assert np.all(err[t >= m["response_time"]] <= 0.01) and err[t < m["response_time"]][-1] > 0.01
    assert m["response_time"] == pytest.approx(math.log(50), abs=0.011)  # 0.5 e^-t = 0.01
    assert m["peak_tip_deflection"] == pytest.approx(0.1, rel=1e-4)
    assert m["max_deformation_rate"] == pytest.approx(0.1 * math.cos(5.01) - 0.3, abs=0.002)  # signed
    assert m["max_deformation_rate"] < 0
    assert m["mean_tau"] == pytest.approx(2.0) and m["mean_F"] == pytest.approx(5.0)  # time averages
    assert m["final_error"] == pytest.approx(theta[-1] - TH_D)
    assert m["overshoot"] == pytest.approx((theta.max() - TH_D) / TH_D) and m["overshoot"] > 0.05


def test_metrics_never_settling_and_always_settled():
    t = np.linspace(0.0, 1.0, 101)
    assert _synthetic(0 * t, t).metrics()["response_time"] == math.inf
    assert _synthetic(TH_D + 0 * t, t).metrics()["response_time"] == 0.0


def test_metrics_of_a_run():
    r = boundary_pd_run("fd-100")
    m = r.metrics()
    assert 1.5 < m["response_time"] < 3.0
    assert m["final_error"] == pytest.approx(r["theta"][-1] - TH_D)
    assert m["peak_tip_deflection"] == pytest.approx(np.abs(r["yL"]).max())
    assert m["mean_tau"] == pytest.approx(np.trapezoid(r["tau"], r.t) / r.t[-1])


def test_save_load_round_trip(tmp_path):
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF(), 0.2, dt=1e-3, disturbance="sinusoidal")
    path = r.save(tmp_path / "sub" / "run")
    assert path.endswith(".npz") and os.path.exists(path)
    assert [f for f in os.listdir(tmp_path / "sub")] == ["run.npz"]  # no temporary left over
    back = load_result(path)
    np.testing.assert_array_equal(back.t, r.t)
    assert set(back.signals) == set(r.signals)
    for nm in r.signals:
        np.testing.assert_array_equal(back[nm], r[nm])
    np.testing.assert_array_equal(back.field_y, r.field_y)
    np.testing.assert_array_equal(back.t_frames, r.t_frames)
    assert back.theta_d == r.theta_d
    assert back.meta["controller"]["controller"] == "BoundaryPDRBF"
    assert back.meta["dt"] == 1e-3 and back.meta["parameters"] == P.to_dict()
    assert back.meta["disturbance"]["kind"] == "sinusoidal"
    assert back.metrics() == r.metrics()
    with np.load(path, allow_pickle=False) as z:  # metadata is plain JSON
        meta = json.loads(str(z["meta"]))
    assert meta["model"]["name"] == "fd:10/node" and "versions" in meta


def test_save_is_atomic(tmp_path, monkeypatch):
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPD(), 0.05, dt=1e-3)
    path = r.save(tmp_path / "run.npz")
    before = open(path, "rb").read()

    def broken(fh, arrays):
        fh.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(flexmodal.engine.result, "write_npz", broken)
    with pytest.raises(OSError, match="disk full"):
        r.save(path)
    assert os.listdir(tmp_path) == ["run.npz"]  # no partial temporary file left
    assert open(path, "rb").read() == before  # the old file is untouched
    with pytest.raises(OSError):
        r.save(tmp_path / "new.npz")
    assert os.listdir(tmp_path) == ["run.npz"]


def test_plot_returns_a_figure():
    import matplotlib

    assert matplotlib.get_backend().lower() == "agg"
    import matplotlib.pyplot as plt

    r = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPD(), 0.1, dt=1e-3)
    fig = r.plot()
    assert isinstance(fig, matplotlib.figure.Figure) and len(fig.axes) == 6
    assert fig.axes[0].get_ylabel().startswith("hub angle")
    fig2 = r.plot(fig=fig, label="again")  # overlay on the same figure
    assert fig2 is fig and len(fig.axes[0].lines) >= 3
    plt.close(fig)


@pytest.mark.parametrize(
    "build", [lambda: fm.fd_model(P, 10, tip_shear="node"), lambda: fm.fem_model(P, 4)], ids=["fd", "fem"]
)
def test_field_shape_and_tip_value(build):
    r = simulate(build(), BoundaryPD(), 0.2, dt=1e-3)
    x = np.linspace(0, P.L, 7)
    y = r.field(x)
    assert y.shape == (len(r.t_frames), 7)
    assert r.field(0.3).shape == (len(r.t_frames), 1)
    np.testing.assert_allclose(y[:, 0], 0.0, atol=1e-15)  # clamped at the hub
    idx = np.searchsorted(r.t, r.t_frames)
    np.testing.assert_allclose(y[:, -1], r["yL"][idx], rtol=1e-9, atol=1e-12)  # y(L, t) = yL
    back_y = load_result_roundtrip(r).field(x)
    assert back_y.shape == y.shape
    np.testing.assert_allclose(back_y[:, 0], 0.0, atol=1e-15)


def load_result_roundtrip(r):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return load_result(r.save(os.path.join(d, "r")))


def test_field_of_a_balanced_model_is_unavailable():
    r = simulate(_balanced()(fm.fem_model(P, 8), 6), BoundaryPD(), 0.05, dt=1e-3)
    assert np.isnan(r.field_y).all()  # the balanced states have no shape


def test_unknown_signal_is_a_clear_key_error():
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPD(), 0.05, dt=1e-3)
    with pytest.raises(KeyError, match="no signal 'thetaa'"):
        r["thetaa"]


# ------------------------------------------------------------------------------------------------
# disturbances
# ------------------------------------------------------------------------------------------------
def test_disturbance_presets():
    np.testing.assert_array_equal(as_disturbance("constant")(3.0), [0.5, -0.5])  # a guess (docs/simulation.md §5)
    np.testing.assert_array_equal(as_disturbance(None)(1.0), [0.0, 0.0])
    np.testing.assert_array_equal(as_disturbance("none")(1.0), [0.0, 0.0])
    s = as_disturbance("sinusoidal")
    t = 0.3
    d = 0.1 + 0.1 * (math.sin(math.pi * t) + math.sin(2 * math.pi * t) + math.sin(3 * math.pi * t))
    np.testing.assert_allclose(s(t), [d, -d], rtol=1e-15)
    assert set(PRESETS) >= {"none", "constant", "sinusoidal"}


def test_disturbance_constants_and_callables():
    np.testing.assert_array_equal(as_disturbance((0.2, -0.1))(7.0), [0.2, -0.1])
    f = as_disturbance(lambda t: (math.sin(t), 2 * t))
    assert isinstance(f, FromCallable)
    np.testing.assert_allclose(f(0.5), [math.sin(0.5), 1.0])
    assert as_disturbance(Constant(1.0, 2.0)) == Constant(1.0, 2.0)
    assert isinstance(as_disturbance("sinusoidal"), Sinusoidal)


@pytest.mark.parametrize("bad", ["gusty", (1.0,), (1.0, 2.0, 3.0), 5.0, (float("nan"), 0.0), ("a", "b")])
def test_invalid_disturbance_raises(bad):
    with pytest.raises(ValueError):
        as_disturbance(bad)


def test_callable_with_a_bad_value_raises():
    with pytest.raises(ValueError, match="two finite numbers"):
        as_disturbance(lambda t: (1.0, 2.0, 3.0))(0.0)
    with pytest.raises(ValueError, match="two finite numbers"):
        simulate(
            fm.fd_model(P, 10, tip_shear="node"), BoundaryPD(), 0.01, dt=1e-3, disturbance=lambda t: (float("nan"), 0.0)
        )


def test_disturbances_enter_the_run():
    m = fm.fd_model(P, 10, tip_shear="node")
    r = simulate(m, BoundaryPD(), 0.5, dt=1e-3, disturbance=lambda t: (0.3 * t, -0.2))
    np.testing.assert_allclose(r["p1"], 0.3 * r.t, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(r["p2"], -0.2)
    assert r.meta["disturbance"]["kind"] == "callable"
    r0 = simulate(m, BoundaryPD(), 0.5, dt=1e-3)
    assert np.abs(r["theta"] - r0["theta"]).max() > 1e-4
    s = simulate(m, BoundaryPD(), 0.5, dt=1e-3, disturbance="sinusoidal")
    np.testing.assert_allclose(s["p1"], [as_disturbance("sinusoidal")(t)[0] for t in s.t], rtol=1e-14)


def test_linear_disturbance_is_integrated_exactly():
    """The exact method assumes disturbances linear over each step: a ramp gives the same result
    at dt and dt/4 (to round-off).
    """
    m = fm.fd_model(P, 10, tip_shear="node")
    ramp = lambda t: (0.5 * t, -0.3 * t)
    a = simulate(m, BoundaryPD(), 0.5, dt=1e-3, disturbance=ramp, method="exact")
    b = simulate(m, BoundaryPD(), 0.5, dt=2.5e-4, disturbance=ramp, method="exact")
    np.testing.assert_allclose(a["theta"], b["theta"][::4], rtol=0, atol=1e-11)


def test_constant_disturbance_offsets_boundary_pd():
    """BoundaryPD has no integral action: a constant hub torque p1 leaves an offset. At rest the
    beam is bent, and the moment balance about the hub gives kp e = p1 + L (F + p2) with F = -k u_a
    = k l_xxx(L) at rest; the test checks the run settles and the balance holds there.
    """
    r = simulate(fm.fem_model(P, 8), BoundaryPD(), 12.0, dt=2e-3, disturbance="constant")
    th, e = r["theta"], r["e"]
    assert np.abs(np.diff(th[-50:])).max() < 1e-7  # at rest
    assert abs(e[-1]) > 1e-3  # offset
    # angular momentum balance at rest: tau + p1 + L (F + p2) = 0
    assert r["tau"][-1] + r["p1"][-1] + P.L * (r["F"][-1] + r["p2"][-1]) == pytest.approx(0.0, abs=1e-6)
