"""archsim's compiled closed loop side by side with the same computed-torque job hand-written on Pinocchio.

The job: the PUMA 600 on the thesis trajectory at its own
speed, T = 16 ms, computed torque with the exact model
``tau = M(q) (qdd_d + K1 e' + K2 e) + h(q, qd)`` (K1 = 2 w, K2 = w^2,
w = 10 rad/s, as ``--controller ct``), the torque held over each sample and
the plant integrated by classical RK4 at the loop's default step (4 ms, 4 steps
per sample: docs/plant.md, "The step"), no delay,
no noise.  The hand-written loop is what a user would write with Pinocchio
alone: ``pin.crba`` and ``pin.nonLinearEffects`` for the law, ``pin.aba`` in
every RK4 stage, NumPy in between.  archsim runs it as
``simulate(LoopConfig(controller="ct"))``.

Both must give the same tracking error: the largest difference of the joint
errors over the run is held to :data:`TOLERANCE_RAD` (archsim's compiled
dynamics equal Pinocchio's to about 1e-12, tests/test_dynamics.py; the loop
adds no numerics of its own).  Prints ms per run for both (medians); asserts
only that agreement (benchmarks report figures; tests never assert wall time).

    .venv/bin/python bench/pinocchio_loop.py [RUNS]
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np
import pinocchio as pin

from archsim.dynamics import integrate
from archsim.dynamics.robot import build_model
from archsim.loop.config import LoopConfig
from archsim.loop.run import context, simulate

#: Largest allowed difference between the two loops' joint errors, rad (over every sample and joint).
TOLERANCE_RAD = 1e-9


def pinocchio_loop(cfg: LoopConfig) -> np.ndarray:
    """The computed-torque job on Pinocchio alone: the joint positions (K+1, n) at the sample instants."""
    ctx = context(cfg.robot, cfg.trajectory, cfg.speed_m_s, cfg.timing.period_s)
    model = build_model(ctx.spec)   # the plant and, exact model, the controller's
    data = model.createData()
    period = cfg.timing.period_s
    n_sub = integrate.substeps(period, cfg.substep_s)  # the loop's own step rule (frictionless arm)
    h = period / n_sub
    k1, k2 = 2.0 * cfg.omega_rad_s, cfg.omega_rad_s**2
    q, qd = ctx.q_des[0].copy(), np.zeros(model.nv)
    qs = [q.copy()]
    for k in range(len(ctx.t_s) - 1):
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        acc = ctx.qdd_des[k] + k1 * (ctx.qd_des[k] - qd) + k2 * (ctx.q_des[k] - q)
        tau = mass @ acc + pin.nonLinearEffects(model, data, q, qd)
        for _ in range(n_sub):  # classical RK4 under the held torque
            a1 = pin.aba(model, data, q, qd, tau).copy()
            v2 = qd + 0.5 * h * a1
            a2 = pin.aba(model, data, q + 0.5 * h * qd, v2, tau).copy()
            v3 = qd + 0.5 * h * a2
            a3 = pin.aba(model, data, q + 0.5 * h * v2, v3, tau).copy()
            v4 = qd + h * a3
            a4 = pin.aba(model, data, q + h * v3, v4, tau).copy()
            q = q + h / 6.0 * (qd + 2.0 * v2 + 2.0 * v3 + v4)
            qd = qd + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        qs.append(q.copy())
    return np.array(qs)


def _median_ms(fn, runs: int) -> float:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def compare(runs: int = 10) -> dict:
    """Both loops on the job: ms per run (medians of ``runs`` after a warm-up) and their largest error difference."""
    cfg = LoopConfig(controller="ct")
    ours = simulate(cfg)  # warm-up: numba cache load
    theirs = pinocchio_loop(cfg)
    if theirs.shape != ours.q_rad.shape:
        raise SystemExit(f"the loops ran different lengths: {theirs.shape} vs {ours.q_rad.shape}")
    err_ours = ours.q_des_rad - ours.q_rad
    err_theirs = ours.q_des_rad - theirs
    return {
        "samples": len(ours.t_s) - 1,
        "archsim_ms": _median_ms(lambda: simulate(cfg), max(runs, 20)),
        "pinocchio_ms": _median_ms(lambda: pinocchio_loop(cfg), runs),
        "max_error_archsim_rad": float(np.max(np.abs(err_ours))),
        "max_error_pinocchio_rad": float(np.max(np.abs(err_theirs))),
        "max_difference_rad": float(np.max(np.abs(err_ours - err_theirs))),
    }


def figures(runs: int = 10) -> list[dict]:
    """The comparison as rows of the ``make bench`` summary (bench/run.py)."""
    r = compare(runs)
    same = r["max_difference_rad"] <= TOLERANCE_RAD
    return [
        {"figure": "computed-torque run, archsim compiled loop", "measured": f"{r['archsim_ms']:.1f} ms",
         "target": f"faster than Pinocchio by hand ({r['pinocchio_ms']:.0f} ms)",
         "met": r["archsim_ms"] < r["pinocchio_ms"]},
        {"figure": "same tracking error as the Pinocchio loop", "measured": f"{r['max_difference_rad']:.1e} rad",
         "target": f"<= {TOLERANCE_RAD:.0e} rad", "met": same},
    ]


def main(runs: int = 10) -> int:
    r = compare(runs)
    step_ms = LoopConfig().substep_s * 1e3
    print(f"computed torque, PUMA 600, thesis trajectory, T = 16 ms, RK4 at {step_ms:g} ms: {r['samples']} samples; "
          f"medians of {runs}+ runs after a warm-up")
    print(f"{'loop':<34}{'ms per run':>12}{'max |e| rad':>14}")
    print(f"{'archsim (compiled, fastdyn)':<34}{r['archsim_ms']:>12.2f}{r['max_error_archsim_rad']:>14.6f}")
    print(f"{'hand-written on Pinocchio':<34}{r['pinocchio_ms']:>12.2f}{r['max_error_pinocchio_rad']:>14.6f}")
    ok = r["max_difference_rad"] <= TOLERANCE_RAD
    print(f"speed-up {r['pinocchio_ms'] / r['archsim_ms']:.1f}x; largest difference of the joint errors "
          f"{r['max_difference_rad']:.2e} rad ({'within' if ok else 'BEYOND'} {TOLERANCE_RAD:.0e} rad)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 10))
