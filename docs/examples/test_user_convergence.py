"""A user's test file: the modes of my models converge (docs/testing.md).

Needs only ``import flexmodal.testing``; the fixture ``paper_params`` and the marker ``slow``
come from flexmodal's pytest plugin.
"""

import pytest

import flexmodal as fm
import flexmodal.testing as fmt


def test_fd_frequencies_are_second_order(paper_params):
    fmt.assert_mode_convergence(
        lambda n: fm.fd_model(paper_params, n), sizes=[25, 50, 100], modes=3, order=(1.8, 2.2), rtol=2e-3
    )


def test_fem_frequencies_are_upper_bounds(paper_params):
    fmt.assert_ritz_bounds(lambda n: fm.fem_model(paper_params, n), sizes=[2, 4, 8, 16])


def test_my_heavier_arm_converges_to_a_fine_model(paper_params):
    arm = paper_params.with_(m=0.5)  # my payload
    fine = fm.fem_model(arm, 64)
    result = fmt.assert_mode_convergence(
        lambda n: fm.fem_model(arm, n), sizes=[2, 4, 8], reference=fine, modes=3, order=3.5
    )
    assert result.errors[-1].max() < 1e-3  # 8 elements: mode 3 within 0.05 %


def test_assumed_modes_do_not_reach_the_payload_shear(paper_params):
    # a claim that fails is an AssertionError with the table of errors and orders
    with pytest.raises(AssertionError, match="observed orders"):
        fmt.assert_mode_convergence(lambda n: fm.assumed_modes(paper_params, n), sizes=[4, 6, 8], modes=2, order=6.0)


@pytest.mark.slow
def test_fd_fine_grids(paper_params):
    fmt.assert_mode_convergence(
        lambda n: fm.fd_model(paper_params, n), sizes=[50, 100, 200], modes=5, order=(1.8, 2.2), rtol=5e-4
    )
