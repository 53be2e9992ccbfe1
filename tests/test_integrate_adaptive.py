"""The adaptive exponential integrator ``method="etdrk4"`` (docs/simulation.md §3, §6): the
phi-functions, the observed order, accuracy on every model kind and law against scipy's Radau at
a tight tolerance (an independent integrator on the same closed-loop right-hand side), step
rejection, the dense output, the choice of ``"auto"`` and its fallbacks.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import flexmodal as fm
from flexmodal import ClosedLoop, SimulationDiverged, load_result, simulate
from flexmodal.controllers import RBF_CENTRES, RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD, OpenLoop
from flexmodal.disturbances import as_disturbance
from flexmodal.engine.etd_dense import dense_output
from flexmodal.engine.etdrk4 import AdaptiveETD
from flexmodal.engine.lazy import LazySignals
from flexmodal.engine.modal import ModalForm, phi_functions
from flexmodal.engine.run import choose_method
from flexmodal.engine.split import affine_split

P = fm.PAPER
TH_D = 0.5


def _radau(model, ctrl, t_final, dt, disturbance="constant", rtol=1e-10):
    """Independent reference: scipy Radau on ClosedLoop.rhs with the casadi Jacobian."""
    cl = ClosedLoop(model, ctrl, TH_D)
    dist = as_disturbance(disturbance)
    t = np.arange(round(t_final / dt) + 1) * dt
    sol = solve_ivp(
        lambda tt, z: cl.rhs(z, dist(tt)),
        (0.0, t[-1]),
        cl.initial_state(),
        method="Radau",
        jac=lambda tt, z: cl.jacobian(z, dist(tt)),
        rtol=rtol,
        atol=1e-3 * rtol,
        t_eval=t,
    )
    assert sol.status == 0
    D = np.array([dist(tk) for tk in t]).T
    return cl.evaluate(sol.y, D)[1]


_REF = {}


def _etd2_reference(t_final):
    """Second independent reference for FD-10 + BoundaryPDRBF, constant disturbance: the
    fixed-step ETD2 of flexmodal.engine.integrate (dense matrix exponentials on the closed loop's
    own split) at dt = 1e-5, every 1e-3 s; error ~5e-10 rad.
    """
    if t_final not in _REF:
        r = simulate(
            fm.fd_model(P, 10, tip_shear="node"),
            BoundaryPDRBF(),
            t_final,
            dt=1e-5,
            disturbance="constant",
            method="etd2",
        )
        _REF[t_final] = {nm: r[nm][::100] for nm in ("theta", "yL")}
    return _REF[t_final]


def test_phi_functions_against_their_series():
    x = np.array([0.0, 1e-6, 0.3 - 0.4j, -0.99, 1.0, 2.5j, -3.0, -40.0, 200j])
    got = phi_functions(x)
    for k in range(4):
        for i, xi in enumerate(x):
            if abs(xi) <= 3.0:  # the defining series, summed to convergence
                ref = sum(xi**j / math.factorial(j + k) for j in range(80))
            else:  # phi_k(x) = (e^x - sum_{j<k} x^j/j!) / x^k, no cancellation for |x| > 3
                ref = (np.exp(xi) - sum(xi**j / math.factorial(j) for j in range(k))) / xi**k
            assert abs(got[k][i] - ref) <= 1e-14 * max(1.0, abs(ref)), (k, xi, got[k][i], ref)


def test_observed_order_against_step_size():
    """Fixed steps h, h/2, h/4 on FD-10 with the proposed law: the error falls by 2^p with p about
    4 (measured against Radau at rtol 1e-10: 3.7e-5, 3.0e-6, 2.0e-7, 2.4e-8, 1.6e-9 rad at
    h = 0.01 ... 6.25e-4 s, orders 3.6, 3.9, 3.1, 3.9).
    """
    model, ctrl = fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF()
    ref = _etd2_reference(0.4)
    errs = []
    for h in (0.005, 0.0025, 0.00125):
        cl = ClosedLoop(model, ctrl, TH_D)
        ig = AdaptiveETD(affine_split(cl), as_disturbance("constant"))
        ig.run(cl.initial_state(), [0.0, 0.4], fixed_h=h)
        y = ig.dense(ig.signal_rows, np.arange(401) * 1e-3)[:, list(ig.split.names).index("theta")]
        errs.append(np.abs(y - ref["theta"]).max())
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 2.8) and orders.mean() > 3.3, (errs, orders)


KINDS = {
    "fd": lambda: fm.fd_model(P, 10, tip_shear="node"),
    "fem": lambda: fm.fem_model(P, 4),
    "amm": lambda: fm.assumed_modes(P, 3),
    "galerkin": lambda: fm.galerkin(P, 3),
    "balanced": lambda: fm.balanced(fm.fem_model(P, 8), 6),
}
LAWS = {
    "JointPD": JointPD(),
    "BoundaryPD": BoundaryPD(),
    "BoundaryPDRBF": BoundaryPDRBF(),
    "RBFNN": RBFNN(),
    "AdaptiveBoundary": AdaptiveBoundary(),
}


# every kind with the proposed law and every law on FD by default; the rest of the matrix is slow
_MATRIX = [
    pytest.param(k, law, marks=() if (law == "BoundaryPDRBF" or k == "fd") else pytest.mark.slow)
    for k in KINDS
    for law in LAWS
]


@pytest.mark.parametrize("kind,law", _MATRIX)
def test_accuracy_on_every_model_kind_and_law(kind, law):
    """Against Radau at rtol 1e-8 for the nonlinear laws, the exact step at dt = 1e-4 for the
    linear ones (an L-stable Radau damps their undamped grid modes), sinusoidal disturbance.
    """
    model, ctrl = KINDS[kind](), LAWS[law]
    cl = ClosedLoop(model, ctrl, TH_D)
    method, _ = choose_method(cl)
    if ctrl.nonlinear_tip_rate:
        # the state-dependent gain on the stiff tip rate: implicit steps (tests/test_integrate_trbdf2a.py)
        assert method == ("trbdf2" if cl.folded else "trbdf2a")
        return
    assert method == "etdrk4"
    r = simulate(model, ctrl, 0.2, dt=1e-3, disturbance="sinusoidal")
    assert r.meta["method"] == "etdrk4" and r.meta["steps"] > 0
    if ctrl.is_linear:
        ref = simulate(model, ctrl, 0.2, dt=1e-4, disturbance="sinusoidal", method="exact")
        ref = {nm: ref[nm][::10] for nm in ("theta", "yL", "tau")}
    else:
        ref = _radau(model, ctrl, 0.2, 1e-3, disturbance="sinusoidal", rtol=1e-8)
    for nm in ("theta", "yL", "tau"):
        scale = max(np.abs(ref[nm]).max(), 1e-3)
        assert np.abs(r[nm] - ref[nm]).max() <= 2e-5 * scale, (nm, np.abs(r[nm] - ref[nm]).max(), scale)


def test_adaptive_gain_with_etdrk4_on_a_direct_model():
    """Asked for explicitly, 'etdrk4' runs the adaptive payload law (frozen gain c0 in the linear
    part, the rest explicit, projection of m_hat): against TR-BDF2 at dt = 1e-5.
    """
    model = fm.fd_model(P, 10, tip_shear="node")
    a = simulate(model, AdaptiveBoundary(), 0.1, dt=1e-3, disturbance="sinusoidal", method="etdrk4")
    b = simulate(model, AdaptiveBoundary(), 0.1, dt=1e-5, disturbance="sinusoidal", method="trbdf2")
    assert a["m_hat"].min() >= 0.01 and np.abs(a["m_hat"] - b["m_hat"][::100]).max() < 1e-4
    assert np.abs(a["theta"] - b["theta"][::100]).max() < 1e-7
    assert np.abs(a["yL"] - b["yL"][::100]).max() < 1e-6


def test_a_too_large_first_step_is_rejected_and_the_run_stays_accurate():
    model, ctrl = fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF()
    cl = ClosedLoop(model, ctrl, TH_D)
    ig = AdaptiveETD(affine_split(cl), as_disturbance("constant"), rtol=1e-8)
    ig.run(cl.initial_state(), [0.0, 0.5], h0=0.25)
    assert ig.n_rejected >= 2  # 0.25 s, then 0.05 s, ... are refused
    assert ig.steps[0].h < 0.05
    ref = _etd2_reference(0.5)
    th = ig.dense(ig.signal_rows, np.arange(501) * 1e-3)[:, list(ig.split.names).index("theta")]
    assert np.abs(th - ref["theta"]).max() < 1e-7


def test_dense_output_is_exact_at_steps_and_independent_of_the_grid():
    model, ctrl = fm.fd_model(P, 20, tip_shear="node"), BoundaryPDRBF()
    cl = ClosedLoop(model, ctrl, TH_D)
    ig = AdaptiveETD(affine_split(cl), as_disturbance("constant")).run(cl.initial_state(), [0.0, 0.3])
    Tx = ig.mf.T
    for st in ig.steps[:: max(1, len(ig.steps) // 7)]:
        np.testing.assert_allclose(ig.dense(Tx, [st.t0])[0], ig.state(st.w), rtol=0, atol=1e-12)
    # the reported grid does not change the run: dt = 5e-4 and 4e-3 agree on common times
    a = simulate(model, ctrl, 0.4, dt=5e-4, disturbance="constant")
    b = simulate(model, ctrl, 0.4, dt=4e-3, disturbance="constant")
    assert a.meta["steps"] == b.meta["steps"]
    for nm in ("theta", "yL", "F", "W1_2"):
        np.testing.assert_allclose(a[nm][::8], b[nm], rtol=0, atol=1e-12 * max(1.0, np.abs(b[nm]).max()))


def test_coarse_output_grid_keeps_the_accuracy():
    """Dt = 0.1 s: with the fixed-step methods theta was 1.3 % off at dt = 0.5 s; here the
    step does not depend on dt.
    """
    model = fm.galerkin(P, 4)
    fine = simulate(model, BoundaryPDRBF(), 4.0, dt=1e-3, disturbance="constant")
    coarse = simulate(model, BoundaryPDRBF(), 4.0, dt=0.1, disturbance="constant")
    assert np.abs(coarse["theta"] - fine["theta"][::100]).max() < 1e-12


def test_tighter_rtol_is_more_accurate():
    model, ctrl = fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF()
    ref = _etd2_reference(0.5)
    errs = [
        np.abs(simulate(model, ctrl, 0.5, dt=1e-3, disturbance="constant", rtol=rt)["theta"] - ref["theta"]).max()
        for rt in (1e-5, 1e-7, 1e-9)
    ]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-8, errs


def test_fallback_when_the_linear_part_is_defective():
    """The open loop's rigid mode is a Jordan block: the modal form is refused, 'auto' falls back
    to the exact step (linear law) and an explicit 'etdrk4' request fails clearly.
    """
    model = fm.fd_model(P, 10, tip_shear="node")
    cl = ClosedLoop(model, OpenLoop(), TH_D)
    with pytest.raises(ValueError, match="defective"):
        ModalForm(affine_split(cl))
    assert choose_method(cl)[0] == "exact"
    r = simulate(model, OpenLoop(), 0.1, dt=1e-3)
    assert r.meta["method"] == "exact"
    with pytest.raises(ValueError, match="defective"):
        simulate(model, OpenLoop(), 0.1, dt=1e-3, method="etdrk4")


def test_folded_adaptive_gain_is_refused_by_the_split():
    cl = ClosedLoop(fm.fem_model(P, 4), AdaptiveBoundary(), TH_D)
    with pytest.raises(ValueError, match="trbdf2"):
        affine_split(cl)
    r = simulate(fm.fem_model(P, 4), AdaptiveBoundary(), 0.05, dt=1e-3)
    assert r.meta["method"] == "trbdf2" and "rtol" not in r.meta


def test_rtol_validation():
    m = fm.fd_model(P, 10, tip_shear="node")
    for bad in (0.0, -1e-6, 0.5, float("nan")):
        with pytest.raises(ValueError, match="rtol"):
            simulate(m, BoundaryPDRBF(), 0.1, dt=1e-3, rtol=bad)
    with pytest.raises(ValueError, match="rtol applies"):
        simulate(m, BoundaryPD(), 0.1, dt=1e-3, method="exact", rtol=1e-6)


def test_agrees_with_the_exact_step_on_a_linear_law():
    m = fm.fd_model(P, 100, tip_shear="node")
    a = simulate(m, BoundaryPD(), 1.0, dt=5e-4, disturbance="constant")
    b = simulate(m, BoundaryPD(), 1.0, dt=5e-4, disturbance="constant", method="exact")
    assert a.meta["method"] == "etdrk4" and a.meta["steps"] < 20  # constant forcing: exact at any step
    assert np.abs(a["theta"] - b["theta"]).max() < 1e-7
    assert np.abs(a["yL"] - b["yL"]).max() < 1e-6
    assert np.abs(a["F"] - b["F"]).max() < 2e-4  # the exact step's own F error at dt is 7.6e-5 N
    np.testing.assert_allclose(a["energy"], b["energy"], rtol=0, atol=1e-5 * b["energy"].max())


def test_divergence_is_reported():
    with pytest.raises(SimulationDiverged, match=r"diverged at t = "):
        simulate(fm.fem_model(P, 8, tip_shear="element"), BoundaryPD(), 1.0, dt=5e-4, method="etdrk4")


def test_energy_is_computed_on_first_use_and_saved(tmp_path):
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPD(), 0.2, dt=1e-3)
    assert isinstance(r.signals, LazySignals) and "energy" in r.names
    E = r["energy"]
    assert E.shape == r.t.shape and E.max() > 0
    back = load_result(r.save(tmp_path / "r"))
    np.testing.assert_array_equal(back["energy"], E)


def test_dense_output_against_quadrature():
    """flexmodal.engine.etd_dense on synthetic steps (modes from lambda = 0 to -2e3 + 4e4 i, so both
    the Taylor and the particular-solution branches and their switch between steps are used),
    uniform and scattered output times, against w(s) = e^{s lam} w0 + int_0^s e^{(s-u) lam} g(u) du
    by adaptive quadrature. Second case: no mode slow in the long steps (their points take the
    quadratic-only path) and 2001 uniform points (pieces of up to 1024 points), checked at 40.
    """
    rng = np.random.default_rng(3)
    h = np.array([0.01, 0.3, 0.002, 0.7])
    t0 = np.concatenate([[0.0], np.cumsum(h)[:-1]])
    T = t0[-1] + h[-1]
    cases = [
        (
            np.array([0.0, -1e-3, -0.5 + 2j, -3.0, -20 + 300j, -2e3 + 4e4j]),
            [np.linspace(0.0, T, 41), np.sort(rng.uniform(0.0, T, 25))],
            None,
        ),
        (
            np.array([-0.5 + 2j, -3.0, -20 + 300j, -2e3 + 4e4j]),
            [np.linspace(0.0, T, 2001)],
            np.sort(rng.choice(2001, 40, replace=False)),
        ),
    ]
    for lam, grids, check in cases:
        K, n = len(h), len(lam)
        W, B0, B1, B2 = (rng.normal(size=(K, n)) + 1j * rng.normal(size=(K, n)) for _ in range(4))
        C = rng.normal(size=(3, n)) + 1j * rng.normal(size=(3, n))

        def exact(t, K=K, n=n, lam=lam, W=W, B0=B0, B1=B1, B2=B2, C=C):
            k = min(np.searchsorted(t0, t, side="right") - 1, K - 1)
            s = t - t0[k]
            w = np.empty(n, complex)
            for i, l in enumerate(lam):

                def g(u, part, s=s, k=k, i=i, l=l):
                    v = np.exp((s - u) * l) * (B0[k, i] + B1[k, i] * u / h[k] + B2[k, i] * (u / h[k]) ** 2)
                    return v.real if part == 0 else v.imag

                re = quad(g, 0.0, s, args=(0,), epsabs=1e-13, epsrel=1e-13, limit=400)[0]
                im = quad(g, 0.0, s, args=(1,), epsabs=1e-13, epsrel=1e-13, limit=400)[0]
                w[i] = np.exp(s * l) * W[k, i] + re + 1j * im
            return (C @ w).real

        for t_out in grids:
            got = dense_output(lam, C, t0, h, W, B0, B1, B2, t_out)
            idx = np.arange(len(t_out)) if check is None else check
            ref = np.array([exact(t) for t in t_out[idx]])
            assert np.abs(got[idx] - ref).max() <= 1e-9 * np.abs(ref).max(), np.abs(got[idx] - ref).max()


def test_rbf_estimates_are_computed_on_first_use_from_the_weights(tmp_path):
    """p1_hat, p2_hat are lazy signals: W1' phi and W2' phi with phi the Gaussian features of
    (e, e_t, theta_d, 0, 0) written out here (docs/controllers.md (C2)).
    """
    law = BoundaryPDRBF()
    r = simulate(fm.fd_model(P, 10, tip_shear="node"), law, 0.3, dt=1e-3, disturbance="constant")
    assert "'p1_hat' (lazy)" in repr(r.signals)  # not computed by the run
    e, et = r["theta"] - 0.5, r["theta_t"]
    x = np.vstack([e, et, np.full_like(e, 0.5), 0 * e, 0 * e])
    phi = np.exp(-((x[:, None, :] - RBF_CENTRES[:, :, None]) ** 2).sum(axis=0) / (2 * law.width**2))
    W = np.vstack([r[nm] for nm in law.state_names])  # W1 (5), then W2 (5)
    np.testing.assert_allclose(r["p1_hat"], (W[:5] * phi).sum(axis=0), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r["p2_hat"], (W[5:] * phi).sum(axis=0), rtol=1e-12, atol=1e-15)
    back = load_result(r.save(tmp_path / "r"))
    np.testing.assert_array_equal(back["p2_hat"], r["p2_hat"])


def test_frames_are_computed_on_first_use_and_agree_with_the_signals():
    """Result.states and field_y of an etdrk4 run are deferred (evaluated on first access, or
    when the result is pickled or saved); the frames' theta and y(L) (the field at x = L) agree
    with the signals at the frame times, which come from a separate evaluation of other rows.
    """
    import pickle

    r = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF(), 0.4, dt=1e-3, disturbance="constant")
    assert r.__dict__["_pending"].keys() == {"states", "field_y"}
    i = r.frame_indices
    np.testing.assert_allclose(r.states[:, 0], r["theta"][i], rtol=0, atol=1e-12)  # q0 = theta
    np.testing.assert_allclose(r.field_y[:, -1], r["yL"][i], rtol=0, atol=1e-12)
    r2 = simulate(fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF(), 0.4, dt=1e-3, disturbance="constant")
    back = pickle.loads(pickle.dumps(r2))
    np.testing.assert_array_equal(back.states, r.states)
    with pytest.raises(ValueError, match="states must have shape"):
        type(r)(r.t, dict(r.signals), 0.5, r.meta, r.t_frames, r.field_x, r.field_y, r.states[:-1])
