r"""The Lyapunov conditions ε1–ε5 of the boundary PD law, as printed and corrected
(docs/lyapunov.md §2–§3): :class:`ConditionReport`, :func:`conditions` and
:func:`compare_table`, with the description of each failing condition. The coefficient algebra
they evaluate is :mod:`flexmodal.lyapunov.algebra`.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from flexmodal.io import from_jsonable_float, to_jsonable
from flexmodal.lyapunov.algebra import (
    CHECKS,
    Term,
    Variant,
    check_params,
    checks,
    delta4_of,
    evaluate,
    formulas_of,
    get_variant,
    rates,
    scalar_inputs,
    variant_terms,
)
from flexmodal.params import Manipulator

__all__ = ["ConditionReport", "compare_table", "conditions"]


# --------------------------------------------------------------------------------------------
# failing-condition descriptions
# --------------------------------------------------------------------------------------------
def _fmt(v) -> str:
    return f"{float(v):.4g}"


def _why(terms) -> str:
    """Name the negative term(s) that outweigh the positive ones."""
    pos = [t for t in terms if t.value > 0]
    neg = sorted((t for t in terms if t.value < 0), key=lambda t: t.value)
    plus = " + ".join(t.label for t in pos) or "0"
    psum = sum(t.value for t in pos)
    if not neg:
        return f"{plus} is not positive"
    if -neg[0].value >= psum:
        return f"the {neg[0].label} term ({neg[0].note}) exceeds {plus} ({_fmt(-neg[0].value)} >= {_fmt(psum)})"
    used, acc = [], 0.0
    for t in neg:
        used.append(t)
        acc -= t.value
        if acc >= psum:
            break
    labels = " and ".join(t.label for t in used)
    return f"the {labels} terms together exceed {plus} ({_fmt(acc)} >= {_fmt(psum)})"


def _describe_alpha1(terms, ev, x) -> str:
    top = max(terms["alpha1"], key=lambda t: t.value)
    amax = x["alpha"] / ev["alpha1"]
    return (
        f"alpha = {_fmt(x['alpha'])} is outside (0, alpha_max = {_fmt(amax)}): alpha1 = "
        f"{_fmt(ev['alpha1'])} >= 1, set by the {top.label} term ({top.note}), so "
        f"H >= alpha2*(W1 + W2) > 0 fails (eq. (20)-(21))"
    )


def _describe(var: Variant, p: Manipulator, name: str, terms, ev, x) -> str:
    """Readable description of one failing condition."""
    f = formulas_of(var, p)
    if name == "alpha1<1":
        return _describe_alpha1(terms, ev, x)
    if name == "eta2>eta1":
        t = (*terms["eta2"], Term("-alpha*rho*L/2", -ev["eta1"], "eta1, tip-velocity term of eq. (28)"))
        return (
            f"eta2 - eta1 = ({f['eta2']}) - {f['eta1']} = {_fmt(ev['gap'])} <= 0: {_why(t)}; "
            f"eq. (32) has no finite eta0"
        )
    value = ev[name]
    head = f"{name} = {f[name]} = {_fmt(value)} {'<' if value < 0 else '='} 0"
    if name == "eps5" and not np.isfinite(ev["eta0"]):
        return f"{head}: eta0 is infinite because eta2 <= eta1"
    if name == "eps5":
        t = (
            Term("k", x["k"], "tip gain"),
            Term("-eta0", -ev["eta0"], "tip velocity absorbed into u_alpha^2, eq. (32)"),
        )
        return f"{head}: {_why(t)}"
    tail = ""
    if name in ("eps1", "eps4") or (name == "eps2" and p.viscous == 0.0):  # proportional to alpha
        tail = f"; {name}/alpha = {_fmt(value / x['alpha'])} for every alpha > 0"
    return f"{head}: {_why(terms[name])}{tail}"


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------
_REPORT_FLOATS = (
    "alpha",
    "alpha_max",
    "alpha1",
    "alpha2",
    "alpha3",
    "eta0",
    "eta1",
    "eta2",
    "eps1",
    "eps2",
    "eps3",
    "eps4",
    "eps5",
    "lambda0",
    "decay_rate",
    "kp",
    "kd",
    "k",
)


@dataclass(frozen=True)
class ConditionReport:
    """The Lyapunov conditions evaluated at one (alpha, gains, delta); made by :func:`conditions`.

    Attributes
    ----------
    variant : {"paper", "corrected"}
    alpha, alpha_max : float
        alpha [1/s] and the bound alpha_max = alpha/alpha1 of alpha1 < 1 (eq. (20)).
    alpha1, alpha2, alpha3 : float
        alpha1 (eq. (19)), alpha2 = 1 - alpha1, alpha3 = 1 + alpha1.
    eta0, eta1, eta2 : float
        eq. (32); eta0 = inf when eta2 <= eta1.
    eps1, eps2, eps3, eps4, eps5 : float
        eq. (34) (paper) or docs/lyapunov.md §2 (corrected).
    lambda0, decay_rate : float
        eq. (33); decay_rate = lambda0/alpha3 [1/s] is certified only when ``feasible``.
    feasible : bool
        Every condition of :data:`CHECKS` holds.
    failing : tuple of str
        One readable description per failing condition, naming the term that makes it fail.
    failing_names : tuple of str
        The names (from :data:`CHECKS`) of the failing conditions, in the same order.
    kp, kd, k, delta1, delta2 : float
        Inputs (delta1, delta2 are None for the paper variant).
    params : Manipulator
    """

    variant: str
    alpha: float
    alpha_max: float
    alpha1: float
    alpha2: float
    alpha3: float
    eta0: float
    eta1: float
    eta2: float
    eps1: float
    eps2: float
    eps3: float
    eps4: float
    eps5: float
    lambda0: float
    decay_rate: float
    feasible: bool
    failing: tuple
    failing_names: tuple
    kp: float
    kd: float
    k: float
    delta1: float | None
    delta2: float | None
    params: Manipulator

    def rates(self) -> dict:
        """The entries 2*eps_i/w_i of lambda0 (eq. (33)); their minimum is ``lambda0``."""
        return {k: float(v) for k, v in rates(vars(self), self.params, self.kp).items()}

    def to_dict(self) -> dict:
        """JSON-ready dict (plain floats, bools, strings; non-finite numbers as in :func:`flexmodal.io.to_jsonable`)."""
        return to_jsonable(dataclasses.asdict(self))

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d: Mapping) -> ConditionReport:
        d = dict(d)
        for name in _REPORT_FLOATS:
            d[name] = from_jsonable_float(d.get(name))
        for name in ("delta1", "delta2"):
            if d.get(name) is not None:
                d[name] = from_jsonable_float(d[name])
        d["failing"], d["failing_names"] = tuple(d["failing"]), tuple(d["failing_names"])
        d["params"] = Manipulator(**d["params"])
        return cls(**d)

    @classmethod
    def from_json(cls, s: str) -> ConditionReport:
        return cls.from_dict(json.loads(s))

    def __str__(self) -> str:
        f = formulas_of(get_variant(self.variant), self.params)
        status = dict(zip(CHECKS, ["ok"] * len(CHECKS), strict=True))
        for name in self.failing_names:
            status[name] = "FAIL"
        rows = [
            ("alpha1", f["alpha1"], self.alpha1, "< 1", status["alpha1<1"]),
            ("alpha2", "1 - alpha1", self.alpha2, "", ""),
            ("alpha3", "1 + alpha1", self.alpha3, "", ""),
        ]
        rows += [(n, f[n], getattr(self, n), "> 0", status[n]) for n in ("eps1", "eps2", "eps3", "eps4")]
        rows += [
            ("eta1", f["eta1"], self.eta1, "", ""),
            ("eta2", f["eta2"], self.eta2, "> eta1", status["eta2>eta1"]),
            ("eta0", f["eta0"], self.eta0, "", ""),
            ("eps5", f["eps5"], self.eps5, "> 0", status["eps5"]),
            ("lambda0", f["lambda0"], self.lambda0, "", ""),
            ("lambda", "lambda0/alpha3 [1/s]", self.decay_rate, "", ""),
        ]
        p = self.params
        w = max(len(r[1]) for r in rows)
        delta = "" if self.delta1 is None else f", delta1 = {self.delta1:g} 1/m^2, delta2 = {self.delta2:g}"
        out = [
            f"Lyapunov conditions, {self.variant} variant ({get_variant(self.variant).section})",
            f"  EI = {p.EI:g} N m^2, rho = {p.rho:g} kg/m, L = {p.L:g} m, Im = {p.Im:g} kg m^2, "
            f"m = {p.m:g} kg; kp = {self.kp:g}, kd = {self.kd:g}, k = {self.k:g}",
        ]
        if p.viscous != 0.0 or p.hub_damping != 0.0:
            out.append(
                f"  damped plant (docs/lyapunov.md §1.2): mu = {p.viscous:g} N s/m^2, B = {p.hub_damping:g} "
                f"N m s/rad; delta4 = (L/2)*sqrt(rho/EI) = {delta4_of(p):.6g} s/m, the hub friction "
                "shares delta2"
            )
        out += [
            f"  alpha = {self.alpha:.6g} 1/s (alpha_max = {self.alpha_max:.6g}){delta}",
            f"  {'quantity':<8} {'formula':<{w}} {'value':>11}  {'needs':<7}",
        ]
        out += [f"  {n:<8} {fm:<{w}} {v:>11.5g}  {need:<7}{st}" for n, fm, v, need, st in rows]
        if self.feasible:
            out.append(f"  certified: H(t) <= H(0) exp(-{self.decay_rate:.4g} t)")
        else:
            out.append(f"  NOT certified ({len(self.failing)} condition(s) fail):")
            out += [f"    - {msg}" for msg in self.failing]
        return "\n".join(out)


def conditions(p: Manipulator, kp, kd, k, alpha, variant="paper", delta1=None, delta2=1.0) -> ConditionReport:
    r"""Evaluate the Lyapunov conditions (eq. (19)-(34); docs/lyapunov.md eq. (L4)-(L7)).

    Parameters
    ----------
    p : Manipulator
        Link parameters (SI), with viscous damping mu and hub friction B for the corrected
        variant.
    kp, kd, k : float
        Gains of tau = -kp e - kd e_t [N m/rad, N m s/rad] and M = -k u_alpha + m l_xxxt(L), > 0.
    alpha : float
        Weight of the cross term W_alpha [1/s], > 0.
    variant : {"paper", "corrected"}
        Printed conditions (paper eq. (32), (34)) or corrected ones (docs/lyapunov.md §2).
    delta1, delta2 : float, optional
        Young weights of the corrected variant: |ab| <= delta a^2 + b^2/(4 delta); delta1 [1/m^2]
        (default 1/(2 L^2)), delta2 [-] (default 1). Not accepted by the paper variant.

    Returns
    -------
    ConditionReport

    Raises
    ------
    ValueError
        For non-positive or non-finite gains, alpha, delta, or an unknown variant; for a damped
        plant with the paper variant (derived for the undamped beam), and for Kelvin-Voigt
        damping with either (docs/lyapunov.md §1.2). The corrected variant takes viscous damping
        ``p.viscous`` and hub friction ``p.hub_damping``.

    Examples
    --------
    >>> from flexmodal import PAPER
    >>> r = conditions(PAPER, 60, 30, 20, 0.25)
    >>> round(r.eps1, 4), r.feasible
    (-0.2917, False)
    """
    var = get_variant(variant)
    p = check_params(p)
    x = scalar_inputs(var, p, kp, kd, k, alpha, delta1, delta2)
    if x["alpha"] is None:
        raise ValueError("alpha must be given (use best_decay to choose it)")
    terms = variant_terms(var, p, x)
    ev = {name: float(v) for name, v in evaluate(terms, p, x).items()}
    names = tuple(name for name, v in checks(ev).items() if not v > 0)
    failing = tuple(_describe(var, p, name, terms, ev, x) for name in names)
    a1 = ev["alpha1"]
    return ConditionReport(
        variant=var.name,
        alpha=x["alpha"],
        alpha_max=x["alpha"] / a1,
        alpha1=a1,
        alpha2=1 - a1,
        alpha3=1 + a1,
        eta0=ev["eta0"],
        eta1=ev["eta1"],
        eta2=ev["eta2"],
        **{n: ev[n] for n in ("eps1", "eps2", "eps3", "eps4", "eps5", "lambda0", "decay_rate")},
        feasible=not failing,
        failing=failing,
        failing_names=names,
        kp=x["kp"],
        kd=x["kd"],
        k=x["k"],
        delta1=x["delta1"],
        delta2=x["delta2"],
        params=p,
    )


def compare_table(reports) -> str:
    """Side-by-side table of several reports (e.g. paper against corrected)."""
    names = (
        "alpha",
        "alpha_max",
        "alpha1",
        "alpha3",
        "eps1",
        "eps2",
        "eps3",
        "eps4",
        "eta1",
        "eta2",
        "eta0",
        "eps5",
        "lambda0",
        "decay_rate",
    )
    head = f"  {'quantity':<11}" + "".join(f" {r.variant:>12}" for r in reports)
    rows = [f"  {n:<11}" + "".join(f" {getattr(r, n):>12.5g}" for r in reports) for n in names]
    rows.append(f"  {'certified':<11}" + "".join(f" {('yes' if r.feasible else 'NO'):>12}" for r in reports))
    return "\n".join([head] + rows)
