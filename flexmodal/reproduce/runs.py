"""The paper reproduction: Figures 3-7 and Table 2 of Pei et al. (2021) on the full model and on
reduced models, side by side with the paper (docs/reproduction.md).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import dataclass, replace

import numpy as np

from flexmodal.controllers import build_controller
from flexmodal.disturbances import PRESETS
from flexmodal.engine.run import simulate
from flexmodal.io import (
    TEMP_PREFIX,
    atomic_write,
    check_out_dir,
    remove_temporaries,
    to_jsonable,
    write_json,
    write_text,
)
from flexmodal.params import PAPER, Manipulator, check_bool, check_choice, check_count, check_manipulator
from flexmodal.reference import parse_reference
from flexmodal.reproduce.figures import write_figures
from flexmodal.reproduce.report import (
    DEFAULT_REFERENCE,
    DT,
    FULL_T_FINAL,
    PAPER_TABLE2,
    PAPER_TABLE3,
    REFERENCE_TOL,
    TABLE2_METRICS,
    THETA_FINAL,
    ModelRun,
    Scenario,
    fmt_value,
    paper_findings,
    reference_end,
    table2_markdown,
    write_report,
)
from flexmodal.specs import build_model
from flexmodal.sweep import Interrupted, run_sweep

__all__ = [
    "CONTROLLERS",
    "DEFAULT_REFERENCE",
    "FULL_MODELS",
    "OTHER_MODELS",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "QUICK_MAX_T_FINAL",
    "QUICK_MODELS",
    "QUICK_SETTLE",
    "FindingsJob",
    "ModelRun",
    "RunJob",
    "Scenario",
    "faster_check",
    "fmt_value",
    "run",
    "scenario",
    "table2_rows",
]

CONTROLLERS = ("AdaptiveBoundary", "RBFNN", "BoundaryPDRBF")
#: The full model of each grid: finite differences with the literature's node-shear closure, on
#: purpose (it is the paper's grid; flexmodal's default ``fd:N`` is the flux closure).
FULL_MODELS = {"paper": "fd:100/node", "coarse": "fd:20/node"}
#: Models every law also runs on: the 10-segment grid on the explicit leapfrog, and three reductions.
OTHER_MODELS = (
    ModelRun("fd:10/node", "explicit", "explicit"),
    ModelRun("amm:2", "auto", "reduced"),
    ModelRun("amm:4", "auto", "reduced"),
    ModelRun("galerkin:6", "auto", "reduced"),
)
#: The models ``--quick`` keeps besides the full model (the explicit fd:10 run and the assumed-mode
#: models cost more than the rest of a quick run together).
QUICK_MODELS = ("galerkin:6",)
#: ``--quick`` without ``--t-final`` runs until the reference's end (:func:`reference_end`) plus
#: this long for the laws to settle [s], rounded up to a whole second, at most QUICK_MAX_T_FINAL.
QUICK_SETTLE = 6.0
QUICK_MAX_T_FINAL = 60.0


def _parse_reference(reference):
    try:
        return parse_reference(reference, THETA_FINAL)
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith("reference") else f"reference {reference!r}: {msg}") from None


def _check_t_final(t_final) -> float:
    if isinstance(t_final, bool) or not (isinstance(t_final, (int, float)) and math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"t_final must be a positive number of seconds, got {t_final!r}")
    n_steps = round(t_final / DT)
    if n_steps < 1 or not math.isclose(n_steps * DT, t_final, rel_tol=1e-9):
        raise ValueError(f"t_final = {t_final:g} s must be a whole number of steps dt = {DT:g} s")
    return float(t_final)


def scenario(grid=None, quick=False, reference="step", disturbance="constant", t_final=None, p=None) -> Scenario:
    """The reproduction's scenario, checked: what runs, how long, on which models.

    Parameters
    ----------
    grid : {"paper", "coarse"} or None
        Full model: ``"paper"`` is the paper's stated grid, FD with dx = 0.01 (``fd:100/node``),
        ``"coarse"`` FD with 20 segments (``fd:20/node``), both with the literature's node-shear
        closure (:data:`FULL_MODELS`); None: ``"coarse"`` with ``quick``, else ``"paper"``. Every
        law also runs on ``fd:10/node`` with the explicit leapfrog (stable at dt = 5e-4 there) and
        on amm:2, amm:4 and galerkin:6 (:data:`OTHER_MODELS`).
    quick : bool
        The coarse grid unless ``grid`` is given; of the other models only :data:`QUICK_MODELS`;
        unless ``t_final`` is given, runs until the reference's end plus :data:`QUICK_SETTLE` s,
        rounded up to a whole second (``Scenario.quick_changes`` says which of these applied).
    reference : str
        ``"step"``, ``"quintic:T"`` or ``"filtered:T"`` to 0.5 rad.
    disturbance : {"constant", "sinusoidal", "none"}
    t_final : float or None
        Simulated time [s], a whole number of steps dt = 5e-4 s; None: 20 s, or the quick length.
    p : Manipulator, optional
        With it every model is built (so a plant a model refuses fails here) and named.

    Returns
    -------
    Scenario
        Raises ValueError (TypeError for a non-bool ``quick``) naming the argument before any work.
    """
    quick = check_bool("quick", quick)
    grid_given = grid is not None
    grid = check_choice("grid", ("coarse" if quick else "paper") if grid is None else grid, tuple(FULL_MODELS))
    disturbance = check_choice("disturbance", disturbance, tuple(PRESETS))
    ref = _parse_reference(reference)
    changes = []
    if quick and not grid_given:
        changes.append(
            f"the full model is `{FULL_MODELS['coarse']}` (`--grid coarse`) instead of the paper's grid "
            f"`{FULL_MODELS['paper']}`"
        )
    if t_final is None and quick:
        end = reference_end(ref, QUICK_MAX_T_FINAL)
        if not end + QUICK_SETTLE <= QUICK_MAX_T_FINAL:
            raise ValueError(
                f"reference {reference!r} does not reach its set-point within {QUICK_MAX_T_FINAL - QUICK_SETTLE:g} s, "
                f"so --quick (the reference's end plus {QUICK_SETTLE:g} s, at most {QUICK_MAX_T_FINAL:g} s) cannot "
                "run it: give t_final"
            )
        t_final = float(math.ceil(end + QUICK_SETTLE))
        changes.append(
            f"t_final = {t_final:g} s instead of {FULL_T_FINAL:g} s: {QUICK_SETTLE:g} s for the laws to settle after "
            f"θd comes within {100 * REFERENCE_TOL:g} % of its set-point (at {end:.3g} s), rounded up to a whole "
            "second; the time averages (mean M, mean τ) are over this shorter run"
        )
    t_final = _check_t_final(FULL_T_FINAL if t_final is None else t_final)
    others: tuple = OTHER_MODELS
    if quick:
        dropped = [m for m in OTHER_MODELS if m.spec not in QUICK_MODELS]
        others = tuple(m for m in OTHER_MODELS if m.spec in QUICK_MODELS)
        changes.append(
            "besides the full model only "
            + ", ".join(f"`{m.spec}`" for m in others)
            + " runs (the default run also runs "
            + ", ".join(
                f"`{m.spec}`" + (" on the explicit leapfrog" if m.method == "explicit" else "") for m in dropped
            )
            + ")"
        )
    models = (ModelRun(FULL_MODELS[grid], "auto", "full"), *others)
    if p is not None:
        p = check_manipulator(p)
        built = [(m, build_model(m.spec, p)) for m in models]  # e.g. fd models refuse Im = 0: say so now
        models = tuple(replace(m, name=b.name, description=b.description) for m, b in built)
    horizon = min(max(t_final, QUICK_MAX_T_FINAL), 1e3)
    return Scenario(
        reference=reference,
        t_final=t_final,
        grid=grid,
        disturbance=disturbance,
        quick=quick,
        models=models,
        dt=DT,
        reference_end=reference_end(ref, horizon),
        quick_changes=tuple(changes),
    )


@dataclass(frozen=True)
class RunJob:
    """One (law, model) run of a reproduction, as a worker receives it (picklable).

    ``params`` is the plant as sorted (name, value) pairs; ``path`` the run's .npz file;
    ``siblings`` the files of every run of the same law (the worker that completes them draws the
    law's figures into ``out``).
    """

    controller: str
    model: ModelRun
    t_final: float
    dt: float
    reference: str
    disturbance: str
    params: tuple
    path: str
    out: str
    siblings: tuple

    def __call__(self) -> dict:
        """Run it, save the result to ``path`` and return its summary; the worker that finishes
        the law's last run also draws that law's figures (:func:`_figures_when_complete`).
        """
        t0 = time.perf_counter()
        model = build_model(self.model.spec, Manipulator(**dict(self.params)))
        head = {"controller": self.controller, "spec": self.model.spec, "model": model.name, "role": self.model.role}
        try:
            res = simulate(
                model,
                build_controller(self.controller),
                self.t_final,
                dt=self.dt,
                theta_d=parse_reference(self.reference, THETA_FINAL),
                disturbance=self.disturbance,
                method=self.model.method,
            )
        except Exception as exc:  # a diverging or refused run is a result to report, not a crash
            s = {**head, "method": self.model.method, "error": str(exc), "wall_time": time.perf_counter() - t0}
        else:
            res.save(self.path)
            rate = res["yL_t"]
            s = {
                **head,
                "method": res.meta["method"],
                "path": self.path,
                "metrics": res.metrics(),
                "details": {
                    "initial_torque": float(res["tau"][0]),
                    "t_max_deformation_rate": float(res.t[int(np.argmax(np.abs(rate)))]),
                },
                "wall_time": time.perf_counter() - t0,
                "folded": res.meta["folded_tip_rate"],
            }
        figs = _figures_when_complete(self.out, self.controller, self.path, self.siblings, s)
        return s if figs is None else {**s, "figures": figs}


@dataclass(frozen=True)
class FindingsJob:
    """The numbers of the report's "errors in the paper" (:func:`paper_findings`) as a job of the
    pool: its eigenvalue problems then run with a worker's single-threaded BLAS, beside the runs.
    """

    params: tuple

    def __call__(self) -> dict:
        return paper_findings(Manipulator(**dict(self.params)))


def _call(job):
    """The pool's function: run one job (:class:`RunJob` or :class:`FindingsJob`)."""
    return job()


def _marker(path, kind):
    d, name = os.path.split(path)
    return os.path.join(d, f"{TEMP_PREFIX}{kind}-{name}.json")


def _figures_when_complete(out, ctrl, path, siblings, summary):
    """Leave this run's summary next to its result; if every run of the law has left one, the first
    worker to claim the law (an exclusive lock file) draws its figures and returns their names.
    Markers and locks are temporaries of the output folder, removed at the end of the run.
    """
    atomic_write(_marker(path, "done"), lambda fh: json.dump(to_jsonable(summary), fh))
    if not all(os.path.exists(_marker(p, "done")) for p in siblings):
        return None
    try:
        os.close(
            os.open(_marker(os.path.join(os.path.dirname(path), ctrl), "figures"), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        )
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
            row.update({k: None for k in TABLE2_METRICS}, error=s["error"])
        else:
            m = s["metrics"]
            row.update(
                response_time=m["response_time"],
                max_deformation_rate=m["max_deformation_rate"],
                mean_M=m["mean_F"],
                mean_tau=m["mean_tau"],
                peak_tip_deflection=m["peak_tip_deflection"],
                final_error=m["final_error"],
            )
        row["paper"] = {k: paper[k] for k in TABLE2_METRICS}
        row["rel_diff"] = {k: _rel(row.get(k), paper[k]) for k in TABLE2_METRICS}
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
            out.append(
                {
                    "model": model,
                    "against": other,
                    "proposed": prop,
                    "other": o,
                    "at_least_30pct_faster": bool(prop <= 0.7 * o) if both else None,
                    "reduction": 1 - prop / o if both and o > 0 else None,
                }
            )
    return out


def _file_name(ctrl: str, spec: str) -> str:
    return f"{ctrl}__{spec.replace(':', '-').replace('/', '-')}.npz"


def run(
    out="results",
    grid=None,
    disturbance="constant",
    t_final=None,
    quick=False,
    workers=2,
    p: Manipulator = PAPER,
    progress=True,
    reference="step",
) -> dict:
    """Run the reproduction and write every file to ``out``; returns the summary.

    Parameters
    ----------
    out : str
        Output folder (created).
    grid, disturbance, t_final, quick, reference
        The scenario (:func:`scenario`): grid None is the paper's (``"coarse"`` with ``quick``);
        t_final None is 20 s (with ``quick``: the reference's end plus 6 s); ``reference`` is
        ``"step"`` here and :data:`DEFAULT_REFERENCE` for ``flexmodal reproduce``.
    workers : int
        Processes for the runs (spawned with single-threaded BLAS).
    p : Manipulator
    progress : bool
        Progress lines on stderr.

    Returns
    -------
    dict
        ``out``, ``scenario``, ``rows`` (Table 2), ``faster`` (the 30 % check), ``figures``,
        ``elapsed`` [s] and ``summaries`` (one per run; a failed run has ``"error"``).
    """
    # validate everything before the first run (docs/architecture.md, "Validation and interruption rules")
    p = check_manipulator(p)
    progress = check_bool("progress", progress)
    workers = check_count("workers", workers, 1)
    scn = scenario(grid, quick, reference, disturbance, t_final, p=p)
    check_out_dir(out, "out")
    for ctrl in CONTROLLERS:
        build_controller(ctrl)
    os.makedirs(os.path.join(out, "runs"), exist_ok=True)
    params = tuple(sorted(p.to_dict().items()))
    jobs = []
    for ctrl in CONTROLLERS:
        paths = tuple(os.path.join(out, "runs", _file_name(ctrl, m.spec)) for m in scn.models)
        for m, path in zip(scn.models, paths, strict=True):
            jobs.append(RunJob(ctrl, m, scn.t_final, scn.dt, scn.reference, scn.disturbance, params, path, out, paths))
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    say(
        f"flexmodal reproduce: {len(jobs)} runs ({len(CONTROLLERS)} controllers × {len(scn.models)} models), "
        f"t_final = {scn.t_final:g} s, dt = {scn.dt:g} s, reference {scn.reference!r}, disturbance "
        f"{scn.disturbance!r}, full model {scn.full.spec}{', quick' if scn.quick else ''}, {workers} worker(s)"
    )
    t0, started = time.perf_counter(), time.time()
    # the paper findings first, then law by law, the slow runs first: the worker that ends a law's
    # runs draws its figures while the other runs the next law's (_figures_when_complete)
    rank = {"full": 0, "explicit": 1}
    order = [0] + sorted(
        range(1, len(jobs) + 1),
        key=lambda i: (CONTROLLERS.index(jobs[i - 1].controller), rank.get(jobs[i - 1].model.role, 2)),
    )

    n_done = [0]

    def progress_line(k, i, s):
        if i > 0:  # point 0 is the findings
            n_done[0] += 1
            say(_progress_line(n_done[0], len(jobs), s, time.perf_counter() - t0))

    try:
        findings, *summaries = run_sweep(
            _call, [FindingsJob(params), *jobs], workers=workers, order=order, on_result=progress_line
        )
    except (Interrupted, KeyboardInterrupt):
        # the workers are stopped; a worker killed mid-write may leave a temporary: remove it
        for d in (os.path.join(out, "runs"), out):
            remove_temporaries(d, since=started)
        raise
    remove_temporaries(os.path.join(out, "runs"), since=started)  # the runs' markers and locks
    figs_by = {s["controller"]: s.pop("figures") for s in summaries if "figures" in s}
    rows = table2_rows(summaries)
    faster = faster_check([r for r in rows if r.get("response_time") is not None])
    write_json(
        os.path.join(out, "table2.json"),
        {
            "rows": rows,
            "faster_claim": faster,
            "paper": PAPER_TABLE2,
            "scenario": scn.to_dict(),
            "disturbance": scn.disturbance,
            "t_final": scn.t_final,
            "grid": scn.grid,
            "reference": scn.reference,
            "quick": scn.quick,
        },
    )
    write_text(os.path.join(out, "table2.md"), table2_markdown(rows, faster, scn))
    say("figures ...")
    for ctrl in CONTROLLERS:  # a law whose figures no worker drew (one worker, or a lost race)
        if ctrl not in figs_by:
            figs_by[ctrl] = write_figures(out, [s for s in summaries if s["controller"] == ctrl])
    figs = [n for ctrl in CONTROLLERS for n in figs_by[ctrl]]
    write_report(out, summaries, rows, faster, figs, p=p, scenario=scn, findings=findings)
    elapsed = time.perf_counter() - t0
    n_failed = sum("error" in s for s in summaries)
    say(
        f"done in {elapsed:.1f} s: {out}/report.md, table2.md, table2.json, {len(figs)} figures"
        + (f"; {n_failed} of {len(summaries)} runs failed (listed in report.md)" if n_failed else "")
    )
    return {
        "out": out,
        "scenario": scn,
        "rows": rows,
        "faster": faster,
        "figures": figs,
        "elapsed": elapsed,
        "summaries": summaries,
    }


def _progress_line(k, n, s, el):
    what = f"{s['controller']:>16} on {s['model']:<22} ({s['method']})"
    if "error" in s:
        return f"  [{k:2d}/{n}] {what}: FAILED: {s['error'][:120]}  [{el:6.1f} s]"
    m = s["metrics"]
    rt = m["response_time"]
    rt = f"{rt:.3g} s" if math.isfinite(rt) else "not settled"
    return (
        f"  [{k:2d}/{n}] {what}: response {rt}, final error {m['final_error']:+.2e} rad, "
        f"{s['wall_time']:.1f} s  [{el:6.1f} s]"
    )
