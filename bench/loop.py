"""Wall time of one closed-loop run: the compiled kernel, and the plain-Python oracle loop for scale.

PUMA 600, thesis trajectory at its own speed (183 samples of 16 ms, RK4 at
the default 4 ms), one core.  Medians over ``RUNS`` runs after a warm-up run (numba
compilation or cache load, the identifier's cached settings).  Then the
default run (ACTC with the Kalman identifier) split into its Python set-up,
the compiled call, and within that call the plant (the same ``rk4_zoh`` calls
on the run's own states and torques, from compiled code): what share of a run
the dynamics are.  Times are wall and CPU time of this process (the CPU figure
does not count waiting for a core on a shared machine).  Prints; asserts
nothing (benchmarks report figures; tests never assert wall time).  Figures are quoted in docs/plant.md.

    .venv/bin/python bench/loop.py [RUNS]
"""

from __future__ import annotations

import statistics
import sys
import time
from functools import lru_cache
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from oracle_loop import oracle_loop  # noqa: E402 - the oracle lives with the tests

from archsim.dynamics.integrate import rk4_zoh  # noqa: E402
from archsim.loop.config import LoopConfig  # noqa: E402
from archsim.loop.run import _run_compiled, setup, simulate  # noqa: E402

CASES = {
    "actc, kalman (default)": LoopConfig(),
    "actc, thesis RLS": LoopConfig(identifier="thesis"),
    "actc, frozen": LoopConfig(identifier="frozen"),
    "ct (nominal model)": LoopConfig(controller="ct"),
}
#: The target for one ACTC run after compilation.
TARGET_MS = 4.0


@njit(cache=True)
def plant_only(arm, q_log, qd_log, tau, h_s, n_sub):
    """The kernel's plant work of a run: one ``rk4_zoh`` per sample from the logged state under its torque."""
    acc = 0.0
    for k in range(tau.shape[0]):
        q, qd = rk4_zoh(arm, q_log[k], qd_log[k], tau[k], h_s, n_sub)
        acc += q[0] + qd[0]
    return acc


def median_s(fn, runs: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(runs):
        t0 = clock()
        fn()
        times.append(clock() - t0)
    return statistics.median(times)


def both_ms(fn, runs: int) -> tuple[float, float]:
    """(wall, CPU) medians in ms."""
    return median_s(fn, runs) * 1e3, median_s(fn, runs, time.process_time) * 1e3


@lru_cache(maxsize=None)
def breakdown(runs: int = 50) -> dict:
    """The default ACTC run: simulate, its set-up, the compiled call, and the plant inside that call (ms)."""
    cfg = LoopConfig()
    result = simulate(cfg)  # warm-up
    run = setup(cfg)
    args = (run.plant_arm, np.ascontiguousarray(result.q_rad[:-1]), np.ascontiguousarray(result.qd_rad_s[:-1]),
            np.ascontiguousarray(result.tau_nm), run.h_s, run.n_sub)
    plant_only(*args)
    out = {"samples": len(result.tau_nm), "fd_calls": 4 * run.n_sub * len(result.tau_nm)}
    for name, fn in (("simulate", lambda: simulate(cfg)), ("setup", lambda: setup(cfg)),
                     ("kernel", lambda: _run_compiled(run, False)), ("plant", lambda: plant_only(*args))):
        out[name + "_wall_ms"], out[name + "_cpu_ms"] = both_ms(fn, runs)
    return out


def figures(runs: int = 50) -> list[dict]:
    """Rows of the ``make bench`` summary (bench/run.py)."""
    b = breakdown(runs)
    share = b["plant_cpu_ms"] / b["kernel_cpu_ms"]
    return [
        {"figure": "one ACTC run after compilation (simulate, default)",
         "measured": f"{b['simulate_wall_ms']:.2f} ms wall, {b['simulate_cpu_ms']:.2f} ms CPU",
         "target": f"<= {TARGET_MS:g} ms", "met": b["simulate_cpu_ms"] <= TARGET_MS},
        {"figure": "  of which the compiled loop / the plant dynamics",
         "measured": f"{b['kernel_cpu_ms']:.2f} / {b['plant_cpu_ms']:.2f} ms CPU ({share:.0%} dynamics)",
         "target": "(what remains)", "met": None},
    ]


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
    b = breakdown(max(runs, 50))
    print(f"\ndefault config ({b['samples']} samples, {b['fd_calls']} forward-dynamics calls), ms wall / CPU:")
    for name, what in (("simulate", "simulate()"), ("setup", "  Python set-up"), ("kernel", "  compiled loop"),
                       ("plant", "    of which the plant (rk4_zoh)")):
        print(f"  {what:<34}{b[name + '_wall_ms']:8.2f} {b[name + '_cpu_ms']:8.2f}")
    share = b["plant_cpu_ms"] / b["kernel_cpu_ms"]
    print(f"  the dynamics are {share:.0%} of the compiled loop, {b['plant_cpu_ms'] / b['simulate_cpu_ms']:.0%} of "
          f"a run ({b['plant_cpu_ms'] * 1e3 / b['fd_calls']:.2f} us per forward-dynamics call); target "
          f"<= {TARGET_MS:g} ms per run")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
