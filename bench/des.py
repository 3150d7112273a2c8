"""DES benchmark: events per second of the SimPy simulation and wall time of ``archsim schedule``.

For the thesis's array (CU + 6 PEs + control) and pipeline (Sect. 5.3.2), K = 1000
samples.  Prints figures; asserts nothing (benchmarks report figures; tests never assert wall time).  Run on its own:
``python bench/des.py``.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from archsim.arch import build_plan, load_config  # noqa: E402
from archsim.arch.des import Simulation  # noqa: E402

CONFIGS = ("array_thesis", "pipeline_thesis")
SAMPLES = 1000


def simulation_figures(name: str, samples: int = SAMPLES) -> dict:
    """Events, wall time and events/s of the bare simulation (no result post-processing)."""
    cfg = load_config(name)
    plan = build_plan(cfg)
    t0 = time.perf_counter()
    raw = Simulation(plan, samples, cfg.overrun, cfg.jitter_frac, cfg.seed).run()
    wall = time.perf_counter() - t0
    return {"events": raw.n_events, "wall_s": wall, "events_per_s": raw.n_events / wall,
            "tasks": len(raw.trace)}


def cli_wall_s(name: str, samples: int = SAMPLES) -> float:
    """Wall time of ``archsim schedule CONFIG --samples K --json`` in a fresh interpreter."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "archsim.cli", "schedule", name, "--samples", str(samples), "--json"],
                   cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> int:
    print(f"DES benchmark, K = {SAMPLES} samples")
    print(f"{'config':<18}{'events':>10}{'simulation s':>14}{'events/s':>12}{'trace rows':>12}{'archsim schedule s':>20}")
    for name in CONFIGS:
        f = simulation_figures(name)
        wall = cli_wall_s(name)
        print(f"{name:<18}{f['events']:>10}{f['wall_s']:>14.2f}{f['events_per_s']:>12.0f}{f['tasks']:>12}{wall:>20.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
