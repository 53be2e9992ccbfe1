"""The closed loop's rest point (ClosedLoop.equilibrium) and the linearizations built on it.

References: the rigid rotation itself (theta = theta_d, no deflection, at rest, the law at its
equilibrium_state, zero right-hand side) and the PDE's closed-loop eigenvalues of the linearized
law (docs/model.md §6.3), which do not use the rest point of any grid.
"""

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis import closed_loop_poles
from flexmodal.controllers import AdaptiveBoundary, BoundaryPDRBF, JointPD
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.specs import build_model

P = fm.PAPER
THETA_D = 0.5


@pytest.mark.parametrize(
    "spec", ["fem:20", "fem:80", "fem:160", "fem:80/element", "fd:100", "fd:400", "galerkin:6", "balanced:12"]
)
@pytest.mark.parametrize("law", [BoundaryPDRBF(), AdaptiveBoundary(), JointPD()], ids=lambda c: type(c).__name__)
def test_rest_point_is_the_rigid_rotation(spec, law):
    cl = ClosedLoop(build_model(spec, P), law, THETA_D)
    z = cl.equilibrium()
    fo = cl.fo
    y = fo.C @ z[: cl.n]
    sig = dict(zip(fo.output_names, y, strict=True))
    assert sig["theta"] == pytest.approx(THETA_D, rel=1e-12)
    assert sig["lL"] == pytest.approx(P.L * THETA_D, rel=1e-12)
    for nm in ("yL", "lxx_0", "theta_t", "lL_t", "yL_t"):
        if nm in sig:
            assert abs(sig[nm]) < 1e-12, (nm, sig[nm])
    np.testing.assert_array_equal(z[cl.i_xi :], law.equilibrium_state(P, THETA_D))
    f = cl.rhs(z, np.zeros(2))
    assert np.abs(f).max() <= 1e-12 * np.abs(fo.A).max() * THETA_D


# relative accuracy of each grid on the 12 eigenvalues of smallest modulus (measured: 1.9e-9, 1.9e-8, 1.2e-7,
# 6.4e-6 on fem:20/40/80/160, 8.7e-4 on fd:100; FE round-off grows with refinement, FD is second order)
GRIDS = [
    pytest.param("fem:20", 1e-8, id="fem:20"),
    pytest.param("fem:40", 1e-7, id="fem:40"),
    pytest.param("fem:80", 2e-6, id="fem:80"),
    pytest.param("fd:100", 3e-3, id="fd:100"),
    pytest.param("fem:160", 2e-5, id="fem:160"),
]


@pytest.fixture(scope="module")
def pde_rbf_poles():
    return fm.pde_model(P).closed_loop_poles(BoundaryPDRBF(), n=12, theta_d=THETA_D)


@pytest.mark.parametrize("spec,tol", GRIDS)
def test_rbf_linearization_matches_the_pde_on_every_grid(spec, tol, pde_rbf_poles):
    """The 12 eigenvalues of smallest modulus agree with the PDE's.

    (The grids' least damped eigenvalues are elsewhere: modes of the top of their spectrum, e.g.
    -0.215 +- 1.2e6j on fem:80, docs/model.md §5.4.)
    """
    lam = closed_loop_poles(build_model(spec, P), BoundaryPDRBF(), THETA_D, n=12)
    ref = pde_rbf_poles
    got = np.array([lam[np.argmin(np.abs(lam - z))] for z in ref])
    np.testing.assert_allclose(got, ref, rtol=tol)
    np.testing.assert_allclose(np.sort(np.abs(lam)), np.sort(np.abs(ref)), rtol=tol)  # nothing else
    # the slowest pole, the same on every grid (docs/model.md §6.3)
    assert lam.real.max() == pytest.approx(-0.673952, rel=2e-5)
    assert np.sum(np.abs(lam + 2.0) < 1e-9) == 8  # the RBF weights' rate -lambda*sigma, hidden in K(s)


def test_rbf_decay_on_a_grid_with_viscosity_is_the_pde_slowest_pole(pde_rbf_poles):
    lam = closed_loop_poles(build_model("fem:80/visc", P), BoundaryPDRBF(), THETA_D)
    assert lam.real.max() == pytest.approx(pde_rbf_poles.real.max(), rel=1e-6)
