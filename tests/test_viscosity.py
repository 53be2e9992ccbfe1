"""Numerical viscosity on the top of the grid's spectrum (docs/model.md §5.4): uniform closed-loop
decay under BoundaryPD at every grid, low eigenvalues within the grid's own error of the PDE's.
"""

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis.linearize import closed_loop_poles, max_real
from flexmodal.controllers import BoundaryPD
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.lyapunov import verify_decay
from flexmodal.pde.viscosity import modal_viscosity
from flexmodal.specs import build_model

P = fm.PAPER
LAW = BoundaryPD(60, 30, 20)
REF = fm.pde_model(P).closed_loop_poles(LAW, n=5)  # the PDE's own closed loop, docs/model.md §6
GRIDS = [("fd", n) for n in (10, 20, 40, 80, 160)] + [("fem", n) for n in (8, 16, 32, 64)]


def _build(kind, n, viscosity):
    return (fm.fd_model if kind == "fd" else fm.fem_model)(P, n, viscosity=viscosity)


def _err(poles):
    return np.array([np.min(np.abs(poles - z)) for z in REF])


@pytest.mark.parametrize("kind,n", GRIDS)
def test_viscosity_keeps_uniform_decay_and_the_low_eigenvalues(kind, n):
    plain, visc = closed_loop_poles(_build(kind, n, 0.0), LAW), closed_loop_poles(_build(kind, n, "auto"), LAW)
    assert -max_real(visc) >= 1.0
    assert np.all(_err(visc) <= 2 * _err(plain) + 1e-6 * np.abs(REF))


def test_plain_grids_lose_the_decay_the_viscous_ones_keep():
    assert -max_real(closed_loop_poles(fm.fd_model(P, 160), LAW)) < 0.02
    assert -max_real(closed_loop_poles(fm.fem_model(P, 64), LAW)) < 0.5


def test_filter_leaves_the_low_modes_and_only_removes_energy():
    m = fm.fd_model(P, 40)
    D = modal_viscosity(m.M, m.K, 30.0).toarray()
    assert np.linalg.eigvalsh(D).min() > -1e-9 * np.abs(D).max()
    w = fm.fd_model(P, 40, viscosity="auto")
    assert w.name == "fd:40/visc" and build_model("fem:8/visc", P).name == "fem:8/visc"
    # the open-loop undamped frequencies below the cutoff are unchanged
    lam = np.linalg.eigvals(w.first_order().A)
    low = np.sort(np.abs(lam[(np.abs(lam) > 1) & (np.abs(lam) < 2000) & (lam.imag > 0)]))
    np.testing.assert_allclose(low[:5], m.natural_frequencies(5), rtol=1e-9)
    assert fm.fd_model(P, 10).D.nnz == 0  # default stays 0
    with pytest.raises(ValueError, match="viscosity"):
        fm.fem_model(P, 4, viscosity="on")
    with pytest.raises(ValueError, match="viscosity"):
        fm.fd_model(P, 10, viscosity=-1.0)


@pytest.mark.slow
def test_certificate_holds_on_the_fine_viscous_grid():
    """From the plain fd:160's slowest closed-loop mode (a grid mode, docs/lyapunov.md §9) the PDE's
    certificate fails on the plain grid and holds on the viscous one (same initial state).
    """
    plain, visc = fm.fd_model(P, 160), fm.fd_model(P, 160, viscosity="auto")
    cl = ClosedLoop(plain, LAW, 0.0)
    ev, vec = np.linalg.eig(cl.jacobian(cl.equilibrium()))
    i = int(np.argmax(ev.real))
    assert abs(ev[i].imag) > 1e5 and -0.05 < ev[i].real < 0  # the grid mode
    x0 = np.real(vec[: cl.n, i])
    x0 = 1e-3 * x0 / np.abs(x0).max()
    bad = verify_decay(fm.simulate(plain, LAW, 6.0, theta_d=0.0, x0=x0), alpha=0.5)
    good = verify_decay(fm.simulate(visc, LAW, 6.0, theta_d=0.0, x0=x0), alpha=0.5)
    assert bad.certified and not bad.holds
    assert good.certified and good.applies and good.holds and good.holds_strict, str(good)
    assert good.fitted_rate > 2 * good.certified_rate
