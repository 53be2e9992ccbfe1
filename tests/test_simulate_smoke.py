"""Smoke test of the simulation engine (the full suite is tests/test_simulate.py)."""

import numpy as np

import flexmodal as fm
from flexmodal.controllers import BoundaryPD
from flexmodal.engine.run import simulate


def test_boundary_pd_reaches_set_point_on_fd_and_fem():
    for model in (fm.fd_model(fm.PAPER, 20), fm.fem_model(fm.PAPER, 6)):
        r = simulate(model, BoundaryPD(60, 30, 20), 4.0, dt=1e-3)
        assert abs(r["theta"][-1] - 0.5) < 1e-2
        assert np.all(np.isfinite(r["F"]))
