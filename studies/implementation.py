r"""The loop as it is built (docs/spillover.md §9-§10): every law's delay margin on the PDE and its
largest stable sample time against the beam's Kelvin–Voigt damping c, the roots of the delayed
PDE loop as the delay grows, the margin against c, and the ODE models' margins against the PDE's.

Writes, into ``out``:

* ``report.md``: the table of :func:`flexmodal.analysis.implementation.implementation_table` at
  c = 0, 1e-4, 1e-3 s, the figures and sentences drawn from the computed numbers;
* ``root_locus_delay.png``: the rightmost closed-loop roots of BoundaryPD without m·l_xxxt(L)
  (``BoundaryPD/no-m``) on the PDE at c = 1e-4 s for delays h from 0 to 1.5 times its delay
  margin (``PDEModel.closed_loop_poles(law, delay=h, box=BOX)``), and max Re s against h;
* ``margin_vs_kelvin_voigt.png``: the PDE delay margin of BoundaryPD/no-m, RBFNN and BoundaryPD
  (with m·l_xxxt) against c;
* ``margin_vs_model_size.png``: :func:`flexmodal.analysis.delay_margin` of BoundaryPD/no-m on
  ``fem:N``, ``fd:N`` and ``galerkin:n`` at c = 1e-4 s against the number of states, beside the
  PDE's margin, and the relative error;
* ``implementation.json``: every number above.

``--quick`` (tests/test_study_implementation.py): the table for BoundaryPD/no-m at c = 1e-3 s on
fem:4 and fem:8 only, four delays, two values of c and the smaller models.

    python studies/implementation.py --out results/implementation --workers 2
    python studies/implementation.py --quick
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import time
from pathlib import Path

import numpy as np
from matplotlib import cm, colormaps, colors, ticker
from matplotlib.figure import Figure

from flexmodal import PAPER, build_model, pde_model
from flexmodal.analysis import delay_margin, sampled_poles
from flexmodal.analysis.implementation import (
    ImplementationRow,
    default_laws,
    implementation_table,
    table_markdown,
)
from flexmodal.io import atomic_savefig, check_out_dir, write_json, write_text
from flexmodal.sweep import run_sweep

#: the law with a finite PDE delay margin once c > 0: BoundaryPD without the m·l_xxxt(L) term
NO_M = "BoundaryPD/no-m"
#: the printed law (with m·l_xxxt(L))
WITH_M = "BoundaryPD"
#: the roots of the delayed loop are counted in re_min < Re s, |Im s| < omega_max (re_min > -1/c)
BOX = (-60.0, 1500.0)
#: roots shown per delay (the rightmost ones in BOX, both members of a pair counted)
N_ROOTS = 10
#: c [s] of the locus and of the model-size comparison
C_LOCUS = 1e-4
#: c [s] of the margin-against-damping figure (1e-4 and 1e-3 are the table's)
KV_GRID = (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 3e-3)
#: laws of the margin-against-damping figure
KV_LAWS = (NO_M, "RBFNN", WITH_M)


def laws() -> dict:
    """The table's laws by the study's labels (:func:`default_laws`, the one without m·l_xxxt renamed)."""
    out = {}
    for label, law in default_laws().items():
        is_no_m = type(law).__name__ == "BoundaryPD" and not law.tip_rate_term
        out[NO_M if is_no_m else label] = law
    return out


def _setup(quick: bool) -> dict:
    if quick:
        return {
            "table_laws": (NO_M,),
            "table_c": (1e-3,),
            "sizes": (4, 8),
            "h_factors": (0.0, 0.5, 1.0, 1.5),
            "kv_grid": (1e-4, 1e-3),
            "ode": {"fem": (2, 4, 8), "fd": (10, 20, 40), "galerkin": (1, 2, 3, 4)},
        }
    return {
        "table_laws": tuple(laws()),
        "table_c": (0.0, 1e-4, 1e-3),
        "sizes": (10, 20, 40),
        "h_factors": tuple(k / 10 for k in range(16)),  # 0, 0.1, ..., 1.5; 1.0 exactly at k = 10
        "kv_grid": KV_GRID,
        "ode": {"fem": (2, 4, 8, 16, 32), "fd": (10, 20, 40, 80, 160), "galerkin": tuple(range(1, 9))},
    }


# ---------------------------------------------------------------------------------------------
# the points (module-level so that the spawn pool can pickle them)


def _margin_record(m) -> dict:
    return {"delay": float(m.delay), "omega": float(m.omega), "mechanism": m.mechanism}


def _task(point):
    """One point of the study: ("table", c, law, sizes), ("margin", c, law), ("ode", spec, c) or
    ("locus", c, h).
    """
    kind = point[0]
    t0 = time.perf_counter()
    if kind == "table":
        _, c, label, sizes = point
        rows = implementation_table(PAPER, laws={label: laws()[label]}, kelvin_voigt=(c,), sizes=sizes)
        out = {"rows": [r.as_dict() for r in rows]}
    elif kind == "margin":
        _, c, label = point
        try:
            out = _margin_record(pde_model(PAPER.with_(kelvin_voigt=c)).delay_margin(laws()[label]))
        except ValueError as exc:  # e.g. a loop unstable without delay
            out = {"delay": math.nan, "omega": math.nan, "mechanism": f"not decided: {exc}"}
    elif kind == "ode":
        _, spec, c = point
        model = build_model(spec, PAPER.with_(kelvin_voigt=c))
        out = {"spec": spec, "n_states": 2 * int(model.n_dof)}
        try:
            out.update(_margin_record(delay_margin(model, laws()[NO_M])))
            out["error"] = None
        except ValueError as exc:
            out.update(delay=math.nan, omega=math.nan, mechanism="", error=str(exc))
    elif kind == "locus":
        _, c, h = point
        roots = pde_model(PAPER.with_(kelvin_voigt=c)).closed_loop_poles(laws()[NO_M], delay=h, box=BOX)
        roots = np.asarray(roots, dtype=complex)
        roots = roots[np.argsort(-roots.real, kind="stable")]
        out = {"h": float(h), "n_in_box": int(roots.size), "roots": [[float(z.real), float(z.imag)] for z in roots]}
    else:  # pragma: no cover
        raise ValueError(f"unknown point {point!r}")
    out["seconds"] = time.perf_counter() - t0
    return out


#: rough cost of a point [s], for the submission order (slowest first)
def _cost(point) -> float:
    if point[0] == "table":
        return 200.0 if point[2] in (NO_M, "RBFNN") and point[1] > 0 else 20.0
    if point[0] == "ode":
        return 10.0 if point[1] in ("fd:80", "fd:160", "fem:32") else 0.5
    return 2.5


# ---------------------------------------------------------------------------------------------
# figures


def _ms(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{1e3 * x:.4g} ms"


def locus_figure(locus: list, margin: dict, c: float):
    """Rightmost roots against h (complex plane, upper half) and max Re s against h."""
    hm, wm = margin["delay"], margin["omega"]
    fig = Figure(figsize=(12.5, 5.4))
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.35, 1]})
    hs = np.array([r["h"] for r in locus])
    norm = colors.Normalize(1e3 * hs.min(), 1e3 * hs.max())
    cmap = colormaps["viridis"]
    for r in locus:
        z = np.array([complex(a, b) for a, b in r["roots"][:N_ROOTS]])
        z = z[z.imag >= -1e-9 * max(1.0, np.abs(z).max(initial=1.0))]  # upper half plane and the real axis
        ax.scatter(z.real, z.imag, s=22, color=cmap(norm(1e3 * r["h"])), edgecolors="none", zorder=3)
    ax.axvline(0.0, color="k", lw=1.0, zorder=1)
    if math.isfinite(wm):
        ax.plot([0.0], [wm], marker="*", ms=16, mfc="none", mec="crimson", mew=1.6, zorder=4, ls="none")
        ax.annotate(
            f"crossing iω, ω = {wm:.4g} rad/s\nat the margin h = {_ms(hm)}",
            xy=(0.0, wm),
            xytext=(0.04, 0.78),
            textcoords="axes fraction",
            ha="left",
            fontsize=9,
            color="crimson",
            arrowprops={"arrowstyle": "->", "color": "crimson"},
        )
    ax.set_xlabel("Re s [1/s]")
    ax.set_ylabel("Im s [rad/s]")
    ax.set_xlim(BOX[0] - 3, max(5.0, 1.1 * max(max(a for a, _ in r["roots"][:N_ROOTS]) for r in locus)))
    ax.set_ylim(-40, None)
    ax.grid(alpha=0.3)
    ax.set_title(f"{N_ROOTS} rightmost roots in Re s > {BOX[0]:g} (upper half shown)", fontsize=10)
    cb = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, pad=0.02)
    cb.set_label("delay h [ms]")
    mr = np.array([max(a for a, _ in r["roots"]) for r in locus])
    bx.plot(1e3 * hs, mr, "o-", color="C0", ms=4)
    bx.axhline(0.0, color="k", lw=1.0)
    bx.axvline(1e3 * hm, color="crimson", ls="--", lw=1.2, label=f"PDE delay margin {_ms(hm)}")
    bx.set_xlabel("delay h [ms]")
    bx.set_ylabel("max Re s [1/s]")
    bx.grid(alpha=0.3)
    bx.legend(loc="upper left", fontsize=9)
    bx.set_title("rightmost root against the delay", fontsize=10)
    fig.suptitle(f"PDE, {NO_M}, Kelvin–Voigt c = {c:g} s: roots of the delayed loop (both outputs delayed by h)")
    fig.tight_layout()
    return fig


def kv_figure(kv: dict, grid):
    """PDE delay margin against c (log x)."""
    fig = Figure(figsize=(8.2, 5.0))
    ax = fig.subplots()
    style = {NO_M: ("o-", "C0"), "RBFNN": ("s-", "C1"), WITH_M: ("^-", "C3")}
    for label in KV_LAWS:
        if label not in kv:
            continue
        d = np.array([kv[label][c]["delay"] for c in grid])
        mk, col = style[label]
        name = f"{label} (with m·l_xxxt, the printed law)" if label == WITH_M else label
        ax.plot(grid, 1e3 * d, mk, color=col, ms=5, label=name)
    if WITH_M in kv and all(kv[WITH_M][c]["delay"] == 0.0 for c in grid):
        ax.annotate(
            "0 at every c: the high-frequency chain",
            xy=(grid[len(grid) // 2], 0.0),
            xytext=(0.35, 0.2),
            textcoords="axes fraction",
            fontsize=9,
            color="C3",
            arrowprops={"arrowstyle": "->", "color": "C3"},
        )
    ax.set_xscale("log")
    ax.set_xlabel("Kelvin–Voigt constant c [s]")
    ax.set_ylabel("PDE delay margin [ms]")
    ax.set_ylim(bottom=-0.3)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="center right", fontsize=9)
    ax.set_title("delay margin of the PDE loop (both law outputs delayed) against the beam's damping", fontsize=10)
    fig.tight_layout()
    return fig


def size_figure(ode: list, pde_margin: float, c: float):
    """ODE delay margins against the number of states, beside the PDE's; relative error (log-log)."""
    fig = Figure(figsize=(12.5, 5.0))
    ax, bx = fig.subplots(1, 2)
    fams = {
        "fem": ("o-", "C0", "fem:N (Hermite FE)"),
        "fd": ("s-", "C1", "fd:N"),
        "galerkin": ("^-", "C2", "galerkin:n"),
    }
    for fam, (mk, col, name) in fams.items():
        recs = [r for r in ode if r["spec"].split(":")[0] == fam]
        if not recs:
            continue
        n = np.array([r["n_states"] for r in recs], dtype=float)
        d = np.array([r["delay"] for r in recs], dtype=float)
        ok = np.isfinite(d)
        ax.plot(n[ok], 1e3 * d[ok], mk, color=col, ms=5, label=name)
        err = np.abs(d - pde_margin) / pde_margin
        good = ok & (err > 0)
        bx.loglog(n[good], err[good], mk, color=col, ms=5, label=name)
    ax.axhline(1e3 * pde_margin, color="k", ls="--", lw=1.2, label=f"PDE {_ms(pde_margin)}")
    for a in (ax, bx):
        a.set_xscale("log")
        a.xaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        a.xaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        a.xaxis.set_minor_formatter(ticker.NullFormatter())
    ax.set_xlabel("number of states (2 × degrees of freedom)")
    ax.set_ylabel("delay margin [ms]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=9, loc="upper right")
    ax.set_title("analysis.delay_margin on the ODE models", fontsize=10)
    bx.set_xlabel("number of states (2 × degrees of freedom)")
    bx.set_ylabel("|margin − PDE margin| / PDE margin")
    bx.grid(alpha=0.3, which="both")
    bx.legend(fontsize=9, loc="lower left")
    bx.set_title("relative error against the PDE", fontsize=10)
    failed = [r["spec"] for r in ode if r["error"] is not None]
    if failed:
        fig.text(0.5, 0.005, "no margin (missing points): " + ", ".join(failed), ha="center", fontsize=8)
    fig.suptitle(f"{NO_M}, Kelvin–Voigt c = {c:g} s: the models' delay margins against the PDE's")
    fig.tight_layout(rect=(0, 0.03 if failed else 0, 1, 1))
    return fig


# ---------------------------------------------------------------------------------------------
# the report


def _runs(rows, c, attr) -> list:
    return [r["law"] for r in rows if r["kelvin_voigt"] == c and r[attr] > 0]


def _zero_sample_checks(rows, sizes) -> list:
    """Rows whose sample-time limit is 0 although the law has a finite positive delay margin: the
    sampled loop on the finest grid at T = margin / 4, to tell a scan artefact from an instability.
    """
    out = []
    for r in rows:
        if r["sample_time"] == 0.0 and 0 < r["delay_margin"] < math.inf:
            T = r["delay_margin"] / 4
            rate = "difference" if r["tip_rate"] == "difference" else "measured"
            spec = f"fem:{sizes[-1]}"
            sp = sampled_poles(
                build_model(spec, PAPER.with_(kelvin_voigt=r["kelvin_voigt"])), laws()[r["law"]], T, tip_rate=rate
            )
            out.append(
                {
                    "law": r["law"],
                    "kelvin_voigt": r["kelvin_voigt"],
                    "spec": spec,
                    "T": T,
                    "max_modulus": float(sp.max_modulus),
                    "stable": bool(sp.stable and sp.decided),
                }
            )
    return out


def _ode_sentences(ode: list, pde_margin: float) -> list:
    out = []
    for fam in ("fem", "fd", "galerkin"):
        recs = [r for r in ode if r["spec"].split(":")[0] == fam and r["error"] is None]
        if len(recs) < 2:
            continue
        err = [abs(r["delay"] - pde_margin) / pde_margin for r in recs]
        tail = err[-3:]
        falling = all(b < a for a, b in itertools.pairwise(tail))
        if falling and err[-1] < 1e-2:
            verdict = "converges to the PDE margin"
        elif falling:
            verdict = "approaches the PDE margin, still off at the finest size"
        else:
            verdict = "does not converge monotonically over its last sizes"
        if falling and not all(b < a for a, b in itertools.pairwise(err)):
            verdict += " (not monotonically over the coarser sizes)"
        n = [int(r["spec"].split(":")[1].split("/")[0]) for r in recs]
        order = ""
        if err[-1] > 0 and err[-2] > err[-1]:
            p = math.log(err[-2] / err[-1]) / math.log(n[-1] / n[-2])
            order = f"; observed order {p:.2g} in N on the last pair"
        out.append(
            f"{fam}: {verdict} ({recs[0]['spec']}: {_ms(recs[0]['delay'])}, relative error {err[0]:.2g}; "
            f"{recs[-1]['spec']}: {_ms(recs[-1]['delay'])}, relative error {err[-1]:.2g}, "
            f"crossing at {recs[-1]['omega']:.4g} rad/s{order})."
        )
    return out


def report(res: dict, quick: bool) -> str:
    rows, kv, grid = res["table"], res["margin_vs_c"], res["kv_grid"]
    md = ["# The loop as it is built: delay margins and sample times", ""]
    md += [
        "Generated by `studies/implementation.py`" + (" (`--quick`: a reduced run)" if quick else "") + ". "
        f"`{NO_M}` is BoundaryPD without the m·l_xxxt(L) term; `{WITH_M}` is the printed law, with it. "
        "Delay margins are the PDE's, exact (both law outputs delayed by the same h); the sample time is "
        "the largest stable ZOH sample time on fem:N, N = " + ", ".join(map(str, res["sizes"])) + " "
        "(the finest value, the PDE's when converged). See docs/spillover.md §9-§10.",
        "",
        "## The table",
        "",
        table_markdown(res["table_rows"]),
        "",
    ]
    md.append("Why each margin and sample time is what it is:")
    md.append("")
    for r in rows:
        mech = r["mechanism"].rstrip(".")
        md.append(f"- {r['law']}, c = {r['kelvin_voigt']:g} s: {mech}. Sample time: {r['sample_note'].rstrip('.')}.")
    md.append("")
    md.append("## What runs at all")
    md.append("")
    for c in res["table_c"]:
        d, s = _runs(rows, c, "delay_margin"), _runs(rows, c, "sample_time")
        conv = {r["law"]: r["sample_converged"] for r in rows if r["kelvin_voigt"] == c}
        sc = [lab for lab in s if conv[lab]]
        loose = [lab for lab in s if lab not in sc]
        line = (
            f"- c = {c:g} s: a positive delay margin: {', '.join(d) if d else 'no law'}; a converged positive "
            f"sample-time limit: {', '.join(sc) if sc else 'no law'}"
        )
        if loose:
            line += (
                f"; positive on the finest grid but not converged: {', '.join(loose)} (the PDE's limit is at most "
                "that value, possibly 0)"
            )
        md.append(line + ".")
    for chk in res["zero_sample_checks"]:
        md.append(
            f"- {chk['law']} at c = {chk['kelvin_voigt']:g} s has sample-time limit 0 on the finest grid although its "
            f"delay margin is positive; the sampled loop on {chk['spec']} at T = {_ms(chk['T'])} has max |z| = "
            f"{chk['max_modulus']:.10f}: "
            + (
                "stable, so the 0 is the scan's verdict at its first, tiny sample time, not the loop's limit: this "
                "row's sample time is not decided."
                if chk["stable"]
                else "unstable there too."
            )
        )
    md.append("")
    md.append(f"## {NO_M}: margin and sample time")
    md.append("")
    for c in (1e-4, 1e-3):
        m = kv.get(NO_M, {}).get(c)
        row = next((r for r in rows if r["law"] == NO_M and r["kelvin_voigt"] == c), None)
        if m is None and row is None:
            continue
        delay = row["delay_margin"] if row else m["delay"]
        omega = row["omega"] if row else m["omega"]
        line = f"- c = {c:g} s: PDE delay margin {_ms(delay)} (crossing at {omega:.4g} rad/s)"
        if row:
            conv = "converged" if row["sample_converged"] else "not converged"
            line += f"; sample-time limit {_ms(row['sample_time'])} ({conv})"
            if row["sample_time"] > 0 and delay > 0:
                line += (
                    f", {row['sample_time'] / delay:.3g} times the delay margin (the hold's average delay T/2 "
                    "alone would allow about 2 times)"
                )
        else:
            line += "; sample time not computed in this run"
        md.append(line + ".")
    md.append("")
    md.append("## Roots of the delayed loop")
    md.append("")
    md.append("![root locus in the delay](root_locus_delay.png)")
    md.append("")
    loc, hm = res["locus"], res["locus_margin"]["delay"]
    wm = res["locus_margin"]["omega"]
    tol = 1e-6 * max(1.0, wm if math.isfinite(wm) else 1.0)  # |Re s| below this: on the axis
    mr = [(r["h"], max(a for a, _ in r["roots"])) for r in loc]
    left = [h for h, m in mr if m < -tol]
    axis = [h for h, m in mr if abs(m) <= tol]
    right = [h for h, m in mr if m > tol]
    consistent = all(h < hm for h in left) and all(h > hm for h in right)
    at = min(loc, key=lambda r: abs(r["h"] - hm))
    z0 = max(at["roots"], key=lambda z: (z[0], z[1]))
    md.append(
        f"{NO_M} at c = {res['c_locus']:g} s, {len(loc)} delays from 0 to {_ms(loc[-1]['h'])}; roots counted in "
        f"Re s > {BOX[0]:g}, |Im s| < {BOX[1]:g} rad/s ({min(r['n_in_box'] for r in loc)} to "
        f"{max(r['n_in_box'] for r in loc)} roots). Every root is in Re s < 0 at "
        f"{len(left)} delays (up to {_ms(max(left)) if left else 'n/a'}), the rightmost is on the imaginary axis "
        f"(|Re s| <= {tol:.1g} 1/s) at {len(axis)} ({', '.join(_ms(h) for h in axis) or 'none'}) and in Re s > 0 at "
        f"{len(right)} (from {_ms(min(right)) if right else 'n/a'}): "
        + ("consistent" if consistent else "NOT consistent")
        + f" with the PDE delay margin {_ms(hm)} at ω = {wm:.4g} rad/s. At h = {_ms(at['h'])} the rightmost root is "
        f"{z0[0]:.3g} ± {abs(z0[1]):.5g}i."
    )
    md.append("")
    md.append("## Margin against the damping")
    md.append("")
    md.append("![margin against c](margin_vs_kelvin_voigt.png)")
    md.append("")
    md.append("| c [s] | " + " | ".join(f"{lab}: margin [ms] (ω [rad/s])" for lab in KV_LAWS if lab in kv) + " |")
    md.append("|---|" + "---|" * sum(lab in kv for lab in KV_LAWS))
    for c in grid:
        cells = []
        for lab in KV_LAWS:
            if lab in kv:
                m = kv[lab][c]
                w = f" ({m['omega']:.4g})" if math.isfinite(m["omega"]) else ""
                cells.append(f"{1e3 * m['delay']:.4g}{w}")
        md.append(f"| {c:g} | " + " | ".join(cells) + " |")
    md.append("")
    if WITH_M in kv:
        zero = all(kv[WITH_M][c]["delay"] == 0.0 for c in grid)
        mech = sorted({kv[WITH_M][c]["mechanism"].split(":")[0] for c in grid})
        md.append(
            f"The printed law {WITH_M} (with m·l_xxxt) has PDE delay margin "
            + ("0 at every c computed" if zero else "not 0 at every c computed")
            + f" ({grid[0]:g} to {grid[-1]:g} s); the reason given: {'; '.join(mech)}."
        )
    for lab in (NO_M, "RBFNN"):
        if lab in kv:
            d = [kv[lab][c]["delay"] for c in grid]
            md.append(
                f"{lab}: margin {1e3 * min(d):.4g} to {1e3 * max(d):.4g} ms over c = {grid[0]:g} to {grid[-1]:g} s."
            )
    md.append("")
    md.append("## The ODE models against the PDE")
    md.append("")
    md.append("![margin against model size](margin_vs_model_size.png)")
    md.append("")
    pm = res["ode_pde_margin"]
    md.append(f"{NO_M} at c = {res['c_locus']:g} s; PDE margin {_ms(pm)}.")
    md.append("")
    md.append("| model | states | delay margin [ms] | ω [rad/s] | relative error |")
    md.append("|---|---|---|---|---|")
    for r in res["ode"]:
        if r["error"] is None:
            md.append(
                f"| {r['spec']} | {r['n_states']} | {1e3 * r['delay']:.5g} | {r['omega']:.5g} | "
                f"{abs(r['delay'] - pm) / pm:.2e} |"
            )
        else:
            md.append(f"| {r['spec']} | {r['n_states']} | failed | – | – |")
    md.append("")
    md += [f"- {s}" for s in _ode_sentences(res["ode"], pm)]
    failed = [r for r in res["ode"] if r["error"] is not None]
    for r in failed:
        md.append(f"- {r['spec']}: no margin (missing point): {r['error']}")
    if not failed:
        md.append("- Every model's margin was computed.")
    md.append("")
    md.append(
        f"Run time: {res['seconds']:.0f} s ({res['workers']} worker{'s' if res['workers'] != 1 else ''}); "
        f"the slowest point: {res['slowest'][0]}, {res['slowest'][1]:.0f} s."
    )
    return "\n".join(md) + "\n"


# ---------------------------------------------------------------------------------------------


def main(quick: bool = False, out: str = "results/implementation", workers=None) -> dict:
    """Run the study into ``out``; return its numbers (see module docstring)."""
    t_start = time.perf_counter()
    outdir = Path(check_out_dir(out))
    outdir.mkdir(parents=True, exist_ok=True)
    cfg = _setup(quick)
    workers = 1 if workers is None else int(workers)
    # the locus's delays need the margin first
    locus_margin = _task(("margin", C_LOCUS, NO_M))
    hm = locus_margin["delay"]
    if not 0 < hm < math.inf:
        raise RuntimeError(f"{NO_M} at c = {C_LOCUS:g} s has no finite positive PDE margin ({hm}); no locus to draw")
    points = [("table", c, lab, cfg["sizes"]) for c in cfg["table_c"] for lab in cfg["table_laws"]]
    points += [("margin", c, lab) for lab in KV_LAWS for c in cfg["kv_grid"] if not (c == C_LOCUS and lab == NO_M)]
    points += [("ode", f"{fam}:{n}", C_LOCUS) for fam, ns in cfg["ode"].items() for n in ns]
    points += [("locus", C_LOCUS, f * hm) for f in cfg["h_factors"]]
    order = sorted(range(len(points)), key=lambda i: -_cost(points[i]))
    results = run_sweep(_task, points, workers=workers if workers > 1 else None, order=order, chunksize=1)

    table_rows, kv, ode, locus = [], {lab: {} for lab in KV_LAWS}, [], []
    kv[NO_M][C_LOCUS] = locus_margin
    timing = [(f"margin {NO_M} c={C_LOCUS:g}", locus_margin["seconds"])]
    for pt, r in zip(points, results, strict=True):
        timing.append((" ".join(map(str, pt[:3])), r["seconds"]))
        if pt[0] == "table":
            table_rows += r["rows"]
        elif pt[0] == "margin":
            kv[pt[2]][pt[1]] = r
        elif pt[0] == "ode":
            ode.append(r)
        else:
            locus.append(r)
    # implementation_table's order: c outer, law inner
    key = {(c, lab): i for i, (c, lab) in enumerate((c, lab) for c in cfg["table_c"] for lab in cfg["table_laws"])}
    table_rows.sort(key=lambda r: key[(r["kelvin_voigt"], r["law"])])
    grid = tuple(sorted(cfg["kv_grid"]))

    files = {
        "root_locus_delay.png": locus_figure(locus, locus_margin, C_LOCUS),
        "margin_vs_kelvin_voigt.png": kv_figure(kv, grid),
        "margin_vs_model_size.png": size_figure(ode, hm, C_LOCUS),
    }
    for name, fig in files.items():
        atomic_savefig(fig, outdir / name, dpi=110)

    res = {
        "quick": quick,
        "sizes": cfg["sizes"],
        "table_c": cfg["table_c"],
        "table": table_rows,
        "table_rows": [ImplementationRow(**r) for r in table_rows],
        "zero_sample_checks": _zero_sample_checks(table_rows, cfg["sizes"]),
        "kv_grid": grid,
        "margin_vs_c": kv,
        "c_locus": C_LOCUS,
        "locus_margin": locus_margin,
        "locus": locus,
        "ode": ode,
        "ode_pde_margin": hm,
        "workers": workers,
        "slowest": max(timing, key=lambda t: t[1]),
    }
    res["seconds"] = time.perf_counter() - t_start
    text = report(res, quick)
    write_text(outdir / "report.md", text)
    blob = {k: v for k, v in res.items() if k != "table_rows"}
    blob["margin_vs_c"] = {lab: [{"kelvin_voigt": c, **m} for c, m in sorted(d.items())] for lab, d in kv.items()}
    write_json(outdir / "implementation.json", blob, indent=1)
    res["files"] = [str(outdir / n) for n in (*files, "report.md", "implementation.json")]
    res["report"] = text
    return res


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/implementation")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="local processes (default 2)")
    res = main(**vars(ap.parse_args()))
    m = res["locus_margin"]
    print(f"{NO_M}, c = {C_LOCUS:g} s: PDE delay margin {_ms(m['delay'])} at {m['omega']:.4g} rad/s")
    print(table_markdown(res["table_rows"]))
    print(f"{res['seconds']:.0f} s; wrote", ", ".join(res["files"]))
