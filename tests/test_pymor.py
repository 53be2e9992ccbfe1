"""pyMOR bridge: model.to_pymor(), from_pymor and pymor_reduce (docs/reductions.md §8).

The references are pyMOR's own evaluations (its transfer function solves (s^2 M + s E + K) x = B
directly) and flexmodal's independent balanced truncation of the same elastic part.
"""

import warnings

import numpy as np
import pytest

pymor = pytest.importorskip("pymor")

from pymor.core.logger import set_log_levels  # noqa: E402
from pymor.models.iosys import LTIModel, SecondOrderModel  # noqa: E402
from pymor.reductors.bt import LQGBTReductor  # noqa: E402

import flexmodal as fm  # noqa: E402
from flexmodal.analysis import closed_loop_poles  # noqa: E402
from flexmodal.controllers import BoundaryPD  # noqa: E402
from flexmodal.lti import frequency_response  # noqa: E402
from flexmodal.pymor_bridge import PYMOR_METHODS  # noqa: E402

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
    np.testing.assert_allclose(
        closed_loop_poles(back, BoundaryPD()), closed_loop_poles(model, BoundaryPD()), rtol=1e-7, atol=1e-9
    )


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
    fd_node = fm.build_model("fd:10/node", fm.PAPER)  # measures lxxx_L_t: 9 outputs
    with pytest.raises(ValueError, match="9 outputs"):
        fm.from_pymor(fem.to_pymor(), like=fd_node)  # fem has no lxxx_L_t: 8 outputs
    with pytest.raises(TypeError, match="LTIModel or SecondOrderModel"):
        fm.from_pymor(fem.statespace(), like=fem)
    with pytest.raises(TypeError, match="like must be a SecondOrderSystem or FirstOrderSystem"):
        fm.from_pymor(fem.to_pymor(), like=fem.to_pymor())
    with pytest.raises(ValueError, match="method must be one of"):
        fm.pymor_reduce(fem, 4, "pod")


# --- from_pymor refuses a like that rom was not made from -------------------------------------


@pytest.mark.parametrize(
    ("spec", "change", "what"),
    [
        ("fem:8", {"m": 0.3}, "mass matrix M"),
        ("fem:8", {"Im": 0.2}, "mass matrix M"),
        ("fem:8", {"EI": 6.0}, "stiffness matrix K"),
        ("fd:10", {"rho": 0.3}, "mass matrix M"),
        ("balanced:6", {"m": 0.3}, "state matrix A"),
    ],
)
def test_from_pymor_refuses_like_with_other_parameters(spec, change, what):
    model = fm.build_model(spec, fm.PAPER)
    other = fm.build_model(spec, fm.PAPER.with_(**change))
    with pytest.raises(ValueError, match=f"not its matrices: the {what}") as err:
        fm.from_pymor(model.to_pymor(), like=other)
    assert repr(other.p) in str(err.value)
    # the model it was made from is accepted, and reports the closed loop of rom's parameters
    back = fm.from_pymor(model.to_pymor(), like=model)
    np.testing.assert_allclose(
        closed_loop_poles(back, BoundaryPD()), closed_loop_poles(model, BoundaryPD()), rtol=1e-7, atol=1e-9
    )


def test_from_pymor_first_order_form_of_a_second_order_model():
    # to_lti(): E = diag(I, M), solved by LU instead of Cholesky; same model to rounding
    fem, other = fm.fem_model(fm.PAPER, 8), fm.fem_model(fm.PAPER.with_(m=0.3), 8)
    lti = fem.to_pymor().to_lti()
    assert lti.name == "fem:8_first_order"
    back = fm.from_pymor(lti, like=fem)
    assert isinstance(back, fm.FirstOrderSystem)
    np.testing.assert_allclose(back.natural_frequencies(3), fem.natural_frequencies(3), rtol=1e-10)
    with pytest.raises(ValueError, match="not its matrices: the state matrix A"):
        fm.from_pymor(lti, like=other)


def test_from_pymor_checks_the_name_and_the_number_of_states():
    fem, fd = fm.fem_model(fm.PAPER, 6), fm.fd_model(fm.PAPER, 20)  # 26 and 42 states, 8 outputs each
    with pytest.raises(ValueError, match="made from the model 'fem:6', not from like 'fd:20'"):
        fm.from_pymor(fem.to_pymor(), like=fd)
    with pytest.raises(ValueError, match="has 42 states, more than the 26 of like 'fem:6'"):
        fm.from_pymor(fd.to_pymor(), like=fem)
    # pyMOR's suffixes name the same model; its default names carry none
    rom = LQGBTReductor(fem.to_pymor().to_lti()).reduce(8)
    assert rom.name == "fem:6_first_order_reduced"
    assert fm.from_pymor(rom, like=fem).n_states == 8
    with pytest.raises(ValueError, match="made from the model 'fem:6', not from like 'fd:20'"):
        fm.from_pymor(rom, like=fd)
    fo = fem.first_order()
    anonymous = LTIModel.from_matrices(fo.A, fo.B, fo.C, fo.D)
    assert anonymous.name == "LTIModel"
    assert fm.from_pymor(anonymous, like=fem).n_states == 26
    with pytest.raises(ValueError, match="has 26 states, more than the 22 of like 'fd:10'"):
        fm.from_pymor(anonymous, like=fm.fd_model(fm.PAPER, 10))


# --- pymor_reduce: IRKA from the model's own poles, every reduction checked -----------------


def _irka(model, r, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warnings.simplefilter("error", RuntimeWarning)  # flexmodal's warning that IRKA did not converge
        return fm.pymor_reduce(model, r, "irka", **options)


def test_irka_does_not_depend_on_blas_threads():
    threadpoolctl = pytest.importorskip("threadpoolctl")  # a dependency of pyMOR
    fem = fm.fem_model(fm.PAPER, 8)
    opts = {"conv_crit": "h2", "tol": 1e-6}
    with threadpoolctl.threadpool_limits(limits=1):
        one = _irka(fem, 6, **opts)
        lam_one = closed_loop_poles(one, BoundaryPD())
    many = _irka(fem, 6, **opts)  # the default number of threads
    lam_many = closed_loop_poles(many, BoundaryPD())
    np.testing.assert_allclose(np.sort_complex(lam_many), np.sort_complex(lam_one), rtol=1e-8)
    np.testing.assert_allclose(frequency_response(many, S.imag), frequency_response(one, S.imag), rtol=1e-8)


@pytest.mark.parametrize("spec", ["fem:12", "fd:20"])
@pytest.mark.parametrize("r", [2, 4, 8, 12])
def test_irka_converges_to_a_stable_model_keeping_the_low_modes(spec, r):
    model = fm.build_model(spec, fm.PAPER)
    rom = _irka(model, r)
    assert np.linalg.eigvals(rom.A[2:, 2:]).real.max() < 0
    k = min(r // 2, 2)
    np.testing.assert_allclose(rom.natural_frequencies(k), model.natural_frequencies(k), rtol=5e-4)


def test_irka_refuses_an_order_that_splits_a_pole_pair():
    fem = fm.fem_model(fm.PAPER, 8)
    with pytest.raises(ValueError, match=r"splits the pair .*choose n_states = 4 or 6"):
        fm.pymor_reduce(fem, 5, "irka")
    with pytest.raises(ValueError, match="fewer than the 32 elastic states"):
        fm.pymor_reduce(fem, 32, "irka")


def test_irka_warns_when_it_stops_unconverged():
    fem = fm.fem_model(fm.PAPER, 8)
    with pytest.warns(RuntimeWarning, match="stopped after 1 iterations"):
        rom = fm.pymor_reduce(fem, 4, "irka", maxit=1, tol=1e-14)
    assert np.linalg.eigvals(rom.A[2:, 2:]).real.max() < 0


def test_unstable_reduction_is_refused():
    # LQG balancing keeps the LQG closed loop stable, not the open loop: at r = 2 its elastic
    # part of fem:8 has a pole pair in the right half-plane
    fem = fm.fem_model(fm.PAPER, 8)
    with pytest.raises(ValueError, match=r"lqgbt reduction of 'fem:8' to n_states = 2 is unstable: .*method='bt'"):
        fm.pymor_reduce(fem, 2, "lqgbt")
    assert np.linalg.eigvals(fm.pymor_reduce(fem, 2, "bt").A[2:, 2:]).real.max() < 0


def test_undamped_elastic_part_is_refused():
    fem = fm.fem_model(fm.PAPER, 8)
    for method in PYMOR_METHODS:
        with pytest.raises(ValueError, match=r"not asymptotically stable.*zeta > 0"):
            fm.pymor_reduce(fem, 4, method, zeta=0.0)


def test_reduce_options_are_checked_before_any_work():
    fem = fm.fem_model(fm.PAPER, 8)
    with pytest.raises(TypeError, match=r"'maxiter' is not an option of pyMOR's IRKAReductor\.reduce"):
        fm.pymor_reduce(fem, 4, "irka", maxiter=10)
    with pytest.raises(TypeError, match="'rom0_params' is set by pymor_reduce"):
        fm.pymor_reduce(fem, 4, "irka", rom0_params=4)
    with pytest.raises(TypeError, match="'r' is set by pymor_reduce"):
        fm.pymor_reduce(fem, 4, "bt", r=4)
    with pytest.raises(ValueError, match="tol must be > 0"):
        fm.pymor_reduce(fem, 4, "irka", tol=-1.0)
    with pytest.raises(ValueError, match="maxit must be an integer >= 1"):
        fm.pymor_reduce(fem, 4, "irka", maxit=0)
