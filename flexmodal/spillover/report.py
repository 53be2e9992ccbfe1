"""The spillover study as a whole: every table and figure of docs/spillover.md, written to a folder."""

from __future__ import annotations

import os

import numpy as np

from flexmodal.analysis.linearize import closed_loop_poles
from flexmodal.controllers.observer import design_lqg
from flexmodal.io import atomic_savefig, check_out_dir, write_json, write_table
from flexmodal.lyapunov import best_decay
from flexmodal.params import (
    PAPER,
    Manipulator,
    check_bool,
    check_callable,
    check_count,
    check_manipulator,
    check_positive,
)
from flexmodal.specs import build_model, parse_spec
from flexmodal.spillover.analysis import BOUNDARY_LAWS, boundary_law_table, check_specs, decay_table, study
from flexmodal.spillover.figures import closed_loop_map, decay_plot, spillover_margin_plot

__all__ = ["FULL", "QUICK", "run_study"]


FULL = {
    "designs": ["amm:1", "amm:2", "amm:3", "amm:4", "galerkin:1", "galerkin:2", "galerkin:3", "galerkin:4"],
    "truth": "fem:40",
    "laws_on": [
        "fd:20/node",
        "fd:100/node",
        "fem:20",
        "fem:40",
        "fem:20/element",
        "amm:2",
        "amm:4",
        "galerkin:4",
        "galerkin:8",
        "balanced:12",
    ],
    "decay": [
        "pde",
        "fd:10/node",
        "fd:20/node",
        "fd:40/node",
        "fd:80/node",
        "fd:160/node",
        "fem:10",
        "fem:20",
        "fem:40",
        "fem:80",
        "fem:160",
        "fem:4/element",
        "fem:8/element",
        "fem:16/element",
        "fem:32/element",
        "amm:1",
        "amm:2",
        "amm:4",
        "amm:8",
        "galerkin:1",
        "galerkin:2",
        "galerkin:4",
        "galerkin:8",
        "galerkin:16",
    ],
    "maps": ("fd:100/node", ["amm:4", "galerkin:6"]),
}
QUICK = {
    "designs": ["amm:1", "amm:2", "galerkin:2"],
    "truth": "fem:20",
    "laws_on": ["fd:20/node", "fem:8", "fem:8/element", "amm:2", "galerkin:4"],
    "decay": [
        "pde",
        "fd:10/node",
        "fd:20/node",
        "fd:40/node",
        "fem:4",
        "fem:8",
        "fem:16",
        "fem:4/element",
        "fem:8/element",
        "amm:1",
        "amm:2",
        "amm:4",
        "galerkin:2",
        "galerkin:4",
        "galerkin:8",
    ],
    "maps": ("fd:40/node", ["amm:4", "galerkin:6"]),
}


def run_study(
    out="results/spillover",
    designs=None,
    truth=None,
    quick=False,
    workers=None,
    scheduler=None,
    p: Manipulator = PAPER,
    sensor_noise=1e-4,
    progress=print,
) -> dict:
    """Run the spillover study and write tables and figures to ``out``; returns a summary.

    Parameters
    ----------
    out : str
        Output folder (created; a file there is refused).
    designs : sequence of str, optional
        Design model specs (default: those of ``FULL`` or ``QUICK``); not ``pde`` (an LQG design
        needs a finite state space).
    truth : str, optional
        Truth model spec, ``pde`` included (default ``fem:40``, ``fem:20`` with ``quick``).
    quick : bool
        The small sets of ``QUICK``: smaller truth, fewer laws_on, decay and map models.
    workers, scheduler
        Local processes or a Dask scheduler for the sweeps (:func:`flexmodal.sweep.run_sweep`),
        not both.
    p : Manipulator
    sensor_noise : float
        Kalman sensor-noise intensity of the LQG designs, > 0.
    progress : callable or None
        Called with one line per stage.

    Raises
    ------
    TypeError, ValueError
        Before anything is built or written: a bad argument, an empty or malformed spec, a
        model that cannot be built for ``p`` (every model of the study is built once first).
    """
    # every argument checked before the first design (docs/architecture.md)
    cfg = dict(QUICK if check_bool("quick", quick) else FULL)
    p = check_manipulator(p)
    workers = None if workers is None else check_count("workers", workers, 1)
    if workers is not None and scheduler is not None:
        raise ValueError("give workers (local processes) or scheduler (a Dask cluster), not both")
    if isinstance(scheduler, str) and not scheduler.strip():
        raise ValueError("scheduler is empty: give a Dask scheduler address such as tcp://host:8786")
    check_positive("sensor_noise", sensor_noise)
    if progress is not None:
        check_callable("progress", progress, "a function of one line, or None")
    check_out_dir(out, "out")
    designs = cfg["designs"] if designs is None else check_specs("designs", designs)
    if truth is not None and not isinstance(truth, str):
        raise TypeError(f"truth must be one model spec string, got {type(truth).__name__}")
    (truth_spec,) = check_specs("truth", cfg["truth"] if truth is None else truth)
    if "pde" in designs:
        raise ValueError("designs: an LQG design needs a finite state space; 'pde' can be the truth only")
    full_spec, reduced = cfg["maps"]
    for spec in dict.fromkeys([*designs, truth_spec, *cfg["laws_on"], *cfg["decay"], full_spec, *reduced]):
        # balanced:N reduces fem:40 (about 5 s to balance): building its base checks p
        build_model("fem:40" if parse_spec(spec).kind == "balanced" else spec, p)
    os.makedirs(out, exist_ok=True)
    say = progress or (lambda *a: None)
    truth_model = build_model(truth_spec, p)
    say(f"[1/4] observer-based designs on {', '.join(designs)}, closed on {truth_model.name}")
    recs, design_spec = [], {}
    for spec in designs:
        dm = build_model(spec, p)
        r = study(dm, truth_model, sensor_noise=sensor_noise).records[0]
        r["design_family"] = spec.split(":")[0]
        design_spec[r["design"]] = spec
        recs.append(r)
    laws = []
    say(f"[2/4] boundary laws on {len(cfg['laws_on'])} models")
    law_tab = boundary_law_table(cfg["laws_on"], p=p, workers=workers, scheduler=scheduler)
    for spec in designs:  # the paper's boundary laws on the same design/truth pairs
        for law in ("BoundaryPD", "BoundaryPDRBF"):
            r = study(build_model(spec, p), truth_model, design=BOUNDARY_LAWS[law](), keep_poles=False).records[0]
            r["design_family"] = spec.split(":")[0]
            laws.append(r)
    say(f"[3/4] decay rate against discretization on {len(cfg['decay'])} models")
    dec = decay_table(cfg["decay"], p=p, workers=workers, scheduler=scheduler)
    lam_c = best_decay(p, 60, 30, 20, "corrected").decay_rate
    say("[4/4] figures")
    records = recs + laws
    write_json(os.path.join(out, "spillover.json"), records)
    write_table(law_tab, os.path.join(out, "boundary_laws"))
    write_table(dec, os.path.join(out, "decay"))
    figs = {}
    figs["spillover_margin.png"] = spillover_margin_plot(recs)
    figs["spillover_margin_boundary_laws.png"] = spillover_margin_plot(
        laws, title="the paper's boundary laws: design model (dashed) against truth model (solid)"
    )
    figs["decay_vs_grid.png"] = decay_plot(dec, certified=lam_c)
    full = build_model(full_spec, p)
    red = [build_model(s, p) for s in reduced]
    for law in ("BoundaryPD", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN"):
        poles = {m.name: closed_loop_poles(m, BOUNDARY_LAWS[law]()) for m in [full] + red}
        figs[f"eig_map_{law}.png"] = closed_loop_map(poles, title=f"{law}: closed-loop eigenvalues, full vs reduced")
    spill = next((r for r in recs if r["stable_on_design"] and not r["stable_on_truth"]), None)
    if spill is not None:
        dm = build_model(design_spec[spill["design"]], p)
        ctrl = design_lqg(dm, sensor_noise=sensor_noise)
        poles = {
            dm.name: closed_loop_poles(dm, ctrl),
            truth_model.name: np.array([complex(*z) for z in spill["poles_truth"]]),
        }
        figs["eig_map_LQG.png"] = closed_loop_map(
            poles,
            title=f"LQG designed on {dm.name} (tau -> l(L)), closed on its model and on {truth_model.name}",
            zoom=(-4, 0.2, 0, 450),
        )
    for name, fig in figs.items():
        atomic_savefig(fig, os.path.join(out, name))
    summary = {
        "out": out,
        "truth": truth_model.name,
        "certified_decay_rate": lam_c,
        "spillover_cases": [
            (r["design"], r["max_real_design"], r["max_real_truth"])
            for r in recs
            if r["stable_on_design"] and not r["stable_on_truth"]
        ],
        "unstable_laws": sorted({(r["model"], r["controller"]) for r in law_tab if not r["stable"]}),
        "figures": sorted(figs),
    }
    return summary
