"""Loop delay on the PDE (flexmodal.pde.delayed; docs/spillover.md §10): the box of roots, the delay
margin against direct root tracking, the mechanisms of a zero margin, and the argument checks.

The independent (mpmath) check of the delayed roots is in tests/test_pde_damped.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis import delay_margin
from flexmodal.controllers import BoundaryPD, JointPD
from flexmodal.controllers.linear import linearize
from flexmodal.pde.delayed import loop_gain
from flexmodal.spillover.analysis import pde_spectrum

P = fm.PAPER
KV = P.with_(kelvin_voigt=1e-4)
NO_M = BoundaryPD(tip_rate_term=False)


def test_delay_zero_is_the_undelayed_result_bit_for_bit():
    pde = fm.pde_model(P)
    for law in (BoundaryPD(), NO_M, JointPD()):
        assert np.array_equal(pde.closed_loop_poles(law, 12), pde.closed_loop_poles(law, 12, delay=0.0))


def test_box_without_delay_is_the_counted_circle_filtered():
    pde = fm.pde_model(KV)
    r = pde.closed_loop_poles(NO_M, box=(-100.0, 500.0))
    lowest = pde.closed_loop_poles(NO_M, 20)
    ref = lowest[(lowest.real > -100.0) & (np.abs(lowest.imag) < 500.0)]
    assert r.size == ref.size > 6
    assert np.allclose(np.sort_complex(r), np.sort_complex(ref), rtol=0, atol=0)


def test_margin_against_root_tracking():
    """Stable just below the margin, a root in Re s > 0 just above it, at the crossing frequency;
    at the margin itself a root on the axis at i omega.
    """
    pde = fm.pde_model(KV)
    m = pde.delay_margin(NO_M)
    assert 1e-3 < m.delay < 1e-2 and 100.0 < m.omega < 3000.0
    box = (-300.0, 3000.0)
    below = pde.closed_loop_poles(NO_M, delay=0.97 * m.delay, box=box)
    above = pde.closed_loop_poles(NO_M, delay=1.03 * m.delay, box=box)
    assert below.real.max() < 0.0
    assert above.real.max() > 0.0
    z = above[np.argmax(above.real)]
    assert abs(abs(z.imag) - m.omega) < 0.02 * m.omega
    at = pde.closed_loop_poles(NO_M, delay=m.delay, box=box)
    z = at[np.argmin(np.abs(at - 1j * m.omega))]
    assert abs(z - 1j * m.omega) < 1e-7 * m.omega


def test_crossings_are_unit_modulus_eigenvalues_of_the_exact_loop():
    pde = fm.pde_model(KV)
    m = pde.delay_margin(NO_M)
    law = linearize(NO_M, KV, 0.5).minimal()[0]
    assert m.crossings
    for c in m.crossings:
        mu = np.linalg.eigvals(loop_gain(pde, law, np.array([1j * c.omega]))[0])
        assert np.min(np.abs(np.abs(mu) - 1.0)) < 1e-9
        assert c.delay == pytest.approx((np.angle(c.mu) % (2 * np.pi)) / c.omega, rel=1e-12)


@pytest.mark.parametrize("law", [BoundaryPD(), NO_M], ids=["m-term", "no m-term"])
def test_undamped_margin_is_zero_with_its_reason(law):
    m = fm.pde_model(P).delay_margin(law)
    assert m.delay == 0.0 and math.isinf(m.omega)
    assert "no material damping" in m.mechanism and "Datko" in m.mechanism
    # the mechanism is real: at h = 0.1 ms roots lie in Re s > 0
    r = fm.pde_model(P).closed_loop_poles(law, delay=1e-4, box=(-200.0, 4e4))
    assert r.real.max() > 1.0


@pytest.mark.parametrize("c", [1e-4, 1e-3])
def test_tip_rate_term_has_no_margin_at_any_kelvin_voigt(c):
    """With m l_xxxt(L) the loop gain grows like omega^(3/4) under Kelvin-Voigt damping (docs/spillover.md
    §10: |mu| ~ c^(1/4) (rho omega/EI)^(3/4) from the tip's impedance), so the chain is in Re s > 0.
    """
    m = fm.pde_model(P.with_(kelvin_voigt=c)).delay_margin(BoundaryPD())
    assert m.delay == 0.0 and "high-frequency chain" in m.mechanism
    slope = float(m.mechanism.split("omega^")[1].split(" ")[0])
    assert slope == pytest.approx(0.75, abs=0.01)
    # the chain is there: at h = 1 ms roots with Re s of order ln|mu|/h
    r = fm.pde_model(P.with_(kelvin_voigt=c)).closed_loop_poles(BoundaryPD(), delay=1e-3, box=(-0.5 / c, 2e4))
    assert r.real.max() > 500.0


def test_analysis_delay_margin_dispatches_to_the_pde():
    a = delay_margin(fm.pde_model(KV), NO_M)
    b = fm.pde_model(KV).delay_margin(NO_M)
    assert a == b


def test_bad_arguments_are_refused_before_any_work():
    pde = fm.pde_model(KV)
    with pytest.raises(ValueError, match="needs box"):
        pde.closed_loop_poles(NO_M, delay=1e-3)
    for bad in (-1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="delay"):
            pde.closed_loop_poles(NO_M, delay=bad, box=(-10.0, 100.0))
    for box in ((-10.0,), "ab", (-10.0, -5.0), (float("nan"), 10.0), (-10.0, float("inf"))):
        with pytest.raises(ValueError, match="box"):
            pde.closed_loop_poles(NO_M, delay=1e-3, box=box)
    with pytest.raises(ValueError, match="-1/c"):
        pde.closed_loop_poles(NO_M, delay=1e-3, box=(-2e4, 100.0))
    with pytest.raises(ValueError, match="omega_max"):
        pde.delay_margin(NO_M, omega_max=-1.0)
    with pytest.raises(TypeError, match="Controller"):
        pde.delay_margin("BoundaryPD")


def test_spillover_truth_takes_a_damped_pde():
    """The spillover studies judge on the damped PDE too: its lowest roots (as many as the circle around
    0 may hold, |s| < 1/(2c)) and no undamped branch limit.
    """
    poles, hf = pde_spectrum(fm.pde_model(P.with_(kelvin_voigt=1e-3)), BoundaryPD(), 40)
    assert hf is None and 4 <= poles.size < 40 and np.abs(poles).max() < 500.0
    poles0, hf0 = pde_spectrum(fm.pde_model(P), BoundaryPD(), 40)
    assert poles0.size == 40 and hf0 == pytest.approx(-28.5714, abs=1e-3)


def test_ode_margins_against_the_pde():
    """analysis.delay_margin on FEM and FD converges to the PDE's (FD at second order); Galerkin on the
    exact modes visibly does not (0.2-1.8 relative): the boundary law's shear is not in a few modes.
    """
    ref = fm.pde_model(KV).delay_margin(NO_M).delay

    def err(spec):
        return abs(delay_margin(fm.build_model(spec, KV), NO_M).delay - ref) / ref

    fem = [err(f"fem:{n}") for n in (4, 8, 16)]
    assert fem[0] > fem[1] > fem[2] and fem[2] < 1e-3
    fd = [err(f"fd:{n}") for n in (20, 40)]
    assert 3.0 < fd[0] / fd[1] < 5.0
    assert min(err(f"galerkin:{n}") for n in (2, 4, 8)) > 0.1
