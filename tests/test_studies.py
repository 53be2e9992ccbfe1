"""Every study in studies/ runs in its quick mode and gives its key numbers (scikit-fem habit: an
example no test runs is an example that rots).
"""

import json
import math
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"
sys.path.insert(0, str(STUDIES))

import eigen_plots  # noqa: E402
import lyapunov_gains  # noqa: E402
import mode_convergence  # noqa: E402
import reproduce_paper  # noqa: E402
import robustness  # noqa: E402
import spillover as spillover_study  # noqa: E402  (studies/spillover.py, not flexmodal.spillover)


def test_every_study_is_tested():
    tested = {
        "eigen_plots",
        "implementation",
        "loop_figures",
        "lyapunov_gains",
        "mode_convergence",
        "reproduce_paper",
        "robustness",
        "spillover",
        "table2_audit",
    }
    assert {p.stem for p in STUDIES.glob("*.py")} == tested


def test_mode_convergence_orders(tmp_path):
    res = mode_convergence.main(quick=True, out=str(tmp_path))
    orders = res["observed_orders"]
    assert all(1.8 <= o <= 2.2 for o in orders["fd:{n}"]), orders["fd:{n}"]  # FD: dx^2
    assert all(3.5 <= o <= 4.3 for o in orders["fem:{n}"]), orders["fem:{n}"]  # Hermite cubics: h^4
    assert all(2.8 <= o <= 3.2 for o in orders["amm:{n}"]), orders["amm:{n}"]  # clamped-free: n^-3
    assert all(0.9 <= o <= 1.2 for o in orders["galerkin:{n}/pinned-free"])  # no hub moment: 1/n
    assert res["finest_max_rel_error"]["galerkin:{n}"] < 1e-12  # exact modes
    assert (tmp_path / "mode_convergence.png").stat().st_size > 10_000
    blob = json.loads((tmp_path / "mode_convergence.json").read_text())
    assert blob["observed_orders"]["fd:{n}"] == orders["fd:{n}"]


def test_spillover_quick_has_a_spillover_case(tmp_path):
    res = spillover_study.main(quick=True, out=str(tmp_path))
    assert res["spillover_cases"], "an observer-based design should be stable on its model, unstable on the truth"
    design, mr_design, mr_truth = res["spillover_cases"][0]
    assert mr_design < 0 < mr_truth
    rec = next(r for r in json.loads((tmp_path / "spillover.json").read_text()) if r["design"] == design)
    assert rec["stable_on_design"] and not rec["stable_on_truth"]
    # the element-derivative tip shear destabilizes every law that feeds it back; the flux shear does not
    unstable = {tuple(u) for u in res["unstable_laws"]}
    assert ("fem:8/element", "BoundaryPD") in unstable and ("fem:8/element", "BoundaryPDRBF") in unstable
    assert not any(m.startswith("fem:8") and not m.endswith("/element") for m, _ in unstable)
    assert 0.44 < res["certified_decay_rate"] < 0.46
    for name in ("decay_vs_grid.png", "spillover_margin.png", "eig_map_LQG.png", "boundary_laws.csv", "decay.csv"):
        assert (tmp_path / name).stat().st_size > 0


def test_reproduce_paper_short_run(tmp_path):
    # 1 s of simulated time, serial (spawning workers costs more than it saves on such short runs);
    # tests/test_reproduce.py runs the CLI's own quick mode
    res = reproduce_paper.main(quick=True, out=str(tmp_path), t_final=1.0, workers=1)
    rows = json.loads((tmp_path / "table2.json").read_text())["rows"]
    assert sorted({r["controller"] for r in rows}) == ["AdaptiveBoundary", "BoundaryPDRBF", "RBFNN"]
    assert res["full_model"] == "fd:20/node"
    assert sorted(res["metrics"]) == ["AdaptiveBoundary", "BoundaryPDRBF", "RBFNN"]
    for ctrl, m in res["metrics"].items():
        # the initial torque kp*theta_d = 30 N m gives tip deformation rates near 1 m/s (docs/reproduction.md)
        assert math.isfinite(m["max_deformation_rate"]) and abs(m["max_deformation_rate"]) > 0.2, ctrl
    assert (tmp_path / "report.md").stat().st_size > 0


def test_lyapunov_gains_quick(tmp_path):
    res = lyapunov_gains.main(quick=True, out=str(tmp_path), write_json=False)
    assert res["paper_binding"] == "eps1"
    assert res["best_corrected_alpha"][0] == pytest.approx(0.44977, abs=1e-4)
    assert res["paper_eps1_at_0.25"] == pytest.approx(-0.29167, abs=1e-4)
    assert (tmp_path / "lyapunov_region.png").stat().st_size > 10_000


def test_eigen_plots_quick(tmp_path):
    res = eigen_plots.main(quick=True, out=str(tmp_path))
    assert res["balanced"]["error"] <= res["balanced"]["bound"] * (1 + 1e-9)
    err = res["fem:10"]["rel_error"]
    assert max(abs(e) for e in err[:3]) < 1e-3
    assert all(Path(f).stat().st_size > 0 for f in res["files"])


def test_robustness_quick(tmp_path):
    res = robustness.main(quick=True, out=str(tmp_path), workers=1, laws=["BoundaryPDRBF", "RBFNN"])
    for name in ("BoundaryPDRBF", "RBFNN"):
        s = res["laws"][name]
        assert s["runs"] == 6 and not s["failed"] and s["methods"] == ["etdrk4"]
        assert 0.0 < s["peak_tip_deflection"][0] <= s["peak_tip_deflection"][100] < 0.5
    assert (tmp_path / "robustness.png").stat().st_size > 10_000
    blob = json.loads((tmp_path / "robustness.json").read_text())
    assert len(blob["plants"]) == 6 and set(blob["plants"][0]) == {"EI", "rho", "Im", "m"}
