"""The PDE's sample-time limit over finite-element refinement (flexmodal.analysis.sampled_limit,
docs/spillover.md §10).
"""

from __future__ import annotations

import pytest

import flexmodal as fm
from flexmodal.analysis import converged_sample_time, max_sample_time
from flexmodal.controllers import BoundaryPD

NO_M = BoundaryPD(tip_rate_term=False)


def test_damped_limit_converges_and_is_the_finest_grids_value():
    p = fm.PAPER.with_(kelvin_voigt=1e-3)
    r = converged_sample_time(p, NO_M, sizes=(6, 8))
    assert r.specs == ("fem:6", "fem:8")
    assert r.values[-1] == max_sample_time(fm.build_model("fem:8", p), NO_M)
    assert r.converged and r.limit == r.values[-1]
    assert abs(r.values[1] - r.values[0]) <= 0.02 * r.values[1]
    assert "property of the beam" in r.note
    # the sampled limit is of the order of the continuous delay margin (ZOH ~ half a period of delay)
    m = fm.pde_model(p).delay_margin(NO_M).delay
    assert 0.5 * m < r.limit < 2.5 * m


def test_undamped_limit_falls_with_the_grid():
    r = converged_sample_time(fm.PAPER, NO_M, sizes=(6, 12))
    assert not r.converged
    assert r.values[1] < 0.5 * r.values[0]
    assert "property of the grid" in r.note


def test_differenced_force_balance_shear_is_unstable_on_every_grid():
    r = converged_sample_time(fm.PAPER.with_(kelvin_voigt=1e-3), BoundaryPD(), sizes=(4, 8), tip_rate="difference")
    assert r.values == (0.0, 0.0) and r.converged and "0 on every grid" in r.note


@pytest.mark.parametrize("sizes", [(10,), (20, 10), (1, 4), (10, 10)])
def test_bad_sizes_are_refused(sizes):
    with pytest.raises(ValueError, match="sizes"):
        converged_sample_time(fm.PAPER, NO_M, sizes=sizes)
