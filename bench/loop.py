"""Wall time of one closed-loop run, compiled kernel against the Python reference loop.

PUMA 600, thesis trajectory at its own speed (183 samples of 16 ms, RK4 at
2 ms), one core.  Medians over ``RUNS`` runs after a warm-up run (numba
compilation or cache load, the identifier's cached settings).  Also splits
the numba run into its Python set-up and the kernel call.  Prints; asserts
nothing (STYLE.md point 10).  Figures are quoted in docs/plant.md.

    .venv/bin/python bench/loop.py [RUNS]
"""

from __future__ import annotations

import statistics
import sys
import time
from dataclasses import replace

from archsim.loop.run import LoopConfig, _loop_numba, _setup, simulate

CASES = {
    "actc, kalman (default)": LoopConfig(),
    "actc, thesis RLS": LoopConfig(identifier="thesis"),
    "actc, frozen": LoopConfig(identifier="frozen"),
    "ct (nominal model)": LoopConfig(controller="ct"),
}


def median_s(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(runs: int = 30) -> None:
    print(f"one closed-loop run, PUMA 600, thesis trajectory; median of {runs} runs after a warm-up")
    print(f"{'case':<26} {'engine':<7} {'ms/run':>8} {'runs/s':>8} {'speed-up':>9}")
    for name, cfg in CASES.items():
        per_engine = {}
        for engine in ("numba", "python"):
            c = replace(cfg, engine=engine)
            simulate(c)  # warm-up
            per_engine[engine] = median_s(lambda c=c: simulate(c), runs)
        for engine, t in per_engine.items():
            gain = f"{per_engine['python'] / t:8.1f}x" if engine == "numba" else ""
            print(f"{name:<26} {engine:<7} {t * 1e3:8.2f} {1.0 / t:8.0f} {gain:>9}")
    cfg = LoopConfig()
    setup = median_s(lambda: _setup(cfg), runs)
    run = _setup(cfg)
    kernel = median_s(lambda: _loop_numba(run), runs)
    print(f"\ndefault config, numba engine: set-up {setup * 1e3:.2f} ms + loop {kernel * 1e3:.2f} ms "
          "(+ result assembly)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
