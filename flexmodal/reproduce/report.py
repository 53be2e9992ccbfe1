"""The reproduction's scenario and its report.md.

:class:`Scenario` records what a reproduction runs (:func:`flexmodal.reproduce.scenario` builds and
checks it); :func:`render_report` writes report.md from the scenario and the runs' summaries only,
so every sentence that depends on the reference, the run length, the grid, the disturbance, the
models or ``--quick`` is chosen by them (tests/test_report.py).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass

import numpy as np

from flexmodal.controllers import BoundaryPD, build_controller
from flexmodal.disturbances import PRESETS
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.engine.integrate import explicit_step_limit
from flexmodal.engine.result import SETTLING_BAND
from flexmodal.io import atomic_write
from flexmodal.lyapunov import best_decay, conditions
from flexmodal.params import PAPER, Manipulator
from flexmodal.pde.fd import fd_model
from flexmodal.reference import parse_reference

__all__ = [
    "DEFAULT_REFERENCE",
    "DT",
    "FULL_T_FINAL",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "REFERENCE_TOL",
    "TABLE2_METRICS",
    "THETA_FINAL",
    "ModelRun",
    "Scenario",
    "fmt_value",
    "paper_findings",
    "reference_end",
    "render_report",
    "table2_markdown",
    "write_report",
]

#: The reference ``flexmodal reproduce`` runs by default: the rest-to-rest quintic of the best
#: Table 2 audit reading (docs/reproduction.md §5); ``--reference step`` is the step reading.
DEFAULT_REFERENCE = "quintic:6.6"
#: The set-point [rad], the paper's step [s] and the length of a full run [s].
THETA_FINAL = 0.5
DT = 5e-4
FULL_T_FINAL = 20.0
#: Table 2's four numbers per law (mean_M is the mean tip force F [N]).
TABLE2_METRICS = ("response_time", "max_deformation_rate", "mean_M", "mean_tau")
#: Table 2 of the paper (order of the paper's columns: [5] adaptive, [8] RBF, proposed). "mean M" is
#: the tip force, printed in N·m in the paper (a unit error: it is a force in N).
PAPER_TABLE2 = {
    law: dict(zip(("label", *TABLE2_METRICS), row, strict=True))
    for law, row in (
        ("AdaptiveBoundary", ("adaptive boundary control [5]", 7.0, -0.2132, 0.2964, -0.3334)),
        ("RBFNN", ("RBF NN control [8]", 9.0, -0.1396, 0.7233, -0.8040)),
        ("BoundaryPDRBF", ("proposed: boundary PD + RBF compensator", 6.0, -0.0269, 0.3333, -0.3750)),
    )
}
#: Table 3 (experiment vs simulation torque errors [N·m]: mean, std, max), for the report.
PAPER_TABLE3 = dict(
    AdaptiveBoundary=(1.3190, 0.9203, 1.7620), RBFNN=(6.6750, 8.5060, 20.930), BoundaryPDRBF=(0.3008, 0.1604, 0.6644)
)


@dataclass(frozen=True)
class ModelRun:
    """One model of a reproduction: its spec, its integration method and its role.

    ``role`` is ``"full"`` (the full model, first in a scenario), ``"explicit"`` (the 10-segment
    grid on the literature's explicit leapfrog) or ``"reduced"``; ``name`` and
    ``description`` are the built model's (empty until :func:`flexmodal.reproduce.scenario` is
    given the plant).
    """

    spec: str
    method: str
    role: str
    name: str = ""
    description: str = ""


@dataclass(frozen=True)
class Scenario:
    """What a reproduction runs: the report is rendered from this and the runs' summaries.

    Attributes
    ----------
    reference : str
        ``--reference`` (``"step"``, ``"quintic:T"``, ``"filtered:T"``) to :data:`THETA_FINAL`.
    t_final, dt : float
        Simulated time and the paper's step [s].
    grid : {"paper", "coarse"}
    disturbance : {"constant", "sinusoidal", "none"}
    quick : bool
        ``--quick``; ``quick_changes`` says, one sentence each, what it changed.
    models : tuple of ModelRun
        The full model first.
    reference_end : float
        Time [s] after which θd stays within a tenth of the 2 % band (:func:`reference_end`).
    """

    reference: str
    t_final: float
    grid: str
    disturbance: str
    quick: bool = False
    models: tuple = ()
    dt: float = DT
    reference_end: float = 0.0
    quick_changes: tuple = ()

    def theta_d(self):
        """The reference as an object of :mod:`flexmodal.reference`."""
        return parse_reference(self.reference, THETA_FINAL)

    @property
    def kind(self) -> str:
        """``"step"``, ``"quintic"`` or ``"filtered"``."""
        return self.reference.strip().partition(":")[0]

    @property
    def full(self):
        """The full model's :class:`ModelRun` (None without models)."""
        return self.models[0] if self.models else None

    def to_dict(self) -> dict:
        return asdict(self)


#: Tolerance of :func:`reference_end`: a tenth of the response time's 2 % band.
REFERENCE_TOL = 0.1 * SETTLING_BAND
_TOL_PCT = f"{100 * REFERENCE_TOL:g} %"


def reference_end(theta_d, horizon: float, tol: float = REFERENCE_TOL) -> float:
    """Time [s] after which ``theta_d`` stays within ``tol``·|final| of its set-point, found on a
    grid of 1 ms (at most 200000 intervals) over [0, ``horizon``]; inf if it is still outside at
    ``horizon``.
    """
    t = np.linspace(0.0, horizon, min(round(horizon * 1000), 200_000) + 1)
    out = np.abs(theta_d(t)[0] - theta_d.final) > tol * abs(theta_d.final)
    if out[-1]:
        return math.inf
    return float(t[np.flatnonzero(out)[-1] + 1]) if out.any() else 0.0


def paper_findings(p: Manipulator) -> dict:
    """Numbers behind the report's "errors in the paper" section, computed here."""
    cl = ClosedLoop(fd_model(p, 100, tip_shear="node"), BoundaryPD(60, 30, 20))
    lim = explicit_step_limit(cl)
    lam = np.linalg.eigvals(cl.jacobian(cl.equilibrium()))
    printed = conditions(p, 60, 30, 20, 0.25, "paper")
    best = best_decay(p, 60, 30, 20, "corrected")
    cl10 = ClosedLoop(fd_model(p, 10, tip_shear="node"), BoundaryPD(60, 30, 20))
    return {
        "explicit_limit_fd100": lim,
        "paper_dt_over_limit": 5e-4 / lim,
        "fastest_closed_loop_eigenvalue_fd100": float(np.abs(lam).max()),
        "min_dx_for_paper_dt": float(np.sqrt(2 * p.wave_speed * 5e-4)),
        "explicit_limit_fd10": explicit_step_limit(cl10),
        "eps1_printed_alpha_0.25": printed.eps1,
        "printed_failing": list(printed.failing),
        "corrected_best_decay": best.decay_rate,
        "corrected_best_alpha": best.alpha,
    }


def _g(v) -> str:
    return f"{v:.3g}"


def _span(values, unit: str) -> str:
    lo, hi = min(values), max(values)
    return f"{_g(lo)} {unit}" if _g(lo) == _g(hi) else f"{_g(lo)} to {_g(hi)} {unit}"


_ROLES = {"full": "the full model", "explicit": "the explicit grid of the literature", "reduced": "a reduction"}


def _closure(spec: str) -> str:
    if spec.startswith("fd:"):
        if "/node" in spec:
            return "the literature's node-shear closure, l_xxx(L) = −(Kq)_N/EI"
        return "flexmodal's default flux closure (the payload's force balance)"
    return ""


def _disturbance_text(name: str) -> str:
    d = PRESETS[name].describe()
    if name == "none":
        return "`none`: p1 = p2 = 0"
    if d["kind"] == "constant":
        return f"`{name}`: p1 = {d['p1']:+g} N·m, p2 = {d['p2']:+g} N, constant (a guess matched to Table 2's signs)"
    s1, s2 = ("+" if s > 0 else "−" for s in d["signs"])
    return (
        f"`{name}`: d(t) = {d['a0']:g} + {d['a']:g} (sin πt + sin 2πt + sin 3πt) with p1 = {s1}d, p2 = {s2}d "
        "(a guess; docs/simulation.md §4)"
    )


def _scenario_lines(scn: Scenario, p: Manipulator) -> list:
    ref = scn.theta_d()
    origin = (
        "the default, the reference of the best reading of the Table 2 audit, docs/reproduction.md §5"
        if scn.reference == DEFAULT_REFERENCE
        else f"not the default `{DEFAULT_REFERENCE}`"
    )
    lines = [
        f"Scenario: θd = {ref.describe()} from rest (`--reference {scn.reference}`, {origin}), "
        f"t_final = {scn.t_final:g} s, dt = {scn.dt:g} s, disturbance {_disturbance_text(scn.disturbance)}, "
        f"grid `{scn.grid}`. Parameters (Table 1): EI = {p.EI:g} N·m², ρ = {p.rho:g} kg/m, L = {p.L:g} m, "
        f"I_m = {p.Im:g} kg·m², m = {p.m:g} kg.",
        "",
    ]
    if scn.models:
        lines += ["Models (each law runs on every one):", ""]
        for m in scn.models:
            closure = _closure(m.spec)
            how = (
                f"the explicit leapfrog at the step dt = {scn.dt:g} s"
                if m.method == "explicit"
                else f"a stiffly stable adaptive integrator, output every dt = {scn.dt:g} s"
            )
            lines.append(
                f"- `{m.name or m.spec}` ({_ROLES.get(m.role, m.role)}): {m.description or m.spec}"
                + (f" ({closure})" if closure else "")
                + f"; {how}."
            )
        full = scn.full
        if "/node" in full.spec:
            lines += [
                "",
                f"The full model `{full.spec}` runs the node-shear closure on purpose: it is the closure of the "
                "paper's finite-difference grid. flexmodal's default `fd:N` is the flux closure, whose closed "
                "loops converge at second order instead of first (docs/model.md §5.1, docs/reductions.md §7).",
            ]
        lines.append("")
    if scn.quick:
        lines += ["**Quick run (`--quick`).** What it changes against the default run:", ""]
        lines += [f"- {c}" for c in scn.quick_changes] or ["- nothing (every setting was given explicitly)"]
        lines.append("")
    else:
        lines += ["A full run (no `--quick`).", ""]
    if scn.reference_end > scn.t_final:
        when = (
            f"at {_g(scn.reference_end)} s, after t_final = {scn.t_final:g} s"
            if math.isfinite(scn.reference_end)
            else f"only after t_final = {scn.t_final:g} s"
        )
        lines += [
            f"**The run ends before the reference does**: θd reaches its set-point (within {_TOL_PCT}) {when}, so "
            "a response time only says when θ entered the 2 % band before the run was cut, not that it stays there.",
            "",
        ]
    return lines


def _assumption_lines(scn: Scenario) -> list:
    a, r, b = (build_controller(n) for n in ("AdaptiveBoundary", "RBFNN", "BoundaryPDRBF"))
    sign = "the printed '+p̂' sign (`paper_sign=True`)" if b.paper_sign else "the consistent sign τ = … − p̂1, F = … − p̂2"
    lo, hi = a.m_bounds
    return [
        "## Assumptions (the paper does not state these)",
        "",
        f"- Disturbance: {_disturbance_text(scn.disturbance)}. The paper gives none.",
        f"- The proposed law (BoundaryPDRBF): kp = {b.kp:g}, kd = {b.kd:g}, k = {b.k:g}, with {sign}; the "
        "printed '+p̂' is `BoundaryPDRBF(paper_sign=True)`. Weight law Ŵ_t = λ[φ·(e_t + αe) − σŴ] with "
        f"λ = {b.learning_rate:g} (the paper's unexplained λ read as the learning gain), α = {b.regressor_alpha:g}, "
        f"σ = {b.sigma:g} (σ-modification, not in the paper), RBF width {b.width:g}.",
        f"- Ref. [5] (AdaptiveBoundary) is reconstructed as boundary PD (kp = {a.kp:g}, kd = {a.kd:g}, k = {a.k:g}) "
        f"with a payload-mass estimate m̂ (γ = {a.gamma:g}, m̂(0) = {a.m_hat0:g} kg, projection onto "
        f"[{lo:g}, {hi:g}] kg); ref. [8] (RBFNN) as He-style NN backstepping on (θ, l(L)) with "
        f"K1 = diag{tuple(r.k1)}, K2 = diag{tuple(r.k2)}, Γ = {r.gamma:g}, σ = {r.sigma:g} and the proposed "
        "law's RBF network (docs/controllers.md). Both reconstructions' gains are guesses.",
        "- The paper's 'deformation rate' is read as the tip deformation rate y_t(L); 'response time' as the 2 % "
        "settling time of θ; 'mean M' and 'mean τ' as time averages over the run.",
        "",
    ]


def _error_lines(f: dict) -> list:
    lyap = (
        f"(docs/lyapunov.md) certifies λ = {f['corrected_best_decay']:.3g} 1/s at α = {f['corrected_best_alpha']:.3g}."
        if f["corrected_best_decay"] is not None
        else "(docs/lyapunov.md) certifies no decay rate for these parameters: no α satisfies it."
    )
    return [
        "## Errors in the paper that flexmodal found",
        "",
        f"1. **The stated grid is unstable for an explicit scheme.** On dx = 0.01 the leapfrog limit is "
        f"dt ≤ 2/ω_max = {f['explicit_limit_fd100']:.3g} s; the paper's dt = 5e-4 is "
        f"{f['paper_dt_over_limit']:.0f}× over it (dt = 5e-4 needs dx ≥ {f['min_dx_for_paper_dt']:.3f} m). With the "
        "tip law's m·l_xxxt(L) term the closed loop's fastest eigenvalue on `fd:100/node` is "
        f"{f['fastest_closed_loop_eigenvalue_fd100']:.3g} 1/s, so only a stiffly stable integrator runs the "
        f"paper's time step. On 10 segments the limit is {f['explicit_limit_fd10']:.3g} s, so the paper's dt fits a "
        "10-segment grid.",
        f"2. **The Lyapunov conditions are infeasible as printed.** ε1 = α(3/2 − 2L² − 2L³/EI) = "
        f"{f['eps1_printed_alpha_0.25']:.4g} at α = 0.25, negative for every α > 0 when L = 1 m. The corrected set "
        + lyap,
        "3. **The compensator sign doubles the disturbance.** The hub equation is I_m θ_tt = τ + p1 + EI y_xx(0); with "
        "τ = … + p̂1 and p̂1 ≈ p1 the disturbance is doubled, not cancelled. The paper's eq. (26) drops a +p1 term, "
        "which hides this. flexmodal uses τ = … − p̂1 by default.",
        "4. The paper's Table 2 'N·m' for M is a unit error: M is a tip force in N.",
        "",
    ]


def _why_lines(scn: Scenario, summaries, p: Manipulator) -> list:
    lines = ["## Why the numbers differ from the paper", ""]
    full = scn.full.spec if scn.full else None
    done = [s for s in summaries if s.get("spec") == full and "metrics" in s]
    tail = (
        "The paper's reference, its definition of deformation rate, its disturbances and the comparison laws' "
        "details are not given, so Table 2 can be matched only qualitatively (ranking and sign pattern). See "
        "docs/reproduction.md."
    )
    if not done:
        what = f"on the full model `{full}` " if full else ""
        return lines + [f"No run {what}completed, so there is nothing to compare.", "", tail]
    ref = scn.theta_d()
    rates = {s["controller"]: s["metrics"]["max_deformation_rate"] for s in done}
    paper_rates = [PAPER_TABLE2[c]["max_deformation_rate"] for c in rates if c in PAPER_TABLE2]
    t_peak = [s["details"]["t_max_deformation_rate"] for s in done]
    ratios = ", ".join(
        f"{c} {abs(v / PAPER_TABLE2[c]['max_deformation_rate']):.2g}×"
        for c, v in rates.items()
        if c in PAPER_TABLE2 and math.isfinite(v)
    )
    peaks = (
        f"On the full model `{full}` the tip deformation rate peaks at {_span(rates.values(), 'm/s')}, at "
        f"t = {_span(t_peak, 's')}, against the paper's {_span(paper_rates, 'm/s')} (ours/paper: {ratios})."
    )
    if scn.kind == "step":
        pd = [s for s in done if s["controller"] in ("AdaptiveBoundary", "BoundaryPDRBF")]
        b = build_controller("BoundaryPDRBF")
        J = p.Im + p.rho * p.L**3 / 3 + p.m * p.L**2
        torque = (
            f" (τ(0) = {_span([s['details']['initial_torque'] for s in pd], 'N·m')} in this run's PD-type laws)"
            if pd
            else ""
        )
        lines.append(
            f"The step's initial torque is kp·θd = {b.kp:g} × {ref.final:g} = {b.kp * ref.final:g} N·m{torque} on an "
            f"arm of inertia J = I_m + ρL³/3 + mL² = {J:.3g} kg·m². {peaks}"
            + (
                " A step with the paper's own gains and parameters therefore gives deformation rates far above its "
                "Table 2."
                if min(abs(v / PAPER_TABLE2[c]["max_deformation_rate"]) for c, v in rates.items()) > 2
                else ""
            )
        )
    else:
        tau0 = [s["details"]["initial_torque"] for s in done]
        theta_at_peak = [float(ref(t)[0]) for t in t_peak]
        at = f"(θd at the peak is {_span(theta_at_peak, 'rad')} of {ref.final:g} rad)"
        if max(abs(x) for x in theta_at_peak) >= 0.05 * abs(ref.final):
            when = f"during the motion {at}."
        elif scn.disturbance != "none":
            when = f"before the reference has moved appreciably {at}: the disturbance's onset at t = 0 sets it."
        else:
            when = f"before the reference has moved appreciably {at}."
        lines.append(
            f"θd = {ref.describe()} starts at rest (θd(0) = 0, θ̇d(0) = 0), so no set-point jump drives the arm: "
            f"the torque starts at τ(0) = {_span(tau0, 'N·m')}. {peaks} The peak comes {when}"
        )
        rts = [s["metrics"]["response_time"] for s in done if math.isfinite(s["metrics"]["response_time"])]
        if rts:
            lines += [
                "",
                f"The reference itself reaches its set-point (within {_TOL_PCT}) at {_g(scn.reference_end)} s; "
                f"the laws' response times on the full model are {_span(rts, 's')}, so they measure the "
                "reference as much as the laws.",
            ]
    never = [s["controller"] for s in done if not math.isfinite(s["metrics"]["response_time"])]
    if never:
        lines += [
            "",
            f"{', '.join(never)} never settled into the 2 % band within t_final = {scn.t_final:g} s on the full model.",
        ]
    return lines + ["", tail]


def render_report(scn: Scenario, summaries, figs, table2_md: str, p: Manipulator, findings: dict) -> str:
    """report.md of a reproduction: the scenario, Table 2, figures, failed runs, assumptions, the
    paper's errors (``findings``, :func:`paper_findings`) and why the numbers differ.
    """
    failed = [s for s in summaries if "error" in s]
    lines = ["# flexmodal reproduction of Pei et al., Micromachines 2021, 12, 799", ""]
    lines += _scenario_lines(scn, p)
    lines += [
        "Files: [table2.md](table2.md), [table2.json](table2.json), runs in `runs/*.npz` "
        "(load with `flexmodal.load_result`).",
        "",
        "## Table 2, ours against the paper",
        "",
        table2_md.rstrip("\n"),
        "",
        "## Figures",
        "",
    ]
    for ctrl in dict.fromkeys(s["controller"] for s in summaries):
        links = [f"[{n.split('_')[0]}]({n})" for n in figs if n.endswith(f"_{ctrl}.png")]
        lines += [f"**{ctrl}**: " + (", ".join(links) if links else "no figure (no run of this law completed)"), ""]
    if failed:
        lines += [f"## Runs that did not complete ({len(failed)} of {len(summaries)})", ""]
        lines += [f"- {s['controller']} on {s['model']} ({s['method']}): {s['error']}" for s in failed]
        lines.append("")
    lines += _assumption_lines(scn)
    lines += _error_lines(findings)
    lines += _why_lines(scn, summaries, p)
    return "\n".join(lines) + "\n"


def fmt_value(v, nd=4) -> str:
    """A table entry: ``nd`` significant digits, "never" for a non-finite number, "–" for None."""
    if v is None:
        return "–"
    if isinstance(v, float) and not math.isfinite(v):
        return "never"
    return f"{v:.{nd}g}"


def table2_markdown(rows, faster, scn: Scenario) -> str:
    """table2.md: the full model and its closure, Table 2 of every (law, model) against the paper,
    the relative differences and the "at least 30 % faster" check.
    """
    full = scn.full
    lines = [
        f"Full model `{full.name or full.spec}`: {full.description or full.spec}"
        + (
            " — the literature's node-shear closure, l_xxx(L) = −(Kq)_N/EI, run on purpose: it is the closure of "
            "the paper's grid (flexmodal's default `fd:N` is the flux closure)."
            if "/node" in full.spec
            else "."
        )
        + f" θd: {scn.theta_d().describe()}, t_final = {scn.t_final:g} s, disturbance `{scn.disturbance}`"
        + (", `--quick`." if scn.quick else "."),
        "",
        "| controller | model | response time [s] | max deformation rate [m/s] | mean M (tip force) [N] | "
        "mean τ [N·m] | paper: t_r / rate / M / τ |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p = r["paper"]
        lines.append(
            f"| {r['controller']} | {r['model']} | {fmt_value(r['response_time'])} | "
            f"{fmt_value(r['max_deformation_rate'])} | {fmt_value(r['mean_M'])} | {fmt_value(r['mean_tau'])} | "
            f"{p['response_time']:g} / {p['max_deformation_rate']:g} / {p['mean_M']:g} / {p['mean_tau']:g} |"
        )
    lines += [
        "",
        "Models: " + "; ".join(f"`{m.name or m.spec}` ({m.role}, method `{m.method}`)" for m in scn.models) + ". "
        '"never": θ did not stay within 2 % of θd to the end of the run; "–": the run failed.',
        "",
        "Relative difference from the paper ((ours − paper)/|paper|):",
        "",
        "| controller | model | response time | max deformation rate | mean M | mean τ |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        d = r["rel_diff"]
        lines.append(
            f"| {r['controller']} | {r['model']} | "
            + " | ".join(("–" if d[k] is None else f"{100 * d[k]:+.0f} %") for k in TABLE2_METRICS)
            + " |"
        )
    lines += [
        "",
        "The paper's claim \"at least 30 % faster\" (proposed response time ≤ 0.7 × the other's):",
        "",
        "| model | against | proposed [s] | other [s] | holds |",
        "|---|---|---|---|---|",
    ]
    for f in faster:
        lines.append(
            f"| {f['model']} | {f['against']} | {fmt_value(f['proposed'])} | {fmt_value(f['other'])} | "
            f"{'yes' if f['at_least_30pct_faster'] else ('no' if f['at_least_30pct_faster'] is False else '–')} |"
        )
    return "\n".join(lines) + "\n"


def write_report(
    out,
    summaries,
    rows,
    faster,
    figs,
    grid="paper",
    disturbance="constant",
    t_final=FULL_T_FINAL,
    p: Manipulator = PAPER,
    reference="step",
    scenario: Scenario | None = None,
    findings: dict | None = None,
) -> str:
    """Write ``out/report.md`` (next to the run's table2.md); returns its path.

    ``scenario`` is the run's (:func:`flexmodal.reproduce.scenario`); without it one is assembled
    from ``grid``, ``disturbance``, ``t_final`` and ``reference``, with the models of
    ``summaries``. ``rows`` and ``faster`` are in table2.md already.
    """
    if scenario is None:  # the models of the summaries, in their order: the first is the full one
        seen = dict.fromkeys((s["spec"], s["method"], s.get("model", "")) for s in summaries)
        models = tuple(ModelRun(sp, me, "reduced" if i else "full", na) for i, (sp, me, na) in enumerate(seen))
        end = reference_end(parse_reference(reference, THETA_FINAL), max(float(t_final), 1.0))
        scenario = Scenario(reference, float(t_final), grid, disturbance, models=models, reference_end=end)
    with open(os.path.join(out, "table2.md")) as fh:
        table = fh.read()
    text = render_report(scenario, summaries, figs, table, p, findings or paper_findings(p))
    return atomic_write(os.path.join(out, "report.md"), lambda fh: fh.write(text))
