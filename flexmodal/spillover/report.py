"""The spillover study as a whole: every table and figure of docs/spillover.md, written to a folder."""

from __future__ import annotations

import os

import numpy as np

from flexmodal.analysis.linearize import closed_loop_poles
from flexmodal.controllers.observer import design_lqg
from flexmodal.io import atomic_savefig, check_out_dir, write_json, write_table
from flexmodal.lyapunov import best_decay
from flexmodal.params import PAPER, Manipulator, check_bool, check_count, check_manipulator, check_positive
from flexmodal.specs import build_model
from flexmodal.spillover.figures import closed_loop_map, decay_plot, spillover_margin_plot
from flexmodal.spillover.analysis import BOUNDARY_LAWS, boundary_law_table, decay_table, study

__all__ = ["run_study", "FULL", "QUICK"]


FULL = {
    "designs": ["amm:1", "amm:2", "amm:3", "amm:4", "galerkin:1", "galerkin:2", "galerkin:3", "galerkin:4"],
    "truth": "fem:40",
    "laws_on": ["fd:20", "fd:100", "fem:20", "fem:40", "fem:20/element", "amm:2", "amm:4", "galerkin:4", "galerkin:8",
                "balanced:12"],
    "decay": ["pde", "fd:10", "fd:20", "fd:40", "fd:80", "fd:160", "fem:10", "fem:20", "fem:40", "fem:80", "fem:160",
              "fem:4/element", "fem:8/element", "fem:16/element", "fem:32/element", "amm:1", "amm:2", "amm:4", "amm:8",
              "galerkin:1", "galerkin:2", "galerkin:4", "galerkin:8", "galerkin:16"],
    "maps": ("fd:100", ["amm:4", "galerkin:6"]),
}
QUICK = {
    "designs": ["amm:1", "amm:2", "galerkin:2"],
    "truth": "fem:20",
    "laws_on": ["fd:20", "fem:8", "fem:8/element", "amm:2", "galerkin:4"],
    "decay": ["pde", "fd:10", "fd:20", "fd:40", "fem:4", "fem:8", "fem:16", "fem:4/element", "fem:8/element", "amm:1", "amm:2",
              "amm:4", "galerkin:2", "galerkin:4", "galerkin:8"],
    "maps": ("fd:40", ["amm:4", "galerkin:6"]),
}


def run_study(out="results/spillover", designs=None, truth=None, quick=False, workers=None, scheduler=None,
              p: Manipulator = PAPER, sensor_noise=1e-4, progress=print) -> dict:
    """Run the spillover study and write tables and figures to ``out``; returns a summary."""
    # every argument checked before the first design (docs/architecture.md)
    cfg = dict(QUICK if check_bool("quick", quick) else FULL)
    p = check_manipulator(p)
    workers = None if workers is None else check_count("workers", workers, 1)
    check_positive("sensor_noise", sensor_noise)
    check_out_dir(out, "out")
    designs = list(designs or cfg["designs"])
    truth_spec = truth or cfg["truth"]
    for spec in designs + [truth_spec]:
        build_model(spec, p)
    os.makedirs(out, exist_ok=True)
    say = progress or (lambda *a: None)
    truth_model = build_model(truth_spec, p)
    say(f"[1/4] observer-based designs on {', '.join(designs)}, closed on {truth_model.name}")
    recs = []
    for spec in designs:
        dm = build_model(spec, p)
        r = study(dm, truth_model, sensor_noise=sensor_noise).records[0]
        r["design_family"] = spec.split(":")[0]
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
        laws, title="the paper's boundary laws: design model (dashed) against truth model (solid)")
    figs["decay_vs_grid.png"] = decay_plot(dec, certified=lam_c)
    full_spec, reduced = cfg["maps"]
    full = build_model(full_spec, p)
    red = [build_model(s, p) for s in reduced]
    for law in ("BoundaryPD", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN"):
        poles = {m.name: closed_loop_poles(m, BOUNDARY_LAWS[law]()) for m in [full] + red}
        figs[f"eig_map_{law}.png"] = closed_loop_map(poles, title=f"{law}: closed-loop eigenvalues, full vs reduced")
    spill = next((r for r in recs if r["stable_on_design"] and not r["stable_on_truth"]), None)
    if spill is not None:
        dm = build_model(spill["design"].split("/")[0], p)
        ctrl = design_lqg(dm, sensor_noise=sensor_noise)
        poles = {dm.name: closed_loop_poles(dm, ctrl), truth_model.name: np.array([complex(*z) for z in spill["poles_truth"]])}
        figs["eig_map_LQG.png"] = closed_loop_map(poles, title=f"LQG designed on {dm.name} (tau -> l(L)), "
                                                  f"closed on its model and on {truth_model.name}", zoom=(-4, 0.2, 0, 450))
    for name, fig in figs.items():
        atomic_savefig(fig, os.path.join(out, name))
    summary = {
        "out": out, "truth": truth_model.name, "certified_decay_rate": lam_c,
        "spillover_cases": [(r["design"], r["max_real_design"], r["max_real_truth"]) for r in recs
                            if r["stable_on_design"] and not r["stable_on_truth"]],
        "unstable_laws": sorted({(r["model"], r["controller"]) for r in law_tab if not r["stable"]}),
        "figures": sorted(figs),
    }
    return summary


