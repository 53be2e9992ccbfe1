"""flexmodal.testing: the convergence assertions, the pytest plugin and the user test file of
docs/testing.md (run here as a user would run it).
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flexmodal as fm
import flexmodal.testing as fmt
from flexmodal.testing.plugin import SLOW_MARKER

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "test_user_convergence.py"


def test_observed_order_of_power_laws():
    n = np.array([10, 20, 40, 80])
    e = np.column_stack([3.0 * n**-2.0, 0.5 * n**-4.0])
    np.testing.assert_allclose(fmt.observed_order(n, e), [[2.0, 4.0]] * 3, rtol=1e-12)
    # non-uniform refinement: the log of the size ratio, not log2
    np.testing.assert_allclose(fmt.observed_order([10, 30], [1.0, 1.0 / 27.0]), [3.0], rtol=1e-12)


@pytest.mark.parametrize(
    "sizes, errors, match",
    [
        ([10], [1.0], "at least two"),
        ([20, 10], [1.0, 0.5], "increasing"),
        ([10, 20], [1.0, 0.0], "finite and > 0"),
        ([10, 20, 40], [1.0, 0.5], "rows for 3 sizes"),
    ],
)
def test_observed_order_checks_its_input(sizes, errors, match):
    with pytest.raises(ValueError, match=match):
        fmt.observed_order(sizes, errors)


def test_fd_converges_at_second_order_to_the_exact_modes(paper_params):
    s = fmt.assert_mode_convergence(lambda n: fm.fd_model(paper_params, n), [25, 50, 100], modes=3, order=(1.8, 2.2))
    assert s.errors.shape == (3, 3) and np.all(s.usable)
    np.testing.assert_allclose(s.reference, fm.exact_frequencies(paper_params, 3))


def test_a_wrong_order_claim_fails_with_the_table(paper_params):
    with pytest.raises(AssertionError) as info:
        fmt.assert_mode_convergence(lambda n: fm.fd_model(paper_params, n), [25, 50], modes=2, order=4)
    msg = str(info.value)
    assert "observed orders must be >= 4" in msg
    assert "err 1" in msg and "order" in msg and msg.count("\n") == 3  # header + 2 sizes
    with pytest.raises(AssertionError, match=r"exceeds rtol = 1e-06"):
        fmt.assert_mode_convergence(lambda n: fm.fd_model(paper_params, n), [25, 50], modes=2, rtol=1e-6)


def test_modes_below_the_roundoff_floor_are_refused(paper_params):
    # FEM-32..64, mode 1: errors 1.9e-10 and 4.8e-10, below the 1e-8 floor (docs/model.md §4)
    with pytest.raises(AssertionError, match=r"modes \[1\] are below the round-off floor"):
        fmt.assert_mode_convergence(lambda n: fm.fem_model(paper_params, n), [32, 64], modes=1, order=3.5)


def test_reference_as_frequencies_or_model(paper_params):
    exact = fm.exact_frequencies(paper_params, 2)
    a = fmt.assert_mode_convergence(lambda n: fm.fem_model(paper_params, n), [2, 4, 8], reference=exact, modes=2)
    b = fmt.assert_mode_convergence(
        lambda n: fm.fem_model(paper_params, n), [2, 4, 8], reference=fm.galerkin(paper_params, 4), modes=2
    )
    np.testing.assert_allclose(a.errors, b.errors, rtol=1e-6)
    with pytest.raises(ValueError, match="reference must be"):
        fmt.assert_mode_convergence(lambda n: fm.fem_model(paper_params, n), [2, 4], reference="richardson", modes=2)


def test_ritz_bounds_hold_for_conforming_models_and_fail_for_fd(paper_params):
    fmt.assert_ritz_bounds(lambda n: fm.fem_model(paper_params, n), [2, 4, 8, 16])
    fmt.assert_ritz_bounds(lambda n: fm.assumed_modes(paper_params, n), [3, 4, 6], modes=3)
    fmt.assert_ritz_bounds(lambda n: fm.fem_model(paper_params, n), [4, 8], hub="clamped")
    with pytest.raises(AssertionError, match="below the reference"):  # lumped FD: from below
        fmt.assert_ritz_bounds(lambda n: fm.fd_model(paper_params, n), [10, 20])


def test_plugin_registers_slow_once(pytestconfig):
    lines = [ln for ln in pytestconfig.getini("markers") if ln.split(":")[0].strip() == "slow"]
    assert len(lines) == 1 and lines[0] != SLOW_MARKER  # the project's own line, not a duplicate


def _run_as_user(tmp_path, *extra):
    shutil.copy(EXAMPLE, tmp_path / EXAMPLE.name)
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "flexmodal.testing.plugin",
            "-p",
            "no:cacheprovider",
            "--strict-markers",
            "--rootdir",
            str(tmp_path),
            *extra,
            EXAMPLE.name,
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_user_test_file_of_the_docs_runs(tmp_path):
    """The complete file of docs/testing.md, in a folder of its own (no flexmodal conftest or
    configuration): the fixture and the marker come from the plugin alone.
    """
    r = _run_as_user(tmp_path, "-m", "not slow")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "4 passed, 1 deselected" in r.stdout
    assert (ROOT / "docs" / "testing.md").read_text().count(EXAMPLE.read_text().strip()) == 1
