"""flexmodal.sweep.simulate_many: one law on many plants or gain sets, per-run metrics, through the
one pool (serial and processes give the same numbers), errors reported per run.
"""

import pytest

import flexmodal as fm
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF
from flexmodal.sweep import SweepFailed, simulate_many


def test_metrics_match_single_runs_and_the_pool():
    plants = [{"EI": 2.7}, fm.PAPER.with_(m=0.18)]
    serial = simulate_many("fd:10", BoundaryPDRBF(), plants, t_final=2.0)
    pooled = simulate_many("fd:10", BoundaryPDRBF(), plants, t_final=2.0, workers=2)
    for s, p, pl in zip(serial, pooled, (fm.PAPER.with_(EI=2.7), fm.PAPER.with_(m=0.18)), strict=True):
        r = fm.simulate(fm.fd_model(pl, 10), BoundaryPDRBF(), 2.0, dt=2e-3, disturbance="constant")
        m = r.metrics()
        assert s["method"] == "etdrk4" and s["params"] == pl.to_dict()
        for k in ("response_time", "peak_tip_deflection", "final_error", "mean_tau"):
            assert s[k] == m[k] == p[k]
    assert serial[0]["peak_tip_deflection"] != serial[1]["peak_tip_deflection"]


def test_gains_list_replaces_controller_fields():
    out = simulate_many("galerkin:4", BoundaryPD(), gains_list=[{"kp": 30.0}, {"kp": 90.0}], t_final=4.0)
    assert [o["gains"] for o in out] == [{"kp": 30.0}, {"kp": 90.0}]
    r = fm.simulate(fm.galerkin(fm.PAPER, 4), BoundaryPD(kp=90.0), 4.0, dt=2e-3, disturbance="constant")
    assert out[1]["final_error"] == r.metrics()["final_error"]
    assert out[0]["final_error"] != out[1]["final_error"]


def test_failures_are_reported_per_run():
    # the element shear with the tip-rate term diverges (docs/spillover.md §4); without it the
    # instability is mild (+0.87 1/s on 4 elements) and a 1 s run ends
    out = simulate_many("fem:4/element", BoundaryPD(), gains_list=[{}, {"tip_rate_term": False}], t_final=1.0)
    assert "SimulationDiverged" in out[0]["error"]
    assert "error" not in out[1] and out[1]["gains"] == {"tip_rate_term": False}


def test_a_sweep_in_which_every_run_failed_raises_and_says_why():
    match = r"every run of simulate_many failed: SimulationDiverged: .* \(1 of 2\); SimulationDiverged: .* \(1 of 2\)"
    with pytest.raises(SweepFailed, match=match) as info:
        simulate_many("fem:4/element", BoundaryPD(), gains_list=[{}, {"kp": 90.0}], t_final=1.0)
    assert len(info.value.results) == 2 and all("error" in r for r in info.value.results)


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(), "params_list"),
        (dict(params_list=[{}], gains_list=[{}, {}]), "same length"),
        (dict(params_list=[3.0]), r"params_list\[0\] must be a Manipulator or a dict"),
        (dict(params_list=[]), "params_list is empty"),
        (dict(gains_list=[]), "gains_list is empty"),
        (dict(params_list=[{"mass": 1.0}]), r"params_list\[0\] has unknown parameter\(s\) \['mass'\]"),
        (dict(gains_list=[{"gain": 1.0}]), r"gains_list\[0\] has unknown field\(s\) \['gain'\]"),
        (dict(gains_list=[{"kp": -1.0}]), "kp must be > 0"),
        (dict(gains_list=[3.0]), r"gains_list\[0\] must be a dict"),
        (dict(gains_list=[{}], t_final=0.0), "t_final must be > 0"),
        (dict(gains_list=[{}], method="rk4"), "method must be one of"),
        (dict(gains_list=[{}], theta_d=float("nan")), "theta_d must be finite"),
        (dict(gains_list=[{}], disturbance="windy"), "unknown disturbance preset"),
        (dict(gains_list=[{}], workers=2, scheduler="tcp://localhost:1"), "not both"),
    ],
)
def test_bad_arguments(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        simulate_many("fd:10", BoundaryPD(), **kw)
