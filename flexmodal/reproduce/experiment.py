"""The paper's experiment (its §5, Fig. 9 and Table 3) as a scenario: ``flexmodal reproduce
--experiment`` (docs/reproduction.md §9).

The rig of the paper's §5 reads the encoder and sends the torque over a serial port. Here the
three laws of the reproduction run one cycle out to 0.5 rad and back through that loop
(:class:`flexmodal.Loop`: sampled, one sample of latency, a 20 000-count encoder, a torque limit,
rates from filtered backward differences) at T = 1 … 20 ms, on Table 1's beam undamped and with
Kelvin–Voigt damping; a diverging run is a result ("diverged at t = … s"), not an error. Beside
the runs: the ideal loop (the paper's simulation), the PDE's delay margins of each law
(``pde_model(p).delay_margin``) and the linearized sampled loop's growth rate
(:func:`flexmodal.analysis.sampled_poles`).

:func:`experiment_scenario` says what runs; :func:`run_experiment` runs it and writes report.md,
experiment.json and fig9_torque.png into the output folder, each atomically; the figure and
report.md are drawn and rendered by :mod:`flexmodal.reproduce.experiment_report`.
"""

from __future__ import annotations

import math
import os
import re
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

from flexmodal.analysis import sampled_poles
from flexmodal.controllers import build_controller
from flexmodal.engine.integrate import SimulationDiverged
from flexmodal.engine.result import SETTLING_BAND
from flexmodal.engine.run import simulate
from flexmodal.io import check_out_dir, write_json, write_text
from flexmodal.loop import Loop, encoder
from flexmodal.params import PAPER, Manipulator, check_bool, check_count, check_manipulator
from flexmodal.pde import pde_model
from flexmodal.reference import OutBack, parse_outback
from flexmodal.reproduce.experiment_report import fmt_ms, render_experiment_report, write_figure
from flexmodal.reproduce.report import PAPER_TABLE3
from flexmodal.reproduce.runs import CONTROLLERS
from flexmodal.specs import build_model
from flexmodal.sweep import run_sweep

__all__ = [
    "AMPLITUDE",
    "DAMPINGS",
    "DEFAULT_MOTION",
    "ENCODER_COUNTS",
    "FIGURE_DAMPING",
    "FIGURE_SAMPLE_TIMES",
    "HOLD",
    "IDEAL_DT",
    "LAWS",
    "LEG",
    "MAX_T_FINAL",
    "MODEL",
    "QUICK_DAMPINGS",
    "QUICK_FIGURE_SAMPLE_TIMES",
    "QUICK_SAMPLE_TIMES",
    "RATE_FILTER",
    "SAMPLE_TIMES",
    "SENSITIVITY_FILTERS",
    "SENSITIVITY_SAMPLE_TIMES",
    "SETTLE",
    "TORQUE_LIMIT",
    "VERDICTS",
    "ZOOM",
    "ExperimentJob",
    "ExperimentScenario",
    "collect",
    "experiment_scenario",
    "job_cost",
    "jobs_of",
    "run_experiment",
    "run_job",
    "verdict",
]

#: The three laws of the reproduction (docs/reproduction.md), and of the paper's Table 3.
LAWS = CONTROLLERS
#: The motion: 0 -> AMPLITUDE [rad] in LEG s, held HOLD s, back in LEG s (quintic legs), then
#: at least SETTLE s at rest; t_final is the motion's end plus SETTLE, rounded up to a second.
AMPLITUDE = 0.5
LEG = 6.6
HOLD = 3.0
SETTLE = 3.0
#: The longest run the experiment accepts [s] (a custom motion included).
MAX_T_FINAL = 60.0
#: Sample times [s] of the sweep (and of --quick); the latency is one sample.
SAMPLE_TIMES = (1e-3, 2e-3, 5e-3, 10e-3, 20e-3)
QUICK_SAMPLE_TIMES = (2e-3, 5e-3)
#: Kelvin-Voigt damping times c [s] (docs/model.md §3.1); --quick leaves out 1e-3.
DAMPINGS = (0.0, 1e-4, 1e-3)
QUICK_DAMPINGS = (0.0, 1e-4)
#: Encoder counts per revolution: the paper's 1592 pulses for "about 0.5 rad" are 20 005 per 2π.
ENCODER_COUNTS = 20000
#: Torque limit [N·m] of the servo (the paper states no rating; docs/reproduction.md §9).
TORQUE_LIMIT = 5.0
#: Time constant [s] of the first-order filter on every differenced rate (Loop rate_estimate).
RATE_FILTER = 2e-3
#: The model: cubic Hermite FE, 10 elements, force-balance tip shear (docs/reproduction.md §9).
MODEL = "fem:10"
#: Output step of the ideal runs (the paper's simulation) [s].
IDEAL_DT = 2e-2
#: The torque traces of fig9_torque.png: these sample times, at this damping.
FIGURE_SAMPLE_TIMES = (1e-3, 5e-3)
QUICK_FIGURE_SAMPLE_TIMES = (2e-3, 5e-3)
FIGURE_DAMPING = 1e-4
#: The right-hand panels of the figure: the first ZOOM seconds [s].
ZOOM = 1.0
#: The rate filter's sensitivity (default run only): these filters [s] at these T, at FIGURE_DAMPING.
SENSITIVITY_FILTERS = (2e-2,)
SENSITIVITY_SAMPLE_TIMES = (1e-3, 2e-3)
#: A finished run is "stable" if, over its last second, |θ − θd| <= BAND·A, |y(L)| <= BAND·A·L and
#: the torque sits at its limit on under SATURATED_FRACTION of the samples.
BAND = SETTLING_BAND
SATURATED_FRACTION = 0.01
VERDICTS = ("stable", "limit cycle", "runs away", "diverged", "error")


DEFAULT_MOTION = f"outback:{AMPLITUDE:g},{LEG:g},{HOLD:g},{LEG:g}"


@dataclass(frozen=True)
class ExperimentScenario:
    """What ``flexmodal reproduce --experiment`` runs (every field is stated in report.md).

    Attributes
    ----------
    motion : str
        The reference's string form, ``"outback:A,T_out,T_hold,T_back"``.
    t_final : float
        Simulated time [s]: the motion's end plus at least :data:`SETTLE`, a whole second.
    sample_times, dampings : tuple of float
        T [s] (latency = T) and Kelvin-Voigt c [s] of the sweep.
    sensitivity : tuple of (T, filter) pairs
        The extra runs on the rate filter (empty with ``quick``), at :data:`FIGURE_DAMPING`.
    ideal_dampings : tuple of float
        The dampings of the ideal runs (with ``quick`` only :data:`FIGURE_DAMPING`).
    quick : bool
    params : tuple
        The plant as sorted (name, value) pairs, its kelvin_voigt 0 (the sweep sets it).
    """

    motion: str
    t_final: float
    sample_times: tuple
    dampings: tuple
    sensitivity: tuple
    quick: bool
    params: tuple
    ideal_dampings: tuple = DAMPINGS
    laws: tuple = LAWS
    band: float = BAND
    saturated_fraction: float = SATURATED_FRACTION
    zoom: float = ZOOM
    default_motion: str = DEFAULT_MOTION
    model: str = MODEL
    encoder_counts: int = ENCODER_COUNTS
    torque_limit: float = TORQUE_LIMIT
    rate_filter: float = RATE_FILTER
    ideal_dt: float = IDEAL_DT
    figure_sample_times: tuple = FIGURE_SAMPLE_TIMES
    figure_damping: float = FIGURE_DAMPING

    def reference(self) -> OutBack:
        return parse_outback(self.motion)

    def plant(self, damping: float = 0.0) -> Manipulator:
        return Manipulator(**dict(self.params)).with_(kelvin_voigt=damping)

    def loop(self, T: float, rate_filter: float | None = None) -> Loop:
        """The serial-port loop at sample time T: latency T, encoder, torque limit, filtered rates."""
        tau_f = self.rate_filter if rate_filter is None else rate_filter
        return Loop(
            sample_time=T,
            delay=T,
            saturation={"tau": self.torque_limit},
            quantization={"theta": encoder(self.encoder_counts)},
            rate_estimate=("difference", tau_f),
        )

    def to_dict(self) -> dict:
        d = asdict(self)
        d["params"] = dict(self.params)
        d["reference"] = self.reference().describe()
        return d


def experiment_scenario(quick=False, reference=None, p: Manipulator = PAPER) -> ExperimentScenario:
    """The experiment's scenario, checked before any work.

    Parameters
    ----------
    quick : bool
        :data:`QUICK_SAMPLE_TIMES` and :data:`QUICK_DAMPINGS`, the ideal loop only at
        :data:`FIGURE_DAMPING`, no rate-filter sensitivity runs.
    reference : str, optional
        ``"outback:A,T_out,T_hold,T_back"``; default 0.5 rad out in 6.6 s, 3 s hold, back in 6.6 s.
    p : Manipulator
        The plant (Table 1 by default); its Kelvin-Voigt damping must be 0: the sweep sets it.
    """
    quick = check_bool("quick", quick)
    p = check_manipulator(p)
    if p.kelvin_voigt != 0:
        raise ValueError(
            f"the experiment sweeps the Kelvin-Voigt damping c over {', '.join(f'{c:g}' for c in DAMPINGS)} s itself: "
            f"give a plant with kelvin_voigt = 0 (got {p.kelvin_voigt:g} s)"
        )
    motion = DEFAULT_MOTION if reference is None else reference
    ref = parse_outback(motion)
    t_final = float(math.ceil(ref.settle_time + SETTLE - 1e-9))
    if t_final > MAX_T_FINAL:
        raise ValueError(
            f"reference {motion!r} ends at {ref.settle_time:g} s: with {SETTLE:g} s at rest after it the runs would "
            f"last {t_final:g} s, over the experiment's {MAX_T_FINAL:g} s"
        )
    return ExperimentScenario(
        motion=motion.strip(),
        t_final=t_final,
        sample_times=QUICK_SAMPLE_TIMES if quick else SAMPLE_TIMES,
        dampings=QUICK_DAMPINGS if quick else DAMPINGS,
        sensitivity=()
        if quick
        else tuple((T, f) for T in SENSITIVITY_SAMPLE_TIMES for f in SENSITIVITY_FILTERS if f != RATE_FILTER),
        quick=quick,
        params=tuple(sorted(p.to_dict().items())),
        figure_sample_times=QUICK_FIGURE_SAMPLE_TIMES if quick else FIGURE_SAMPLE_TIMES,
        ideal_dampings=(FIGURE_DAMPING,) if quick else DAMPINGS,
    )


# --- the runs --------------------------------------------------------------------------------------
_DIVERGED_AT = re.compile(r"diverged at t = ([0-9.eE+-]+) s")


def verdict(t, theta, theta_d, yL, tau, limit: float, amplitude: float, L: float) -> str:
    """The verdict "stable", "limit cycle" or "runs away" of a finished run, judged on its last second."""
    t = np.asarray(t)
    tail = t >= t[-1] - 1.0
    e = np.abs(np.asarray(theta) - np.asarray(theta_d))[tail].max()
    y = np.abs(np.asarray(yL))[tail].max()
    if not (e <= BAND * abs(amplitude) and y <= BAND * abs(amplitude) * L):
        return "runs away"
    at_limit = np.mean(np.abs(np.asarray(tau)[tail]) >= limit * (1 - 1e-12))
    return "limit cycle" if at_limit >= SATURATED_FRACTION else "stable"


def _response(t, theta, target, start, stop, band) -> float:
    """Time from ``start`` after which |θ − target| <= band holds until ``stop`` (inf if never)."""
    sel = (t >= start) & (t <= stop)
    ts, out = t[sel], np.abs(theta[sel] - target) > band
    if out[-1]:
        return math.inf
    return float(ts[np.flatnonzero(out)[-1] + 1] - start) if out.any() else 0.0


def _metrics(r, ref: OutBack, limit: float | None) -> dict:
    t, th, thd = r.t, r["theta"], r["theta_d"]
    band = BAND * abs(ref.amplitude)
    tau = r["tau"]
    m = {
        "peak_tau": float(np.abs(tau).max()),
        "peak_tip_deflection": float(np.abs(r["yL"]).max()),
        "max_tracking_error": float(np.abs(th - thd).max()),
        "response_out": _response(t, th, ref.amplitude, 0.0, ref.back_start, band),
        "response_back": _response(t, th, 0.0, ref.back_start, t[-1], band),
        "final_error": float(th[-1] - thd[-1]),
    }
    if limit is not None:
        m["saturated_fraction"] = float(np.mean(np.abs(tau) >= limit * (1 - 1e-12)))
    return m


@dataclass(frozen=True)
class ExperimentJob:
    """One piece of the experiment, as a worker receives it (picklable).

    ``kind`` is ``"loop"`` (a run through the loop at ``T`` with ``rate_filter``), ``"ideal"``
    (the ideal loop: the paper's simulation) or ``"margin"`` (the PDE's delay margin of the law).
    """

    kind: str
    law: str
    damping: float
    scenario: ExperimentScenario
    T: float = 0.0
    rate_filter: float = RATE_FILTER
    trace: bool = False

    def __call__(self) -> dict:
        t0 = time.perf_counter()
        head = {"kind": self.kind, "law": self.law, "damping": self.damping}
        try:
            out = getattr(self, "_" + self.kind)()
        except Exception as exc:  # a refused run is a result to report, not a crash of the command
            out = {"verdict": "error", "error": f"{type(exc).__name__}: {exc}"}
        return {**head, **out, "wall_time": time.perf_counter() - t0}

    def _model(self):
        return build_model(self.scenario.model, self.scenario.plant(self.damping))

    def _margin(self) -> dict:
        r = pde_model(self.scenario.plant(self.damping)).delay_margin(build_controller(self.law))
        return {"delay": float(r.delay), "omega": float(r.omega), "mechanism": str(r.mechanism)}

    def _ideal(self) -> dict:
        scn, ref = self.scenario, self.scenario.reference()
        r = simulate(self._model(), build_controller(self.law), scn.t_final, dt=scn.ideal_dt, theta_d=ref)
        return {"metrics": _metrics(r, ref, None), "t": r.t, "tau": r["tau"], "method": r.meta["method"]}

    def _loop(self) -> dict:
        scn, ref = self.scenario, self.scenario.reference()
        model, law = self._model(), build_controller(self.law)
        loop = scn.loop(self.T, self.rate_filter)
        p = scn.plant(self.damping)
        out: dict = {"T": self.T, "delay": loop.delay, "rate_filter": self.rate_filter}
        try:
            r = simulate(model, law, scn.t_final, dt=self.T, theta_d=ref, loop=loop)
        except SimulationDiverged as exc:
            msg = str(exc)
            got = _DIVERGED_AT.search(msg)
            t_div = float(got.group(1)) if got else None
            out.update(verdict="diverged", diverged_at=t_div, error=msg)
            if self.trace and t_div is not None:
                n = math.floor(t_div / self.T * (1 - 1e-9)) - 1  # the last samples before the divergence
                if n >= 2:
                    try:
                        r = simulate(model, law, n * self.T, dt=self.T, theta_d=ref, loop=loop)
                        out.update(t=r.t, tau=r["tau"], theta=r["theta"])
                    except SimulationDiverged:
                        pass
            return out
        try:
            lin = sampled_poles(
                model,
                law,
                self.T,
                delay=loop.delay,
                theta_d=ref.final,
                tip_rate="difference" if law.uses_tip_rate(p) else "measured",
            )
            zmax = float(np.abs(lin.eigenvalues).max())
            out["linear_growth"] = math.log(zmax) / self.T
        except ValueError as exc:
            out["linear_growth"] = None
            out["linear_error"] = str(exc)
        q = encoder(scn.encoder_counts)
        counts = r["theta_meas"] / q
        out.update(
            verdict=verdict(r.t, r["theta"], r["theta_d"], r["yL"], r["tau"], scn.torque_limit, ref.amplitude, p.L),
            metrics=_metrics(r, ref, scn.torque_limit),
            max_applied_tau=float(np.abs(r["tau"]).max()),
            max_commanded_tau=float(np.abs(r["tau_cmd"]).max()),
            encoder_residual=float(np.abs(counts - np.round(counts)).max()),
            t=r.t,
            tau=r["tau"],
            theta=r["theta"],
        )
        return out


def run_job(job):
    """Run one :class:`ExperimentJob` (the pool's function)."""
    return job()


def _torque_errors(loop_run: dict, ideal_run: dict) -> dict | None:
    """Mean, standard deviation and maximum of |τ_loop − τ_ideal| over the run (Table 3's numbers)."""
    if "tau" not in loop_run or "tau" not in ideal_run or loop_run.get("verdict") in ("diverged", "error"):
        return None
    d = np.abs(loop_run["tau"] - np.interp(loop_run["t"], ideal_run["t"], ideal_run["tau"]))
    return {"mean": float(d.mean()), "std": float(d.std()), "max": float(d.max())}


def jobs_of(scn: ExperimentScenario) -> list:
    """Every job of the scenario: per damping and law its PDE margin, its ideal loop, its loop runs."""
    jobs = []
    for c in scn.dampings:
        for law in LAWS:
            jobs.append(ExperimentJob("margin", law, c, scn))
            if c in scn.ideal_dampings:
                jobs.append(ExperimentJob("ideal", law, c, scn))
            for T in scn.sample_times:
                trace = c == scn.figure_damping and T in scn.figure_sample_times
                jobs.append(ExperimentJob("loop", law, c, scn, T=T, trace=trace))
    for law in LAWS:
        for T, f in scn.sensitivity:
            jobs.append(ExperimentJob("loop", law, scn.figure_damping, scn, T=T, rate_filter=f))
    return jobs


def job_cost(job: ExperimentJob) -> float:
    """A rough cost, to start the long jobs first."""
    if job.kind == "loop":
        return 1.0 / job.T
    return 300.0 if job.kind == "ideal" else 200.0 * (job.damping > 0)


def _strip(s: dict) -> dict:
    return {k: v for k, v in s.items() if k not in ("t", "tau", "theta")}


def collect(scn: ExperimentScenario, results: list) -> dict:
    """The numbers of experiment.json from the jobs' results (the signals dropped, the torque
    errors against the ideal loop computed, the stable sample times and Table 3's side gathered).
    """
    ideal = {(s["law"], s["damping"]): s for s in results if s["kind"] == "ideal"}
    runs = []
    for s in results:
        if s["kind"] != "loop":
            continue
        row = _strip(s)
        ide = ideal.get((s["law"], s["damping"]))
        row["torque_error"] = None if ide is None else _torque_errors(s, ide)
        runs.append(row)
    margins = [_strip(s) for s in results if s["kind"] == "margin"]
    main = [r for r in runs if r["rate_filter"] == scn.rate_filter]
    stable = {
        law: {
            f"{c:g}": [r["T"] for r in main if r["law"] == law and r["damping"] == c and r["verdict"] == "stable"]
            for c in scn.dampings
        }
        for law in LAWS
    }
    table3 = {
        law: {
            "paper": dict(zip(("mean", "std", "max"), PAPER_TABLE3[law], strict=True)),
            "ours": {
                fmt_ms(r["T"]): r["torque_error"] or {"verdict": r["verdict"]}
                for r in main
                if r["law"] == law and r["damping"] == scn.figure_damping
            },
        }
        for law in LAWS
    }
    return {
        "scenario": scn.to_dict(),
        "runs": runs,
        "ideal": [_strip(s) for s in ideal.values()],
        "margins": margins,
        "stable": stable,
        "table3": table3,
    }


def _progress(k, n, s, el) -> str:
    what = f"{s['kind']:>6} {s['law']:>16} c = {s['damping']:g} s"
    if s["kind"] == "loop":
        what += f", T = {fmt_ms(s['T'])} ms, filter {fmt_ms(s['rate_filter'])} ms"
        res = s["verdict"] + (f" at t = {s['diverged_at']:.3g} s" if s.get("diverged_at") is not None else "")
    elif s["kind"] == "margin":
        res = s.get("error") or f"delay margin {1e3 * s['delay']:.4g} ms"
    else:
        res = s.get("error") or f"peak τ {s['metrics']['peak_tau']:.3g} N·m"
    return f"  [{k:2d}/{n}] {what}: {res[:110]}  ({s['wall_time']:.1f} s) [{el:6.1f} s]"


def run_experiment(out, quick=False, workers=2, p: Manipulator = PAPER, reference=None, progress=True) -> dict:
    """Run the experiment scenario and write report.md, experiment.json and fig9_torque.png to ``out``.

    Parameters
    ----------
    out : str
        Output folder (created).
    quick : bool
        Fewer sample times and dampings (:func:`experiment_scenario`).
    workers : int
        Processes (single-threaded BLAS); 1 runs in this process.
    p : Manipulator
        The plant, undamped (Table 1 by default).
    reference : str, optional
        ``"outback:A,T_out,T_hold,T_back"`` (default: :data:`AMPLITUDE`, :data:`LEG`, :data:`HOLD`).
    progress : bool
        Progress lines on stderr.

    Returns
    -------
    dict
        The numbers written to experiment.json (``scenario``, ``runs``, ``ideal``, ``margins``,
        ``table3``, ``stable``, ``elapsed``), the runs without their signals.
    """
    workers = check_count("workers", workers, 1)
    progress = check_bool("progress", progress)
    scn = experiment_scenario(quick, reference, p)
    check_out_dir(out, "out")
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    jobs = jobs_of(scn)
    say(
        f"flexmodal reproduce --experiment: {len(jobs)} jobs ({len(LAWS)} laws × {len(scn.dampings)} dampings × "
        f"{len(scn.sample_times)} sample times, the ideal loops, the PDE margins"
        + (f", {len(scn.sensitivity) * len(LAWS)} rate-filter runs" if scn.sensitivity else "")
        + f"), {scn.model}, t_final = {scn.t_final:g} s, {workers} worker(s)"
    )
    t0 = time.perf_counter()
    order = sorted(range(len(jobs)), key=lambda i: -job_cost(jobs[i]))
    n_done = [0]

    def line(k, i, s):
        n_done[0] += 1
        say(_progress(n_done[0], len(jobs), s, time.perf_counter() - t0))

    results = run_sweep(run_job, jobs, workers=None if workers == 1 else workers, order=order, on_result=line)
    t_runs = time.perf_counter() - t0
    data = collect(scn, results)
    os.makedirs(out, exist_ok=True)
    fig_name = "fig9_torque.png"
    write_figure(os.path.join(out, fig_name), scn, results)
    data["elapsed"] = {"runs": t_runs, "total": time.perf_counter() - t0, "workers": workers}
    write_json(os.path.join(out, "experiment.json"), data)
    write_text(os.path.join(out, "report.md"), render_experiment_report(data, fig_name))
    data["elapsed"]["total"] = time.perf_counter() - t0
    say(f"done in {data['elapsed']['total']:.1f} s: {out}/report.md, experiment.json, {fig_name}")
    return data
