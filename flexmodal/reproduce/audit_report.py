"""The Table 2 audit as a command (`flexmodal reproduce --audit`): search, confirm, write
audit.json, audit.md and the side-by-side figures (docs/reproduction.md §5).
"""

from __future__ import annotations

import math
import os
import time

from matplotlib.figure import Figure

from flexmodal.io import atomic_savefig, write_json, write_text
from flexmodal.params import PAPER, Manipulator, check_bool, check_count, check_manipulator, check_positive
from flexmodal.reproduce.audit import (
    AUDIT_METRICS,
    DISTURBANCE_FORMS,
    SHAPES,
    STEP_READING,
    Reading,
    claims,
    evaluate,
    search,
)
from flexmodal.reproduce.runs import CONTROLLERS, PAPER_TABLE2, fmt_value
from flexmodal.specs import build_model

__all__ = ["FULL_AUDIT", "QUICK_AUDIT", "AuditFailed", "run_audit"]

#: Search settings: the model searched on, the model the best readings are confirmed on, the
#: output step of the searched runs, and differential evolution's size.
FULL_AUDIT = {
    "search_model": "galerkin:4",
    "confirm_model": "fd:100/node",
    "dt": 1e-2,
    "maxiter": 3,
    "popsize": 4,
    "shapes": SHAPES,
    "disturbances": DISTURBANCE_FORMS,
}
QUICK_AUDIT = {
    "search_model": "amm:2",
    "confirm_model": "fd:20/node",
    "dt": 2e-2,
    "maxiter": 1,
    "popsize": 2,
    "shapes": ("step", "quintic"),
    "disturbances": ("constant",),
    "t_final": 8.0,
}

_PANELS = (
    ("fig3", "theta", "hub angle θ [rad]"),
    ("fig4", "p1_hat", "hub disturbance estimate p̂1 [N·m]"),
    ("fig5", "yL", "tip deflection y(L) [m]"),
    ("fig6", "yL_t", "deformation rate y_t(L) [m/s]"),
    ("fig7", "tau", "hub torque τ [N·m]"),
)


def _figures(out: str, readings: dict, runs: dict) -> list:
    """One figure per paper figure: the step reading left, the best reading right, three laws each."""
    names = []
    for tag, sig, label in _PANELS:
        fig = Figure(figsize=(12, 4.2), layout="constrained")
        axes = fig.subplots(1, 2)
        for ax, (key, reading) in zip(axes, readings.items(), strict=True):
            for law in CONTROLLERS:
                r = runs[key][law]
                if sig in r:
                    ax.plot(r.t, r[sig], label=PAPER_TABLE2[law]["label"], lw=1.4)
            if sig == "theta":
                th_d = reading.reference()(runs[key][CONTROLLERS[0]].t)[0]
                ax.plot(runs[key][CONTROLLERS[0]].t, th_d, color="0.4", ls=":", lw=1.5, label="θd(t)")
            ax.set_title(f"{key}: {reading.reference().describe()}, {reading.disturbance} disturbance", fontsize=9)
            ax.set_xlabel("t [s]")
            ax.grid(True, alpha=0.3)
        for ax in axes:
            ax.set_ylabel(label)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{tag.replace('fig', 'Fig. ')} — step reading against the best-supported reading")
        name = f"audit_{tag}.png"
        atomic_savefig(fig, os.path.join(out, name), dpi=100)
        names.append(name)
    return names


def _markdown(summary: dict) -> str:
    best, step = summary["best"], summary["step"]
    lines = [
        "# Table 2 audit",
        "",
        f"Searched on `{summary['search_model']}`, confirmed on `{summary['confirm_model']}`, "
        f"t = {summary['t_final']:g} s; {summary['evaluations']} evaluations in {summary['seconds']:.0f} s.",
        "",
        "Distance d = mean squared log-ratio to Table 2's 12 numbers (d = 1: a factor e in every number).",
        "",
        "| search (shape, disturbance) | d on the search model | reading |",
        "|---|---|---|",
    ]
    for s in summary["searches"]:
        r = s["reading"]
        if s["all_failed"]:
            lines.append(f"| {s['shape']}, {s['disturbance']} | – | every evaluation failed: {s['first_error']} |")
            continue
        lines.append(
            f"| {s['shape']}, {s['disturbance']} | {s['distance']:.3f} | "
            + ", ".join(f"{k} = {fmt_value(v)}" for k, v in r.items() if k not in ("shape", "disturbance"))
            + (f" ({s['failed']} of {s['evaluations']} evaluations failed)" if s["failed"] else "")
            + " |"
        )
    lines += [
        "",
        "| reading | d (confirmed) | response-time definition |",
        "|---|---|---|",
        f"| step (today's) | {step['distance']:.3f} | {step['definition']} |",
        f"| best | {best['distance']:.3f} | {best['definition']} |",
        "",
        "| law | quantity | paper | step reading | best reading |",
        "|---|---|---|---|---|",
    ]
    for law in CONTROLLERS:
        for m in AUDIT_METRICS:
            key = best["definition"] if m == "response_time" else m
            skey = step["definition"] if m == "response_time" else m
            lines.append(
                f"| {law} | {m} | {PAPER_TABLE2[law][m]:.4g} | {fmt_value(step['rows'][law][skey])} | "
                f"{fmt_value(best['rows'][law][key])} |"
            )
    lines += ["", "| claim | step reading | best reading |", "|---|---|---|"]
    for c in ("response_time_ranking", "at_least_30pct_faster", "order_of_magnitude_smaller_deformation_rate"):
        lines.append(f"| {c} | {step['claims'][c]['holds']} | {best['claims'][c]['holds']} |")
    return "\n".join(lines) + "\n"


class AuditFailed(RuntimeError):
    """The audit has no reading to report: every evaluation of the search failed, or a
    confirmation run did; the message says which and why.
    """


def _check_t_final(t_final, dt: float) -> float:
    t_final = check_positive("t_final", t_final)
    n = round(t_final / dt)
    if n < 1 or not math.isclose(n * dt, t_final, rel_tol=1e-9):
        raise ValueError(f"t_final = {t_final:g} s must be a whole number (>= 1) of the audit's search steps {dt:g} s")
    return t_final


def run_audit(
    out="results/audit",
    quick=False,
    workers=2,
    p: Manipulator = PAPER,
    t_final=None,
    seed=0,
    progress=print,
    settings=None,
) -> dict:
    """Search the paper's unknowns, confirm the best reading and the step reading on the confirmation
    model, and write audit.json, audit.md and audit_fig3..7.png to ``out``; returns the summary.

    ``t_final`` [s] is the length of every searched and confirmation run (default 20 s, 8 s with
    ``quick``), a whole number of the search's output steps (10 ms, 20 ms with ``quick``). Raises
    :class:`AuditFailed` when every evaluation of the search failed or a confirmation run fails.
    """
    quick = check_bool("quick", quick)
    p = check_manipulator(p)
    cfg = dict(QUICK_AUDIT if quick else FULL_AUDIT)
    cfg.update(settings or {})
    t_final = _check_t_final(t_final if t_final is not None else cfg.get("t_final", 20.0), cfg["dt"])
    workers = check_count("workers", workers, 1)
    confirm = build_model(cfg["confirm_model"], p)  # validate both specs before the first run
    build_model(cfg["search_model"], p)
    say = progress or (lambda *a: None)
    t0 = time.perf_counter()
    searches = []

    def one(shape, dist):
        say(f"audit: searching {shape} reference, {dist} disturbance on {cfg['search_model']} ...")
        s = search(
            shape, dist, cfg["search_model"], t_final, cfg["dt"], cfg["maxiter"], cfg["popsize"], seed, workers, p
        )
        if s["all_failed"]:
            say(f"  every one of its {s['evaluations']} evaluations failed: {s['first_error']}")
        else:
            say(f"  best d = {s['distance']:.3f} after {s['evaluations']} evaluations ({s['seconds']:.1f} s)")
        searches.append(s)

    def best_of(ss):
        done = [s for s in ss if not s["all_failed"]]
        return min(done, key=lambda s: s["distance"]) if done else None

    # every shape with the first disturbance form, then the best shape with the others
    first, *others = cfg["disturbances"]
    for shape in cfg["shapes"]:
        one(shape, first)
    top = best_of(searches)
    if top is None:
        n = sum(s["evaluations"] for s in searches)
        raise AuditFailed(
            f"every one of the {n} evaluations on {cfg['search_model']} failed, so no reading can be reported; "
            f"the first error: {searches[0]['first_error']}"
        )
    for dist in others:
        one(top["shape"], dist)
    top = best_of(searches)
    best_reading = Reading(**top["reading"])
    say(f"audit: confirming the best reading and the step reading on {confirm.name} ...")
    confirmed, runs = {}, {}
    for key, reading in (("step", STEP_READING), ("best", best_reading)):
        ev = evaluate(reading, cfg["confirm_model"], t_final, 5e-4, p, keep_runs=True)
        if "error" in ev:
            raise AuditFailed(f"the {key} reading failed on the confirmation model {confirm.name}: {ev['error']}")
        runs[key] = ev.pop("runs")
        ev["claims"] = claims(ev["rows"], ev["definition"])
        confirmed[key] = ev
    os.makedirs(out, exist_ok=True)
    figs = _figures(out, {"step": STEP_READING, "best": best_reading}, runs)
    summary = {
        "search_model": cfg["search_model"],
        "confirm_model": confirm.name,
        "t_final": t_final,
        "settings": {k: v for k, v in cfg.items() if k not in ("shapes", "disturbances")},
        "searches": searches,
        "step": confirmed["step"],
        "best": confirmed["best"],
        "evaluations": int(sum(s["evaluations"] for s in searches)),
        "failed_evaluations": int(sum(s["failed"] for s in searches)),
        "seconds": time.perf_counter() - t0,
        "figures": figs,
        "paper": {law: {m: PAPER_TABLE2[law][m] for m in AUDIT_METRICS} for law in CONTROLLERS},
    }
    write_json(os.path.join(out, "audit.json"), summary)
    write_text(os.path.join(out, "audit.md"), _markdown(summary))
    say(f"audit: done in {summary['seconds']:.0f} s: {out}/audit.md, audit.json, {len(figs)} figures")
    return summary
