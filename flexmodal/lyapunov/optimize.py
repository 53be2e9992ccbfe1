r"""The best certified decay rate (docs/lyapunov.md §4, eq. (L8)): a casadi/IPOPT program over α,
the Young weights and the gains; :func:`best_decay`, :func:`default_bounds`, :class:`DecayOptimum`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from flexmodal.io import to_jsonable
from flexmodal.lyapunov.algebra import (
    ALPHA1_MARGIN,
    FREE,
    Variant,
    alpha_max_of,
    check_params,
    eta1_of,
    evaluate,
    get_variant,
    scalar_inputs,
    total,
    variant_terms,
)
from flexmodal.lyapunov.alpha import feasible_alpha
from flexmodal.lyapunov.conditions import ConditionReport, conditions
from flexmodal.params import Manipulator, check_positive

__all__ = ["MAX_GAIN", "DecayOptimum", "best_decay", "default_bounds"]

#: Largest kp, kd, k (given or as the upper bound of a free gain) :func:`best_decay` accepts: the
#: program's constraints scale with the gains (t kp <= 2 eps4, ...), and beyond about 1e20 IPOPT
#: stops short of the optimum (kp = 1e25 gave a decay rate of 1e-9, kp = 1e6 ... 1e20 give 0.4997,
#: docs/lyapunov.md §4). :func:`conditions` evaluates any finite gains.
MAX_GAIN = 1e15


_IPOPT_OPTS = {
    "ipopt.print_level": 0,
    "print_time": 0,
    "ipopt.sb": "yes",
    "ipopt.tol": 1e-10,
    "ipopt.max_iter": 500,
    "ipopt.bound_relax_factor": 0.0,
}


def default_bounds(p: Manipulator) -> dict:
    """Default box of each quantity :func:`best_decay` may free (SI; delta1 scales with 1/L^2)."""
    return {
        "alpha": (1e-9, 1e3),
        "delta1": (1e-3 / p.L**2, 10.0 / p.L**2),
        "delta2": (1e-3, 100.0),
        "kp": (1.0, 500.0),
        "kd": (0.1, 300.0),
        "k": (0.1, 300.0),
    }


def _check_free(var: Variant, free, alpha) -> tuple:
    free = tuple(dict.fromkeys((free,) if isinstance(free, str) else free))
    unknown = [n for n in free if n not in FREE]
    if unknown:
        raise ValueError(f"free may only contain {FREE}, got {unknown}")
    if not var.uses_delta and any(n.startswith("delta") for n in free):
        raise ValueError("delta1/delta2 are not parameters of the paper variant")
    if "alpha" not in free and alpha is None:
        raise ValueError("alpha must be given when it is not free")
    return free


def _box(p: Manipulator, free, bounds) -> dict:
    box = default_bounds(p)
    for name, lohi in (bounds or {}).items():
        if name not in FREE:
            raise ValueError(f"bounds may only name {FREE}, got {name!r}")
        lo, hi = (check_positive(f"lower bound of {name}", lohi[0]), check_positive(f"upper bound of {name}", lohi[1]))
        if not lo < hi:
            raise ValueError(f"bounds of {name} must satisfy lower < upper, got {lohi}")
        box[name] = (lo, hi)
    return {n: box[n] for n in free}


def _decay_program(var: Variant, p: Manipulator, x: Mapping, free, box, margin):
    """Epigraph NLP: max t/(1+s) s.t. t <= 2 eps_i / w_i, s >= every alpha1 entry, s <= 1 - margin."""
    syms = {n: ca.SX.sym(n) for n in free}
    v = {**x, **syms}
    t, s = ca.SX.sym("lambda0"), ca.SX.sym("alpha1")
    terms = variant_terms(var, p, v)
    e = {name: total(terms[name]) for name in ("eps1", "eps2", "eps3", "eps4", "eta2")}
    eta1 = eta1_of(p, v["alpha"])
    gap = e["eta2"] - eta1
    rows = [
        t - 2 * e["eps1"],
        t - 2 * e["eps2"],
        t * p.Im - 2 * e["eps3"],
        t * v["kp"] - 2 * e["eps4"],
        eta1 * e["eta2"] - (v["k"] - 0.5 * t * p.m) * gap,  # t*m <= 2*(k - eta0), eq. (32)
        1e-9 * p.EI - gap,
    ]  # eta2 > eta1
    rows += [entry.value - s for entry in terms["alpha1"]]
    z = ca.vertcat(*syms.values(), t, s)
    nlp = {"x": z, "f": -t / (1 + s), "g": ca.vertcat(*rows)}
    solver = ca.nlpsol("best_decay", "ipopt", nlp, _IPOPT_OPTS)
    lbx = [box[n][0] for n in free] + [-np.inf, 0.0]
    ubx = [box[n][1] for n in free] + [np.inf, 1.0 - margin]

    def solve(start: Mapping) -> dict:
        ev = evaluate(variant_terms(var, p, start), p, start)
        t0 = float(np.clip(ev["lambda0"], -1e3, 1e3))
        z0 = [start[n] for n in free] + [t0, min(float(ev["alpha1"]), 1.0 - margin)]
        sol = solver(x0=z0, lbx=lbx, ubx=ubx, lbg=-np.inf, ubg=0.0)
        zs = np.asarray(sol["x"]).ravel()
        z = {**start, **{n: float(np.clip(zs[i], *box[n])) for i, n in enumerate(free)}}
        if "alpha" in free:  # undo IPOPT's tolerance on alpha1 <= 1 - margin (alpha1 ~ alpha)
            a1 = float(evaluate(variant_terms(var, p, z), p, z)["alpha1"])
            z["alpha"] *= min(1.0, (1.0 - margin) / a1)
        return z

    return solve


def _starts(var: Variant, p: Manipulator, x: Mapping, free, box):
    """A few starting points: alpha at 0.5, 0.9, 0.2 of alpha_max; other free values scaled."""
    for frac, scale in ((0.5, 1.0), (0.9, 0.6), (0.2, 1.5)):
        z = dict(x)
        for n in free:
            if n != "alpha":
                z[n] = float(np.clip(x[n] * scale, *box[n]))
        if "alpha" in free:
            z["alpha"] = float(np.clip(frac * alpha_max_of(var, p, z), *box["alpha"]))
        yield z


def _active(report: ConditionReport, free, box, margin) -> tuple:
    lam0 = report.lambda0
    tol = 1e-6 * max(1.0, abs(lam0))
    names = [n for n, r in report.rates().items() if r <= lam0 + tol]
    if report.alpha1 >= 1 - margin - 1e-7:
        names.append("alpha1<1")
    for n in free:
        lo, hi = box[n]
        val = getattr(report, n)
        if n != "alpha" and val <= lo * (1 + 1e-6):
            names.append(f"{n}>={lo:g}")
        elif n != "alpha" and val >= hi * (1 - 1e-6):
            names.append(f"{n}<={hi:g}")
    return tuple(names)


@dataclass(frozen=True)
class DecayOptimum:
    """Best certified decay rate found by :func:`best_decay`.

    Attributes
    ----------
    variant : str
    feasible : bool
        A certificate exists within the bounds.
    decay_rate : float or None
        Best lambda = lambda0/alpha3 [1/s]; None when infeasible.
    alpha, delta1, delta2, kp, kd, k : float
        The optimum (if infeasible: the point of ``report``).
    free : tuple of str
    active : tuple of str
        Active constraints at the optimum: lambda0 entries ("eps2", ...), "alpha1<1", bounds.
    binding, reason : str or None
        If infeasible: the condition that rules out a certificate, and its description.
    report : ConditionReport
        :func:`conditions` at the optimum (if infeasible: at alpha = alpha_max/2, the paper's own
        choice alpha3 = 1.5 of Appendix A, for the given values).
    """

    variant: str
    feasible: bool
    decay_rate: float | None
    alpha: float
    delta1: float | None
    delta2: float | None
    kp: float
    kd: float
    k: float
    free: tuple
    active: tuple
    binding: str | None
    reason: str | None
    report: ConditionReport

    def to_dict(self) -> dict:
        return to_jsonable(dataclasses.asdict(self))

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    def __str__(self) -> str:
        free = ", ".join(self.free)
        if not self.feasible:
            head = (
                f"best certified decay, {self.variant} variant (free: {free}): NO certificate; "
                f"binding: {self.binding}\n  {self.reason}\n  report at alpha = alpha_max/2:"
            )
        else:
            head = (
                f"best certified decay, {self.variant} variant (free: {free}): "
                f"lambda = {self.decay_rate:.6g} 1/s at alpha = {self.alpha:.6g}; "
                f"active: {', '.join(self.active)}"
            )
        return head + "\n" + str(self.report)


def best_decay(
    p: Manipulator,
    kp,
    kd,
    k,
    variant="corrected",
    free=("alpha",),
    delta1=None,
    delta2=1.0,
    *,
    alpha=None,
    bounds=None,
    alpha1_margin=ALPHA1_MARGIN,
) -> DecayOptimum:
    r"""Maximize the certified decay rate lambda = lambda0/alpha3 (eq. (33)) with casadi/IPOPT.

    Epigraph form (docs/lyapunov.md eq. (L8)): with t for lambda0 and s for alpha1,

    .. math::

        \max\; \frac{t}{1+s} \quad\text{s.t.}\quad t \le 2\varepsilon_1,\; t \le 2\varepsilon_2,\;
        t I_m \le 2\varepsilon_3,\; t k_p \le 2\varepsilon_4,\;
        \eta_1\eta_2 \le (k - \tfrac12 t m)(\eta_2-\eta_1),\; \eta_2 > \eta_1,\;
        s \ge \text{each entry of } \alpha_1,\; s \le 1 - \text{margin}.

    Solved from three starting points; the best point whose :func:`conditions` report is feasible
    is kept. The supremum over alpha is usually reached only as alpha1 -> 1 (alpha -> alpha_max),
    which the open condition alpha1 < 1 excludes: ``alpha1_margin`` sets how close to it to go.

    Parameters
    ----------
    p, kp, kd, k, variant, delta1, delta2
        As in :func:`conditions`; the values of the quantities that are free are the start point.
    free : sequence of str
        Quantities to optimize, from :data:`FREE`: "alpha", "delta1", "delta2" (corrected variant
        only), "kp", "kd", "k".
    alpha : float, optional
        alpha when it is not free.
    bounds : dict, optional
        ``{name: (lower, upper)}`` overriding :func:`default_bounds`, e.g. ``{"kp": (1, 200)}``.
    alpha1_margin : float
        Keep alpha1 <= 1 - alpha1_margin (default :data:`ALPHA1_MARGIN`).

    Returns
    -------
    DecayOptimum
        With ``feasible=False``, ``decay_rate=None`` and the binding condition when no certificate
        exists (e.g. the paper variant with Table 1: eps1 < 0 for every alpha).
    """
    var = get_variant(variant)
    p = check_params(p)
    x = scalar_inputs(var, p, kp, kd, k, alpha, delta1, delta2)
    free = _check_free(var, free, x["alpha"])
    box = _box(p, free, bounds)
    for name in ("kp", "kd", "k"):
        v = box[name][1] if name in free else x[name]
        if v > MAX_GAIN:
            what = f"the upper bound of the free {name}" if name in free else name
            raise ValueError(
                f"{what} = {v:g} exceeds MAX_GAIN = {MAX_GAIN:g}: best_decay's program is too badly "
                "scaled beyond it for IPOPT to find the optimum (conditions() takes any finite gain)"
            )
    margin = check_positive("alpha1_margin", alpha1_margin)
    solve = _decay_program(var, p, x, free, box, margin)
    best = None
    for start in _starts(var, p, x, free, box):
        z = solve(start)
        rep = conditions(p, z["kp"], z["kd"], z["k"], z["alpha"], var.name, z["delta1"], z["delta2"])
        if rep.feasible and (best is None or rep.decay_rate > best.decay_rate):
            best = rep
    if best is None:
        return _infeasible(var, p, x, free)
    return DecayOptimum(
        var.name,
        True,
        best.decay_rate,
        best.alpha,
        best.delta1,
        best.delta2,
        best.kp,
        best.kd,
        best.k,
        free,
        _active(best, free, box, margin),
        None,
        None,
        best,
    )


def _infeasible(var: Variant, p: Manipulator, x: Mapping, free) -> DecayOptimum:
    args = (p, x["kp"], x["kd"], x["k"], var.name, x["delta1"], x["delta2"])
    fa = feasible_alpha(*args)
    a = x["alpha"] if "alpha" not in free else 0.5 * fa.alpha_max
    rep = conditions(p, x["kp"], x["kd"], x["k"], a, var.name, x["delta1"], x["delta2"])
    if fa.binding is None and rep.feasible:
        raise RuntimeError(f"IPOPT found no certified point although {fa}")
    binding = fa.binding if fa.binding else rep.failing_names[0]
    reason = fa.reason if fa.binding else rep.failing[0]
    return DecayOptimum(
        var.name, False, None, a, x["delta1"], x["delta2"], x["kp"], x["kd"], x["k"], free, (), binding, reason, rep
    )
