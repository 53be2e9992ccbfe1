"""The loop as it is built: each law's delay margin on the PDE and its largest stable sample time,
against the beam's own Kelvin–Voigt damping (docs/spillover.md §10; ``flexmodal loop``,
``studies/implementation.py``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from flexmodal.analysis.sampled_limit import converged_sample_time
from flexmodal.controllers.adaptive import AdaptiveBoundary
from flexmodal.controllers.base import Controller
from flexmodal.controllers.boundary import BoundaryPD
from flexmodal.controllers.linear import linearize
from flexmodal.controllers.nn import RBFNN
from flexmodal.controllers.rbf import BoundaryPDRBF
from flexmodal.params import Manipulator, check_manipulator
from flexmodal.pde.transcendental import pde_model

__all__ = ["KELVIN_VOIGT", "ImplementationRow", "default_laws", "implementation_table", "table_markdown"]

#: The Kelvin–Voigt constants c [s] of the table: none, and two that a steel or aluminium link may have.
KELVIN_VOIGT = (0.0, 1e-4, 1e-3)


def default_laws() -> dict[str, Controller]:
    """The table's laws by name: BoundaryPD with and without m·l_xxxt(L) ("BoundaryPD/no-m"),
    BoundaryPDRBF, AdaptiveBoundary and RBFNN, with their default gains (each linearized at rest:
    every margin here is a small-signal one).
    """
    return {
        "BoundaryPD": BoundaryPD(),
        "BoundaryPD/no-m": BoundaryPD(tip_rate_term=False),
        "BoundaryPDRBF": BoundaryPDRBF(),
        "AdaptiveBoundary": AdaptiveBoundary(),
        "RBFNN": RBFNN(),
    }


@dataclass(frozen=True)
class ImplementationRow:
    """One law at one Kelvin–Voigt constant.

    Attributes
    ----------
    law : str
    kelvin_voigt : float
        c [s].
    zeta1 : float
        Mode 1's damping ratio (the PDE's open loop, hub free; exactly c·ω₁/2 for Kelvin–Voigt alone).
    delay_margin : float
        The PDE's delay margin [s] (both outputs delayed).
    omega : float
        Its crossing frequency [rad/s] (inf: a high-frequency mechanism; NaN: no crossing).
    mechanism : str
        Why the margin is what it is.
    sample_time : float
        Largest stable ZOH sample time [s] on the finest ``fem:N`` (the PDE's limit when converged).
    sample_converged : bool
    sample_note : str
        The convergence over the grids, or why it could not be computed.
    tip_rate : str
        How a sampled law takes the tip-shear rate: "difference" (a backward difference of the
        sampled force-balance shear, which is all a rig has) or "not read" (the law does not read it).
    """

    law: str
    kelvin_voigt: float
    zeta1: float
    delay_margin: float
    omega: float
    mechanism: str
    sample_time: float
    sample_converged: bool
    sample_note: str
    tip_rate: str

    def as_dict(self) -> dict:
        return asdict(self)


def implementation_table(
    p: Manipulator, laws=None, kelvin_voigt=KELVIN_VOIGT, sizes=(10, 20, 40), theta_d: float = 0.5
) -> list[ImplementationRow]:
    """Delay margin (PDE, exact) and largest sample time (converged over ``fem:N``, N in ``sizes``)
    of every law at every Kelvin–Voigt constant (``p``'s other damping kept).

    Parameters
    ----------
    p : Manipulator
    laws : mapping str -> Controller, optional
        Default :func:`default_laws`.
    kelvin_voigt : sequence of float
        c [s], each >= 0.
    sizes : sequence of int
        The element counts of the sample-time convergence.
    """
    p = check_manipulator(p)
    laws = default_laws() if laws is None else dict(laws)
    rows = []
    for c in kelvin_voigt:
        pc = p.with_(kelvin_voigt=float(c))
        pde = pde_model(pc)
        zeta1 = float(pde.damping_ratios(1)[0]) if pc.damped else 0.0
        for label, law in laws.items():
            try:
                m = pde.delay_margin(law, theta_d)
                margin, omega, mechanism = m.delay, m.omega, m.mechanism
            except ValueError as exc:  # e.g. a loop unstable without delay
                margin, omega, mechanism = math.nan, math.nan, f"not decided: {exc}"
            reads_rate = "lxxx_L_t" in linearize(law, pc, theta_d).minimal()[0].signals
            tip_rate = "difference" if reads_rate else "not read"
            try:
                rate = "difference" if reads_rate else "measured"
                st = converged_sample_time(pc, law, sizes=sizes, theta_d=theta_d, tip_rate=rate)
                sample, conv, note = st.limit, st.converged, st.note
            except ValueError as exc:
                sample, conv, note = math.nan, False, f"not decided: {exc}"
            rows.append(
                ImplementationRow(label, float(c), zeta1, margin, omega, mechanism, sample, conv, note, tip_rate)
            )
    return rows


def _ms(x: float) -> str:
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "inf"
    return "0" if x == 0 else f"{1e3 * x:.4g}"


def table_markdown(rows) -> str:
    """The table as markdown: margins and sample times in ms."""
    out = [
        "| law | c [s] | ζ₁ | delay margin [ms] | at ω [rad/s] | max sample time [ms] | converged | tip rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        w = "—" if not math.isfinite(r.omega) else f"{r.omega:.4g}"
        out.append(
            f"| {r.law} | {r.kelvin_voigt:g} | {r.zeta1:.3g} | {_ms(r.delay_margin)} | {w} | {_ms(r.sample_time)} | "
            f"{'yes' if r.sample_converged else 'no'} | {r.tip_rate} |"
        )
    return "\n".join(out)
