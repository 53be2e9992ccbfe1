"""The public record of a run in ``flexmodal.Result`` (flexmodal/engine/result.py; docs/simulation.md
§4): plant states at the frames, the field and its rate from the model's field map, the typed
controller record with the law's kind, and their round trip through ``save``/``load_result``
(files written before these existed still load).
"""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

import flexmodal
from flexmodal import PAPER, load_result, simulate
from flexmodal.controllers import (
    RBFNN,
    AdaptiveBoundary,
    BoundaryPD,
    BoundaryPDRBF,
    Controller,
    JointPD,
)
from flexmodal.engine.result import ControllerRecord
from flexmodal.io import atomic_write, write_npz
from flexmodal.lyapunov import energy_balance

DT = 1e-3


@pytest.fixture(scope="module")
def run():
    """FD-10, 0.2 s at dt = 1e-3: 201 samples, so every time step is a frame."""
    return simulate(flexmodal.fd_model(PAPER, 10), BoundaryPD(), 0.2, dt=DT)


def test_states_are_the_plant_state_at_the_frames(run):
    fo = flexmodal.fd_model(PAPER, 10).first_order()
    assert run.states.shape == (len(run.t_frames), fo.n_states)
    assert run.state_names == fo.state_names and run.model.name == "fd:10"
    idx = run.frame_indices
    np.testing.assert_array_equal(run.t[idx], run.t_frames)
    for nm in ("theta", "theta_t", "yL", "lL_t"):  # each signal is its measurement row applied to the state
        np.testing.assert_allclose(run.states @ fo.C[fo.index(nm)], run[nm][idx], rtol=1e-12, atol=1e-15)


def test_field_slope_against_a_finite_difference_in_x(run):
    x, h = np.linspace(0.025, 0.975, 12), 1e-6  # off the FD-10 nodes
    slope = run.field(x, derivative=1)
    fd = (run.field(x + h) - run.field(x - h)) / (2 * h)
    assert slope.shape == (len(run.t_frames), len(x))
    np.testing.assert_allclose(slope, fd, rtol=1e-6, atol=1e-7 * np.abs(slope).max())


def test_field_rate_against_a_finite_difference_in_t():
    dt = 1e-4  # fine enough for the fast FD-10 modes the step excites: 501 samples, all of them frames
    r = simulate(flexmodal.fd_model(PAPER, 10), BoundaryPD(), 0.05, dt=dt)
    x = np.linspace(0.1, PAPER.L, 10)
    rate, y = r.field_rate(x), r.field(x)
    assert np.allclose(np.diff(r.t_frames), dt)
    central = (y[2:] - y[:-2]) / (2 * dt)
    np.testing.assert_allclose(rate[1:-1], central, rtol=0, atol=5e-4 * np.abs(rate).max())  # measured 1.4e-4
    np.testing.assert_allclose(rate[:, -1], r["yL_t"][r.frame_indices], rtol=1e-10, atol=1e-14)


def test_controller_record_of_a_boundary_pd_run(run):
    rec = run.controller
    assert isinstance(rec, ControllerRecord)
    assert rec.law == BoundaryPD.law == "boundary-pd" and rec.name == "BoundaryPD" and rec.linear
    assert rec.parameters["kp"] == 60.0 and rec.parameters["k"] == 20.0 and rec.parameters["tip_rate_term"]
    assert rec.gain("tau", "theta") == -60.0 and rec.gain("tau", "theta_t") == -30.0
    assert rec.gain("F", "lL_t") == -20.0 and rec.gain("F", "lxxx_L") == 20.0
    assert rec.gain("F", "lxxx_L_t") == PAPER.m and rec.gain("F", "theta") == 0.0
    assert rec.state_names == () and run.controller_states.shape == (len(run.t), 0)


def test_controller_states_of_an_adaptive_law():
    law = BoundaryPDRBF()
    r = simulate(flexmodal.fd_model(PAPER, 8), law, 0.05, dt=DT, disturbance="constant")
    assert r.controller.law == "boundary-pd-rbf" and not r.controller.linear
    assert r.controller.state_names == law.state_names
    W = r.controller_states
    assert W.shape == (len(r.t), 10) and np.abs(W[-1]).max() > 0  # the weights moved
    np.testing.assert_array_equal(W[:, 7], r["W2_2"])


def test_every_law_names_its_own_kind():
    laws = [JointPD(), BoundaryPD(), BoundaryPDRBF(), AdaptiveBoundary(), RBFNN()]
    kinds = [law.law for law in laws]
    assert len(set(kinds)) == len(kinds) and "custom" not in kinds
    assert Controller.law == "custom"
    assert ControllerRecord.of(BoundaryPD(tip_rate_term=False), PAPER).gain("F", "lxxx_L_t") == 0.0


def test_save_load_round_trip_of_states_and_record(run, tmp_path):
    path = run.save(tmp_path / "run")
    back = load_result(path)
    np.testing.assert_array_equal(back.states, run.states)
    assert back.state_names == run.state_names
    assert back.controller == ControllerRecord.from_dict(run.controller.to_dict())
    assert back.controller.to_dict() == run.controller.to_dict() and back.controller.law == "boundary-pd"
    assert back.model is None
    np.testing.assert_allclose(back.field([0.0, 0.5, 1.0]), run.field([0.0, 0.5, 1.0]), atol=1e-15)  # grid nodes
    with pytest.raises(ValueError, match=r"load_result\(path, model=...\)"):
        back.field([0.5], derivative=1)
    with pytest.raises(ValueError, match="model"):
        back.field_rate([0.5])
    # with its model the loaded result has the field map back
    full = load_result(path, model=flexmodal.fd_model(PAPER, 10))
    x = np.linspace(0, PAPER.L, 9)
    np.testing.assert_array_equal(full.field(x, derivative=1), run.field(x, derivative=1))
    np.testing.assert_array_equal(full.field_rate(x), run.field_rate(x))


@pytest.mark.parametrize(
    "model, match",
    [
        (lambda: flexmodal.fd_model(PAPER, 12), "not the run's model"),
        (lambda: flexmodal.fd_model(PAPER.with_(m=0.2), 10), "other parameters"),
    ],
)
def test_load_result_rejects_another_model(run, tmp_path, model, match):
    path = run.save(tmp_path / "run")
    with pytest.raises(ValueError, match=match):
        load_result(path, model=model())


def _write_old_layout(r, path):
    """The npz layout written before results kept their states and controller record."""
    meta = dict(r.meta, theta_d=r.theta_d, signal_names=list(r.signals))
    arrays = {f"sig_{k}": np.asarray(v) for k, v in r.signals.items()}
    np.savez_compressed(
        path,
        t=r.t,
        t_frames=r.t_frames,
        field_x=r.field_x,
        field_y=r.field_y,
        meta=np.array(json.dumps(meta)),
        **arrays,
    )
    return path


def test_a_file_of_the_old_layout_still_loads(run, tmp_path):
    path = _write_old_layout(run, tmp_path / "old.npz")
    old = load_result(path)
    assert old.states is None and old.state_names == ()
    assert old.controller.name == "BoundaryPD" and old.controller.law is None  # kind not recorded then
    assert old.controller.parameters["kp"] == 60.0 and old.controller.gains == {}
    for nm in run.signals:
        np.testing.assert_array_equal(old[nm], run[nm])
    assert old.metrics() == run.metrics()
    np.testing.assert_allclose(old.field([0.5]), run.field([0.5]), atol=1e-15)  # 0.5 is a grid point
    with pytest.raises(ValueError, match="needs the plant states"):
        old.field([0.5], derivative=1)
    with pytest.raises(ValueError, match="no plant states"):
        load_result(path, model=flexmodal.fd_model(PAPER, 10))
    assert energy_balance(old).nonincreasing  # the energy identity needs only the signals


def test_states_must_match_the_frames():
    t = np.linspace(0, 1, 11)
    with pytest.raises(ValueError, match="states must have shape"):
        flexmodal.Result(t, {"theta": t}, 0.5, {}, t[::2], np.zeros(2), np.zeros((6, 2)), states=np.zeros((5, 3)))


def test_npz_writer_stores_signals_and_deflates_what_compresses(tmp_path):
    """flexmodal.io.write_npz: numpy reads it back bit for bit; a constant array and a time grid
    are deflated, a noisy signal is stored.
    """
    rng = np.random.default_rng(1)
    arrays = {
        "t": np.linspace(0, 20, 40001),
        "const": np.full(40001, 0.5),
        "noise": rng.normal(size=40001),
        "meta": np.array('{"a": 1}'),
        "empty": np.zeros(0),
        "matrix": rng.normal(size=(30, 7)),
    }
    path = atomic_write(tmp_path / "a.npz", lambda fh: write_npz(fh, arrays), binary=True)
    back = np.load(path)
    for k, v in arrays.items():
        assert back[k].dtype == v.dtype and np.array_equal(back[k], v)
    kinds = {i.filename: i.compress_type for i in zipfile.ZipFile(path).infolist()}
    assert kinds["t.npy"] == kinds["const.npy"] == zipfile.ZIP_DEFLATED
    assert kinds["noise.npy"] == zipfile.ZIP_STORED
