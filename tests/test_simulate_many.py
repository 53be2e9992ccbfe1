"""flexmodal.sweep.simulate_many: one law on many plants or gain sets, per-run metrics, through the
one pool (serial and processes give the same numbers), errors reported per run."""

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF
from flexmodal.sweep import simulate_many


def test_metrics_match_single_runs_and_the_pool():
    plants = [{"EI": 2.7}, fm.PAPER.with_(m=0.18)]
    serial = simulate_many("fd:10", BoundaryPDRBF(), plants, t_final=2.0)
    pooled = simulate_many("fd:10", BoundaryPDRBF(), plants, t_final=2.0, workers=2)
    for s, p, pl in zip(serial, pooled, (fm.PAPER.with_(EI=2.7), fm.PAPER.with_(m=0.18))):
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
    out = simulate_many("fem:8/element", BoundaryPD(), gains_list=[{}], t_final=1.0)
    assert "SimulationDiverged" in out[0]["error"]


@pytest.mark.parametrize("kw,match", [(dict(), "params_list"), (dict(params_list=[{}], gains_list=[{}, {}]), "same length"),
                                      (dict(params_list=[3.0]), "Manipulator or dict")])
def test_bad_arguments(kw, match):
    with pytest.raises((ValueError, TypeError), match=match):
        simulate_many("fd:10", BoundaryPD(), **kw)
