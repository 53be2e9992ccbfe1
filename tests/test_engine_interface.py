"""One integrator interface, explicit roles (docs/architecture.md, docs/simulation.md §3)."""

from dataclasses import dataclass, field

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF, Controller
from flexmodal.disturbances import as_disturbance
from flexmodal.engine import adaptive, etdrk4, trbdf2a
from flexmodal.engine.adaptive import RTOL_RANGE, AdaptiveIntegrator, StepSizeController
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.etdrk4 import AdaptiveETD
from flexmodal.engine.run import ADAPTIVE, modal_split, trbdf2a_split
from flexmodal.engine.trbdf2a import AdaptiveTRBDF2
from flexmodal.system import Model

P = fm.PAPER


def _etd(rtol=1e-6):
    cl = ClosedLoop(fm.fd_model(P, 6, tip_shear="node"), BoundaryPDRBF(), 0.5)
    split, mf = modal_split(cl)
    return cl, AdaptiveETD(split, as_disturbance("constant"), rtol=rtol, modal=mf)


def _trbdf2(rtol=1e-6):
    cl = ClosedLoop(fm.fd_model(P, 6, tip_shear="node"), fm.controllers.AdaptiveBoundary(), 0.5)
    split, mf = trbdf2a_split(cl)
    return cl, AdaptiveTRBDF2(split, as_disturbance("constant"), rtol=rtol, modal=mf)


def test_both_adaptive_methods_share_the_interface():
    assert set(ADAPTIVE) == {"etdrk4", "trbdf2a"}
    for make in (_etd, _trbdf2):
        cl, ig = make()
        assert isinstance(ig, AdaptiveIntegrator)
        t = np.linspace(0.0, 0.05, 11)
        assert ig.run(cl.initial_state(), t, progress=None) is ig
        y = ig.dense(ig.signal_rows, t)
        assert y.shape == (11, ig.signal_rows.shape[0]) and np.all(np.isfinite(y))
        assert ig.n_steps > 0 and ig.n_rejected >= 0


@pytest.mark.parametrize("make", [_etd, _trbdf2], ids=["etdrk4", "trbdf2a"])
@pytest.mark.parametrize("rtol", [RTOL_RANGE[0] / 10, RTOL_RANGE[1] * 2, float("nan")])
def test_one_rtol_range(make, rtol):
    with pytest.raises(ValueError, match=r"rtol must (lie in \[1e-12, 0.1\]|be finite)"):
        make(rtol)


@pytest.mark.parametrize("method", ["auto", "etdrk4", "trbdf2a"])
def test_simulate_checks_rtol_with_the_same_range(method):
    with pytest.raises(ValueError, match=r"rtol must (lie in \[1e-12, 0.1\]|be finite)"):
        fm.simulate(fm.fd_model(P, 6, tip_shear="node"), BoundaryPD(), 0.01, dt=1e-3, method=method, rtol=1e-13)


@pytest.mark.parametrize("module, make", [(etdrk4, _etd), (trbdf2a, _trbdf2)], ids=["etdrk4", "trbdf2a"])
def test_a_run_that_needs_too_many_steps_raises_simulation_diverged(module, make, monkeypatch):
    monkeypatch.setattr(module, "MAX_ATTEMPTS", 5)
    cl, ig = make(1e-9)
    with pytest.raises(fm.SimulationDiverged, match=r"more than 5 attempted steps by t = "):
        ig.run(cl.initial_state(), [0.0, 1.0])
    assert adaptive.MAX_ATTEMPTS == 400_000  # the module constant itself is untouched


def test_step_size_controller():
    etd, tr = StepSizeController(3), StepSizeController(2)
    assert etd.factor(0.0) == tr.factor(0.0) == 4.0
    assert etd.factor(1.0) == pytest.approx(0.9) and tr.factor(1.0) == pytest.approx(0.9)
    assert etd.factor(16.0) == pytest.approx(0.9 * 16**-0.25) and tr.factor(8.0) == pytest.approx(0.45)
    assert etd.factor(1e9) == 0.2 and etd.factor(1e-9) == 4.0


def test_t_out_must_span_a_run():
    cl, ig = _etd()
    for bad in ([0.0], [0.0, 0.0], [0.1, 0.0], [0.0, float("inf")]):
        with pytest.raises(ValueError, match="t_out must be at least two finite, increasing times"):
            ig.run(cl.initial_state(), bad)


def test_every_model_is_a_model_and_the_pde_is_refused():
    models = [
        fm.fd_model(P, 6),
        fm.fem_model(P, 3),
        fm.assumed_modes(P, 2),
        fm.galerkin(P, 2),
        fm.balanced(fm.fem_model(P, 6), 4),
    ]
    for m in models:
        assert isinstance(m, Model) and isinstance(m.first_order(), Model), m.name
    pde = fm.pde_model(P)
    assert not isinstance(pde, Model)
    with pytest.raises(TypeError, match=r"PDE|no finite state"):
        fm.simulate(pde, BoundaryPD(), 0.1)
    with pytest.raises(TypeError, match="model must be a flexmodal system"):
        fm.simulate(None, BoundaryPD(), 0.1)


def test_a_law_must_define_its_gains_and_its_state_equation():
    with pytest.raises(TypeError, match="abstract"):
        Controller()

    @dataclass(frozen=True)
    class NoEquation(BoundaryPD):
        def __post_init__(self):
            object.__setattr__(self, "state_names", ("w",))

    with pytest.raises(TypeError, match=r"has states .* but defines neither nl_state_derivative nor nl_all"):
        NoEquation()

    @dataclass(frozen=True)
    class WithEquation(NoEquation):
        extra: tuple = field(default=())

        def nl_state_derivative(self, xi, y, theta_d, p, xp=None):
            return xp.stack([-xi[0]])

    assert WithEquation().n_states == 1


def test_tiny_steps_are_refused_not_nan():
    m = fm.fd_model(P, 6, tip_shear="node")
    with pytest.raises(ValueError, match=r"dt = 1e-200 s is below 1e-12 s"):
        fm.simulate(m, BoundaryPD(), 1e-200, dt=1e-200)
    r = fm.simulate(m, BoundaryPD(), 1e-12, dt=1e-12)  # the smallest step gives numbers
    # theta(t) = tau0 t^2 / (2 J) from rest, J the hub inertia seen by the first instant
    assert np.all(np.isfinite(r["theta"])) and 0 < r["theta"][-1] < 1e-20


def test_a_fixed_step_too_coarse_for_the_reference_warns():
    m = fm.fd_model(P, 6, tip_shear="node")
    q = fm.reference.quintic(0.5, 1e-3)
    with pytest.warns(RuntimeWarning, match=r"moves on a time scale of 0.001 s, under 4 steps dt = 0.001 s"):
        fm.simulate(m, BoundaryPD(), 0.01, dt=1e-3, theta_d=q, method="etd2")


def test_the_adaptive_methods_resolve_a_reference_faster_than_the_output_grid():
    """A quintic over 20 us carries the D-term's kick kd * 0.5 rad; the adaptive run starts below
    its time scale and agrees with the exact fixed-step solution on a 0.2 us grid.
    """
    m = fm.fd_model(P, 6, tip_shear="node")
    q = fm.reference.quintic(0.5, 2e-5)
    law = BoundaryPD()
    fine = fm.simulate(m, law, 2e-3, dt=2e-7, theta_d=q, method="exact")
    ad = fm.simulate(m, law, 2e-3, dt=1e-4, theta_d=q)
    assert ad.meta["method"] == "etdrk4"
    step = fm.simulate(m, law, 2e-3, dt=1e-4, theta_d=0.5)  # no kick: what a missed reference gives
    ref = fine["theta_t"][::500]
    assert np.max(np.abs(ad["theta_t"] - ref)) < 1e-3 * np.max(np.abs(ref))
    assert np.max(np.abs(step["theta_t"] - ref)) > 0.3 * np.max(np.abs(ref))
