r"""Lyapunov certificate of the boundary PD law: conditions eps1-eps5, alpha feasibility, best decay.

Pei et al. (2021), Section 3.2 and Appendix A, prove exponential stability of the closed loop
(docs/model.md; boundary law tau = -kp e - kd e_t, M = -k u_alpha + m l_xxxt(L), u_alpha =
l_t(L) - l_xxx(L)) with the functional (paper eq. (16)-(17), docs/lyapunov.md eq. (L1))

.. math::

    H = W_1 + W_2 + W_\alpha, \qquad
    W_1 = \tfrac12\!\int_0^L\!\rho l_t^2\,dx + \tfrac12 EI\!\int_0^L\! y_{xx}^2\,dx, \qquad
    W_2 = \tfrac12 I_m e_t^2 + \tfrac12 k_p e^2 + \tfrac12 m u_\alpha^2, \\
    W_\alpha = \alpha\rho\!\int_0^L\! x\, l_t\, l_{ex}\,dx + \alpha I_m e\, e_t .

If :math:`\alpha_1 < 1` then :math:`\alpha_2 (W_1+W_2) \le H \le \alpha_3 (W_1+W_2)` with
:math:`\alpha_{2,3} = 1 \mp \alpha_1` (eq. (18)-(21), (L4)), and if every

.. math::

    \varepsilon_1, \dots, \varepsilon_5 > 0, \qquad \eta_2 > \eta_1

holds (eq. (32), (34), (L5)-(L6)) then :math:`\dot H \le -\lambda_0 (W_1+W_2) \le -\lambda H` with

.. math::

    \lambda_0 = \min\!\Big(2\varepsilon_1, 2\varepsilon_2, \frac{2\varepsilon_3}{I_m},
    \frac{2\varepsilon_4}{k_p}, \frac{2\varepsilon_5}{m}\Big), \qquad
    \lambda = \frac{\lambda_0}{\alpha_3} \;[1/s]   \qquad\text{(eq. (33), (L7))}.

Two variants of the coefficients are implemented side by side, sharing one evaluation:

``"paper"``
    Section 4.1 of the spec, exactly as printed (eq. (19), (32), (34)), including the two terms
    without a derivation (-2 alpha L^3/EI in eps1, -2 alpha L^2 in eps4; spec error E2) and the
    printed alpha1 entry 2 alpha rho L^3/EI (E3).
``"corrected"``
    Section 4.3: weighted Young inequalities with delta1 [1/m^2] (tip cross term) and delta2 [-]
    (hub cross term), E2 dropped, alpha1 recomputed (sharp Young).

Each variant is a function returning the terms of eps1-eps4, eta2 and the alpha1 entries; the terms
are plain arithmetic, so the same function feeds the float report (:func:`conditions`), the numpy
grid (:func:`region_plot`) and the casadi program (:func:`best_decay`). All numbers are SI; the
inequalities mix units (spec E5), so the certificate is a statement about SI numbers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from dataclasses import dataclass
from functools import reduce
from typing import Callable, Mapping

import numpy as np

from .params import PAPER, Manipulator, check_positive

__all__ = [
    "VARIANTS", "CHECKS", "FREE", "ALPHA1_MARGIN", "ConditionReport", "FeasibleAlpha", "DecayOptimum",
    "conditions", "feasible_alpha", "best_decay", "default_bounds", "region_plot",
    "compare_table", "add_cli_arguments", "run_cli",
]

#: Names of the two coefficient sets.
VARIANTS = ("paper", "corrected")
#: The conditions, in the order they are checked and reported.
CHECKS = ("alpha1<1", "eps1", "eps2", "eps3", "eps4", "eta2>eta1", "eps5")
#: Quantities :func:`best_decay` may optimize.
FREE = ("alpha", "delta1", "delta2", "kp", "kd", "k")
#: alpha1 < 1 is an open condition; optimizers and grids stop at alpha1 <= 1 - ALPHA1_MARGIN.
ALPHA1_MARGIN = 1e-3
_GAINS = ("kp", "kd", "k")


# --------------------------------------------------------------------------------------------
# coefficient functions of the two variants
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Term:
    """One additive term of a condition: printable label, value, where it comes from."""

    label: str
    value: object  # float, ndarray or casadi expression
    note: str = ""


_TIP_YOUNG = "Young bound of the tip cross term"
_HUB_YOUNG = "Young bound of the hub cross term alpha*kd*e*e_t"
_E2 = "printed without a derivation, E2"


def _paper_terms(p: Manipulator, kp, kd, k, a, d1, d2) -> dict:
    """Terms of spec section 4.1 (paper eq. (19), (32), (34)) as printed; ``d1, d2`` are unused."""
    EI, rho, L, Im = p.EI, p.rho, p.L, p.Im
    T = _Term
    return {
        "eps1": (T("3/2*alpha", 1.5 * a, "from (Walpha1)_t, eq. (27)"),
                 T("-2*alpha*L^2", -2 * a * L**2, _TIP_YOUNG),
                 T("-2*alpha*L^3/EI", -2 * a * L**3 / EI, _E2)),
        "eps2": (T("alpha/2", 0.5 * a, "from (Walpha2)_t, eq. (28)"),),
        "eps3": (T("kd", kd, "hub damping"),
                 T("-alpha*Im", -a * Im, "from (Walpha3)_t, eq. (29)"),
                 T("-alpha*kd", -a * kd, _HUB_YOUNG)),
        "eps4": (T("alpha*kp", a * kp, "from (Walpha3)_t, eq. (29)"),
                 T("-alpha*kd", -a * kd, _HUB_YOUNG),
                 T("-2*alpha*EI*L", -2 * a * EI * L, _TIP_YOUNG),
                 T("-2*alpha*L^2", -2 * a * L**2, _E2)),
        "eta2": (T("EI", EI, "tip shear dissipation, eq. (26)"),
                 T("-alpha*EI*L", -a * EI * L, _TIP_YOUNG)),
        "alpha1": (T("2*alpha*L", 2 * a * L, "rho*l_t^2 entry"),
                   T("2*alpha*rho*L^3/EI", 2 * a * rho * L**3 / EI, "EI*y_xx^2 entry as printed, E3"),
                   T("2*alpha*(Im + 2*rho*L^2)/kp", 2 * a * (Im + 2 * rho * L**2) / kp, "kp*e^2 entry"),
                   T("2*alpha", 2 * a, "Im*e_t^2 entry")),
    }


def _corrected_terms(p: Manipulator, kp, kd, k, a, d1, d2) -> dict:
    """Terms of spec section 4.3: weighted Young with ``d1`` [1/m^2] and ``d2`` [-]."""
    EI, rho, L, Im = p.EI, p.rho, p.L, p.Im
    T = _Term
    return {
        "eps1": (T("3/2*alpha", 1.5 * a, "from (Walpha1)_t"),
                 T("-2*alpha*delta1*L^2", -2 * a * d1 * L**2, _TIP_YOUNG)),
        "eps2": (T("alpha/2", 0.5 * a, "from (Walpha2)_t"),),
        "eps3": (T("kd", kd, "hub damping"),
                 T("-alpha*Im", -a * Im, "from (Walpha3)_t"),
                 T("-alpha*kd/(4*delta2)", -a * kd / (4 * d2), _HUB_YOUNG)),
        "eps4": (T("alpha*kp", a * kp, "from (Walpha3)_t"),
                 T("-alpha*kd*delta2", -a * kd * d2, _HUB_YOUNG),
                 T("-2*alpha*EI*L*delta1", -2 * a * EI * L * d1, _TIP_YOUNG)),
        "eta2": (T("EI", EI, "tip shear dissipation"),
                 T("-alpha*EI*L/(4*delta1)", -a * EI * L / (4 * d1), _TIP_YOUNG)),
        "alpha1": (T("alpha*L", a * L, "rho*l_t^2 entry"),
                   T("2*alpha*rho*L^3/EI", 2 * a * rho * L**3 / EI, "EI*y_xx^2 entry"),
                   T("alpha*(Im + 2*rho*L^2)/kp", a * (Im + 2 * rho * L**2) / kp, "kp*e^2 entry"),
                   T("alpha", a, "Im*e_t^2 entry")),
    }


@dataclass(frozen=True)
class _Variant:
    name: str
    section: str
    terms: Callable[..., dict]
    formulas: Mapping[str, str]
    uses_delta: bool


_SHARED_FORMULAS = {
    "eps2": "alpha/2",
    "eta1": "alpha*rho*L/2",
    "eta0": "max(eta1, eta1*eta2/(eta2 - eta1))",
    "eps5": "k - eta0",
    "lambda0": "min(2*eps1, 2*eps2, 2*eps3/Im, 2*eps4/kp, 2*eps5/m)",
    "decay_rate": "lambda0/alpha3",
}

_VARIANT_TABLE = {
    "paper": _Variant("paper", "spec 4.1, as printed", _paper_terms, {
        **_SHARED_FORMULAS,
        "alpha1": "max(2*alpha*L, 2*alpha*rho*L^3/EI, 2*alpha*(Im + 2*rho*L^2)/kp, 2*alpha)",
        "eps1": "alpha*(3/2 - 2L^2 - 2L^3/EI)",
        "eps3": "kd - alpha*Im - alpha*kd",
        "eps4": "alpha*(kp - kd - 2*EI*L - 2L^2)",
        "eta2": "EI - alpha*EI*L",
    }, uses_delta=False),
    "corrected": _Variant("corrected", "spec 4.3", _corrected_terms, {
        **_SHARED_FORMULAS,
        "alpha1": "alpha*max(L, 2*rho*L^3/EI, (Im + 2*rho*L^2)/kp, 1)",
        "eps1": "alpha*(3/2 - 2*delta1*L^2)",
        "eps3": "kd - alpha*Im - alpha*kd/(4*delta2)",
        "eps4": "alpha*(kp - kd*delta2 - 2*EI*L*delta1)",
        "eta2": "EI*(1 - alpha*L/(4*delta1))",
    }, uses_delta=True),
}


def _get_variant(variant) -> _Variant:
    try:
        return _VARIANT_TABLE[variant]
    except (KeyError, TypeError):
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}") from None


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------
def _check_params(p) -> Manipulator:
    if not isinstance(p, Manipulator):
        raise TypeError(f"p must be a flexmodal.Manipulator, got {type(p).__name__}")
    return p


def _inputs(var: _Variant, p: Manipulator, kp, kd, k, alpha, delta1, delta2) -> dict:
    """Validated scalar inputs; ``alpha=None`` is kept (best_decay chooses it)."""
    x = {name: check_positive(name, v) for name, v in (("kp", kp), ("kd", kd), ("k", k))}
    x["alpha"] = None if alpha is None else check_positive("alpha", alpha)
    if var.uses_delta:
        x["delta1"] = 0.5 / p.L**2 if delta1 is None else check_positive("delta1", delta1)
        x["delta2"] = 1.0 if delta2 is None else check_positive("delta2", delta2)
    else:
        if delta1 is not None or (delta2 is not None and float(delta2) != 1.0):
            raise ValueError("delta1/delta2 belong to variant='corrected'; the paper variant uses the "
                             "unweighted Lemma 1 (delta = 1)")
        x["delta1"] = x["delta2"] = None
    return x


def _terms(var: _Variant, p: Manipulator, x: Mapping) -> dict:
    return var.terms(p, x["kp"], x["kd"], x["k"], x["alpha"], x["delta1"], x["delta2"])


# --------------------------------------------------------------------------------------------
# shared evaluation (floats or numpy arrays)
# --------------------------------------------------------------------------------------------
def _total(terms) -> object:
    return sum(t.value for t in terms)


def _eta1(p: Manipulator, alpha):
    """eta1 = alpha*rho*L/2, the coefficient of the tip velocity l_t(L)^2 in eq. (28)."""
    return 0.5 * alpha * p.rho * p.L


def _rate(eps, weight):
    """2*eps/weight, the entry of lambda0 for a term weighted ``weight/2`` in W1 + W2 (eq. (33)).

    A zero weight (Im = 0 or m = 0) removes the term from W1 + W2: the entry is +inf when eps > 0
    (no constraint on lambda0) and -inf otherwise.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        pos = np.asarray(weight) > 0
        return np.where(pos, 2 * eps / np.where(pos, weight, 1.0), np.where(eps > 0, np.inf, -np.inf))


def _rates(ev: Mapping, p: Manipulator, kp) -> dict:
    return {"eps1": 2 * ev["eps1"], "eps2": 2 * ev["eps2"], "eps3": _rate(ev["eps3"], p.Im),
            "eps4": _rate(ev["eps4"], kp), "eps5": _rate(ev["eps5"], p.m)}


def _evaluate(terms: Mapping, p: Manipulator, x: Mapping) -> dict:
    """All quantities of eq. (19)-(34) from the variant's terms; broadcasts over numpy arrays."""
    ev = {name: _total(terms[name]) for name in ("eps1", "eps2", "eps3", "eps4", "eta2")}
    ev["alpha1"] = reduce(np.maximum, (t.value for t in terms["alpha1"]))
    ev["eta1"] = eta1 = _eta1(p, x["alpha"])
    ev["gap"] = gap = ev["eta2"] - eta1
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = gap > 0
        eta0 = np.maximum(eta1, eta1 * ev["eta2"] / np.where(ok, gap, 1.0))
        ev["eta0"] = np.where(ok, eta0, np.inf)
    ev["eps5"] = x["k"] - ev["eta0"]
    ev["lambda0"] = reduce(np.minimum, _rates(ev, p, x["kp"]).values())
    ev["decay_rate"] = ev["lambda0"] / (1 + ev["alpha1"])
    return ev


def _checks(ev: Mapping) -> dict:
    """Each condition of :data:`CHECKS` as ``value > 0`` (eps5 = -inf when eta2 <= eta1)."""
    return {"alpha1<1": 1 - ev["alpha1"], "eps1": ev["eps1"], "eps2": ev["eps2"], "eps3": ev["eps3"],
            "eps4": ev["eps4"], "eta2>eta1": ev["gap"], "eps5": ev["eps5"]}


def _margins(ev: Mapping, x: Mapping) -> dict:
    """:func:`_checks` with eps5 in the continuous form k*(eta2 - eta1) - eta1*eta2.

    Given eta2 > eta1 > 0, eps5 = k - eta0 > 0 is equivalent to k*(eta2 - eta1) > eta1*eta2 (eq.
    (32)); that form is quadratic in alpha and the other margins are affine (feasible_alpha).
    """
    return {**_checks(ev), "eps5": x["k"] * ev["gap"] - ev["eta1"] * ev["eta2"]}


def _alpha_max(var: _Variant, p: Manipulator, x: Mapping):
    """alpha_max = 1/(alpha1 at alpha = 1): alpha1 is proportional to alpha (eq. (19))."""
    return 1.0 / _evaluate(_terms(var, p, {**x, "alpha": 1.0}), p, {**x, "alpha": 1.0})["alpha1"]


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
        return (f"the {neg[0].label} term ({neg[0].note}) exceeds {plus} "
                f"({_fmt(-neg[0].value)} >= {_fmt(psum)})")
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
    return (f"alpha = {_fmt(x['alpha'])} is outside (0, alpha_max = {_fmt(amax)}): alpha1 = "
            f"{_fmt(ev['alpha1'])} >= 1, set by the {top.label} term ({top.note}), so "
            f"H >= alpha2*(W1 + W2) > 0 fails (eq. (20)-(21))")


def _describe(var: _Variant, name: str, terms, ev, x) -> str:
    """Readable description of one failing condition."""
    f = var.formulas
    if name == "alpha1<1":
        return _describe_alpha1(terms, ev, x)
    if name == "eta2>eta1":
        t = (*terms["eta2"], _Term("-alpha*rho*L/2", -ev["eta1"], "eta1, tip-velocity term of eq. (28)"))
        return (f"eta2 - eta1 = ({f['eta2']}) - {f['eta1']} = {_fmt(ev['gap'])} <= 0: {_why(t)}; "
                f"eq. (32) has no finite eta0")
    value = ev[name]
    head = f"{name} = {f[name]} = {_fmt(value)} {'<' if value < 0 else '='} 0"
    if name == "eps5" and not np.isfinite(ev["eta0"]):
        return f"{head}: eta0 is infinite because eta2 <= eta1"
    if name == "eps5":
        t = (_Term("k", x["k"], "tip gain"),
             _Term("-eta0", -ev["eta0"], "tip velocity absorbed into u_alpha^2, eq. (32)"))
        return f"{head}: {_why(t)}"
    tail = ""
    if name in ("eps1", "eps2", "eps4"):
        tail = f"; {name}/alpha = {_fmt(value / x['alpha'])} for every alpha > 0"
    return f"{head}: {_why(terms[name])}{tail}"


# --------------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------------
def _jsonable(v):
    """Plain JSON types; non-finite floats become the strings 'inf', '-inf', 'nan'."""
    if isinstance(v, dict):
        return {k: _jsonable(w) for k, w in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(w) for w in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    return v


_REPORT_FLOATS = ("alpha", "alpha_max", "alpha1", "alpha2", "alpha3", "eta0", "eta1", "eta2", "eps1",
                  "eps2", "eps3", "eps4", "eps5", "lambda0", "decay_rate", "kp", "kd", "k")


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
        eq. (34) (paper) or spec 4.3 (corrected).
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
        return {k: float(v) for k, v in _rates(vars(self), self.params, self.kp).items()}

    def to_dict(self) -> dict:
        """JSON-ready dict (plain floats, bools, strings; non-finite floats as strings)."""
        return _jsonable(dataclasses.asdict(self))

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d: Mapping) -> "ConditionReport":
        d = dict(d)
        for name in _REPORT_FLOATS + ("delta1", "delta2"):
            if d.get(name) is not None:
                d[name] = float(d[name])
        d["failing"], d["failing_names"] = tuple(d["failing"]), tuple(d["failing_names"])
        d["params"] = Manipulator(**d["params"])
        return cls(**d)

    @classmethod
    def from_json(cls, s: str) -> "ConditionReport":
        return cls.from_dict(json.loads(s))

    def __str__(self) -> str:
        f = _VARIANT_TABLE[self.variant].formulas
        status = dict(zip(CHECKS, ["ok"] * len(CHECKS)))
        for name in self.failing_names:
            status[name] = "FAIL"
        rows = [("alpha1", f["alpha1"], self.alpha1, "< 1", status["alpha1<1"]),
                ("alpha2", "1 - alpha1", self.alpha2, "", ""), ("alpha3", "1 + alpha1", self.alpha3, "", "")]
        rows += [(n, f[n], getattr(self, n), "> 0", status[n]) for n in ("eps1", "eps2", "eps3", "eps4")]
        rows += [("eta1", f["eta1"], self.eta1, "", ""),
                 ("eta2", f["eta2"], self.eta2, "> eta1", status["eta2>eta1"]),
                 ("eta0", f["eta0"], self.eta0, "", ""),
                 ("eps5", f["eps5"], self.eps5, "> 0", status["eps5"]),
                 ("lambda0", f["lambda0"], self.lambda0, "", ""),
                 ("lambda", "lambda0/alpha3 [1/s]", self.decay_rate, "", "")]
        p = self.params
        w = max(len(r[1]) for r in rows)
        delta = "" if self.delta1 is None else f", delta1 = {self.delta1:g} 1/m^2, delta2 = {self.delta2:g}"
        out = [f"Lyapunov conditions, {self.variant} variant ({_VARIANT_TABLE[self.variant].section})",
               f"  EI = {p.EI:g} N m^2, rho = {p.rho:g} kg/m, L = {p.L:g} m, Im = {p.Im:g} kg m^2, "
               f"m = {p.m:g} kg; kp = {self.kp:g}, kd = {self.kd:g}, k = {self.k:g}",
               f"  alpha = {self.alpha:.6g} 1/s (alpha_max = {self.alpha_max:.6g}){delta}",
               f"  {'quantity':<8} {'formula':<{w}} {'value':>11}  {'needs':<7}"]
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
        Link parameters (SI).
    kp, kd, k : float
        Gains of tau = -kp e - kd e_t [N m/rad, N m s/rad] and M = -k u_alpha + m l_xxxt(L), > 0.
    alpha : float
        Weight of the cross term W_alpha [1/s], > 0.
    variant : {"paper", "corrected"}
        Printed conditions (spec 4.1) or corrected ones (spec 4.3).
    delta1, delta2 : float, optional
        Young weights of the corrected variant: |ab| <= delta a^2 + b^2/(4 delta); delta1 [1/m^2]
        (default 1/(2 L^2)), delta2 [-] (default 1). Not accepted by the paper variant.

    Returns
    -------
    ConditionReport

    Raises
    ------
    ValueError
        For non-positive or non-finite gains, alpha, delta, or an unknown variant.

    Examples
    --------
    >>> from flexmodal import PAPER
    >>> r = conditions(PAPER, 60, 30, 20, 0.25)
    >>> round(r.eps1, 4), r.feasible
    (-0.2917, False)
    """
    var = _get_variant(variant)
    p = _check_params(p)
    x = _inputs(var, p, kp, kd, k, alpha, delta1, delta2)
    if x["alpha"] is None:
        raise ValueError("alpha must be given (use best_decay to choose it)")
    terms = _terms(var, p, x)
    ev = {name: float(v) for name, v in _evaluate(terms, p, x).items()}
    names = tuple(name for name, v in _checks(ev).items() if not v > 0)
    failing = tuple(_describe(var, name, terms, ev, x) for name in names)
    a1 = ev["alpha1"]
    return ConditionReport(
        variant=var.name, alpha=x["alpha"], alpha_max=x["alpha"] / a1, alpha1=a1, alpha2=1 - a1,
        alpha3=1 + a1, eta0=ev["eta0"], eta1=ev["eta1"], eta2=ev["eta2"],
        **{n: ev[n] for n in ("eps1", "eps2", "eps3", "eps4", "eps5", "lambda0", "decay_rate")},
        feasible=not failing, failing=failing, failing_names=names, kp=x["kp"], kd=x["kd"], k=x["k"],
        delta1=x["delta1"], delta2=x["delta2"], params=p)


def compare_table(reports) -> str:
    """Side-by-side table of several reports (e.g. paper against corrected)."""
    names = ("alpha", "alpha_max", "alpha1", "alpha3", "eps1", "eps2", "eps3", "eps4", "eta1", "eta2",
             "eta0", "eps5", "lambda0", "decay_rate")
    head = f"  {'quantity':<11}" + "".join(f" {r.variant:>12}" for r in reports)
    rows = [f"  {n:<11}" + "".join(f" {getattr(r, n):>12.5g}" for r in reports) for n in names]
    rows.append(f"  {'certified':<11}" + "".join(f" {('yes' if r.feasible else 'NO'):>12}" for r in reports))
    return "\n".join([head] + rows)


# --------------------------------------------------------------------------------------------
# feasible alpha
# --------------------------------------------------------------------------------------------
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
    from scipy.optimize import brentq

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
    pieces = [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a and margin(0.5 * (a + b)) > 0]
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
        return _jsonable(dataclasses.asdict(self))

    def __str__(self) -> str:
        if not self.feasible:
            return (f"{self.variant}: no alpha in (0, {self.alpha_max:.6g}) satisfies every condition; "
                    f"binding: {self.binding}\n  {self.reason}")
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
    var = _get_variant(variant)
    p = _check_params(p)
    x = _inputs(var, p, kp, kd, k, None, delta1, delta2)
    amax = float(_alpha_max(var, p, x))

    def margin_fn(name):
        def m(a):
            xa = {**x, "alpha": a}
            return _margins(_evaluate(_terms(var, p, xa), p, xa), xa)[name]
        return m

    sets = {name: _positive_set(margin_fn(name), amax) for name in CHECKS}
    sets["eps5"] = _intersect(sets["eps5"], sets["eta2>eta1"])
    full = reduce(_intersect, sets.values(), ((0.0, amax),))
    binding = reason = None
    limited = ()
    if full:
        top = full[-1][1]
        at_max = math.isclose(top, amax, rel_tol=1e-12)
        limited = tuple(n for n, s in sets.items() if (n == "alpha1<1" or not at_max)
                        and any(math.isclose(hi, top, rel_tol=1e-12) for _, hi in s))
    else:
        empty = [n for n in CHECKS if not sets[n]]
        binding = empty[0] if empty else " and ".join(CHECKS)
        probe = conditions(p, x["kp"], x["kd"], x["k"], 0.5 * amax, var.name, x["delta1"], x["delta2"])
        reason = next((f for f, n in zip(probe.failing, probe.failing_names) if n == binding),
                      "; ".join(probe.failing) or "the conditions' alpha sets do not overlap")
    return FeasibleAlpha(var.name, amax, full, sets, binding, reason, limited)


# --------------------------------------------------------------------------------------------
# best certified decay rate (casadi / IPOPT)
# --------------------------------------------------------------------------------------------
_IPOPT_OPTS = {"ipopt.print_level": 0, "print_time": 0, "ipopt.sb": "yes", "ipopt.tol": 1e-10,
               "ipopt.max_iter": 500, "ipopt.bound_relax_factor": 0.0}


def default_bounds(p: Manipulator) -> dict:
    """Default box of each quantity :func:`best_decay` may free (SI; delta1 scales with 1/L^2)."""
    return {"alpha": (1e-9, 1e3), "delta1": (1e-3 / p.L**2, 10.0 / p.L**2), "delta2": (1e-3, 100.0),
            "kp": (1.0, 500.0), "kd": (0.1, 300.0), "k": (0.1, 300.0)}


def _check_free(var: _Variant, free, alpha) -> tuple:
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
        lo, hi = (check_positive(f"lower bound of {name}", lohi[0]),
                  check_positive(f"upper bound of {name}", lohi[1]))
        if not lo < hi:
            raise ValueError(f"bounds of {name} must satisfy lower < upper, got {lohi}")
        box[name] = (lo, hi)
    return {n: box[n] for n in free}


def _decay_program(var: _Variant, p: Manipulator, x: Mapping, free, box, margin):
    """Epigraph NLP: max t/(1+s) s.t. t <= 2 eps_i / w_i, s >= every alpha1 entry, s <= 1 - margin."""
    import casadi as ca

    syms = {n: ca.SX.sym(n) for n in free}
    v = {**x, **syms}
    t, s = ca.SX.sym("lambda0"), ca.SX.sym("alpha1")
    terms = _terms(var, p, v)
    e = {name: _total(terms[name]) for name in ("eps1", "eps2", "eps3", "eps4", "eta2")}
    eta1 = _eta1(p, v["alpha"])
    gap = e["eta2"] - eta1
    rows = [t - 2 * e["eps1"], t - 2 * e["eps2"], t * p.Im - 2 * e["eps3"], t * v["kp"] - 2 * e["eps4"],
            eta1 * e["eta2"] - (v["k"] - 0.5 * t * p.m) * gap,  # t*m <= 2*(k - eta0), eq. (32)
            1e-9 * p.EI - gap]                                     # eta2 > eta1
    rows += [entry.value - s for entry in terms["alpha1"]]
    z = ca.vertcat(*syms.values(), t, s)
    nlp = {"x": z, "f": -t / (1 + s), "g": ca.vertcat(*rows)}
    solver = ca.nlpsol("best_decay", "ipopt", nlp, _IPOPT_OPTS)
    lbx = [box[n][0] for n in free] + [-np.inf, 0.0]
    ubx = [box[n][1] for n in free] + [np.inf, 1.0 - margin]

    def solve(start: Mapping) -> dict:
        ev = _evaluate(_terms(var, p, start), p, start)
        t0 = float(np.clip(ev["lambda0"], -1e3, 1e3))
        z0 = [start[n] for n in free] + [t0, min(float(ev["alpha1"]), 1.0 - margin)]
        sol = solver(x0=z0, lbx=lbx, ubx=ubx, lbg=-np.inf, ubg=0.0)
        zs = np.asarray(sol["x"]).ravel()
        z = {**start, **{n: float(np.clip(zs[i], *box[n])) for i, n in enumerate(free)}}
        if "alpha" in free:  # undo IPOPT's tolerance on alpha1 <= 1 - margin (alpha1 ~ alpha)
            a1 = float(_evaluate(_terms(var, p, z), p, z)["alpha1"])
            z["alpha"] *= min(1.0, (1.0 - margin) / a1)
        return z

    return solve


def _starts(var: _Variant, p: Manipulator, x: Mapping, free, box):
    """A few starting points: alpha at 0.5, 0.9, 0.2 of alpha_max; other free values scaled."""
    for frac, scale in ((0.5, 1.0), (0.9, 0.6), (0.2, 1.5)):
        z = dict(x)
        for n in free:
            if n != "alpha":
                z[n] = float(np.clip(x[n] * scale, *box[n]))
        if "alpha" in free:
            z["alpha"] = float(np.clip(frac * _alpha_max(var, p, z), *box["alpha"]))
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
        return _jsonable(dataclasses.asdict(self))

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    def __str__(self) -> str:
        free = ", ".join(self.free)
        if not self.feasible:
            head = (f"best certified decay, {self.variant} variant (free: {free}): NO certificate; "
                    f"binding: {self.binding}\n  {self.reason}\n  report at alpha = alpha_max/2:")
        else:
            head = (f"best certified decay, {self.variant} variant (free: {free}): "
                    f"lambda = {self.decay_rate:.6g} 1/s at alpha = {self.alpha:.6g}; "
                    f"active: {', '.join(self.active)}")
        return head + "\n" + str(self.report)


def best_decay(p: Manipulator, kp, kd, k, variant="corrected", free=("alpha",), delta1=None, delta2=1.0, *,
               alpha=None, bounds=None, alpha1_margin=ALPHA1_MARGIN) -> DecayOptimum:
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
    var = _get_variant(variant)
    p = _check_params(p)
    x = _inputs(var, p, kp, kd, k, alpha, delta1, delta2)
    free = _check_free(var, free, x["alpha"])
    box = _box(p, free, bounds)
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
    return DecayOptimum(var.name, True, best.decay_rate, best.alpha, best.delta1, best.delta2, best.kp,
                        best.kd, best.k, free, _active(best, free, box, margin), None, None, best)


def _infeasible(var: _Variant, p: Manipulator, x: Mapping, free) -> DecayOptimum:
    args = (p, x["kp"], x["kd"], x["k"], var.name, x["delta1"], x["delta2"])
    fa = feasible_alpha(*args)
    a = x["alpha"] if "alpha" not in free else 0.5 * fa.alpha_max
    rep = conditions(p, x["kp"], x["kd"], x["k"], a, var.name, x["delta1"], x["delta2"])
    if fa.binding is None and rep.feasible:
        raise RuntimeError(f"IPOPT found no certified point although {fa}")
    binding = fa.binding if fa.binding else rep.failing_names[0]
    reason = fa.reason if fa.binding else rep.failing[0]
    return DecayOptimum(var.name, False, None, a, x["delta1"], x["delta2"], x["kp"], x["kd"], x["k"],
                        free, (), binding, reason, rep)


# Reserved for the lead (written once simulation results exist):
#   functional(result, alpha, variant)  -> H(t) = W1 + W2 + W_alpha along a simulation Result
#   verify_decay(result, ...)           -> check H(t) <= H(0) exp(-lambda t) along that Result


# --------------------------------------------------------------------------------------------
# (kp, kd) region figure
# --------------------------------------------------------------------------------------------
def _region_decay(var: _Variant, p: Manipulator, KP, KD, k, alpha, d1, d2, n_alpha=240):
    """Certified lambda on arrays KP, KD (best over an alpha grid in (0, alpha_max)), and a margin.

    Returns ``(lam, edge)``: ``lam`` is the best lambda0/alpha3 (not masked), ``edge`` the best
    lambda0/(alpha*alpha3). A point has a certificate iff either is > 0 (lambda0 > 0 needs every
    eps_i > 0, eps5 is -inf when eta2 <= eta1, and the grid keeps alpha1 <= 1 - ALPHA1_MARGIN).
    ``edge`` does not shrink with alpha (eps1, eps2, eps4 are proportional to alpha), so its zero
    contour is a smooth region boundary.
    """
    x = {"kp": KP[..., None], "kd": KD[..., None], "k": k, "delta1": d1, "delta2": d2}
    if alpha is None:
        u = np.linspace(1.0 / n_alpha, 1.0 - ALPHA1_MARGIN, n_alpha)
        x["alpha"] = u * _alpha_max(var, p, {**x, "alpha": 1.0})
    else:
        x["alpha"] = np.full((1, 1, 1), alpha)
    ev = _evaluate(_terms(var, p, x), p, x)
    score = np.where(ev["alpha1"] < 1, ev["decay_rate"], -np.inf)
    return score.max(axis=-1), (score / x["alpha"]).max(axis=-1)


def _check_range(name, r) -> tuple:
    lo, hi = check_positive(f"{name}[0]", r[0]), check_positive(f"{name}[1]", r[1])
    if not lo < hi:
        raise ValueError(f"{name} must be (low, high) with low < high, got {r}")
    return lo, hi


def region_plot(p: Manipulator, kp_range, kd_range, k, variant="corrected", alpha=None, n=60, *,
                delta1=None, delta2=1.0, ax=None, mark=(60.0, 30.0)):
    """Figure of the (kp, kd) region with a Lyapunov certificate, coloured by the certified lambda.

    Parameters
    ----------
    p : Manipulator
    kp_range, kd_range : (float, float)
        Ranges of kp [N m/rad] and kd [N m s/rad].
    k : float
        Tip gain.
    variant : {"paper", "corrected"}
    alpha : float, optional
        Fixed alpha; by default the best alpha in (0, alpha_max) on a 240-point grid per (kp, kd)
        (alpha1 <= 1 - :data:`ALPHA1_MARGIN`).
    n : int
        Grid points per axis.
    delta1, delta2 : float, optional
        Corrected variant's Young weights (as in :func:`conditions`).
    ax : matplotlib Axes, optional
        Draw into this axes; otherwise a new figure is made (without pyplot).
    mark : (float, float) or None
        The (kp, kd) point to mark; default Table 1's (60, 30).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from matplotlib.ticker import MaxNLocator

    var = _get_variant(variant)
    p = _check_params(p)
    x = _inputs(var, p, 1.0, 1.0, k, alpha, delta1, delta2)
    kp_lo, kp_hi = _check_range("kp_range", kp_range)
    kd_lo, kd_hi = _check_range("kd_range", kd_range)
    if int(n) < 2:
        raise ValueError(f"n must be >= 2, got {n!r}")
    KP, KD = np.meshgrid(np.linspace(kp_lo, kp_hi, int(n)), np.linspace(kd_lo, kd_hi, int(n)))
    lam, edge = _region_decay(var, p, KP, KD, x["k"], x["alpha"], x["delta1"], x["delta2"])
    fig = Figure(figsize=(6.4, 4.8), layout="constrained") if ax is None else ax.figure
    ax = fig.add_subplot() if ax is None else ax
    ok = edge > 0
    edge = np.maximum(edge, np.where(np.isfinite(edge), edge, 0).min() - 1.0)  # finite for contourf
    handles = [Patch(facecolor="0.88", edgecolor="0.35", hatch="///", label="no certificate")]
    if ok.any():
        levels = MaxNLocator(nbins=10).tick_values(0.0, float(lam.max()))
        cs = ax.contourf(KP, KD, lam, levels=levels[levels >= 0], cmap="viridis")
        fig.colorbar(cs, ax=ax, label="certified decay rate λ [1/s]")
    if (~ok).any():  # drawn over the fill, up to the smooth boundary edge = 0
        ax.contourf(KP, KD, edge, levels=[edge.min(), 0.0], colors=["0.88"], hatches=["///"])
    if ok.any() and (~ok).any():
        ax.contour(KP, KD, edge, levels=[0.0], colors="k", linewidths=1.2)
    if not ok.any():
        probe = feasible_alpha(p, *(0.5 * (kp_lo + kp_hi), 0.5 * (kd_lo + kd_hi)), x["k"], var.name,
                               x["delta1"], x["delta2"])
        why = f"\nbinding: {probe.binding} fails for every α" if probe.binding else ""
        ax.text(0.5, 0.8, f"no (kp, kd) in range has a certificate{why}", transform=ax.transAxes,
                ha="center", va="center", bbox=dict(facecolor="white", edgecolor="0.3"))
    if mark is not None:
        lam_m = _region_decay(var, p, np.array([[mark[0]]]), np.array([[mark[1]]]), x["k"], x["alpha"],
                              x["delta1"], x["delta2"])[0][0, 0]
        txt = f"λ = {lam_m:.3f} 1/s" if lam_m > 0 else "no certificate"
        ax.plot(*mark, marker="*", ms=15, color="tab:red", mec="white", ls="none")
        handles.append(Line2D([], [], marker="*", ms=12, color="tab:red", ls="none",
                              label=f"Table 1: kp = {mark[0]:g}, kd = {mark[1]:g} ({txt})"))
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_xlabel("kp [N·m/rad]")
    ax.set_ylabel("kd [N·m·s/rad]")
    which = "best α" if alpha is None else f"α = {alpha:g} 1/s"
    delta = f", δ1 = {x['delta1']:g} 1/m², δ2 = {x['delta2']:g}" if var.uses_delta else ""
    ax.set_title(f"{var.name} conditions ({var.section}), k = {x['k']:g}, {which}{delta}", fontsize=9)
    return fig


# --------------------------------------------------------------------------------------------
# command line: `flexmodal lyapunov`
# --------------------------------------------------------------------------------------------
def add_cli_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``flexmodal lyapunov`` to ``parser`` (options it already has are kept)."""
    specs = [
        (("--kp",), dict(type=float, default=60.0, help="hub proportional gain [N m/rad] (default 60)")),
        (("--kd",), dict(type=float, default=30.0, help="hub derivative gain [N m s/rad] (default 30)")),
        (("--k",), dict(type=float, default=20.0, help="tip gain (default 20)")),
        (("--alpha",), dict(type=float, default=None,
                            help="alpha [1/s]; default: the best alpha (best_decay)")),
        (("--variant",), dict(choices=VARIANTS, default=None,
                              help="conditions to check; default: paper, with corrected beside it")),
        (("--delta1",), dict(type=float, default=None, help="corrected variant's delta1 [1/m^2] (1/(2L^2))")),
        (("--delta2",), dict(type=float, default=None, help="corrected variant's delta2 (default 1)")),
        (("--json",), dict(action="store_true", help="print JSON instead of tables")),
    ]
    specs += [((f"--{n}",), dict(type=float, default=None, help=f"{n} (default: Table 1, {getattr(PAPER, n):g})"))
              for n in ("EI", "rho", "L", "Im", "m")]
    for flags, kw in specs:
        try:
            parser.add_argument(*flags, **kw)
        except argparse.ArgumentError:  # the host parser already defines it (e.g. --EI)
            pass
    return parser


def _cli_params(args) -> Manipulator:
    vals = {n: getattr(args, n, None) for n in ("EI", "rho", "L", "Im", "m")}
    return PAPER.with_(**{n: v for n, v in vals.items() if v is not None})


def _cli_one(p, args, variant):
    # with no --variant, --delta1/--delta2 go to the corrected set only; with --variant paper they
    # are passed on, so that conditions() rejects them
    own = variant == "corrected" or args.variant == variant
    deltas = (args.delta1, args.delta2) if own else (None, None)
    if args.alpha is not None:
        return conditions(p, args.kp, args.kd, args.k, args.alpha, variant, *deltas)
    return best_decay(p, args.kp, args.kd, args.k, variant, ("alpha",), *deltas)


def _cli_report(r):
    return r if isinstance(r, ConditionReport) else r.report


def run_cli(args) -> int:
    """Run ``flexmodal lyapunov``; 0 if certified, 1 if not, 2 for bad input.

    With no ``--variant`` the paper's printed conditions decide the exit status and the corrected
    ones are printed beside them. With no ``--alpha`` the best alpha is used (:func:`best_decay`).
    """
    try:
        p = _cli_params(args)
        variants = (args.variant,) if args.variant else VARIANTS
        results = {v: _cli_one(p, args, v) for v in variants}
    except ValueError as exc:
        print(f"flexmodal lyapunov: error: {exc}", file=sys.stderr)
        return 2
    primary = _cli_report(results[variants[0]])
    if args.json:
        print(json.dumps({v: r.to_dict() for v, r in results.items()}, indent=2))
    else:
        for r in results.values():
            print(r)
            print()
        if len(results) > 1:
            print(compare_table([_cli_report(r) for r in results.values()]))
            print()
        verdict = ("certified" if primary.feasible else
                   f"NOT certified: {primary.failing[0] if args.alpha is not None else _binding(results[variants[0]])}")
        print(f"{primary.variant} variant: {verdict}")
    return 0 if primary.feasible else 1


def _binding(r) -> str:
    if isinstance(r, DecayOptimum) and not r.feasible:
        return f"no alpha works; binding: {r.binding}: {r.reason}"
    return _cli_report(r).failing[0]
