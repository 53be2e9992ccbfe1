"""The reproduction's report.md: results, assumptions, and the paper errors flexmodal found."""

from __future__ import annotations

import os

import numpy as np

from flexmodal.io import atomic_write
from flexmodal.params import Manipulator
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.controllers import BoundaryPD
from flexmodal.pde.fd import fd_model
from flexmodal.engine.integrate import explicit_step_limit
from flexmodal.reference import parse_reference
from flexmodal.lyapunov import best_decay, conditions

__all__ = ["write_report", "paper_findings"]


def paper_findings(p: Manipulator) -> dict:
    """Numbers behind the report's "errors in the paper" section, computed here."""

    cl = ClosedLoop(fd_model(p, 100), BoundaryPD(60, 30, 20))
    lim = explicit_step_limit(cl)
    lam = np.linalg.eigvals(cl.jacobian(cl.equilibrium()))
    printed = conditions(p, 60, 30, 20, 0.25, "paper")
    best = best_decay(p, 60, 30, 20, "corrected")
    cl10 = ClosedLoop(fd_model(p, 10), BoundaryPD(60, 30, 20))
    return {
        "explicit_limit_fd100": lim, "paper_dt_over_limit": 5e-4 / lim,
        "fastest_closed_loop_eigenvalue_fd100": float(np.abs(lam).max()),
        "min_dx_for_paper_dt": float(np.sqrt(2 * p.wave_speed * 5e-4)),
        "explicit_limit_fd10": explicit_step_limit(cl10),
        "eps1_printed_alpha_0.25": printed.eps1, "printed_failing": list(printed.failing),
        "corrected_best_decay": best.decay_rate, "corrected_best_alpha": best.alpha,
    }


def write_report(out, summaries, rows, faster, figs, grid, disturbance, t_final, p: Manipulator, reference="step"):
    f = paper_findings(p)
    md = open(os.path.join(out, "table2.md")).read()
    failed = [s for s in summaries if "error" in s]
    lines = [
        "# flexmodal reproduction of Pei et al., Micromachines 2021, 12, 799", "",
        f"Scenario: θ_d: {parse_reference(reference, 0.5).describe()} from rest (`--reference {reference}`; the "
        "default is the reference of the best reading of the Table 2 audit, docs/reproduction.md §5), t_final = {t_final:g} s, dt = 5e-4 s, disturbance preset "
        f"`{disturbance}`, grid `{grid}`. Parameters (Table 1): EI = {p.EI:g} N·m², ρ = {p.rho:g} kg/m, L = {p.L:g} m, "
        f"I_m = {p.Im:g} kg·m², m = {p.m:g} kg.", "",
        "Files: [table2.md](table2.md), [table2.json](table2.json), runs in `runs/*.npz` "
        "(load with `flexmodal.load_result`).", "",
        "## Table 2, ours against the paper", "", md, "",
        "## Figures", "",
    ]
    for ctrl in dict.fromkeys(s["controller"] for s in summaries):
        lines.append(f"**{ctrl}**: " + ", ".join(f"[{n.split('_')[0]}]({n})" for n in figs if n.endswith(f"_{ctrl}.png")))
        lines.append("")
    if failed:
        lines += ["## Runs that did not complete", ""]
        lines += [f"- {s['controller']} on {s['model']} ({s['method']}): {s['error']}" for s in failed]
        lines.append("")
    lines += [
        "## Assumptions (the paper does not state these)", "",
        "- Disturbances: `constant` is p1 = +0.5 N·m, p2 = −0.5 N, chosen to match Table 2's sign pattern; "
        "`sinusoidal` is d(t) = 0.1 + 0.1 sin πt + 0.1 sin 2πt + 0.1 sin 3πt with p1 = d, p2 = −d (spec §8). "
        "Both are guesses.",
        "- The proposed law uses the consistent compensator sign (τ = … − p̂1, F = … − p̂2); the printed '+p̂' "
        "is `BoundaryPDRBF(paper_sign=True)`. Weight law Ŵ_t = λ[φ·(e_t + αe) − σŴ] with λ = 200 (the paper's "
        "unexplained λ read as the learning gain), α = 0 and σ = 0.01 (σ-modification, not in the paper).",
        "- Ref. [5] is reconstructed as boundary PD with a payload-mass estimate m̂ (γ = 200, m̂(0) = 0.1 kg, "
        "projection onto [0.01, 1] kg); ref. [8] as He-style NN backstepping on (θ, l(L)) with K1 = diag(2, 2), "
        "K2 = diag(30, 20), Γ = 200 and the proposed law's RBF network (docs/controllers.md).",
        "- The paper's 'deformation rate' is read as the tip deformation rate y_t(L); 'response time' as the 2 % "
        "settling time of θ; 'mean M' and 'mean τ' as time averages over the run.",
        f"- Grid: the full model is FD with {'100 segments (dx = 0.01, the paper' + chr(39) + 's)' if grid == 'paper' else '20 segments'}, "
        "integrated with a stiffly stable scheme at dt = 5e-4 (docs/simulation.md); the 10-segment grid runs the "
        "explicit leapfrog of the literature, on which dt = 5e-4 is stable.", "",
        "## Errors in the paper that flexmodal found", "",
        f"1. **The stated grid is unstable for an explicit scheme.** On dx = 0.01 the leapfrog limit is "
        f"dt ≤ 2/ω_max = {f['explicit_limit_fd100']:.3g} s; the paper's dt = 5e-4 is "
        f"{f['paper_dt_over_limit']:.0f}× over it (dt = 5e-4 needs dx ≥ {f['min_dx_for_paper_dt']:.3f} m). With the "
        f"tip law's m·l_xxxt(L) term the closed loop's fastest eigenvalue is {f['fastest_closed_loop_eigenvalue_fd100']:.3g} "
        f"1/s, so only a stiffly stable integrator runs the paper's step. On 10 segments the limit is "
        f"{f['explicit_limit_fd10']:.3g} s, so the paper's dt fits a 10-segment grid.",
        f"2. **The Lyapunov conditions are infeasible as printed.** ε1 = α(3/2 − 2L² − 2L³/EI) = "
        f"{f['eps1_printed_alpha_0.25']:.4g} at α = 0.25, negative for every α > 0 when L = 1 m. The corrected set "
        + (f"(docs/lyapunov.md) certifies λ = {f['corrected_best_decay']:.3g} 1/s at α = {f['corrected_best_alpha']:.3g}."
           if f["corrected_best_decay"] is not None else
           "(docs/lyapunov.md) certifies no decay rate for these parameters: no α satisfies it."),
        "3. **The compensator sign doubles the disturbance.** The hub equation is I_m θ_tt = τ + p1 + EI y_xx(0); with "
        "τ = … + p̂1 and p̂1 ≈ p1 the disturbance is doubled, not cancelled. The paper's eq. (26) drops a +p1 term, "
        "which hides this. flexmodal uses τ = … − p̂1 by default.",
        "4. The paper's Table 2 'N·m' for M is a unit error: M is a tip force in N.", "",
        "## Why the numbers differ from the paper", "",
        "The paper's initial torque is kp·θ_d = 30 N·m on a 0.32 kg·m² arm, so tip deformation rates of about 1 m/s "
        "follow from its own parameters; its Table 2 rates (0.03–0.2 m/s) cannot come from this scenario. The "
        "paper's reference, its definition of deformation rate, its disturbances and the comparison laws' details are "
        "not given, so Table 2 can be matched only qualitatively (ranking and sign pattern). See docs/reproduction.md.",
    ]
    text = "\n".join(lines) + "\n"
    atomic_write(os.path.join(out, "report.md"), lambda fh: fh.write(text))
