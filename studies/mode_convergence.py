r"""Convergence of the natural frequencies of the full models and the ODE reductions, against the
exact frequencies of the characteristic equation (``exact_frequencies``), with observed orders.

Writes, into ``out``: ``mode_convergence.png`` (relative error of the first three frequencies
against model size, with the observed order of each family in the legends),
``mode_convergence.md`` (errors and orders) and ``mode_convergence.json``. Returns the key
numbers, among them ``observed_orders``.

The observed order of a family, for one mode, is :math:`\\log(e_i/e_{i+1})/\\log(N_{i+1}/N_i)`
on its finest pair of sizes :math:`N_i < N_{i+1}` whose finer error is above ``FLOOR`` (the dense
generalized eigensolver's round-off floor on the larger FE meshes is about 1e-9 relative, see
tests/test_fem.py). N is the spec's size: segments (fd), elements (fem) or modes (amm, galerkin).

    python studies/mode_convergence.py --out results/modes
    python studies/mode_convergence.py --quick              # fewer sizes (tests/test_studies.py)
    python studies/mode_convergence.py --closed-loop --out docs/figures/reductions

``--closed-loop``: the 7 lowest closed-loop eigenvalues of BoundaryPD (with and without the
m·l_xxxt term) and the linearized BoundaryPDRBF on every family against the PDE's
(``flexmodal.analysis.closed_loop_convergence``, docs/reductions.md §7): writes
``closed_loop_convergence.png``, ``.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from flexmodal import PAPER
from flexmodal.analysis import convergence_plot, convergence_study
from flexmodal.analysis.closed_loop_convergence import closed_loop_convergence, closed_loop_convergence_plot
from flexmodal.controllers import BoundaryPD, BoundaryPDRBF
from flexmodal.io import atomic_savefig, write_json, write_text

#: errors below this are round-off, not discretization error, and are not used for orders
FLOOR = 1e-8

#: orders known from theory or from the reductions' own tests (docs/model.md, docs/reductions.md)
REFERENCE_ORDERS = {"fd:{n}": 2.0, "fem:{n}": 4.0, "amm:{n}": 3.0, "galerkin:{n}/pinned-free": 1.0}
#: families whose error is not algebraic in N
NOTES = {"amm:{n}/polynomial": "spectral", "galerkin:{n}": "exact modes, error 0"}


def _sizes(quick: bool) -> dict:
    if quick:
        return {
            "fd:{n}": [10, 20, 40],
            "fem:{n}": [2, 4, 8],
            "amm:{n}": [4, 8, 16],
            "amm:{n}/clamped-mass": [2, 3, 4],
            "amm:{n}/polynomial": [3, 4, 6],
            "galerkin:{n}": [2, 4],
            "galerkin:{n}/pinned-free": [4, 8, 16],
        }
    return {
        "fd:{n}": [10, 20, 40, 80, 160],
        "fem:{n}": [1, 2, 4, 8, 16, 32],
        "amm:{n}": [1, 2, 4, 8, 16],
        "amm:{n}/clamped-mass": [1, 2, 3, 4, 6],
        "amm:{n}/polynomial": [1, 2, 3, 4, 6, 8],
        "galerkin:{n}": [1, 2, 3, 4, 6],
        "galerkin:{n}/pinned-free": [2, 4, 8, 16, 32],
    }


def observed_orders(sizes, rel_error, floor: float = FLOOR) -> list:
    """Observed order per mode on the finest usable pair of sizes (None where there is none)."""
    N = np.asarray(sizes, dtype=float)
    e = np.abs(np.asarray(rel_error, dtype=float))
    out = []
    for k in range(e.shape[1]):
        order = None
        for i in range(len(N) - 2, -1, -1):
            a, b = e[i, k], e[i + 1, k]
            if np.isfinite(a) and np.isfinite(b) and b > floor and a > b:
                order = float(math.log(a / b) / math.log(N[i + 1] / N[i]))
                break
        out.append(order)
    return out


def main(quick: bool = False, out: str = "results/modes", n_modes: int = 3) -> dict:
    """Run the study; return the observed orders and errors (see module docstring)."""
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    sizes = _sizes(quick)
    study = convergence_study(PAPER, sizes, n=n_modes)
    orders = {fam: observed_orders(sizes[fam], study.rel_error(fam)) for fam in sizes}
    finest = {fam: float(np.nanmax(np.abs(study.rel_error(fam)[-1]))) for fam in sizes}

    fig = convergence_plot(study)
    fig.set_size_inches(fig.get_figwidth(), 6.4)
    for k, ax in enumerate(fig.axes):  # legends with the observed order of each family for this mode
        lines = ax.get_lines()
        labels = [
            f"{fam.replace(':{n}', '')}: "
            + ", ".join(
                ([] if orders[fam][k] is None else [f"{orders[fam][k]:.3g}"]) + ([NOTES[fam]] if fam in NOTES else [])
            )
            for fam in sizes
        ]
        ax.legend(
            lines,
            labels,
            fontsize=7,
            title="observed order p",
            title_fontsize=7,
            ncol=2,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.16),
        )
    fig.suptitle(
        "frequency error against exact_frequencies (Table 1); p from the spec size N "
        "(segments, elements, modes); fem has 2 elastic dofs per element"
    )
    figure = outdir / "mode_convergence.png"
    atomic_savefig(fig, figure, dpi=110 if quick else 130)

    md = [
        study.to_markdown(),
        "",
        "| family | sizes N | reference order | "
        + " | ".join(f"observed order, mode {k + 1}" for k in range(n_modes))
        + " | note |",
        "|---|---|---|" + "---|" * n_modes + "---|",
    ]
    for fam in sizes:
        ref = REFERENCE_ORDERS.get(fam)
        md.append(
            f"| {fam.replace(':{n}', '')} | {', '.join(map(str, sizes[fam]))} | {'–' if ref is None else f'{ref:g}'} | "
            + " | ".join("–" if o is None else f"{o:.2f}" for o in orders[fam])
            + f" | {NOTES.get(fam, '')} |"
        )
    write_text(outdir / "mode_convergence.md", "\n".join(md) + "\n")
    blob = {
        "exact": study.exact.tolist(),
        "sizes": sizes,
        "observed_orders": orders,
        "reference_orders": REFERENCE_ORDERS,
        "floor": FLOOR,
        "finest_max_rel_error": finest,
        "convergence": study.to_dict(),
    }
    write_text(outdir / "mode_convergence.json", json.dumps(blob, indent=2))
    return {
        "exact": study.exact.tolist(),
        "observed_orders": orders,
        "reference_orders": REFERENCE_ORDERS,
        "finest_max_rel_error": finest,
        "figure": str(figure),
    }


CLOSED_LOOP_LAWS = {
    "BoundaryPD": lambda: BoundaryPD(60, 30, 20),
    "BoundaryPD, no m·l_xxxt": lambda: BoundaryPD(60, 30, 20, tip_rate_term=False),
    "BoundaryPDRBF (linearized)": lambda: BoundaryPDRBF(),
}
CLOSED_LOOP_FAMILIES = {
    "fd:{n}/node": [25, 50, 100, 200],
    "fd:{n}": [25, 50, 100, 200],
    "fem:{n}": [4, 8, 16, 32],
    "galerkin:{n}": [4, 8, 16, 32],
    "amm:{n}": [4, 8, 16],
    "amm:{n}/clamped-mass": [2, 3, 4, 6],
    "amm:{n}/polynomial": [3, 4, 6, 8],
}


#: Closed-loop round-off floors [relative]: the folded FD closed loop has entries up to 1.8e12 on
#: fd:200 (its slow pole -1.7316 is 6.7e-6 off there by dense eig, 1.1e-6 by inverse iteration).
CLOSED_LOOP_FLOOR = {"fd": 1e-5}


def closed_loop_main(out: str = "results/modes", n: int = 7) -> dict:
    """Closed-loop eigenvalues against the PDE's; table, figure and JSON into ``out``."""
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    studies = [
        closed_loop_convergence(PAPER, make(), CLOSED_LOOP_FAMILIES, n=n, label=lab)
        for lab, make in CLOSED_LOOP_LAWS.items()
    ]
    md = [
        "| law | family | sizes N | max rel. error at the finest N | observed orders (min … max over the 7) |",
        "|---|---|---|---|---|",
    ]
    orders = {}
    for st in studies:
        for fam, f in st.families.items():
            floor = CLOSED_LOOP_FLOOR.get(fam.split(":")[0], FLOOR)
            o = [v for v in observed_orders(f["sizes"], f["errors"], floor) if v is not None]
            orders[(st.law, fam)] = o
            rng = f"{min(o):.2f} … {max(o):.2f}" if o else "no convergence"
            md.append(
                f"| {st.law} | {fam.replace(':{n}', '')} | {', '.join(map(str, f['sizes']))} | "
                f"{np.max(f['errors'][-1]):.2e} | {rng} |"
            )
    write_text(outdir / "closed_loop_convergence.md", "\n".join(md) + "\n")
    write_json(outdir / "closed_loop_convergence.json", [st.to_dict() for st in studies], indent=2)
    figure = atomic_savefig(
        closed_loop_convergence_plot(studies, orders), outdir / "closed_loop_convergence.png", dpi=110
    )
    return {"studies": studies, "figure": str(figure), "table": "\n".join(md), "orders": orders}


if __name__ == "__main__":  # pragma: no cover
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/modes")
    ap.add_argument("--closed-loop", action="store_true", help="closed-loop eigenvalues against the PDE instead")
    args = ap.parse_args()
    if args.closed_loop:
        res = closed_loop_main(args.out)
        print(res["table"])
        print("wrote", res["figure"])
        raise SystemExit(0)
    res = main(quick=args.quick, out=args.out)
    for fam, o in res["observed_orders"].items():
        print(
            f"{fam.replace(':{n}', ''):<26} observed orders {['–' if v is None else round(v, 2) for v in o]}"
            f"  (reference {res['reference_orders'].get(fam, '–')}); finest max rel. error "
            f"{res['finest_max_rel_error'][fam]:.2e}"
        )
    print("wrote", res["figure"])
