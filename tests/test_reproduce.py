"""The paper reproduction (flexmodal reproduce): quick mode end to end, Table 2 bookkeeping, the
command's options, the worker jobs.
"""

import dataclasses
import inspect
import json
import math
import pickle
import time

import numpy as np
import pytest
from test_report import check_report

import flexmodal as fm
from flexmodal import reproduce as rp
from flexmodal.cli import main
from flexmodal.controllers import BoundaryPDRBF, build_controller
from flexmodal.reproduce import audit, audit_report, report, runs
from flexmodal.reproduce.figures import envelope
from flexmodal.specs import build_model


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    assert main(["reproduce", "--quick", "--out", str(out), "--workers", "2"]) == 0
    return out


def test_quick_mode_writes_every_file(quick_run):
    for name in ("table2.json", "table2.md", "report.md"):
        assert (quick_run / name).stat().st_size > 0
    for ctrl in rp.CONTROLLERS:
        for k in (3, 4, 5, 6, 7):
            assert (quick_run / f"fig{k}_{ctrl}.png").stat().st_size > 10_000
    assert not list(quick_run.rglob("*.tmp*"))
    # the workers' markers and figure locks (flexmodal.reproduce.runs) are gone
    assert not list(quick_run.rglob(".flexmodal-*"))
    report = (quick_run / "report.md").read_text()
    for ctrl in rp.CONTROLLERS:  # every law's figures are linked, whichever process drew them
        assert f"(fig5_{ctrl}.png)" in report


def test_quick_mode_has_finite_metrics_for_all_three_controllers(quick_run):
    d = json.load(open(quick_run / "table2.json"))
    assert d["reference"] == rp.DEFAULT_REFERENCE and d["quick"] is True
    full = [r for r in d["rows"] if r["model"] == "fd:20/node"]
    assert sorted(r["controller"] for r in full) == sorted(rp.CONTROLLERS)
    for r in full:  # the runs last until the reference has ended and the laws have settled
        for k in ("response_time", "max_deformation_rate", "mean_M", "mean_tau"):
            assert math.isfinite(r[k]), (r["controller"], k)
    assert d["t_final"] == 13.0  # quintic:6.6 is within 0.2 % of 0.5 rad at 6.2 s; + 6 s, rounded up


def test_quick_report_is_true_to_its_run(quick_run):
    d = json.load(open(quick_run / "table2.json"))["scenario"]
    scn = rp.Scenario(**{**d, "models": tuple(rp.ModelRun(**m) for m in d["models"])})
    check_report((quick_run / "report.md").read_text(), scn)
    assert "Full model `fd:20/node`" in (quick_run / "table2.md").read_text()


def test_quick_step_runs_settle_on_the_full_model():
    # the quick scenario of a step: the full model's three runs, in this process (about 2 s)
    scn = rp.scenario(quick=True, reference="step")
    assert scn.t_final == 6.0 and scn.full.spec == "fd:20/node"
    model = build_model(scn.full.spec, fm.PAPER)
    for law in rp.CONTROLLERS:
        r = fm.simulate(
            model, build_controller(law), scn.t_final, dt=scn.dt, theta_d=scn.theta_d(), disturbance=scn.disturbance
        )
        assert math.isfinite(r.metrics()["response_time"]), law


def test_quick_length_follows_the_reference():
    assert rp.scenario(quick=True, reference="quintic:2").t_final == math.ceil(2 * 0.9397 + 6)
    assert rp.scenario(quick=True, reference="filtered:1").t_final == 15.0  # 1 - e^-x (1 + x) = 0.998 at x = 8.46
    assert rp.scenario(quick=True, reference="step", t_final=2.5).t_final == 2.5  # given: kept
    assert rp.scenario(reference="quintic:6.6").t_final == 20.0 and rp.scenario().quick_changes == ()
    with pytest.raises(ValueError, match="reference 'quintic:100' does not reach its set-point within 54 s"):
        rp.scenario(quick=True, reference="quintic:100")


def test_table_paper_values_are_the_papers():
    # typed from Table 2 of Pei et al. (2021): adaptive [5], RBF [8], proposed
    expect = {
        "AdaptiveBoundary": (7, -0.2132, 0.2964, -0.3334),
        "RBFNN": (9, -0.1396, 0.7233, -0.8040),
        "BoundaryPDRBF": (6, -0.0269, 0.3333, -0.3750),
    }
    for ctrl, (rt, rate, m, tau) in expect.items():
        p = rp.PAPER_TABLE2[ctrl]
        assert (p["response_time"], p["max_deformation_rate"], p["mean_M"], p["mean_tau"]) == (rt, rate, m, tau)


def test_rows_carry_relative_differences_and_the_faster_claim():
    s = [
        {
            "controller": c,
            "model": "m",
            "method": "auto",
            "metrics": {
                "response_time": t,
                "max_deformation_rate": -0.1,
                "mean_F": 0.3,
                "mean_tau": -0.3,
                "peak_tip_deflection": 0.1,
                "final_error": 0.0,
            },
        }
        for c, t in (("AdaptiveBoundary", 7.0), ("RBFNN", 9.0), ("BoundaryPDRBF", 4.0))
    ]
    rows = rp.table2_rows(s)
    assert rows[0]["rel_diff"]["response_time"] == pytest.approx(0.0)
    assert rows[2]["rel_diff"]["response_time"] == pytest.approx((4 - 6) / 6)
    claim = rp.faster_check(rows)
    assert all(c["at_least_30pct_faster"] for c in claim)  # 4 <= 0.7*7 and 4 <= 0.7*9
    s[2]["metrics"]["response_time"] = 5.0
    claim = rp.faster_check(rp.table2_rows(s))
    assert [c["at_least_30pct_faster"] for c in claim] == [False, True]  # 5 > 4.9, 5 <= 6.3


def test_proposed_law_final_error_without_disturbance():
    r = fm.simulate(fm.fd_model(fm.PAPER, 10), BoundaryPDRBF(), 20.0, disturbance=None)
    assert abs(r.metrics()["final_error"]) < 1e-2
    assert np.all(np.isfinite(r["F"]))


def test_bad_options_are_rejected():
    with pytest.raises(ValueError, match="grid"):
        rp.scenario("fine")
    with pytest.raises(ValueError, match="reference 'quintic:-1': duration must be > 0"):
        rp.scenario(reference="quintic:-1")
    with pytest.raises(ValueError, match="t_final"):
        rp.run("/tmp/never", t_final=-1.0)
    with pytest.raises(ValueError, match="disturbance"):
        rp.run("/tmp/never", disturbance="gusty")


def test_plotted_envelope_keeps_every_extreme():
    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 20.0, 40001)
    y = np.sin(7 * t) * np.exp(-0.1 * t) + 1e-3 * rng.normal(size=t.size)
    y[12345] = 5.0  # an isolated spike
    te, ye = envelope(t, y, 4000)
    assert len(te) <= 4010 and np.all(np.diff(te) > 0)
    assert ye.max() == y.max() == 5.0 and ye.min() == y.min()
    # every bucket's extremes are drawn: the envelope's running max over any window matches
    for a, b in ((0.0, 1.0), (6.1, 6.2), (19.0, 20.0)):
        m, me = (t >= a) & (t <= b), (te >= a) & (te <= b)
        assert abs(ye[me].max() - y[m].max()) < 0.02 and abs(ye[me].min() - y[m].min()) < 0.02
    ts, ys = envelope(t[:100], y[:100], 4000)
    assert np.array_equal(ts, t[:100]) and np.array_equal(ys, y[:100])


# --- the command's options ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, match",
    [
        (["--reference", "quintic:abc"], "the duration after ':' must be a number of seconds"),
        (["--reference", "quintic:-1"], "reference 'quintic:-1': duration must be > 0"),
        (["--reference", "quintic:inf"], "duration must be finite"),
        (["--reference", "bogus"], "reference must be 'step', 'quintic:T' or 'filtered:T', got 'bogus'"),
        (["--reference", "step:3"], "takes no duration"),
        (["--quick", "--reference", "quintic:100"], "does not reach its set-point"),
        (["--t-final", "nan"], "t_final must be a positive number"),
        (["--audit", "--reference", "step"], "--audit does not use --reference"),
        (["--audit", "--grid", "paper"], "--audit does not use --grid"),
        (["--audit", "--disturbance", "none", "--grid", "coarse"], "--audit does not use --grid, --disturbance"),
        (["--audit", "--reference", "bogus"], "--audit does not use --reference"),
        (["--audit", "--t-final", "nan"], "t_final must be finite"),
        (["--audit", "--t-final", "-3"], "t_final must be > 0"),
        (["--audit", "--quick", "--t-final", "0.05"], "whole number (>= 1) of the audit's search steps 0.02 s"),
    ],
)
def test_cli_refuses_before_any_work(tmp_path, capsys, argv, match):
    out = tmp_path / "o"
    t0 = time.perf_counter()
    assert main(["reproduce", *argv, "--out", str(out)]) == 2
    assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not out.exists()  # no run started, nothing written


def _refuse(*args, **kwargs):
    raise ValueError("refused by the test")


def test_cli_says_why_when_every_run_failed(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runs, "simulate", _refuse)  # workers 1: the runs are in this process
    out = tmp_path / "o"
    assert main(["reproduce", "--quick", "--workers", "1", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "every one of the 6 runs failed" in err and "refused by the test" in err
    text = (out / "report.md").read_text()
    assert "## Runs that did not complete (6 of 6)" in text and "No run on the full model" in text


def test_jobs_are_frozen_and_picklable(tmp_path):
    scn = rp.scenario(quick=True)
    job = rp.RunJob("RBFNN", scn.full, 1.0, scn.dt, scn.reference, "none", (("EI", 3.0),), "a.npz", "o", ("a.npz",))
    assert pickle.loads(pickle.dumps(job)) == job
    with pytest.raises(dataclasses.FrozenInstanceError):
        job.t_final = 2.0
    f = runs.FindingsJob(tuple(sorted(fm.PAPER.to_dict().items())))
    assert pickle.loads(pickle.dumps(f)) == f and pickle.loads(pickle.dumps(scn)) == scn


def test_laws_come_from_the_one_registry():
    assert not hasattr(runs, "_controller")
    for module in (runs, report, audit, audit_report):
        src = inspect.getsource(module)
        for law in ("AdaptiveBoundary", "RBFNN", "BoundaryPDRBF"):
            assert f"import {law}" not in src and f", {law}" not in src.split("__all__")[0], (module.__name__, law)
