"""pytest plugin of flexmodal (entry point ``pytest11``, docs/testing.md): the ``paper_params``
fixture and the ``slow`` marker.

The marker is only registered; the plugin never deselects tests (choose with ``-m "not slow"``
or ``-m slow``), so it agrees with a project that registers ``slow`` itself and sets its own
``addopts``. Where the project already declares ``slow`` in its ``markers``, the plugin adds
nothing.
"""

from __future__ import annotations

import pytest

from flexmodal.params import PAPER, Manipulator

__all__ = ["SLOW_MARKER", "paper_params", "pytest_configure"]

#: The marker line the plugin registers.
SLOW_MARKER = "slow: heavy flexmodal studies (registered by flexmodal.testing); deselect with -m 'not slow'"


def pytest_configure(config):
    declared = {line.split(":", 1)[0].strip() for line in config.getini("markers")}
    if "slow" not in declared:
        config.addinivalue_line("markers", SLOW_MARKER)


@pytest.fixture
def paper_params() -> Manipulator:
    """Table 1 of Pei et al. (2021): ``flexmodal.PAPER`` (docs/model.md)."""
    return PAPER
