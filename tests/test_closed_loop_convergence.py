"""Closed-loop eigenvalues of the full models and reductions against the PDE's (docs/reductions.md §7).

The reference is the PDE's transcendental closed loop (docs/model.md §6), independent of every
discretization; the orders are those of docs/reductions.md §7 (tested on coarser levels here).
"""

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis.closed_loop_convergence import closed_loop_convergence
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF
from flexmodal.engine.run import simulate
from flexmodal.testing import observed_order

P = fm.PAPER
FAMILIES = {"fd:{n}/node": [25, 50, 100], "fd:{n}": [25, 50, 100], "fem:{n}": [4, 8, 16], "galerkin:{n}": [8, 16, 32]}
WINDOWS = {"fd:{n}/node": (0.6, 1.25), "fd:{n}": (1.9, 2.1), "fem:{n}": (3.7, 4.3), "galerkin:{n}": (0.9, 1.4)}
FLOOR = 1e-8  # the FE closed loop's lowest poles reach round-off (~1e-9) from 8 elements on
LAWS = {
    "BoundaryPD": lambda: BoundaryPD(60, 30, 20),
    "no-rate": lambda: BoundaryPD(60, 30, 20, tip_rate_term=False),
    "BoundaryPDRBF": lambda: BoundaryPDRBF(),
}


@pytest.mark.parametrize("law", list(LAWS))
def test_closed_loop_orders_against_the_pde(law):
    st = closed_loop_convergence(P, LAWS[law](), FAMILIES, n=7)
    assert len(st.reference) == 7
    for fam, (lo, hi) in WINDOWS.items():
        e = st.families[fam]["errors"]  # (levels, 7)
        # the helper of the frequency tests, for refinement by 2 (galerkin: 8, 16, 32 modes)
        sizes = st.families[fam].get("sizes") or [2**k for k in range(len(e))]
        o = observed_order(sizes, e)[-1]
        np.testing.assert_allclose(o, st.orders(fam)[-1])
        o = o[e[-1] > FLOOR]
        assert len(o) >= 3 and np.all((lo <= o) & (o <= hi)), (fam, o)
    # the node shear's first-order error is the tip node's extra rho dx/2: fd:100 is ~3e-2 off on -63.4
    if law == "BoundaryPD":
        k = int(np.argmin(np.abs(st.reference + 63.41)))
        assert 2e-2 < st.families["fd:{n}/node"]["errors"][-1, k] < 5e-2
        assert st.families["fd:{n}"]["errors"][-1, k] < 5e-4  # the default closure: second order


def test_flux_shear_keeps_the_open_loop_and_is_the_payload_balance():
    node, flux = fm.fd_model(P, 40, tip_shear="node"), fm.fd_model(P, 40)
    assert flux.name == "fd:40" and flux.tip_shear == "flux" and not flux.has("lxxx_L_t")
    np.testing.assert_allclose(flux.natural_frequencies(5), node.natural_frequencies(5), rtol=1e-12)
    # statics under a tip force F balanced by tau = -L F: the payload balance gives exactly -F/EI
    fo = flux.first_order()
    u = np.array([-P.L * 2.0, 2.0, 0.0, 0.0])
    q = np.linalg.lstsq(flux.K.toarray(), flux.B @ u, rcond=None)[0]
    x = np.concatenate([q, 0 * q])
    assert (fo.C @ x + fo.D @ u)[fo.index("lxxx_L")] == pytest.approx(-2.0 / P.EI, rel=1e-9)
    with pytest.raises(ValueError, match="tip_shear"):
        fm.fd_model(P, 10, tip_shear="element")


def test_flux_shear_closes_the_fd_energy_identity():
    """With the payload's force balance as the shear the discrete identity is exact up to the time
    quadrature (the node shear leaves the half cell's rho dx/2 l_tt(L) s: 7e-5 of W(0) on fd:20).
    """
    from test_simulate import energy_identity

    ctrl = BoundaryPD()
    r = simulate(fm.fd_model(P, 20, tip_shear="flux"), ctrl, 2.0, dt=1e-4)
    res, _W0, _ = energy_identity(r, ctrl)
    assert np.abs(res).max() < 2e-6
