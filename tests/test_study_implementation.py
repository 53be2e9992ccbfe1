"""studies/implementation.py runs in its quick mode; its numbers agree with independent evaluations."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis import sampled_poles
from flexmodal.controllers import BoundaryPD

STUDIES = Path(__file__).resolve().parents[1] / "studies"
sys.path.insert(0, str(STUDIES))

import implementation  # noqa: E402


@pytest.mark.slow
def test_implementation_quick(tmp_path):
    res = implementation.main(quick=True, out=str(tmp_path), workers=2)
    for name in ("root_locus_delay.png", "margin_vs_kelvin_voigt.png", "margin_vs_model_size.png"):
        assert (tmp_path / name).stat().st_size > 10_000, name
    text = (tmp_path / "report.md").read_text()
    assert "{" not in text and "}" not in text  # no unformatted placeholder
    for name in ("root_locus_delay.png", "margin_vs_kelvin_voigt.png", "margin_vs_model_size.png"):
        assert f"]({name})" in text

    (row,) = res["table"]
    assert row["law"] == "BoundaryPD/no-m" and row["kelvin_voigt"] == 1e-3
    assert 0 < row["delay_margin"] < math.inf
    assert f"{1e3 * row['delay_margin']:.4g} ms" in text
    hm = res["locus_margin"]["delay"]
    assert f"{1e3 * hm:.4g} ms" in text

    # Kelvin-Voigt alone damps mode 1 by exactly c*omega_1/2 (omega_1 of the undamped beam, here
    # from the converged fem:40 frequencies, a different solver than the PDE's damped roots)
    w1 = fm.build_model("fem:40", fm.PAPER).natural_frequencies(2)
    w1 = float(np.min(w1[w1 > 1e-6]))
    assert row["zeta1"] == pytest.approx(1e-3 * w1 / 2, rel=1e-6)

    # the margin (a crossing scan of |mu(i w)| = 1) against the roots of the delayed loop (the
    # argument principle on a box): at h = margin a root sits on the imaginary axis at i*omega,
    # at half the margin every root is in Re s < 0, at 1.5 times some root is in Re s > 0
    wm = res["locus_margin"]["omega"]
    by_h = {round(r["h"] / hm, 9): np.array([complex(a, b) for a, b in r["roots"]]) for r in res["locus"]}
    at = by_h[1.0]
    k = np.argmax(at.real)
    assert abs(at[k].real) < 1e-6 * wm and abs(abs(at[k].imag) - wm) < 1e-6 * wm
    assert by_h[0.5].real.max() < -0.1 and by_h[1.5].real.max() > 0.1

    # the table's sample-time limit on the finest grid: stable just below, unstable just above
    T = row["sample_time"]
    m8 = fm.build_model("fem:8", fm.PAPER.with_(kelvin_voigt=1e-3))
    law = BoundaryPD(tip_rate_term=False)
    assert sampled_poles(m8, law, 0.999 * T).stable and not sampled_poles(m8, law, 1.001 * T).stable

    # the printed law (with m*l_xxxt) has margin 0 at every c of the run, the other two not
    kv = res["margin_vs_c"]
    assert all(kv["BoundaryPD"][c]["delay"] == 0.0 for c in res["kv_grid"])
    assert all(kv["BoundaryPD/no-m"][c]["delay"] > 0 for c in res["kv_grid"])

    # the finest FE model's margin is close to the PDE's; every quick model's margin was computed
    ode = {r["spec"]: r for r in res["ode"]}
    assert all(r["error"] is None for r in ode.values())
    assert abs(ode["fem:8"]["delay"] - hm) < 1e-2 * hm

    blob = json.loads((tmp_path / "implementation.json").read_text())
    assert blob["locus_margin"]["delay"] == hm
