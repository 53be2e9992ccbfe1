"""`flexmodal reproduce --experiment` (docs/reproduction.md §9) and the out-and-back reference."""

from __future__ import annotations

import json
import math
import re

import casadi as ca
import numpy as np
import pytest
from test_reference import assert_derivatives_match_central_differences

import flexmodal as fm
from flexmodal import reference as ref
from flexmodal.cli import main
from flexmodal.controllers import build_controller
from flexmodal.reproduce import experiment as ex
from flexmodal.reproduce.experiment_report import render_experiment_report

# --- the out-and-back reference --------------------------------------------------------------------
CYCLES = [ref.out_and_back(0.5, 6.6, 3.0, 6.6), ref.out_and_back(-1.2, 1.0, 0.0, 2.5), ref.OutBack(0.3, 2.0, 1.5, 0.7)]


@pytest.mark.parametrize("r", CYCLES, ids=lambda r: r.describe())
def test_outback_derivatives_match_central_differences(r):
    assert_derivatives_match_central_differences(r, np.linspace(0.013, r.settle_time + 1.0, 700))


@pytest.mark.parametrize("r", CYCLES, ids=lambda r: r.describe())
def test_outback_rests_at_every_corner_and_peaks_at_mid_leg(r):
    A, To, Th, Tb = r.amplitude, r.out, r.hold, r.back
    corners = np.array([0.0, To, To + Th, To + Th + Tb, To + Th + Tb + 5.0])
    th, th_t, th_tt = r(corners)
    np.testing.assert_allclose(th, [0.0, A, A, 0.0, 0.0], atol=1e-15)
    assert np.all(np.abs(th_t) < 1e-15) and np.all(np.abs(th_tt) < 1e-15)
    # a quintic's peak speed is 30/16 of its mean speed, at mid-leg; the legs are half-way there
    mid = r(np.array([To / 2, To + Th + Tb / 2]))
    np.testing.assert_allclose(mid[0], [A / 2, A / 2], rtol=1e-12)
    np.testing.assert_allclose(mid[1], [15 * A / (8 * To), -15 * A / (8 * Tb)], rtol=1e-12)
    if Th > 0:
        hold = r(np.linspace(To, To + Th, 7))
        assert np.all(hold[0] == A) and not np.any(hold[1]) and not np.any(hold[2])
    assert r.final == 0.0 and r.settle_time == pytest.approx(To + Th + Tb)
    assert r.transition_time == min(To, Tb)


def test_outback_scalar_and_symbolic_forms_are_the_array_form():
    r = CYCLES[2]
    t = np.linspace(-0.5, r.settle_time + 0.5, 97)
    arr = np.array(r(t))
    one = np.array([[float(v) for v in r(float(x))] for x in t]).T
    np.testing.assert_array_equal(arr, one)
    s = ca.SX.sym("t")
    f = ca.Function("f", [s], list(r.symbolic(s)))
    sym = np.array([[float(v) for v in f(x)] for x in t]).T
    np.testing.assert_allclose(sym, arr, rtol=1e-14, atol=1e-15)


def test_outback_parsing():
    assert ref.parse_outback("outback:0.5,6.6,3,6.6") == ref.OutBack(0.5, 6.6, 3.0, 6.6)
    assert ref.as_reference(CYCLES[0]) is CYCLES[0]
    for bad, match in [
        ("outback:0.5,1,1", "four numbers"),
        ("outback:a,1,1,1", "must be numbers"),
        ("outback:0.5,0,1,1", "out must be > 0"),
        ("outback:0.5,1,-1,1", "hold must be >= 0"),
        ("outback:0,1,1,1", "nonzero"),
        ("quintic:2", "outback:A,T_out,T_hold,T_back"),
        (3, "outback:A,T_out,T_hold,T_back"),
    ]:
        with pytest.raises(ValueError, match=match):
            ref.parse_outback(bad)
    with pytest.raises(ValueError, match="not a set-point"):
        ref.parse_reference("outback:0.5,1,1,1", 0.5)


def test_a_law_tracks_the_cycle():
    r = ref.out_and_back(0.5, 2.0, 1.0, 2.0)
    res = fm.simulate(fm.fem_model(fm.PAPER, 6), build_controller("BoundaryPD"), 8.0, dt=5e-3, theta_d=r)
    np.testing.assert_allclose(res["theta_d"], r(res.t)[0])
    assert abs(res["theta"][res.t == 3.0][0] - 0.5) < 0.02  # at the far end during the hold
    assert abs(res["theta"][-1]) < 2e-3  # back at 0
    assert res.meta["reference"] == r.describe()


# --- the scenario and its loop ---------------------------------------------------------------------
def test_scenario_states_its_loop():
    scn = ex.experiment_scenario()
    assert scn.sample_times == (1e-3, 2e-3, 5e-3, 10e-3, 20e-3) and scn.dampings == (0.0, 1e-4, 1e-3)
    r = scn.reference()
    assert (r.amplitude, r.out, r.hold, r.back) == (0.5, 6.6, 3.0, 6.6)
    assert scn.t_final == 20.0  # 16.2 s of motion, 3 s at rest, a whole second
    lp = scn.loop(5e-3)
    assert lp.sample_time == 5e-3 and lp.delay == 5e-3 and lp.hold == "zoh"
    assert lp.limits["saturation"] == {"tau": 5.0}
    assert lp.limits["quantization"] == {"theta": pytest.approx(2 * math.pi / 20000, rel=1e-15)}
    assert lp.limits["rate_estimate"] == ("difference", 2e-3)
    q = ex.experiment_scenario(quick=True)
    assert len(q.sample_times) < len(scn.sample_times) and not q.sensitivity
    with pytest.raises(ValueError, match="kelvin_voigt = 0"):
        ex.experiment_scenario(p=fm.PAPER.with_(kelvin_voigt=1e-4))
    with pytest.raises(ValueError, match="over the experiment's 60 s"):
        ex.experiment_scenario(reference="outback:0.5,10,40,10")


def test_the_loop_saturates_the_torque_and_reads_the_encoder():
    """RBFNN at T = 5 ms on the damped beam: the law asks for more than the limit within a second."""
    scn = ex.experiment_scenario()
    T, lim = 5e-3, scn.torque_limit
    q = 2 * math.pi / scn.encoder_counts
    model = fm.fem_model(fm.PAPER.with_(kelvin_voigt=1e-4), 10)
    r = fm.simulate(model, build_controller("RBFNN"), 1.0, dt=T, theta_d=scn.reference(), loop=scn.loop(T))
    assert np.abs(r["tau_cmd"]).max() > 2 * lim  # the limit binds
    assert np.abs(r["tau"]).max() <= lim
    # the command of sample k reaches the hub one sample later, clipped (the outputs are the samples)
    np.testing.assert_array_equal(r["tau"][1:], np.clip(r["tau_cmd"][:-1], -lim, lim))
    counts = r["theta_meas"] / q
    assert np.abs(counts - np.round(counts)).max() < 1e-6
    assert np.abs(r["theta"] - r["theta_meas"]).max() <= q / 2 * (1 + 1e-9)  # outputs at the sample instants
    assert np.unique(np.round(counts)).size > 3


def test_verdicts_of_synthetic_runs():
    t = np.linspace(0.0, 5.0, 501)
    zero = np.zeros_like(t)
    args = dict(limit=5.0, amplitude=0.5, L=1.0)
    assert ex.verdict(t, zero + 0.009, zero, zero, zero + 4.9, **args) == "stable"  # inside the 2 % band (0.01)
    assert ex.verdict(t, zero + 0.011, zero, zero, zero, **args) == "runs away"
    assert ex.verdict(t, zero, zero, zero + 0.011, zero, **args) == "runs away"  # the tip outside 1 cm
    tau = np.where(np.arange(t.size) % 20 == 0, 5.0, 0.0)  # at the limit on 5 % of the last second
    assert ex.verdict(t, zero, zero, zero, tau, **args) == "limit cycle"
    early = np.where(t < 3.0, 5.0, 0.0)  # saturated only before the last second
    assert ex.verdict(t, zero, zero, zero, early, **args) == "stable"


def _fake_results(scn):
    """What the workers return, made up: enough to render every part of the report."""
    out = []
    t = np.linspace(0.0, scn.t_final, 101)
    for c in scn.dampings:
        for law in ex.LAWS:
            delay = 0.0 if law != "RBFNN" or c == 0 else 5.17e-3
            mech = "no material damping (kelvin_voigt = viscous = 0): ..." if c == 0 else "high-frequency chain: ..."
            out.append({"kind": "margin", "law": law, "damping": c, "delay": delay, "omega": 300.0, "mechanism": mech})
            m = dict(
                peak_tau=0.01,
                peak_tip_deflection=1e-4,
                max_tracking_error=2e-4,
                response_out=5.7,
                response_back=5.7,
                final_error=1e-7,
            )
            ideal = {"kind": "ideal", "law": law, "damping": c, "metrics": m, "t": t, "tau": 0 * t}
            out.append({**ideal, "wall_time": 1.0})
            for T in scn.sample_times:
                run = {"kind": "loop", "law": law, "damping": c, "T": T, "rate_filter": scn.rate_filter}
                if law == "RBFNN" and T == scn.sample_times[0]:
                    run.update(verdict="stable", metrics={**m, "saturated_fraction": 0.0}, t=t, tau=0.5 + 0 * t)
                    run["linear_growth"] = 0.29 if c == 0 else -2.0
                else:
                    run.update(verdict="diverged", diverged_at=0.25, error="diverged at t = 0.25 s")
                out.append({**run, "wall_time": 0.1})
    return out


def test_report_renders_from_its_numbers():
    scn = ex.experiment_scenario(quick=True)
    data = ex.collect(scn, _fake_results(scn))
    data["elapsed"] = {"runs": 1.0, "total": 1.0, "workers": 2}
    text = render_experiment_report(data)
    assert not re.search(r"[{}]", text)
    assert "T = 2, 5 ms" in text and "latency of h = T" in text and "20000 counts per revolution" in text
    assert "|τ| ≤ 5 N·m" in text and "`fem:10`" in text and "c = 0, 0.0001 s" in text
    assert "TAU = 2 ms" in text and "Quick run" in text and "out of reach" in text
    # the RBFNN runs are the only stable ones; the undamped one's linearized loop grows
    assert data["stable"]["RBFNN"] == {"0": [2e-3], "0.0001": [2e-3]}
    assert "cannot run in a serial-port loop on this beam, damped or not" in text
    assert "RBFNN at c = 0 s, T = 2 ms: 0.29 1/s" in text
    assert data["table3"]["RBFNN"]["ours"]["2"] == {"mean": 0.5, "std": 0.0, "max": 0.5}
    assert "5.17 ms at c = 0.0001 s (so T ≲ 3.4 ms" in text


# --- the command -----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, match",
    [
        (["--experiment", "--grid", "paper"], "--experiment does not use --grid"),
        (["--experiment", "--disturbance", "none"], "--experiment does not use --disturbance"),
        (["--experiment", "--t-final", "5"], "--experiment does not use --t-final"),
        (["--experiment", "--kelvin-voigt", "1e-4"], "--experiment does not use --kelvin-voigt"),
        (["--experiment", "--audit"], "two different runs"),
        (["--experiment", "--reference", "quintic:6.6"], "--reference must be outback"),
        (["--experiment", "--reference", "outback:0.5,1"], "four numbers"),
        (["--experiment", "--reference", "outback:0.5,10,45,10"], "over the experiment's 60 s"),
        (["--experiment", "--params", "/nonexistent.toml"], "--params /nonexistent.toml"),
        (["--reference", "outback:0.5,1,1,1"], "the motion of --experiment"),
    ],
)
def test_cli_refuses_before_any_work(tmp_path, capsys, argv, match):
    out = tmp_path / "o"
    assert main(["reproduce", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not out.exists()


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiment")
    assert main(["reproduce", "--experiment", "--quick", "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_quick_experiment_writes_its_files(quick_run):
    text = (quick_run / "report.md").read_text()
    data = json.loads((quick_run / "experiment.json").read_text())
    png = (quick_run / "fig9_torque.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 50_000
    assert not re.search(r"[{}]", text)
    sc = data["scenario"]
    assert "T = " + ", ".join(f"{1e3 * T:g}" for T in sc["sample_times"]) + " ms" in text
    for phrase in ("latency of h = T", "20000 counts per revolution", "|τ| ≤ 5 N·m", "`fem:10`", "c = 0, 0.0001 s"):
        assert phrase in text, phrase
    assert {r["law"] for r in data["runs"]} == set(ex.LAWS)
    assert len(data["runs"]) == len(ex.LAWS) * len(sc["sample_times"]) * len(sc["dampings"])
    for r in data["runs"]:
        assert r["verdict"] in ex.VERDICTS
        if r["verdict"] == "diverged":
            assert r["diverged_at"] > 0 and f"diverged at t = {r['diverged_at']:.3g} s" in text
        else:
            assert r["max_applied_tau"] <= sc["torque_limit"]
            assert r["encoder_residual"] < 1e-6
    # the PDE's margins, as the docs give them (docs/spillover.md §10)
    m = {(x["law"], x["damping"]): x["delay"] for x in data["margins"]}
    assert m[("BoundaryPDRBF", 1e-4)] == 0.0 and m[("AdaptiveBoundary", 0.0)] == 0.0
    assert m[("RBFNN", 1e-4)] == pytest.approx(5.174e-3, rel=1e-3)
