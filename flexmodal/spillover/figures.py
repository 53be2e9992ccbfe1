"""Figures of closed-loop analyses: eigenvalue maps, spillover margin, decay rate against grid size
(docs/spillover.md). Every function returns a ``matplotlib.figure.Figure`` (no pyplot state).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from flexmodal.analysis.linearize import max_real
from flexmodal.spillover.analysis import PDE_DECAY_POLES

__all__ = ["closed_loop_map", "decay_plot", "spillover_margin_plot"]

_MARKERS = "os^Dvx+*"
_COLORS = ["C0", "C1", "C2", "C3", "C4", "C5", "C6", "C7"]


def _grid(family: str) -> bool:
    """Whether a decay family is an FD or FE grid with a consistent tip shear (its top-octave decay
    is drawn): ``fd``, ``fd/node``, ``fem``, ... but not the unstable ``fem/element``.
    """
    kind, *options = family.split("/")
    return kind in ("fd", "fem") and "element" not in options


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
    """Max Re λ on the design model and on the truth model against the design's mode count N.

    One pair of curves (design dashed, truth solid) per (controller, design family, truth).
    """
    fig = Figure(figsize=(8, 5), layout="constrained")
    ax = fig.subplots()
    groups: dict = {}
    for r in records:
        groups.setdefault((r["controller"], r.get("design_family", r["design"].split(":")[0]), r["truth"]), []).append(
            r
        )
    for k, ((ctrl, fam, truth), rs) in enumerate(groups.items()):
        rs = sorted(rs, key=lambda r: r["n_design"])
        n = [r["n_design"] for r in rs]
        c = _COLORS[k % 8]
        ax.plot(
            n,
            [r["max_real_design"] for r in rs],
            "--",
            marker="o",
            color=c,
            mfc="none",
            label=f"{ctrl}, {fam} design: on the design model",
        )
        ax.plot(
            n, [r["max_real_truth"] for r in rs], "-", marker="s", color=c, label=f"{ctrl}, {fam} design: on {truth}"
        )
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
    """Slowest closed-loop decay rate of BoundaryPD against model size, per model family.

    The PDE's records (family ``"pde"``) are drawn as reference lines: its spectral abscissa
    (solid black) and its high-frequency limit (dashed black). Each finite family's slowest decay is
    a solid line with markers; its top-octave decay (``high_frequency_decay``) the same colour, dotted.
    """
    fig = Figure(figsize=(12, 5.4), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, tip in zip(axes, (True, False), strict=True):
        mine = [r for r in records if r["tip_rate_term"] == tip]
        for r in (r for r in mine if r["family"] == "pde"):
            ax.axhline(
                r["slowest_decay"],
                color="k",
                lw=2.2,
                alpha=0.8,
                label=f"PDE: spectral abscissa → decay {r['slowest_decay']:.4g} 1/s",
            )
            ax.axhline(
                r["high_frequency_decay"],
                color="k",
                ls="--",
                lw=1.2,
                label=f"PDE: high-frequency limit {r['high_frequency_decay']:.4g} 1/s",
            )
            if r["slowest_physical_decay"] != r["slowest_decay"]:
                ax.axhline(
                    r["slowest_physical_decay"],
                    color="0.5",
                    lw=1.6,
                    alpha=0.8,
                    label=f"PDE: slowest of its {PDE_DECAY_POLES} lowest poles {r['slowest_physical_decay']:.4g} 1/s",
                )
        fams = sorted({r["family"] for r in mine if r["family"] != "pde"})
        for k, fam in enumerate(fams):
            rs = sorted((r for r in mine if r["family"] == fam), key=lambda r: r["n"])
            n = [r["n"] for r in rs]
            ax.plot(n, [r["slowest_decay"] for r in rs], marker=_MARKERS[k % 8], color=_COLORS[k % 8], label=fam)
            if "high_frequency_decay" in rs[0] and _grid(fam):
                ax.plot(n, [r["high_frequency_decay"] for r in rs], ls=":", color=_COLORS[k % 8], lw=1.0)
        if certified is not None:
            ax.axhline(certified, color="C9", ls=":", lw=1.2, label=f"certified λ = {certified:.3g} 1/s (corrected)")
            ax.axhline(certified / 2, color="C9", ls="-.", lw=1.0, label=f"λ/2 = {certified / 2:.3g} 1/s (amplitude)")
        ax.axhline(0, color="k", lw=0.6)
        ax.set_xscale("log", base=2)
        ax.set_yscale("symlog", linthresh=1e-7)
        ax.set_xlabel("model size N (segments, elements or modes)")
        ax.set_title("BoundaryPD " + ("with" if tip else "without") + " the m·l_xxxt(L) term")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6.5, loc="center left")
    axes[0].set_ylabel(
        "slowest decay rate −max Re λ [1/s] (symlog; < 0 unstable)\ndotted: the FD/FE grid's top-octave decay"
    )
    return fig
