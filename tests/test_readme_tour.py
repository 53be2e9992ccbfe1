"""README's tour runs as written (an example no test runs is an example that rots)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_tour_runs(tmp_path, monkeypatch):
    pytest.importorskip("pymor")  # the tour's last lines use the optional extra
    matplotlib.use("Agg")
    code = re.search(r"## A short tour\n\n```python\n(.*?)```", README.read_text(), re.S).group(1)
    monkeypatch.chdir(tmp_path)  # r.save("run.npz") writes here
    ns: dict = {}
    exec(compile(code, "README.md tour", "exec"), ns)
    assert (tmp_path / "run.npz").stat().st_size > 1000
    assert abs(ns["r"]["theta"][-1] - 0.5) < 0.02 and abs(ns["q"]["theta"][-1] - 0.5) < 0.02
    assert ns["q"].meta["reference"].startswith("quintic")
