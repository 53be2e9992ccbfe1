"""Figures of closed-loop analyses: eigenvalue maps, spillover margin, decay rate against grid size
(docs/spillover.md). Every function returns a ``matplotlib.figure.Figure`` (no pyplot state)."""

from __future__ import annotations

import numpy as np

from flexmodal.analysis.linearize import max_real
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

__all__ = ["closed_loop_map", "spillover_margin_plot", "decay_plot"]

_MARKERS = "os^Dvx+*"
_COLORS = ["C0", "C1", "C2", "C3", "C4", "C5", "C6", "C7"]


def closed_loop_map(poles_by_model: dict, title: str = "", zoom=(-40.0, 1.0, 0.0, 450.0)):
    """Closed-loop eigenvalues of several models for one law: overview (symlog) and zoom.

    Parameters
    ----------
    poles_by_model : mapping name -> complex array
    zoom : (re_min, re_max, im_min, im_max) of the right panel [1/s, rad/s]
    """

    fig = Figure(figsize=(13, 5.2), layout="constrained")
    ax_o, ax_z = fig.subplots(1, 2)
    sizes = np.linspace(80, 20, max(len(poles_by_model), 2))
    for k, (nm, lam) in enumerate(poles_by_model.items()):
        lam = np.asarray(lam)
        up = lam[lam.imag >= 0]
        kw = dict(s=sizes[k], facecolors="none", edgecolors=_COLORS[k % 8], marker=_MARKERS[k % 8], lw=1.1)
        ax_o.scatter(up.real, np.maximum(up.imag, 1e-2), label=f"{nm} (max Re {max_real(lam):.3g})", **kw)
        ax_z.scatter(up.real, up.imag, **kw)
    ax_o.set_xscale("symlog", linthresh=1e-2)
    ax_o.set_yscale("log")
    ax_o.axvline(0, color="k", lw=0.8)
    ax_o.set_xlabel("Re λ [1/s] (symlog)")
    ax_o.set_ylabel("Im λ [rad/s] (log; real poles drawn at 1e-2)")
    ax_o.set_title("(a) all closed-loop eigenvalues, Im λ ≥ 0")
    ax_o.legend(fontsize=8)
    ax_z.axvline(0, color="k", lw=0.8)
    ax_z.set_xlim(zoom[0], zoom[1])
    ax_z.set_ylim(zoom[2], zoom[3])
    ax_z.set_xlabel("Re λ [1/s]")
    ax_z.set_ylabel("Im λ [rad/s]")
    ax_z.set_title("(b) zoom on the slow, low-frequency poles")
    ax_z.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def spillover_margin_plot(records: list, title: str = ""):
    """max Re λ on the design model and on the truth model against the design's mode count N.

    One pair of curves (design dashed, truth solid) per (controller, design family, truth).
    """

    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    groups: dict = {}
    for r in records:
        groups.setdefault((r["controller"], r.get("design_family", r["design"].split(":")[0]), r["truth"]), []).append(r)
    for k, ((ctrl, fam, truth), rs) in enumerate(groups.items()):
        rs = sorted(rs, key=lambda r: r["n_design"])
        n = [r["n_design"] for r in rs]
        c = _COLORS[k % 8]
        ax.plot(n, [r["max_real_design"] for r in rs], "--", marker="o", color=c, mfc="none",
                label=f"{ctrl}, {fam} design: on the design model")
        ax.plot(n, [r["max_real_truth"] for r in rs], "-", marker="s", color=c, label=f"{ctrl}, {fam} design: on {truth}")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_yscale("symlog", linthresh=1e-6)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("modes N of the design model")
    ax.set_ylabel("max Re λ of the closed loop [1/s] (symlog; > 0 unstable)")
    ax.set_title(title or "spillover margin: design model (dashed) against truth model (solid)")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    return fig


def decay_plot(records: list, certified=None):
    """Slowest closed-loop decay rate of BoundaryPD against model size, per model family."""

    fig = Figure(figsize=(12, 5), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, tip in zip(axes, (True, False)):
        fams = sorted({r["family"] for r in records if r["tip_rate_term"] == tip})
        for k, fam in enumerate(fams):
            rs = sorted((r for r in records if r["family"] == fam and r["tip_rate_term"] == tip), key=lambda r: r["n"])
            ax.plot([r["n"] for r in rs], [r["slowest_decay"] for r in rs], marker=_MARKERS[k % 8],
                    color=_COLORS[k % 8], label=fam)
        if certified is not None:
            ax.axhline(certified, color="k", ls=":", lw=1.2, label=f"certified λ = {certified:.3g} 1/s (corrected)")
            ax.axhline(certified / 2, color="0.4", ls="-.", lw=1.0, label=f"λ/2 = {certified / 2:.3g} 1/s (amplitude)")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xscale("log", base=2)
        ax.set_yscale("symlog", linthresh=1e-7)
        ax.set_xlabel("model size N (segments, elements or modes)")
        ax.set_title("BoundaryPD " + ("with" if tip else "without") + " the m·l_xxxt(L) term")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("slowest decay rate −max Re λ [1/s] (symlog; < 0 unstable)")
    return fig
