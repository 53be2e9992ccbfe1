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

Along a simulation (docs/lyapunov.md §9): :func:`functional` evaluates V (or the paper's H) at
the stored frames, :func:`energy_balance` the energy identity of W1 + W2c on the full time grid,
:func:`verify_decay` the certificate V(t) <= V(0) exp(-lambda t), and :func:`p_term_drift` the
unbounded p-term of the printed H (spec E4).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from functools import reduce
from typing import Callable, Mapping

import numpy as np

from flexmodal.io import from_jsonable_float, to_jsonable
from flexmodal.params import Manipulator, check_count, check_positive
from scipy.optimize import brentq
import casadi as ca
from flexmodal.engine.result import Result
from scipy.integrate import cumulative_simpson, cumulative_trapezoid
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

__all__ = [
    "VARIANTS", "CHECKS", "FREE", "ALPHA1_MARGIN", "ConditionReport", "FeasibleAlpha", "DecayOptimum",
    "conditions", "feasible_alpha", "best_decay", "default_bounds", "region_plot",
    "compare_table",
    "DECAY_FLOOR", "Functional", "functional", "EnergyBalance", "energy_balance", "DecayCheck", "verify_decay",
    "PTermDrift", "p_term_drift",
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
        """JSON-ready dict (plain floats, bools, strings; non-finite numbers as in :func:`flexmodal.io.to_jsonable`)."""
        return to_jsonable(dataclasses.asdict(self))

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), **kw)

    @classmethod
    def from_dict(cls, d: Mapping) -> "ConditionReport":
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
        return to_jsonable(dataclasses.asdict(self))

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
        return to_jsonable(dataclasses.asdict(self))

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


# --------------------------------------------------------------------------------------------
# the functional along a simulation (docs/lyapunov.md section 9)
# --------------------------------------------------------------------------------------------
#: Default relative floor of :func:`verify_decay`: samples with V < floor*V(0) are left out of the
#: fitted and local rates (there V is at round-off level of the states, e.g. 1e-20 J on FD-100).
DECAY_FLOOR = 1e-10
#: Cells of the quadrature grid for a model whose field map does not name its own grid.
DEFAULT_QUAD_CELLS = 200


def _check_result(result):

    if not isinstance(result, Result):
        raise TypeError(f"result must be a flexmodal.Result (from flexmodal.simulate), got {type(result).__name__}")
    return result


def _result_params(result) -> Manipulator:
    try:
        return Manipulator(**result.meta["parameters"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"result.meta has no usable 'parameters' ({exc})") from None


def _result_gains(result, need=("kp",)) -> dict:
    """Gains of the run's controller from ``result.meta['controller']``; ValueError if missing."""
    ctrl = result.meta.get("controller", {}) or {}
    name = ctrl.get("controller", "?")
    missing = [g for g in need if not isinstance(ctrl.get(g), (int, float)) or isinstance(ctrl.get(g), bool)]
    if missing:
        raise ValueError(f"the run's controller {name} has no gain(s) {missing}; the functional and its "
                         "certificate are those of the boundary law tau = -kp e - kd e_t, "
                         "F = -k u_alpha + m l_xxxt(L) (BoundaryPD and its subclasses)")
    return {g: float(ctrl[g]) for g in _GAINS if isinstance(ctrl.get(g), (int, float))}


def _frame_index(result) -> np.ndarray:
    """Indices of ``result.t_frames`` in ``result.t`` (frames are a subset of the time grid)."""
    t, tf = np.asarray(result.t, dtype=float), np.asarray(result.t_frames, dtype=float)
    if tf.size < 2:
        raise ValueError(f"the result has {tf.size} stored frame(s); the functional needs at least 2")
    idx = np.clip(np.searchsorted(t, tf), 0, len(t) - 1)
    near = np.where(np.abs(t[idx - 1] - tf) < np.abs(t[idx] - tf), idx - 1, idx)
    idx = np.where(idx > 0, near, idx)
    scale = max(1.0, float(np.abs(t).max()))
    if np.any(np.abs(t[idx] - tf) > 1e-9 * scale):
        raise ValueError("result.t_frames are not times of result.t; cannot line frames up with the signals")
    return idx


@dataclass(frozen=True)
class _FieldMaps:
    """y, y_x and y_t at quadrature points as linear maps of a plant state x = (q, qdot)."""

    x: np.ndarray  # quadrature points [m]
    w: np.ndarray  # weights [m]
    y: np.ndarray  # (n_x, n_dof): y(x) = y @ q
    y_x: np.ndarray  # (n_x, n_dof): y_x(x) = y_x @ q
    n_dof: int
    n_cells: int
    model: str


def _field_maps(result, n_cells=None) -> _FieldMaps:
    """The model's own field rows at Gauss points (4 per cell, cells = the model's grid if known).

    A live Result (from :func:`flexmodal.simulate`) keeps the model's field (``_model_field``, a bound
    ``FirstOrderSystem.field``) and the plant states at the frames (``_frames``); for a mechanical
    model the state is (q, qdot), so y_t(x) is the same row applied to qdot.
    """
    fn, frames = getattr(result, "_model_field", None), getattr(result, "_frames", None)
    if fn is None or frames is None:
        raise ValueError("W_alpha needs the plant states along the run (the velocities l_t(x, t) and slopes "
                         "y_x(x, t)); this Result has none: a Result read back with load_result keeps only "
                         "y(x, t) on a grid, and a balanced (first-order) model has no field. Evaluate the "
                         "functional on a live Result from flexmodal.simulate with a mechanical model")
    fo = getattr(fn, "__self__", None)
    rows = getattr(fo, "field_rows", None)
    fmap, n = getattr(rows, "fmap", None), getattr(rows, "n", None)
    if fmap is None or n is None or fo.n_states != 2 * n or np.shape(frames)[1] != 2 * n:
        raise ValueError(f"the model {getattr(fo, 'name', '?')!r} is not a mechanical model with state "
                         "(q, qdot): W_alpha needs the velocity field, which its state does not give")
    L = fo.p.L
    if n_cells is None:
        n_cells = getattr(fmap, "n_segments", None) or getattr(fmap, "n_elements", None) or DEFAULT_QUAD_CELLS
    else:

        n_cells = check_count("n_cells", n_cells, 1)
    h = L / n_cells
    g, gw = np.polynomial.legendre.leggauss(4)
    x = ((np.arange(n_cells)[:, None] + 0.5 * (g + 1)[None, :]) * h).ravel()
    w = np.tile(0.5 * gw * h, n_cells)
    Y = np.asarray(fmap(x), dtype=float)
    if dataclasses.is_dataclass(fmap) and "derivative" in {f.name for f in dataclasses.fields(fmap)}:
        Yx = np.asarray(dataclasses.replace(fmap, derivative=1)(x), dtype=float)  # Hermite: exact slope
    else:  # central difference inside a cell: exact for the FD nodal (piecewise linear) field
        eps = 1e-6 * h
        Yx = (np.asarray(fmap(x + eps), dtype=float) - np.asarray(fmap(x - eps), dtype=float)) / (2 * eps)
    return _FieldMaps(x, w, Y, Yx, n, n_cells, fo.name)


def _running_integral(y, t) -> np.ndarray:
    """Cumulative integral of y over t from t[0] (Simpson, trapezoid for fewer than 3 samples)."""

    if len(t) < 3:
        return cumulative_trapezoid(y, t, initial=0.0)
    return cumulative_simpson(y, x=t, initial=0.0)


def _weight_term(result, w_star, lam):
    """(1/(2 lam)) sum |W* - W_hat|^2 at every time, or None (with a note) when W* is not given."""
    names1 = sorted((n for n in result.signals if n.startswith("W1_")), key=lambda s: int(s[3:]))
    names2 = sorted((n for n in result.signals if n.startswith("W2_")), key=lambda s: int(s[3:]))
    if not names1 and not names2:
        if w_star is not None:
            raise ValueError("w_star given, but the run's controller has no RBF weights (W1_j, W2_j signals)")
        return None, "no weight term: the run's controller has no RBF weights"
    if w_star is None:
        return None, ("weight term (1/(2 lambda)) sum |W~|^2 left out: the ideal weights W* are unknown "
                      "(pass w_star to include it); V here is W1 + W2c + W_alpha only")
    W = np.stack([np.asarray(result[n], dtype=float) for n in names1 + names2], axis=1)
    ws = np.asarray(w_star, dtype=float)
    if ws.size != W.shape[1] or not np.all(np.isfinite(ws)):
        raise ValueError(f"w_star must hold {W.shape[1]} finite numbers (W1* then W2*), got shape {ws.shape}")
    ctrl = result.meta.get("controller", {}) or {}
    lam = ctrl.get("learning_rate") if lam is None else lam
    lam = check_positive("lam", lam if lam is not None else float("nan"))
    return 0.5 / lam * np.sum((ws.reshape(1, -1) - W) ** 2, axis=1), None


@dataclass(frozen=True)
class Functional:
    r"""The Lyapunov functional along a run, at the stored frame times; made by :func:`functional`.

    ``value`` is :math:`V = W_1 + W_{2c} + W_\alpha` (``variant="corrected"``, spec 4.3) or the
    paper's :math:`H = W_1 + W_2 + W_\alpha` with :math:`W_2 = W_{2c} - p_1 e - p_2\int_0^t
    u_\alpha\,ds` (``variant="paper"``, spec 4.1), plus ``weights`` when it is known.

    Attributes
    ----------
    variant : str
    alpha : float
        Weight of W_alpha [1/s].
    t : numpy.ndarray
        Frame times [s] (``result.t_frames``; the states, hence W_alpha, are stored only there).
    value, W1, W2, W2c, Walpha : numpy.ndarray
        [J] at ``t``. ``W2`` is the variant's W2 (``W2c`` for the corrected one).
    p_terms : numpy.ndarray
        -p1 e - p2 int_0^t u_alpha ds (paper variant); zeros for the corrected one.
    u_alpha_integral : numpy.ndarray
        int_0^t u_alpha ds [m], the running integral of the paper's W2 (on the full time grid, Simpson).
    weights : numpy.ndarray or None
        (1/(2 lam)) sum |W* - W_hat|^2 if ``w_star`` was given; otherwise None (not in ``value``).
    kp, kd, k : float or None
        The run's gains (kd, k None for a law without them).
    certificate : ConditionReport or None
        :func:`conditions` at (alpha, gains, delta) for this variant; None without kd, k or for alpha = 0.
    model : str
    n_cells : int
        Cells (4 Gauss points each) of the quadrature of the W_alpha integral.
    notes : tuple of str
        What was evaluated where and what was left out.
    """

    variant: str
    alpha: float
    t: np.ndarray
    value: np.ndarray
    W1: np.ndarray
    W2: np.ndarray
    W2c: np.ndarray
    Walpha: np.ndarray
    p_terms: np.ndarray
    u_alpha_integral: np.ndarray
    weights: np.ndarray | None
    kp: float
    kd: float | None
    k: float | None
    certificate: ConditionReport | None
    model: str
    n_cells: int
    notes: tuple

    @property
    def V(self) -> np.ndarray:
        """Alias of ``value`` (the corrected functional's name)."""
        return self.value

    @property
    def H(self) -> np.ndarray:
        """Alias of ``value`` (the paper's name)."""
        return self.value

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "certificate"}
        d = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}
        d["certificate"] = None if self.certificate is None else self.certificate.to_dict()
        return to_jsonable(d)


def functional(result, alpha, variant="corrected", delta1=None, lam=None, *, delta2=1.0, w_star=None,
               n_cells=None) -> Functional:
    r"""Evaluate the Lyapunov functional of spec section 4 along a simulation (docs/lyapunov.md §9).

    .. math::

        W_1 = \tfrac12\!\int\!\rho l_t^2 + \tfrac12 EI\!\int\! y_{xx}^2
            = \text{energy} - \tfrac12 I_m\theta_t^2 - \tfrac12 m\, l_t(L)^2, \qquad
        W_{2c} = \tfrac12 I_m e_t^2 + \tfrac12 k_p e^2 + \tfrac12 m u_\alpha^2, \\
        W_\alpha = \alpha\rho\!\int_0^L\! x\, l_t\,(e + y_x)\,dx + \alpha I_m e\, e_t, \qquad
        V = W_1 + W_{2c} + W_\alpha, \qquad
        H = W_1 + W_{2c} - p_1 e - p_2\!\int_0^t\! u_\alpha\,ds + W_\alpha .

    W1 uses the model's own discrete energy (the ``energy`` signal); the W_alpha integral is a
    4-point Gauss quadrature on the model's grid (exact for the FD nodal field and the Hermite FE
    field) of the model's field rows applied to the stored plant states. Those states exist only
    at the frames (``result.t_frames``, at most 801), so every array is at the frame times.

    Parameters
    ----------
    result : flexmodal.Result
        A live result of :func:`flexmodal.simulate` (it keeps the states at the frames) with a
        mechanical model and a law with gain ``kp`` (BoundaryPD, BoundaryPDRBF, ...).
    alpha : float
        Weight of W_alpha [1/s], >= 0 (0 gives W1 + W2).
    variant : {"corrected", "paper"}
        V (spec 4.3) or the printed H with its p-terms (spec 4.1, error E4).
    delta1, delta2 : float, optional
        Young weights of the corrected conditions, used only for the attached ``certificate``.
    lam : float, optional
        Learning gain of the weight term (default: the controller's ``learning_rate``).
    w_star : array of 10 floats, optional
        Ideal weights (W1* then W2*) for the weight term; without them the term is left out
        (W* is unknown; a BoundaryPD run has no weights).
    n_cells : int, optional
        Quadrature cells (default: the model's segments/elements, else 200).

    Returns
    -------
    Functional

    Raises
    ------
    TypeError
        If ``result`` is not a :class:`flexmodal.Result`.
    ValueError
        For a bad alpha/variant, a result without states, energy or gains, or a bad ``w_star``.
    """
    var = _get_variant(variant)
    result = _check_result(result)
    alpha = check_positive("alpha", alpha, allow_zero=True)
    p = _result_params(result)
    gains = _result_gains(result)
    kp = gains["kp"]
    if "energy" not in result.signals:
        raise ValueError("the result has no 'energy' signal (kinetic + potential); W1 needs it")
    maps = _field_maps(result, n_cells)
    idx = _frame_index(result)
    t_all = np.asarray(result.t, dtype=float)
    s = {n: np.asarray(result[n], dtype=float) for n in ("theta_t", "e", "u_alpha", "lL_t", "energy", "p1", "p2")}
    at = {n: v[idx] for n, v in s.items()}
    th_t, e, ua = at["theta_t"], at["e"], at["u_alpha"]
    W1 = at["energy"] - 0.5 * p.Im * th_t**2 - 0.5 * p.m * at["lL_t"] ** 2
    W2c = 0.5 * p.Im * th_t**2 + 0.5 * kp * e**2 + 0.5 * p.m * ua**2
    X = np.asarray(result._frames, dtype=float)
    q, qd = X[:, : maps.n_dof], X[:, maps.n_dof:]
    l_t = maps.x[None, :] * th_t[:, None] + qd @ maps.y.T
    l_ex = e[:, None] + q @ maps.y_x.T
    Walpha = alpha * p.rho * ((maps.x * maps.w)[None, :] * l_t * l_ex).sum(axis=1) + alpha * p.Im * e * th_t
    I_ua = _running_integral(s["u_alpha"], t_all)[idx]
    notes = [f"evaluated at the {len(idx)} stored frame times (the plant states, hence l_t(x) and y_x(x), "
             "are kept only there); W1, W2 use the signals at the same times",
             f"W1 = energy - Im theta_t^2/2 - m l_t(L)^2/2 (the model's discrete energy); W_alpha integral by "
             f"4-point Gauss on {maps.n_cells} cells of {maps.model}"]
    if var.name == "paper":
        p_terms = -at["p1"] * e - at["p2"] * I_ua
        W2 = W2c + p_terms
        notes.append("paper W2 = W2c - p1 e - p2 int_0^t u_alpha ds with the run's p1(t), p2(t) and the running "
                     "integral from t = 0 (Simpson on the full time grid); -p2 int u_alpha is not bounded "
                     "below (spec E4, see p_term_drift)")
    else:
        p_terms = np.zeros_like(e)
        W2 = W2c
    weights, why = _weight_term(result, w_star, lam)
    if why:
        notes.append(why)
    value = W1 + W2 + Walpha + (weights[idx] if weights is not None else 0.0)
    ctrl = result.meta.get("controller", {}) or {}
    if ctrl.get("tip_rate_term") is False:
        notes.append("the law has no m l_xxxt(L) term: the identity (W1 + W2)_t = -kd e_t^2 - k u_alpha^2 - "
                     "EI y_xxx(L)^2 behind the certificate does not hold for it")
    cert = None
    if alpha > 0 and "kd" in gains and "k" in gains:
        cert = conditions(p, kp, gains["kd"], gains["k"], alpha, var.name, delta1, delta2)
    return Functional(var.name, alpha, np.asarray(result.t_frames, dtype=float), value, W1, W2, W2c, Walpha,
                      p_terms, I_ua, weights[idx] if weights is not None else None, kp, gains.get("kd"),
                      gains.get("k"), cert, maps.model, maps.n_cells, tuple(notes))


# --------------------------------------------------------------------------------------------
# energy identity along a run
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EnergyBalance:
    r"""The identity :math:`\frac{d}{dt}(W_1 + W_{2c}) = P` along a run; made by :func:`energy_balance`.

    :math:`P = e_t(\tau + p_1 + k_p e) + u_\alpha(F + p_2 - m\,l_{xxxt}(L)) - EI\,l_{xxx}(L)^2`, for any
    law (docs/lyapunov.md eq. (L9)); for BoundaryPD without disturbance
    :math:`P = -k_d e_t^2 - k u_\alpha^2 - EI\,l_{xxx}(L)^2 \le 0`.

    Attributes
    ----------
    t : numpy.ndarray
        The full time grid [s].
    W : numpy.ndarray
        W1 + W2c [J].
    rate : numpy.ndarray
        P [W].
    residual : numpy.ndarray
        W(t) - W(0) - int_0^t P ds [J] (Simpson); zero for the PDE, O(dx) on the FD grid.
    max_residual : float
        max |residual| [J].
    relative_residual : float
        max |residual| / W(0).
    max_increase : float
        Largest step-to-step increase of W [J] (<= 0: W non-increasing on the grid).
    model : str
    """

    t: np.ndarray
    W: np.ndarray
    rate: np.ndarray
    residual: np.ndarray
    max_residual: float
    relative_residual: float
    max_increase: float
    model: str

    @property
    def nonincreasing(self) -> bool:
        return self.max_increase <= 0.0


def energy_balance(result) -> EnergyBalance:
    """W1 + W2c on the full time grid and its energy identity (docs/lyapunov.md eq. (L9)).

    Needs only the signals (no frames): works on loaded results too. ``lxxx_L_t`` is the model's
    measurement (or the folded tip-shear rate); if absent, it is differentiated numerically.
    """
    result = _check_result(result)
    p = _result_params(result)
    kp = _result_gains(result)["kp"]
    if "energy" not in result.signals:
        raise ValueError("the result has no 'energy' signal (kinetic + potential)")
    t = np.asarray(result.t, dtype=float)
    g = {n: np.asarray(result[n], dtype=float) for n in
         ("theta_t", "e", "u_alpha", "lL_t", "energy", "lxxx_L", "tau", "F", "p1", "p2")}
    s_t = (np.asarray(result["lxxx_L_t"], dtype=float) if "lxxx_L_t" in result.signals
           else np.gradient(g["lxxx_L"], t))
    W = g["energy"] - 0.5 * p.m * g["lL_t"] ** 2 + 0.5 * kp * g["e"] ** 2 + 0.5 * p.m * g["u_alpha"] ** 2
    rate = (g["theta_t"] * (g["tau"] + g["p1"] + kp * g["e"]) + g["u_alpha"] * (g["F"] + g["p2"] - p.m * s_t)
            - p.EI * g["lxxx_L"] ** 2)
    res = W - W[0] - _running_integral(rate, t)
    mx = float(np.abs(res).max())
    rel = mx / W[0] if W[0] > 0 else float("inf")
    return EnergyBalance(t, W, rate, res, mx, float(rel), float(np.diff(W).max()),
                         result.meta.get("model", {}).get("name", "?"))


# --------------------------------------------------------------------------------------------
# the certificate along a run
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DecayCheck:
    r"""V(t) <= V(0) exp(-lambda t) checked along a run; made by :func:`verify_decay`.

    Attributes
    ----------
    variant : str
    alpha : float
    certified : bool
        The conditions hold at (alpha, gains, delta), so ``certified_rate`` is a certificate.
    certified_rate : float or None
        lambda = lambda0/alpha3 [1/s] of :func:`conditions` (None when not certified).
    applies : bool
        The run is one the certificate speaks about: BoundaryPD (with the tip-rate term), no
        disturbance, no adaptive states. Otherwise only UUB (or nothing) is claimed.
    holds : bool or None
        V(t) <= V(0) exp(-lambda t) + atol at every frame; None when not certified.
    holds_strict : bool or None
        The same with atol = 0.
    atol : float
        Tolerance [J]: by default the run's energy-identity residual (:func:`energy_balance`), the
        measured size of the discrete model's departure from the PDE's energy law.
    worst_violation : float
        max over t > 0 of V(t)/(V(0) exp(-lambda t)) - 1 (< 0: margin; nan when not certified).
    t_worst : float
        Where it occurs [s].
    guaranteed_rate : float
        min over t > 0 of -ln(V(t)/V(0))/t: the largest rate the run itself satisfies in the
        integrated form (nan if V <= 0 somewhere).
    fitted_rate : float
        Least-squares slope of -ln V(t) over the samples with V >= floor V(0).
    min_local_rate, t_min_local : float
        Smallest -d ln V/dt over one frame interval (both ends >= floor V(0)), and where: the
        differential form V' <= -lambda V holds along the run iff this is >= lambda.
    local_holds : bool or None
    walpha_ratio : float
        max |W_alpha|/(W1 + W2c) along the run, against alpha1 of eq. (L4).
    V_min : float
        Smallest V [J] (V <= 0 means the functional is not positive along the run).
    V0 : float
    t, V, ratio : numpy.ndarray
        Frame times, V, and V/(V(0) exp(-lambda t)) (nan when not certified).
    report : ConditionReport
    notes : tuple of str
    """

    variant: str
    alpha: float
    certified: bool
    certified_rate: float | None
    applies: bool
    holds: bool | None
    holds_strict: bool | None
    atol: float
    worst_violation: float
    t_worst: float
    guaranteed_rate: float
    fitted_rate: float
    min_local_rate: float
    t_min_local: float
    local_holds: bool | None
    walpha_ratio: float
    V_min: float
    V0: float
    t: np.ndarray
    V: np.ndarray
    ratio: np.ndarray
    report: ConditionReport
    notes: tuple

    def to_dict(self) -> dict:
        """JSON-ready summary (without the arrays t, V, ratio)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
             if f.name not in ("t", "V", "ratio", "report")}
        d["report"] = self.report.to_dict()
        return to_jsonable(d)

    def __str__(self) -> str:
        f = lambda v: f"{v:.4g}"
        head = f"V(t) <= V(0) exp(-lambda t) along the run, {self.variant} variant, alpha = {self.alpha:.4g} 1/s"
        if not self.certified:
            lines = [head, f"  no certificate at this alpha: {'; '.join(self.report.failing)}"]
        else:
            verdict = "holds" if self.holds else "VIOLATED"
            lines = [head,
                     f"  certified lambda = {f(self.certified_rate)} 1/s: {verdict} (atol = {self.atol:.3g} J; "
                     f"strict: {'holds' if self.holds_strict else 'violated'})",
                     f"  worst V/(V0 exp(-lambda t)) - 1 = {self.worst_violation:+.4g} at t = {self.t_worst:.4g} s",
                     f"  local rate -dlnV/dt >= {f(self.min_local_rate)} 1/s (at t = {self.t_min_local:.4g} s): "
                     f"{'>= lambda' if self.local_holds else 'below lambda'}"]
        lines += [f"  observed: fitted rate {f(self.fitted_rate)} 1/s, guaranteed along the run "
                  f"{f(self.guaranteed_rate)} 1/s; V0 = {f(self.V0)} J, min V = {self.V_min:.3g} J",
                  f"  max |W_alpha|/(W1 + W2c) = {f(self.walpha_ratio)} (alpha1 = {f(self.report.alpha1)})"]
        if not self.applies:
            lines.append("  the certificate does not apply to this run (disturbance, adaptive law or no "
                         "tip-rate term): exponential decay is not claimed")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _applies(result) -> tuple[bool, str | None]:
    ctrl = result.meta.get("controller", {}) or {}
    reasons = []
    if ctrl.get("controller") != "BoundaryPD":
        reasons.append(f"the law is {ctrl.get('controller', '?')}, not BoundaryPD (with adaptive or NN terms "
                       "only ultimate boundedness is shown, spec 4.3)")
    if ctrl.get("tip_rate_term") is False:
        reasons.append("the law has no m l_xxxt(L) term")
    if np.any(np.asarray(result["p1"]) != 0) or np.any(np.asarray(result["p2"]) != 0):
        reasons.append("the run has a disturbance (the exponential certificate is for p1 = p2 = 0)")
    return (not reasons), ("; ".join(reasons) or None)


def verify_decay(result, alpha=None, variant="corrected", delta1=None, delta2=1.0, *, atol=None,
                 floor=DECAY_FLOOR, w_star=None, lam=None, n_cells=None) -> DecayCheck:
    r"""Check the certificate :math:`V(t) \le V(0)e^{-\lambda t}` along a simulation.

    lambda is the certified rate of :func:`conditions` at (alpha, the run's kp, kd, k, delta);
    with ``alpha=None`` the best alpha of :func:`best_decay` (alpha free only). The certificate is
    a statement about the PDE: along a discretized model V can break it, e.g. through the slowly
    damped grid modes of the FD model (docs/lyapunov.md §9); this reports it, it does not hide it.

    Parameters
    ----------
    result : flexmodal.Result
        A live result (see :func:`functional`).
    alpha : float, optional
        alpha [1/s]; default: the best certified alpha.
    variant : {"corrected", "paper"}
        The paper's printed conditions certify nothing for Table 1 (eps1 < 0), so ``holds`` is None.
    delta1, delta2 : float, optional
        Young weights of the corrected conditions.
    atol : float, optional
        Absolute tolerance [J] of the integrated bound; default: the run's energy-identity residual
        (:func:`energy_balance`).
    floor : float
        Relative floor for the fitted and local rates (default :data:`DECAY_FLOOR`).
    w_star, lam, n_cells
        As in :func:`functional`.

    Returns
    -------
    DecayCheck

    Raises
    ------
    ValueError
        For bad inputs, or V(0) <= 0 (a run starting at rest at the set-point has nothing to decay).
    """
    var = _get_variant(variant)
    result = _check_result(result)
    p = _result_params(result)
    gains = _result_gains(result, need=_GAINS)
    floor = check_positive("floor", floor)
    if alpha is None:
        best = best_decay(p, gains["kp"], gains["kd"], gains["k"], var.name, ("alpha",), delta1, delta2)
        alpha = best.alpha
    else:
        alpha = check_positive("alpha", alpha)
    F = functional(result, alpha, var.name, delta1, lam, delta2=delta2, w_star=w_star, n_cells=n_cells)
    rep = F.certificate
    t, V = F.t, F.value
    V0 = float(V[0])
    if not V0 > 0:
        raise ValueError(f"V(0) = {V0:.3g} J: the run starts at the equilibrium, nothing to check")
    if atol is None:
        atol = energy_balance(result).max_residual
    atol = check_positive("atol", atol, allow_zero=True)
    later = t > t[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        pos = V > 0
        g = np.where(later & pos, -np.log(V / V0) / (t - t[0]), np.inf)
        guaranteed = float(g.min()) if pos.all() else float("nan")
        keep = V >= floor * V0
        fitted = float(-np.polyfit(t[keep] - t[0], np.log(V[keep]), 1)[0]) if keep.sum() >= 2 else float("nan")
        pair = keep[:-1] & keep[1:]
        local = np.where(pair, -np.diff(np.log(np.where(pos, V, np.nan))) / np.diff(t), np.inf)
    i_loc = int(np.argmin(local))
    min_local, t_local = float(local[i_loc]), float(t[i_loc])
    W12 = F.W1 + F.W2c
    walpha_ratio = float(np.max(np.abs(F.Walpha) / np.where(W12 > 0, W12, np.nan)))
    applies, why = _applies(result)
    notes = list(F.notes)
    if why:
        notes.append(f"certificate not applicable: {why}")
    if rep.feasible:
        lam_c = rep.decay_rate
        env = V0 * np.exp(-lam_c * (t - t[0]))
        ratio = V / env
        j = int(np.argmax(np.where(later, ratio, -np.inf)))
        worst, t_worst = float(ratio[j] - 1.0), float(t[j])
        holds = bool(np.all(V <= env + atol))
        strict = bool(np.all(V[later] <= env[later]))
        local_holds = bool(min_local >= lam_c)
        if not local_holds:
            notes.append(f"V' <= -lambda V fails between frames at t = {t_local:.4g} s (local rate "
                         f"{min_local:.4g} < {lam_c:.4g} 1/s)")
    else:
        lam_c, ratio, worst, t_worst = None, np.full_like(V, np.nan), float("nan"), float("nan")
        holds = strict = local_holds = None
        notes.append("no certificate at this alpha, so nothing to verify: " + "; ".join(rep.failing_names))
    if np.any(V <= 0):
        notes.append(f"V <= 0 along the run (min {float(V.min()):.3g} J): not positive definite here")
    return DecayCheck(var.name, float(alpha), rep.feasible, lam_c, applies, holds, strict, float(atol), worst,
                      t_worst, guaranteed, fitted, min_local, t_local, local_holds, walpha_ratio,
                      float(V.min()), V0, t, V, ratio, rep, tuple(notes))


# --------------------------------------------------------------------------------------------
# spec E4: the paper's p-terms
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PTermDrift:
    r"""What the paper's :math:`-p_2\int u_\alpha\,dt` does along a run; made by :func:`p_term_drift`.

    Attributes
    ----------
    t, H, p2_term : numpy.ndarray
        Frame times, the paper's H, and its part :math:`-p_2\int_0^t u_\alpha ds` [J].
    H_min : float
    t_negative : float or None
        First frame time with H < 0.
    slope_observed : float
        d/dt of the p2 term over the last quarter of the run [J/s] (least squares).
    slope_predicted : float or None
        :math:`-p_2^2/(EI + k)` for BoundaryPD and constant p2: at rest u_alpha = p2/(EI + k).
    u_alpha_late : float
        Mean u_alpha over the last quarter [m/s].
    max_increase : float
        Largest step increase of W1 + W2 (paper W2, without W_alpha) on the full time grid [J]:
        <= 0 (up to the FD residual) for constant p, i.e. the paper's H decreases -- without bound.
    functional : Functional
    """

    t: np.ndarray
    H: np.ndarray
    p2_term: np.ndarray
    H_min: float
    t_negative: float | None
    slope_observed: float
    slope_predicted: float | None
    u_alpha_late: float
    max_increase: float
    functional: Functional

    def __str__(self) -> str:
        neg = f"negative from t = {self.t_negative:.4g} s" if self.t_negative is not None else "not yet negative"
        pred = "" if self.slope_predicted is None else f" (predicted -p2^2/(EI + k) = {self.slope_predicted:.4g})"
        return (f"paper's H along the run: min {self.H_min:.4g} J, {neg}; -p2 int u_alpha drifts at "
                f"{self.slope_observed:.4g} J/s{pred}; W1 + W2 largest step increase {self.max_increase:.3g} J")


def p_term_drift(result, alpha=0.25) -> PTermDrift:
    r"""Show spec error E4: the paper's H is not bounded below (docs/lyapunov.md §9).

    Under a constant tip disturbance p2 the closed loop settles with u_alpha = p2/(EI + k) != 0
    (BoundaryPD: the payload's rest balance EI l_xxx + k l_xxx + p2 = 0), so
    :math:`-p_2\int_0^t u_\alpha ds \approx -p_2^2 t/(EI + k) \to -\infty`, although
    :math:`\frac{d}{dt}(W_1 + W_2) = -k_d e_t^2 - k u_\alpha^2 - EI l_{xxx}(L)^2 \le 0` exactly as the paper
    computes: H decreases monotonically, without bound, while the state converges.
    """
    F = functional(result, alpha, "paper")
    p = _result_params(result)
    t = F.t
    idx = _frame_index(result)
    p2 = np.asarray(result["p2"], dtype=float)
    p2_term = -p2[idx] * F.u_alpha_integral
    late = t >= t[0] + 0.75 * (t[-1] - t[0])
    slope = float(np.polyfit(t[late], p2_term[late], 1)[0]) if late.sum() >= 2 else float("nan")
    ua = np.asarray(result["u_alpha"], dtype=float)
    ua_late = float(ua[np.asarray(result.t) >= t[0] + 0.75 * (t[-1] - t[0])].mean())
    ctrl = result.meta.get("controller", {}) or {}
    pred = None
    if ctrl.get("controller") == "BoundaryPD" and np.ptp(p2) == 0 and F.k is not None:
        pred = -float(p2[0]) ** 2 / (p.EI + F.k)
    # W1 + W2 (paper) on the full grid
    tt = np.asarray(result.t, dtype=float)
    g = {n: np.asarray(result[n], dtype=float) for n in ("energy", "lL_t", "e", "u_alpha", "p1")}
    W12p = (g["energy"] - 0.5 * p.m * g["lL_t"] ** 2 + 0.5 * F.kp * g["e"] ** 2 + 0.5 * p.m * g["u_alpha"] ** 2
            - g["p1"] * g["e"] - p2 * _running_integral(ua, tt))
    neg = np.flatnonzero(F.value < 0)
    return PTermDrift(t, F.value, p2_term, float(F.value.min()), float(t[neg[0]]) if neg.size else None,
                      slope, pred, ua_late, float(np.diff(W12p).max()), F)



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
