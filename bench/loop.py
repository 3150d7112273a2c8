"""Wall time of one closed-loop run: the compiled kernel, and the plain-Python oracle loop for scale.

PUMA 600, thesis trajectory at its own speed (183 samples of 16 ms, RK4 at
2 ms), one core.  Medians over ``RUNS`` runs after a warm-up run (numba
compilation or cache load, the identifier's cached settings).  Also splits
the compiled run into its Python set-up and the kernel call.  Prints; asserts
nothing (benchmarks report figures; tests never assert wall time).  Figures are quoted in docs/plant.md.

    .venv/bin/python bench/loop.py [RUNS]
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from oracle_loop import oracle_loop  # noqa: E402 - the oracle lives with the tests

from archsim.loop.config import LoopConfig  # noqa: E402
from archsim.loop.run import _run_compiled, setup, simulate  # noqa: E402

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
    print(f"{'case':<26} {'compiled ms':>12} {'runs/s':>8} {'oracle ms':>10} {'speed-up':>9}")
    for name, cfg in CASES.items():
        simulate(cfg)  # warm-up: compilation or cache load, the identifier's settings
        t_kernel = median_s(lambda c=cfg: simulate(c), runs)
        run = setup(cfg)
        t_oracle = median_s(lambda r=run: oracle_loop(r), max(3, runs // 5))
        print(f"{name:<26} {t_kernel * 1e3:12.2f} {1.0 / t_kernel:8.0f} {t_oracle * 1e3:10.2f} "
              f"{t_oracle / t_kernel:8.1f}x")
    cfg = LoopConfig()
    t_setup = median_s(lambda: setup(cfg), runs)
    run = setup(cfg)
    t_call = median_s(lambda: _run_compiled(run, False), runs)
    print(f"\ndefault config: set-up {t_setup * 1e3:.2f} ms + compiled loop {t_call * 1e3:.2f} ms "
          "(+ result assembly)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
