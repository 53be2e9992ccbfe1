r"""The Table 2 audit (docs/reproduction.md §5): which reading of the paper's unknowns reproduces
its numbers and claims.

Table 2 gives twelve numbers (three laws × response time, largest deformation rate, mean tip
force M, mean torque τ). The paper leaves open the reference shape and duration, the
disturbances, the leakage σ, the RBF width, the comparison laws' gains and the definition of the
response time. Each *reading* fixes them; its distance to Table 2 is the mean squared log-ratio

.. math::  d = \frac{1}{12}\sum_{k=1}^{12}\Big(\ln\frac{|x_k|}{|x_k^{paper}|}\Big)^2
           + \frac{(\ln 10)^2}{12}\,\#\{k: \operatorname{sign} x_k \ne \operatorname{sign} x_k^{paper}\},

(a factor e off in every number is d = 1; a factor 10 is 5.3). The search runs scipy's
differential evolution on each reference shape and disturbance form, with the response-time
definition chosen per evaluation (it needs no new run), on the sweep pool; the best readings are
then run again on the confirmation model.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import differential_evolution

from flexmodal.controllers import build_controller
from flexmodal.disturbances import Constant, Sinusoidal
from flexmodal.engine.result import settling_time
from flexmodal.engine.run import simulate
from flexmodal.params import PAPER, Manipulator, check_count, check_positive
from flexmodal.reference import Filtered, Quintic, Step
from flexmodal.reproduce.runs import CONTROLLERS, PAPER_TABLE2
from flexmodal.specs import build_model
from flexmodal.sweep import run_sweep

__all__ = [
    "AUDIT_METRICS",
    "DISTURBANCE_FORMS",
    "RESPONSE_DEFINITIONS",
    "SHAPES",
    "STEP_READING",
    "Reading",
    "claims",
    "distance",
    "evaluate",
    "response_times",
    "search",
    "table2_of",
]

#: The four numbers per law that Table 2 prints (mean_M is the mean tip force F [N]).
AUDIT_METRICS = ("response_time", "max_deformation_rate", "mean_M", "mean_tau")
#: Response-time definitions: settling into a 2 % or 5 % band for good, or the first time θ
#: reaches 90 % of the set-point (rise time).
RESPONSE_DEFINITIONS = ("settle_2pct", "settle_5pct", "rise_90pct")
SHAPES = ("step", "quintic", "filtered")
DISTURBANCE_FORMS = ("constant", "sinusoidal")
_SIGN_PENALTY = math.log(10.0) ** 2


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's unknowns.

    Parameters
    ----------
    shape : {"step", "quintic", "filtered"}
        Reference shape; ``duration`` is the quintic's T or the filter's time constant [s].
    disturbance : {"constant", "sinusoidal"}
        ``constant``: (p1, p2) = (d1, d2) [N m, N]; ``sinusoidal``: d(t) = d1 + d2 (sin πt + sin 2πt +
        sin 3πt) on the hub and −d(t) at the tip (docs/simulation.md §4).
    sigma, width : float
        Leakage and Gaussian width of the proposed law (and of RBFNN).
    gain5, gain8 : float
        Factors on the PD-type gains of the reconstructed comparison laws [5] (kp, kd, k) and
        [8] (K1, K2).
    """

    shape: str = "step"
    duration: float = 0.0
    disturbance: str = "constant"
    d1: float = 0.5
    d2: float = -0.5
    sigma: float = 0.01
    width: float = 0.5
    gain5: float = 1.0
    gain8: float = 1.0

    def reference(self, final: float = 0.5):
        if self.shape == "step":
            return Step(final)
        return Quintic(final, self.duration) if self.shape == "quintic" else Filtered(final, self.duration)

    def disturbance_model(self):
        if self.disturbance == "constant":
            return Constant(self.d1, self.d2)
        return Sinusoidal(a0=self.d1, a=self.d2, signs=(1.0, -1.0))

    def controllers(self) -> dict:
        g5, g8 = self.gain5, self.gain8
        return {
            "AdaptiveBoundary": build_controller("AdaptiveBoundary", kp=60 * g5, kd=30 * g5, k=20 * g5),
            "RBFNN": build_controller(
                "RBFNN", k1=(2 * g8, 2 * g8), k2=(30 * g8, 20 * g8), sigma=self.sigma, width=self.width
            ),
            "BoundaryPDRBF": build_controller("BoundaryPDRBF", sigma=self.sigma, width=self.width),
        }

    def to_dict(self) -> dict:
        return dict(vars(self))


#: Today's reading of `flexmodal reproduce`: a 0.5 rad step, the constant preset, the defaults.
STEP_READING = Reading()


def response_times(t, theta, final: float) -> dict:
    """The three response-time definitions [s] of one θ(t) trace (inf when never met)."""
    t, theta = np.asarray(t), np.asarray(theta)
    out = {name: settling_time(t, theta, final, band) for name, band in (("settle_2pct", 0.02), ("settle_5pct", 0.05))}
    reached = np.flatnonzero(theta * np.sign(final) >= 0.9 * abs(final))
    out["rise_90pct"] = float(t[reached[0]]) if reached.size else math.inf
    return out


def table2_of(results: dict, final: float = 0.5) -> dict:
    """{law: {response times..., max_deformation_rate, mean_M, mean_tau}} from finished runs."""
    rows = {}
    for law, r in results.items():
        m = r.metrics()
        rows[law] = {
            **response_times(r.t, r["theta"], final),
            "max_deformation_rate": m["max_deformation_rate"],
            "mean_M": m["mean_F"],
            "mean_tau": m["mean_tau"],
        }
    return rows


def _term(x: float, ref: float, t_final: float) -> float:
    if not math.isfinite(x):
        x = t_final  # never settled: at least the run's length
    sign = _SIGN_PENALTY if (x < 0) != (ref < 0) else 0.0
    return math.log(max(abs(x), 1e-9) / abs(ref)) ** 2 + sign


def distance(rows: dict, definition: str, t_final: float = 20.0) -> float:
    """Mean squared log-ratio of a reading's twelve numbers to Table 2 (module docstring)."""
    terms = []
    for law in CONTROLLERS:
        paper, row = PAPER_TABLE2[law], rows[law]
        terms.append(_term(row[definition], paper["response_time"], t_final))
        terms += [_term(row[m], paper[m], t_final) for m in AUDIT_METRICS[1:]]
    return float(np.mean(terms))


def evaluate(
    reading: Reading,
    model_spec: str = "galerkin:4",
    t_final: float = 20.0,
    dt: float = 1e-2,
    p: Manipulator = PAPER,
    rtol=None,
    keep_runs: bool = False,
) -> dict:
    """Run the three laws under ``reading``; returns the Table 2 rows, the distance of each
    response-time definition and the best one (``{"error": ...}`` if a run fails); with
    ``keep_runs`` also the Results (key ``"runs"``).
    """
    model = build_model(model_spec, p)
    try:
        results = {
            law: simulate(
                model,
                c,
                t_final,
                dt=dt,
                theta_d=reading.reference(),
                n_field=11,
                disturbance=reading.disturbance_model(),
                rtol=rtol if (rtol is not None and law != "AdaptiveBoundary") else None,
            )
            for law, c in reading.controllers().items()
        }
    except (ValueError, ArithmeticError, RuntimeError) as exc:
        return {"reading": reading.to_dict(), "error": str(exc), "distance": math.inf}
    rows = table2_of(results)
    d = {name: distance(rows, name, t_final) for name in RESPONSE_DEFINITIONS}
    best = min(d, key=d.get)
    out = {"reading": reading.to_dict(), "rows": rows, "distances": d, "definition": best, "distance": d[best]}
    if keep_runs:
        out["runs"] = results
    return out


def claims(rows: dict, definition: str) -> dict:
    """The paper's claims checked on one reading's numbers."""
    rt = {law: rows[law][definition] for law in CONTROLLERS}
    prop, others = rt["BoundaryPDRBF"], [rt["AdaptiveBoundary"], rt["RBFNN"]]
    rate = {law: abs(rows[law]["max_deformation_rate"]) for law in CONTROLLERS}
    paper_order = sorted(CONTROLLERS, key=lambda c: PAPER_TABLE2[c]["response_time"])
    return {
        "response_time_ranking": {
            "paper": paper_order,
            "ours": sorted(CONTROLLERS, key=lambda c: rt[c]),
            "holds": sorted(CONTROLLERS, key=lambda c: rt[c]) == paper_order,
        },
        "at_least_30pct_faster": {
            "holds": all(math.isfinite(o) and prop <= 0.7 * o for o in others),
            "ratios": [prop / o if o else math.inf for o in others],
        },
        "order_of_magnitude_smaller_deformation_rate": {
            "holds": all(rate["BoundaryPDRBF"] <= 0.1 * rate[c] for c in ("AdaptiveBoundary", "RBFNN")),
            "ratios": [rate["BoundaryPDRBF"] / rate[c] for c in ("AdaptiveBoundary", "RBFNN")],
        },
        "means_within_20pct": {
            law: {m: abs(rows[law][m] / PAPER_TABLE2[law][m] - 1) <= 0.2 for m in ("mean_M", "mean_tau")}
            for law in CONTROLLERS
        },
    }


# --- the search -------------------------------------------------------------------------------------
#: Search box per coordinate: (name, lower, upper). Durations and factors are searched in log10.
_BOX = {
    "duration": (-0.3, 1.0),
    "d1": (-2.0, 2.0),
    "d2": (-2.0, 2.0),
    "sigma": (-3.0, 0.0),
    "width": (-0.7, 0.5),
    "gain5": (-1.0, 1.0),
    "gain8": (-1.0, 1.0),
}
_LOG = ("duration", "sigma", "width", "gain5", "gain8")
#: Tolerance of the adaptive integrator in the searched runs (the confirmation runs use the default).
SEARCH_RTOL = 1e-5


def _coordinates(shape: str) -> tuple:
    return tuple(k for k in _BOX if shape != "step" or k != "duration")


def _reading(x, shape: str, disturbance: str) -> Reading:
    vals = {k: (10.0**v if k in _LOG else float(v)) for k, v in zip(_coordinates(shape), x, strict=True)}
    return Reading(shape=shape, disturbance=disturbance, **vals)


#: The score of a failed evaluation; completed evaluations are clipped below it (at half of it),
#: so a population in which every evaluation failed is recognised (:class:`_Population`).
_FAILED = 1e3


def _score(ev: dict) -> float:
    return _FAILED if "error" in ev else min(ev["distance"], _FAILED / 2)


@dataclass(frozen=True)
class _Objective:
    """Picklable objective of one (shape, disturbance) search."""

    shape: str
    disturbance: str
    model_spec: str
    t_final: float
    dt: float
    params: tuple

    def evaluate(self, x) -> dict:
        """``{"distance": d}`` of the reading at ``x``, or ``{"error": message}``."""
        p = Manipulator(**dict(self.params))
        ev = evaluate(
            _reading(x, self.shape, self.disturbance), self.model_spec, self.t_final, self.dt, p, rtol=SEARCH_RTOL
        )
        return {"error": ev["error"]} if "error" in ev else {"distance": ev["distance"]}

    def __call__(self, x) -> float:
        return _score(self.evaluate(x))


class _Population:
    """Differential evolution's map: evaluates a population with :meth:`_Objective.evaluate` (on the
    sweep pool with ``workers`` > 1) and keeps every failed evaluation's message. The ``func`` that
    scipy passes wraps the same objective, so calling the objective's own method is the same map.
    """

    def __init__(self, objective: _Objective, workers):
        self.objective, self.workers = objective, workers if workers and workers > 1 else None
        self.count, self.errors = 0, []

    def __call__(self, func, xs) -> list:
        evs = run_sweep(self.objective.evaluate, [np.asarray(x, dtype=float) for x in xs], workers=self.workers)
        self.count += len(evs)
        self.errors += [ev["error"] for ev in evs if "error" in ev]
        return [_score(ev) for ev in evs]


def search(
    shape: str,
    disturbance: str,
    model_spec: str = "galerkin:4",
    t_final: float = 20.0,
    dt: float = 1e-2,
    maxiter: int = 4,
    popsize: int = 4,
    seed: int = 0,
    workers=None,
    p: Manipulator = PAPER,
) -> dict:
    """Differential evolution over one shape and disturbance form; returns the best reading,
    its evaluation, the number of evaluations and seconds spent, and the failed evaluations
    (``failed``, ``first_error``; ``all_failed`` when no evaluation completed: the "best" reading
    is then meaningless).
    """
    if shape not in SHAPES or disturbance not in DISTURBANCE_FORMS:
        raise ValueError(
            f"shape must be one of {SHAPES} and disturbance one of {DISTURBANCE_FORMS}, got {shape!r}, {disturbance!r}"
        )
    maxiter, popsize = check_count("maxiter", maxiter, 1), check_count("popsize", popsize, 2)
    check_positive("t_final", t_final)
    coords = _coordinates(shape)
    f = _Objective(shape, disturbance, model_spec, float(t_final), float(dt), tuple(sorted(p.to_dict().items())))
    population = _Population(f, workers)
    t0 = time.perf_counter()
    res = differential_evolution(
        f,
        [_BOX[k] for k in coords],
        maxiter=maxiter,
        popsize=popsize,
        seed=seed,
        tol=1e-3,
        polish=False,
        updating="deferred",
        workers=population,
    )
    best = _reading(res.x, shape, disturbance)
    return {
        "shape": shape,
        "disturbance": disturbance,
        "coordinates": list(coords),
        "x": res.x.tolist(),
        "reading": best.to_dict(),
        "distance": float(res.fun),
        "evaluations": population.count,
        "failed": len(population.errors),
        "first_error": population.errors[0] if population.errors else None,
        "all_failed": len(population.errors) == population.count,
        "seconds": time.perf_counter() - t0,
    }
