"""Bad and extreme inputs at every public entry point: each ends in a clear error (type and a
message fragment naming the argument or the limit) or in the right answer, before any work
starts (docs/architecture.md, "Validation and interruption rules").
"""

import ctypes
import glob
import math
import os
import time
import zipfile

import numpy as np
import pytest

import flexmodal.spillover as sp
import flexmodal.spillover.analysis as sp_analysis
import flexmodal.testing as fmt
from flexmodal import (
    PAPER,
    Manipulator,
    SimulationDiverged,
    assumed_modes,
    balanced,
    exact_frequencies,
    fd_model,
    fem_model,
    galerkin,
    load_result,
    pde_model,
    simulate,
    to_iosystem,
)
from flexmodal.analysis.modal import (
    bode_compare,
    convergence_study,
    exact_tip_zeros,
    frequency_table,
    poles_zeros,
)
from flexmodal.cli import main
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.provenance import blas_info
from flexmodal.io import check_out_dir, remove_temporaries, write_json
from flexmodal.params import (
    check_analysable,
    check_bool,
    check_callable,
    check_interval,
    check_names,
    check_range,
    check_size,
)
from flexmodal.pde.exact import exact_eigenvalues, exact_modes
from flexmodal.reference import quintic
from flexmodal.reproduce import run as reproduce_run
from flexmodal.reproduce.report import paper_findings, write_report
from flexmodal.specs import build_model
from flexmodal.spillover.report import run_study
from flexmodal.sweep import SweepFailed, run_sweep, simulate_many

FD10 = fd_model(PAPER, 10)
FEM4 = fem_model(PAPER, 4)


@pytest.fixture(scope="module")
def result():
    return simulate(FD10, BoundaryPD(), 0.01, dt=5e-4)


@pytest.fixture(scope="module")
def saved(result, tmp_path_factory):
    path = tmp_path_factory.mktemp("res") / "good.npz"
    result.save(path)
    return path


def raises(exc, match, func, *args, **kwargs):
    """Assert ``func`` raises ``exc`` with ``match`` in its message, within 5 s (no hang)."""
    t0 = time.perf_counter()
    with pytest.raises(exc, match=match):
        func(*args, **kwargs)
    assert time.perf_counter() - t0 < 5.0


# --- parameters ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw, exc, match",
    [
        (dict(EI=0.0), ValueError, "EI must be > 0"),
        (dict(rho=-1.0), ValueError, "rho must be > 0"),
        (dict(L=math.nan), ValueError, "L must be finite"),
        (dict(Im=-1e-9), ValueError, "Im must be >= 0"),
        (dict(m=math.inf), ValueError, "m must be finite"),
        (dict(EI="3"), ValueError, "EI must be a real number"),
        (dict(rho=True), ValueError, "rho must be a real number"),
        (dict(L=None), ValueError, "L must be a real number"),
        (dict(m=[0.1]), ValueError, "m must be a real number"),
    ],
)
def test_manipulator_fields(kw, exc, match):
    raises(exc, match, PAPER.with_, **kw)


@pytest.mark.parametrize(
    "func, args, exc, match",
    [
        (check_range, ("gain", 5.0, 0.0, 1.0), ValueError, r"gain must lie in \[0, 1\]"),
        (check_range, ("gain", 0.0, 0.0, None, True), ValueError, r"gain must lie in \(0, inf\)"),
        (check_range, ("gain", math.nan, 0.0, 1.0), ValueError, "gain must be finite"),
        (check_bool, ("flag", "False"), TypeError, "flag must be True or False"),
        (check_bool, ("flag", 0), TypeError, "flag must be True or False"),
        (check_names, ("inputs", [], ("tau", "F")), ValueError, "inputs is empty"),
        (check_names, ("inputs", ["tau", "tau"], ("tau", "F")), ValueError, "'tau' more than once"),
        (check_names, ("inputs", [1], ("tau", "F")), TypeError, "names"),
        (check_names, ("inputs", 3, ("tau", "F")), TypeError, "a signal name or a sequence"),
        (check_size, ("n", 10, 5), ValueError, "n = 10 exceeds the limit 5"),
        (check_size, ("n", 2.0, 5), ValueError, "n must be an integer"),
        (check_interval, ("span", (2.0, 1.0)), ValueError, r"span must be \(low, high\) with low < high"),
        (check_interval, ("span", (1.0, 2.0, 3.0)), ValueError, r"span must be a pair \(low, high\)"),
        (check_interval, ("span", "ab"), ValueError, "span must be a pair"),
        (check_interval, ("span", (math.nan, 1.0)), ValueError, r"span\[0\] must be finite"),
        (check_interval, ("span", (0.0, 1.0), 0.0, None, True), ValueError, r"span\[0\] must lie in \(0, inf\)"),
        (check_callable, ("func", None), TypeError, "func must be a function, got NoneType"),
        (check_analysable, (None,), TypeError, "model must be a flexmodal system"),
    ],
)
def test_validators(func, args, exc, match):
    raises(exc, match, func, *args)


def test_single_name_is_one_name():
    assert check_interval("span", [1, 2.5]) == (1.0, 2.5)
    assert check_analysable(pde_model(PAPER)).name == "pde" and check_analysable(FD10) is FD10
    assert check_names("inputs", "tau", ("tau", "F")) == ("tau",)
    assert check_bool("flag", np.bool_(True)) is True


# --- exact frequencies: extreme ratios end in the right answer or a ValueError ---------------
@pytest.mark.parametrize("func", [exact_frequencies, exact_eigenvalues, exact_modes])
@pytest.mark.parametrize(
    "args, exc, match",
    [
        ((PAPER, 0), ValueError, "n must be an integer >= 1"),
        ((PAPER, 2.0), ValueError, "n must be an integer >= 1"),
        ((PAPER, True), ValueError, "n must be an integer >= 1"),
        ((PAPER, 3, "Free"), ValueError, "hub must be 'free' or 'clamped'"),
        ((PAPER, 3, None), ValueError, "hub must be"),
        ((PAPER.to_dict(), 3), TypeError, "Manipulator"),
        ((PAPER.with_(L=1e-80), 3), ValueError, "outside double precision"),
        ((PAPER.with_(rho=1e-300, L=1e-80), 3), ValueError, "zero-frequency limit"),
        ((PAPER.with_(m=1e308, Im=1e308, rho=1e-300), 3), ValueError, "zero-frequency limit"),
    ],
)
def test_exact_bad(func, args, exc, match):
    if func is exact_eigenvalues and "outside double precision" in match:
        # eigenvalues are dimensionless: L = 1e-80 only makes mu, iota huge (heavy hub and payload)
        lam = func(*args)
        p = args[0]
        assert lam[0] ** 4 == pytest.approx(3 * (1 / p.mass_ratio + 1 / p.inertia_ratio), rel=1e-9)
        np.testing.assert_allclose(lam[1:], [3.926602312047919, 7.068582745628732], rtol=1e-12)
        return
    raises(exc, match, func, *args)


@pytest.mark.parametrize(
    "kw",
    [
        dict(rho=1e-300),
        dict(L=1e-30),
        dict(m=1e307),
        dict(Im=1e305),
        dict(Im=1e307),
        dict(m=0.0, Im=0.0),
        dict(EI=1e-300),
        dict(EI=1e300),
        dict(m=1e-300),
    ],
)
def test_exact_extreme_parameters_give_finite_increasing_frequencies(kw):
    t0 = time.perf_counter()
    w = exact_frequencies(PAPER.with_(**kw), 5)
    assert time.perf_counter() - t0 < 5.0
    assert np.all(np.isfinite(w)) and np.all(np.diff(w) > 0) and w[0] > 0


def test_exact_huge_hub_inertia_is_clamped():
    # the silently wrong [6.71, 62.47, 77.12] and [6.17, 6.65, 7.15] of the old root loop
    ref = exact_frequencies(PAPER, 3, "clamped")
    for Im in (1e305, 1e307):
        np.testing.assert_allclose(exact_frequencies(PAPER.with_(Im=Im), 3), ref, rtol=1e-13)
    assert ref[2] == pytest.approx(fem_model(PAPER, 40).natural_frequencies(3, hub="clamped")[2], rel=1e-5)


def test_exact_modes_bad_derivative():
    raises(ValueError, "derivative must be 0..4", exact_modes(PAPER, 2), 0.5, 5)


# --- models --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "func, args, kwargs, exc, match",
    [
        (fd_model, (PAPER.to_dict(), 10), {}, TypeError, "Manipulator"),
        (fd_model, ("PAPER", 10), {}, TypeError, "Manipulator"),
        (fd_model, (PAPER, 3), {}, ValueError, "n_segments must be an integer >= 4"),
        (fd_model, (PAPER, 10.0), {}, ValueError, "n_segments must be an integer"),
        (fd_model, (PAPER, 10**6), {}, ValueError, "n_segments = 1000000 exceeds the limit 100000"),
        (fd_model, (PAPER.with_(Im=0.0), 10), {}, ValueError, "fd_model needs Im > 0"),
        (fem_model, (PAPER.to_dict(), 4), {}, TypeError, "Manipulator"),
        (fem_model, (PAPER, 0), {}, ValueError, "n_elements must be an integer >= 1"),
        (fem_model, (PAPER, 10**4), {}, ValueError, "n_elements = 10000 exceeds the limit 4000"),
        (fem_model, (PAPER, 4), {"tip_shear": "Flux"}, ValueError, "tip_shear must be"),
        (assumed_modes, (PAPER, 1000), {}, ValueError, "n_modes = 1000 exceeds the limit 200"),
        (assumed_modes, (PAPER, 0), {}, ValueError, "n_modes must be an integer >= 1"),
        (assumed_modes, (PAPER, 3), {"basis": "clamped"}, ValueError, "basis"),
        (assumed_modes, ({"EI": 3}, 3), {}, TypeError, "Manipulator"),
        (galerkin, (PAPER, 1000), {}, ValueError, "n_modes = 1000 exceeds the limit 200"),
        (galerkin, (PAPER, 0), {}, ValueError, "n_modes must be an integer >= 1"),
        (galerkin, (PAPER, 3), {"basis": "pinned"}, ValueError, "unknown Galerkin basis"),
        (galerkin, (FEM4, 100), {}, ValueError, "exceeds the .* elastic modes"),
        (galerkin, ("fd:10", 2), {}, TypeError, "needs a Manipulator or a SecondOrderSystem"),
        (balanced, (FEM4, 0), {}, ValueError, "n_states"),
        (balanced, (FEM4, 2), {"zeta": 1.5}, ValueError, "zeta must be a damping ratio in"),
        (balanced, (FEM4, 2), {"method": "fast"}, ValueError, "unknown balancing method"),
        (build_model, ("fd:abc", PAPER), {}, ValueError, "is not an integer"),
        (build_model, ("xyz:3", PAPER), {}, ValueError, "unknown model kind"),
        (build_model, ("fd:10", PAPER.to_dict()), {}, TypeError, "Manipulator"),
        (FD10.natural_frequencies, (0,), {}, ValueError, "n must be an integer >= 1"),
        (FD10.natural_frequencies, (11,), {}, ValueError, "exceeds the 11 degrees of freedom"),
        (FD10.natural_frequencies, (2,), {"hub": "fixed"}, ValueError, "hub must be"),
    ],
)
def test_model_arguments(func, args, kwargs, exc, match):
    raises(exc, match, func, *args, **kwargs)


def test_heavy_payload_eigenproblem_fd_says_double_precision():
    # FD's mass matrix with m = 1e307 is not positive definite in floating point
    raises(ValueError, "not resolved in double precision", fd_model(PAPER.with_(m=1e307), 20).natural_frequencies, 3)


def test_slow_mode_is_not_taken_for_the_rigid_mode():
    # heavy payload and hub: the first elastic frequency is tiny; it used to be dropped as rigid
    p = Manipulator(EI=1.0, rho=1.0, L=1.0, Im=1e6, m=1e9)
    w_fem, w = fem_model(p, 20).natural_frequencies(2), exact_frequencies(p, 2)
    assert w[0] == pytest.approx(math.sqrt(3 * (1 / p.m + 1 / p.Im)), rel=1e-3)
    np.testing.assert_allclose(w_fem, w, rtol=1e-4)


# --- named signals -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(inputs=["tau", "tau"]), ValueError, "'tau' more than once"),
        (dict(inputs=[]), ValueError, "inputs is empty"),
        (dict(inputs=["torque"]), ValueError, "unknown input 'torque'"),
        (dict(inputs="t"), ValueError, "unknown input 't'"),
        (dict(inputs=[0]), TypeError, "input names"),
        (dict(outputs=["theta", "theta"]), ValueError, "'theta' more than once"),
        (dict(outputs=[]), ValueError, "outputs is empty"),
        (dict(outputs=["tip"]), KeyError, "no measurement 'tip'"),
    ],
)
def test_statespace_names(kwargs, exc, match):
    raises(exc, match, FD10.statespace, **kwargs)


def test_statespace_single_string_is_one_name():
    ss = FD10.statespace(inputs="tau", outputs="theta")
    assert ss.ninputs == 1 and ss.noutputs == 1
    assert ss.input_labels == ["tau"] and ss.output_labels == ["theta"]


# --- controllers --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "cls, kw, exc, match",
    [
        (BoundaryPD, dict(tip_rate_term="False"), TypeError, "tip_rate_term must be True or False"),
        (BoundaryPD, dict(tip_rate_term=0), TypeError, "tip_rate_term must be True or False"),
        (BoundaryPD, dict(kp=-1.0), ValueError, "kp must be > 0"),
        (BoundaryPD, dict(kp=1e300), ValueError, "kp = 1e\\+300 exceeds 1e\\+12"),
        (BoundaryPD, dict(kd=math.nan), ValueError, "kd must be finite"),
        (BoundaryPD, dict(k="20"), ValueError, "k must be a real number"),
        (JointPD, dict(kp=None), ValueError, "kp must be a real number"),
        (RBFNN, dict(width=0.0), ValueError, "width must be > 0"),
        (RBFNN, dict(width=-1.0), ValueError, "width must be > 0"),
        (RBFNN, dict(width=math.nan), ValueError, "width must be finite"),
        (RBFNN, dict(k1=(1.0,)), ValueError, "k1 must have two entries"),
        (RBFNN, dict(k1="ab"), ValueError, "k1 must be a pair"),
        (RBFNN, dict(k2=3.0), ValueError, "k2 must be a pair"),
        (RBFNN, dict(gamma=0.0), ValueError, "gamma must be > 0"),
        (RBFNN, dict(sigma=-0.1), ValueError, "sigma must be >= 0"),
        (BoundaryPDRBF, dict(paper_sign="True"), TypeError, "paper_sign must be True or False"),
        (BoundaryPDRBF, dict(width=0.0), ValueError, "width must be > 0"),
        (BoundaryPDRBF, dict(learning_rate=math.inf), ValueError, "learning_rate must be finite"),
        (BoundaryPDRBF, dict(tip_rate_term="no"), TypeError, "tip_rate_term"),
        (AdaptiveBoundary, dict(m_bounds=(1.0, 0.1)), ValueError, "m_min < m_max"),
        (AdaptiveBoundary, dict(m_hat0=5.0), ValueError, "must lie in m_bounds"),
        (AdaptiveBoundary, dict(m_hat0=math.nan), ValueError, "m_hat0 must be finite"),
        (AdaptiveBoundary, dict(gamma=-1.0), ValueError, "gamma must be > 0"),
    ],
)
def test_controller_arguments(cls, kw, exc, match):
    raises(exc, match, cls, **kw)


def test_closed_loop_arguments():
    raises(TypeError, "controller must be", ClosedLoop, FD10, "pd")
    raises(ValueError, "theta_d must be finite", ClosedLoop, FD10, BoundaryPD(), math.nan)


# --- simulate ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(t_final=0.0), ValueError, "t_final must be > 0"),
        (dict(t_final=math.nan), ValueError, "t_final must be finite"),
        (dict(t_final=-1.0), ValueError, "t_final must be > 0"),
        (dict(dt=0.0), ValueError, "dt must be > 0"),
        (dict(dt=0.1, t_final=0.01), ValueError, "must not exceed t_final"),
        (dict(t_final=0.01025), ValueError, "not a whole number of steps"),
        (dict(theta_d=1e13), ValueError, r"theta_d must lie in \[-1e\+06, 1e\+06\]"),
        (dict(theta_d=math.nan), ValueError, "theta_d must be finite"),
        (dict(theta_d="0.5"), ValueError, "theta_d must be a real number"),
        (dict(x0=np.full(22, np.nan)), ValueError, "x0 must be finite"),
        (dict(x0=np.zeros(5)), ValueError, r"x0 must have shape \(22,\)"),
        (dict(x0="rest"), ValueError, "x0 must be an array"),
        (dict(n_field=0), ValueError, "n_field must be an integer >= 2"),
        (dict(n_field=1), ValueError, "n_field must be an integer >= 2"),
        (dict(n_field=10**6), ValueError, "n_field = 1000000 exceeds the limit"),
        (dict(n_field=5.0), ValueError, "n_field must be an integer"),
        (dict(method="rk4"), ValueError, "method must be one of"),
        (dict(method=None), ValueError, "method must be one of"),
        (dict(progress="yes"), TypeError, "progress must be True or False"),
        (dict(disturbance="windy"), ValueError, "unknown disturbance preset"),
        (dict(disturbance=(1.0,)), ValueError, "disturbance must be None, a preset name"),
        (dict(disturbance=(math.nan, 0.0)), ValueError, "finite"),
        (dict(controller="pd"), TypeError, "controller must be"),
        (dict(model={"fd": 10}), TypeError, "model must be a flexmodal system"),
        (dict(t_final=1e5, dt=1e-5), ValueError, "GB, over the limit"),
        (dict(model=fd_model(PAPER, 100), method="explicit"), ValueError, "stab"),
    ],
)
def test_simulate_arguments(kwargs, exc, match):
    args = dict(model=FD10, controller=BoundaryPD(), t_final=0.01, dt=5e-4)
    args.update(kwargs)
    raises(exc, match, simulate, **args)


def test_divergence_from_a_callable_disturbance_is_named():
    raises(
        ValueError,
        "must return two finite numbers",
        simulate,
        FD10,
        BoundaryPD(),
        0.01,
        disturbance=lambda t: (math.nan, 0.0),
    )


def test_diverged_run_names_the_likely_cause():
    # the naive element tip shear with the tip-rate term is an unstable closed loop (docs/architecture.md):
    # the inputs are valid, so the advice must point at the step or the stability, not at the inputs
    with pytest.raises(
        SimulationDiverged,
        match=r"inputs passed validation .* likely cause is the step dt = 0.001 s or an unstable closed loop",
    ):
        simulate(fem_model(PAPER, 4, tip_shear="element"), BoundaryPD(), 1.0, dt=1e-3)


# --- results and files -------------------------------------------------------------------------
@pytest.mark.parametrize("x", [1.5, -0.1, math.nan, [0.0, 2.0]])
def test_field_outside_the_link(result, x):
    raises(ValueError, r"x must lie in \[0, L\]", result.field, x)


def test_field_at_the_tip_is_the_tip_deflection(result):
    np.testing.assert_allclose(
        result.field(PAPER.L)[:, 0], result["yL"][:: max(1, len(result.t) // 800)][: len(result.t_frames)], atol=1e-12
    )


def test_unknown_signal(result):
    raises(KeyError, "no signal 'tip'", result.__getitem__, "tip")


def _corrupt(good: bytes, kind: str) -> bytes:
    if kind == "empty":
        return b""
    if kind == "truncated":
        return good[: len(good) // 2]
    if kind == "tail-cut":
        return good[:-7]
    if kind == "random":
        return np.random.default_rng(0).bytes(4096)
    if kind == "flipped":
        b = bytearray(good)
        for i in range(200, 400):
            b[i] ^= 0xFF
        return bytes(b)
    if kind == "json":
        return b'{"t": [0, 1]}'
    raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind, match",
    [
        ("empty", "the file is empty"),
        ("truncated", "not an .npz archive"),
        ("tail-cut", "not an .npz archive"),
        ("random", "not an .npz archive"),
        ("flipped", "corrupt|unreadable"),
        ("json", "not an .npz archive"),
    ],
)
def test_load_result_malformed(saved, tmp_path, kind, match):
    bad = tmp_path / f"{kind}.npz"
    bad.write_bytes(_corrupt(saved.read_bytes(), kind))
    with pytest.raises(ValueError, match=match) as info:
        load_result(bad)
    assert str(bad) in str(info.value) and "allow_pickle" not in str(info.value)


def test_load_result_wrong_keys_pickles_and_lengths(saved, tmp_path):
    f = tmp_path / "keys.npz"
    np.savez(f, a=np.arange(3))
    raises(ValueError, "missing arrays", load_result, f)
    f = tmp_path / "pickle.npz"
    with np.load(saved) as z:
        arrays = {k: z[k] for k in z.files}
    np.savez(f, **dict(arrays, sig_theta=np.array([object()] * 3, dtype=object)))
    with pytest.raises(ValueError, match="pickled Python objects") as info:
        load_result(f)
    assert "allow_pickle" not in str(info.value)
    f = tmp_path / "short.npz"
    np.savez(f, **dict(arrays, sig_theta=np.zeros(3)))
    raises(ValueError, "do not match the", load_result, f)
    f = tmp_path / "meta.npz"
    np.savez(f, **dict(arrays, meta=np.array("not json")))
    raises(ValueError, "unreadable|corrupt", load_result, f)
    f = tmp_path / "zip.npz"
    with zipfile.ZipFile(f, "w") as z:
        z.writestr("hello.txt", "hi")
    raises(ValueError, "missing arrays", load_result, f)
    raises(FileNotFoundError, "no result file", load_result, tmp_path / "absent.npz")
    assert len(load_result(saved).t) == 21  # the good one still loads


def test_run_metadata_records_blas_threads(result):
    blas = result.meta["versions"]["blas"]
    assert blas["threads"] is None or blas["threads"] >= 1
    assert "environment" in blas and blas["name"]


def test_blas_threads_read_at_each_run():
    """The library facts are looked up once, the thread count on every call (it can change)."""
    setter = None
    for lib in glob.glob(os.path.join(os.path.dirname(np.__file__), os.pardir, "numpy.libs", "*openblas*")):
        for sym in ("scipy_openblas_set_num_threads64_", "openblas_set_num_threads64_", "openblas_set_num_threads"):
            setter = setter or getattr(ctypes.CDLL(lib), sym, None)
    before = blas_info()["threads"]
    if setter is None or before is None:
        pytest.skip("numpy's BLAS is not an OpenBLAS with a thread-count setter")
    try:
        for n in (1, 2):
            setter(n)
            assert blas_info()["threads"] == n
    finally:
        setter(before)


def test_out_dir_checks(tmp_path):
    f = tmp_path / "file.txt"
    f.write_text("x")
    raises(ValueError, "is a file", check_out_dir, f)
    raises(ValueError, "lies under the file", check_out_dir, f / "sub")
    assert check_out_dir(tmp_path / "new" / "sub") == str(tmp_path / "new" / "sub")


def test_atomic_temporaries_are_removed(tmp_path):
    def boom(fh):
        fh.write("partial")
        raise KeyboardInterrupt

    from flexmodal.io import atomic_write

    with pytest.raises(KeyboardInterrupt):
        atomic_write(tmp_path / "a.txt", boom)
    assert os.listdir(tmp_path) == []
    (tmp_path / ".flexmodal-left.npz.tmp").write_bytes(b"x")
    assert len(remove_temporaries(tmp_path)) == 1 and os.listdir(tmp_path) == []
    write_json(tmp_path / "nan.json", {"x": math.nan, "y": math.inf})  # right answer: null and "inf"
    assert (tmp_path / "nan.json").read_text().split() == ["{", '"x":', "null,", '"y":', '"inf"', "}"]


def test_sweep_arguments():
    raises(ValueError, "workers must be an integer >= 1", run_sweep, abs, [1, 2], workers=0)
    raises(ValueError, "workers must be an integer >= 1", run_sweep, abs, [1, 2], workers=2.5)
    raises(ValueError, "order must be a permutation", run_sweep, abs, [1, 2], order=[0, 0])
    raises(ValueError, r"order\[0\] must be an integer", run_sweep, abs, [1, 2], order=[1.0, 0.0])
    raises(TypeError, "func must be a function of one point, got NoneType", run_sweep, None, [1, 2])
    raises(TypeError, "points must be a sequence of points, got NoneType", run_sweep, abs, None)
    raises(TypeError, "on_result must be a function", run_sweep, abs, [1], on_result="print")
    raises(ValueError, "not both", run_sweep, abs, [1, 2], workers=2, scheduler="tcp://127.0.0.1:1")
    raises(ValueError, "chunksize must be an integer >= 1", run_sweep, abs, [1, 2], chunksize=0)
    assert run_sweep(abs, [-1, -2]) == [1, 2]
    assert run_sweep(abs, []) == []  # an empty sweep is a sweep of nothing, not an error


# --- simulate_many: empty lists, wrong types, and a sweep in which every run failed ------------
@pytest.mark.parametrize(
    "args, kwargs, exc, match",
    [
        (("fd:10", BoundaryPD()), dict(params_list=[]), ValueError, "params_list is empty"),
        (("fd:10", BoundaryPD()), dict(gains_list=[]), ValueError, "gains_list is empty"),
        (("fd:10", BoundaryPD()), dict(params_list=[], gains_list=[]), ValueError, "params_list is empty"),
        (("fd:10", BoundaryPD()), dict(params_list={"EI": 3.0}), TypeError, "params_list must be a sequence"),
        ((None, BoundaryPD()), dict(gains_list=[{}]), TypeError, "model_spec must be a model spec string"),
        ((FD10, BoundaryPD()), dict(gains_list=[{}]), TypeError, "model_spec must be a model spec string"),
        (("fd:10", None), dict(gains_list=[{}]), TypeError, "controller must be a flexmodal Controller"),
        (("fd:10", BoundaryPD()), dict(gains_list=[{"kq": 1.0}]), ValueError, r"unknown field\(s\) \['kq'\]"),
        (("fd:10", BoundaryPD()), dict(gains_list=[{}], t_final=math.nan), ValueError, "t_final must be finite"),
        (("fd:10", BoundaryPD()), dict(gains_list=[{}], rtol=1.0), ValueError, "rtol must lie in"),
    ],
)
def test_simulate_many_arguments(args, kwargs, exc, match):
    raises(exc, match, simulate_many, *args, **kwargs)


def test_simulate_many_in_which_every_run_failed_says_why():
    # the naive element tip shear with the tip-rate term diverges on every gain set
    with pytest.raises(SweepFailed, match=r"every run of simulate_many failed: SimulationDiverged") as info:
        simulate_many("fem:4/element", BoundaryPD(), gains_list=[{}, {"kd": 20.0}], t_final=0.5)
    assert [("error" in r) for r in info.value.results] == [True, True]


# --- flexmodal.testing: a tolerance that cannot fail is refused ----------------------------------
def _fd(n):
    return fd_model(PAPER, n)


class _NaNModel:
    """A model whose frequencies are NaN: every comparison with them is false."""

    p = PAPER

    def natural_frequencies(self, n, hub="free"):
        return np.full(n, math.nan)


@pytest.mark.parametrize(
    "func, kwargs, exc, match",
    [
        (fmt.assert_mode_convergence, dict(order=math.nan), ValueError, "order must be finite"),
        (fmt.assert_mode_convergence, dict(order=0.0), ValueError, r"order must lie in \(0, inf\)"),
        (fmt.assert_mode_convergence, dict(order=-2.0), ValueError, r"order must lie in \(0, inf\)"),
        (fmt.assert_mode_convergence, dict(order=(2.2, 1.8)), ValueError, "order must be .* low < high"),
        (fmt.assert_mode_convergence, dict(order=(1.8, math.nan)), ValueError, r"order\[1\] must be finite"),
        (fmt.assert_mode_convergence, dict(order=(1.0, 2.0, 3.0)), ValueError, "order must be a pair"),
        (fmt.assert_mode_convergence, dict(order="2"), ValueError, "order must be a real number"),
        (fmt.assert_mode_convergence, dict(order=True), ValueError, "order must be a real number"),
        (fmt.assert_mode_convergence, dict(rtol=math.nan), ValueError, "rtol must be finite"),
        (fmt.assert_mode_convergence, dict(rtol=-1e-3), ValueError, r"rtol must lie in \(0, 1\)"),
        (fmt.assert_mode_convergence, dict(rtol=0.0), ValueError, r"rtol must lie in \(0, 1\)"),
        (fmt.assert_mode_convergence, dict(rtol=math.inf), ValueError, "rtol must be finite"),
        (fmt.assert_mode_convergence, dict(floor=math.nan), ValueError, "floor must be finite"),
        (fmt.assert_mode_convergence, dict(floor=-1.0), ValueError, r"floor must lie in \[0, 1\)"),
        (fmt.assert_mode_convergence, dict(floor=1.0), ValueError, r"floor must lie in \[0, 1\)"),
        (fmt.assert_mode_convergence, dict(modes=0), ValueError, "modes must be an integer >= 1"),
        (fmt.assert_mode_convergence, dict(hub="fixed"), ValueError, "hub must be"),
        (fmt.assert_mode_convergence, dict(sizes=[50, 25]), ValueError, "increasing"),
        (fmt.assert_mode_convergence, dict(reference=[11.8, math.nan]), ValueError, "reference must be finite"),
        (fmt.assert_mode_convergence, dict(reference="richardson"), ValueError, "reference must be 'exact'"),
        (fmt.assert_mode_convergence, dict(reference=None), ValueError, "reference must be 'exact'"),
        (fmt.assert_mode_convergence, dict(factory=None), TypeError, "factory must be a callable"),
        (fmt.assert_mode_convergence, dict(factory=lambda n: None), TypeError, r"factory\(25\) must return"),
        (fmt.assert_mode_convergence, dict(factory=lambda n: _NaNModel()), AssertionError, "mode 1 at n = 25 is nan"),
        (fmt.assert_ritz_bounds, dict(rtol=math.nan), ValueError, "rtol must be finite"),
        (fmt.assert_ritz_bounds, dict(rtol=-1e-9), ValueError, r"rtol must lie in \[0, 1\)"),
        (fmt.assert_ritz_bounds, dict(rtol=1.0), ValueError, r"rtol must lie in \[0, 1\)"),
        (fmt.assert_ritz_bounds, dict(factory=lambda n: _NaNModel()), AssertionError, "mode 1 at n = 25 is nan"),
    ],
)
def test_testing_helpers_refuse_tolerances_that_cannot_fail(func, kwargs, exc, match):
    built = []

    def factory(n):
        built.append(n)
        return _fd(n)

    args = dict(factory=factory, sizes=[25, 50], modes=2)
    args.update(kwargs)
    raises(exc, match, func, **args)
    if exc is not AssertionError:
        assert built == []  # refused before the first model is built


def test_testing_helpers_pass_and_fail_on_valid_tolerances():
    # the same claims with valid tolerances: a true one passes, a false one fails
    fmt.assert_mode_convergence(_fd, [25, 50], modes=2, order=(1.8, 2.2), rtol=1e-2, floor=0.0)
    with pytest.raises(AssertionError, match="observed orders must be in"):
        fmt.assert_mode_convergence(_fd, [25, 50], modes=2, order=(3.0, 5.0))


# --- python-control export: a moving reference is carried, wrong types refused ------------------
@pytest.mark.parametrize(
    "args, kwargs, exc, match",
    [
        ((None,), {}, TypeError, "model must be a flexmodal system"),
        (("fd:10",), {}, TypeError, "model must be a flexmodal system"),
        ((FD10, "pd"), {}, TypeError, "controller must be a flexmodal Controller"),
        ((FD10,), dict(theta_d=0.5), ValueError, "theta_d is the closed loop's reference"),
        ((FD10, BoundaryPD()), dict(theta_d=math.nan), ValueError, "theta_d must be finite"),
        ((FD10, BoundaryPD()), dict(theta_d=1e13), ValueError, r"theta_d must lie in \[-1e\+06, 1e\+06\]"),
        ((FD10, BoundaryPD()), dict(name=3), TypeError, "name must be a string"),
        ((pde_model(PAPER), BoundaryPD()), {}, TypeError, "the PDE itself"),
    ],
)
def test_to_iosystem_arguments(args, kwargs, exc, match):
    raises(exc, match, to_iosystem, *args, **kwargs)


@pytest.mark.parametrize("law", [BoundaryPD(), BoundaryPDRBF()], ids=["BoundaryPD", "BoundaryPDRBF"])
def test_to_iosystem_carries_a_moving_reference(law):
    # the export used to integrate a step to the final set-point (0.29 rad off simulate);
    # tests/test_iosys.py compares whole runs, this checks the right-hand side at one time
    model, ref, t = galerkin(PAPER, 3), quintic(0.5, 0.3), 0.1
    moving, step = to_iosystem(model, law, theta_d=ref), to_iosystem(model, law, theta_d=0.5)
    cl = ClosedLoop(model, law, ref)
    z = np.random.default_rng(1).standard_normal(cl.n_z) * 1e-3
    d = np.array([0.1, 0.05])
    du = cl.reference_shift(t)
    np.testing.assert_allclose(moving.updfcn(t, z, d, {}), cl.rhs(z, np.array([*(d + du), t])), rtol=1e-13)
    assert np.abs(moving.updfcn(t, z, d, {}) - step.updfcn(t, z, d, {})).max() > 1.0
    y = dict(zip(moving.output_labels, moving.outfcn(t, z, d, {}), strict=True))
    np.testing.assert_allclose([y["theta_d"], y["theta_d_t"], y["theta_d_tt"]], ref(t), rtol=1e-15)


# --- reproduction: validated before the first run ------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(p=PAPER.with_(Im=0.0)), ValueError, "fd_model needs Im > 0"),
        (dict(t_final=0.0501), ValueError, "whole number of steps"),
        (dict(t_final=-1.0), ValueError, "t_final must be a positive number"),
        (dict(grid="fine"), ValueError, "grid must be 'paper' or 'coarse'"),
        (dict(disturbance="gusty"), ValueError, "disturbance must be one of"),
        (dict(workers=0), ValueError, "workers must be an integer >= 1"),
        (dict(quick="yes"), TypeError, "quick must be True or False"),
        (dict(p=PAPER.to_dict()), TypeError, "Manipulator"),
    ],
)
def test_reproduce_validates_first(tmp_path, kwargs, exc, match):
    out = tmp_path / "rep"
    raises(exc, match, reproduce_run, str(out), **{"t_final": 0.05, "quick": True, "progress": False, **kwargs})
    assert not out.exists()  # nothing written, no run started


def test_reproduce_report_with_an_infeasible_corrected_set(tmp_path):
    # EI = 50: the corrected Lyapunov set certifies no decay rate (best_decay(...).decay_rate is None)
    p = PAPER.with_(EI=50.0)
    f = paper_findings(p)
    assert f["corrected_best_decay"] is None
    (tmp_path / "table2.md").write_text("| table |\n")
    write_report(str(tmp_path), [], [], [], [], grid="coarse", disturbance="constant", t_final=0.05, p=p)
    assert "certifies no decay rate" in (tmp_path / "report.md").read_text()


# --- command line ------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["eig", "--no-convergence"], ["spillover", "--quick"], ["reproduce", "--quick"]])
def test_cli_out_is_a_file(tmp_path, capsys, argv):
    f = tmp_path / "file"
    f.write_text("keep me")
    for out in (f, f / "sub"):
        assert main(argv + ["--out", str(out)]) == 2
        assert "must be a folder" in capsys.readouterr().err
    assert f.read_text() == "keep me"


@pytest.mark.parametrize(
    "argv, match",
    [
        (["modes", "--n", "0"], "n must be an integer >= 1"),
        (["modes", "--model", "fd:2"], "n_segments must be an integer >= 4"),
        (["modes", "--model", "fd:100", "--m", "1e307"], "not resolved in double precision"),
        (["modes", "--L", "1e-80"], "outside double precision"),
        (["modes", "--EI", "nan"], "EI must be finite"),
        (["modes", "--Im", "-1"], "Im must be >= 0"),
        (["eig", "--models", ","], "--models is empty"),
        (["eig", "--bode", "tau-theta"], "must look like"),
        (["lyapunov", "--kp", "nan"], "kp must be finite"),
        (["reproduce", "--Im", "0", "--quick"], "fd_model needs Im > 0"),
        (["reproduce", "--t-final", "0.0501"], "whole number of steps"),
        (["reproduce", "--workers", "0"], "workers must be an integer >= 1"),
    ],
)
def test_cli_bad_values_exit_2(tmp_path, capsys, argv, match):
    if argv[0] in ("eig", "reproduce"):
        argv = argv + ["--out", str(tmp_path / "o")]
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err


def test_cli_modes_extreme_values_answer(capsys):
    # rho = 1e-300 used to hang; the exact frequencies are the massless-beam limit
    assert main(["modes", "--rho", "1e-300", "--model", "exact", "--n", "2", "--json"]) == 0
    assert "12.2474487" in capsys.readouterr().out
    assert main(["modes", "--Im", "1e305", "--model", "exact,fem:20", "--n", "3"]) == 0
    assert "193.637" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["modes", "--hub", "fixed"], ["reproduce", "--grid", "fine"], ["modes", "--n", "x"]])
def test_cli_argparse_errors_exit_2(argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2


@pytest.mark.parametrize(
    "argv, match",
    [
        (["spillover", "--quick", "--workers", "0"], "workers must be an integer >= 1"),
        (["spillover", "--quick", "--sensor-noise", "-1"], "sensor_noise must be > 0"),
        (["spillover", "--quick", "--design", "amm:0"], "n_modes must be an integer >= 1"),
        (["spillover", "--quick", "--truth", "fem:99999"], "exceeds the limit 4000"),
    ],
)
def test_cli_spillover_checks_before_work(tmp_path, capsys, argv, match):
    out = tmp_path / "s"
    assert main(argv + ["--out", str(out)]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


# --- analyses and designs ------------------------------------------------------------------------
def _lqg(**kw):
    from flexmodal.controllers.observer import design_lqg

    return design_lqg(assumed_modes(PAPER, 2), **kw)


def _freq(**kw):
    from flexmodal.lti import frequency_response

    args = dict(system=FD10, omega=[1.0, 10.0])
    args.update(kw)
    return frequency_response(**args)


@pytest.mark.parametrize(
    "func, kwargs, exc, match",
    [
        (_freq, dict(omega=[math.nan]), ValueError, "omega must be finite"),
        (_freq, dict(omega="fast"), TypeError, "omega must be real frequencies"),
        (_freq, dict(sigma=math.inf), ValueError, "sigma must be finite"),
        (_freq, dict(inputs=["tau", "tau"]), ValueError, "'tau' more than once"),
        (_freq, dict(inputs="torque"), ValueError, "unknown input 'torque'"),
        (_freq, dict(outputs=["tip"]), KeyError, "no measurement 'tip'"),
        (_freq, dict(system="fd:10"), TypeError, "system must be a flexmodal system"),
        (_lqg, dict(inputs="M"), ValueError, "unknown control input 'M'"),
        (_lqg, dict(inputs=("tau", "tau")), ValueError, "more than once"),
        (_lqg, dict(outputs=("tip",)), KeyError, "no measurement 'tip'"),
        (_lqg, dict(sensor_noise=-1.0), ValueError, "sensor_noise must be > 0"),
        (_lqg, dict(q_theta=math.nan), ValueError, "q_theta must be finite"),
        (_lqg, dict(q_rate=-1.0), ValueError, "q_rate must be >= 0"),
        (ClosedLoop, dict(model="fd:10", controller=BoundaryPD()), TypeError, "model must be a flexmodal system"),
        (FD10.field, dict(q=np.zeros(11), x=[2.0]), ValueError, r"x must lie in \[0, L\]"),
        (FD10.field, dict(q=np.zeros(11), x=[]), ValueError, "x is empty"),
        (FD10.first_order().field, dict(x_state=np.zeros(22), x=[-1.0]), ValueError, r"x must lie in \[0, L\]"),
        (FD10.energy, dict(q=np.zeros(3), qdot=np.zeros(3)), ValueError, "must have 11 rows"),
        (FD10.first_order().energy, dict(x_state=np.zeros(3)), ValueError, "must have 22 rows"),
    ],
)
def test_analysis_arguments(func, kwargs, exc, match):
    raises(exc, match, func, **kwargs)


def test_single_names_in_analyses():
    assert _freq(inputs="tau", outputs="theta").shape == (1, 1, 2)
    assert _lqg(inputs="tau", outputs="lL").inputs == ("tau",)


@pytest.mark.parametrize(
    "func, n, match",
    [
        (exact_frequencies, 10**6, "n = 1000000 exceeds the limit 10000"),
        (exact_eigenvalues, 20001, "exceeds the limit 10000"),
        (exact_modes, 1000, "n = 1000 exceeds the limit 400"),
    ],
)
def test_exact_size_limits(func, n, match):
    raises(ValueError, match, func, PAPER, n)


@pytest.mark.parametrize("argv", [["modes", "--out", "x"], ["lyapunov", "--out", "x"]])
def test_commands_without_out_refuse_it(argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2


# --- a parameter file that is not UTF-8 -----------------------------------------------------------
@pytest.mark.parametrize(
    "data, where",
    [
        ("EI = 3.0  # café\n".encode("latin-1"), "byte 0xe9 at position 15"),
        (b"\xff\xfeE\x00I\x00", "byte 0xff at position 0"),
    ],
)
def test_params_file_not_utf8_is_named(tmp_path, capsys, data, where):
    f = tmp_path / "latin1.toml"
    f.write_bytes(data)
    with pytest.raises(ValueError, match="not a UTF-8 text file") as info:
        Manipulator.from_file(f)
    assert str(f) in str(info.value) and where in str(info.value)
    assert main(["modes", "--params", str(f)]) == 2
    err = capsys.readouterr().err
    assert "not a UTF-8 text file" in err and "Traceback" not in err


# --- command line: a flag a command cannot use, an empty or malformed spec, a bad channel -------
@pytest.mark.parametrize(
    "argv, match",
    [
        (["spillover", "--quick", "--truth", ""], "--truth is empty"),
        (["spillover", "--quick", "--truth", " "], "--truth is empty"),
        (["spillover", "--quick", "--truth", "fem:8,fem:10"], "--truth takes one model spec"),
        (["spillover", "--quick", "--truth", "fem:x"], "--truth: "),
        (["spillover", "--quick", "--design", ""], "--design is empty"),
        (["spillover", "--quick", "--design", "amm:1,,amm:2"], "has an empty entry"),
        (["spillover", "--quick", "--design", "amm:1,amm:1"], "--design names amm:1 more than once"),
        (["spillover", "--quick", "--design", "amm:1/shape"], "--design: model spec 'amm:1/shape': unknown option"),
        (["spillover", "--quick", "--design", "pde"], "'pde' can be the truth only"),
        (["spillover", "--quick", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "exclude each other"),
        (["spillover", "--quick", "--scheduler", ""], "--scheduler is empty"),
        (["spillover", "--quick", "--Im", "0"], "fd_model needs Im > 0"),  # a grid of the study, not a design
        (
            ["eig", "--bode", "tau:bogus"],
            "--bode tau:bogus: model 'fd:100' has no measurement 'bogus'; it measures theta",
        ),
        (["eig", "--bode", "tau:lxxx_L_t"], "model 'fd:100' has no measurement 'lxxx_L_t'"),
        (["eig", "--bode", "torque:theta"], "unknown input 'torque'; the inputs are tau, F, p1, p2"),
        (["eig", "--bode", "tau:theta,tau:theta"], "names the channel tau:theta more than once"),
        (["eig", "--bode", ""], "--bode '' has an empty entry"),
        (["eig", "--models", "pde"], "add --no-convergence"),
        (["eig", "--models", "fd:10,fd:10"], "--models names fd:10 more than once"),
        (["eig", "--models", "fd:10,fd:10/flux"], "name the same model twice"),
        (["eig", "--models", "fd:10,"], "--models 'fd:10,' has an empty entry"),
        (["eig", "--n", "0"], "n must be an integer >= 1"),
        (["modes", "--model", ""], "--model is empty"),
        (["modes", "--model", "fd:10,,fem:4"], "has an empty entry"),
        (["modes", "--model", "fd:10,fd:10"], "--model names fd:10 more than once"),
        (["modes", "--model", "exact,fd:10,fd:10/flux"], "name the same model twice"),
    ],
)
def test_cli_refuses_unused_flags_and_bad_specs_before_writing(tmp_path, capsys, argv, match):
    out = tmp_path / "o"
    if argv[0] != "modes":
        argv = argv + ["--out", str(out)]
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t0 < 5.0
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not out.exists()  # nothing written


def test_cli_modes_balanced_refuses_the_clamped_hub_and_too_many_modes(capsys):
    # a balanced model is first-order: no clamped-hub variant, and only its retained frequencies
    assert main(["modes", "--model", "balanced:6", "--hub", "clamped", "--n", "2"]) == 2
    assert "--hub clamped: ['balanced:6(fem:40)'] are first-order models" in capsys.readouterr().err
    assert main(["modes", "--model", "balanced:6", "--n", "10"]) == 2
    assert "--n 10: model 'balanced:6(fem:40)' has only 3 nonzero frequencies" in capsys.readouterr().err


def test_cli_eig_pde_without_convergence_writes_its_files(tmp_path, capsys):
    assert (
        main(
            ["eig", "--models", "pde", "--no-convergence", "--n", "2", "--bode", "tau:lxxx_L_t", "--out", str(tmp_path)]
        )
        == 0
    )
    assert sorted(os.listdir(tmp_path)) == [
        "bode_tau_lxxx_L_t.png",
        "eigenvalues.png",
        "frequencies.json",
        "frequencies.md",
    ]
    capsys.readouterr()


def test_cli_spillover_in_which_every_evaluation_failed_says_why(tmp_path, capsys, monkeypatch):
    # every closed loop fails (as an eigensolver that does not converge would): non-zero, and why
    def fail(*args, **kwargs):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(sp_analysis, "closed_loop_poles", fail)
    assert main(["spillover", "--quick", "--out", str(tmp_path / "s")]) != 0
    err = capsys.readouterr().err
    assert "Eigenvalues did not converge" in err and "Traceback" not in err
    assert not (tmp_path / "s" / "spillover.json").exists()


# --- spillover and modal analyses: None and wrong types name the argument ------------------------
@pytest.mark.parametrize(
    "func, args, kwargs, exc, match",
    [
        (sp.study, (None, FEM4), {}, TypeError, "design_models must be a model or a sequence of models"),
        (sp.study, ([], FEM4), {}, ValueError, "design_models is empty"),
        (sp.study, ([FD10, None], FEM4), {}, TypeError, r"design_models\[1\] must be a flexmodal system"),
        (sp.study, (FD10, None), {}, TypeError, "truth_model must be a flexmodal system"),
        (sp.study, (FD10, FEM4), dict(design="pd"), ValueError, "design must be 'lqg' or a flexmodal Controller"),
        (sp.study, (FD10, FEM4), dict(design=3), TypeError, "design must be 'lqg' or a flexmodal Controller"),
        (sp.study, (FD10, FEM4), dict(design=BoundaryPD(), sensor_noise=1.0), ValueError, "set the LQG design"),
        (sp.study, (FD10, FEM4), dict(inputs="M"), ValueError, "unknown input 'M'"),
        (sp.study, (FD10, FEM4), dict(outputs=["tip"]), ValueError, "unknown measurement 'tip'"),
        (sp.study, (FD10, FEM4), dict(n_residual=0), ValueError, "n_residual must be an integer >= 1"),
        (sp.study, (FD10, FEM4), dict(keep_poles="yes"), TypeError, "keep_poles must be True or False"),
        (sp.residual_couplings, (None, 1), {}, TypeError, "truth must be a flexmodal system"),
        (sp.residual_couplings, (FEM4, -1), {}, ValueError, "n_design must be an integer >= 0"),
        (sp.boundary_law_table, (None,), {}, TypeError, "specs must be a model spec name or a sequence"),
        (sp.boundary_law_table, ([],), {}, ValueError, "specs is empty"),
        (sp.boundary_law_table, (["fd:x"],), {}, ValueError, "specs: .*is not an integer"),
        (sp.boundary_law_table, (["fd:10"],), dict(laws=["PD"]), ValueError, "unknown law 'PD' in laws"),
        (sp.boundary_law_table, (["fd:10"],), dict(p=None), TypeError, "Manipulator"),
        (sp.decay_table, (["fd:10", "fd:10"],), {}, ValueError, "'fd:10' more than once"),
        (sp.gain_sweep, (None, [1.0], [1.0]), {}, TypeError, "spec must be one model spec string"),
        (sp.gain_sweep, ("fem:4", [], [1.0]), {}, ValueError, "kps is empty"),
        (sp.gain_sweep, ("fem:4", [-1.0], [1.0]), {}, ValueError, "kp must be > 0"),
        (sp.gain_sweep, ("fem:4", [1.0], [math.nan]), {}, ValueError, "kds must be finite"),
        (run_study, ("unused",), dict(designs=[]), ValueError, "designs is empty"),
        (run_study, ("unused",), dict(truth=""), ValueError, "truth: model spec must look like"),
        (run_study, ("unused",), dict(truth=FEM4), TypeError, "truth must be one model spec string"),
        (run_study, ("unused",), dict(workers=2, scheduler="tcp://127.0.0.1:1"), ValueError, "not both"),
        (run_study, ("unused",), dict(progress="loud"), TypeError, "progress must be a function"),
        (frequency_table, (None,), {}, TypeError, r"models\[0\] must be a flexmodal system"),
        (frequency_table, ({"a": None},), {}, TypeError, r"models\['a'\] must be a flexmodal system"),
        (convergence_study, (None, {"fd:{n}": [10]}), {}, TypeError, "Manipulator"),
        (convergence_study, (PAPER, None), {}, TypeError, "families must be a mapping"),
        (convergence_study, (PAPER, {}), {}, ValueError, "families is empty"),
        (poles_zeros, (None,), {}, TypeError, "model must be a flexmodal system"),
        (poles_zeros, (FD10,), dict(method="qz"), ValueError, "zeros method must be 'pencil' or 'control'"),
        (poles_zeros, (FD10,), dict(input="torque"), ValueError, "unknown input 'torque'"),
        (bode_compare, (FD10,), dict(input="torque"), ValueError, "unknown input 'torque'"),
        (bode_compare, (FD10,), dict(output="lxxx_L_t"), KeyError, "no measurement 'lxxx_L_t'"),
        (bode_compare, (FD10,), dict(omega=[-1.0, 1.0]), ValueError, "omega must be > 0"),
        (bode_compare, (FD10,), dict(reference="no"), TypeError, "reference must be True or False"),
        (exact_tip_zeros, (None, 3), {}, TypeError, "Manipulator"),
    ],
)
def test_spillover_and_modal_analysis_arguments(tmp_path, func, args, kwargs, exc, match):
    if func is run_study:
        args = (str(tmp_path / "s"),)
    raises(exc, match, func, *args, **kwargs)
    assert not (tmp_path / "s").exists()
