"""Spillover studies, closed-loop linearization, parallel sweeps (docs/spillover.md)."""

import json
import os
import time

import numpy as np
import pytest

import flexmodal as fm
from flexmodal import spillover as sp
from flexmodal.analysis.linearize import closed_loop_poles
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF
from flexmodal.controllers.observer import design_lqg
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.io import write_table
from flexmodal.spillover import analysis as sp_study
from flexmodal.sweep import run_sweep

P = fm.PAPER


def test_lqg_on_two_modes_is_stable_on_its_model_and_unstable_on_the_truth():
    from flexmodal.reductions.assumed import assumed_modes

    rec = sp.study(assumed_modes(P, 2), fm.fem_model(P, 20), sensor_noise=1e-4).records[0]
    assert rec["stable_on_design"] and rec["max_real_design"] < -0.1
    assert not rec["stable_on_truth"] and rec["max_real_truth"] > 1e-2  # measured 0.039
    # the destabilized pole is the first residual mode (the second elastic mode, ~63 rad/s)
    worst = max(rec["residual"], key=lambda r: r["real_part"])
    assert worst["mode"] == 3 or worst["real_part"] > 0
    assert all(r["B_norm"] > 0 and r["C_norm"] > 0 for r in rec["residual"])


def test_linear_law_poles_equal_eigenvalues_assembled_from_statespace():
    model = fm.fd_model(P, 20, tip_shear="node")
    law = BoundaryPD(60, 30, 20)
    ss = model.statespace()
    A, B, C, D = (np.asarray(m) for m in (ss.A, ss.B, ss.C, ss.D))
    assert np.abs(D).max() == 0
    names = list(ss.output_labels)
    G = np.zeros((2, len(names)))
    for (u, s), g in law.gains(P).items():
        G[("tau", "F").index(u), names.index(s)] = g
    Acl = A + B[:, :2] @ G @ C
    ref = np.sort_complex(np.linalg.eigvals(Acl))
    got = np.sort_complex(closed_loop_poles(model, law))
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


def test_casadi_linearization_of_the_rbf_law_matches_finite_differences():
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), BoundaryPDRBF())
    z = cl.equilibrium()
    z[cl.i_xi :] = np.linspace(-0.3, 0.4, cl.n_xi)  # nonzero weights: the nonlinear terms matter
    z[0] += 0.05
    J = cl.jacobian(z)
    n = len(z)
    Jfd = np.empty_like(J)
    for i in range(n):
        h = 1e-6 * max(1.0, abs(z[i]))
        e = np.zeros(n)
        e[i] = h
        Jfd[:, i] = (cl.rhs(z + e, (0.0, 0.0)) - cl.rhs(z - e, (0.0, 0.0))) / (2 * h)
    assert np.abs(J - Jfd).max() <= 1e-6 * np.abs(J).max()


def test_boundary_laws_stable_on_flux_fem_unstable_on_element_shear():
    rows = {
        (r["spec"], r["controller"]): r
        for r in sp.boundary_law_table(["fem:8", "fem:8/element"], laws=("BoundaryPD", "JointPD"))
    }
    assert rows[("fem:8", "BoundaryPD")]["stable"]
    assert rows[("fem:8", "BoundaryPD")]["max_real"] == pytest.approx(-1.732, abs=2e-3)
    assert not rows[("fem:8/element", "BoundaryPD")]["stable"]
    assert rows[("fem:8/element", "JointPD")]["stable"]  # the hub-only law does not read the shear


def test_decay_rate_of_fd_grids_shrinks_as_the_grid_is_refined():
    recs = [r for r in sp.decay_table(["fd:10/node", "fd:20/node", "fd:40/node"]) if r["tip_rate_term"]]
    rates = [r["slowest_decay"] for r in sorted(recs, key=lambda r: r["n"])]
    assert all(x > 0 for x in rates)
    assert rates[0] > rates[1] > rates[2]


def test_decay_table_puts_the_pde_beside_the_grids():
    recs = {(r["spec"], r["tip_rate_term"]): r for r in sp.decay_table(["pde", "fd:20/node", "fem:10"])}
    pde, pde0 = recs[("pde", True)], recs[("pde", False)]
    # with the m-term: the PDE is uniformly stable, its slowest pole is the physical one the grids agree on
    for g in ("fd:20/node", "fem:10"):
        assert abs(recs[(g, True)]["slowest_physical_decay"] - pde["slowest_decay"]) < 5e-3
    assert pde["high_frequency_decay"] > 20.0 and pde["slowest_decay"] > 1.7
    # fd:20's top octave already decays slower than the PDE at every frequency: the grid's loss
    assert recs[("fd:20/node", True)]["high_frequency_decay"] < 0.7 * pde["slowest_decay"]
    # without it the PDE's branch reaches the axis: abscissa 0 although its lowest poles decay at ~1.74
    assert pde0["slowest_decay"] == 0.0 and pde0["high_frequency_decay"] == 0.0
    assert pde0["slowest_physical_decay"] > 1.7


def test_top_decay_ignores_real_poles():
    assert sp_study.top_decay(np.array([-1e6, -2.0 + 100j, -2.0 - 100j, -0.5 + 40j, -9.0 + 1j])) == 2.0


def test_parallel_sweep_gives_the_serial_table():
    kps, kds = [20.0, 60.0, 120.0], [5.0, 30.0]
    serial = sp.gain_sweep("fem:4", kps, kds)
    parallel = sp.gain_sweep("fem:4", kps, kds, workers=2)
    assert serial == parallel


def test_dask_sweep_matches_serial():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            got = run_sweep(sp_study._gain_point, [("fem:4", 60.0, 30.0, 20.0, P.to_dict())], scheduler=client)
    assert got == [sp_study._gain_point(("fem:4", 60.0, 30.0, 20.0, P.to_dict()))]


def test_tables_are_written_whole(tmp_path):
    recs = [{"a": 1, "b": 2.5, "c": "x", "poles": [[0, 1]]}, {"a": 2, "b": -1.0, "c": "y", "poles": []}]
    csv_path, json_path = write_table(recs, str(tmp_path / "t"))
    assert open(csv_path).read().splitlines()[0] == "a,b,c"
    assert json.load(open(json_path)) == recs
    assert not list(tmp_path.glob("*.tmp"))


def test_cli_quick_writes_every_file(tmp_path):
    from flexmodal.cli import main

    assert main(["spillover", "--quick", "--out", str(tmp_path)]) == 0
    recs = json.load(open(tmp_path / "spillover.json"))
    keys = {
        "design",
        "n_design",
        "truth",
        "controller",
        "stable_on_design",
        "stable_on_truth",
        "max_real_design",
        "max_real_truth",
    }
    assert recs and all(keys <= set(r) for r in recs)
    assert any(r["stable_on_design"] and not r["stable_on_truth"] for r in recs)
    for f in ("spillover_margin.png", "decay_vs_grid.png", "eig_map_BoundaryPD.png", "boundary_laws.csv", "decay.json"):
        assert (tmp_path / f).stat().st_size > 0


def test_lqg_spillover_is_the_pdes_own():
    """amm:1's LQG design closed on the PDE itself: the residual couplings from the exact modes agree
    with fem:40's mass-normalized modes, and the mode-2 instability is there on the PDE too.
    """
    pde, fem = fm.pde_model(P), fm.fem_model(P, 40)
    rp, rf = sp.residual_couplings(pde, 1), sp.residual_couplings(fem, 1)
    for a, b in zip(rp, rf, strict=True):
        assert a["mode"] == b["mode"]
        np.testing.assert_allclose(
            [a["omega"], a["B_norm"], a["C_norm"]], [b["omega"], b["B_norm"], b["C_norm"]], rtol=1e-4
        )
    rec = sp.study(fm.assumed_modes(P, 1), pde).records[0]
    assert rec["stable_on_design"] and not rec["stable_on_truth"]
    ref = sp.study(fm.assumed_modes(P, 1), fem).records[0]["max_real_truth"]
    assert abs(rec["max_real_truth"] - ref) < 1e-5 * abs(ref) + 1e-8 and rec["max_real_truth"] > 0.05
    assert rec["truth_high_frequency_limit"] == 0.0  # a hub-only law: the branch tends to the axis
    assert len(rec["poles_truth"]) == sp_study.TRUTH_POLES + len(rec["poles_design"])


def test_pde_cannot_be_simulated_and_says_so():
    from flexmodal.engine.run import simulate

    with pytest.raises(TypeError, match=r"the PDE itself .* no finite state"):
        simulate(fm.pde_model(P), BoundaryPD(), 0.1)
    with pytest.raises(TypeError, match=r"the PDE itself .* no finite state"):
        design_lqg(fm.pde_model(P))
    with pytest.raises(TypeError, match=r"design_models\[0\] is the PDE itself"):
        sp.study(fm.pde_model(P), fm.fem_model(P, 8))


def _slow_point(job):
    """A sweep point: 0 fails at once, the others take 0.4 s and leave a marker file."""
    i, folder = job
    if i == 0:
        raise ValueError("point 0 fails")
    time.sleep(0.4)
    open(os.path.join(folder, f"done-{i}"), "w").close()
    return i


def test_dask_sweep_cancels_the_points_not_started_when_one_fails(tmp_path):
    """One worker thread: after point 0 fails, at most the point already running finishes (without
    the cancellation all five would, 2 s later).
    """
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            with pytest.raises(ValueError, match="point 0 fails"):
                run_sweep(_slow_point, [(i, str(tmp_path)) for i in range(6)], scheduler=client)
            time.sleep(2.8)
    assert len(list(tmp_path.glob("done-*"))) <= 1
