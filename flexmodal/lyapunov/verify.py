r"""The certificate V(t) <= V(0) exp(-lambda t) checked along a run, and the unbounded p-term of
the printed H (docs/lyapunov.md §9): :class:`DecayCheck`, :func:`verify_decay`,
:class:`PTermDrift`, :func:`p_term_drift`.

The law is recognised by its kind (``result.controller.law``, :attr:`flexmodal.controllers.Controller.law`):
the exponential certificate is that of the linear boundary PD law, eq. (C1) of docs/controllers.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from flexmodal.controllers import BoundaryPD
from flexmodal.io import to_jsonable
from flexmodal.lyapunov.algebra import GAINS, get_variant
from flexmodal.lyapunov.conditions import ConditionReport
from flexmodal.lyapunov.functional import (
    Functional,
    check_result,
    energy_balance,
    functional,
    run_gains,
    run_parameters,
    running_integral,
)
from flexmodal.lyapunov.optimize import best_decay
from flexmodal.params import check_positive

__all__ = ["DECAY_FLOOR", "DecayCheck", "PTermDrift", "p_term_drift", "verify_decay"]

#: Default relative floor of :func:`verify_decay`: samples with V < floor*V(0) are left out of the
#: fitted and local rates (there V is at round-off level of the states, e.g. 1e-20 J on FD-100).
DECAY_FLOOR = 1e-10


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
        d = {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.name not in ("t", "V", "ratio", "report")
        }
        d["report"] = self.report.to_dict()
        return to_jsonable(d)

    def __str__(self) -> str:
        f = lambda v: f"{v:.4g}"
        head = f"V(t) <= V(0) exp(-lambda t) along the run, {self.variant} variant, alpha = {self.alpha:.4g} 1/s"
        if not self.certified:
            lines = [head, f"  no certificate at this alpha: {'; '.join(self.report.failing)}"]
        else:
            verdict = "holds" if self.holds else "VIOLATED"
            lines = [
                head,
                f"  certified lambda = {f(self.certified_rate)} 1/s: {verdict} (atol = {self.atol:.3g} J; "
                f"strict: {'holds' if self.holds_strict else 'violated'})",
                f"  worst V/(V0 exp(-lambda t)) - 1 = {self.worst_violation:+.4g} at t = {self.t_worst:.4g} s",
                f"  local rate -dlnV/dt >= {f(self.min_local_rate)} 1/s (at t = {self.t_min_local:.4g} s): "
                f"{'>= lambda' if self.local_holds else 'below lambda'}",
            ]
        lines += [
            f"  observed: fitted rate {f(self.fitted_rate)} 1/s, guaranteed along the run "
            f"{f(self.guaranteed_rate)} 1/s; V0 = {f(self.V0)} J, min V = {self.V_min:.3g} J",
            f"  max |W_alpha|/(W1 + W2c) = {f(self.walpha_ratio)} (alpha1 = {f(self.report.alpha1)})",
        ]
        if not self.applies:
            lines.append(
                "  the certificate does not apply to this run (disturbance, adaptive law or no "
                "tip-rate term): exponential decay is not claimed"
            )
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _is_boundary_pd(result) -> bool:
    """The run's law is the linear boundary PD law (C1), the one the exponential certificate is about."""
    rec = result.controller
    return rec is not None and rec.law == BoundaryPD.law and bool(rec.linear)


def _applies(result) -> tuple[bool, str | None]:
    rec = result.controller
    reasons = []
    if not _is_boundary_pd(result):
        kind = "not recorded" if rec is None or rec.law is None else rec.law
        reasons.append(
            f"the law ({rec.name if rec else '?'}, kind {kind}) is not the linear boundary PD law "
            "(C1) (with adaptive or NN terms only ultimate boundedness is shown, docs/lyapunov.md §9)"
        )
    if rec is not None and rec.parameters.get("tip_rate_term") is False:
        reasons.append("the law has no m l_xxxt(L) term")
    if np.any(np.asarray(result["p1"]) != 0) or np.any(np.asarray(result["p2"]) != 0):
        reasons.append("the run has a disturbance (the exponential certificate is for p1 = p2 = 0)")
    return (not reasons), ("; ".join(reasons) or None)


def _observed_rates(t, V, floor) -> dict:
    """Rates the run itself shows: guaranteed (integrated form), fitted (log-linear), smallest local one."""
    V0, later = V[0], t > t[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        pos = V > 0
        g = np.where(later & pos, -np.log(V / V0) / (t - t[0]), np.inf)
        keep = V >= floor * V0
        fitted = float(-np.polyfit(t[keep] - t[0], np.log(V[keep]), 1)[0]) if keep.sum() >= 2 else float("nan")
        pair = keep[:-1] & keep[1:]
        local = np.where(pair, -np.diff(np.log(np.where(pos, V, np.nan))) / np.diff(t), np.inf)
    i = int(np.argmin(local))
    return {
        "guaranteed": float(g.min()) if pos.all() else float("nan"),
        "fitted": fitted,
        "min_local": float(local[i]),
        "t_local": float(t[i]),
    }


def _against_envelope(t, V, rep: ConditionReport, atol, rates, notes: list) -> dict:
    """V against V(0) exp(-lambda t) for the certified lambda (all None/nan without a certificate)."""
    if not rep.feasible:
        notes.append("no certificate at this alpha, so nothing to verify: " + "; ".join(rep.failing_names))
        return {
            "rate": None,
            "ratio": np.full_like(V, np.nan),
            "worst": float("nan"),
            "t_worst": float("nan"),
            "holds": None,
            "strict": None,
            "local": None,
        }
    lam, later = rep.decay_rate, t > t[0]
    env = V[0] * np.exp(-lam * (t - t[0]))
    ratio = V / env
    j = int(np.argmax(np.where(later, ratio, -np.inf)))
    local = bool(rates["min_local"] >= lam)
    if not local:
        notes.append(
            f"V' <= -lambda V fails between frames at t = {rates['t_local']:.4g} s (local rate "
            f"{rates['min_local']:.4g} < {lam:.4g} 1/s)"
        )
    return {
        "rate": lam,
        "ratio": ratio,
        "worst": float(ratio[j] - 1.0),
        "t_worst": float(t[j]),
        "holds": bool(np.all(V <= env + atol)),
        "strict": bool(np.all(V[later] <= env[later])),
        "local": local,
    }


def verify_decay(
    result,
    alpha=None,
    variant="corrected",
    delta1=None,
    delta2=1.0,
    *,
    atol=None,
    floor=DECAY_FLOOR,
    w_star=None,
    lam=None,
    n_cells=None,
) -> DecayCheck:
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
    var = get_variant(variant)
    result = check_result(result)
    p = run_parameters(result)
    gains = run_gains(result, need=GAINS)
    floor = check_positive("floor", floor)
    if alpha is None:
        alpha = best_decay(p, gains["kp"], gains["kd"], gains["k"], var.name, ("alpha",), delta1, delta2).alpha
    else:
        alpha = check_positive("alpha", alpha)
    F = functional(result, alpha, var.name, delta1, lam, delta2=delta2, w_star=w_star, n_cells=n_cells)
    rep, t, V = F.certificate, F.t, F.value
    V0 = float(V[0])
    if not V0 > 0:
        raise ValueError(f"V(0) = {V0:.3g} J: the run starts at the equilibrium, nothing to check")
    atol = check_positive("atol", energy_balance(result).max_residual if atol is None else atol, allow_zero=True)
    rates = _observed_rates(t, V, floor)
    W12 = F.W1 + F.W2c
    walpha_ratio = float(np.max(np.abs(F.Walpha) / np.where(W12 > 0, W12, np.nan)))
    applies, why = _applies(result)
    notes = list(F.notes) + ([f"certificate not applicable: {why}"] if why else [])
    env = _against_envelope(t, V, rep, atol, rates, notes)
    if np.any(V <= 0):
        notes.append(f"V <= 0 along the run (min {float(V.min()):.3g} J): not positive definite here")
    return DecayCheck(
        var.name,
        float(alpha),
        rep.feasible,
        env["rate"],
        applies,
        env["holds"],
        env["strict"],
        float(atol),
        env["worst"],
        env["t_worst"],
        rates["guaranteed"],
        rates["fitted"],
        rates["min_local"],
        rates["t_local"],
        env["local"],
        walpha_ratio,
        float(V.min()),
        V0,
        t,
        V,
        env["ratio"],
        rep,
        tuple(notes),
    )


# --------------------------------------------------------------------------------------------
# E4 of docs/lyapunov.md §2: the paper's p-terms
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
        return (
            f"paper's H along the run: min {self.H_min:.4g} J, {neg}; -p2 int u_alpha drifts at "
            f"{self.slope_observed:.4g} J/s{pred}; W1 + W2 largest step increase {self.max_increase:.3g} J"
        )


def p_term_drift(result, alpha=0.25) -> PTermDrift:
    r"""Show error E4 (docs/lyapunov.md §2): the paper's H is not bounded below (docs/lyapunov.md §9).

    Under a constant tip disturbance p2 the closed loop settles with u_alpha = p2/(EI + k) != 0
    (BoundaryPD: the payload's rest balance EI l_xxx + k l_xxx + p2 = 0), so
    :math:`-p_2\int_0^t u_\alpha ds \approx -p_2^2 t/(EI + k) \to -\infty`, although
    :math:`\frac{d}{dt}(W_1 + W_2) = -k_d e_t^2 - k u_\alpha^2 - EI l_{xxx}(L)^2 \le 0` exactly as the paper
    computes: H decreases monotonically, without bound, while the state converges.
    """
    F = functional(result, alpha, "paper")
    p = run_parameters(result)
    t = F.t
    p2 = np.asarray(result["p2"], dtype=float)
    p2_term = -p2[result.frame_indices] * F.u_alpha_integral
    late = t >= t[0] + 0.75 * (t[-1] - t[0])
    slope = float(np.polyfit(t[late], p2_term[late], 1)[0]) if late.sum() >= 2 else float("nan")
    ua = np.asarray(result["u_alpha"], dtype=float)
    tt = np.asarray(result.t, dtype=float)
    ua_late = float(ua[tt >= t[0] + 0.75 * (t[-1] - t[0])].mean())
    pred = None
    if _is_boundary_pd(result) and np.ptp(p2) == 0 and F.k is not None:
        pred = -(float(p2[0]) ** 2) / (p.EI + F.k)
    # W1 + W2 (paper) on the full grid
    g = {n: np.asarray(result[n], dtype=float) for n in ("energy", "lL_t", "e", "p1")}
    W12p = (
        g["energy"]
        - 0.5 * p.m * g["lL_t"] ** 2
        + 0.5 * F.kp * g["e"] ** 2
        + 0.5 * p.m * ua**2
        - g["p1"] * g["e"]
        - p2 * running_integral(ua, tt)
    )
    neg = np.flatnonzero(F.value < 0)
    return PTermDrift(
        t,
        F.value,
        p2_term,
        float(F.value.min()),
        float(t[neg[0]]) if neg.size else None,
        slope,
        pred,
        ua_late,
        float(np.diff(W12p).max()),
        F,
    )
