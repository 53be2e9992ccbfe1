"""The Table 2 audit on a small search: distances from hand-made rows, claims, and the files."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from flexmodal.cli import main
from flexmodal.reference import Quintic
from flexmodal.reproduce import audit
from flexmodal.reproduce.audit import STEP_READING, Reading, claims, distance, response_times, search
from flexmodal.reproduce.audit_report import AuditFailed, run_audit
from flexmodal.reproduce.runs import CONTROLLERS, PAPER_TABLE2

STUDIES = Path(__file__).resolve().parents[1] / "studies"
sys.path.insert(0, str(STUDIES))
import table2_audit  # noqa: E402


def _paper_rows(scale=1.0):
    return {
        law: {
            "settle_2pct": PAPER_TABLE2[law]["response_time"] * scale,
            **{m: PAPER_TABLE2[law][m] * scale for m in ("max_deformation_rate", "mean_M", "mean_tau")},
        }
        for law in CONTROLLERS
    }


def test_distance_is_zero_on_the_paper_and_one_for_a_factor_e():
    assert distance(_paper_rows(), "settle_2pct") == pytest.approx(0.0, abs=1e-15)
    assert distance(_paper_rows(math.e), "settle_2pct") == pytest.approx(1.0, rel=1e-12)
    flipped = _paper_rows()
    flipped["RBFNN"]["mean_M"] *= -1  # one sign off: (ln 10)^2 / 12 more
    assert distance(flipped, "settle_2pct") == pytest.approx(math.log(10) ** 2 / 12, rel=1e-12)


def test_response_time_definitions():
    t = np.linspace(0, 10, 1001)
    theta = 0.5 * (1 - np.exp(-t))
    rt = response_times(t, theta, 0.5)
    assert rt["settle_2pct"] == pytest.approx(-math.log(0.02), abs=0.011)
    assert rt["settle_5pct"] == pytest.approx(-math.log(0.05), abs=0.011)
    assert rt["rise_90pct"] == pytest.approx(-math.log(0.1), abs=0.011)
    assert math.isinf(response_times(t, 0.3 + 0 * t, 0.5)["settle_2pct"])


def test_claims_on_the_paper_numbers_hold():
    c = claims(_paper_rows(), "settle_2pct")
    assert c["response_time_ranking"]["holds"]
    assert not c["at_least_30pct_faster"]["holds"]  # 6 s against 7 s is 14 % faster: the paper's own table
    assert not c["order_of_magnitude_smaller_deformation_rate"]["holds"]  # 0.0269 vs 0.1396: 5.2x
    assert all(all(v.values()) for v in c["means_within_20pct"].values())


def test_search_rejects_unknown_forms():
    with pytest.raises(ValueError, match="shape must be one of"):
        search("ramp", "constant")


def test_small_audit_writes_whole_files(tmp_path):
    settings = {
        "search_model": "amm:2",
        "confirm_model": "fd:10",
        "dt": 2e-2,
        "maxiter": 1,
        "popsize": 2,
        "shapes": ("quintic",),
        "disturbances": ("constant",),
        "t_final": 2.0,
    }
    s = table2_audit.main(str(tmp_path), workers=1, settings=settings)  # the study, on a small search
    d = json.loads((tmp_path / "audit.json").read_text())
    assert d["confirm_model"] == "fd:10" and len(d["searches"]) == 1
    assert d["searches"][0]["reading"]["shape"] == "quintic"
    assert d["best"]["distance"] == pytest.approx(s["best"]["distance"])
    # the best reading is re-run on the confirmation model: its distance is a real number, not the search's
    assert math.isfinite(d["best"]["distance"]) and math.isfinite(d["step"]["distance"])
    assert d["step"]["reading"] == STEP_READING.to_dict()
    assert set(d["best"]["claims"]) >= {"response_time_ranking", "at_least_30pct_faster"}
    assert (tmp_path / "audit.md").read_text().startswith("# Table 2 audit")
    for k in (3, 4, 5, 6, 7):
        assert (tmp_path / f"audit_fig{k}.png").stat().st_size > 10_000
    assert not list(tmp_path.glob(".flexmodal-*"))
    assert Reading(**d["best"]["reading"]).reference().final == 0.5


def _refuse(*args, **kwargs):
    raise ValueError("refused by the test")


def test_an_audit_whose_every_evaluation_fails_reports_no_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(audit, "simulate", _refuse)  # workers 1: the evaluations are in this process
    s = search("quintic", "constant", "amm:2", 2.0, 2e-2, maxiter=1, popsize=2)
    assert s["all_failed"] and s["failed"] == s["evaluations"] > 0 and "refused by the test" in s["first_error"]
    settings = {"search_model": "amm:2", "confirm_model": "fd:10", "shapes": ("step",), "t_final": 2.0}
    with pytest.raises(AuditFailed, match=r"every one of the \d+ evaluations on amm:2 failed.*refused by the test"):
        run_audit(str(tmp_path), quick=True, workers=1, settings=settings, progress=None)
    assert list(tmp_path.iterdir()) == []  # no audit.json, no "best reading"


def test_cli_audit_exits_non_zero_and_says_why(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(audit, "simulate", _refuse)
    out = tmp_path / "a"
    assert main(["reproduce", "--audit", "--quick", "--workers", "1", "--t-final", "2", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "flexmodal reproduce --audit: failed: every one of the" in err and "refused by the test" in err
    assert not (out / "audit.md").exists()


@pytest.mark.slow
def test_a_search_whose_evaluations_all_fail_is_left_out(tmp_path, monkeypatch):
    real = audit.simulate

    def no_quintic(model, law, t_final, theta_d=None, **kw):
        if isinstance(theta_d, Quintic):
            raise ValueError("no quintic today")
        return real(model, law, t_final, theta_d=theta_d, **kw)

    monkeypatch.setattr(audit, "simulate", no_quintic)
    settings = {"search_model": "amm:2", "confirm_model": "amm:2", "shapes": ("quintic", "step"), "t_final": 2.0}
    s = run_audit(str(tmp_path), quick=True, workers=1, settings=settings, progress=None)
    assert [x["all_failed"] for x in s["searches"]] == [True, False]
    assert s["best"]["reading"]["shape"] == "step" and math.isfinite(s["best"]["distance"])
    assert (
        "| quintic, constant | – | every evaluation failed: no quintic today |" in (tmp_path / "audit.md").read_text()
    )
