"""The α for which every Lyapunov condition holds (docs/lyapunov.md §4): :func:`feasible_alpha`.

For fixed gains and δ every margin is affine in α or quadratic (ε5 in its continuous form), so each
condition's set of α is found from its roots, not from a grid.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import reduce

import numpy as np
from scipy.optimize import brentq

from flexmodal.io import to_jsonable
from flexmodal.lyapunov.algebra import (
    CHECKS,
    alpha_max_of,
    check_params,
    evaluate,
    get_variant,
    margins,
    scalar_inputs,
    variant_terms,
)
from flexmodal.lyapunov.conditions import conditions
from flexmodal.params import Manipulator

__all__ = ["FeasibleAlpha", "feasible_alpha"]


def _intersect(a, b) -> tuple:
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo < hi:
                out.append((lo, hi))
    return tuple(out)


def _positive_set(margin: Callable, hi: float) -> tuple:
    """Open intervals of (0, hi) where ``margin(alpha) > 0``, for a margin of degree <= 2 in alpha.

    The polynomial is recovered exactly from three values, its roots polished with brentq on
    ``margin`` itself, and the sign of each piece decided by evaluating ``margin`` at its midpoint.
    """
    f0, f1, f2 = (float(margin(a)) for a in (0.0, hi, 2 * hi))
    c2 = (f2 - 2 * f1 + f0) / (2 * hi**2)
    c1 = (f1 - f0) / hi - c2 * hi
    scale = abs(f0) + abs(f1) + abs(f2) + 1e-300
    coeffs = [c2, c1, f0] if abs(c2) * hi**2 > 1e-12 * scale else [c1, f0]
    roots = [r.real for r in np.roots(coeffs) if abs(r.imag) <= 1e-12 * abs(r) and 0 < r.real < hi]
    polished = []
    for r in roots:
        lo_, hi_ = r * (1 - 1e-7), min(r * (1 + 1e-7), hi)
        if margin(lo_) * margin(hi_) < 0:
            r = brentq(margin, lo_, hi_, xtol=1e-15, rtol=4 * np.finfo(float).eps)
        polished.append(r)
    cuts = [0.0, *sorted(polished), hi]
    pieces = [(a, b) for a, b in itertools.pairwise(cuts) if b > a and margin(0.5 * (a + b)) > 0]
    merged = []
    for a, b in pieces:
        if merged and merged[-1][1] == a:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return tuple(merged)


@dataclass(frozen=True)
class FeasibleAlpha:
    """The alpha for which every condition holds; made by :func:`feasible_alpha`.

    Attributes
    ----------
    variant : str
    alpha_max : float
        Upper end of (0, alpha_max) where alpha1 < 1.
    intervals : tuple of (float, float)
        Open intervals of alpha where every condition holds; empty if none.
    per_condition : dict
        For each name of :data:`CHECKS`, the open intervals of (0, alpha_max) where it holds.
    binding : str or None
        If empty: the condition that rules out every alpha. Otherwise None.
    reason : str or None
        If empty: the description of the binding condition at alpha = alpha_max/2.
    limited_by : tuple of str
        If not empty: the condition(s) ending the last interval.
    """

    variant: str
    alpha_max: float
    intervals: tuple
    per_condition: dict
    binding: str | None
    reason: str | None
    limited_by: tuple

    @property
    def feasible(self) -> bool:
        return bool(self.intervals)

    def contains(self, alpha: float) -> bool:
        return any(lo < alpha < hi for lo, hi in self.intervals)

    def to_dict(self) -> dict:
        return to_jsonable(dataclasses.asdict(self))

    def __str__(self) -> str:
        if not self.feasible:
            return (
                f"{self.variant}: no alpha in (0, {self.alpha_max:.6g}) satisfies every condition; "
                f"binding: {self.binding}\n  {self.reason}"
            )
        iv = ", ".join(f"({lo:.6g}, {hi:.6g})" for lo, hi in self.intervals)
        return f"{self.variant}: feasible for alpha in {iv} (limited by {', '.join(self.limited_by)})"


def feasible_alpha(p: Manipulator, kp, kd, k, variant="paper", delta1=None, delta2=1.0) -> FeasibleAlpha:
    """The alpha in (0, alpha_max) for which every condition of :data:`CHECKS` holds.

    For fixed gains and delta every margin is affine in alpha (alpha1, eps1-eps4, eta2 - eta1) or
    quadratic (eps5 in the form k*(eta2 - eta1) - eta1*eta2), so each condition's set is found
    from its roots (polished with brentq), not from a grid.

    Parameters
    ----------
    p, kp, kd, k, variant, delta1, delta2
        As in :func:`conditions`.

    Returns
    -------
    FeasibleAlpha
    """
    var = get_variant(variant)
    p = check_params(p)
    x = scalar_inputs(var, p, kp, kd, k, None, delta1, delta2)
    amax = float(alpha_max_of(var, p, x))

    def margin_fn(name):
        def m(a):
            xa = {**x, "alpha": a}
            return margins(evaluate(variant_terms(var, p, xa), p, xa), xa)[name]

        return m

    sets = {name: _positive_set(margin_fn(name), amax) for name in CHECKS}
    sets["eps5"] = _intersect(sets["eps5"], sets["eta2>eta1"])
    full = reduce(_intersect, sets.values(), ((0.0, amax),))
    binding = reason = None
    limited = ()
    if full:
        top = full[-1][1]
        at_max = math.isclose(top, amax, rel_tol=1e-12)
        limited = tuple(
            n
            for n, s in sets.items()
            if (n == "alpha1<1" or not at_max) and any(math.isclose(hi, top, rel_tol=1e-12) for _, hi in s)
        )
    else:
        empty = [n for n in CHECKS if not sets[n]]
        binding = empty[0] if empty else " and ".join(CHECKS)
        probe = conditions(p, x["kp"], x["kd"], x["k"], 0.5 * amax, var.name, x["delta1"], x["delta2"])
        reason = next(
            (f for f, n in zip(probe.failing, probe.failing_names, strict=True) if n == binding),
            "; ".join(probe.failing) or "the conditions' alpha sets do not overlap",
        )
    return FeasibleAlpha(var.name, amax, full, sets, binding, reason, limited)
