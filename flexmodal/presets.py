r"""Ready-made plants and loops (docs/presets.md).

:data:`QUANSER_FLEXIBLE_LINK` is the Quanser Rotary Flexible Link (a steel strip on the SRV02 hub)
as a :class:`~flexmodal.Manipulator`, from the numbers of its lab manual; :data:`QUANSER_LOOP`
is the loop that rig runs (500 Hz, the hub's torque limit, its encoder). :func:`quanser_gains`
gives each law gains re-scaled from Table 1's to this plant, and :func:`quanser_table` runs every
law through the loop (the table of docs/presets.md comes from it).

The strip: :math:`I = b h^3/12`, :math:`EI = E I`, :math:`\rho = m_{link}/L`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from flexmodal.controllers import build_controller
from flexmodal.engine.integrate import SimulationDiverged
from flexmodal.engine.result import SETTLING_BAND
from flexmodal.engine.run import simulate
from flexmodal.loop import Loop, encoder
from flexmodal.params import PAPER, Manipulator
from flexmodal.specs import build_model

__all__ = [
    "QUANSER_BEQ",
    "QUANSER_E",
    "QUANSER_ENCODER_COUNTS",
    "QUANSER_FLEXIBLE_LINK",
    "QUANSER_GEAR_EFFICIENCY",
    "QUANSER_GEAR_RATIO",
    "QUANSER_JEQ",
    "QUANSER_LAWS",
    "QUANSER_LENGTH",
    "QUANSER_LINK_MASS",
    "QUANSER_LOOP",
    "QUANSER_MEASURED_F1",
    "QUANSER_MOTOR_EFFICIENCY",
    "QUANSER_RATE_FILTER",
    "QUANSER_SAMPLE_TIME",
    "QUANSER_STRIP_THICKNESS",
    "QUANSER_STRIP_WIDTH",
    "QUANSER_TORQUE_LIMIT",
    "quanser_gains",
    "quanser_markdown",
    "quanser_table",
]

# --- the link (the lab manual's numbers) -----------------------------------------------------------
#: Length of the flexible strip [m].
QUANSER_LENGTH = 0.419
#: Width b and thickness h of the steel strip [m].
QUANSER_STRIP_WIDTH = 2.083e-2
QUANSER_STRIP_THICKNESS = 8.128e-4
#: Young's modulus of the steel [Pa].
QUANSER_E = 200e9
#: Mass of the link [kg] (so rho = mass / L).
QUANSER_LINK_MASS = 0.065
#: Equivalent hub inertia Jeq [kg·m²] and viscous hub friction Beq [N·m·s/rad] of the SRV02 (high gear).
QUANSER_JEQ = 0.00208
QUANSER_BEQ = 0.015
#: The manual's measured first natural frequency of the link [Hz].
QUANSER_MEASURED_F1 = 3.0

_I = QUANSER_STRIP_WIDTH * QUANSER_STRIP_THICKNESS**3 / 12.0

#: The Quanser Rotary Flexible Link: EI = E b h³/12 ≈ 0.186 N·m², ρ = 0.065/0.419 ≈ 0.155 kg/m,
#: L = 0.419 m, I_m = Jeq, no payload (m = 0), hub friction Beq, no material damping.
QUANSER_FLEXIBLE_LINK = Manipulator(
    EI=QUANSER_E * _I,
    rho=QUANSER_LINK_MASS / QUANSER_LENGTH,
    L=QUANSER_LENGTH,
    Im=QUANSER_JEQ,
    m=0.0,
    hub_damping=QUANSER_BEQ,
)

# --- the loop ------------------------------------------------------------------------------------------
#: The rig's sample time [s]: a 500 Hz control loop.
QUANSER_SAMPLE_TIME = 2e-3
#: Torque limit at the hub [N·m]: the amplifier's voltage and current limits through the gearbox
#: (about 3 N·m by the manual's numbers).
QUANSER_TORQUE_LIMIT = 3.0
#: SRV02 gearbox: total gear ratio (high gear) and the motor and gearbox efficiencies; they enter
#: the torque limit above, and Jeq and Beq are already referred to the load shaft.
QUANSER_GEAR_RATIO = 70
QUANSER_MOTOR_EFFICIENCY = 0.69
QUANSER_GEAR_EFFICIENCY = 0.90
#: Hub encoder counts per revolution (1024 lines in quadrature).
QUANSER_ENCODER_COUNTS = 4096
#: Time constant [s] of the filter on the differenced rates: one sample.
QUANSER_RATE_FILTER = 2e-3

#: The loop the rig runs (docs/simulation.md §7): the law at 500 Hz, its output held and applied
#: within the sample (no further latency), the hub torque saturated, θ read through the encoder,
#: rates as filtered backward differences (a force-balance tip shear has no exact sampled rate).
QUANSER_LOOP = Loop(
    sample_time=QUANSER_SAMPLE_TIME,
    delay=0.0,
    saturation={"tau": QUANSER_TORQUE_LIMIT},
    quantization={"theta": encoder(QUANSER_ENCODER_COUNTS)},
    rate_estimate=("difference", QUANSER_RATE_FILTER),
)

# --- gains ----------------------------------------------------------------------------------------------
#: The rows of :func:`quanser_table`: label, law (the registry's name), gains beside
#: :func:`quanser_gains`, and a payload [kg] replacing the plant's (None: the plant's own). The
#: last row gives the proposed law the smallest payload with which the library runs it on a
#: force-balance tip (1 g; at m = 0 it is refused).
QUANSER_LAWS: tuple = (
    ("BoundaryPD", "BoundaryPD", {}, None),
    ("BoundaryPD/no-m", "BoundaryPD", {"tip_rate_term": False}, None),
    ("BoundaryPDRBF", "BoundaryPDRBF", {}, None),
    ("AdaptiveBoundary", "AdaptiveBoundary", {}, None),
    ("RBFNN", "RBFNN", {}, None),
    ("BoundaryPDRBF, m = 1 g", "BoundaryPDRBF", {}, 1e-3),
)


def quanser_gains(p: Manipulator = QUANSER_FLEXIBLE_LINK, reference: Manipulator = PAPER) -> dict:
    r"""Gains of every law for ``p``, scaled from their defaults (chosen for ``reference``, Table 1).

    * Hub gains (kp, kd; RBFNN's hub K2) by the ratio of rigid-body inertias J_p / J_ref, so the
      rigid closed loop :math:`J s^2 + k_d s + k_p` keeps its poles; the learning and adaptation
      gains (λ, Γ, γ) by the same ratio (their outputs are torques).
    * Tip velocity gains (k; RBFNN's tip K2) = EI/2: on a massless tip (m = 0) the tip shear a law
      reads is its own force, EI l_xxx(L) = −F, so the sampled tip law
      :math:`F_k = -k(l_t - l_{xxx}) = \dots - (k/EI) F_{k-1}` is stable only for k < EI, at any T.
    * Masses (the adaptive law's m̂(0) and bounds) by the ratio of link masses ρL.
    * RBFNN's K1 (1/s) unchanged.
    """
    s = p.J / reference.J
    sm = (p.rho * p.L) / (reference.rho * reference.L)
    k_tip = p.EI / 2
    pd = {"kp": 60.0 * s, "kd": 30.0 * s, "k": k_tip}
    return {
        "BoundaryPD": dict(pd),
        "BoundaryPDRBF": {**pd, "learning_rate": 200.0 * s},
        "AdaptiveBoundary": {**pd, "gamma": 200.0 * s, "m_hat0": 0.1 * sm, "m_bounds": (0.01 * sm, 1.0 * sm)},
        "RBFNN": {"k1": (2.0, 2.0), "k2": (30.0 * s, k_tip), "gamma": 200.0 * s},
    }


def _verdict(r, theta_d: float, L: float, limit: float) -> str:
    tail = r.t >= r.t[-1] - 1.0
    e = np.abs(r["theta"] - theta_d)[tail].max()
    y = np.abs(r["yL"])[tail].max()
    if not (e <= SETTLING_BAND * abs(theta_d) and y <= SETTLING_BAND * abs(theta_d) * L):
        return "runs away"
    at_limit = np.mean(np.abs(r["tau"][tail]) >= limit * (1 - 1e-12))
    return "limit cycle" if at_limit >= 0.01 else "stable"


def _one(model, law, t_final, theta_d, loop, p) -> dict:
    try:
        r = simulate(model, law, t_final, dt=loop.sample_time, theta_d=theta_d, loop=loop)
    except SimulationDiverged as exc:
        return {"verdict": "diverged", "error": str(exc)}
    except ValueError as exc:
        return {"verdict": "refused", "error": str(exc)}
    m = r.metrics()
    limit = loop.limits["saturation"].get("tau", math.inf)
    return {
        "verdict": _verdict(r, theta_d, p.L, limit),
        "peak_tau": float(np.abs(r["tau"]).max()),
        "peak_F": float(np.abs(r["F"]).max()),
        "saturated_fraction": float(np.mean(np.abs(r["tau"]) >= limit * (1 - 1e-12))),
        "response_time": m["response_time"],
        "peak_tip_deflection": m["peak_tip_deflection"],
        "final_error": m["final_error"],
    }


def _ideal(model, law, t_final, theta_d) -> dict:
    try:
        r = simulate(model, law, t_final, dt=QUANSER_SAMPLE_TIME, theta_d=theta_d)
    except (SimulationDiverged, ValueError, RuntimeError) as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    m = r.metrics()
    return {"response_time": m["response_time"], "peak_tau": float(np.abs(r["tau"]).max())}


def quanser_table(
    model: str = "fem:8",
    t_final: float = 5.0,
    theta_d: float = 0.5,
    p: Manipulator = QUANSER_FLEXIBLE_LINK,
    loop: Loop = QUANSER_LOOP,
) -> list:
    """Every law of :data:`QUANSER_LAWS` with :func:`quanser_gains` on ``p``, through ``loop``.

    Each law runs a ``theta_d`` step for ``t_final`` s on ``model`` through the loop, and once
    through the ideal loop (continuous, exact rates). A law the library refuses on this model is
    recorded with the reason ("refused"); where the refusal is the zero m·l_xxxt(L) term of a
    massless tip, the same law without the term (identical at m = 0) runs in its place.

    Returns
    -------
    list of dict
        One row per law: ``label``, ``law``, ``gains``, ``model``, ``m`` (the payload run),
        ``verdict`` (stable, limit cycle, runs away, diverged, refused), ``peak_tau`` [N·m],
        ``peak_F`` [N], ``saturated_fraction``,
        ``response_time`` [s] (2 % band), ``peak_tip_deflection`` [m], ``final_error`` [rad],
        ``ideal`` (the ideal loop's response time and peak torque, or its error), ``note``,
        ``wall_time`` [s].
    """
    base, gains = p, quanser_gains(p)
    rows = []
    for label, name, extra, payload in QUANSER_LAWS:
        t0 = time.perf_counter()
        p = base if payload is None else base.with_(m=payload)
        mdl = build_model(model, p)
        kw = {**gains[name], **extra}
        law = build_controller(name, **kw)
        note = ""
        out = _one(mdl, law, t_final, theta_d, loop, p)
        if out["verdict"] == "refused" and p.m == 0 and getattr(law, "tip_rate_term", False):
            first = out["error"].split(" (it has")[0]
            kw = {**kw, "tip_rate_term": False}
            law = build_controller(name, **kw)
            out = _one(mdl, law, t_final, theta_d, loop, p)
            note = (
                f"with its m·l_xxxt(L) term (0 at m = 0, but still read) refused: {first}; run without it, the same "
                "law at m = 0"
            )
            if out["verdict"] == "refused":
                note += f", and refused again: {out['error'].split(';')[0]}"
        elif out["verdict"] == "refused":
            note = out["error"].split(";")[0]
        rows.append(
            {
                "label": label,
                "law": name,
                "gains": kw,
                "model": mdl.name,
                "m": p.m,
                **out,
                "ideal": _ideal(mdl, law, t_final, theta_d),
                "note": note,
                "wall_time": time.perf_counter() - t0,
            }
        )
    return rows


def _g(v, nd=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, float) and math.isinf(v):
        return "never"
    return f"{v:.{nd}g}"


def quanser_markdown(rows) -> str:
    """The table of docs/presets.md from :func:`quanser_table`'s rows."""
    lines = [
        "| law | gains | 500 Hz loop | peak τ [N·m] | at the limit | response time [s] | ideal loop: response [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        g = ", ".join(
            f"{k} = {_g(v) if not isinstance(v, tuple) else '(' + ', '.join(_g(x) for x in v) + ')'}"
            for k, v in r["gains"].items()
            if k != "tip_rate_term"
        )
        if r["gains"].get("tip_rate_term") is False:
            g += ", no m·l_xxxt"
        verdict = r["verdict"]
        if verdict == "diverged":
            t = r["error"].split("at t = ")[1].split(" s")[0] if "at t = " in r["error"] else "?"
            verdict = f"diverged at t = {t} s"
        ideal = r["ideal"]
        if "response_time" in ideal:
            ide = _g(ideal["response_time"])
        else:
            ide = "refused" if ideal["error"].startswith("ValueError") else ideal["error"].split(":")[0]
        sat = f"{100 * r['saturated_fraction']:.2g} %" if "saturated_fraction" in r else "–"
        lines.append(
            f"| {r['label']} | {g} | {verdict} | {_g(r.get('peak_tau'))} | {sat} | {_g(r.get('response_time'))} "
            f"| {ide} |"
        )
    notes = [f"- {r['label']}: {r['note']}" for r in rows if r["note"]]
    return "\n".join(lines + ([""] + notes if notes else [])) + "\n"
