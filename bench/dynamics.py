"""Cost of the plant: numba kernels (archsim.dynamics.fastdyn) against the Pinocchio reference path.

Prints median wall times; asserts nothing (benchmarks report figures; tests never assert wall time).

    .venv/bin/python bench/dynamics.py
"""

from __future__ import annotations

import platform
import time

import numpy as np
import pinocchio as pin
from numba import njit

from archsim.dynamics import fastdyn, integrate
from archsim.dynamics.robot import build_model, load_robot

SAMPLE_S = 0.016
RUN_S = 2.7  # a closed-loop run of the thesis trajectory


@njit(cache=True)
def _fd_from_numba(arm, q, qd, tau, n_calls):
    """``n_calls`` forward-dynamics calls made from compiled code (no Python dispatch)."""
    acc = 0.0
    for _ in range(n_calls):
        acc += fastdyn.forward_dynamics(arm, q, qd, tau)[0]
    return acc


def _median_us(fn, n_inner: int, n_repeat: int = 15) -> float:
    """Median over ``n_repeat`` batches of the time per call, in microseconds."""
    fn()
    times = []
    for _ in range(n_repeat):
        t0 = time.perf_counter()
        for _ in range(n_inner):
            fn()
        times.append((time.perf_counter() - t0) / n_inner)
    return float(np.median(times)) * 1e6


def main() -> None:
    spec = load_robot("puma600")
    model = build_model(spec)
    data = model.createData()
    arm = fastdyn.pack(spec, viscous_nms_rad=1.0)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.0, 1.0, spec.n)
    qd = rng.uniform(-1.0, 1.0, spec.n)
    tau = rng.uniform(-100.0, 100.0, spec.n)
    b = arm.viscous
    n_loop = 2000
    _fd_from_numba(arm, q, qd, tau, 10)

    print(f"plant cost, {spec.name} (n = {spec.n}), {platform.processor() or platform.machine()}; median of 15 batches")
    print("per forward-dynamics call:")
    fd_py = _median_us(lambda: fastdyn.forward_dynamics(arm, q, qd, tau), 5000)
    fd_nb = _median_us(lambda: _fd_from_numba(arm, q, qd, tau, n_loop), 20) / n_loop
    aba = _median_us(lambda: pin.aba(model, data, q, qd, tau - b * qd), 5000)
    print(f"  fastdyn.forward_dynamics, called from Python  {fd_py:8.2f} us")
    print(f"  fastdyn.forward_dynamics, called from numba   {fd_nb:8.2f} us")
    print(f"  pin.aba, called from Python                   {aba:8.2f} us")
    print(f"per {SAMPLE_S * 1e3:.0f} ms sample (RK4, zero-order hold), and per {RUN_S} s run ({RUN_S / SAMPLE_S:.0f} samples):")
    for n_sub in (4, 8, 16):  # the default 4 ms step, 2 ms and 1 ms
        dt_s = SAMPLE_S / n_sub
        fast = _median_us(lambda: integrate.rk4_zoh(arm, q, qd, tau, dt_s, n_sub), 1000)
        ref = _median_us(lambda: integrate.rk4_zoh_pin(model, data, q, qd, tau, dt_s, n_sub, viscous=b), 50)
        per_run = RUN_S / SAMPLE_S * 1e-3
        print(
            f"  dt = {dt_s * 1e3:.0f} ms (n_sub = {n_sub:2d}): integrate.rk4_zoh {fast:8.1f} us ({fast * per_run:6.1f} ms/run)"
            f"   rk4_zoh_pin {ref:8.1f} us ({ref * per_run:6.1f} ms/run)   ratio {ref / fast:5.1f}"
        )


if __name__ == "__main__":
    main()
