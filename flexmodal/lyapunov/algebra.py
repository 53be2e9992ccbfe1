r"""The coefficient algebra of the Lyapunov conditions ε1–ε5 of the boundary PD law, as printed
and corrected (docs/lyapunov.md §2–§3): the two variants' terms and their evaluation.

Each variant is a function returning the additive terms of eps1–eps4, eta2 and the alpha1 entries;
the terms are plain arithmetic, so the same function (:func:`variant_terms`) feeds the float report
of :mod:`flexmodal.lyapunov.conditions`, the numpy grid of :mod:`flexmodal.lyapunov.region` and the
casadi program of :mod:`flexmodal.lyapunov.optimize`, numbers through :func:`evaluate` (eq.
(19)–(34); docs/lyapunov.md eq. (L4)–(L7)). All numbers are SI; the inequalities mix units (E5),
so the certificate is a statement about SI numbers.

The corrected set also takes viscous damping mu and hub friction B (docs/lyapunov.md §1.2, the
damped identity (L2d)); the printed set and Kelvin-Voigt damping refuse a damped plant
(:func:`damping_refusal`, :func:`check_params`).

These names are the algebra the modules of :mod:`flexmodal.lyapunov` share; they are not part of
the package's ``__all__``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import reduce

import numpy as np

from flexmodal.params import DAMPING, Manipulator, check_positive

__all__ = [
    "ALPHA1_MARGIN",
    "CANCELLATION",
    "CHECKS",
    "FREE",
    "GAINS",
    "KELVIN_VOIGT_REASON",
    "VARIANTS",
    "Term",
    "Variant",
    "alpha_max_of",
    "check_params",
    "checks",
    "damping_refusal",
    "delta4_of",
    "eta1_of",
    "evaluate",
    "formulas_of",
    "get_variant",
    "margins",
    "numeric_total",
    "rates",
    "scalar_inputs",
    "total",
    "variant_terms",
]

#: Names of the two coefficient sets.
VARIANTS = ("paper", "corrected")
#: The conditions, in the order they are checked and reported.
CHECKS = ("alpha1<1", "eps1", "eps2", "eps3", "eps4", "eta2>eta1", "eps5")
#: Quantities :func:`best_decay` may optimize.
FREE = ("alpha", "delta1", "delta2", "kp", "kd", "k")
#: alpha1 < 1 is an open condition; optimizers and grids stop at alpha1 <= 1 - ALPHA1_MARGIN.
ALPHA1_MARGIN = 1e-3
#: The gains of the boundary law tau = -kp e - kd e_t, F = -k u_alpha + m l_xxxt(L) (eq. (C1)).
GAINS = ("kp", "kd", "k")


# --------------------------------------------------------------------------------------------
# coefficient functions of the two variants
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Term:
    """One additive term of a condition: printable label, value, where it comes from."""

    label: str
    value: object  # float, ndarray or casadi expression
    note: str = ""


_TIP_YOUNG = "Young bound of the tip cross term"
_HUB_YOUNG = "Young bound of the hub cross term alpha*kd*e*e_t"
_E2 = "printed without a derivation, E2"
_VISC_YOUNG = "Young bound of the viscous cross term alpha*mu*int(x l_t l_ex)"
_HUB_FRICTION_YOUNG = "Young bound of the hub-friction cross term alpha*B*e*e_t"


def _paper_terms(p: Manipulator, kp, kd, k, a, d1, d2) -> dict:
    """Terms of paper eq. (19), (32), (34) as printed (docs/lyapunov.md §2); ``d1, d2`` are unused."""
    EI, rho, L, Im = p.EI, p.rho, p.L, p.Im
    T = Term
    return {
        "eps1": (
            T("3/2*alpha", 1.5 * a, "from (Walpha1)_t, eq. (27)"),
            T("-2*alpha*L^2", -2 * a * L**2, _TIP_YOUNG),
            T("-2*alpha*L^3/EI", -2 * a * L**3 / EI, _E2),
        ),
        "eps2": (T("alpha/2", 0.5 * a, "from (Walpha2)_t, eq. (28)"),),
        "eps3": (
            T("kd", kd, "hub damping"),
            T("-alpha*Im", -a * Im, "from (Walpha3)_t, eq. (29)"),
            T("-alpha*kd", -a * kd, _HUB_YOUNG),
        ),
        "eps4": (
            T("alpha*kp", a * kp, "from (Walpha3)_t, eq. (29)"),
            T("-alpha*kd", -a * kd, _HUB_YOUNG),
            T("-2*alpha*EI*L", -2 * a * EI * L, _TIP_YOUNG),
            T("-2*alpha*L^2", -2 * a * L**2, _E2),
        ),
        "eta2": (T("EI", EI, "tip shear dissipation, eq. (26)"), T("-alpha*EI*L", -a * EI * L, _TIP_YOUNG)),
        "alpha1": (
            T("2*alpha*L", 2 * a * L, "rho*l_t^2 entry"),
            T("2*alpha*rho*L^3/EI", 2 * a * rho * L**3 / EI, "EI*y_xx^2 entry as printed, E3"),
            T("2*alpha*(Im + 2*rho*L^2)/kp", 2 * a * (Im + 2 * rho * L**2) / kp, "kp*e^2 entry"),
            T("2*alpha", 2 * a, "Im*e_t^2 entry"),
        ),
    }


def delta4_of(p: Manipulator) -> float:
    """delta4 = (L/2)*sqrt(rho/EI) [s/m], the Young weight of the viscous cross term (docs/lyapunov.md §1.2).

    In -alpha*mu*int(x l_t l_ex) <= alpha*mu*L*(delta4*int(l_t^2) + int(l_ex^2)/(4*delta4)) it
    balances the two rate losses, 2*alpha*mu*L*delta4/rho in 2*eps2 and
    2*alpha*mu*L^3/(4*delta4*EI) in 2*eps1 (their sum is least there). It does not depend on
    alpha, so eps1 ... eps4 stay affine in alpha (feasible_alpha).
    """
    return 0.5 * p.L * float(np.sqrt(p.rho / p.EI))


def _damping_terms(p: Manipulator, a, d2) -> dict:
    """The terms viscous damping mu and hub friction B add to the corrected set (docs/lyapunov.md §1.2).

    Only the nonzero dampings contribute terms, so an undamped plant's report is unchanged.
    B enters like kd: -B*e_t^2 - alpha*B*e*e_t, bounded with the hub weight delta2 (the common
    weight of alpha*(kd + B)*e*e_t, which is Pareto-optimal). mu enters through
    -mu*int(l_t^2) - alpha*mu*int(x l_t l_ex), bounded with delta4 (:func:`delta4_of`) and
    int(l_ex^2) <= 2*L*e^2 + L^2*int(y_xx^2).
    """
    EI, rho, L = p.EI, p.rho, p.L
    mu, B = p.viscous, p.hub_damping
    T = Term
    out: dict = {"eps1": (), "eps2": (), "eps3": (), "eps4": ()}
    if mu > 0:
        d4 = delta4_of(p)
        out["eps1"] = (T("-alpha*mu*L^3/(4*delta4*EI)", -a * mu * L**3 / (4 * d4 * EI), _VISC_YOUNG),)
        out["eps2"] = (
            T("mu/rho", mu / rho, "viscous dissipation -mu*int(l_t^2)"),
            T("-alpha*mu*L*delta4/rho", -a * mu * L * d4 / rho, _VISC_YOUNG),
        )
        out["eps4"] = (T("-alpha*mu*L^2/(2*delta4)", -a * mu * L**2 / (2 * d4), _VISC_YOUNG),)
    if B > 0:
        out["eps3"] = (
            T("B", B, "hub friction dissipation -B*e_t^2"),
            T("-alpha*B/(4*delta2)", -a * B / (4 * d2), _HUB_FRICTION_YOUNG),
        )
        out["eps4"] = (*out["eps4"], T("-alpha*B*delta2", -a * B * d2, _HUB_FRICTION_YOUNG))
    return out


def _corrected_terms(p: Manipulator, kp, kd, k, a, d1, d2) -> dict:
    """Terms of the corrected set (docs/lyapunov.md §2): weighted Young with ``d1`` [1/m^2] and ``d2`` [-],
    and the viscous and hub damping of a damped plant (§1.2).
    """
    EI, rho, L, Im = p.EI, p.rho, p.L, p.Im
    T = Term
    damp = _damping_terms(p, a, d2)
    return {
        "eps1": (
            T("3/2*alpha", 1.5 * a, "from (Walpha1)_t"),
            T("-2*alpha*delta1*L^2", -2 * a * d1 * L**2, _TIP_YOUNG),
            *damp["eps1"],
        ),
        "eps2": (T("alpha/2", 0.5 * a, "from (Walpha2)_t"), *damp["eps2"]),
        "eps3": (
            T("kd", kd, "hub damping"),
            T("-alpha*Im", -a * Im, "from (Walpha3)_t"),
            T("-alpha*kd/(4*delta2)", -a * kd / (4 * d2), _HUB_YOUNG),
            *damp["eps3"],
        ),
        "eps4": (
            T("alpha*kp", a * kp, "from (Walpha3)_t"),
            T("-alpha*kd*delta2", -a * kd * d2, _HUB_YOUNG),
            T("-2*alpha*EI*L*delta1", -2 * a * EI * L * d1, _TIP_YOUNG),
            *damp["eps4"],
        ),
        "eta2": (T("EI", EI, "tip shear dissipation"), T("-alpha*EI*L/(4*delta1)", -a * EI * L / (4 * d1), _TIP_YOUNG)),
        "alpha1": (
            T("alpha*L", a * L, "rho*l_t^2 entry"),
            T("2*alpha*rho*L^3/EI", 2 * a * rho * L**3 / EI, "EI*y_xx^2 entry"),
            T("alpha*(Im + 2*rho*L^2)/kp", a * (Im + 2 * rho * L**2) / kp, "kp*e^2 entry"),
            T("alpha", a, "Im*e_t^2 entry"),
        ),
    }


@dataclass(frozen=True)
class Variant:
    """One coefficient set: its name, where it is derived, its term function and printed formulas."""

    name: str
    section: str
    terms: Callable[..., dict]
    formulas: Mapping[str, str]
    uses_delta: bool
    #: The dampings (fields of :data:`flexmodal.params.DAMPING`) the set is derived for.
    damping: tuple = ()
    #: Formulas that replace ``formulas`` for a plant with viscous or hub damping.
    damped_formulas: Mapping[str, str] = dataclasses.field(default_factory=dict)


_SHARED_FORMULAS = {
    "eps2": "alpha/2",
    "eta1": "alpha*rho*L/2",
    "eta0": "max(eta1, eta1*eta2/(eta2 - eta1))",
    "eps5": "k - eta0",
    "lambda0": "min(2*eps1, 2*eps2, 2*eps3/Im, 2*eps4/kp, 2*eps5/m)",
    "decay_rate": "lambda0/alpha3",
}

_VARIANT_TABLE = {
    "paper": Variant(
        "paper",
        "paper eq. (32), (34), as printed",
        _paper_terms,
        {
            **_SHARED_FORMULAS,
            "alpha1": "max(2*alpha*L, 2*alpha*rho*L^3/EI, 2*alpha*(Im + 2*rho*L^2)/kp, 2*alpha)",
            "eps1": "alpha*(3/2 - 2L^2 - 2L^3/EI)",
            "eps3": "kd - alpha*Im - alpha*kd",
            "eps4": "alpha*(kp - kd - 2*EI*L - 2L^2)",
            "eta2": "EI - alpha*EI*L",
        },
        uses_delta=False,
    ),
    "corrected": Variant(
        "corrected",
        "docs/lyapunov.md §2",
        _corrected_terms,
        {
            **_SHARED_FORMULAS,
            "alpha1": "alpha*max(L, 2*rho*L^3/EI, (Im + 2*rho*L^2)/kp, 1)",
            "eps1": "alpha*(3/2 - 2*delta1*L^2)",
            "eps3": "kd - alpha*Im - alpha*kd/(4*delta2)",
            "eps4": "alpha*(kp - kd*delta2 - 2*EI*L*delta1)",
            "eta2": "EI*(1 - alpha*L/(4*delta1))",
        },
        uses_delta=True,
        damping=("viscous", "hub_damping"),
        damped_formulas={
            "eps1": "alpha*(3/2 - 2*delta1*L^2 - mu*L^3/(4*delta4*EI))",
            "eps2": "alpha/2 + (mu/rho)*(1 - alpha*L*delta4)",
            "eps3": "kd + B - alpha*Im - alpha*(kd + B)/(4*delta2)",
            "eps4": "alpha*(kp - (kd + B)*delta2 - 2*EI*L*delta1 - mu*L^2/(2*delta4))",
        },
    ),
}


def formulas_of(var: Variant, p: Manipulator) -> dict:
    """The printed formulas of ``var`` for the plant ``p``: those with mu, B and delta4 =
    (L/2)*sqrt(rho/EI) when ``p`` has viscous or hub damping (docs/lyapunov.md §1.2).
    """
    damped = p.viscous != 0.0 or p.hub_damping != 0.0
    return {**var.formulas, **(var.damped_formulas if damped else {})}


def get_variant(variant) -> Variant:
    """The :class:`Variant` named ``variant`` (one of :data:`VARIANTS`); ValueError otherwise."""
    try:
        return _VARIANT_TABLE[variant]
    except (KeyError, TypeError):
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}") from None


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------
#: Why Kelvin-Voigt damping has no certificate here (docs/lyapunov.md §1.2).
KELVIN_VOIGT_REASON = (
    "with c > 0 the derivative of H holds alpha*c*EI*int(x y_xx y_xxxt dx) (and "
    "alpha*EI*L*y_xx(L)^2/2, y_xx(L) = -c*y_xxt(L)), and no term of H or of the dissipation "
    "-c*EI*int(y_xxt^2) controls y_xxxt: a Kelvin-Voigt certificate needs a modified multiplier"
)


def check_params(p, name: str = "p", damping: bool = True) -> Manipulator:
    """``p`` if it is a :class:`flexmodal.Manipulator` the ε-conditions speak about.

    Parameters
    ----------
    p : Manipulator
    name : str
        How the messages call ``p``.
    damping : bool
        Accept viscous damping ``viscous`` and hub friction ``hub_damping`` (the corrected set of
        docs/lyapunov.md §1.2; :func:`scalar_inputs` refuses them for the printed set). The run
        diagnostics of §9 pass False: they use the undamped energy identity (L9).

    Raises
    ------
    TypeError
        For another type.
    ValueError
        For Kelvin-Voigt damping (``kelvin_voigt`` > 0, :data:`KELVIN_VOIGT_REASON`), and for
        any damping when ``damping`` is False.
    """
    if not isinstance(p, Manipulator):
        raise TypeError(f"{name} must be a flexmodal.Manipulator, got {type(p).__name__}")
    if not p.damped:
        return p
    given = ", ".join(f"{k} = {getattr(p, k):g}" for k in DAMPING if getattr(p, k) != 0.0)
    hint = "; use p.undamped()" if name == "p" else ""
    if not damping:
        raise ValueError(
            f"{name} is damped ({given}): the ε-conditions are derived for the undamped beam, docs/lyapunov.md{hint}"
        )
    if p.kelvin_voigt != 0.0:
        raise ValueError(
            f"{name} has Kelvin-Voigt damping (kelvin_voigt = {p.kelvin_voigt:g} s): the ε-conditions are "
            "derived for the undamped beam and, in the corrected variant, for viscous and hub damping "
            f"only (docs/lyapunov.md §1.2): {KELVIN_VOIGT_REASON}; use p.with_(kelvin_voigt=0.0) for "
            "the plant without it"
        )
    return p


def damping_refusal(var: Variant, p: Manipulator) -> str | None:
    """Why the variant ``var`` does not apply to the damped plant ``p``, or None if it does.

    The printed set is the undamped beam's; the corrected set takes viscous and hub damping
    (docs/lyapunov.md §1.2). Kelvin-Voigt damping is refused before, by :func:`check_params`.
    """
    undone = [nm for nm in DAMPING if getattr(p, nm) != 0.0 and nm not in var.damping]
    if not undone:
        return None
    given = ", ".join(f"{nm} = {getattr(p, nm):g}" for nm in undone)
    return (
        f"p is damped ({given}): the {var.name} ε-conditions ({var.section}) are derived for "
        "the undamped beam, docs/lyapunov.md §1.2; use variant='corrected' (viscous and hub "
        "damping) or p.undamped()"
    )


def scalar_inputs(var: Variant, p: Manipulator, kp, kd, k, alpha, delta1, delta2) -> dict:
    """Validated scalar inputs; ``alpha=None`` is kept (best_decay chooses it).

    ValueError for a damped ``p`` the variant is not derived for (the printed set: any damping).
    """
    why = damping_refusal(var, p)
    if why is not None:
        raise ValueError(why)
    x = {name: check_positive(name, v) for name, v in (("kp", kp), ("kd", kd), ("k", k))}
    x["alpha"] = None if alpha is None else check_positive("alpha", alpha)
    if var.uses_delta:
        x["delta1"] = 0.5 / p.L**2 if delta1 is None else check_positive("delta1", delta1)
        x["delta2"] = 1.0 if delta2 is None else check_positive("delta2", delta2)
    else:
        if delta1 is not None or (delta2 is not None and float(delta2) != 1.0):
            raise ValueError(
                "delta1/delta2 belong to variant='corrected'; the paper variant uses the unweighted Lemma 1 (delta = 1)"
            )
        x["delta1"] = x["delta2"] = None
    return x


def variant_terms(var: Variant, p: Manipulator, x: Mapping) -> dict:
    """The variant's terms at the inputs ``x`` (floats, numpy arrays or casadi symbols)."""
    return var.terms(p, x["kp"], x["kd"], x["k"], x["alpha"], x["delta1"], x["delta2"])


# --------------------------------------------------------------------------------------------
# shared evaluation (floats or numpy arrays)
# --------------------------------------------------------------------------------------------
def total(terms) -> object:
    """Sum of the values of a condition's terms (numbers, arrays or casadi symbols)."""
    return sum(t.value for t in terms)


#: A numeric sum of terms within this fraction of the sum of their magnitudes is a cancellation
#: to round-off: the condition sits on its boundary and its value is taken as exactly 0.
CANCELLATION = 1e-13


def numeric_total(terms):
    """:func:`total` for numeric terms, a cancellation to round-off (:data:`CANCELLATION`) being 0:
    a condition on its boundary, such as eps1 = alpha*(3/2 - 2*delta1*L^2) at delta1*L^2 = 3/4,
    then fails alike for every alpha instead of by the sign of a rounding error.
    """
    vals = [t.value for t in terms]
    s = sum(vals)
    mag = sum(np.abs(v) for v in vals)
    if np.ndim(s) == 0:
        return 0.0 if abs(s) <= CANCELLATION * mag else s
    return np.where(np.abs(s) <= CANCELLATION * mag, 0.0, s)


def eta1_of(p: Manipulator, alpha):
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


def rates(ev: Mapping, p: Manipulator, kp) -> dict:
    return {
        "eps1": 2 * ev["eps1"],
        "eps2": 2 * ev["eps2"],
        "eps3": _rate(ev["eps3"], p.Im),
        "eps4": _rate(ev["eps4"], kp),
        "eps5": _rate(ev["eps5"], p.m),
    }


def evaluate(terms: Mapping, p: Manipulator, x: Mapping) -> dict:
    """All quantities of eq. (19)-(34) from the variant's terms; broadcasts over numpy arrays."""
    ev = {name: numeric_total(terms[name]) for name in ("eps1", "eps2", "eps3", "eps4", "eta2")}
    ev["alpha1"] = reduce(np.maximum, (t.value for t in terms["alpha1"]))
    ev["eta1"] = eta1 = eta1_of(p, x["alpha"])
    ev["gap"] = gap = ev["eta2"] - eta1
    with np.errstate(divide="ignore", invalid="ignore"):
        ok = gap > 0
        eta0 = np.maximum(eta1, eta1 * ev["eta2"] / np.where(ok, gap, 1.0))
        ev["eta0"] = np.where(ok, eta0, np.inf)
    ev["eps5"] = x["k"] - ev["eta0"]
    ev["lambda0"] = reduce(np.minimum, rates(ev, p, x["kp"]).values())
    ev["decay_rate"] = ev["lambda0"] / (1 + ev["alpha1"])
    return ev


def checks(ev: Mapping) -> dict:
    """Each condition of :data:`CHECKS` as ``value > 0`` (eps5 = -inf when eta2 <= eta1)."""
    return {
        "alpha1<1": 1 - ev["alpha1"],
        "eps1": ev["eps1"],
        "eps2": ev["eps2"],
        "eps3": ev["eps3"],
        "eps4": ev["eps4"],
        "eta2>eta1": ev["gap"],
        "eps5": ev["eps5"],
    }


def margins(ev: Mapping, x: Mapping) -> dict:
    """:func:`checks` with eps5 in the continuous form k*(eta2 - eta1) - eta1*eta2.

    Given eta2 > eta1 > 0, eps5 = k - eta0 > 0 is equivalent to k*(eta2 - eta1) > eta1*eta2 (eq.
    (32)); that form is quadratic in alpha and the other margins are affine (feasible_alpha).
    """
    return {**checks(ev), "eps5": x["k"] * ev["gap"] - ev["eta1"] * ev["eta2"]}


def alpha_max_of(var: Variant, p: Manipulator, x: Mapping):
    """alpha_max = 1/(alpha1 at alpha = 1): alpha1 is proportional to alpha (eq. (19))."""
    return 1.0 / evaluate(variant_terms(var, p, {**x, "alpha": 1.0}), p, {**x, "alpha": 1.0})["alpha1"]
