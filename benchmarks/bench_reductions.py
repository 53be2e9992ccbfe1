"""flexmodal's balanced truncation against pyMOR's reductors on fem:40:
``python benchmarks/bench_reductions.py [--repeat 2] [--json FILE]`` (needs flexmodal[pymor]).

Every reduction keeps the hub's rigid mode exactly and reduces the elastic part with modal damping
zeta = 0.005 (docs/reductions.md §3, §8): flexmodal's ``balanced`` (square-root BT, scipy) and
``pymor_reduce`` with pyMOR's BT, LQG-BT, IRKA and SOBT, at r = 4, 8, 12 elastic states. For
each: the sampled H-infinity error of the elastic part (all four inputs, all measurements; 4000
log-spaced frequencies over 0.1 ... 10 omega_max plus every pole frequency of the full and the
reduced models), the first three natural frequencies against fem:40's, and the time to reduce
(best of ``--repeat`` runs, from the model, modal split included). Last, pyMOR's BT on the model
as it is (rigid double integrator, undamped elastic modes), to show why the split is needed.
"""

from __future__ import annotations

import argparse
import os
import platform
import warnings

import numpy as np
from bench_modes import best_of  # the same timing in every benchmark (script folder on sys.path)
from pymor.core.logger import set_log_levels

import flexmodal as fm
from flexmodal.io import write_json
from flexmodal.lti import frequency_response
from flexmodal.pymor_bridge import pymor_reduce
from flexmodal.pymor_models import pymor_reductors
from flexmodal.reductions.balancing import BalancedTruncation, modal_split

SIZES = (4, 8, 12)
METHODS = ("flexmodal balanced", "pyMOR BT", "pyMOR LQG-BT", "pyMOR IRKA", "pyMOR SOBT")
ZETA = 0.005


def reducer(method, model, r):
    if method == "flexmodal balanced":
        return lambda: fm.balanced(model, r, zeta=ZETA)
    kind = {"pyMOR BT": "bt", "pyMOR LQG-BT": "lqgbt", "pyMOR IRKA": "irka", "pyMOR SOBT": "sobt"}[method]
    return lambda: pymor_reduce(model, r, kind, zeta=ZETA)


def elastic(sys):
    """(A, B, C, 0) of the states after the rigid pair (every reduction here puts it first)."""
    return sys.A[2:, 2:], sys.B[2:], sys.C[:, 2:], np.zeros_like(sys.D)


def sampled_hinf(full, roms):
    peaks = [np.abs(np.linalg.eigvals(full[0]).imag)] + [np.abs(np.linalg.eigvals(e[0]).imag) for e in roms]
    peaks = np.concatenate(peaks)
    wmax = np.abs(np.linalg.eigvals(full[0])).max()
    omega = np.unique(np.r_[np.logspace(-1, np.log10(10 * wmax), 4000), peaks[peaks > 0]])
    G = frequency_response(full, omega)
    out = []
    for e in roms:
        d = G - frequency_response(e, omega)
        out.append(float(np.linalg.svd(np.moveaxis(d, 2, 0), compute_uv=False).max()))
    return out


def unsplit_bt(model):
    """PyMOR's BT on the model as it is: rigid double integrator, undamped elastic modes."""
    bt = pymor_reductors()[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            rom = bt(model.to_pymor().to_lti()).reduce(8)
            lam = np.linalg.eigvals(fm.from_pymor(rom, model).A)
            result = f"returned; its largest real part is {lam.real.max():.3g} 1/s"
        except Exception as exc:  # report what pyMOR does, whatever it is
            result = f"{type(exc).__name__}: {str(exc).splitlines()[0][:160]}"
    return result, [str(w.message).split("\n")[0][:120] for w in caught][:3]


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            return next(ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or "unknown cpu"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--json", default=None, help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    set_log_levels({"pymor": "ERROR"})
    warnings.simplefilter("ignore")
    model = fm.fem_model(fm.PAPER, 40)
    w_full = model.natural_frequencies(3)
    split = modal_split(model, ZETA)
    full = (split.A, split.B, split.C, np.zeros_like(split.D))
    bt = BalancedTruncation(model, ZETA)
    rows = []
    for r in SIZES:
        timed = {m: best_of(reducer(m, model, r), args.repeat) for m in METHODS}
        errs = sampled_hinf(full, [elastic(timed[m][1]) for m in METHODS])
        for (m, (t, rom)), e in zip(timed.items(), errs, strict=True):
            assert np.array_equal(rom.A[:2, :2], split.A_rigid)  # the rigid pair, exactly
            w = rom.natural_frequencies(3)
            rows.append(
                {
                    "r": r,
                    "method": m,
                    "hinf": e,
                    "time_s": t,
                    "omega": w.tolist(),
                    "omega_rel_err": ((w - w_full[: len(w)]) / w_full[: len(w)]).tolist(),
                    "max_re": float(np.linalg.eigvals(rom.A[2:, 2:]).real.max()),
                }
            )
    unsplit, unsplit_warn = unsplit_bt(model)
    machine = f"{platform.machine()}, {cpu_name()}, {len(os.sched_getaffinity(0))} cores"
    print(f"fem:40 (81 dof, {2 * model.n_dof - 2} elastic states), zeta = {ZETA}; machine: {machine}")
    print(f"fem:40 frequencies [rad/s]: {', '.join(f'{x:.4f}' for x in w_full)}")
    print("| r | method | sampled H∞ error | BT bound 2Σσ | ω1, ω2, ω3 [rad/s] (rel. error vs fem:40) | time [s] |")
    print("|---|---|---|---|---|---|")
    t_ours = {row["r"]: row["time_s"] for row in rows if row["method"] == METHODS[0]}
    for row in rows:
        ws = ", ".join(f"{x:.4f} ({e:+.1e})" for x, e in zip(row["omega"], row["omega_rel_err"], strict=True))
        bound = f"{bt.error_bound(row['r']):.3e}" if row["method"] in METHODS[:2] else ""
        ratio = row["time_s"] / t_ours[row["r"]]
        print(
            f"| {row['r']} | {row['method']} | {row['hinf']:.3e} | {bound} | {ws} | "
            f"{row['time_s']:.3f} ({ratio:.2f}x) |"
            + ("" if row["max_re"] < 0 else f" unstable: max Re {row['max_re']:.3g}")
        )
    print(f"pyMOR BT on fem:40 unsplit (rigid mode, no damping): {unsplit}")
    for w in unsplit_warn:
        print(f"  warning: {w}")
    if args.json:
        write_json(args.json, {"machine": machine, "rows": rows, "unsplit_bt": unsplit})


if __name__ == "__main__":
    main()
