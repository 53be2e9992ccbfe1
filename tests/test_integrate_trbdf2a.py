"""The adaptive TR-BDF2 ``method="trbdf2a"`` (docs/simulation.md §3, §6): the low-rank Newton
solve against a dense solve with the casadi Jacobian, accuracy against scipy's Radau on the
projected closed-loop right-hand side, convergence in rtol, step rejection, the dense output,
the projection, a moving reference, the choice of ``"auto"`` and its fallback.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexmodal as fm
import flexmodal.engine.run as engine_run
from flexmodal import ClosedLoop, reference, simulate
from flexmodal.controllers import AdaptiveBoundary
from flexmodal.disturbances import as_disturbance
from flexmodal.engine.run import choose_method, trbdf2a_split
from flexmodal.engine.split import affine_split
from flexmodal.engine.trbdf2a import AdaptiveTRBDF2, hermite

P = fm.PAPER
TH_D = 0.5


def _projected_radau(model, ctrl, t_final, dt, disturbance="constant", rtol=1e-8):
    """Independent reference: scipy Radau on ClosedLoop.rhs (casadi Jacobian) with the continuous
    projection of the controller states (rate zeroed at a bound when it points outwards).
    """
    cl = ClosedLoop(model, ctrl, TH_D)
    dist = as_disturbance(disturbance)
    lo, hi = ctrl.state_bounds(cl.p)
    i = cl.i_xi

    def held(z, v):
        return ((z[i:] <= lo) & (v[i:] < 0)) | ((z[i:] >= hi) & (v[i:] > 0))

    def f(tt, z):
        z = cl.project(z.copy())
        v = cl.rhs(z, dist(tt))
        v[i:][held(z, v)] = 0.0
        return v

    def jac(tt, z):
        z = cl.project(z.copy())
        J = cl.jacobian(z, dist(tt))
        J[i:][held(z, cl.rhs(z, dist(tt)))] = 0.0
        return J

    t = np.arange(round(t_final / dt) + 1) * dt
    sol = solve_ivp(f, (0.0, t[-1]), cl.initial_state(), method="Radau", jac=jac, rtol=rtol, atol=1e-3 * rtol, t_eval=t)
    assert sol.status == 0
    Z = np.array([cl.project(z) for z in sol.y.T.copy()]).T
    return {**cl.evaluate(Z, np.array([dist(tk) for tk in t]).T)[1], "m_hat": Z[i]}


def test_low_rank_newton_solve_matches_a_dense_solve_with_the_casadi_jacobian():
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), TH_D)
    ig = AdaptiveTRBDF2(affine_split(cl), as_disturbance("constant"))
    rng = np.random.default_rng(1)
    z = cl.initial_state() + 1e-2 * rng.standard_normal(cl.n_z)
    d = np.array([0.5, -0.5])
    assert np.allclose(ig.f(z, 0.0, d), cl.rhs(z, d), rtol=1e-10, atol=1e-8 * np.abs(cl.rhs(z, d)).max())
    h = 1e-3
    a = (2 - np.sqrt(2)) * h / 2
    solve = ig._solver(ig._factors(0, h), ig._jac_nu(z, 0.0, d), a)
    x = rng.standard_normal(cl.n_z)
    dense = np.linalg.solve(np.eye(cl.n_z) - a * cl.jacobian(z, d), x)
    assert np.abs(solve(x) - dense).max() < 1e-7 * np.abs(dense).max()


_REF = {}


def _ref(t_final):
    if t_final not in _REF:
        _REF[t_final] = _projected_radau(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), t_final, 1e-3)
    return _REF[t_final]


def test_accuracy_against_projected_radau_and_convergence_in_rtol():
    """FD-10, constant disturbance (m_hat reaches its lower bound at 0.17 s and leaves it at
    0.38 s): errors fall with rtol.
    """
    model, ref = fm.fd_model(P, 10, tip_shear="node"), _ref(0.5)
    err = {}
    for rtol in (1e-4, 1e-6):
        r = simulate(model, AdaptiveBoundary(), 0.5, dt=1e-3, disturbance="constant", method="trbdf2a", rtol=rtol)
        assert r.meta["method"] == "trbdf2a" and r.meta["steps"] > 0
        err[rtol] = {nm: np.abs(r[nm] - ref[nm]).max() / np.abs(ref[nm]).max() for nm in ("theta", "yL", "F")}
    assert ref["m_hat"].min() == pytest.approx(0.01)  # the projection is exercised
    for nm in ("theta", "yL"):
        assert err[1e-6][nm] < 2e-5, (nm, err)
        assert err[1e-6][nm] < 0.2 * err[1e-4][nm], (nm, err)
    assert err[1e-6]["F"] < 1e-2, err


def test_default_is_as_accurate_as_fixed_step_trbdf2_on_fd10():
    model, ref = fm.fd_model(P, 10, tip_shear="node"), _ref(0.5)
    a = simulate(model, AdaptiveBoundary(), 0.5, dt=1e-3, disturbance="constant")
    b = simulate(model, AdaptiveBoundary(), 0.5, dt=5e-4, disturbance="constant", method="trbdf2")
    assert a.meta["method"] == "trbdf2a"
    for nm in ("theta", "yL", "F"):
        ea, eb = np.abs(a[nm] - ref[nm]).max(), np.abs(b[nm][::2] - ref[nm]).max()
        assert ea <= 1.5 * eb, (nm, ea, eb)


def test_a_too_large_first_step_is_rejected_and_the_bounds_hold():
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), TH_D)
    ig = AdaptiveTRBDF2(affine_split(cl), as_disturbance("constant"), rtol=1e-6)
    t = np.linspace(0.0, 0.5, 501)
    Z = ig.run(cl.initial_state(), t, h0=0.1).dense(np.eye(cl.n_z), t)
    assert ig.n_rejected >= 1
    assert Z[:, cl.i_xi].min() >= 0.01 - 1e-15 and Z[:, cl.i_xi].max() <= 1.0
    theta = cl.evaluate(Z.T, np.repeat([[0.5], [-0.5]], len(t), axis=1))[1]["theta"]
    ref = _ref(0.5)["theta"]
    assert np.abs(theta - ref).max() < 2e-5 * np.abs(ref).max()


def test_hermite_dense_output_is_exact_for_cubics():
    T = np.array([0.0, 0.3, 0.5, 1.2])
    p = lambda t: 1.0 - 2.0 * t + 0.5 * t**2 + 3.0 * t**3
    dp = lambda t: -2.0 + t + 9.0 * t**2
    t = np.linspace(0.0, 1.2, 37)
    out = hermite(T, p(T)[:, None], dp(T)[:, None], t)
    assert np.allclose(out[:, 0], p(t), atol=1e-13)


def test_moving_reference_agrees_with_fixed_step_trbdf2():
    m, q = fm.fd_model(P, 6, tip_shear="node"), reference.quintic(0.5, 0.5)
    a = simulate(m, AdaptiveBoundary(), 0.6, dt=5e-4, theta_d=q, method="trbdf2a", rtol=1e-7)
    b = simulate(m, AdaptiveBoundary(), 0.6, dt=2.5e-4, theta_d=q, method="trbdf2")
    assert a.meta["method"] == "trbdf2a" and a["theta_d"][-1] == pytest.approx(0.5)
    assert np.abs(a["theta"] - b["theta"][::2]).max() < 2e-5
    assert np.abs(a["yL"] - b["yL"][::2]).max() < 2e-5


def test_auto_picks_trbdf2a_on_direct_models_and_falls_back_on_folded_ones():
    assert choose_method(ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), TH_D))[0] == "trbdf2a"
    cl = ClosedLoop(fm.fem_model(P, 4), AdaptiveBoundary(), TH_D)
    assert cl.folded and choose_method(cl)[0] == "trbdf2"
    with pytest.raises(ValueError, match="trbdf2"):
        simulate(fm.fem_model(P, 4), AdaptiveBoundary(), 0.05, dt=1e-3, method="trbdf2a")


def test_rtol_is_checked():
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), TH_D)
    with pytest.raises(ValueError, match="rtol"):
        AdaptiveTRBDF2(affine_split(cl), as_disturbance("constant"), rtol=0.5)


def _both(cl):
    """The integrator in the closed loop's own coordinates and in modal coordinates."""
    split, mf = trbdf2a_split(cl)
    assert mf is not None
    dist = as_disturbance("constant")
    return AdaptiveTRBDF2(split, dist), AdaptiveTRBDF2(split, dist, modal=mf), mf


def test_modal_right_hand_side_and_newton_solve_equal_the_dense_ones():
    """Z = T w (one mode of each conjugate pair carried): T f(w) = f(z) and
    T solve(T^-1 x) = solve(x), both against the dense path (and through it the casadi Jacobian,
    test above).
    """
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), TH_D)
    dense, modal, _mf = _both(cl)
    rng = np.random.default_rng(2)
    z = cl.initial_state() + 1e-2 * rng.standard_normal(cl.n_z)
    lin = modal.lin
    w = lin.from_state(z)
    assert len(w) < 0.7 * cl.n_z and np.abs(lin.to_state(w) - z).max() < 1e-12 * np.abs(z).max()
    d = np.array([0.5, -0.5])
    fz = dense.f(z, 0.3, d)
    assert np.abs(lin.to_state(modal.f(w, 0.3, d)) - fz).max() < 1e-9 * np.abs(fz).max()
    h = 2e-3
    a = (2 - np.sqrt(2)) * h / 2
    sd = dense._solver(dense._factors(0, h), dense._jac_nu(z, 0.3, d), a)
    sm = modal._solver(modal._factors(0, h), modal._jac_nu(w, 0.3, d), a)
    x = rng.standard_normal(cl.n_z)
    ref = sd(x)
    assert np.abs(lin.to_state(sm(lin.from_state(x))) - ref).max() < 1e-8 * np.abs(ref).max()


def test_modal_and_dense_runs_agree_and_auto_runs_modal():
    """The same steps to rounding on FD-10 (0.5 s, the projection exercised): the signals within
    rtol of their peak; simulate records the coordinates it ran in.
    """
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), TH_D)
    dense, modal, _mf = _both(cl)
    t = np.linspace(0.0, 0.5, 501)
    Yd = dense.run(cl.initial_state(), t).dense(dense.signal_rows, t)
    Ym = modal.run(cl.initial_state(), t).dense(modal.signal_rows, t)
    assert abs(dense.n_steps - modal.n_steps) <= 0.02 * dense.n_steps
    peak = np.abs(Yd).max(axis=0) + 1e-300
    assert np.max(np.abs(Ym - Yd) / peak) < 10 * dense.rtol
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), 0.2, dt=1e-3, disturbance="constant")
    assert r.meta["method"] == "trbdf2a" and r.meta["coordinates"] == "modal"


def test_dense_coordinates_where_the_modal_form_is_refused(monkeypatch):
    def refuse(split):
        raise ValueError("defective")

    ref = simulate(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), 0.2, dt=1e-3, disturbance="constant")
    monkeypatch.setattr(engine_run, "ModalForm", refuse)
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), 0.2, dt=1e-3, disturbance="constant")
    assert r.meta["method"] == "trbdf2a" and r.meta["coordinates"] == "state"
    for nm in ("theta", "yL"):
        assert np.abs(r[nm] - ref[nm]).max() < 1e-5 * np.abs(ref[nm]).max()
