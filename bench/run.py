"""``make bench``: run every benchmark script of bench/ and print its figures.

Each script is runnable on its own and prints; none asserts anything
(benchmarks report figures; tests never assert wall time).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ORDER = ("dynamics", "loop", "des", "sweep", "reproduce")


def main() -> int:
    scripts = [HERE / f"{name}.py" for name in ORDER if (HERE / f"{name}.py").exists()]
    scripts += sorted(p for p in HERE.glob("*.py") if p.stem not in ORDER and p.name != "run.py")
    status = 0
    for script in scripts:
        print(f"\n=== bench/{script.name} ===", flush=True)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, str(script)], cwd=HERE.parent)
        print(f"--- {script.name}: {time.perf_counter() - t0:.1f} s wall, exit {proc.returncode}", flush=True)
        status = status or proc.returncode
    return status


if __name__ == "__main__":
    sys.exit(main())
