"""The compiled TR-BDF2 step (flexmodal.engine.trbdf2a_kernel, docs/simulation.md §3.2): the same
steps as the numpy step, signals equal to rounding, on models, references and disturbances of
each kind; an attempt whose Newton iterations do not reach the tolerance is repeated by the
numpy step; the numpy step runs where there is no symbolic form or no modal form.
"""

import numpy as np
import pytest

import flexmodal as fm
import flexmodal.engine.run as engine_run
import flexmodal.engine.trbdf2a_kernel as tk
from flexmodal import ClosedLoop, simulate
from flexmodal.controllers import AdaptiveBoundary
from flexmodal.disturbances import FromCallable, as_disturbance
from flexmodal.engine.run import trbdf2a_split
from flexmodal.engine.trbdf2a import AdaptiveTRBDF2
from flexmodal.engine.trbdf2a_kernel import trbdf2a_kernel

P = fm.PAPER
CASES = [
    ("fd:10/node", 0.5, "constant"),
    ("galerkin:4", fm.reference.quintic(0.5, 0.5), "sinusoidal"),
    ("amm:3", fm.reference.filtered(0.5, 0.2, 3), "constant"),
]


def _runs(spec, ref, dist, t_final=0.6, kernel_iterations=None, monkeypatch=None):
    cl = ClosedLoop(fm.build_model(spec, P), AdaptiveBoundary(), ref)
    split, mf = trbdf2a_split(cl)
    d = as_disturbance(dist)
    if kernel_iterations is not None:
        monkeypatch.setattr(tk, "NEWTON_ITERATIONS", kernel_iterations)
    kern = trbdf2a_kernel(split, d)
    assert kern is not None
    t = np.linspace(0.0, t_final, round(t_final / 1e-3) + 1)
    out = []
    for k in (kern, None):
        ig = AdaptiveTRBDF2(split, cl.shifted(d), modal=mf, kernel=k).run(cl.initial_state(), t)
        out.append((ig, ig.dense(ig.signal_rows, t)))
    return out


@pytest.mark.parametrize("spec, ref, dist", CASES)
def test_compiled_step_takes_the_numpy_steps(spec, ref, dist):
    (a, Ya), (b, Yb) = _runs(spec, ref, dist)
    assert (a.n_steps, a.n_rejected) == (b.n_steps, b.n_rejected) and a.n_steps > 50
    assert a.n_repeated == 0
    np.testing.assert_allclose(a.t_steps, b.t_steps, rtol=0, atol=1e-15)
    peak = np.abs(Yb).max(axis=0) + 1e-300
    assert np.max(np.abs(Ya - Yb) / peak) < 1e-7


def test_unconverged_compiled_attempts_are_repeated_by_the_numpy_step(monkeypatch):
    """One Newton iteration a stage rarely reaches the tolerance: nearly every attempt is
    repeated, and the run is the numpy one.
    """
    (a, Ya), (b, Yb) = _runs("fd:10/node", 0.5, "constant", 0.2, kernel_iterations=1, monkeypatch=monkeypatch)
    assert a.n_repeated >= 0.9 * (a.n_steps + a.n_rejected)
    assert a.n_steps == b.n_steps
    assert np.max(np.abs(Ya - Yb)) <= 1e-12 * np.abs(Yb).max()


def test_simulate_records_the_kernel_and_falls_back_without_a_symbolic_form(monkeypatch):
    model = fm.fd_model(P, 10, tip_shear="node")
    a = simulate(model, AdaptiveBoundary(), 0.3, dt=1e-3, disturbance="constant")
    b = simulate(model, AdaptiveBoundary(), 0.3, dt=1e-3, disturbance=FromCallable(lambda t: (0.5, -0.5)))
    assert (a.meta["step_kernel"], b.meta["step_kernel"]) == ("casadi", "numpy")
    assert a.meta["coordinates"] == b.meta["coordinates"] == "modal"
    assert 0 <= a.meta["repeated"] <= 0.01 * (a.meta["steps"] + a.meta["rejected"]) and b.meta["repeated"] == 0
    assert np.abs(a["theta"] - b["theta"]).max() < 1e-10
    monkeypatch.setattr(engine_run, "ModalForm", lambda split: (_ for _ in ()).throw(ValueError("defective")))
    c = simulate(model, AdaptiveBoundary(), 0.3, dt=1e-3, disturbance="constant")
    assert (c.meta["step_kernel"], c.meta["coordinates"]) == ("numpy", "state")


def test_the_kernel_needs_modal_coordinates():
    cl = ClosedLoop(fm.fd_model(P, 6, tip_shear="node"), AdaptiveBoundary(), 0.5)
    split, _ = trbdf2a_split(cl)
    d = as_disturbance("constant")
    with pytest.raises(ValueError, match="modal"):
        AdaptiveTRBDF2(split, cl.shifted(d), kernel=trbdf2a_kernel(split, d))
