"""Timings of the modal computations: ``python benchmarks/bench_modes.py [--repeat 7]``.

Each case is timed as the best of several repeats (``time.perf_counter``). The model cases include
building the model and its 10 lowest nonzero frequencies (``natural_frequencies`` uses sparse
shift-invert ``eigsh`` above 300 degrees of freedom); the baseline, in the same process, is a dense
``scipy.linalg.eigh`` of the same (M, K), without the build.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.linalg as sla

from flexmodal import PAPER, exact_frequencies, fd_model, fem_model


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def model_case(build, repeat: int):
    def run():
        s = build()
        return s, s.natural_frequencies(10)

    t_model, (s, w) = best_of(run, repeat)
    M, K = s.M.toarray(), s.K.toarray()
    t_dense, lam = best_of(lambda: sla.eigh(K, M, eigvals_only=True), repeat)
    w_dense = np.sqrt(np.abs(lam[1:11]))
    return s, t_model, t_dense, np.max(np.abs(w - w_dense) / w_dense)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args(argv)
    r = args.repeat

    rows = []
    t, _ = best_of(lambda: exact_frequencies(PAPER, 50), r)
    rows.append(("exact_frequencies(PAPER, 50)", t, 0.1, None, None))
    for label, build, target in (
        ("fem_model(PAPER, 200) + 10 modes", lambda: fem_model(PAPER, 200), 0.5),
        ("fd_model(PAPER, 400) + 10 modes", lambda: fd_model(PAPER, 400), None),
    ):
        s, t_model, t_dense, diff = model_case(build, r)
        rows.append((f"{label} [{s.n_dof} dof]", t_model, target, t_dense, diff))

    print(f"best of {r} repeats (time.perf_counter)")
    print(f"{'case':<44} {'time [s]':>10} {'target':>8} {'dense eigh [s]':>15} {'dense/ours':>11} {'max rel diff':>13}")
    ok = True
    for label, t, target, t_dense, diff in rows:
        tgt = "-" if target is None else f"< {target:g}"
        dense = "" if t_dense is None else f"{t_dense:>15.4f} {t_dense / t:>11.1f} {diff:>13.1e}"
        flag = "" if target is None or t < target else "  MISSED"
        ok &= not flag
        print(f"{label:<44} {t:>10.4f} {tgt:>8} {dense}{flag}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
