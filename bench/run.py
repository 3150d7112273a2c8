"""``make bench``: every benchmark script of bench/, then each performance figure against its target.

1. Each script (``dynamics``, ``loop``, ``pinocchio_loop``, ``des``, ``sweep``,
   ``reproduce``, then any other) runs in its own interpreter and prints its
   detail, as when run alone.
2. The summary: one row per figure (figure, measured, target, met).  A script
   contributes rows by defining ``figures() -> list[dict]`` (keys ``figure``,
   ``measured``, ``target``, ``met``: True, False, or None for a figure with no
   target); the figures no script gives are measured here,
   end to end as a user meets them: start-up and bad arguments of the
   ``archsim`` command, the overhead of ``archsim run``, the cost of a long
   schedule against a short one, a 10^4-run sweep on this machine's cores and
   the same sweep again from the result store (``--full``: also 10^5 runs).

Benchmarks report; none asserts anything (tests never assert wall time).  The
machine may be shared: wall times then include waiting for a core.

    .venv/bin/python bench/run.py [--summary-only] [--full]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
ORDER = ("dynamics", "loop", "pinocchio_loop", "des", "sweep", "reproduce")
ARCHSIM = [sys.executable, "-m", "archsim.cli"]
#: The performance targets (docs/sweeps.md, docs/des.md, docs/plant.md).
HELP_S = 0.5
SCHEDULE_RATIO = 1.5
SWEEP_S = {10_000: 40.0, 100_000: 360.0}
REUSE_FRACTION = 0.15


def scripts() -> list[Path]:
    found = [HERE / f"{name}.py" for name in ORDER if (HERE / f"{name}.py").exists()]
    return found + sorted(p for p in HERE.glob("*.py") if p.stem not in ORDER and p.name != "run.py")


def run_scripts() -> int:
    status = 0
    for script in scripts():
        print(f"\n=== bench/{script.name} ===", flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(script)], cwd=ROOT)
        print(f"--- {script.name}: {time.perf_counter() - t0:.1f} s wall, exit {proc.returncode}", flush=True)
        status = status or proc.returncode
    return status


def row(figure: str, measured: str, target: str, met) -> dict:
    return {"figure": figure, "measured": measured, "target": target, "met": met}


def wall_s(argv: list[str], **kw) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, **kw)
    return time.perf_counter() - t0, proc


def startup_figures(repeat: int = 5) -> list[dict]:
    """``archsim --help``, a command's ``--help`` and a bad argument: the first call and the median of the rest."""
    rows = []
    for what, argv in (("archsim --help", ["--help"]), ("archsim sweep --help", ["sweep", "--help"]),
                       ("bad argument (archsim run --speed abc)", ["run", "--speed", "abc"])):
        times = [wall_s(ARCHSIM + argv)[0] for _ in range(repeat)]
        warm = statistics.median(times[1:])
        rows.append(row(what, f"{times[0]:.2f} s first, {warm:.2f} s median", f"< {HELP_S:g} s",
                        max(times[0], warm) < HELP_S))
    return rows


#: What a fresh ``archsim run`` spends its time on, measured in one fresh interpreter.
_RUN_PROBE = """
import json, time
t0 = time.perf_counter()
import archsim.loop.run as run
t1 = time.perf_counter()
cfg = run.LoopConfig()
first = run.simulate(cfg)
t2 = time.perf_counter()
warm = run.simulate(cfg)
print(json.dumps({"imports": t1 - t0, "first": t2 - t1, "warm": warm.wall_s}))
"""


def run_overhead_figures() -> list[dict]:
    """``archsim run`` (default config, caches warm): its wall time against the simulation it runs."""
    wall_s(ARCHSIM + ["run", "--json"])  # numba caches warm
    total, _ = wall_s(ARCHSIM + ["run", "--json"])
    wall_s([sys.executable, "-c", _RUN_PROBE])
    parts = json.loads(wall_s([sys.executable, "-c", _RUN_PROBE])[1].stdout)
    load = parts["first"] - parts["warm"]
    rest = total - parts["imports"] - parts["first"]
    return [row("archsim run (default, caches warm)",
                f"{total:.2f} s wall: importing NumPy/numba/Pinocchio/archsim {parts['imports']:.2f} s, numba "
                f"loading the cached kernel and set-up {load:.2f} s, the simulation {parts['warm'] * 1e3:.1f} ms, "
                f"the interpreter and the command {rest:.2f} s",
                "dominated by its simulation", parts["warm"] >= 0.5 * total)]


def schedule_figures() -> list[dict]:
    """In-process ``schedule`` of 5,000 samples against 100, every shipped architecture (no schedule cache)."""
    from archsim.arch import schedule

    rows = []
    for path in sorted((ROOT / "workloads" / "architectures").glob("*.toml")):
        times = {}
        for samples in (100, 5000, 100, 5000):
            t0 = time.perf_counter()
            result = schedule(str(path), samples)
            times.setdefault(samples, []).append(time.perf_counter() - t0)
        short, long_ = min(times[100]), min(times[5000])
        ratio = long_ / short
        how = "periodic" if result.periodic else "every sample simulated"
        rows.append(row(f"schedule {path.stem}: K = 5000 against K = 100",
                        f"{long_:.3f} s / {short:.3f} s = {ratio:.1f}x ({how})", f"<= {SCHEDULE_RATIO:g}x",
                        ratio <= SCHEDULE_RATIO))
    return rows


def sweep_argv(n_runs: int, store: str, out: str) -> list[str]:
    seeds = n_runs // 4
    return ARCHSIM + ["sweep", "--seed", f"0:{seeds - 1}", "--speed", "1.25,2.5,3.5,4.25", "--noise-rad", "0.001",
                      "--store", store, "--out", out, "--format", "none", "--no-plots", "--quiet"]


def sweep_figures(n_runs: int, kernel_ms: float | None) -> list[dict]:
    """``archsim sweep`` of ``n_runs`` runs end to end on a local Dask cluster, then again from its store."""
    cores = os.cpu_count() or 1
    with tempfile.TemporaryDirectory() as tmp:
        argv = sweep_argv(n_runs, f"{tmp}/store", f"{tmp}/out")
        computed, proc = wall_s(argv)
        if proc.returncode:
            return [row(f"sweep of {n_runs} runs", f"failed: {proc.stderr.strip()[-200:]}", "", False)]
        stored, proc2 = wall_s(argv)
    limit = f"; kernel-only limit {n_runs * kernel_ms / 1e3 / cores:.0f} s" if kernel_ms else ""
    target = SWEEP_S[n_runs]
    return [
        row(f"sweep of {n_runs} runs, end to end ({cores} cores)",
            f"{computed:.1f} s = {n_runs / computed:.0f} runs/s{limit}", f"<= {target:g} s", computed <= target),
        row(f"the same sweep, every result stored", f"{stored:.1f} s = {stored / computed:.0%} of computing it",
            f"< {REUSE_FRACTION:.0%}", proc2.returncode == 0 and stored < REUSE_FRACTION * computed),
    ]


def script_figures() -> tuple[list[dict], dict]:
    """Rows from every script that defines ``figures()``, and the loop's breakdown (for the kernel-only limit)."""
    sys.path.insert(0, str(HERE))
    rows, breakdown = [], {}
    for script in scripts():
        module = importlib.import_module(script.stem)
        if hasattr(module, "figures"):
            rows += module.figures()
        if script.stem == "loop" and hasattr(module, "breakdown"):
            breakdown = module.breakdown()
    return rows, breakdown


def print_table(rows: list[dict]) -> None:
    marks = {True: "yes", False: "NO", None: "-"}
    widths = [max(len(str(r[k])) for r in rows + [row("figure", "measured", "target", None)])
              for k in ("figure", "measured", "target")]
    print(f"{'figure':<{widths[0]}}  {'measured':<{widths[1]}}  {'target':<{widths[2]}}  met")
    for r in rows:
        print(f"{r['figure']:<{widths[0]}}  {r['measured']:<{widths[1]}}  {r['target']:<{widths[2]}}  "
              f"{marks[r['met']]}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--summary-only", action="store_true", help="skip the scripts' own reports")
    ap.add_argument("--full", action="store_true", help="also the 10^5-run sweep (about 6 minutes or more)")
    args = ap.parse_args()
    status = 0 if args.summary_only else run_scripts()
    print("\n=== performance figures against targets ===", flush=True)
    rows = startup_figures() + run_overhead_figures()
    extra, breakdown = script_figures()
    rows += extra
    rows += schedule_figures()
    kernel_ms = breakdown.get("kernel_cpu_ms")
    for n_runs in (10_000, 100_000) if args.full else (10_000,):
        rows += sweep_figures(n_runs, kernel_ms)
    print_table(rows)
    return status


if __name__ == "__main__":
    sys.exit(main())
