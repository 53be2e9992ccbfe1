r"""The Lyapunov functional along a simulation and the energy identity of the boundary PD law
(docs/lyapunov.md §9): :class:`Functional`, :func:`functional`, :class:`EnergyBalance`,
:func:`energy_balance`.

They read a :class:`flexmodal.Result` through its public record of the run: the signals, the plant
states at the frames with the model's field map (``result.field(x, derivative=1)`` for y_x,
``result.field_rate(x)`` for y_t), and the law's record ``result.controller`` (its parameters
kp, kd, k, learning_rate). :func:`check_result`, :func:`run_parameters`, :func:`run_gains` and
:func:`running_integral` are shared with :mod:`flexmodal.lyapunov.verify`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_simpson, cumulative_trapezoid

from flexmodal.controllers import BoundaryPDRBF
from flexmodal.engine.result import Result
from flexmodal.io import to_jsonable
from flexmodal.lyapunov.algebra import GAINS, check_params, get_variant
from flexmodal.lyapunov.conditions import ConditionReport, conditions
from flexmodal.params import Manipulator, check_count, check_positive

__all__ = [
    "DEFAULT_QUAD_CELLS",
    "EnergyBalance",
    "Functional",
    "check_result",
    "energy_balance",
    "functional",
    "run_gains",
    "run_parameters",
    "running_integral",
]

#: Cells of the quadrature grid for a model whose field map is smooth (names no grid of its own).
DEFAULT_QUAD_CELLS = 200


# --------------------------------------------------------------------------------------------
# what the diagnostics read from a run
# --------------------------------------------------------------------------------------------
def check_result(result) -> Result:
    """``result`` if it is a :class:`flexmodal.Result`; TypeError otherwise."""
    if not isinstance(result, Result):
        raise TypeError(f"result must be a flexmodal.Result (from flexmodal.simulate), got {type(result).__name__}")
    return result


def run_parameters(result) -> Manipulator:
    """The run's link parameters, from ``result.meta['parameters']``; ValueError for a damped
    plant (the functional, its certificate and the energy identity are the undamped beam's).
    """
    try:
        p = Manipulator(**result.meta["parameters"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"result.meta has no usable 'parameters' ({exc})") from None
    return check_params(p, "the run's plant", damping=False)


def run_gains(result, need=("kp",)) -> dict:
    """The gains kp, kd, k of the run's law (``result.controller.parameters``).

    ValueError if one of ``need`` is missing.
    """
    rec = result.controller
    params = rec.parameters if rec is not None else {}
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    missing = [g for g in need if not number(params.get(g))]
    if missing:
        raise ValueError(
            f"the run's controller {rec.name if rec else '?'} has no gain(s) {missing}; the "
            "functional and its certificate are those of the boundary law tau = -kp e - kd e_t, "
            "F = -k u_alpha + m l_xxxt(L) (BoundaryPD and its subclasses)"
        )
    return {g: float(params[g]) for g in GAINS if number(params.get(g))}


def running_integral(y, t) -> np.ndarray:
    """Cumulative integral of y over t from t[0] (Simpson, trapezoid for fewer than 3 samples)."""
    if len(t) < 3:
        return cumulative_trapezoid(y, t, initial=0.0)
    return cumulative_simpson(y, x=t, initial=0.0)


@dataclass(frozen=True)
class _Quadrature:
    """4-point Gauss-Legendre rule per cell on [0, L]."""

    x: np.ndarray  # points [m]
    w: np.ndarray  # weights [m]
    n_cells: int


def _quadrature(result, L: float, n_cells) -> _Quadrature:
    """Gauss points on the model's own grid (``model.field_nodes``), else on ``n_cells`` equal cells.

    On the FD and FE grids the field is one polynomial per cell, so 4 points integrate the W_alpha
    integrand (degree <= 7 on FE) exactly.
    """
    if n_cells is not None:
        nodes = np.linspace(0.0, L, check_count("n_cells", n_cells, 1) + 1)
    else:
        nodes = result.model.field_nodes
        nodes = np.linspace(0.0, L, DEFAULT_QUAD_CELLS + 1) if nodes is None else np.asarray(nodes, dtype=float)
    g, gw = np.polynomial.legendre.leggauss(4)
    h = np.diff(nodes)[:, None]
    x = (nodes[:-1, None] + 0.5 * (g + 1)[None, :] * h).ravel()
    return _Quadrature(x, (0.5 * gw[None, :] * h).ravel(), len(nodes) - 1)


def _check_fields(result) -> None:
    """ValueError unless the run keeps the plant states and the model's field map (W_alpha needs both)."""
    if result.states is None:
        why = "this Result has no plant states (a file written before results kept them)"
    elif result.model is None:
        why = "a Result read back with load_result needs its model for that: load_result(path, model=...)"
    elif not result.model.has_field:
        why = f"the model {result.model.name!r} has no field (a balanced model's states have no shape)"
    else:
        return
    raise ValueError(
        "W_alpha needs the plant states along the run with the model's field map (the velocities "
        f"l_t(x, t) and slopes y_x(x, t)); {why}"
    )


def _frames(result) -> np.ndarray:
    """Indices of the frames in the time grid; at least 2 frames."""
    if len(result.t_frames) < 2:
        raise ValueError(f"the result has {len(result.t_frames)} stored frame(s); the functional needs at least 2")
    return result.frame_indices


def _weight_term(result, w_star, lam):
    """(1/(2 lam)) sum |W* - W_hat|^2 at every time, or None (with a note) when W* is not given."""
    rec = result.controller
    if rec is None or rec.law != BoundaryPDRBF.law:
        if w_star is not None:
            raise ValueError("w_star given, but the run's controller has no RBF weights (W1_j, W2_j states)")
        return None, "no weight term: the run's controller has no RBF weights"
    if w_star is None:
        return None, (
            "weight term (1/(2 lambda)) sum |W~|^2 left out: the ideal weights W* are unknown "
            "(pass w_star to include it); V here is W1 + W2c + W_alpha only"
        )
    W = result.controller_states  # W1_0..W1_4, W2_0..W2_4
    ws = np.asarray(w_star, dtype=float)
    if ws.size != W.shape[1] or not np.all(np.isfinite(ws)):
        raise ValueError(f"w_star must hold {W.shape[1]} finite numbers (W1* then W2*), got shape {ws.shape}")
    lam = rec.parameters.get("learning_rate") if lam is None else lam
    lam = check_positive("lam", lam if lam is not None else float("nan"))
    return 0.5 / lam * np.sum((ws.reshape(1, -1) - W) ** 2, axis=1), None


# --------------------------------------------------------------------------------------------
# the functional
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Functional:
    r"""The Lyapunov functional along a run, at the stored frame times; made by :func:`functional`.

    ``value`` is :math:`V = W_1 + W_{2c} + W_\alpha` (``variant="corrected"``, docs/lyapunov.md §1) or the
    paper's :math:`H = W_1 + W_2 + W_\alpha` with :math:`W_2 = W_{2c} - p_1 e - p_2\int_0^t
    u_\alpha\,ds` (``variant="paper"``, paper eq. (17)), plus ``weights`` when it is known.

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


def functional(
    result, alpha, variant="corrected", delta1=None, lam=None, *, delta2=1.0, w_star=None, n_cells=None
) -> Functional:
    r"""Evaluate the Lyapunov functional (docs/lyapunov.md eq. (L1)) along a simulation (docs/lyapunov.md §9).

    .. math::

        W_1 = \tfrac12\!\int\!\rho l_t^2 + \tfrac12 EI\!\int\! y_{xx}^2
            = \text{energy} - \tfrac12 I_m\theta_t^2 - \tfrac12 m\, l_t(L)^2, \qquad
        W_{2c} = \tfrac12 I_m e_t^2 + \tfrac12 k_p e^2 + \tfrac12 m u_\alpha^2, \\
        W_\alpha = \alpha\rho\!\int_0^L\! x\, l_t\,(e + y_x)\,dx + \alpha I_m e\, e_t, \qquad
        V = W_1 + W_{2c} + W_\alpha, \qquad
        H = W_1 + W_{2c} - p_1 e - p_2\!\int_0^t\! u_\alpha\,ds + W_\alpha .

    W1 uses the model's own discrete energy (the ``energy`` signal); the W_alpha integral is a
    4-point Gauss quadrature on the model's grid (exact for the FD nodal field and the Hermite FE
    field) of ``result.field(x, derivative=1)`` (y_x) and ``result.field_rate(x)`` (y_t), the
    model's field map applied to the stored plant states. Those states exist only
    at the frames (``result.t_frames``, at most 801), so every array is at the frame times.

    Parameters
    ----------
    result : flexmodal.Result
        A result of :func:`flexmodal.simulate` (it keeps the plant states at the frames and its
        model), or one read back with ``load_result(path, model=...)``, with a model that has a
        field and a law with gain ``kp`` (BoundaryPD, BoundaryPDRBF, ...).
    alpha : float
        Weight of W_alpha [1/s], >= 0 (0 gives W1 + W2).
    variant : {"corrected", "paper"}
        V (docs/lyapunov.md §1) or the printed H with its p-terms (error E4, docs/lyapunov.md §2).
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
    var = get_variant(variant)
    result = check_result(result)
    alpha = check_positive("alpha", alpha, allow_zero=True)
    p = run_parameters(result)
    gains = run_gains(result)
    _check_fields(result)
    if "energy" not in result.signals:
        raise ValueError("the result has no 'energy' signal (kinetic + potential); W1 needs it")
    quad = _quadrature(result, p.L, n_cells)
    idx = _frames(result)
    at = {n: np.asarray(result[n], dtype=float)[idx] for n in ("theta_t", "e", "u_alpha", "lL_t", "energy", "p1", "p2")}
    th_t, e = at["theta_t"], at["e"]
    W1 = at["energy"] - 0.5 * p.Im * th_t**2 - 0.5 * p.m * at["lL_t"] ** 2
    W2c = 0.5 * p.Im * th_t**2 + 0.5 * gains["kp"] * e**2 + 0.5 * p.m * at["u_alpha"] ** 2
    Walpha = _walpha(result, p, alpha, quad, e, th_t)
    I_ua = running_integral(np.asarray(result["u_alpha"], dtype=float), np.asarray(result.t, dtype=float))[idx]
    p_terms = -at["p1"] * e - at["p2"] * I_ua if var.name == "paper" else np.zeros_like(e)
    W2 = W2c + p_terms if var.name == "paper" else W2c
    weights, why = _weight_term(result, w_star, lam)
    weights = None if weights is None else weights[idx]
    value = W1 + W2 + Walpha + (weights if weights is not None else 0.0)
    cert = None
    if alpha > 0 and "kd" in gains and "k" in gains:
        cert = conditions(p, gains["kp"], gains["kd"], gains["k"], alpha, var.name, delta1, delta2)
    notes = _notes(result, var.name, len(idx), quad, why)
    return Functional(
        var.name,
        alpha,
        np.asarray(result.t_frames, dtype=float),
        value,
        W1,
        W2,
        W2c,
        Walpha,
        p_terms,
        I_ua,
        weights,
        gains["kp"],
        gains.get("kd"),
        gains.get("k"),
        cert,
        result.model.name,
        quad.n_cells,
        notes,
    )


def _walpha(result, p: Manipulator, alpha, quad: _Quadrature, e, th_t) -> np.ndarray:
    r""":math:`W_\alpha = \alpha\rho\int_0^L x\,l_t\,(e + y_x)\,dx + \alpha I_m e\,e_t` at the frames."""
    l_t = quad.x[None, :] * th_t[:, None] + result.field_rate(quad.x)
    l_ex = e[:, None] + result.field(quad.x, derivative=1)
    return alpha * p.rho * ((quad.x * quad.w)[None, :] * l_t * l_ex).sum(axis=1) + alpha * p.Im * e * th_t


def _notes(result, variant: str, n_frames: int, quad: _Quadrature, weight_note) -> tuple:
    """What :func:`functional` evaluated where, and what it left out."""
    notes = [
        f"evaluated at the {n_frames} stored frame times (the plant states, hence l_t(x) and y_x(x), "
        "are kept only there); W1, W2 use the signals at the same times",
        f"W1 = energy - Im theta_t^2/2 - m l_t(L)^2/2 (the model's discrete energy); W_alpha integral by "
        f"4-point Gauss on {quad.n_cells} cells of {result.model.name}",
    ]
    if variant == "paper":
        notes.append(
            "paper W2 = W2c - p1 e - p2 int_0^t u_alpha ds with the run's p1(t), p2(t) and the running "
            "integral from t = 0 (Simpson on the full time grid); -p2 int u_alpha is not bounded "
            "below (E4 of docs/lyapunov.md §2, see p_term_drift)"
        )
    if weight_note:
        notes.append(weight_note)
    if result.controller.parameters.get("tip_rate_term") is False:
        notes.append(
            "the law has no m l_xxxt(L) term: the identity (W1 + W2)_t = -kd e_t^2 - k u_alpha^2 - "
            "EI y_xxx(L)^2 behind the certificate does not hold for it"
        )
    return tuple(notes)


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
    result = check_result(result)
    p = run_parameters(result)
    kp = run_gains(result)["kp"]
    if "energy" not in result.signals:
        raise ValueError("the result has no 'energy' signal (kinetic + potential)")
    t = np.asarray(result.t, dtype=float)
    g = {
        n: np.asarray(result[n], dtype=float)
        for n in ("theta_t", "e", "u_alpha", "lL_t", "energy", "lxxx_L", "tau", "F", "p1", "p2")
    }
    s_t = np.asarray(result["lxxx_L_t"], dtype=float) if "lxxx_L_t" in result.signals else np.gradient(g["lxxx_L"], t)
    W = g["energy"] - 0.5 * p.m * g["lL_t"] ** 2 + 0.5 * kp * g["e"] ** 2 + 0.5 * p.m * g["u_alpha"] ** 2
    rate = (
        g["theta_t"] * (g["tau"] + g["p1"] + kp * g["e"])
        + g["u_alpha"] * (g["F"] + g["p2"] - p.m * s_t)
        - p.EI * g["lxxx_L"] ** 2
    )
    res = W - W[0] - running_integral(rate, t)
    mx = float(np.abs(res).max())
    rel = mx / W[0] if W[0] > 0 else float("inf")
    return EnergyBalance(
        t, W, rate, res, mx, float(rel), float(np.diff(W).max()), result.meta.get("model", {}).get("name", "?")
    )
