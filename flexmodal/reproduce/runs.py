"""The paper reproduction: Figures 3-7 and Table 2 of Pei et al. (2021) on the full model and on
reduced models, side by side with the paper (docs/reproduction.md)."""

from __future__ import annotations

import json
import math
import os
import sys
import time


from flexmodal.io import TEMP_PREFIX, atomic_write, check_out_dir, remove_temporaries, to_jsonable, write_json, write_text
from flexmodal.reference import parse_reference
from flexmodal.params import PAPER, Manipulator, check_bool, check_choice, check_count, check_manipulator
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPDRBF
from flexmodal.sweep import Interrupted, run_sweep
from flexmodal.specs import build_model
from flexmodal.engine.run import simulate
from flexmodal.disturbances import as_disturbance
from flexmodal.reproduce.figures import write_figures
from flexmodal.reproduce.report import write_report

__all__ = ["PAPER_TABLE2", "PAPER_TABLE3", "CONTROLLERS", "scenario", "run", "table2_rows", "faster_check", "fmt_value"]

#: Table 2 of the paper (order of the paper's columns: [5] adaptive, [8] RBF, proposed). "mean M" is
#: the tip force, printed in N·m in the paper (a unit error: it is a force in N).
PAPER_TABLE2 = {
    "AdaptiveBoundary": {"label": "adaptive boundary control [5]", "response_time": 7.0,
                         "max_deformation_rate": -0.2132, "mean_M": 0.2964, "mean_tau": -0.3334},
    "RBFNN": {"label": "RBF NN control [8]", "response_time": 9.0, "max_deformation_rate": -0.1396,
              "mean_M": 0.7233, "mean_tau": -0.8040},
    "BoundaryPDRBF": {"label": "proposed: boundary PD + RBF compensator", "response_time": 6.0,
                      "max_deformation_rate": -0.0269, "mean_M": 0.3333, "mean_tau": -0.3750},
}
#: Table 3 (experiment vs simulation torque errors [N·m]: mean, std, max), for the report.
PAPER_TABLE3 = {"AdaptiveBoundary": (1.3190, 0.9203, 1.7620), "RBFNN": (6.6750, 8.5060, 20.930),
                "BoundaryPDRBF": (0.3008, 0.1604, 0.6644)}

CONTROLLERS = ("AdaptiveBoundary", "RBFNN", "BoundaryPDRBF")
_DT = 5e-4  # the paper's step [s]
_METRICS = ("response_time", "max_deformation_rate", "mean_M", "mean_tau")


def _controller(name):

    return {"AdaptiveBoundary": AdaptiveBoundary, "RBFNN": RBFNN, "BoundaryPDRBF": BoundaryPDRBF}[name]()


def scenario(grid="paper", quick=False):
    """Models of the reproduction: (spec, method, role) triples.

    ``grid="paper"``: the full model is the paper's stated grid, FD with dx = 0.01 (100 segments)
    at dt = 5e-4, run with the stiffly stable integrator; ``"coarse"``: FD with 20 segments. Both
    add the 10-segment grid run with the literature's explicit leapfrog, on which dt = 5e-4 is
    stable, and the reduced models amm:2, amm:4 and galerkin:6.
    """
    if grid not in ("paper", "coarse"):
        raise ValueError(f"grid must be 'paper' or 'coarse', got {grid!r}")
    full = "fd:100" if grid == "paper" and not quick else "fd:20"
    return [(full, "auto", "full"), ("fd:10", "explicit", "full (explicit)"), ("amm:2", "auto", "reduced"),
            ("amm:4", "auto", "reduced"), ("galerkin:6", "auto", "reduced")]


def _run_one(job):
    """Worker: one (controller, model) simulation, saved to disk; returns its summary. The worker
    that finishes a law's last run also draws that law's figures (:func:`_figures_when_complete`)."""

    ctrl_name, spec, method, t_final, disturbance, params, path, reference, out, siblings = job
    t0 = time.perf_counter()
    model = build_model(spec, Manipulator(**params))
    try:
        res = simulate(model, _controller(ctrl_name), t_final, dt=_DT, theta_d=parse_reference(reference, 0.5), disturbance=disturbance,
                       method=method)
    except Exception as exc:  # a diverging or refused run is a result to report, not a crash
        s = {"controller": ctrl_name, "spec": spec, "model": model.name, "method": method, "error": str(exc),
             "wall_time": time.perf_counter() - t0}
    else:
        res.save(path)
        s = {"controller": ctrl_name, "spec": spec, "model": model.name, "method": res.meta["method"], "path": path,
             "metrics": res.metrics(), "wall_time": time.perf_counter() - t0, "folded": res.meta["folded_tip_rate"]}
    figs = _figures_when_complete(out, ctrl_name, path, siblings, s)
    return s if figs is None else {**s, "figures": figs}


def _marker(path, kind):
    d, name = os.path.split(path)
    return os.path.join(d, f"{TEMP_PREFIX}{kind}-{name}.json")


def _figures_when_complete(out, ctrl, path, siblings, summary):
    """Leave this run's summary next to its result; if every run of the law has left one, the first
    worker to claim the law (an exclusive lock file) draws its figures and returns their names.
    Markers and locks are temporaries of the output folder, removed at the end of the run."""
    atomic_write(_marker(path, "done"), lambda fh: json.dump(to_jsonable(summary), fh))
    if not all(os.path.exists(_marker(p, "done")) for p in siblings):
        return None
    try:
        os.close(os.open(_marker(os.path.join(os.path.dirname(path), ctrl), "figures"),
                         os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return None
    done = []
    for p in siblings:
        with open(_marker(p, "done")) as fh:
            done.append(json.load(fh))
    return write_figures(out, done)


def _rel(a, b):
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0:
        return None
    return (a - b) / abs(b)


def table2_rows(summaries) -> list:
    """Rows of Table 2, one per (controller, model), with the paper's values and relative differences."""
    rows = []
    for s in summaries:
        paper = PAPER_TABLE2[s["controller"]]
        row = {"controller": s["controller"], "model": s["model"], "method": s["method"]}
        if "error" in s:
            row.update({k: None for k in _METRICS}, error=s["error"])
        else:
            m = s["metrics"]
            row.update(response_time=m["response_time"], max_deformation_rate=m["max_deformation_rate"],
                       mean_M=m["mean_F"], mean_tau=m["mean_tau"], peak_tip_deflection=m["peak_tip_deflection"],
                       final_error=m["final_error"])
        row["paper"] = {k: paper[k] for k in _METRICS}
        row["rel_diff"] = {k: _rel(row.get(k), paper[k]) for k in _METRICS}
        rows.append(row)
    return rows


def faster_check(rows) -> list:
    """The paper's claim: the proposed law responds at least 30 % faster than [5] and [8], per model."""
    out = []
    for model in dict.fromkeys(r["model"] for r in rows):
        rt = {r["controller"]: r["response_time"] for r in rows if r["model"] == model}
        prop = rt.get("BoundaryPDRBF")
        for other in ("AdaptiveBoundary", "RBFNN"):
            o = rt.get(other)
            both = prop is not None and o is not None and math.isfinite(o) and math.isfinite(prop)
            out.append({"model": model, "against": other, "proposed": prop, "other": o,
                        "at_least_30pct_faster": bool(prop <= 0.7 * o) if both else None,
                        "reduction": 1 - prop / o if both and o > 0 else None})
    return out


def fmt_value(v, nd=4) -> str:
    """A table entry: ``nd`` significant digits, "never" for a non-finite number, "–" for None."""
    if v is None:
        return "–"
    if isinstance(v, float) and not math.isfinite(v):
        return "never"
    return f"{v:.{nd}g}"


def _table2_md(rows, faster) -> str:
    lines = ["| controller | model | response time [s] | max deformation rate [m/s] | mean M (tip force) [N] | "
             "mean τ [N·m] | paper: t_r / rate / M / τ |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        p = r["paper"]
        lines.append(f"| {r['controller']} | {r['model']} | {fmt_value(r['response_time'])} | "
                     f"{fmt_value(r['max_deformation_rate'])} | {fmt_value(r['mean_M'])} | {fmt_value(r['mean_tau'])} | "
                     f"{p['response_time']:g} / {p['max_deformation_rate']:g} / {p['mean_M']:g} / {p['mean_tau']:g} |")
    lines += ["", "Relative difference from the paper ((ours − paper)/|paper|):", "",
              "| controller | model | response time | max deformation rate | mean M | mean τ |", "|---|---|---|---|---|---|"]
    for r in rows:
        d = r["rel_diff"]
        lines.append(f"| {r['controller']} | {r['model']} | " + " | ".join(
            ("–" if d[k] is None else f"{100 * d[k]:+.0f} %") for k in _METRICS) + " |")
    lines += ["", "The paper's claim \"at least 30 % faster\" (proposed response time ≤ 0.7 × the other's):", "",
              "| model | against | proposed [s] | other [s] | holds |", "|---|---|---|---|---|"]
    for f in faster:
        lines.append(f"| {f['model']} | {f['against']} | {fmt_value(f['proposed'])} | {fmt_value(f['other'])} | "
                     f"{'yes' if f['at_least_30pct_faster'] else ('no' if f['at_least_30pct_faster'] is False else '–')} |")
    return "\n".join(lines) + "\n"


def run(out="results", grid="paper", disturbance="constant", t_final=20.0, quick=False, workers=2,
        p: Manipulator = PAPER, progress=True, reference="step") -> dict:
    """Run the reproduction and write every file to ``out``; returns the summary.

    Parameters
    ----------
    out : str
        Output folder (created).
    grid : {"paper", "coarse"}
    disturbance : {"constant", "sinusoidal", "none"}
        Preset of flexmodal.disturbances (spec §8; both are guesses).
    t_final : float
        Simulated time [s].
    quick : bool
        Coarse full model and short runs.
    workers : int
        Processes for the runs (spawned with single-threaded BLAS).
    reference : str
        The hub reference to 0.5 rad: ``"step"``, ``"quintic:T"`` or ``"filtered:T"``
        (:func:`flexmodal.reference.parse_reference`; docs/reproduction.md §5 on which one the
        audit supports).
    """

    # validate everything before the first run (docs/architecture.md, "Validation and interruption rules")
    p = check_manipulator(p)
    grid = check_choice("grid", grid, ("paper", "coarse"))
    disturbance = check_choice("disturbance", disturbance, ("constant", "sinusoidal", "none"))
    as_disturbance(disturbance)
    quick = check_bool("quick", quick)
    progress = check_bool("progress", progress)
    workers = check_count("workers", workers, 1)
    parse_reference(reference, 0.5)
    if isinstance(t_final, bool) or not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive number of seconds, got {t_final!r}")
    n_steps = round(t_final / _DT)
    if n_steps < 1 or not math.isclose(n_steps * _DT, t_final, rel_tol=1e-9):
        raise ValueError(f"t_final = {t_final:g} s must be a whole number of steps dt = {_DT:g} s")
    check_out_dir(out, "out")
    for spec, _, _ in scenario(grid, quick):
        build_model(spec, p)  # e.g. fd models refuse Im = 0: say so now, not after the first runs
    for ctrl in CONTROLLERS:
        _controller(ctrl)
    os.makedirs(os.path.join(out, "runs"), exist_ok=True)
    jobs = []
    for ctrl in CONTROLLERS:
        paths = tuple(os.path.join(out, "runs", f"{ctrl}__{spec.replace(':', '-').replace('/', '-')}.npz")
                      for spec, _, _ in scenario(grid, quick))
        for (spec, method, _), path in zip(scenario(grid, quick), paths):
            jobs.append((ctrl, spec, method, float(t_final), disturbance, p.to_dict(), path, reference, out, paths))
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    say(f"flexmodal reproduce: {len(jobs)} runs ({len(CONTROLLERS)} controllers × {len(jobs) // len(CONTROLLERS)} "
        f"models), t_final = {t_final:g} s, dt = 5e-4 s, reference {reference!r}, disturbance {disturbance!r}, "
        f"{workers} worker(s)")
    t0, started = time.perf_counter(), time.time()
    # law by law, the slow runs first: the worker that ends a law's runs draws its figures while
    # the other runs the next law's (_figures_when_complete)
    n_models = len(scenario(grid, quick))
    full = scenario(grid, quick)[0][0]
    order = sorted(range(len(jobs)), key=lambda i: (i // n_models, 0 if jobs[i][1] == full else
                                                    1 if jobs[i][2] == "explicit" else 2))
    try:
        summaries = run_sweep(_run_one, jobs, workers=workers, order=order,
                              on_result=lambda k, i, s: say(_progress_line(k, len(jobs), s, time.perf_counter() - t0)))
    except (Interrupted, KeyboardInterrupt):
        # the workers are stopped; a worker killed mid-write may leave a temporary: remove it
        for d in (os.path.join(out, "runs"), out):
            remove_temporaries(d, since=started)
        raise
    remove_temporaries(os.path.join(out, "runs"), since=started)  # the runs' markers and locks
    figs_by = {s["controller"]: s.pop("figures") for s in summaries if "figures" in s}
    rows = table2_rows(summaries)
    faster = faster_check([r for r in rows if r.get("response_time") is not None])
    write_json(os.path.join(out, "table2.json"), {"rows": rows, "faster_claim": faster, "paper": PAPER_TABLE2,
                                                    "disturbance": disturbance, "t_final": t_final, "grid": grid,
                                                    "reference": reference})
    write_text(os.path.join(out, "table2.md"), _table2_md(rows, faster))
    say("figures ...")
    for ctrl in CONTROLLERS:  # a law whose figures no worker drew (one worker, or a lost race)
        if ctrl not in figs_by:
            figs_by[ctrl] = write_figures(out, [s for s in summaries if s["controller"] == ctrl])
    figs = [n for ctrl in CONTROLLERS for n in figs_by[ctrl]]

    write_report(out, summaries, rows, faster, figs, grid=grid, disturbance=disturbance, t_final=t_final, p=p,
                 reference=reference)
    elapsed = time.perf_counter() - t0
    say(f"done in {elapsed:.1f} s: {out}/report.md, table2.md, table2.json, {len(figs)} figures")
    return {"out": out, "rows": rows, "faster": faster, "figures": figs, "elapsed": elapsed, "summaries": summaries}


def _progress_line(k, n, s, el):
    what = f"{s['controller']:>16} on {s['model']:<22} ({s['method']})"
    if "error" in s:
        return f"  [{k:2d}/{n}] {what}: FAILED: {s['error'][:120]}  [{el:6.1f} s]"
    m = s["metrics"]
    rt = m["response_time"]
    rt = f"{rt:.3g} s" if math.isfinite(rt) else "not settled"
    return (f"  [{k:2d}/{n}] {what}: response {rt}, final error {m['final_error']:+.2e} rad, "
            f"{s['wall_time']:.1f} s  [{el:6.1f} s]")
