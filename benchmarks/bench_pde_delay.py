"""Benchmark: the delayed PDE loop (docs/model.md §6.7, docs/spillover.md §10).

Targets: ``pde_model(p).delay_margin(law)`` < 5 s; every root of a box holding about 200 roots
< 5 s. Baseline in the same process: ``analysis.delay_margin`` on ``fem:20`` (the ODE margin of
the same law, exact for that grid).

    python benchmarks/bench_pde_delay.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import flexmodal as fm
from flexmodal.analysis import delay_margin
from flexmodal.controllers import BoundaryPD


def best_of(f, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    no_m = BoundaryPD(tip_rate_term=False)
    for c in (1e-4, 1e-3):
        p = fm.PAPER.with_(kelvin_voigt=c)
        pde = fm.pde_model(p)
        fem = fm.build_model("fem:20", p)
        for label, law in (("BoundaryPD", BoundaryPD()), ("BoundaryPD/no-m", no_m)):
            t, m = best_of(lambda law=law, pde=pde: pde.delay_margin(law), args.repeat)
            b, mb = best_of(lambda law=law, fem=fem: delay_margin(fem, law), args.repeat)
            print(
                f"c = {c:g}: PDE delay_margin({label}) = {1e3 * m.delay:.4g} ms in {t:.3f} s (target < 5 s; "
                f"fem:20 {1e3 * mb.delay:.4g} ms in {b:.3f} s, ratio {t / b:.2f})"
            )
    cases = [
        ("undamped, BoundaryPD, h = 0.1 ms", fm.PAPER, BoundaryPD(), 1e-4, (-200.0, 3.2e5)),
        ("c = 1e-4, BoundaryPD/no-m, h = 1 ms", fm.PAPER.with_(kelvin_voigt=1e-4), no_m, 1e-3, (-3000.0, 5.5e5)),
    ]
    for label, p, law, h, box in cases:
        pde = fm.pde_model(p)
        t, r = best_of(lambda pde=pde, law=law, h=h, box=box: pde.closed_loop_poles(law, delay=h, box=box), args.repeat)
        print(f"{label}, box {box}: {r.size} roots in {t:.3f} s (target: 200 roots < 5 s)")


if __name__ == "__main__":
    main()
