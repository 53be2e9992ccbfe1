"""Bad and extreme inputs at every public entry point: each ends in a clear error (type and a
message fragment naming the argument or the limit) or in the right answer, before any work
starts (docs/architecture.md, "Validation and interruption rules")."""

import ctypes
import glob
import math
import os
import time
import zipfile

import numpy as np
import pytest

from flexmodal import PAPER, Manipulator, assumed_modes, balanced, exact_frequencies, fd_model, fem_model, galerkin
from flexmodal import SimulationDiverged, load_result, simulate
from flexmodal.cli import main
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.provenance import blas_info
from flexmodal.io import check_out_dir, remove_temporaries, write_json
from flexmodal.params import check_bool, check_names, check_range, check_size
from flexmodal.pde.exact import exact_eigenvalues, exact_modes
from flexmodal.reproduce import run as reproduce_run
from flexmodal.reproduce.report import paper_findings, write_report
from flexmodal.specs import build_model
from flexmodal.sweep import run_sweep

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
@pytest.mark.parametrize("kw, exc, match", [
    (dict(EI=0.0), ValueError, "EI must be > 0"),
    (dict(rho=-1.0), ValueError, "rho must be > 0"),
    (dict(L=math.nan), ValueError, "L must be finite"),
    (dict(Im=-1e-9), ValueError, "Im must be >= 0"),
    (dict(m=math.inf), ValueError, "m must be finite"),
    (dict(EI="3"), ValueError, "EI must be a real number"),
    (dict(rho=True), ValueError, "rho must be a real number"),
    (dict(L=None), ValueError, "L must be a real number"),
    (dict(m=[0.1]), ValueError, "m must be a real number"),
])
def test_manipulator_fields(kw, exc, match):
    raises(exc, match, PAPER.with_, **kw)


@pytest.mark.parametrize("func, args, exc, match", [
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
])
def test_validators(func, args, exc, match):
    raises(exc, match, func, *args)


def test_single_name_is_one_name():
    assert check_names("inputs", "tau", ("tau", "F")) == ("tau",)
    assert check_bool("flag", np.bool_(True)) is True


# --- exact frequencies: extreme ratios end in the right answer or a ValueError ---------------
@pytest.mark.parametrize("func", [exact_frequencies, exact_eigenvalues, exact_modes])
@pytest.mark.parametrize("args, exc, match", [
    ((PAPER, 0), ValueError, "n must be an integer >= 1"),
    ((PAPER, 2.0), ValueError, "n must be an integer >= 1"),
    ((PAPER, True), ValueError, "n must be an integer >= 1"),
    ((PAPER, 3, "Free"), ValueError, "hub must be 'free' or 'clamped'"),
    ((PAPER, 3, None), ValueError, "hub must be"),
    ((PAPER.to_dict(), 3), TypeError, "Manipulator"),
    ((PAPER.with_(L=1e-80), 3), ValueError, "outside double precision"),
    ((PAPER.with_(rho=1e-300, L=1e-80), 3), ValueError, "zero-frequency limit"),
    ((PAPER.with_(m=1e308, Im=1e308, rho=1e-300), 3), ValueError, "zero-frequency limit"),
])
def test_exact_bad(func, args, exc, match):
    if func is exact_eigenvalues and "outside double precision" in match:
        # eigenvalues are dimensionless: L = 1e-80 only makes mu, iota huge (heavy hub and payload)
        lam = func(*args)
        p = args[0]
        assert lam[0] ** 4 == pytest.approx(3 * (1 / p.mass_ratio + 1 / p.inertia_ratio), rel=1e-9)
        np.testing.assert_allclose(lam[1:], [3.926602312047919, 7.068582745628732], rtol=1e-12)
        return
    raises(exc, match, func, *args)


@pytest.mark.parametrize("kw", [dict(rho=1e-300), dict(L=1e-30), dict(m=1e307), dict(Im=1e305), dict(Im=1e307),
                                dict(m=0.0, Im=0.0), dict(EI=1e-300), dict(EI=1e300), dict(m=1e-300)])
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
@pytest.mark.parametrize("func, args, kwargs, exc, match", [
    (fd_model, (PAPER.to_dict(), 10), {}, TypeError, "Manipulator"),
    (fd_model, ("PAPER", 10), {}, TypeError, "Manipulator"),
    (fd_model, (PAPER, 3), {}, ValueError, "n_segments must be an integer >= 4"),
    (fd_model, (PAPER, 10.0), {}, ValueError, "n_segments must be an integer"),
    (fd_model, (PAPER, 10**6), {}, ValueError, "n_segments = 1000000 exceeds the limit 100000"),
    (fd_model, (PAPER.with_(Im=0.0), 10), {}, ValueError, "fd_model needs Im > 0"),
    (fem_model, (PAPER.to_dict(), 4), {}, TypeError, "Manipulator"),
    (fem_model, (PAPER, 0), {}, ValueError, "n_elements must be an integer >= 1"),
    (fem_model, (PAPER, 10**4), {}, ValueError, "n_elements = 10000 exceeds the limit 4000"),
    (fem_model, (PAPER, 4), {"tip_shear": "Flux"}, ValueError, "tip_shear must be one of"),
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
])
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
@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(inputs=["tau", "tau"]), ValueError, "'tau' more than once"),
    (dict(inputs=[]), ValueError, "inputs is empty"),
    (dict(inputs=["torque"]), ValueError, "unknown input 'torque'"),
    (dict(inputs="t"), ValueError, "unknown input 't'"),
    (dict(inputs=[0]), TypeError, "input names"),
    (dict(outputs=["theta", "theta"]), ValueError, "'theta' more than once"),
    (dict(outputs=[]), ValueError, "outputs is empty"),
    (dict(outputs=["tip"]), KeyError, "no measurement 'tip'"),
])
def test_statespace_names(kwargs, exc, match):
    raises(exc, match, FD10.statespace, **kwargs)


def test_statespace_single_string_is_one_name():
    ss = FD10.statespace(inputs="tau", outputs="theta")
    assert ss.ninputs == 1 and ss.noutputs == 1
    assert ss.input_labels == ["tau"] and ss.output_labels == ["theta"]


# --- controllers --------------------------------------------------------------------------------
@pytest.mark.parametrize("cls, kw, exc, match", [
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
])
def test_controller_arguments(cls, kw, exc, match):
    raises(exc, match, cls, **kw)


def test_closed_loop_arguments():
    raises(TypeError, "controller must be", ClosedLoop, FD10, "pd")
    raises(ValueError, "theta_d must be finite", ClosedLoop, FD10, BoundaryPD(), math.nan)


# --- simulate ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, exc, match", [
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
])
def test_simulate_arguments(kwargs, exc, match):
    args = dict(model=FD10, controller=BoundaryPD(), t_final=0.01, dt=5e-4)
    args.update(kwargs)
    raises(exc, match, simulate, **args)


def test_divergence_from_a_callable_disturbance_is_named():
    raises(ValueError, "must return two finite numbers", simulate, FD10, BoundaryPD(), 0.01,
           disturbance=lambda t: (math.nan, 0.0))


def test_diverged_run_names_the_likely_cause():
    # the naive element tip shear with the tip-rate term is an unstable closed loop (docs/architecture.md):
    # the inputs are valid, so the advice must point at the step or the stability, not at the inputs
    with pytest.raises(SimulationDiverged, match="inputs passed validation .* likely cause is the step dt = 0.001 s "
                                                 "or an unstable closed loop"):
        simulate(fem_model(PAPER, 4, tip_shear="element"), BoundaryPD(), 1.0, dt=1e-3)


# --- results and files -------------------------------------------------------------------------
@pytest.mark.parametrize("x", [1.5, -0.1, math.nan, [0.0, 2.0]])
def test_field_outside_the_link(result, x):
    raises(ValueError, r"x must lie in \[0, L\]", result.field, x)


def test_field_at_the_tip_is_the_tip_deflection(result):
    np.testing.assert_allclose(result.field(PAPER.L)[:, 0], result["yL"][::max(1, len(result.t) // 800)][: len(result.t_frames)],
                               atol=1e-12)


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


@pytest.mark.parametrize("kind, match", [("empty", "the file is empty"), ("truncated", "not an .npz archive"),
                                         ("tail-cut", "not an .npz archive"), ("random", "not an .npz archive"),
                                         ("flipped", "corrupt|unreadable"), ("json", "not an .npz archive")])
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
    assert (tmp_path / "nan.json").read_text().split() == ['{', '"x":', 'null,', '"y":', '"inf"', '}']


def test_sweep_arguments():
    raises(ValueError, "workers must be an integer >= 1", run_sweep, abs, [1, 2], workers=0)
    raises(ValueError, "workers must be an integer >= 1", run_sweep, abs, [1, 2], workers=2.5)
    raises(ValueError, "order must be a permutation", run_sweep, abs, [1, 2], order=[0, 0])
    assert run_sweep(abs, [-1, -2]) == [1, 2]


# --- reproduction: validated before the first run ------------------------------------------------
@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(p=PAPER.with_(Im=0.0)), ValueError, "fd_model needs Im > 0"),
    (dict(t_final=0.0501), ValueError, "whole number of steps"),
    (dict(t_final=-1.0), ValueError, "t_final must be a positive number"),
    (dict(grid="fine"), ValueError, "grid must be 'paper' or 'coarse'"),
    (dict(disturbance="gusty"), ValueError, "disturbance must be one of"),
    (dict(workers=0), ValueError, "workers must be an integer >= 1"),
    (dict(quick="yes"), TypeError, "quick must be True or False"),
    (dict(p=PAPER.to_dict()), TypeError, "Manipulator"),
])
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


@pytest.mark.parametrize("argv, match", [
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
])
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


@pytest.mark.parametrize("argv, match", [
    (["spillover", "--quick", "--workers", "0"], "workers must be an integer >= 1"),
    (["spillover", "--quick", "--sensor-noise", "-1"], "sensor_noise must be > 0"),
    (["spillover", "--quick", "--design", "amm:0"], "n_modes must be an integer >= 1"),
    (["spillover", "--quick", "--truth", "fem:99999"], "exceeds the limit 4000"),
])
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


@pytest.mark.parametrize("func, kwargs, exc, match", [
    (_freq, dict(omega=[math.nan]), ValueError, "omega must be finite"),
    (_freq, dict(omega="fast"), ValueError, "omega must be an array"),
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
])
def test_analysis_arguments(func, kwargs, exc, match):
    raises(exc, match, func, **kwargs)


def test_single_names_in_analyses():
    assert _freq(inputs="tau", outputs="theta").shape == (1, 1, 2)
    assert _lqg(inputs="tau", outputs="lL").inputs == ("tau",)


@pytest.mark.parametrize("func, n, match", [(exact_frequencies, 10**6, "n = 1000000 exceeds the limit 10000"),
                                            (exact_eigenvalues, 20001, "exceeds the limit 10000"),
                                            (exact_modes, 1000, "n = 1000 exceeds the limit 400")])
def test_exact_size_limits(func, n, match):
    raises(ValueError, match, func, PAPER, n)


@pytest.mark.parametrize("argv", [["modes", "--out", "x"], ["lyapunov", "--out", "x"]])
def test_commands_without_out_refuse_it(argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
