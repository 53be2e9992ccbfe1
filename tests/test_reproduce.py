"""The paper reproduction (flexmodal reproduce): quick mode end to end, Table 2 bookkeeping."""

import json
import math

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.reproduce.figures import envelope
from flexmodal import reproduce as rp
from flexmodal.controllers import BoundaryPDRBF


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    from flexmodal.cli import main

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
    rows = json.load(open(quick_run / "table2.json"))["rows"]
    full = [r for r in rows if r["model"] == "fd:20"]
    assert sorted(r["controller"] for r in full) == sorted(rp.CONTROLLERS)
    for r in full:
        for k in ("max_deformation_rate", "mean_M", "mean_tau"):
            assert math.isfinite(r[k]), (r["controller"], k)


def test_table_paper_values_are_the_papers():
    # typed from Table 2 of Pei et al. (2021): adaptive [5], RBF [8], proposed
    expect = {"AdaptiveBoundary": (7, -0.2132, 0.2964, -0.3334), "RBFNN": (9, -0.1396, 0.7233, -0.8040),
              "BoundaryPDRBF": (6, -0.0269, 0.3333, -0.3750)}
    for ctrl, (rt, rate, m, tau) in expect.items():
        p = rp.PAPER_TABLE2[ctrl]
        assert (p["response_time"], p["max_deformation_rate"], p["mean_M"], p["mean_tau"]) == (rt, rate, m, tau)


def test_rows_carry_relative_differences_and_the_faster_claim():
    s = [{"controller": c, "model": "m", "method": "auto",
          "metrics": {"response_time": t, "max_deformation_rate": -0.1, "mean_F": 0.3, "mean_tau": -0.3,
                      "peak_tip_deflection": 0.1, "final_error": 0.0}}
         for c, t in (("AdaptiveBoundary", 7.0), ("RBFNN", 9.0), ("BoundaryPDRBF", 4.0))]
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
