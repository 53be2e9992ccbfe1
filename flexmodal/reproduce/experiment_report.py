"""The figure and report.md of ``flexmodal reproduce --experiment`` (docs/reproduction.md §9),
drawn and rendered from the numbers of :func:`flexmodal.reproduce.experiment.run_experiment` only.
"""

from __future__ import annotations

import math

from matplotlib.figure import Figure

from flexmodal.io import atomic_savefig
from flexmodal.loop import encoder
from flexmodal.reference import parse_outback
from flexmodal.reproduce.figures import envelope

__all__ = ["PRINTED", "fmt_ms", "render_experiment_report", "write_figure"]


def fmt_ms(T: float) -> str:
    """A time [s] in ms, as the report writes it."""
    return f"{1e3 * T:g}"


# --- the figure ------------------------------------------------------------------------------------
_LABEL = {
    "AdaptiveBoundary": "adaptive boundary control [5]",
    "RBFNN": "RBF NN control [8]",
    "BoundaryPDRBF": "proposed: boundary PD + RBF",
}


def write_figure(path, scn, results: list) -> str:
    """Fig. 9-style: τ(t) of each law, the ideal loop against the loop as built, damped beam; the
    whole cycle on the left, its first ``scn.zoom`` seconds (where the loops diverge) on the right;
    ``scn`` is the :class:`~flexmodal.reproduce.experiment.ExperimentScenario`, ``results`` the jobs'.
    """
    c = scn.figure_damping
    fig = Figure(figsize=(11, 8.5), constrained_layout=True)
    axes = fig.subplots(len(scn.laws), 2, sharey=True, gridspec_kw={"width_ratios": (2.2, 1)})
    lim = scn.torque_limit
    for row, law in zip(axes, scn.laws, strict=True):
        ideal = next((s for s in results if s["kind"] == "ideal" and s["law"] == law and s["damping"] == c), None)
        for ax, xmax in zip(row, (scn.t_final, scn.zoom), strict=True):
            if ideal is not None and "tau" in ideal:
                ax.plot(
                    ideal["t"], ideal["tau"], color="k", lw=1.6, label="ideal loop (the paper's simulation)", zorder=5
                )
            for j, T in reversed(list(enumerate(scn.figure_sample_times))):
                s = next(
                    (
                        r
                        for r in results
                        if r["kind"] == "loop"
                        and r["law"] == law
                        and r["damping"] == c
                        and r["T"] == T
                        and r["rate_filter"] == scn.rate_filter
                    ),
                    None,
                )
                if s is None:
                    continue
                color = f"C{j}"
                what = s["verdict"]
                if s.get("diverged_at") is not None:
                    what += f" at t = {s['diverged_at']:.3g} s"
                    ax.axvline(s["diverged_at"], color=color, ls=":", lw=1.2)
                label = f"loop, T = h = {fmt_ms(T)} ms: {what}"
                if "tau" in s:
                    sel = s["t"] <= xmax
                    te, ye = envelope(s["t"][sel], s["tau"][sel])
                    ax.plot(te, ye, color=color, lw=0.6, alpha=0.8, label=label, zorder=3 - j)
                else:
                    ax.plot([], [], color=color, label=label)
            ax.axhline(lim, color="0.5", ls="--", lw=0.8)
            ax.axhline(-lim, color="0.5", ls="--", lw=0.8)
            ax.set_yscale("symlog", linthresh=1e-2)
            ax.set_ylim(-1.6 * lim, 1.6 * lim)
            ax.set_xlim(0, xmax)
            ax.grid(True, alpha=0.3)
        row[0].set_ylabel("τ [N·m] (symlog)")
        row[0].set_title(f"{law}: {_LABEL[law]}", fontsize=10, loc="left")
        row[1].set_title(f"the first {scn.zoom:g} s", fontsize=9)
        handles, labels = row[0].get_legend_handles_labels()
        first = 1 if labels and labels[0].startswith("ideal") else 0
        order = [*range(first), *range(len(labels) - 1, first - 1, -1)]  # the ideal loop, then T ascending
        row[0].legend(
            [handles[i] for i in order], [labels[i] for i in order], fontsize=7.5, loc="lower right", framealpha=0.9
        )
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(
        f"Hub torque over one cycle: {scn.reference().describe()}\n"
        f"{scn.model}, Kelvin–Voigt c = {c:g} s, latency h = T, encoder {scn.encoder_counts} counts/rev, "
        f"rates differenced through {fmt_ms(scn.rate_filter)} ms; torque limit ±{lim:g} N·m (dashed)",
        fontsize=9.5,
    )
    return atomic_savefig(fig, path)


# --- the report ------------------------------------------------------------------------------------
#: The laws whose tip force carries m·l_xxxt(L) (m̂ for [5]): the printed laws of the paper.
PRINTED = ("AdaptiveBoundary", "BoundaryPDRBF")


def _fmt(v, nd=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return f"{v:.{nd}g}"


def _grows(r: dict) -> bool:
    g = r.get("linear_growth")
    return g is not None and g > 0


def _run_cell(r: dict) -> str:
    if r["verdict"] == "diverged":
        return f"diverged at t = {_fmt(r.get('diverged_at'))} s"
    if r["verdict"] == "error":
        return "error: " + r.get("error", "")[:80].replace("|", "/")
    m = r["metrics"]
    cell = f"{r['verdict']}; peak τ {_fmt(m['peak_tau'])}, at the limit {100 * m['saturated_fraction']:.2g} %"
    if _grows(r):
        cell += f"; linearized loop grows at {_fmt(r['linear_growth'])} 1/s"
    return cell


def _find(runs, law, c, T, f=None):
    return next(
        (
            x
            for x in runs
            if x["law"] == law and x["damping"] == c and x["T"] == T and (f is None or x["rate_filter"] == f)
        ),
        None,
    )


def _margin(margins, law, c):
    return next((x for x in margins if x["law"] == law and x["damping"] == c and "delay" in x), None)


def _margin_ms(margins, law, c) -> str:
    m = _margin(margins, law, c)
    if m is None:
        return "–"
    return "0" if m["delay"] == 0 else f"{1e3 * m['delay']:.3g}"


def _list_ms(Ts) -> str:
    return ", ".join(fmt_ms(T) for T in Ts) + " ms"


def render_experiment_report(data: dict, fig_name: str = "fig9_torque.png") -> str:
    """report.md of an experiment run, rendered from the numbers of :func:`run_experiment` only."""
    sc = data["scenario"]
    lines = _head_lines(data, sc)
    lines += _stability_lines(data, sc)
    lines += _linear_lines(data, sc)
    lines += _table3_lines(data, sc)
    lines += [
        "## Torque traces (Fig. 9's simulation side)",
        "",
        f"![hub torque]({fig_name})",
        "",
        f"τ(t) of each law over the cycle on the damped beam (c = {sc['figure_damping']:g} s), left, and its "
        f"first {sc['zoom']:g} s, right: the ideal loop (black) and the loop as built at T = "
        + " and ".join(f"{fmt_ms(T)} ms" for T in sc["figure_sample_times"])
        + ". A diverged run is drawn up to its last samples before the divergence (dotted line). The axis is "
        "symlog, linear within ±0.01 N·m.",
        "",
    ]
    lines += _metrics_lines(data, sc)
    if sc["sensitivity"]:
        lines += _sensitivity_lines(data, sc)
    lines += [
        "## Files",
        "",
        "- `experiment.json`: the scenario, every run (verdict, metrics, torque errors, the linearized growth "
        "rate), the ideal runs, the PDE margins, Table 3's side and the timings.",
        f"- `{fig_name}`: the torque traces.",
        "",
        f"The runs took {data['elapsed']['runs']:.1f} s on {data['elapsed']['workers']} worker process(es).",
        "",
    ]
    return "\n".join(lines)


def _head_lines(data, sc) -> list:
    p = sc["params"]
    ref = parse_outback(sc["motion"])
    default_motion = sc["motion"] == sc["default_motion"]
    q = encoder(sc["encoder_counts"])
    J = p["Im"] + p["rho"] * p["L"] ** 3 / 3 + p["m"] * p["L"] ** 2
    ideal = [s for s in data["ideal"] if "metrics" in s]
    peak_ideal = max((s["metrics"]["peak_tau"] for s in ideal), default=None)
    resp = [s["metrics"][k] for s in ideal for k in ("response_out", "response_back")]
    finite = [v for v in resp if math.isfinite(v)]
    tau_f = sc["rate_filter"]
    if default_motion:
        why = (
            f"The paper's §5 swings its arm 0.5 rad out and back with the simulation's angle; each leg is the "
            f"reproduction's default quintic ({ref.out:g} s to 0.5 rad, the Table 2 audit's best reading, "
            f"docs/reproduction.md §5), and the {ref.hold:g} s hold gives the tip's first mode (11.8 rad/s, "
            "period 0.53 s) over five periods before the return"
        )
        if finite and len(finite) == len(resp):
            span = (
                f"{min(finite):.3g}"
                if f"{min(finite):.3g}" == f"{max(finite):.3g}"
                else (f"{min(finite):.3g}–{max(finite):.3g}")
            )
            why += f"; the ideal loops are inside the 2 % band {span} s after each leg starts, before it ends"
        why += "."
    else:
        why = "The motion was given with `--reference`."
    lines = [
        "# The paper's experiment (§5, Fig. 9, Table 3) as a scenario",
        "",
        "`flexmodal reproduce --experiment" + (" --quick" if sc["quick"] else "") + "` (docs/reproduction.md §9). "
        "The paper's rig reads its encoder and sends the torque over a serial port; here the three laws of the "
        "reproduction run its motion through such a loop, on a model of Table 1's beam. The measured side of "
        "the paper's Fig. 9 and Table 3 is out of reach (no hardware): these are simulations, with the loop the "
        "hardware imposes.",
        "",
        "## Assumptions",
        "",
        f"- **Motion**: {ref.describe()}, one cycle, then at rest until t_final = {sc['t_final']:g} s "
        f"(`--reference {sc['motion']}`). {why}",
        "- **Loop**: the law runs at t = kT; its torque and tip force are held (zero-order hold) and applied one "
        "sample later, a latency of h = T (read, compute, send over the serial port). Sample times T = "
        + _list_ms(sc["sample_times"])
        + ".",
        f"- **Encoder**: {sc['encoder_counts']} counts per revolution on θ (a step of {q:.4g} rad); the paper's "
        "1592 pulses for about 0.5 rad are 20 005 per revolution. The tip signals l(L) and l_xxx(L) are read "
        "exactly, and there is no sensor noise.",
        f"- **Rates**: θ_t, l_t(L) and l_xxxt(L) are backward differences of the sampled signals through a "
        f"first-order filter with time constant TAU = {fmt_ms(tau_f)} ms "
        f'(`rate_estimate="difference:{tau_f:g}"`). The hub\'s rate loop crosses over near kd/I_m = '
        f"{30.0 / p['Im']:.3g} rad/s, where a lag TAU costs atan(ω·TAU) of phase "
        f"({math.degrees(math.atan(30.0 / p['Im'] * tau_f)):.0f}° at {fmt_ms(tau_f)} ms).",
        f"- **Saturation**: |τ| ≤ {sc['torque_limit']:g} N·m. The paper names its servo (a 24 V DC motor) but "
        "gives no torque rating or gear. A few N·m is what such a drive gives at the hub, and the paper's Table 3 "
        "errors (0.30–20.9 N·m) put its recorded torques at that scale"
        + (f". The ideal loop needs at most {peak_ideal:.3g} N·m on this motion" if peak_ideal is not None else "")
        + ". The tip force F is not limited.",
        f"- **Plant**: EI = {p['EI']:g} N·m², ρ = {p['rho']:g} kg/m, L = {p['L']:g} m, I_m = {p['Im']:g} kg·m², "
        f"m = {p['m']:g} kg (J = {J:.3g} kg·m²). Kelvin–Voigt damping c = "
        + ", ".join(f"{c:g}" for c in sc["dampings"])
        + " s (c = 0 is Table 1's undamped beam)"
        + (f"; viscous damping μ = {p['viscous']:g} N·s/m²" if p.get("viscous") else "")
        + (f"; hub friction B = {p['hub_damping']:g} N·m·s/rad" if p.get("hub_damping") else "")
        + ". No disturbance: the experiment is in air, and the reproduction's presets are guesses matched to "
        "Table 2.",
        f"- **Model**: `{sc['model']}` (cubic Hermite FE, 10 elements, force-balance tip shear) instead of the "
        "reproduction's `fd:100/node`. A loop sampled at 1 ms or slower cannot resolve the fine grid's top modes, "
        "and the verdicts do not change with the grid: at T = 1, 2 and 5 ms fem:20 and fem:40 give the same "
        "ones, with the same divergence times on the damped beam and within 25 % on the undamped one "
        "(docs/reproduction.md §9). The runs are exact between samples (the sampled-data "
        "engine, docs/simulation.md §7), and the laws' own states are updated once per sample.",
        f"- **Laws**: {', '.join(sc['laws'])}, with the reproduction's default gains. The ideal loop "
        f"(continuous, exact rates: the paper's simulation) runs on the same model, with output every "
        f"{fmt_ms(sc['ideal_dt'])} ms.",
        f'- **Verdicts**: a run that raises SimulationDiverged is "diverged at t". A finished run is "stable" '
        f"if over its last second |θ − θd| ≤ {100 * sc['band']:g} % of A, |y(L)| ≤ {100 * sc['band']:g} % of "
        f"A·L, and τ is at its limit on fewer than {100 * sc['saturated_fraction']:g} % of the samples. It is a "
        '"limit cycle" if only the last condition fails, and "runs away" otherwise. Response times use 2 % of A, '
        "measured from the "
        "start of each leg.",
        "",
    ]
    if sc["quick"]:
        lines += [
            f"**Quick run (`--quick`)**: only T = {_list_ms(sc['sample_times'])} and c = "
            f"{', '.join(f'{c:g}' for c in sc['dampings'])} s, the ideal loop only at c = "
            f"{', '.join(f'{c:g}' for c in sc['ideal_dampings'])} s, and no rate-filter sensitivity runs.",
            "",
        ]
    return lines


def _stability_lines(data, sc) -> list:
    Ts, cs = sc["sample_times"], sc["dampings"]
    runs, margins = data["runs"], data["margins"]
    main = [r for r in runs if r["rate_filter"] == sc["rate_filter"]]
    lines = [
        "## Which laws stay stable in this loop",
        "",
        "| law | c [s] | PDE delay margin [ms] | " + " | ".join(f"T = {fmt_ms(T)} ms" for T in Ts) + " |",
        "|" + "---|" * (3 + len(Ts)),
    ]
    for law in sc["laws"]:
        for c in cs:
            cells = ["–" if (r := _find(main, law, c, T)) is None else _run_cell(r) for T in Ts]
            lines.append(f"| {law} | {c:g} | {_margin_ms(margins, law, c)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        '(Peak τ is in N·m; "at the limit" is the share of samples at the torque limit. The PDE delay margin '
        "is `pde_model(p).delay_margin(law)`, the continuous loop's, with both outputs delayed.)",
        "",
    ]
    stable = data["stable"]
    for law in sc["laws"]:
        parts = []
        for c in cs:
            ts = stable[law][f"{c:g}"]
            slow = [r["T"] for r in main if r["law"] == law and r["damping"] == c and r["T"] in ts and _grows(r)]
            txt = "none" if not ts else "T = " + _list_ms(ts)
            if slow:
                txt += f" (at {_list_ms(slow)} only over the run: its linearized loop grows)"
            parts.append(f"c = {c:g} s: {txt}")
        lines.append(f"- **{law}** is stable at " + "; ".join(parts) + ".")
    lines.append("")
    # the printed laws
    pm = [m for law in PRINTED for c in cs if (m := _margin(margins, law, c)) is not None]
    never = all(not any(stable[law].values()) for law in PRINTED)
    if pm and all(m["delay"] == 0.0 for m in pm):
        where = (
            "none of their runs is stable, at any sample time or damping"
            if never
            else "they are stable only where listed above"
        )
        lines += [
            "**The printed laws "
            + ("cannot run in a serial-port loop on this beam, damped or not" if never else "need a fast loop")
            + f".** {' and '.join(PRINTED)} carry m·l_xxxt(L) (m̂·l_xxxt(L) for [5]), and their PDE delay "
            "margin is 0 at every damping computed, "
            + "; ".join(
                f"c = {c:g} s ({mech})"
                for c, mech in dict.fromkeys((m["damping"], m["mechanism"].split(":")[0].split(" (")[0]) for m in pm)
            )
            + f". The loop as built agrees: {where}. They diverge within "
            + _fmt(max((r.get("diverged_at") or 0.0) for r in main if r["law"] in PRINTED))
            + " s at the latest.",
            "",
        ]
    rm = {c: _margin(margins, "RBFNN", c) for c in cs}
    if all(m is not None for m in rm.values()):
        parts = []
        for c in cs:
            d = rm[c]["delay"]
            if d == 0:
                parts.append(f"0 at c = {c:g} s")
            else:
                st = stable["RBFNN"][f"{c:g}"]
                bound = d / 1.5
                parts.append(
                    f"{1e3 * d:.3g} ms at c = {c:g} s (so T ≲ {1e3 * bound:.2g} ms; largest stable T in the sweep: "
                    + (_list_ms([max(st)]) if st else "none")
                    + ")"
                )
        lines += [
            "**RBFNN** reads no tip-shear rate. Its PDE delay margin is " + "; ".join(parts) + ". A margin of 0 on "
            "the undamped beam comes from the beam's resonances, which lie on the imaginary axis "
            "(docs/spillover.md §10). With one sample of latency and the hold (about half a sample more), the "
            "loop's delay is about 1.5 T, so the margin bounds T at about two thirds of it.",
            "",
        ]
    return lines


def _linear_lines(data, sc) -> list:
    Ts, cs = sc["sample_times"], sc["dampings"]
    main = [r for r in data["runs"] if r["rate_filter"] == sc["rate_filter"]]
    lines = [
        "**The linearized sampled loop** (`analysis.sampled_poles` on the model, at rest, latency T; exact "
        "θ_t and l_t(L), the tip shear's rate a plain backward difference). The table gives the growth rate "
        "ln max|z| / T [1/s] (negative: stable) for the runs that finished:",
        "",
        "| law | c [s] | " + " | ".join(f"T = {fmt_ms(T)} ms" for T in Ts) + " |",
        "|" + "---|" * (2 + len(Ts)),
    ]
    for law in sc["laws"]:
        for c in cs:
            cells = []
            for T in Ts:
                r = _find(main, law, c, T)
                cells.append(
                    "–" if r is None or r["verdict"] in ("diverged", "error") else _fmt(r.get("linear_growth"))
                )
            lines.append(f"| {law} | {c:g} | " + " | ".join(cells) + " |")
    slow = [r for r in main if r["verdict"] == "stable" and _grows(r)]
    lines.append("")
    if slow:
        lines += [
            "A run judged stable whose linearized loop grows ("
            + "; ".join(
                f"{r['law']} at c = {r['damping']:g} s, T = {fmt_ms(r['T'])} ms: {_fmt(r['linear_growth'])} 1/s"
                for r in slow
            )
            + f") is unstable too slowly to show within {sc['t_final']:g} s; on the undamped beam the PDE's "
            "margin of 0 decides.",
            "",
        ]
    return lines


def _table3_lines(data, sc) -> list:
    Ts = sc["sample_times"]
    lines = [
        "## Table 3's simulation side",
        "",
        "The paper's Table 3 gives the error between its measured and simulated torques: the mean, standard "
        "deviation and maximum of |τ_exp − τ_sim| over one cycle. The measured side is out of reach. What this "
        "scenario gives is the part of such an error that the loop alone makes: |τ_loop − τ_ideal| over the "
        f"cycle, on the damped beam (c = {sc['figure_damping']:g} s), in N·m:",
        "",
        "| law | paper: mean / std / max | " + " | ".join(f"ours, T = {fmt_ms(T)} ms" for T in Ts) + " |",
        "|" + "---|" * (2 + len(Ts)),
    ]
    notes: list = []
    for law in sc["laws"]:
        t3 = data["table3"][law]
        pp = t3["paper"]
        cells = []
        for T in Ts:
            v = t3["ours"].get(fmt_ms(T))
            if v is None:
                cells.append("–")
            elif "mean" in v:
                cells.append(f"{_fmt(v['mean'])} / {_fmt(v['std'])} / {_fmt(v['max'])}")
                if len([n for n in notes if n[0] == law]) == 0:
                    notes.append((law, T, v, pp))
            else:
                cells.append(v["verdict"])
        lines.append(f"| {law} | {pp['mean']:g} / {pp['std']:g} / {pp['max']:g} | " + " | ".join(cells) + " |")
    lines.append("")
    if notes:
        lines += [
            "Where a law runs, its torque error comes from the loop: encoder steps differenced into the rates, "
            "and the held torque. "
            + "; ".join(
                f"{law} at T = {fmt_ms(T)} ms has a mean error of {_fmt(v['mean'])} N·m, "
                f"{v['mean'] / pp['mean']:.2g} times the paper's {pp['mean']:g}, and a maximum of "
                f"{_fmt(v['max'])} N·m against {pp['max']:g}"
                for law, T, v, pp in notes
            )
            + ". Where a law diverges, there is no torque to compare.",
            "",
        ]
    else:
        lines += ["No law finished a run on the damped beam, so there is no torque to compare.", ""]
    return lines


def _metrics_lines(data, sc) -> list:
    main = [r for r in data["runs"] if r["rate_filter"] == sc["rate_filter"]]
    ideal = {(s["law"], s["damping"]): s for s in data["ideal"]}
    out = [
        "## Every run's numbers",
        "",
        "Peak |τ| [N·m], peak tip deflection |y(L)| [m], the largest |θ − θd| [rad], the response times of the "
        "two legs [s] and the final error θ − θd [rad]; the ideal loop comes first:",
        "",
        "| law | c [s] | loop | verdict | peak τ | peak y(L) | max e | response out / back | final e |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for law in sc["laws"]:
        for c in sc["dampings"]:
            rows = []
            ide = ideal.get((law, c))
            if ide is not None:
                rows.append(("ideal", ide.get("error", "–")[:60], ide.get("metrics")))
            for T in sc["sample_times"]:
                r = _find(main, law, c, T)
                if r is not None:
                    v = r["verdict"] + (f" at {_fmt(r['diverged_at'])} s" if r.get("diverged_at") is not None else "")
                    rows.append((f"T = {fmt_ms(T)} ms", v, r.get("metrics")))
            for name, v, m in rows:
                if m is None:
                    out.append(f"| {law} | {c:g} | {name} | {v} | – | – | – | – | – |")
                else:
                    out.append(
                        f"| {law} | {c:g} | {name} | {v} | {_fmt(m['peak_tau'])} | {_fmt(m['peak_tip_deflection'])} "
                        f"| {_fmt(m['max_tracking_error'])} | {_fmt(m['response_out'])} / {_fmt(m['response_back'])} "
                        f"| {m['final_error']:+.2e} |"
                    )
    return out + [
        "",
        "The model is linear and F is not limited, so the numbers of a run that runs away only say that it does.",
        "",
    ]


def _sensitivity_lines(data, sc) -> list:
    runs = data["runs"]
    c = sc["figure_damping"]
    filters = sorted({sc["rate_filter"], *(f for _, f in sc["sensitivity"])})
    Ts = sorted({T for T, _ in sc["sensitivity"]})
    lines = [
        "## The rate filter decides",
        "",
        f"The same loop with other filters TAU on the differenced rates, at c = {c:g} s:",
        "",
        "| law | TAU [ms] | " + " | ".join(f"T = {fmt_ms(T)} ms" for T in Ts) + " |",
        "|" + "---|" * (2 + len(Ts)),
    ]
    for law in sc["laws"]:
        for f in filters:
            cells = ["–" if (r := _find(runs, law, c, T, f)) is None else _run_cell(r) for T in Ts]
            lines.append(f"| {law} | {fmt_ms(f)} | " + " | ".join(cells) + " |")
    gained, lost = [], []
    for law in sc["laws"]:
        for T in Ts:
            base = _find(runs, law, c, T, sc["rate_filter"])
            for f in filters:
                r = _find(runs, law, c, T, f)
                if f == sc["rate_filter"] or r is None or base is None:
                    continue
                if r["verdict"] == "stable" and base["verdict"] != "stable":
                    gained.append(f"{law} at T = {fmt_ms(T)} ms with TAU = {fmt_ms(f)} ms")
                if base["verdict"] == "stable" and r["verdict"] != "stable":
                    lost.append(f"{law} at T = {fmt_ms(T)} ms with TAU = {fmt_ms(f)} ms ({r['verdict']})")
    later = []
    for law in PRINTED:
        for T in Ts:
            base = _find(runs, law, c, T, sc["rate_filter"])
            for f in filters:
                r = _find(runs, law, c, T, f)
                if f == sc["rate_filter"] or r is None or base is None or base.get("diverged_at") is None:
                    continue
                t_new = r.get("diverged_at")
                later.append(
                    f"{law} at T = {fmt_ms(T)} ms: "
                    + (f"diverges at {_fmt(t_new)} s" if t_new is not None else r["verdict"])
                    + f" with TAU = {fmt_ms(f)} ms, at {_fmt(base['diverged_at'])} s with "
                    + f"{fmt_ms(sc['rate_filter'])} ms"
                )
    lines.append("")
    if later:
        lines += ["The printed laws under the other filter: " + "; ".join(later) + ".", ""]
    if gained or lost:
        lines += [
            (f"Stable only with the other filter: {'; '.join(gained)}. " if gained else "")
            + (f"No longer stable: {'; '.join(lost)}. " if lost else "")
            + "A slower filter rolls off the high-frequency gain of the m·l_xxxt(L) term (the PDE's margin of 0 "
            "is the exact rate's), and it lags the hub's rate loop near its crossover.",
            "",
        ]
    else:
        lines += ["The other filter changes no verdict.", ""]
    return lines
