"""Timing of a parallel gain sweep: ``python benchmarks/bench_sweep.py [--workers 2] [--repeat 3]``.

A 1000-point (kp, kd) grid of closed-loop poles of BoundaryPD on FEM-20
(:func:`flexmodal.spillover.gain_sweep`: one dense eigenvalue problem of 83 states per point),
timed serially and with ``--workers`` local processes in the same process, best of ``--repeat``
(``time.perf_counter``). The module's model cache is cleared before every timing, so each one
includes building the model (once per process). The two tables must be equal, point by point;
the exit status is 1 if they are not.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one BLAS thread per process: workers do not contend
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from flexmodal import spillover

SPEC = "fem:20"
KPS = np.linspace(5.0, 200.0, 40)
KDS = np.linspace(1.0, 100.0, 25)  # 40 x 25 = 1000 points


def timed(workers, repeat):
    best, table = np.inf, None
    for _ in range(repeat):
        spillover.clear_model_cache()
        t0 = time.perf_counter()
        table = spillover.gain_sweep(SPEC, KPS, KDS, workers=workers)
        best = min(best, time.perf_counter() - t0)
    return best, table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    load0 = os.getloadavg()[0]
    spillover.gain_sweep(SPEC, KPS[:2], KDS[:2])  # warm-up: imports, first model build
    t_serial, serial = timed(None, args.repeat)
    t_par, par = timed(args.workers, args.repeat)

    n = len(serial)
    same_points = [(a["kp"], a["kd"]) for a in serial] == [(b["kp"], b["kd"]) for b in par]
    mr_s = np.array([r["max_real"] for r in serial])
    mr_p = np.array([r["max_real"] for r in par])
    equal = same_points and np.array_equal(mr_s, mr_p) and [r["stable"] for r in serial] == [r["stable"] for r in par]
    print(
        f"{n}-point (kp, kd) sweep of BoundaryPD closed-loop poles on {SPEC}, best of {args.repeat} "
        f"(os.cpu_count() = {os.cpu_count()}, 1-min load average before / after: {load0:.2f} / "
        f"{os.getloadavg()[0]:.2f})"
    )
    if load0 > 0.5:
        print("warning: the machine was busy before the benchmark started; the parallel timing is not representative")
    print(f"{'serial':<22} {t_serial:8.3f} s   {1e3 * t_serial / n:6.2f} ms/point")
    print(f"{f'{args.workers} workers':<22} {t_par:8.3f} s   {1e3 * t_par / n:6.2f} ms/point")
    print(f"{'speed-up serial/parallel':<22} {t_serial / t_par:8.2f}x")
    print(
        f"stable points: {int(sum(r['stable'] for r in serial))}/{n}; max Re range "
        f"[{mr_s.min():.4g}, {mr_s.max():.4g}] 1/s"
    )
    if equal:
        print("tables equal: yes (same points, identical max Re and verdicts)")
    else:
        diff = np.max(np.abs(mr_s - mr_p)) if mr_s.shape == mr_p.shape else float("nan")
        print(f"tables equal: NO (same points: {same_points}, max |difference| of max Re {diff:.3g})")
    return 0 if equal else 1


if __name__ == "__main__":
    raise SystemExit(main())
