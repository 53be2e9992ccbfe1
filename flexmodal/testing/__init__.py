"""Test helpers for users of flexmodal: assertions that a model family's modes converge
(docs/testing.md).

``import flexmodal.testing`` is all a test file needs: the pytest plugin
:mod:`flexmodal.testing.plugin` (the ``paper_params`` fixture, the ``slow`` marker) is registered
by the package's ``pytest11`` entry point.
"""

from flexmodal.testing.convergence import ModeConvergence, assert_mode_convergence, assert_ritz_bounds, observed_order

__all__ = ["ModeConvergence", "assert_mode_convergence", "assert_ritz_bounds", "observed_order"]
