"""Benchmark: what a Loop adds to a run (docs/simulation.md §6-§7).

Target (the loop issue): a loop adds at most 3x to an ideal run's time on FD-100. Baseline in the
same process: the ideal run of the same model, law and scenario. Each ratio is the median of
interleaved repetitions, with the spread (min-max).

    python benchmarks/bench_loop.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import flexmodal as fm
from flexmodal.controllers import BoundaryPD

LOOPS = {
    "T = 1 ms": fm.Loop(sample_time=1e-3),
    "T = 1 ms, h = 0.5 ms, |tau| <= 5": fm.Loop(sample_time=1e-3, delay=5e-4, saturation={"tau": 5.0}),
    "T = 1 ms, encoder, noise, differenced rates": fm.Loop(
        sample_time=1e-3,
        quantization={"theta": fm.loop.encoder(20000)},
        noise={"lxxx_L": 1e-3},
        seed=1,
        rate_estimate="difference:0.002",
    ),
}


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    p = fm.PAPER.with_(kelvin_voigt=1e-3)  # undamped, no sampled loop of these laws is stable (§7)
    law = BoundaryPD(tip_rate_term=False)
    for spec in ("fd:100", "fd:100/node"):
        model = fm.build_model(spec, p)

        def run(loop, model=model):
            return fm.simulate(model, law, 20.0, dt=5e-4, disturbance="constant", loop=loop)

        run(None)  # warm-up (casadi kernels, caches)
        ideal, rows = [], {k: [] for k in LOOPS}
        for _ in range(args.repeat):  # interleaved
            ideal.append(timed(lambda run=run: run(None)))
            for k, lp in LOOPS.items():
                rows[k].append(timed(lambda run=run, lp=lp: run(lp)))
        base = statistics.median(ideal)
        print(f"{spec}, BoundaryPD without m*lxxxt, c = 1e-3, 20 s: ideal run {base:.3f} s (median of {args.repeat})")
        for k, ts in rows.items():
            ratios = [t / b for t, b in zip(ts, ideal, strict=True)]
            print(
                f"  {k}: {statistics.median(ts):.3f} s, ratio {statistics.median(ratios):.1f} "
                f"(spread {min(ratios):.1f}-{max(ratios):.1f}; target <= 3)"
            )


if __name__ == "__main__":
    main()
