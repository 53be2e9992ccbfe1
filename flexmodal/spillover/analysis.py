r"""Spillover studies: designs on reduced models closed on full models, and the closed-loop decay
rate against discretization (docs/spillover.md).

A design made on an N-mode model acts on the truth model's residual modes :math:`r > N` through
its inputs (control spillover, :math:`B_r = \Phi_r^T B`) and sees them through its measurements
(observation spillover, :math:`C_r = C\Phi_r`). With both nonzero, an observer-based design can
destabilize modes it does not know about (Balas 1978); a collocated boundary law cannot, as long
as the model measures what the law assumes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from flexmodal.analysis.linearize import closed_loop_poles, max_real
from flexmodal.controllers import BoundaryPD, Controller, build_controller
from flexmodal.controllers.observer import design_lqg
from flexmodal.params import (
    PAPER,
    Manipulator,
    check_analysable,
    check_array,
    check_bool,
    check_count,
    check_manipulator,
    check_model,
    check_names,
    check_positive,
)
from flexmodal.reductions.modal import lowest_modes
from flexmodal.specs import build_model, parse_spec
from flexmodal.sweep import run_sweep
from flexmodal.system import INPUTS

__all__ = [
    "BOUNDARY_LAWS",
    "PDE_DECAY_POLES",
    "STABILITY_TOL",
    "TRUTH_POLES",
    "SpilloverStudy",
    "boundary_law_table",
    "check_specs",
    "decay_table",
    "modal_form",
    "residual_couplings",
    "study",
    "top_decay",
]

#: A truth model with infinitely many eigenvalues (the PDE) is judged on its TRUTH_POLES + (the
#: design loop's size) lowest eigenvalues (max Re); ``high_frequency_damping`` is recorded beside.
TRUTH_POLES = 40

#: A closed loop counts as unstable when max Re(lambda) exceeds this [1/s]: well above the
#: eigenvalue solver's round-off on the largest models used here (|lambda| <= 4e5 rad/s).
STABILITY_TOL = 1e-6

#: The laws of the boundary-law table: label -> (law name in flexmodal.controllers.LAWS, gains).
BOUNDARY_LAW_GAINS = {
    "BoundaryPD": ("BoundaryPD", {"kp": 60, "kd": 30, "k": 20}),
    "BoundaryPD-no-rate": ("BoundaryPD", {"kp": 60, "kd": 30, "k": 20, "tip_rate_term": False}),
    "BoundaryPDRBF": ("BoundaryPDRBF", {}),
    "AdaptiveBoundary": ("AdaptiveBoundary", {}),
    "RBFNN": ("RBFNN", {}),
    "JointPD": ("JointPD", {"kp": 60, "kd": 30}),
}

#: label -> a function building that law (the table above through build_controller).
BOUNDARY_LAWS = {label: partial(build_controller, name, **gains) for label, (name, gains) in BOUNDARY_LAW_GAINS.items()}


def modal_form(truth, n):
    """The first n elastic modes of ``truth`` as (omega, B (n, 4) over the inputs, C: name -> (n,)).

    A model with its own ``modal_form`` (the PDE: the exact shapes) answers itself; a second-order
    model is put in its mass-normalized modes (B_r = φ_rᵀB, C_r = C_y φ_r, a rate row on the velocity).
    """
    check_analysable(truth, "truth")
    n = check_count("n", n, 1)
    if hasattr(truth, "modal_form"):
        return truth.modal_form(n)
    if not hasattr(truth, "M"):
        raise ValueError(f"residual couplings need a second-order truth model or the PDE, got {truth.name!r}")
    lam, V = lowest_modes(truth, n)
    V = V[:, 1:]
    C = {y: o.cq @ V + o.cv @ V for y, o in truth.outputs.items()}
    return np.sqrt(lam[1:]), V.T @ truth.B, C


def residual_couplings(truth, n_design, inputs=("tau",), outputs=("lL",), n_residual=6) -> list:
    r"""Control and observation spillover of the truth model's modes n_design+1 … n_design+n_residual.

    For mass-normalized truth mode :math:`\phi_r` (the PDE: its exact shapes, ``modal_form``):
    :math:`\|B_r\| = \|\phi_r^T B_u\|` over the design's inputs and :math:`\|C_r\| = \|C_y\phi_r\|`
    over its measurements (position rows; a rate measurement uses the same row on the velocity).
    """
    check_analysable(truth, "truth")
    n_design = check_count("n_design", n_design, 0)
    n_residual = check_count("n_residual", n_residual, 1)
    inputs = check_names("inputs", inputs, INPUTS, "input")
    outputs = check_names("outputs", outputs, getattr(truth, "output_names", None), "measurement")
    w, B, C = modal_form(truth, n_design + n_residual)
    iu = [INPUTS.index(u) for u in inputs]
    out = []
    for j in range(n_design, min(n_design + n_residual, len(w))):
        b = np.linalg.norm(B[j, iu])
        c = np.linalg.norm([C[y][j] for y in outputs])
        out.append({"mode": j + 1, "omega": float(w[j]), "B_norm": float(b), "C_norm": float(c)})
    return out


def _moved(truth, poles, couplings):
    """For each residual mode, the closed-loop pole nearest to its open-loop +i omega."""
    for rec in couplings:
        target = 1j * rec["omega"]
        up = poles[poles.imag > 0] if np.any(poles.imag > 0) else poles
        k = int(np.argmin(np.abs(up - target)))
        rec["closed_loop_pole"] = [float(up[k].real), float(up[k].imag)]
        rec["shift"] = float(abs(up[k] - target))
        rec["real_part"] = float(up[k].real)
    return couplings


@dataclass
class SpilloverStudy:
    """Records of one study (one per design model), printable and JSON-serializable."""

    records: list = field(default_factory=list)

    def __str__(self):
        lines = [f"{'design':<24}{'truth':<14}{'controller':<20}{'max Re design':>15}{'max Re truth':>15}  verdict"]
        for r in self.records:
            verdict = (
                "SPILLOVER: stable on design, unstable on truth"
                if r["stable_on_design"] and not r["stable_on_truth"]
                else "stable on both"
                if r["stable_on_design"] and r["stable_on_truth"]
                else "unstable on design"
                if not r["stable_on_design"]
                else ""
            )
            lines.append(
                f"{r['design']:<24}{r['truth']:<14}{r['controller']:<20}{r['max_real_design']:>15.4g}"
                f"{r['max_real_truth']:>15.4g}  {verdict}"
            )
        return "\n".join(lines)

    def to_dict(self):
        return {"records": self.records}


def pde_spectrum(pde, controller, n):
    """(the n lowest closed-loop roots, the high-frequency branch's limit Re s) of the PDE model.

    Undamped: the branch of docs/model.md §6.4 bounds the rest of the spectrum. Damped: the upper
    spectrum is the beam's own damping (Re s → −∞ along the Kelvin–Voigt branch, docs/model.md
    §6.6) and there is no branch limit (None); the Kelvin–Voigt beam allows counting circles up to
    |s| < 1/(2c) only: the roots that can be counted (``PDEModel.countable_poles``).
    """
    if not pde.p.damped:
        return closed_loop_poles(pde, controller, n=n), pde.high_frequency_damping(controller)
    return pde.countable_poles(controller, n), None


def _record(design_model, truth, controller, label, inputs, outputs, n_residual, keep_poles=True):
    pd = closed_loop_poles(design_model, controller)
    hf = None
    if hasattr(truth, "high_frequency_damping"):  # infinitely many eigenvalues: the lowest, and the branch
        pt, hf = pde_spectrum(truth, controller, TRUTH_POLES + len(pd))
    else:
        pt = closed_loop_poles(truth, controller)
    mrd, mrt = max_real(pd), max_real(pt)
    n_design = design_model.n_dof - 1 if hasattr(design_model, "n_dof") else None  # elastic modes
    rec = {
        "design": design_model.name,
        "n_design": n_design,
        "truth": truth.name,
        "controller": label,
        "stable_on_design": bool(mrd < STABILITY_TOL),
        "stable_on_truth": bool(mrt < STABILITY_TOL),
        "max_real_design": mrd,
        "max_real_truth": mrt,
        "spillover_margin": -mrt,
    }
    if hf is not None:
        rec["truth_high_frequency_limit"] = hf
    if n_design is not None:
        rec["residual"] = _moved(truth, pt, residual_couplings(truth, n_design, inputs, outputs, n_residual))
    if keep_poles:
        rec["poles_design"] = [[float(z.real), float(z.imag)] for z in pd]
        rec["poles_truth"] = [[float(z.real), float(z.imag)] for z in pt]
    return rec


def study(
    design_models,
    truth_model,
    design="lqg",
    inputs=("tau",),
    outputs=("lL",),
    n_residual=6,
    keep_poles=True,
    **design_kwargs,
) -> SpilloverStudy:
    """Design on each reduced model, close the loop on ``truth_model``, compare.

    Parameters
    ----------
    design_models : model or sequence of models
        The models the designs are made on (e.g. ``assumed_modes(p, N)`` for several N).
    truth_model : model
        The model the loops are closed on (``fem_model(p, 40)``, ``fd_model(p, 100)``, ...).
    design : "lqg" or Controller
        ``"lqg"``: modal LQR plus Kalman observer (:func:`flexmodal.controllers.observer.design_lqg`)
        from ``inputs`` to the (non-collocated) ``outputs``, one per design model; a Controller
        (a boundary law) is run unchanged on both models.
    inputs, outputs : str or sequence of str
        The design's inputs (of ``tau, F, p1, p2``) and measurements (of the truth's); the
        residual couplings are taken over them.
    n_residual : int
        Residual modes recorded per design, >= 1.
    keep_poles : bool
        Record every pole of both loops.
    **design_kwargs
        Passed to :func:`~flexmodal.controllers.observer.design_lqg` (``design="lqg"`` only).

    Raises
    ------
    TypeError, ValueError
        Before the first design: a model that is not a flexmodal model (``None`` included), an
        empty ``design_models``, an unknown ``design``, ``design_kwargs`` with a Controller,
        unknown or repeated signal names, a bad count.
    """
    if hasattr(design_models, "first_order") or hasattr(design_models, "closed_loop_poles"):  # one model
        design_models = [design_models]
    if design_models is None or isinstance(design_models, (str, bytes)) or not hasattr(design_models, "__iter__"):
        raise TypeError(f"design_models must be a model or a sequence of models, got {type(design_models).__name__}")
    if isinstance(design, str):
        if design != "lqg":
            raise ValueError(f"design must be 'lqg' or a flexmodal Controller, got {design!r}")
    elif not isinstance(design, Controller):
        raise TypeError(f"design must be 'lqg' or a flexmodal Controller, got {type(design).__name__}")
    elif design_kwargs:
        raise ValueError(f"{sorted(design_kwargs)} set the LQG design (design='lqg'); a Controller is run as given")
    check = check_model if design == "lqg" else check_analysable  # an LQG design needs a finite state
    design_models = [check(dm, f"design_models[{i}]") for i, dm in enumerate(design_models)]
    if not design_models:
        raise ValueError("design_models is empty: give at least one model to design on")
    check_analysable(truth_model, "truth_model")
    inputs = check_names("inputs", inputs, INPUTS, "input")
    outputs = check_names("outputs", outputs, getattr(truth_model, "output_names", None), "measurement")
    n_residual = check_count("n_residual", n_residual, 1)
    keep_poles = check_bool("keep_poles", keep_poles)
    out = SpilloverStudy()
    for dm in design_models:
        if design == "lqg":
            ctrl = design_lqg(dm, inputs=inputs, outputs=outputs, **design_kwargs)
            label = f"LQG({','.join(inputs)}->{','.join(outputs)})"
        else:
            ctrl, label = design, type(design).__name__
        out.records.append(_record(dm, truth_model, ctrl, label, inputs, outputs, n_residual, keep_poles))
    return out


# --- boundary laws on every model ----------------------------------------------------------------
def _law_point(args):
    spec, law, params = args
    p = Manipulator(**params)
    model = build_model(spec, p)
    poles = closed_loop_poles(model, BOUNDARY_LAWS[law]())
    mr = max_real(poles)
    return {
        "model": model.name,
        "spec": spec,
        "controller": law,
        "max_real": mr,
        "stable": bool(mr < STABILITY_TOL),
        "slowest_decay": -mr,
        "n_states": len(poles),
    }


def boundary_law_table(specs, laws=tuple(BOUNDARY_LAWS), p: Manipulator = PAPER, workers=None, scheduler=None) -> list:
    """Closed-loop stability (max Re lambda) of each boundary law (labels of
    :data:`BOUNDARY_LAWS`) on each model spec; the arguments are checked before the first point.
    """
    specs = check_specs("specs", specs)
    laws = check_names("laws", laws, BOUNDARY_LAWS, "law")
    p = check_manipulator(p)
    pts = [(s, law, p.to_dict()) for s in specs for law in laws]
    return run_sweep(_law_point, pts, workers=workers, scheduler=scheduler)


# --- decay rate against discretization -----------------------------------------------------------
#: Closed-loop eigenvalues of the PDE model taken for its low spectrum in ``decay_table``.
PDE_DECAY_POLES = 40


def top_decay(poles) -> float:
    """-max Re over the top octave of a finite model's oscillatory spectrum (|Im λ| >= max|Im λ|/2)
    [1/s]: how the grid damps its highest modes, the discrete counterpart of
    ``PDEModel.high_frequency_damping`` (real poles, e.g. the fast one of the m·l_xxxt term, are
    not modes of that branch).
    """
    poles = np.asarray(poles)
    top = poles[np.abs(poles.imag) >= 0.5 * np.abs(poles.imag).max()]
    return 0.0 - float(top.real.max())


def _decay_point(args):
    spec, tip_rate, params = args
    p = Manipulator(**params)
    model = build_model(spec, p)
    law = BoundaryPD(60, 30, 20, tip_rate_term=tip_rate)
    parsed = parse_spec(spec)
    if hasattr(model, "high_frequency_damping"):  # infinitely many eigenvalues: the lowest, and the branch
        poles, hf = pde_spectrum(model, law, PDE_DECAY_POLES)
        top = math.nan if hf is None else 0.0 - hf
        mr = max_real(poles) if hf is None else max(max_real(poles), hf)  # the branch's limit bounds the rest
    else:
        poles = closed_loop_poles(model, law)
        top, mr = top_decay(poles), max_real(poles)
    # the slowest pole among the physical (low-frequency, |lambda| < 100 1/s) ones
    low = poles[np.abs(poles) < 100.0]
    phys = -float(low.real.max()) if len(low) else float("nan")
    family = parsed.kind + "".join(f"/{o}" for o in parsed.options)
    return {
        "spec": spec,
        "model": model.name,
        "family": family,
        "n": parsed.size,
        "tip_rate_term": tip_rate,
        "max_real": mr,
        "slowest_decay": 0.0 - mr,
        "slowest_physical_decay": phys,
        "high_frequency_decay": top,
        "stable": bool(mr < STABILITY_TOL),
    }


def decay_table(specs, p: Manipulator = PAPER, workers=None, scheduler=None) -> list:
    """Slowest closed-loop decay rate of BoundaryPD, with and without the m l_xxxt term.

    Per model: ``slowest_decay`` = −(spectral abscissa); ``slowest_physical_decay`` over
    |λ| < 100 1/s; ``high_frequency_decay``: the PDE's ``high_frequency_damping`` negated, or for a
    finite model :func:`top_decay`. For ``"pde"`` the abscissa is the larger of the
    ``PDE_DECAY_POLES`` lowest eigenvalues' max Re and the high-frequency limit. The arguments are
    checked before the first point.
    """
    specs = check_specs("specs", specs)
    p = check_manipulator(p)
    pts = [(s, tr, p.to_dict()) for s in specs for tr in (True, False)]
    return run_sweep(_decay_point, pts, workers=workers, scheduler=scheduler)


# --- gain sweeps -------------------------------------------------------------------------------
def _gain_point(args):
    spec, kp, kd, k, params = args
    model = _cached_model(spec, tuple(sorted(params.items())))
    mr = max_real(closed_loop_poles(model, BoundaryPD(kp, kd, k)))
    return {"spec": spec, "kp": kp, "kd": kd, "k": k, "max_real": mr, "stable": bool(mr < STABILITY_TOL)}


_MODEL_CACHE: dict = {}


def clear_model_cache() -> None:
    """Forget the models the sweep workers of this process built (for timing a cold sweep)."""
    _MODEL_CACHE.clear()


def _cached_model(spec, params_items):
    key = (spec, params_items)
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = build_model(spec, Manipulator(**dict(params_items)))
    return _MODEL_CACHE[key]


def gain_sweep(spec, kps, kds, k=20.0, p: Manipulator = PAPER, workers=None, scheduler=None) -> list:
    """Max Re of BoundaryPD's closed loop over a (kp, kd) grid on model ``spec``; the spec, the
    parameters and every gain (as BoundaryPD checks them) before the first point.
    """
    if not isinstance(spec, str):
        raise TypeError(f"spec must be one model spec string such as 'fem:20', got {type(spec).__name__}")
    (spec,) = check_specs("spec", spec)
    p = check_manipulator(p)
    kps, kds = _gains("kps", kps), _gains("kds", kds)
    k = check_positive("k", k)
    for a in kps:
        for b in kds:
            BoundaryPD(a, b, k)
    pts = [(spec, float(a), float(b), float(k), p.to_dict()) for a in kps for b in kds]
    return run_sweep(_gain_point, pts, workers=workers, scheduler=scheduler)


def _gains(name: str, values) -> list:
    g = check_array(name, values).ravel()
    if g.size == 0:
        raise ValueError(f"{name} is empty: give at least one gain")
    return [float(v) for v in g]


def check_specs(name: str, specs) -> list:
    """Model spec strings: a non-empty sequence of distinct specs, each of the grammar of
    :mod:`flexmodal.specs` (``ValueError`` naming the argument; ``TypeError`` for non-strings).
    A single string is one spec.
    """
    specs = check_names(name, specs, None, "model spec")
    for s in specs:
        try:
            parse_spec(s)
        except ValueError as exc:
            raise ValueError(f"{name}: {exc}") from None
    return list(specs)
