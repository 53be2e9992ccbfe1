"""The loop as built, in simulation (flexmodal.Loop, flexmodal.engine.sampled; docs/simulation.md §7).

Each field against an independent reference: the exact ZOH lifting (analysis.sampled_poles), a
method-of-steps DDE solve with scipy, the actuator's corners, the encoder step, the noise variance,
and the energy balance between samples.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import flexmodal as fm
from flexmodal.analysis import max_sample_time, sampled_poles
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.loop import Loop, encoder
from flexmodal.sweep import simulate_many

KV = fm.PAPER.with_(kelvin_voigt=1e-3)
NO_M = BoundaryPD(tip_rate_term=False)


@pytest.mark.parametrize(
    ("spec", "law", "dist"),
    [("fem:6", NO_M, None), ("fd:20/node", BoundaryPDRBF(), "constant"), ("galerkin:3", JointPD(), None)],
)
def test_ideal_loop_is_todays_run_bit_for_bit(spec, law, dist):
    m = fm.build_model(spec, fm.PAPER)
    a = fm.simulate(m, law, 2.0, dt=1e-3, disturbance=dist)
    b = fm.simulate(m, law, 2.0, dt=1e-3, disturbance=dist, loop=Loop())
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k]), k
    assert a.meta["method"] == b.meta["method"]


def _growth(t, y, t0):
    """Growth rate of the envelope of y after t0: the slope of log max|y| over windows."""
    sel = t >= t0
    tt, yy = t[sel], np.abs(y[sel])
    w = max(8, len(tt) // 12)
    peaks = np.array([yy[i : i + w].max() for i in range(0, len(tt) - w, w)])
    times = np.array([tt[i : i + w][np.argmax(yy[i : i + w])] for i in range(0, len(tt) - w, w)])
    return float(np.polyfit(times, np.log(peaks), 1)[0])


def test_zoh_growth_matches_the_exact_lifting():
    """Just above the largest stable sample time the sampled run grows at ln(max|z|)/T of the exact
    ZOH lifting of the linear loop.
    """
    m = fm.build_model("fem:4", KV)
    T = 1.04 * max_sample_time(m, NO_M)
    sp = sampled_poles(m, NO_M, T)
    rate = math.log(sp.max_modulus) / T
    assert rate > 1.0
    r = fm.simulate(m, NO_M, 400 * T, dt=T / 4, theta_d=0.5, loop=Loop(sample_time=T))
    got = _growth(r.t, r.signals["lxxx_L"], 0.8)
    assert got == pytest.approx(rate, rel=0.05)


def _dde_theta(model, law, h, t_end, theta_d):
    """Method of steps with scipy (solve_ivp, dense output): x' = A x + B u(t - h), u = G (C x - r)."""
    fo = model.first_order()
    names = list(fo.output_names)
    G = np.zeros((2, len(names)))
    for (inp, sig), g in law.gains(fo.p).items():
        G[("tau", "F").index(inp), names.index(sig)] += g
    r = np.array([fm.controllers.base.references(fo.p, theta_d).get(nm, 0.0) for nm in names])
    A, Bc, C = fo.A, fo.B[:, :2], fo.C
    read = [names.index(s) for (_, s) in law.gains(fo.p)]
    assert np.all(fo.D[read, :2] == 0)  # the signals the law reads have no feedthrough: u = G (C x - r)
    pieces, x0, t0 = [], np.zeros(fo.n_states), 0.0
    while t0 < t_end - 1e-12:
        t1 = min(t0 + h, t_end)
        prev = pieces[-1] if pieces else None

        def rhs(t, x, prev=prev):
            u = np.zeros(2) if prev is None else G @ (C @ prev.sol(t - h) - r)
            return A @ x + Bc @ u

        sol = solve_ivp(rhs, (t0, t1), x0, method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True)
        pieces.append(sol)
        x0, t0 = sol.y[:, -1], t1

    def theta(t):
        i = min(int(t // h), len(pieces) - 1)
        return float(C[names.index("theta")] @ pieces[i].sol(t))

    return theta


def test_delayed_linear_law_matches_a_method_of_steps_dde():
    """A fine sampled loop with a delay not a multiple of T tends to the continuous DDE at O(T)."""
    m = fm.build_model("fd:6/node", KV)
    h, t_end = 3.7e-3, 1.0
    theta = _dde_theta(m, JointPD(), h, t_end, 0.5)
    ref = np.array([theta(tt) for tt in np.linspace(0.0, t_end, 201)])
    errs = []
    for T in (4e-4, 2e-4):
        r = fm.simulate(m, JointPD(), t_end, dt=5e-3, loop=Loop(sample_time=T, delay=h))
        errs.append(np.abs(r.signals["theta"] - ref).max())
    assert errs[1] < 0.6 * errs[0]  # first order in T
    assert errs[1] < 2e-3


def test_actuator_chain_is_exact_at_its_corners():
    """Dead zone, rate limit and saturation, re-applied here to the recorded commands, give the
    applied torque exactly; the saturation's corner is reached exactly.
    """
    m = fm.build_model("fem:4", KV)
    T, d, rate, s = 1e-3, 0.5, 200.0, 3.0
    loop = Loop(sample_time=T, dead_zone={"tau": d}, rate_limit={"tau": rate}, saturation={"tau": s, "F": 0.4})
    r = fm.simulate(m, NO_M, 1.0, dt=T, loop=loop)
    tau, cmd, F = r.signals["tau"], r.signals["tau_cmd"], r.signals["F"]
    u, ref = 0.0, np.empty_like(cmd)
    for k, c in enumerate(cmd):
        v = c - math.copysign(min(abs(c), d), c)
        v = u + min(max(v - u, -rate * T), rate * T)
        u = min(max(v, -s), s)
        ref[k] = u
    assert np.array_equal(tau, ref)
    assert np.abs(tau).max() == s and np.abs(F).max() == 0.4
    assert np.abs(np.diff(tau)).max() <= rate * T * (1 + 1e-12)
    assert np.any(np.abs(cmd) > s) and np.any(np.abs(cmd) < d)  # every corner was visited


def test_encoder_quantization_appears_with_its_step():
    q = encoder(20000)
    m = fm.build_model("fem:4", KV)
    r = fm.simulate(m, NO_M, 0.5, dt=1e-3, loop=Loop(sample_time=1e-3, quantization={"theta": q}))
    counts = r.signals["theta_meas"] / q
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(r.signals["theta_meas"] - r.signals["theta"]).max() <= 0.5 * q * (1 + 1e-9)
    assert len(np.unique(np.round(counts))) > 100


def test_noise_has_the_stated_variance_and_is_reproducible():
    m = fm.build_model("fem:4", KV)
    loop = Loop(sample_time=1e-3, noise={"theta": 1e-4, "lxxx_L": (0.02, 50.0)}, seed=3)
    r = fm.simulate(m, NO_M, 4.0, dt=1e-3, loop=loop)
    n = r.signals["theta_meas"] - r.signals["theta"]
    assert n.std() == pytest.approx(1e-4, rel=0.05)
    assert abs(n.mean()) < 1e-4 * 4 / math.sqrt(n.size)
    c = r.signals["lxxx_L_meas"] - r.signals["lxxx_L"]
    assert c[1000:].std() == pytest.approx(0.02, rel=0.25)  # band-limited: fewer independent samples
    r2 = fm.simulate(m, NO_M, 4.0, dt=1e-3, loop=loop)
    assert np.array_equal(r.signals["theta_meas"], r2.signals["theta_meas"])


def test_energy_balance_between_samples():
    """Undamped plant, ZOH: over a sample interval the energy changes by the held inputs' work,
    tau (theta(t_k+1) - theta(t_k)) + F (l(L)(t_k+1) - l(L)(t_k)), to round-off.
    """
    m = fm.build_model("fd:10/node", fm.PAPER)
    r = fm.simulate(m, NO_M, 0.3, dt=1e-3, loop=Loop(sample_time=1e-3))
    E, th, lL = r.signals["energy"], r.signals["theta"], r.signals["lL"]
    work = r.signals["tau"][:-1] * np.diff(th) + r.signals["F"][:-1] * np.diff(lL)
    assert np.abs(np.diff(E) - work).max() <= 1e-9 * np.abs(E).max()


def test_tip_rate_of_a_force_balance_shear_needs_an_estimate():
    """A sampled law cannot read the rate of a force-balance shear exactly; differenced, the printed
    law (with m l_xxxt) is unstable at any sample time (its sampled limit is 0 on every grid,
    docs/spillover.md §10), and the run says so.
    """
    m = fm.build_model("fem:4", KV)
    with pytest.raises(ValueError, match="rate_estimate='difference'"):
        fm.simulate(m, BoundaryPD(), 0.1, dt=1e-3, loop=Loop(sample_time=1e-3))
    with pytest.raises(fm.SimulationDiverged, match="sampled loop diverged"):
        fm.simulate(m, BoundaryPD(), 1.0, dt=1e-3, loop=Loop(sample_time=1e-3, rate_estimate="difference:0.002"))
    r = fm.simulate(m, NO_M, 0.1, dt=1e-3, loop=Loop(sample_time=1e-3, rate_estimate="difference:0.002"))
    assert "lL_t_meas" in r.signals and "theta_t_meas" in r.signals


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"sample_time": -1e-3}, "sample_time"),
        ({"sample_time": 0.0}, "sample_time"),
        ({"delay": -1e-3}, "delay"),
        ({"delay": float("nan")}, "delay"),
        ({"saturation": 0.0}, "saturation"),
        ({"saturation": {"tau": -1.0}}, "saturation"),
        ({"saturation": {"torque": 1.0}}, "unknown signal 'torque'"),
        ({"rate_limit": {"F": 0.0}}, "rate_limit"),
        ({"dead_zone": {"tau": -0.1}}, "dead_zone"),
        ({"quantization": {"angle": 1e-3}}, "unknown signal 'angle'"),
        ({"quantization": 1e-3}, "quantization must be a mapping"),
        ({"noise": {"theta": -1.0}}, "noise"),
        ({"noise": {"theta": (1e-3, -5.0)}}, "bandwidth"),
        ({"noise": 1e-3}, "noise must be a mapping"),
        ({"seed": 1.5}, "seed"),
        ({"hold": "cubic"}, "hold"),
        ({"rate_estimate": "guess"}, "rate_estimate"),
        ({"rate_estimate": "difference:-1"}, "rate_estimate"),
    ],
)
def test_bad_loops_are_refused_at_once(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Loop(**kwargs)


def test_loop_arguments_of_simulate_are_checked():
    m = fm.build_model("fem:4", KV)
    with pytest.raises(TypeError, match=r"flexmodal\.Loop"):
        fm.simulate(m, NO_M, 0.1, loop={"sample_time": 1e-3})
    with pytest.raises(ValueError, match="method and rtol do not apply"):
        fm.simulate(m, NO_M, 0.1, method="etdrk4", loop=Loop(sample_time=1e-3))
    with pytest.raises(ValueError, match="exceeds t_final"):
        fm.simulate(m, NO_M, 0.1, loop=Loop(sample_time=1.0))


def _oscillation_growth(r, omega, t0):
    """Growth rate of the oscillation near omega in lxxx_L after t0 (one-period moving mean removed)."""
    t, y = r.t, r.signals["lxxx_L"]
    dt = t[1] - t[0]
    w = round(2 * (2 * np.pi / omega) / dt)
    yy = y - np.convolve(y, np.ones(w) / w, mode="same")
    idx = np.arange(np.searchsorted(t, t0), len(t) - 2 * w, w)
    peaks = np.array([np.abs(yy[i : i + w]).max() for i in idx])
    return float(np.polyfit(t[idx], np.log(peaks), 1)[0])


@pytest.mark.parametrize(
    ("spec", "dt", "t_final"),
    [("fem:16", 5e-5, 1.0), pytest.param("fem:40", 2e-5, 1.5, marks=pytest.mark.slow)],
)
@pytest.mark.parametrize("factor", [1.2, 0.8])
def test_delayed_run_grows_and_decays_as_the_pde_predicts(spec, dt, t_final, factor):
    """BoundaryPD without the m-term at c = 1e-4: at 1.2x and 0.8x the PDE's delay margin, the
    oscillation at the crossing grows / decays at the real part of the PDE's rightmost oscillatory
    delayed root, within 10 %.
    """
    p = fm.PAPER.with_(kelvin_voigt=1e-4)
    pde = fm.pde_model(p)
    h = factor * pde.delay_margin(NO_M).delay
    roots = pde.closed_loop_poles(NO_M, delay=h, box=(-300.0, 3000.0))
    osc = roots[np.abs(roots.imag) > 300.0]
    z = osc[np.argmax(osc.real)]
    r = fm.simulate(fm.build_model(spec, p), NO_M, t_final, dt=dt, loop=Loop(delay=h))
    g = _oscillation_growth(r, abs(z.imag), 0.3)
    assert (g > 0) == (factor > 1)
    assert g == pytest.approx(z.real, rel=0.1)


def test_sweeps_take_a_loop_and_need_a_seed_for_noise():
    plants = [KV, KV.with_(m=0.2)]
    with pytest.raises(ValueError, match="needs a seed"):
        simulate_many(
            "fem:4", NO_M, params_list=plants, t_final=0.5, loop=Loop(sample_time=1e-3, noise={"theta": 1e-4})
        )
    out = simulate_many("fem:4", NO_M, params_list=plants, t_final=0.5, dt=1e-3, loop=Loop(sample_time=1e-3))
    direct = fm.simulate(
        fm.build_model("fem:4", KV), NO_M, 0.5, dt=1e-3, disturbance="constant", loop=Loop(sample_time=1e-3)
    )
    assert out[0]["method"] == "sampled"
    assert out[0]["final_error"] == pytest.approx(direct.metrics()["final_error"], rel=1e-12)
