"""pyMOR bridge: model.to_pymor(), from_pymor and pymor_reduce (docs/reductions.md §8).

The references are pyMOR's own evaluations (its transfer function solves (s^2 M + s E + K) x = B
directly) and flexmodal's independent balanced truncation of the same elastic part."""

import warnings

import numpy as np
import pytest

pymor = pytest.importorskip("pymor")

import flexmodal as fm  # noqa: E402
from flexmodal.analysis import closed_loop_poles  # noqa: E402
from flexmodal.controllers import BoundaryPD  # noqa: E402
from flexmodal.lti import frequency_response  # noqa: E402
from pymor.core.logger import set_log_levels  # noqa: E402
from pymor.models.iosys import LTIModel, SecondOrderModel  # noqa: E402

set_log_levels({"pymor": "WARN"})
S = np.array([0.7j, 11.0j, 150.0j, 0.3 + 40.0j])


def _tf_flexmodal(model, s):
    fo = model.first_order()
    return np.stack([fo.C @ np.linalg.solve(x * np.eye(fo.n_states) - fo.A, fo.B) + fo.D for x in s])


@pytest.mark.parametrize("spec", ["fem:8", "fd:10", "balanced:6"])
def test_to_pymor_has_the_same_transfer_function(spec):
    model = fm.build_model(spec, fm.PAPER)
    rom = model.to_pymor()
    kind = LTIModel if spec.startswith("balanced") else SecondOrderModel
    assert isinstance(rom, kind) and rom.dim_input == 4 and rom.dim_output == len(model.output_names)
    H_pymor = np.stack([rom.transfer_function.eval_tf(s) for s in S])
    H = _tf_flexmodal(model, S)
    np.testing.assert_allclose(H_pymor, H, rtol=1e-8, atol=1e-10 * np.abs(H).max())


@pytest.mark.parametrize("spec", ["fem:8", "fd:10", "balanced:6"])
def test_round_trip_keeps_signals_and_dynamics(spec):
    model = fm.build_model(spec, fm.PAPER)
    back = fm.from_pymor(model.to_pymor(), like=model)
    assert back.output_names == model.output_names and back.p == model.p
    assert type(back) is type(model)
    np.testing.assert_allclose(back.natural_frequencies(4), model.natural_frequencies(4), rtol=1e-10)
    np.testing.assert_allclose(closed_loop_poles(back, BoundaryPD()), closed_loop_poles(model, BoundaryPD()),
                               rtol=1e-7, atol=1e-9)


def test_pymor_bt_equals_flexmodal_balanced():
    fem = fm.fem_model(fm.PAPER, 12)
    ours, theirs = fm.balanced(fem, 8), fm.pymor_reduce(fem, 8, "bt")
    w = np.logspace(0, 4, 60)
    H1, H2 = frequency_response(ours, w), frequency_response(theirs, w)
    np.testing.assert_allclose(H2, H1, rtol=1e-6, atol=1e-9 * np.abs(H1).max())
    assert theirs.state_names[:2] == ("rigid", "rigid_t") and theirs.n_states == 10


@pytest.mark.parametrize("method", ["lqgbt", "sobt", "irka"])
def test_other_reductors_give_working_models(method):
    fem = fm.fem_model(fm.PAPER, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rom = fm.pymor_reduce(fem, 6, method, **({"conv_crit": "h2", "tol": 1e-6} if method == "irka" else {}))
    assert isinstance(rom, fm.FirstOrderSystem) and rom.n_states == 8
    np.testing.assert_allclose(rom.natural_frequencies(1), fem.natural_frequencies(1), rtol=5e-3)
    # every analysis runs on it: the boundary law is stable on the folded reduction
    lam = closed_loop_poles(rom, BoundaryPD())
    assert lam.real.max() < 0
    r = fm.simulate(rom, BoundaryPD(), 0.5, dt=1e-3)
    assert abs(r.signals["theta"][-1]) > 0.1


def test_sobt_second_order_rom_becomes_first_order():
    # SOBT projects with W != V: M_r is not symmetric, so from_pymor gives a FirstOrderSystem
    fem = fm.fem_model(fm.PAPER, 8)
    so = fem.to_pymor()
    assert isinstance(fm.from_pymor(so, like=fem), fm.SecondOrderSystem)
    rom = fm.pymor_reduce(fem, 4, "sobt")
    assert isinstance(rom, fm.FirstOrderSystem)
    with pytest.raises(ValueError, match="n_states must be even"):
        fm.pymor_reduce(fem, 5, "sobt")


def test_from_pymor_checks_its_input():
    fem = fm.fem_model(fm.PAPER, 6)
    fd = fm.fd_model(fm.PAPER, 10)
    with pytest.raises(ValueError, match="9 outputs"):
        fm.from_pymor(fem.to_pymor(), like=fd)  # fem has no lxxx_L_t: 8 outputs
    with pytest.raises(TypeError, match="LTIModel or SecondOrderModel"):
        fm.from_pymor(fem.statespace(), like=fem)
    with pytest.raises(ValueError, match="method must be one of"):
        fm.pymor_reduce(fem, 4, "pod")
