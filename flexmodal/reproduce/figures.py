"""Figures of the paper reproduction (Figs. 3-7 of Pei et al. 2021), full and reduced models overlaid."""

from __future__ import annotations

import os

import numpy as np
from matplotlib.figure import Figure

from flexmodal.engine.result import load_result
from flexmodal.io import atomic_savefig

__all__ = ["MAX_LINE_POINTS", "envelope", "write_figures"]

#: one style per model kind, whatever runs succeeded (colours stay put across figures)
_KIND_STYLE = {
    "fd:explicit": dict(lw=1.3, color="C3", ls="--"),
    "amm:2": dict(lw=1.2, color="C1", ls="-."),
    "amm:4": dict(lw=1.2, color="C2", ls="-"),
    "galerkin": dict(lw=1.2, color="C4", ls="-."),
}


def _style(i, label):
    if "explicit" in label:
        return _KIND_STYLE["fd:explicit"]
    for key, st in _KIND_STYLE.items():
        if label.startswith(key):
            return st
    return dict(lw=2.2, color="k")  # the full model


def _label(s):
    return f"{s['model']} ({s['method']})"


#: Points per plotted line at most: longer signals are drawn through their min/max envelope
#: (every extreme kept; at 100 dpi a panel is ~500 pixels wide).
MAX_LINE_POINTS = 4000


def envelope(t, y, n_max=MAX_LINE_POINTS):
    """(t, y) reduced to at most about ``n_max`` points: in each of ``n_max / 2`` consecutive
    buckets its minimum and its maximum, in time order (the drawn line reaches every extreme).
    """
    t, y = np.asarray(t), np.asarray(y)
    n = len(t)
    if n <= n_max:
        return t, y
    k = int(np.ceil(n / (n_max // 2)))
    m = n // k * k
    yb = y[:m].reshape(-1, k)
    i_lo, i_hi = yb.argmin(axis=1), yb.argmax(axis=1)
    first, second = np.minimum(i_lo, i_hi), np.maximum(i_lo, i_hi)
    base = np.arange(len(yb)) * k
    idx = np.column_stack([base + first, base + second]).ravel()
    idx = np.concatenate([[0], idx, np.arange(m, n), [n - 1]])
    idx = np.unique(idx)
    return t[idx], y[idx]


def _plot(ax, t, y, **kw):
    ax.plot(*envelope(t, y), **kw)


def _save(fig, path):
    atomic_savefig(fig, path, dpi=100)


def _panels_figure():
    """The 1 x 2 figure of Figs. 3, 4, 6 and 7 with fixed margins (a constrained layout measures
    every artist before drawing: 0.1-0.2 s a figure, twice the drawing itself).
    """
    fig = Figure(figsize=(11, 4.2))
    fig.subplots_adjust(left=0.075, right=0.985, bottom=0.12, top=0.88, wspace=0.2)
    return fig, fig.subplots(1, 2)


def _lines(fig_axes, runs, panels):
    for i, (s, r) in enumerate(runs):
        st = _style(i, _label(s))
        for ax, (sig, _) in zip(fig_axes, panels, strict=True):
            _plot(ax, r.t, r[sig], label=_label(s), **st)
    for ax, (_, yl) in zip(fig_axes, panels, strict=True):
        ax.set_ylabel(yl)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("t [s]")


def _two_panels(out, name, runs, panels, title, legend_ax=0, yscale=None, extra=None):
    """A 1x2 figure of signals of every run, overlaid; returns the file name."""
    fig, axes = _panels_figure()
    _lines(axes, runs, panels)
    if extra is not None:
        extra(axes)
    if yscale is not None:
        for ax in axes:
            ax.set_yscale(yscale, linthresh=0.1)
    axes[legend_ax].legend(fontsize=7)
    fig.suptitle(title)
    _save(fig, os.path.join(out, name))
    return name


def write_figures(out, summaries) -> list:
    """Write Figs. 3-7 for every controller; returns the file names."""
    names = []
    by_ctrl: dict = {}
    for s in summaries:
        if "path" in s:
            by_ctrl.setdefault(s["controller"], []).append((s, load_result(s["path"])))
    for ctrl, runs in by_ctrl.items():
        # Fig 3: hub angle and rate
        theta_d = runs[0][1].theta_d
        names.append(
            _two_panels(
                out,
                f"fig3_{ctrl}.png",
                runs,
                [("theta", "hub angle θ [rad]"), ("theta_t", "hub rate θ_t [rad/s]")],
                f"Fig. 3 — {ctrl}: hub angle tracking",
                extra=lambda axes, theta_d=theta_d: axes[0].axhline(theta_d, color="0.5", ls=":", lw=1.5, label="θ_d"),
            )
        )
        # Fig 4: disturbances and their estimates
        fig, axes = _panels_figure()
        r0 = runs[0][1]
        for ax, (sig, hat, yl) in zip(
            axes,
            [("p1", "p1_hat", "hub disturbance p1 [N·m]"), ("p2", "p2_hat", "tip disturbance p2 [N]")],
            strict=True,
        ):
            _plot(ax, r0.t, r0[sig], color="k", lw=2.5, label=f"{sig} (applied)")
            for i, (s, r) in enumerate(runs):
                if hat in r:
                    _plot(ax, r.t, r[hat], label=f"{hat} on {_label(s)}", **{**_style(i, _label(s)), "lw": 1.1})
            ax.set_ylabel(yl)
            ax.set_xlabel("t [s]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        note = "" if "p1_hat" in r0 else " (this law has no disturbance estimate)"
        fig.suptitle(f"Fig. 4 — {ctrl}: disturbances and RBF estimates{note}")
        names.append(f"fig4_{ctrl}.png")
        _save(fig, os.path.join(out, names[-1]))
        # Fig 5: deformation surfaces
        shaped = [(s, r) for s, r in runs if np.isfinite(r.field_y).all()][:6]
        rows, cols = (1, max(1, len(shaped))) if len(shaped) <= 3 else (2, 3)  # a panel per run
        # fixed margins: a constrained layout of 3-D axes took 0.4 s
        fig = Figure(figsize=(5 * cols, 4.6 if rows == 1 else 8.5))
        fig.subplots_adjust(left=0.0, right=0.97, bottom=0.05, top=0.86 if rows == 1 else 0.92, wspace=0.05, hspace=0.1)
        for k, (s, r) in enumerate(shaped):
            ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
            step = max(1, len(r.t_frames) // 100)
            T, X = np.meshgrid(r.t_frames[::step], r.field_x)
            Y = r.field_y[::step].T
            ax.plot_surface(X, T, Y, cmap="viridis", rstride=2, cstride=1, linewidth=0, antialiased=True)
            ax.set_xlabel("x [m]")
            ax.set_ylabel("t [s]")
            ax.set_zlabel("y [m]")
            ax.set_title(_label(s), fontsize=9)
            ax.view_init(elev=28, azim=-55)
        fig.suptitle(f"Fig. 5 — {ctrl}: deformation y(x, t)")
        names.append(f"fig5_{ctrl}.png")
        _save(fig, os.path.join(out, names[-1]))
        # Fig 6: deformation rate at the tip; Fig 7: control inputs
        names.append(
            _two_panels(
                out,
                f"fig6_{ctrl}.png",
                runs,
                [("yL_t", "deformation rate y_t(L) [m/s]"), ("yL", "tip deflection y(L) [m]")],
                f"Fig. 6 — {ctrl}: tip deformation rate and deflection",
            )
        )
        names.append(
            _two_panels(
                out,
                f"fig7_{ctrl}.png",
                runs,
                [("tau", "hub torque τ [N·m]"), ("F", "tip force F (the paper's M) [N]")],
                f"Fig. 7 — {ctrl}: control inputs (symlog axes)",
                yscale="symlog",
            )
        )
    return names
