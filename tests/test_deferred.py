"""Deferred imports (flexmodal/deferred.py, docs/architecture.md "Start-up")."""

from __future__ import annotations

import subprocess
import sys

import pytest

from flexmodal.deferred import deferred


def _fresh(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()


def test_import_flexmodal_leaves_python_control_and_pyplot_unimported():
    # a deferred module sits in sys.modules unexecuted; executed, it is a plain module object
    out = _fresh(
        "import sys, types, flexmodal\n"
        "print(sorted(m for m in ('control', 'scipy.signal', 'matplotlib.pyplot', 'control.statesp')\n"
        "             if type(sys.modules.get(m)) is types.ModuleType))"
    )
    assert out == "[]"


def test_a_deferred_module_is_the_real_one_on_first_use():
    code = (
        "import sys, flexmodal as fm\n"
        "s = fm.fd_model(fm.PAPER, 4).statespace()\n"  # python-control's StateSpace
        "import control\n"
        "print(type(s).__name__, isinstance(s, control.StateSpace), 'control.statesp' in sys.modules)"
    )
    assert _fresh(code) == "StateSpace True True"


def test_a_simulation_does_not_import_python_control():
    code = (
        "import sys, flexmodal as fm\n"
        "r = fm.simulate(fm.fd_model(fm.PAPER, 6), fm.controllers.BoundaryPDRBF(), 0.05)\n"
        "print(r.meta['versions']['control'] != '', 'control.statesp' in sys.modules)"
    )
    assert _fresh(code) == "True False"


def test_an_imported_module_is_returned_as_it_is_and_a_missing_one_fails_at_once():
    import json

    assert deferred("json") is json
    with pytest.raises(ModuleNotFoundError, match="no_such_module_xyz"):
        deferred("no_such_module_xyz")
