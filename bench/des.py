"""DES benchmark: what a schedule costs, against its pattern.

Prints, per shipped architecture, the in-process cost of ``archsim.arch.schedule``
(simulation + result) at K = 100 and K = 5000 samples with the periodic
shortcut, the ratio against the target (K = 5000 at most 1.5x K = 100), where the
schedule locked, and the full simulation (every sample) for comparison; then
the scheduling the demo does (``make demo``: every shipped architecture at the
default 100 samples, as ``archsim compare`` resolves them), with the shortcut
and without, and optionally the demo's total wall time (``--demo``: ``archsim
compare workloads/architectures/*.toml --speeds 1.25,1.5,2.5,3.5,4.25`` with a
fresh store, output folder and schedule cache).  Asserts nothing (benchmarks
report figures; tests never assert wall time).  Run on its own:
``python bench/des.py [--demo] [--full]``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from archsim.arch import build_plan, load_config, run_plan  # noqa: E402
from archsim.des.simulation import Simulation  # noqa: E402
from archsim.des.result import ScheduleResult  # noqa: E402

SHIPPED = sorted(p.stem for p in (ROOT / "workloads" / "architectures").glob("*.toml"))
TARGET = 1.5
SPEEDS = "1.25,1.5,2.5,3.5,4.25"


def cost_s(name: str, samples: int, periodic: bool = True, repeat: int = 7) -> tuple[float, dict, int]:
    """Best-of-``repeat`` wall time of scheduling ``samples`` samples (simulation + result + Timing);
    a run over a second is not repeated."""
    cfg = load_config(name)
    plan = build_plan(cfg)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        raw = Simulation(plan, samples, cfg.overrun, cfg.jitter_frac, cfg.seed, periodic=periodic).run()
        res = ScheduleResult.from_raw(plan, raw, samples, cfg.overrun, cfg.resolved(), name)
        res.timing()
        best = min(best, time.perf_counter() - t0)
        if best > 1.0:
            break
    return best, raw.periodic, raw.n_events


def demo_scheduling_s(periodic: bool) -> float:
    """The demo's scheduling: every shipped architecture at 100 samples, once each (no cache)."""
    t0 = time.perf_counter()
    for name in SHIPPED:
        cfg = load_config(name)
        plan = build_plan(cfg)
        if periodic:
            run_plan(plan, cfg, 100)
        else:
            raw = Simulation(plan, 100, cfg.overrun, cfg.jitter_frac, cfg.seed, periodic=False).run()
            ScheduleResult.from_raw(plan, raw, 100, cfg.overrun, cfg.resolved(), name).timing()
    return time.perf_counter() - t0


def demo_wall_s() -> float:
    """Wall time of the demo's ``archsim compare`` with a fresh store, output folder and schedule cache."""
    with tempfile.TemporaryDirectory(prefix="archsim-bench-demo-") as tmp:
        env = dict(os.environ, ARCHSIM_CACHE=str(Path(tmp) / "cache"))  # a fresh schedule cache (and kernels)
        files = [str(p) for p in sorted((ROOT / "workloads" / "architectures").glob("*.toml"))]
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "archsim.cli", "compare", *files, "--speeds", SPEEDS,
                        "--out", str(Path(tmp) / "out"), "--store", str(Path(tmp) / "store"), "--quiet"],
                       cwd=ROOT, check=True, stdout=subprocess.DEVNULL, env=env)
        return time.perf_counter() - t0


def main(argv: list[str]) -> int:
    full = "--full" in argv
    print(f"DES: schedule cost, K = 100 vs K = 5000 (target: K = 5000 <= {TARGET}x K = 100), best of 7")
    head = f"{'architecture':<24}{'K=100 s':>9}{'K=5000 s':>10}{'ratio':>7}  {'target':<7}{'locks (from, period)':<22}"
    print(head + (f"{'full K=100 s':>13}{'full K=5000 s':>14}" if full else ""))
    for name in SHIPPED:
        a, lock, _ = cost_s(name, 100)
        b, lock5, ev = cost_s(name, 5000)
        ratio = b / a
        where = f"{lock5['from_sample']}, {lock5['period_samples']}" if lock5 else "never (simulated all)"
        line = f"{name:<24}{a:>9.3f}{b:>10.3f}{ratio:>7.2f}  {'met' if ratio <= TARGET else 'MISSED':<7}{where:<22}"
        if full:
            fa, _, _ = cost_s(name, 100, periodic=False, repeat=1)
            fb, _, _ = cost_s(name, 5000, periodic=False, repeat=1)
            line += f"{fa:>13.3f}{fb:>14.2f}"
        print(line, flush=True)
    print()
    before, after = demo_scheduling_s(False), demo_scheduling_s(True)
    print(f"demo scheduling (9 architectures x 100 samples): every sample {before:.2f} s, "
          f"periodic shortcut {after:.2f} s ({before / after:.0f}x)")
    if "--demo" in argv:
        print(f"demo wall time (archsim compare, fresh store, 45 runs): {demo_wall_s():.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
