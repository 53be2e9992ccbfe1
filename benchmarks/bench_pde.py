"""Benchmark: the PDE model's closed-loop eigenvalues and frequency response (docs/model.md §6).

Targets: ``closed_loop_poles(pde, BoundaryPD(), n=40)`` < 1 s and a 1000-point
``frequency_response`` < 1 s. Baseline in the same process: the same two questions asked of
``fem:40`` (dense eigenvalues of its closed loop; the Schur-based response).

    PYTHONPATH=$PWD OPENBLAS_NUM_THREADS=1 python benchmarks/bench_pde.py
"""

import time

import numpy as np

import flexmodal as fm
from flexmodal.analysis import closed_loop_poles, frequency_response
from flexmodal.controllers import BoundaryPD


def best_of(f, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    p = fm.PAPER
    pde, fem = fm.pde_model(p), fm.fem_model(p, 40)
    law = BoundaryPD()
    omega = np.logspace(-1, 4, 1000)
    t_cl = best_of(lambda: closed_loop_poles(pde, law, n=40))
    t_fr = best_of(lambda: frequency_response(pde, omega))
    b_cl = best_of(lambda: closed_loop_poles(fem, law))
    b_fr = best_of(lambda: frequency_response(fem, omega, outputs=["theta", "lL", "yL", "lxxx_L", "lxx_0"]))
    print(
        f"closed_loop_poles(pde, BoundaryPD(), n=40): {t_cl:.3f} s  (target < 1 s; fem:40 all poles {b_cl:.3f} s,"
        f" ratio {t_cl / b_cl:.2f})"
    )
    print(
        f"frequency_response(pde, 1000 points, 4 inputs x 9 outputs): {t_fr:.4f} s  (target < 1 s; fem:40 "
        f"{b_fr:.4f} s, ratio {t_fr / b_fr:.2f})"
    )


if __name__ == "__main__":
    main()
