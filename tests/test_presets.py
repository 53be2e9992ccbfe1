"""flexmodal.presets: the Quanser Rotary Flexible Link (docs/presets.md)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import flexmodal as fm
from flexmodal import presets as ps
from flexmodal.controllers import build_controller

DOCS = Path(__file__).resolve().parents[1] / "docs" / "presets.md"


def test_the_strip_from_its_dimensions():
    b, h, E = 2.083e-2, 8.128e-4, 200e9  # the lab manual's strip
    I = b * h * h * h / 12.0
    assert I == pytest.approx(9.32e-13, rel=1e-3)
    p = ps.QUANSER_FLEXIBLE_LINK
    assert p.EI == pytest.approx(E * I, rel=1e-12) and p.EI == pytest.approx(0.186, rel=3e-3)
    assert p.rho == pytest.approx(0.065 / 0.419, rel=1e-12) and p.rho == pytest.approx(0.155, rel=2e-3)
    assert (p.L, p.Im, p.m, p.hub_damping) == (0.419, 0.00208, 0.0, 0.015)
    assert p.kelvin_voigt == 0.0 and p.viscous == 0.0
    assert p.J == pytest.approx(0.00208 + p.rho * 0.419**3 / 3, rel=1e-12)


def test_first_frequency_against_the_cantilever_and_the_manual():
    p = ps.QUANSER_FLEXIBLE_LINK
    w1 = fm.exact_frequencies(p.undamped(), 1, hub="clamped")[0]
    # no payload, hub clamped: the clamped-free Euler-Bernoulli beam, (beta1 L)^2 = 1.8751040687^2
    cantilever = 1.8751040687**2 * math.sqrt(p.EI / (p.rho * p.L**4))
    assert w1 == pytest.approx(cantilever, rel=1e-8)
    assert w1 / (2 * math.pi) == pytest.approx(3.494, abs=1e-3)
    ratio = w1 / (2 * math.pi * ps.QUANSER_MEASURED_F1)  # the manual measures about 3 Hz
    assert ratio == pytest.approx(1.165, abs=1e-3)
    # docs/presets.md §1: a 5.7 g tip mass brings it to 3.0 Hz
    loaded = fm.exact_frequencies(p.undamped().with_(m=0.0057), 1, hub="clamped")[0]
    assert loaded / (2 * math.pi) == pytest.approx(3.0, abs=0.01)


def test_the_loop():
    lp = ps.QUANSER_LOOP
    assert lp.sample_time == 2e-3 and 1 / lp.sample_time == pytest.approx(500.0)
    assert lp.delay == 0.0 and lp.limits["saturation"] == {"tau": 3.0}
    assert lp.limits["quantization"]["theta"] == pytest.approx(2 * math.pi / 4096, rel=1e-15)
    assert lp.limits["rate_estimate"] == ("difference", 2e-3)
    assert (ps.QUANSER_GEAR_RATIO, ps.QUANSER_MOTOR_EFFICIENCY, ps.QUANSER_GEAR_EFFICIENCY) == (70, 0.69, 0.90)


def test_gains_keep_the_rigid_poles_and_the_tip_below_EI():
    p, g = ps.QUANSER_FLEXIBLE_LINK, ps.quanser_gains()
    pd = g["BoundaryPD"]
    ours = np.sort(np.roots([p.J, pd["kd"], pd["kp"]]))
    table1 = np.sort(np.roots([fm.PAPER.J, 30.0, 60.0]))
    np.testing.assert_allclose(ours, table1, rtol=1e-12)
    assert pd["k"] < p.EI and g["RBFNN"]["k2"][1] < p.EI
    for name, kw in g.items():
        build_controller(name, **kw)  # every law takes its gains


@pytest.mark.parametrize("factor, diverges", [(0.9, False), (1.1, True)])
def test_a_sampled_tip_law_on_a_massless_tip_needs_k_below_EI(factor, diverges):
    p = ps.QUANSER_FLEXIBLE_LINK
    pd = ps.quanser_gains()["BoundaryPD"]
    law = build_controller("BoundaryPD", kp=pd["kp"], kd=pd["kd"], k=factor * p.EI, tip_rate_term=False)
    run = lambda: fm.simulate(fm.fem_model(p, 8), law, 1.5, dt=2e-3, theta_d=0.5, loop=ps.QUANSER_LOOP)
    if diverges:
        with pytest.raises(fm.SimulationDiverged):
            run()
    else:
        r = run()
        assert np.abs(r["tau"]).max() <= 3.0 and np.abs(r["F"]).max() < 0.1


@pytest.fixture(scope="module")
def table():
    return ps.quanser_table()


@pytest.mark.slow
def test_the_table_of_the_docs_is_a_run(table):
    text = DOCS.read_text()
    md = ps.quanser_markdown(table)
    assert md.split("\n\n")[0] in text  # the table itself, as pasted
    rows = {r["label"]: r for r in table}
    assert rows["BoundaryPD"]["verdict"] == "stable" and rows["RBFNN"]["verdict"] == "stable"
    assert rows["BoundaryPD"]["peak_tau"] == pytest.approx(0.5 * rows["BoundaryPD"]["gains"]["kp"], rel=1e-9)
    assert rows["BoundaryPDRBF"]["verdict"] == "refused" and rows["AdaptiveBoundary"]["verdict"] == "diverged"
    for r in table:
        if "peak_tau" in r:
            assert r["peak_tau"] <= ps.QUANSER_TORQUE_LIMIT
    assert not re.search(r"[{}]", md)
