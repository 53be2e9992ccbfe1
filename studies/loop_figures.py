r"""The sampled loop in simulation (docs/simulation.md §7): delayed runs against the PDE's delayed
roots, and a map of the sample time T against the loop delay h.

Writes, into ``out``:

* ``delay_runs.png``: BoundaryPD without the m·l_xxxt(L) term (``BoundaryPD/no-m``) at
  c = 1e-4 s with a continuous delay (``Loop(delay=h)``: sampled at the output step dt) at
  h = 0.8 and 1.2 times the PDE's delay margin, on ``fem:40`` and on the paper's FD grid
  ``fd:100/node``: |l_xxx(L)| against t (log), its per-period peaks and the fitted envelope, the
  PDE's predicted growth rate (the real part of the rightmost oscillatory root of
  ``PDEModel.closed_loop_poles(law, delay=h)``), the model's own delayed root (Newton on
  det(I - e^{-sh} L(s)) of the model's loop transfer, started at the PDE's root) and the measured
  one (slope of log peaks of l_xxx(L) with a one-period moving mean removed, t > 0.3 s);
* ``loop_map.png``: T (log) against h for BoundaryPD/no-m and BoundaryPDRBF on ``fem:8`` at
  c = 1e-4 s and 1e-3 s, every cell a 3 s run with ``Loop(sample_time=T, delay=h,
  rate_estimate="difference:0.002", quantization={"theta": encoder(20000)})``, coloured by the
  peak |y(L)| of a stable run and hatched where it diverged (``SimulationDiverged``) or its
  |l_xxx(L)| envelope still grows over the second half of the run; the PDE's delay margin drawn
  where it is finite and positive, ``flexmodal.analysis.converged_sample_time`` (exact rates, no
  encoder) marked at h = 0; a dot where the exact ZOH lifting of the linearized loop on the same
  model (``analysis.sampled_poles(model, law, T, delay=h)``: exact rates, BoundaryPDRBF's shear
  differenced without a filter, no encoder) is stable; where the run and the lifting disagree, the
  run again with the lifting's rates and no encoder (for BoundaryPD/no-m the lifting's own loop);
* ``report.md``: the numbers above in sentences and tables;
* ``loop_figures.json``: every number above.

``--quick`` (tests/test_study_loop_figures.py): fem:16 and fd:40/node, 1 s runs at dt = 5e-5 s; a
3×3 map on fem:4 at c = 1e-4 s only, 1.5 s runs.

    python studies/loop_figures.py --out results/loop_figures --workers 2
    python studies/loop_figures.py --quick
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import re
import time
from pathlib import Path

import numpy as np
from matplotlib import cm, colormaps, colors
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

import flexmodal as fm
from flexmodal.analysis import converged_sample_time, max_sample_time, sampled_poles
from flexmodal.analysis.delay import loop_of
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF
from flexmodal.io import atomic_savefig, check_out_dir, write_json, write_text
from flexmodal.loop import encoder
from flexmodal.sweep import run_sweep

#: BoundaryPD without m·l_xxxt(L): a finite PDE delay margin once c > 0
NO_M = "BoundaryPD/no-m"
#: the proposed law (BoundaryPD with the RBF compensator); it reads l_xxxt(L)
RBF = "BoundaryPDRBF"
#: c [s] of the delayed runs
C_DELAY = 1e-4
#: the delays of the runs, as multiples of the PDE's delay margin
DELAY_FACTORS = (0.8, 1.2)
#: box of PDEModel.closed_loop_poles
BOX = (-300.0, 3000.0)
#: the envelope's slope is fitted after this time [s]
T_FIT = 0.3
#: the map's rate estimate and encoder
RATE_ESTIMATE = "difference:0.002"
ENCODER_COUNTS = 20000
#: the map's largest output step [s] (the output step is T/k, commensurate with T)
MAP_DT_MAX = 1e-3
#: a run that did not diverge but whose |l_xxx(L)| envelope grows faster than this over the
#: second half of the run [1/s] counts as unstable ("growing")
GROWTH_TOL = 0.05
#: sample times of the lifting's scan at h = 0 (log-spaced over the map's range)
N_SCAN = 150
#: face colour of a cell whose envelope still grows
GROWING_FC = "#f2c9a8"
#: the legend of the lifting's dots
LIFT_LABEL = "exact ZOH lifting (sampled_poles: exact rates, no encoder) stable"
#: the legend of the converged_sample_time marker
CONV_LABEL = "converged_sample_time (h = 0, exact rates, no encoder)"
#: reference: the first oscillatory root's |Im s| must exceed this fraction of |s|
OSC_FRACTION = 1e-6


def laws() -> dict:
    """The map's laws by label (module-level, so that the spawn pool can rebuild them)."""
    return {NO_M: BoundaryPD(tip_rate_term=False), RBF: BoundaryPDRBF()}


def _tip_rate(label: str) -> str:
    """How ``max_sample_time`` takes l_xxxt(L) on a fem:N model for the law (a force-balance
    shear has no measured rate; BoundaryPD/no-m does not read it).
    """
    return "difference" if label == RBF else "measured"


def _setup(quick: bool) -> dict:
    if quick:
        return {
            "delay_models": (("fem:16", 5e-5), ("fd:40/node", 5e-5)),
            "delay_t_final": 1.0,
            "map_spec": "fem:4",
            "map_c": (1e-4,),
            "T_grid": tuple(float(x) for x in np.geomspace(0.5e-3, 10e-3, 3)),
            "h_grid": (0.0, 3e-3, 6e-3),
            "map_t_final": 1.5,
            "conv_sizes": (4, 8),
        }
    return {
        "delay_models": (("fem:40", 2e-5), ("fd:100/node", 2e-5)),
        "delay_t_final": 1.5,
        "map_spec": "fem:8",
        "map_c": (1e-4, 1e-3),
        "T_grid": tuple(float(f"{x:.3g}") for x in np.geomspace(0.5e-3, 10e-3, 14)),
        "h_grid": tuple(round(0.5e-3 * k, 12) for k in range(13)),  # 0, 0.5, ..., 6 ms
        "map_t_final": 3.0,
        # fem:40 costs 95-160 s a value; fem:16 is avoided: at c = 1e-4 s the ZOH loop is unstable for T
        # in about 2.93-3.1 ms and stable again to 3.56 ms, and max_sample_time's 1.25x scan steps over the gap there
        "conv_sizes": (5, 10, 20),
    }


# ---------------------------------------------------------------------------------------------
# measurements


def _diverged_time(exc: Exception) -> float:
    """The time in a SimulationDiverged message ("... diverged at t = 1.23 s ..."), or NaN."""
    m = re.search(r"diverged at t = ([-+0-9.eE]+) s", str(exc))
    return float(m.group(1)) if m else math.nan


def oscillation_growth(t, y, omega: float, t0: float = T_FIT) -> dict:
    """Growth rate [1/s] of the oscillation near ``omega`` in y after t0.

    A one-period moving mean is removed (it takes out the slow hub motion), then the largest |y|
    of each period-long window after t0 is located; the rate is the least-squares slope of the log
    of those peaks against their times.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    dt = t[1] - t[0]
    w = max(3, round(2 * np.pi / omega / dt))
    yy = y - np.convolve(y, np.ones(w) / w, mode="same")
    yy[: w // 2 + 1] = yy[len(yy) - w // 2 - 1 :] = np.nan  # the moving mean is partial there
    start = int(np.searchsorted(t, t0))
    idx = np.arange(max(start, w // 2 + 1), len(t) - w - w // 2 - 1, w)
    if idx.size < 3:
        raise ValueError(f"too few periods after t = {t0} s to fit an envelope")
    k = np.array([i + int(np.argmax(np.abs(yy[i : i + w]))) for i in idx])
    peaks = np.abs(yy[k])
    slope, icpt = np.polyfit(t[k], np.log(peaks), 1)
    return {"rate": float(slope), "intercept": float(icpt), "t_peaks": t[k], "peaks": peaks, "osc": yy}


def envelope_slope(t, y, t0: float, window: float) -> float:
    """Slope [1/s] of log max|y| over windows of ``window`` seconds after t0 (NaN if y is 0)."""
    t, y = np.asarray(t, dtype=float), np.abs(np.asarray(y, dtype=float))
    edges = np.arange(t0, t[-1] + 1e-12, window)
    tp, pk = [], []
    for a, b in itertools.pairwise(edges):
        sel = (t >= a) & (t < b)
        if sel.any() and y[sel].max() > 0:
            j = int(np.argmax(y[sel]))
            tp.append(t[sel][j])
            pk.append(y[sel][j])
    if len(pk) < 3:
        return math.nan
    return float(np.polyfit(tp, np.log(pk), 1)[0])


def model_delayed_root(spec: str, p, law, h: float, s0: complex, theta_d: float = 0.5) -> complex:
    r"""The root of :math:`\det(I - e^{-sh}L(s)) = 0` of the ODE model ``spec`` nearest ``s0``
    (Newton's method, :math:`d\det M/ds = \det M\,\mathrm{tr}(M^{-1}M')`), L = K G from
    ``flexmodal.analysis.delay.loop_of``.
    """
    lp = loop_of(fm.build_model(spec, p), law, theta_d)
    s = complex(s0)
    for _ in range(60):
        L, dL = lp.transfer(np.array([s]), derivative=True)
        e = np.exp(-s * h)
        M = np.eye(2) - e * L[0]
        dM = h * e * L[0] - e * dL[0]
        step = 1.0 / np.trace(np.linalg.solve(M, dM))
        s -= step
        if abs(step) <= 1e-11 * abs(s):
            return s
    raise RuntimeError(f"Newton's method on {spec}'s delayed loop did not converge from {s0}")


def rightmost_oscillatory(roots) -> complex:
    """The oscillatory root (|Im s| > OSC_FRACTION |s|) with the largest real part, Im s > 0."""
    z = np.asarray(roots, dtype=complex)
    osc = z[np.abs(z.imag) > OSC_FRACTION * np.abs(z)]
    if osc.size == 0:
        raise ValueError("no oscillatory root in the box")
    best = osc[np.argmax(osc.real)]
    return complex(best.real, abs(best.imag))


# ---------------------------------------------------------------------------------------------
# the points (module-level so that the spawn pool can pickle them)


def _kv(c: float):
    return fm.PAPER.with_(kelvin_voigt=c)


def _margin(c: float, label: str) -> dict:
    m = fm.pde_model(_kv(c)).delay_margin(laws()[label])
    return {"delay": float(m.delay), "omega": float(m.omega), "mechanism": m.mechanism}


def _lifting_rates(label: str) -> str:
    """The Loop rate estimate closest to the exact ZOH lifting's (``sampled_poles``) rates: exact for
    BoundaryPD/no-m (the same loop), unfiltered differences for BoundaryPDRBF (the lifting differences
    only the shear; a Loop differences every rate).
    """
    return "difference" if label == RBF else "exact"


def _run_cell(c, label, spec, T, h, t_nominal, rate_estimate, quantize) -> dict:
    """A sampled run of about ``t_nominal`` seconds (a whole number of samples), classified."""
    n_samples = math.ceil(t_nominal / T - 1e-9)
    per = math.ceil(T / MAP_DT_MAX - 1e-9)
    dt, t_final = T / per, n_samples * T
    q = {"theta": encoder(ENCODER_COUNTS)} if quantize else None
    loop = fm.Loop(sample_time=T, delay=h, rate_estimate=rate_estimate, quantization=q)
    out = {"t_final": t_final, "dt": dt}
    try:
        r = fm.simulate(fm.build_model(spec, _kv(c)), laws()[label], t_final, dt=dt, theta_d=0.5, loop=loop)
    except fm.SimulationDiverged as exc:
        out.update(status="diverged", t_diverged=_diverged_time(exc), peak_yL=math.nan, slope=math.nan)
        out["message"] = str(exc)
        return out
    t, s = r.t, r.signals["lxxx_L"]
    slope = envelope_slope(t, s, 0.5 * t_final, max(0.05, 10 * T))
    growing = math.isfinite(slope) and slope > GROWTH_TOL
    out.update(
        status="growing" if growing else "stable",
        t_diverged=math.nan,
        peak_yL=float(np.abs(r.signals["yL"]).max()),
        peak_lxxx=float(np.abs(s).max()),
        final_lxxx=float(np.abs(s[t >= 0.9 * t_final]).max()),
        slope=slope,
    )
    return out


def _cell(c, label, spec, T, h, t_nominal) -> dict:
    """One map cell: the run with the map's loop; the exact ZOH lifting's verdict (exact rates, no
    encoder); where they differ, the run again with the lifting's rates and no encoder.
    """
    out = {"c": c, "law": label, "spec": spec, "T": T, "h": h}
    out.update(_run_cell(c, label, spec, T, h, t_nominal, RATE_ESTIMATE, True))
    sp = sampled_poles(fm.build_model(spec, _kv(c)), laws()[label], T, delay=h, tip_rate=_tip_rate(label))
    out["lifting_stable"] = bool(sp.stable and sp.decided)
    out["lifting_max_modulus"] = float(sp.max_modulus)
    if out["lifting_stable"] != (out["status"] == "stable"):
        chk = _run_cell(c, label, spec, T, h, t_nominal, _lifting_rates(label), False)
        out["check_status"] = chk["status"]
        out["check_rate_estimate"] = _lifting_rates(label)
    return out


def _windows(Ts, flags) -> list:
    """Maximal runs of True in flags as [first T, last T] pairs."""
    out, start = [], None
    for k, f in enumerate(flags):
        if f and start is None:
            start = k
        if not f and start is not None:
            out.append([Ts[start], Ts[k - 1]])
            start = None
    if start is not None:
        out.append([Ts[start], Ts[-1]])
    return out


def _task(point):
    """("margin", c, law), ("roots", c, law, h), ("delay", spec, dt, t_final, c, h),
    ("conv", c, law, sizes), ("limit", c, law, spec) or ("cell", c, law, spec, T, h, t).
    """
    kind = point[0]
    t0 = time.perf_counter()
    if kind == "margin":
        _, c, label = point
        out = _margin(c, label)
    elif kind == "roots":
        _, c, label, h = point
        z = fm.pde_model(_kv(c)).closed_loop_poles(laws()[label], delay=h, box=BOX)
        z = np.asarray(z, dtype=complex)
        top = rightmost_oscillatory(z)
        out = {"h": h, "root": [top.real, top.imag], "max_real": float(z.real.max()), "n_in_box": int(z.size)}
    elif kind == "delay":
        _, spec, dt, t_final, c, h = point
        out = {"spec": spec, "dt": dt, "t_final": t_final, "h": h}
        try:
            r = fm.simulate(
                fm.build_model(spec, _kv(c)), laws()[NO_M], t_final, dt=dt, theta_d=0.5, loop=fm.Loop(delay=h)
            )
            out.update(
                status="ran",
                t_diverged=math.nan,
                sample_time_used=r.meta.get("sample_time_used"),
                t=r.t,
                lxxx_L=r.signals["lxxx_L"],
                yL=r.signals["yL"],
            )
        except fm.SimulationDiverged as exc:
            out.update(status="unstable", t_diverged=_diverged_time(exc), message=str(exc))
    elif kind == "conv":
        _, c, label, sizes = point
        r = converged_sample_time(_kv(c), laws()[label], sizes=sizes, tip_rate=_tip_rate(label))
        out = {"limit": r.limit, "converged": r.converged, "values": r.values, "specs": r.specs, "note": r.note}
    elif kind == "limit":
        _, c, label, spec, T_lo, T_hi = point
        model, law, tr = fm.build_model(spec, _kv(c)), laws()[label], _tip_rate(label)
        Ts = np.geomspace(T_lo, T_hi, N_SCAN)
        flags = []
        for T in Ts:
            sp = sampled_poles(model, law, float(T), tip_rate=tr)
            flags.append(bool(sp.stable and sp.decided))
        out = {
            "spec": spec,
            "limit": float(max_sample_time(model, law, tip_rate=tr)),
            "scan_T": [float(T_lo), float(T_hi), N_SCAN],
            "stable_windows_h0": _windows([float(T) for T in Ts], flags),
        }
    elif kind == "cell":
        out = _cell(*point[1:])
    else:  # pragma: no cover
        raise ValueError(f"unknown point {point!r}")
    out["seconds"] = time.perf_counter() - t0
    return out


def _cost(point) -> float:
    """Rough cost [s] of a point, for the submission order (slowest first)."""
    kind = point[0]
    if kind == "conv":
        return 60.0 if point[2] == NO_M and max(point[3]) > 10 else 4.0
    if kind == "delay":
        return 15.0 * point[3] / 1.5 * (2e-5 / point[2])
    if kind in ("margin", "roots"):
        return 3.0
    if kind == "cell":
        return 0.2 * min(1.0, 2e-3 / point[4]) if point[2] == NO_M else 0.05
    return 6.0  # the lifting's scan


# ---------------------------------------------------------------------------------------------
# analysis of the results


def _ms(x) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{1e3 * x:.4g} ms"


def _pct(a: float, b: float) -> str:
    return f"{100 * (a - b) / abs(b):+.1f} %"


def map_facts(cells: list, T_grid, h_grid) -> dict:
    """Per (c, law): the stable cells, the largest stable T at h = 0, the largest stable h at the
    smallest T, whether each row's stable T form one interval starting at the smallest T.
    """
    out = {}
    for key in sorted({(r["c"], r["law"]) for r in cells}, key=lambda k: (k[0], k[1] != NO_M)):
        grid = {(r["T"], r["h"]): r for r in cells if (r["c"], r["law"]) == key}
        stable = {k for k, r in grid.items() if r["status"] == "stable"}
        rows = {}
        for h in h_grid:
            st = [T for T in T_grid if (T, h) in stable]
            flags = [(T, h) in stable for T in T_grid]
            # one interval starting at the smallest T: True... then False...
            first_false = flags.index(False) if False in flags else len(flags)
            rows[h] = {"stable_T": st, "interval_from_smallest": not any(flags[first_false:])}
        h0 = rows[h_grid[0]]["stable_T"]
        T0 = T_grid[0]
        h_at_T0 = [h for h in h_grid if (T0, h) in stable]
        run = 0  # contiguous from h = 0 at the smallest T
        for h in h_grid:
            if (T0, h) not in stable:
                break
            run += 1
        out[key] = {
            "c": key[0],
            "law": key[1],
            "n_cells": len(grid),
            "n_stable": len(stable),
            "n_diverged": sum(r["status"] == "diverged" for r in grid.values()),
            "n_growing": sum(r["status"] == "growing" for r in grid.values()),
            "n_unclassified": sum(r["status"] not in ("stable", "diverged", "growing") for r in grid.values()),
            "largest_stable_T_h0": max(h0) if h0 else 0.0,
            "first_unstable_T_h0": next((T for T in T_grid if (T, h_grid[0]) not in stable), math.nan),
            "h_stable_at_smallest_T": h_at_T0,
            "largest_stable_h_smallest_T": h_grid[run - 1] if run else math.nan,
            "first_unstable_h_smallest_T": h_grid[run] if run < len(h_grid) else math.nan,
            "largest_stable_h_any_T": max((h for (_, h) in stable), default=math.nan),
            "rows_not_interval": [h for h in h_grid if not rows[h]["interval_from_smallest"]],
            "stable_T_by_h": {h: rows[h]["stable_T"] for h in h_grid},
            "n_lifting_stable": sum(r["lifting_stable"] for r in grid.values()),
            "n_lifting_agree": sum(r["lifting_stable"] == (r["status"] == "stable") for r in grid.values()),
            "n_map_only": sum(r["status"] == "stable" and not r["lifting_stable"] for r in grid.values()),
            "n_lifting_only": sum(r["status"] != "stable" and r["lifting_stable"] for r in grid.values()),
            "n_check_agree": sum(
                (r["check_status"] == "stable") == r["lifting_stable"] for r in grid.values() if "check_status" in r
            ),
        }
    return out


# ---------------------------------------------------------------------------------------------
# figures


def delay_figure(runs: list, margin: dict, models, factors, c: float):
    """The oscillation in l_xxx(L) against t (log), two columns (models), both delays in each."""
    fig = Figure(figsize=(13.5, 5.8))
    axes = np.atleast_1d(fig.subplots(1, len(models), sharey=True))
    colours = {factors[0]: "C0", factors[-1]: "C3"}
    lo, hi = math.inf, 0.0
    for ax, (spec, dt) in zip(axes, models, strict=True):
        lines = []
        for f in factors:
            r = next(x for x in runs if x["spec"] == spec and x["factor"] == f)
            col = colours[f]
            lab = f"h = {f:g}·h_m = {_ms(r['h'])}"
            if r["status"] != "ran":
                ax.plot([], [], color=col, label=f"{lab}: diverged at t = {r['t_diverged']:.3g} s")
                lines.append(f"h = {f:g}·h_m: diverged at t = {r['t_diverged']:.3g} s")
                continue
            t, yy = r["t"], np.abs(r["osc"])
            ok = np.isfinite(yy) & (yy > 0)
            ax.semilogy(t[ok], yy[ok], color=col, lw=0.4, alpha=0.45)
            ax.semilogy(r["t_peaks"], r["peaks"], "o", color=col, ms=3, label=f"{lab}: per-period peaks")
            tt = np.array([T_FIT, t[-1]])
            ax.semilogy(tt, np.exp(r["intercept"] + r["measured"] * tt), "--", color="k", lw=1.2)
            lo, hi = min(lo, float(r["peaks"].min())), max(hi, float(r["peaks"].max()))
            w = len(spec) + 20
            lines.append(
                f"h = {f:g}·h_m:\n"
                f"  {'measured':<{w}}{r['measured']:+7.3g} 1/s\n"
                f"  {'PDE root':<{w}}{r['pde_rate']:+7.3g} 1/s  (measured {_pct(r['measured'], r['pde_rate'])})\n"
                f"  {spec + ' root at h + dt/2':<{w}}{r['model_rate_dt']:+7.3g} 1/s  "
                f"(measured {_pct(r['measured'], r['model_rate_dt'])})"
            )
        ax.axvline(T_FIT, color="0.5", lw=0.8, ls=":")
        ax.text(T_FIT, 0.03, " fit from here", transform=ax.get_xaxis_transform(), fontsize=8, color="0.35")
        ax.text(
            0.02,
            0.98,
            "\n".join(lines),
            transform=ax.transAxes,
            va="top",
            ha="left",
            fontsize=8.5,
            family="monospace",
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.7", "alpha": 0.92},
        )
        ax.set_title(f"{spec}: Loop(delay=h), the law sampled at dt = {dt:g} s", fontsize=10)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="lower right", fontsize=8.5)
        ax.set_xlim(0, None)
    if hi > 0:
        axes[0].set_ylim(lo / 30, hi * 1e3)  # room for the text box above the growing run
    axes[0].set_ylabel("|l_xxx(L) − its one-period moving mean|")
    fig.suptitle(
        f"{NO_M}, c = {c:g} s, PDE delay margin h_m = {_ms(margin['delay'])} (crossing at {margin['omega']:.4g} "
        "rad/s): the delayed loop's oscillation, dashed = fitted envelope",
        fontsize=11,
    )
    fig.tight_layout()
    return fig


def _edges_log(x):
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return np.array([x[0] / 1.5, x[0] * 1.5])
    mid = np.sqrt(x[1:] * x[:-1])
    return np.concatenate([[x[0] ** 2 / mid[0]], mid, [x[-1] ** 2 / mid[-1]]])


def _edges_lin(x):
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return np.array([x[0] - 0.5e-3, x[0] + 0.5e-3])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])


def map_figure(cells, T_grid, h_grid, map_c, margins, conv, facts, spec):
    """T (log, ms) against h (ms): rows c, columns the laws; each cell centred on its (T, h)."""
    labels = (NO_M, RBF)
    nr = len(map_c)
    fig = Figure(figsize=(13.5, 4.7 * nr + 1.0))
    axes = fig.subplots(nr, 2, squeeze=False)
    xe, ye = 1e3 * _edges_log(T_grid), 1e3 * _edges_lin(h_grid)
    peaks = [1e3 * r["peak_yL"] for r in cells if r["status"] == "stable"]
    lo, hi = (min(peaks), max(peaks)) if peaks else (0.0, 1.0)
    if hi <= lo * (1 + 1e-6):
        lo, hi = 0.98 * lo, 1.02 * hi
    norm, cmap = colors.Normalize(lo, hi), colormaps["viridis"]
    for i, c in enumerate(map_c):
        for j, label in enumerate(labels):
            ax = axes[i, j]
            grid = {(r["T"], r["h"]): r for r in cells if r["c"] == c and r["law"] == label}
            for a, T in enumerate(T_grid):
                for b, h in enumerate(h_grid):
                    r = grid[(T, h)]
                    xy, w, ht = (xe[a], ye[b]), xe[a + 1] - xe[a], ye[b + 1] - ye[b]
                    if r["status"] == "stable":
                        ax.add_patch(Rectangle(xy, w, ht, fc=cmap(norm(1e3 * r["peak_yL"])), ec="white", lw=0.8))
                    else:
                        fc, hatch = ("0.85", "xx") if r["status"] == "diverged" else (GROWING_FC, "////")
                        ax.add_patch(Rectangle(xy, w, ht, fc=fc, ec="0.55", lw=0.4, hatch=hatch))
                    if r["lifting_stable"]:
                        ax.plot([1e3 * T], [1e3 * h], "o", ms=3.2, color="k", zorder=4)
            m = margins[(c, label)]
            if 0 < m["delay"] < math.inf:
                ax.axhline(1e3 * m["delay"], color="crimson", lw=2.2, ls="--")
                ax.text(
                    xe[-1],
                    1e3 * m["delay"],
                    f"PDE delay margin {_ms(m['delay'])} ",
                    color="crimson",
                    ha="right",
                    va="bottom",
                    fontsize=9,
                    fontweight="bold",
                    bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 1},
                )
            else:
                ax.text(
                    0.98,
                    0.97,
                    f"PDE delay margin {_ms(m['delay'])}: no line",
                    transform=ax.transAxes,
                    ha="right",
                    va="top",
                    color="crimson",
                    fontsize=9,
                    fontweight="bold",
                    bbox={"fc": "white", "ec": "none", "alpha": 0.85, "pad": 1},
                )
            cv = conv[(c, label)]
            conv_note = ""
            if 0 < cv["limit"] < math.inf:
                ax.plot([1e3 * cv["limit"]], [ye[0]], marker="^", ms=14, color="darkorange", mec="k", clip_on=False)
                conv_note = f"\nconverged_sample_time {_ms(cv['limit'])} (▲)"
            elif cv["limit"] == 0.0:
                conv_note = "\nconverged_sample_time 0"
            f = facts[(c, label)]
            if f["n_stable"] == 0:
                ax.text(
                    0.5,
                    0.55,
                    "no stable cell",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    fontsize=14,
                    fontweight="bold",
                    bbox={"fc": "white", "ec": "0.4", "alpha": 0.9},
                )
            ax.set_xscale("log")
            ax.set_xlim(xe[0], xe[-1])
            ax.set_ylim(ye[0], ye[-1])
            ax.minorticks_off()
            ax.set_xticks(1e3 * np.asarray(T_grid))
            ax.set_xticklabels([f"{1e3 * T:.2g}" for T in T_grid], fontsize=8)
            ax.set_yticks(1e3 * np.asarray(h_grid))
            ax.set_yticklabels([f"{1e3 * h:g}" for h in h_grid], fontsize=8)
            ax.set_xlabel("sample time T [ms] (cell centres)")
            ax.set_ylabel("loop delay h [ms]")
            ax.set_title(
                f"{label}, c = {c:g} s: {f['n_stable']} of {f['n_cells']} cells stable{conv_note}", fontsize=10
            )
    height = 4.7 * nr + 1.4
    fig.set_size_inches(13.5, height)
    fig.subplots_adjust(left=0.06, right=0.87, bottom=1.2 / height, top=1 - 0.95 / height)
    fig.subplots_adjust(hspace=0.32, wspace=0.16)
    cax = fig.add_axes((0.89, 0.25, 0.015, 0.5))
    cb = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax)
    cb.set_label("stable run: peak |y(L)| [mm]")
    handles = [
        Patch(fc="0.85", ec="0.55", hatch="xx", label="diverged (SimulationDiverged)"),
        Patch(fc=GROWING_FC, ec="0.55", hatch="////", label=f"|l_xxx(L)| envelope growing (> {GROWTH_TOL:g} 1/s)"),
        Line2D([], [], ls="none", marker="o", ms=4, color="k", label=LIFT_LABEL),
        Line2D([], [], ls="none", marker="^", ms=10, color="darkorange", mec="k", label=CONV_LABEL),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=9, frameon=False, bbox_to_anchor=(0.47, 0.0))
    fig.suptitle(
        f"Loop map on {spec}: Loop(sample_time=T, delay=h, rate_estimate={RATE_ESTIMATE!r}), "
        f"θ read through an encoder of {ENCODER_COUNTS} counts",
        fontsize=11,
        y=1 - 0.25 / height,
    )
    return fig


# ---------------------------------------------------------------------------------------------
# the report


def _T_list(ts) -> str:
    return ", ".join(f"{1e3 * T:.3g}" for T in ts) if ts else "none"


def _map_table(cells, c, label, T_grid, h_grid) -> list:
    grid = {(r["T"], r["h"]): r for r in cells if r["c"] == c and r["law"] == label}
    md = ["| h [ms] \\ T [ms] | " + " | ".join(f"{1e3 * T:.3g}" for T in T_grid) + " |"]
    md.append("|---|" + "---|" * len(T_grid))
    for h in h_grid:
        row = []
        for T in T_grid:
            r = grid[(T, h)]
            if r["status"] == "stable":
                row.append(f"{1e3 * r['peak_yL']:.3g}")
            elif r["status"] == "diverged":
                row.append(f"× {r['t_diverged']:.2g} s" if math.isfinite(r["t_diverged"]) else "×")
            else:
                row.append(f"↑ {r['slope']:.2g}/s")
        md.append(f"| {1e3 * h:g} | " + " | ".join(row) + " |")
    return md


def _run_time(r) -> str:
    return f"{r['spec']} h/h_m = {r['factor']:g}: {r['seconds']:.1f} s"


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _delay_section(res: dict) -> list:
    c_d, m = res["c_delay"], res["delay_margin"]
    md = ["## Delayed runs against the PDE's delayed roots", "", "![delayed runs](delay_runs.png)", ""]
    md.append(
        f"{NO_M} at c = {c_d:g} s; PDE delay margin h_m = {_ms(m['delay'])} (crossing at {m['omega']:.4g} rad/s). "
        "`Loop(delay=h)` without a sample time runs the law sampled at the output step dt. Measured: the slope "
        f"of the log of the per-period peaks of l_xxx(L) with a one-period moving mean removed, t > {T_FIT:g} s. "
        "PDE: the real part of the rightmost oscillatory root of the delayed PDE loop. Model: the same root of "
        "the ODE model's own delayed loop (Newton on det(I − e^(−sh) L(s)) from the PDE's root), at h and at "
        "h + dt/2 (a hold at dt delays by dt/2 on average)."
    )
    md.append("")
    md.append(
        "| model | dt [s] | h/h_m | h [ms] | PDE root [1/s] | model root [1/s] | model at h + dt/2 | measured [1/s] "
        "| vs PDE | vs model at h + dt/2 | run [s] |"
    )
    md.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in res["delay_runs"]:
        pde = f"{r['pde_rate']:.4g} ± {r['pde_omega']:.5g}i"
        if r["status"] != "ran":
            md.append(
                f"| {r['spec']} | {r['dt']:g} | {r['factor']:g} | {1e3 * r['h']:.4g} | {pde} | – | – | diverged at "
                f"t = {r['t_diverged']:.3g} s | – | – | {r['seconds']:.1f} |"
            )
            continue
        md.append(
            f"| {r['spec']} | {r['dt']:g} | {r['factor']:g} | {1e3 * r['h']:.4g} | {pde} | {r['model_rate']:.4g} ± "
            f"{r['model_omega']:.5g}i | {r['model_rate_dt']:.4g} | {r['measured']:.4g} | "
            f"{_pct(r['measured'], r['pde_rate'])} | {_pct(r['measured'], r['model_rate_dt'])} | {r['seconds']:.1f} |"
        )
    md.append("")
    ran = [r for r in res["delay_runs"] if r["status"] == "ran"]
    bad = [r for r in res["delay_runs"] if r["status"] != "ran"]
    signs = all((r["measured"] > 0) == (r["factor"] > 1) for r in ran)
    md.append(
        f"- {len(ran)} of {len(res['delay_runs'])} runs ran to the end"
        + (f" ({', '.join(r['spec'] for r in bad)} diverged)" if bad else "")
        + "; "
        + (
            "every one grows above the margin and decays below it."
            if signs
            else "NOT every one grows above the margin and decays below it."
        )
    )
    for spec, _ in res["delay_models"]:
        rs = [r for r in ran if r["spec"] == spec]
        if not rs:
            continue
        e_pde = max(_rel(r["measured"], r["pde_rate"]) for r in rs)
        e_dt = max(_rel(r["measured"], r["model_rate_dt"]) for r in rs)
        e_m2p = max(_rel(r["model_rate"], r["pde_rate"]) for r in rs)
        line = (
            f"- {spec}: the measured rates are within {100 * e_pde:.3g} % of the PDE's and within {100 * e_dt:.3g} % "
            f"of the model's own delayed root at h + dt/2; the model's root at h is within {100 * e_m2p:.3g} % of the "
            "PDE's"
        )
        if e_m2p > 0.5 * e_pde and e_pde > 0.05:
            line += ": most of the difference from the PDE is the model's (its delayed root is off the PDE's)"
        md.append(line + ".")
    return md


def _mechanism(m: dict) -> str:
    """The first clause of a delay margin's mechanism ("finite-frequency crossing at omega = ...")."""
    return re.split(r"[:(]", m["mechanism"])[0].strip()


def _windows_text(windows) -> str:
    return ", ".join(f"{1e3 * a:.3g}–{1e3 * b:.3g} ms" for a, b in windows) if windows else "no T of the scan"


def _map_section(res: dict) -> list:
    T_grid, h_grid = res["T_grid"], res["h_grid"]
    md = ["## The loop map", "", "![loop map](loop_map.png)", ""]
    md.append(
        f"On {res['map_spec']}, each cell a run of {res['map_t_final']:g} s (a whole number of samples) with "
        f"`Loop(sample_time=T, delay=h, rate_estimate={RATE_ESTIMATE!r})` and θ read through "
        f"`encoder({ENCODER_COUNTS})` (quantization), θ_d = 0.5 rad. T = {_T_list(T_grid)} ms; h = "
        f"{_T_list(h_grid)} ms. A cell is stable if the run ends without `SimulationDiverged` and the envelope of "
        f"|l_xxx(L)| over its second half does not grow faster than {GROWTH_TOL:g} 1/s. In the tables: the peak "
        "|y(L)| [mm] of a stable run, × a divergence (at the time given), ↑ a growing envelope (its slope). "
        "Beside each run, the exact ZOH lifting of the linearized loop on the same model "
        "(`analysis.sampled_poles(model, law, T, delay=h)`: exact rates, the shear of BoundaryPDRBF differenced "
        "without a filter, no encoder; the dots of the figure)."
    )
    md.append("")
    for (c, label), f in res["map_facts"].items():
        cv, lim, mg = res["conv"][(c, label)], res["limit"][(c, label)], res["margins"][(c, label)]
        md += [f"### {label}, c = {c:g} s", ""]
        md += _map_table(res["cells"], c, label, T_grid, h_grid)
        md.append("")
        n_cls = f["n_stable"] + f["n_diverged"] + f["n_growing"]
        md.append(
            f"- {f['n_stable']} of {f['n_cells']} cells stable, {f['n_diverged']} diverged, {f['n_growing']} still "
            f"growing at the end ({n_cls} of {f['n_cells']} classified)."
        )
        md.append(
            f"- PDE delay margin {_ms(mg['delay'])} ({_mechanism(mg)}); converged_sample_time (h = 0, "
            f"exact rates, no encoder; {', '.join(cv['specs'])}) {_ms(cv['limit'])} "
            f"({'converged' if cv['converged'] else 'not converged'}); max_sample_time on {lim['spec']} "
            f"{_ms(lim['limit'])}; the lifting on {lim['spec']} at h = 0 is stable for "
            f"{_windows_text(lim['stable_windows_h0'])} ({lim['scan_T'][2]} log-spaced T from "
            f"{_ms(lim['scan_T'][0])} to {_ms(lim['scan_T'][1])})."
        )
        n_dis = f["n_cells"] - f["n_lifting_agree"]
        line = f"- The lifting agrees with the runs in {f['n_lifting_agree']} of {f['n_cells']} cells"
        if n_dis:
            line += (
                f"; of the other {n_dis}, {f['n_map_only']} stable only in the runs and {f['n_lifting_only']} "
                f"only in the lifting. Run again with rate_estimate={_lifting_rates(label)!r} and no encoder, "
                f"{f['n_check_agree']} of these {n_dis} agree with the lifting"
            )
            if f["n_check_agree"] == n_dis:
                line += ": the difference is the map's filtered rate estimate and encoder, not the simulation"
            elif label == RBF:
                line += (
                    " (a Loop differences every rate, the lifting only the shear, of the law linearized at rest: not "
                    "quite the same loop)"
                )
        md.append(line + ".")
        h0 = f["stable_T_by_h"][h_grid[0]]
        if not h0:
            line = "- At h = 0 no T of the grid is stable"
            if cv["limit"] == 0.0 and mg["delay"] == 0.0:
                line += ", as the sample-time limit and the delay margin of 0 say"
        else:
            fu = f["first_unstable_T_h0"]
            line = f"- At h = 0 the largest stable T of the grid is {_ms(f['largest_stable_T_h0'])}" + (
                f", the next one, {_ms(fu)}, is unstable" if math.isfinite(fu) else " (every T of the grid is stable)"
            )
            if 0 < cv["limit"] < math.inf:
                if f["largest_stable_T_h0"] <= cv["limit"] < (fu if math.isfinite(fu) else math.inf):
                    line += f": the step brackets the converged limit {_ms(cv['limit'])}, to the grid's resolution"
                elif math.isfinite(fu) and fu <= cv["limit"]:
                    line += f": below the converged limit {_ms(cv['limit'])} (exact rates, no encoder)"
                else:
                    line += f": above the converged limit {_ms(cv['limit'])} (exact rates, no encoder)"
                    wins = lim["stable_windows_h0"]
                    cell = next(
                        r
                        for r in res["cells"]
                        if (r["c"], r["law"], r["T"], r["h"]) == (c, label, f["largest_stable_T_h0"], h_grid[0])
                    )
                    if len(wins) > 1 and f["largest_stable_T_h0"] > wins[0][1]:
                        line += (
                            f"; that T is beyond the lifting's first stable interval (to {_ms(wins[0][1])}), and the "
                            "lifting at that cell is "
                            + (
                                "stable too: stability is lost and regained in T, and the grid steps over the gap"
                                if cell["lifting_stable"]
                                else "unstable"
                            )
                        )
                    elif not cell["lifting_stable"]:
                        line += (
                            "; the lifting (exact rates) is unstable there: the filtered differenced rates stabilize "
                            "this sample time"
                        )
        md.append(line + ".")
        hs, hu = f["largest_stable_h_smallest_T"], f["first_unstable_h_smallest_T"]
        if not f["h_stable_at_smallest_T"] or (T_grid[0], h_grid[0]) not in {
            (r["T"], r["h"]) for r in res["cells"] if (r["c"], r["law"]) == (c, label) and r["status"] == "stable"
        }:
            line = f"- At the smallest T, {_ms(T_grid[0])}, the loop is unstable at h = 0"
            if f["h_stable_at_smallest_T"]:
                line += f" but stable at h = {_T_list(f['h_stable_at_smallest_T'])} ms"
        else:
            span = "only at h = 0" if hs == h_grid[0] else f"for h = 0 to {_ms(hs)}"
            line = f"- At the smallest T, {_ms(T_grid[0])}, the loop is stable {span}" + (
                f" and unstable at {_ms(hu)}" if math.isfinite(hu) else " (every h of the grid)"
            )
            if 0 < mg["delay"] < math.inf:
                if hs < mg["delay"] and (not math.isfinite(hu) or mg["delay"] <= hu):
                    line += f": the step brackets the PDE delay margin {_ms(mg['delay'])}"
                elif math.isfinite(hu) and hu <= mg["delay"]:
                    line += (
                        f": below the PDE delay margin {_ms(mg['delay'])}, which counts neither the hold (T/2 of delay "
                        "on average) nor the lag of the filtered differenced rates"
                    )
                else:
                    line += f": above the PDE delay margin {_ms(mg['delay'])}"
        md.append(line + ".")
        if math.isfinite(f["largest_stable_h_any_T"]):
            md.append(f"- The largest delay stable at any T of the grid: {_ms(f['largest_stable_h_any_T'])}.")
        if f["rows_not_interval"]:
            md.append(
                "- Rows whose stable T are not one interval from the smallest T (unstable at the smallest T, or "
                f"stability lost and regained as T grows): h = {_T_list(f['rows_not_interval'])} ms."
            )
        elif f["n_stable"]:
            md.append("- In every row the stable T form one interval from the smallest T.")
        md.append("")
    return md


def report(res: dict) -> str:
    md = ["# The sampled loop in simulation: delayed runs and a loop map", ""]
    md.append(
        "Generated by `studies/loop_figures.py`" + (" (`--quick`: a reduced run)" if res["quick"] else "") + ". "
        f"`{NO_M}` is BoundaryPD without the m·l_xxxt(L) term; `{RBF}` the proposed law. The loop is "
        "`flexmodal.Loop` (docs/simulation.md §7); the PDE's delay margin and delayed roots are "
        "`pde_model(p).delay_margin` and `closed_loop_poles` (docs/spillover.md §9-§10)."
    )
    md.append("")
    md += _delay_section(res)
    md.append("")
    md += _map_section(res)
    md.append(
        f"Run time: {res['seconds']:.0f} s ({res['workers']} worker{'s' if res['workers'] != 1 else ''}); "
        f"delayed runs {', '.join(_run_time(r) for r in res['delay_runs'])}; {len(res['cells'])} map cells, "
        f"{res['cells_seconds']:.0f} s of worker time (the slowest {max(r['seconds'] for r in res['cells']):.2f} s)."
    )
    return "\n".join(md) + "\n"


# ---------------------------------------------------------------------------------------------


def main(quick: bool = False, out: str = "results/loop_figures", workers=None) -> dict:
    """Run the study into ``out``; return its numbers (see module docstring)."""
    t_start = time.perf_counter()
    outdir = Path(check_out_dir(out))
    outdir.mkdir(parents=True, exist_ok=True)
    cfg = _setup(quick)
    workers = 1 if workers is None else int(workers)
    # the delays of figure 1 need the margin first
    margin = _task(("margin", C_DELAY, NO_M))
    hm = margin["delay"]
    if not 0 < hm < math.inf:
        raise RuntimeError(f"{NO_M} at c = {C_DELAY:g} s has no finite positive PDE margin ({hm})")
    hs = {f: f * hm for f in DELAY_FACTORS}
    T_grid, h_grid, spec = cfg["T_grid"], cfg["h_grid"], cfg["map_spec"]
    points = [("roots", C_DELAY, NO_M, hs[f]) for f in DELAY_FACTORS]
    points += [
        ("delay", s, dt, cfg["delay_t_final"], C_DELAY, hs[f]) for s, dt in cfg["delay_models"] for f in DELAY_FACTORS
    ]
    points += [("margin", c, lab) for c in cfg["map_c"] for lab in laws() if (c, lab) != (C_DELAY, NO_M)]
    points += [("conv", c, lab, cfg["conv_sizes"]) for c in cfg["map_c"] for lab in laws()]
    points += [("limit", c, lab, spec, T_grid[0], T_grid[-1]) for c in cfg["map_c"] for lab in laws()]
    points += [
        ("cell", c, lab, spec, T, h, cfg["map_t_final"])
        for c in cfg["map_c"]
        for lab in laws()
        for T in T_grid
        for h in h_grid
    ]
    order = sorted(range(len(points)), key=lambda i: -_cost(points[i]))
    results = run_sweep(_task, points, workers=workers if workers > 1 else None, order=order, chunksize=1)

    margins = {(C_DELAY, NO_M): margin}
    roots, delay_raw, conv, limit, cells = {}, [], {}, {}, []
    for pt, r in zip(points, results, strict=True):
        kind = pt[0]
        if kind == "roots":
            roots[pt[3]] = r
        elif kind == "delay":
            delay_raw.append(r)
        elif kind == "margin":
            margins[(pt[1], pt[2])] = r
        elif kind == "conv":
            conv[(pt[1], pt[2])] = r
        elif kind == "limit":
            limit[(pt[1], pt[2])] = r
        else:
            cells.append(r)

    # figure 1: the rates
    p = _kv(C_DELAY)
    delay_runs = []
    for r in delay_raw:
        f = next(k for k, h in hs.items() if h == r["h"])
        z = complex(*roots[r["h"]]["root"])
        rec = {**r, "factor": f, "pde_rate": z.real, "pde_omega": z.imag}
        if r["status"] == "ran":
            zm = model_delayed_root(r["spec"], p, laws()[NO_M], r["h"], z)
            zd = model_delayed_root(r["spec"], p, laws()[NO_M], r["h"] + r["dt"] / 2, zm)
            g = oscillation_growth(r["t"], r["lxxx_L"], z.imag)
            rec.update(
                model_rate=zm.real,
                model_omega=abs(zm.imag),
                model_rate_dt=zd.real,
                osc=g["osc"],
                measured=g["rate"],
                intercept=g["intercept"],
                t_peaks=g["t_peaks"],
                peaks=g["peaks"],
                rel_error_pde=(g["rate"] - z.real) / abs(z.real),
                rel_error_model=(g["rate"] - zm.real) / abs(zm.real),
                rel_error_model_dt=(g["rate"] - zd.real) / abs(zd.real),
                peak_lxxx=float(np.abs(r["lxxx_L"]).max()),
            )
        delay_runs.append(rec)
    delay_runs.sort(key=lambda r: ([s for s, _ in cfg["delay_models"]].index(r["spec"]), r["factor"]))
    facts = map_facts(cells, T_grid, h_grid)

    files = {
        "delay_runs.png": delay_figure(delay_runs, margin, cfg["delay_models"], DELAY_FACTORS, C_DELAY),
        "loop_map.png": map_figure(cells, T_grid, h_grid, cfg["map_c"], margins, conv, facts, spec),
    }
    for name, fig in files.items():
        atomic_savefig(fig, outdir / name, dpi=110)

    res = {
        "quick": quick,
        "c_delay": C_DELAY,
        "delay_margin": margin,
        "delay_models": cfg["delay_models"],
        "delay_runs": delay_runs,
        "map_spec": spec,
        "map_c": cfg["map_c"],
        "map_t_final": cfg["map_t_final"],
        "T_grid": T_grid,
        "h_grid": h_grid,
        "cells": cells,
        "map_facts": facts,
        "margins": margins,
        "conv": conv,
        "limit": limit,
        "workers": workers,
        "cells_seconds": sum(r["seconds"] for r in cells),
    }
    res["seconds"] = time.perf_counter() - t_start
    text = report(res)
    write_text(outdir / "report.md", text)
    keep = ("t", "lxxx_L", "yL", "t_peaks", "peaks", "osc")
    blob = {k: v for k, v in res.items() if k not in ("delay_runs", "map_facts", "margins", "conv", "limit")}
    blob["delay_runs"] = [{k: v for k, v in r.items() if k not in keep} for r in delay_runs]
    blob["map_facts"] = [
        {**f, "stable_T_by_h": [{"h": h, "stable_T": ts} for h, ts in f["stable_T_by_h"].items()]}
        for f in facts.values()
    ]
    for name in ("margins", "conv", "limit"):
        blob[name] = [{"c": c, "law": lab, **v} for (c, lab), v in res[name].items()]
    write_json(outdir / "loop_figures.json", blob, indent=1)
    res["files"] = [str(outdir / n) for n in (*files, "report.md", "loop_figures.json")]
    res["report"] = text
    return res


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/loop_figures")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="local processes (default 2)")
    res = main(**vars(ap.parse_args()))
    for r in res["delay_runs"]:
        if r["status"] == "ran":
            print(
                f"{r['spec']} h = {r['factor']:g} h_m: measured {r['measured']:.4g} 1/s, PDE {r['pde_rate']:.4g} 1/s, "
                f"model {r['model_rate']:.4g} 1/s"
            )
        else:
            print(f"{r['spec']} h = {r['factor']:g} h_m: diverged at t = {r['t_diverged']:.3g} s")
    for f in res["map_facts"].values():
        print(
            f"{f['law']} c = {f['c']:g}: {f['n_stable']}/{f['n_cells']} stable; largest stable T at h = 0: "
            f"{_ms(f['largest_stable_T_h0'])}"
        )
    print(f"{res['seconds']:.0f} s; wrote", ", ".join(res["files"]))
