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

import numpy as np
import scipy.linalg as sla

from .analysis.closed_loop import closed_loop_poles, max_real
from .controllers import AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD, RBFNN
from .controllers.observer import design_lqg
from .models import build_model, parse_spec
from .params import PAPER, Manipulator
from .sweep import run_sweep

__all__ = ["study", "SpilloverStudy", "residual_couplings", "boundary_law_table", "decay_table",
           "BOUNDARY_LAWS", "STABILITY_TOL"]

#: A closed loop counts as unstable when max Re(lambda) exceeds this [1/s]: well above the
#: eigenvalue solver's round-off on the largest models used here (|lambda| <= 4e5 rad/s).
STABILITY_TOL = 1e-6

BOUNDARY_LAWS = {
    "BoundaryPD": lambda: BoundaryPD(60, 30, 20),
    "BoundaryPD-no-rate": lambda: BoundaryPD(60, 30, 20, tip_rate_term=False),
    "BoundaryPDRBF": lambda: BoundaryPDRBF(),
    "AdaptiveBoundary": lambda: AdaptiveBoundary(),
    "RBFNN": lambda: RBFNN(),
    "JointPD": lambda: JointPD(60, 30),
}


def _finite(v):
    v = float(v)
    return v if math.isfinite(v) else None


def _modes_of(model, n):
    """Lowest n elastic modes (omega, mass-normalized shapes) of a second-order model."""
    M = model.M.toarray() if hasattr(model.M, "toarray") else np.asarray(model.M)
    K = model.K.toarray() if hasattr(model.K, "toarray") else np.asarray(model.K)
    w2, V = sla.eigh(K, M)
    keep = w2 > 1e-8 * model.p.omega0**2
    return np.sqrt(w2[keep][:n]), V[:, keep][:, :n]


def residual_couplings(truth, n_design, inputs=("tau",), outputs=("lL",), n_residual=6) -> list:
    r"""Control and observation spillover of the truth model's modes n_design+1 … n_design+n_residual.

    For mass-normalized truth mode :math:`\phi_r`: :math:`\|B_r\| = \|\phi_r^T B_u\|` over the
    design's inputs and :math:`\|C_r\| = \|C_y\phi_r\|` over its measurements (position rows; a
    rate measurement uses the same row on the velocity).
    """
    if not hasattr(truth, "M"):
        raise ValueError("residual couplings need a second-order truth model")
    w, V = _modes_of(truth, n_design + n_residual)
    iu = [("tau", "F", "p1", "p2").index(u) for u in inputs]
    out = []
    for j in range(n_design, min(n_design + n_residual, len(w))):
        phi = V[:, j]
        b = np.linalg.norm(phi @ truth.B[:, iu])
        c = np.linalg.norm([truth.outputs[y].cq @ phi + truth.outputs[y].cv @ phi for y in outputs])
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
            verdict = ("SPILLOVER: stable on design, unstable on truth" if r["stable_on_design"] and not r["stable_on_truth"]
                       else "stable on both" if r["stable_on_design"] and r["stable_on_truth"]
                       else "unstable on design" if not r["stable_on_design"] else "")
            lines.append(f"{r['design']:<24}{r['truth']:<14}{r['controller']:<20}{r['max_real_design']:>15.4g}"
                         f"{r['max_real_truth']:>15.4g}  {verdict}")
        return "\n".join(lines)

    def to_dict(self):
        return {"records": self.records}


def _record(design_model, truth, controller, label, inputs, outputs, n_residual, keep_poles=True):
    pd = closed_loop_poles(design_model, controller)
    pt = closed_loop_poles(truth, controller)
    mrd, mrt = max_real(pd), max_real(pt)
    n_design = design_model.n_dof - 1 if hasattr(design_model, "n_dof") else None  # elastic modes
    rec = {
        "design": design_model.name, "n_design": n_design, "truth": truth.name, "controller": label,
        "stable_on_design": bool(mrd < STABILITY_TOL), "stable_on_truth": bool(mrt < STABILITY_TOL),
        "max_real_design": mrd, "max_real_truth": mrt, "spillover_margin": -mrt,
    }
    if n_design is not None and hasattr(truth, "M"):
        rec["residual"] = _moved(truth, pt, residual_couplings(truth, n_design, inputs, outputs, n_residual))
    if keep_poles:
        rec["poles_design"] = [[float(z.real), float(z.imag)] for z in pd]
        rec["poles_truth"] = [[float(z.real), float(z.imag)] for z in pt]
    return rec


def study(design_models, truth_model, design="lqg", inputs=("tau",), outputs=("lL",), n_residual=6,
          keep_poles=True, **design_kwargs) -> SpilloverStudy:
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
    """
    if hasattr(design_models, "first_order"):
        design_models = [design_models]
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
    return {"model": model.name, "spec": spec, "controller": law, "max_real": mr, "stable": bool(mr < STABILITY_TOL),
            "slowest_decay": -mr, "n_states": int(len(poles))}


def boundary_law_table(specs, laws=tuple(BOUNDARY_LAWS), p: Manipulator = PAPER, workers=None, scheduler=None) -> list:
    """Closed-loop stability (max Re lambda) of each boundary law on each model spec."""
    pts = [(s, law, p.to_dict()) for s in specs for law in laws]
    return run_sweep(_law_point, pts, workers=workers, scheduler=scheduler)


# --- decay rate against discretization -----------------------------------------------------------
def _decay_point(args):
    spec, tip_rate, params = args
    p = Manipulator(**params)
    model = build_model(spec, p)
    poles = closed_loop_poles(model, BoundaryPD(60, 30, 20, tip_rate_term=tip_rate))
    mr = max_real(poles)
    kind, n, opts = parse_spec(spec)
    # the slowest pole among the physical (low-frequency, |lambda| < 100 1/s) ones
    low = poles[np.abs(poles) < 100.0]
    phys = -float(low.real.max()) if len(low) else float("nan")
    family = kind + (f"/{opts['option']}" if opts else "")
    return {"spec": spec, "model": model.name, "family": family, "n": n, "tip_rate_term": tip_rate,
            "max_real": mr, "slowest_decay": -mr, "slowest_physical_decay": phys, "stable": bool(mr < STABILITY_TOL)}


def decay_table(specs, p: Manipulator = PAPER, workers=None, scheduler=None) -> list:
    """Slowest closed-loop decay rate of BoundaryPD, with and without the m l_xxxt term."""
    pts = [(s, tr, p.to_dict()) for s in specs for tr in (True, False)]
    return run_sweep(_decay_point, pts, workers=workers, scheduler=scheduler)


# --- gain sweeps -------------------------------------------------------------------------------
def _gain_point(args):
    spec, kp, kd, k, params = args
    model = _cached_model(spec, tuple(sorted(params.items())))
    mr = max_real(closed_loop_poles(model, BoundaryPD(kp, kd, k)))
    return {"spec": spec, "kp": kp, "kd": kd, "k": k, "max_real": mr, "stable": bool(mr < STABILITY_TOL)}


_MODEL_CACHE: dict = {}


def _cached_model(spec, params_items):
    key = (spec, params_items)
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = build_model(spec, Manipulator(**dict(params_items)))
    return _MODEL_CACHE[key]


def gain_sweep(spec, kps, kds, k=20.0, p: Manipulator = PAPER, workers=None, scheduler=None) -> list:
    """max Re of BoundaryPD's closed loop over a (kp, kd) grid on model ``spec``."""
    pts = [(spec, float(a), float(b), float(k), p.to_dict()) for a in kps for b in kds]
    return run_sweep(_gain_point, pts, workers=workers, scheduler=scheduler)


# --- the study as a command ----------------------------------------------------------------------
FULL = {
    "designs": ["amm:1", "amm:2", "amm:3", "amm:4", "galerkin:1", "galerkin:2", "galerkin:3", "galerkin:4"],
    "truth": "fem:40",
    "laws_on": ["fd:20", "fd:100", "fem:20", "fem:40", "fem:20/element", "amm:2", "amm:4", "galerkin:4", "galerkin:8",
                "balanced:12"],
    "decay": ["fd:10", "fd:20", "fd:40", "fd:80", "fd:160", "fem:4", "fem:8", "fem:16", "fem:32", "fem:64",
              "fem:4/element", "fem:8/element", "fem:16/element", "fem:32/element", "amm:1", "amm:2", "amm:4", "amm:8",
              "galerkin:1", "galerkin:2", "galerkin:4", "galerkin:8", "galerkin:16"],
    "maps": ("fd:100", ["amm:4", "galerkin:6"]),
}
QUICK = {
    "designs": ["amm:1", "amm:2", "galerkin:2"],
    "truth": "fem:20",
    "laws_on": ["fd:20", "fem:8", "fem:8/element", "amm:2", "galerkin:4"],
    "decay": ["fd:10", "fd:20", "fd:40", "fem:4", "fem:8", "fem:16", "fem:4/element", "fem:8/element", "amm:1", "amm:2",
              "amm:4", "galerkin:2", "galerkin:4", "galerkin:8"],
    "maps": ("fd:40", ["amm:4", "galerkin:6"]),
}


def _clean(obj):
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def run_study(out="results/spillover", designs=None, truth=None, quick=False, workers=None, scheduler=None,
              p: Manipulator = PAPER, sensor_noise=1e-4, progress=print) -> dict:
    """Run the spillover study and write tables and figures to ``out``; returns a summary."""
    import json
    import os

    from .lyapunov import best_decay
    from .plotting import closed_loop_map, decay_plot, spillover_margin_plot
    from .files import atomic_savefig, atomic_write
    from .sweep import write_table

    cfg = dict(QUICK if quick else FULL)
    designs = list(designs or cfg["designs"])
    truth_spec = truth or cfg["truth"]
    os.makedirs(out, exist_ok=True)
    say = progress or (lambda *a: None)
    truth_model = build_model(truth_spec, p)
    say(f"[1/4] observer-based designs on {', '.join(designs)}, closed on {truth_model.name}")
    recs = []
    for spec in designs:
        dm = build_model(spec, p)
        r = study(dm, truth_model, sensor_noise=sensor_noise).records[0]
        r["design_family"] = spec.split(":")[0]
        recs.append(r)
    laws = []
    say(f"[2/4] boundary laws on {len(cfg['laws_on'])} models")
    law_tab = boundary_law_table(cfg["laws_on"], p=p, workers=workers, scheduler=scheduler)
    for spec in designs:  # the paper's boundary laws on the same design/truth pairs
        for law in ("BoundaryPD", "BoundaryPDRBF"):
            r = study(build_model(spec, p), truth_model, design=BOUNDARY_LAWS[law](), keep_poles=False).records[0]
            r["design_family"] = spec.split(":")[0]
            laws.append(r)
    say(f"[3/4] decay rate against discretization on {len(cfg['decay'])} models")
    dec = decay_table(cfg["decay"], p=p, workers=workers, scheduler=scheduler)
    lam_c = best_decay(p, 60, 30, 20, "corrected").decay_rate
    say("[4/4] figures")
    records = recs + laws
    atomic_write(os.path.join(out, "spillover.json"),
                  lambda fh: json.dump(_clean(records), fh, indent=1, allow_nan=False))
    write_table(_clean(law_tab), os.path.join(out, "boundary_laws"))
    write_table(_clean(dec), os.path.join(out, "decay"))
    figs = {}
    figs["spillover_margin.png"] = spillover_margin_plot(recs)
    figs["spillover_margin_boundary_laws.png"] = spillover_margin_plot(
        laws, title="the paper's boundary laws: design model (dashed) against truth model (solid)")
    figs["decay_vs_grid.png"] = decay_plot(dec, certified=lam_c)
    full_spec, reduced = cfg["maps"]
    full = build_model(full_spec, p)
    red = [build_model(s, p) for s in reduced]
    for law in ("BoundaryPD", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN"):
        poles = {m.name: closed_loop_poles(m, BOUNDARY_LAWS[law]()) for m in [full] + red}
        figs[f"eig_map_{law}.png"] = closed_loop_map(poles, title=f"{law}: closed-loop eigenvalues, full vs reduced")
    spill = next((r for r in recs if r["stable_on_design"] and not r["stable_on_truth"]), None)
    if spill is not None:
        dm = build_model(spill["design"].split("/")[0], p)
        ctrl = design_lqg(dm, sensor_noise=sensor_noise)
        poles = {dm.name: closed_loop_poles(dm, ctrl), truth_model.name: closed_loop_poles(truth_model, ctrl)}
        figs["eig_map_LQG.png"] = closed_loop_map(poles, title=f"LQG designed on {dm.name} (tau -> l(L)), "
                                                  f"closed on its model and on {truth_model.name}", zoom=(-4, 0.2, 0, 450))
    for name, fig in figs.items():
        atomic_savefig(fig, os.path.join(out, name))
    summary = {
        "out": out, "truth": truth_model.name, "certified_decay_rate": lam_c,
        "spillover_cases": [(r["design"], r["max_real_design"], r["max_real_truth"]) for r in recs
                            if r["stable_on_design"] and not r["stable_on_truth"]],
        "unstable_laws": sorted({(r["model"], r["controller"]) for r in law_tab if not r["stable"]}),
        "figures": sorted(figs),
    }
    return summary


def add_cli_arguments(ap):
    ap.add_argument("--design", default=None, help="comma-separated design models (default amm:1..4,galerkin:1..4)")
    ap.add_argument("--truth", default=None, help="truth model (default fem:40)")
    ap.add_argument("--out", default="results/spillover", help="output folder (default results/spillover)")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes for the sweeps")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address (needs flexmodal[dask])")
    ap.add_argument("--sensor-noise", type=float, default=1e-4, help="Kalman sensor-noise intensity (default 1e-4)")
    ap.add_argument("--quick", action="store_true", help="small models and sets (under a minute)")
    return ap


def run_cli(args) -> int:
    designs = [s.strip() for s in args.design.split(",")] if args.design else None
    s = run_study(args.out, designs=designs, truth=args.truth, quick=args.quick, workers=args.workers,
                  scheduler=args.scheduler, sensor_noise=args.sensor_noise)
    print(f"wrote {s['out']}: spillover.json, boundary_laws.csv/json, decay.csv/json, {', '.join(s['figures'])}")
    for d, a, b in s["spillover_cases"]:
        print(f"  spillover: design on {d} stable (max Re {a:.3g}), unstable on {s['truth']} (max Re {b:.3g})")
    for m, c in s["unstable_laws"]:
        print(f"  unstable boundary law: {c} on {m}")
    return 0
