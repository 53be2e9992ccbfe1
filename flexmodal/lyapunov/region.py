"""The (kp, kd) region with a Lyapunov certificate, coloured by the certified decay rate
(docs/lyapunov.md §8): :func:`region_plot`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from flexmodal.lyapunov.algebra import (
    ALPHA1_MARGIN,
    Variant,
    alpha_max_of,
    check_params,
    evaluate,
    get_variant,
    scalar_inputs,
    variant_terms,
)
from flexmodal.lyapunov.alpha import feasible_alpha
from flexmodal.params import Manipulator, check_positive

__all__ = ["region_plot"]


def _region_decay(var: Variant, p: Manipulator, KP, KD, k, alpha, d1, d2, n_alpha=240):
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
        x["alpha"] = u * alpha_max_of(var, p, {**x, "alpha": 1.0})
    else:
        x["alpha"] = np.full((1, 1, 1), alpha)
    ev = evaluate(variant_terms(var, p, x), p, x)
    score = np.where(ev["alpha1"] < 1, ev["decay_rate"], -np.inf)
    return score.max(axis=-1), (score / x["alpha"]).max(axis=-1)


def _check_range(name, r) -> tuple:
    lo, hi = check_positive(f"{name}[0]", r[0]), check_positive(f"{name}[1]", r[1])
    if not lo < hi:
        raise ValueError(f"{name} must be (low, high) with low < high, got {r}")
    return lo, hi


def region_plot(
    p: Manipulator,
    kp_range,
    kd_range,
    k,
    variant="corrected",
    alpha=None,
    n=60,
    *,
    delta1=None,
    delta2=1.0,
    ax=None,
    mark=(60.0, 30.0),
):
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
    var = get_variant(variant)
    p = check_params(p)
    x = scalar_inputs(var, p, 1.0, 1.0, k, alpha, delta1, delta2)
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
        probe = feasible_alpha(
            p, *(0.5 * (kp_lo + kp_hi), 0.5 * (kd_lo + kd_hi)), x["k"], var.name, x["delta1"], x["delta2"]
        )
        why = f"\nbinding: {probe.binding} fails for every α" if probe.binding else ""
        ax.text(
            0.5,
            0.8,
            f"no (kp, kd) in range has a certificate{why}",
            transform=ax.transAxes,
            ha="center",
            va="center",
            bbox=dict(facecolor="white", edgecolor="0.3"),
        )
    if mark is not None:
        lam_m = _region_decay(
            var, p, np.array([[mark[0]]]), np.array([[mark[1]]]), x["k"], x["alpha"], x["delta1"], x["delta2"]
        )[0][0, 0]
        txt = f"λ = {lam_m:.3f} 1/s" if lam_m > 0 else "no certificate"
        ax.plot(*mark, marker="*", ms=15, color="tab:red", mec="white", ls="none")
        handles.append(
            Line2D(
                [],
                [],
                marker="*",
                ms=12,
                color="tab:red",
                ls="none",
                label=f"Table 1: kp = {mark[0]:g}, kd = {mark[1]:g} ({txt})",
            )
        )
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_xlabel("kp [N·m/rad]")
    ax.set_ylabel("kd [N·m·s/rad]")
    which = "best α" if alpha is None else f"α = {alpha:g} 1/s"
    delta = f", δ1 = {x['delta1']:g} 1/m², δ2 = {x['delta2']:g}" if var.uses_delta else ""
    ax.set_title(f"{var.name} conditions ({var.section}), k = {x['k']:g}, {which}{delta}", fontsize=9)
    return fig
