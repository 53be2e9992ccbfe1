"""studies/loop_figures.py runs in its quick mode; its growth rates agree with the delayed roots and
its map with the exact ZOH lifting.
"""

import json
import math
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"
sys.path.insert(0, str(STUDIES))

import loop_figures  # noqa: E402

FIGURES = ("delay_runs.png", "loop_map.png")


@pytest.mark.slow
def test_loop_figures_quick(tmp_path):
    loop_figures.main(quick=True, out=str(tmp_path), workers=2)
    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 10_000, name
    text = (tmp_path / "report.md").read_text()
    assert "{" not in text and "}" not in text  # no unformatted placeholder
    for name in FIGURES:
        assert f"]({name})" in text
    blob = json.loads((tmp_path / "loop_figures.json").read_text())
    cfg = loop_figures._setup(True)

    # the delayed runs: every one ran; the growth rate measured from the simulated envelope against
    # the delayed roots (closed_loop_poles on the PDE, Newton on the model's own loop at h + dt/2)
    hm = blob["delay_margin"]["delay"]
    runs = blob["delay_runs"]
    assert {(r["spec"], r["factor"]) for r in runs} == {
        (s, f) for s, _ in cfg["delay_models"] for f in loop_figures.DELAY_FACTORS
    }
    for r in runs:
        assert r["status"] == "ran", r
        assert r["h"] == pytest.approx(r["factor"] * hm, rel=1e-12)
        # the root-counting verdict and the crossing-scan margin agree: above the margin the PDE grows
        assert (r["pde_rate"] > 0) == (r["factor"] > 1)
        assert (r["measured"] > 0) == (r["factor"] > 1)
        assert r["measured"] == pytest.approx(r["model_rate_dt"], rel=0.15), r["spec"]
        if r["spec"].startswith("fem:"):  # converged to the PDE's root; fd:40/node is not (see the report)
            assert r["measured"] == pytest.approx(r["pde_rate"], rel=0.15), r["spec"]
            assert r["model_rate"] == pytest.approx(r["pde_rate"], rel=0.01), r["spec"]
        assert f"{r['measured']:.4g}" in text and f"{r['pde_rate']:.4g}" in text

    # the map: every cell run and classified
    cells = blob["cells"]
    T_grid, h_grid = blob["T_grid"], blob["h_grid"]
    assert len(T_grid) == 3 and len(h_grid) == 3
    keys = {(c["c"], c["law"], c["T"], c["h"]) for c in cells}
    laws = loop_figures.laws()
    assert keys == {(c, lab, T, h) for c in blob["map_c"] for lab in laws for T in T_grid for h in h_grid}
    for c in cells:
        assert c["status"] in ("stable", "diverged", "growing"), c
        if c["status"] == "diverged":
            assert 0 < c["t_diverged"] <= c["t_final"] * (1 + 1e-9), c
        else:
            assert math.isfinite(c["peak_yL"]) and c["peak_yL"] > 0
    for f in blob["map_facts"]:
        assert f["n_unclassified"] == 0 and f["n_cells"] == 9
        assert f["n_stable"] + f["n_diverged"] + f["n_growing"] == 9
        assert f"{f['n_stable']} of {f['n_cells']} cells stable" in text

    # BoundaryPD/no-m reads exact rates, so the run with rate_estimate="exact" and no encoder is the
    # lifting's loop: where the map's run and the lifting differ, that run agrees with the lifting
    nom = [c for c in cells if c["law"] == loop_figures.NO_M]
    for c in nom:
        verdict = c.get("check_status", c["status"]) == "stable"
        assert verdict == c["lifting_stable"], c
    # the smallest T, no delay: stable (the lifting's max |z| < 1) and below the PDE's delay margin
    first = next(c for c in nom if c["T"] == T_grid[0] and c["h"] == 0.0)
    assert first["status"] == "stable" and first["lifting_max_modulus"] < 1
    # a delay above the PDE margin plus the hold's T/2 is unstable at every T
    assert all(c["status"] != "stable" for c in nom if c["h"] > hm + c["T"])
