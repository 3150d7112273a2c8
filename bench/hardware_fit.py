"""Identifier x mapping x speed at the thesis's 25 us a unit: op counts, Timing and tracking (issue "hardware fit").

Every row is the PUMA 600 on the thesis's trajectory at T = 16 ms, noise-free,
its Timing from the DES schedule of the machine named in the row (unit 25 us,
bus 1 us a word), simulated at each speed: the same work under the same
conditions, so rows differ only in identifier and mapping.  Mappings (docs/
architectures.md): the thesis's array with the law on the control processor
(``cpu``) or on the PEs (``pes``), the filter bank split by output or by
parameter; the thesis's pipeline (its shipped file, lag compensated).

    .venv/bin/python bench/hardware_fit.py [--speeds 1.25,2.5,4.25] [--md PATH]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ARCHSIM = str(Path(sys.executable).parent / "archsim")
BASE = {"robot": "puma600", "period_s": 0.016, "unit_us": 25.0, "bus_word_us": 1.0, "overrun": "late"}

#: (name, arch keys): the machines, each at 25 us.
MACHINES = (
    ("array6-cpu", {"arch": "array", "pes": 6, "broadcast_word_us": 1.0, "controller_theta": "fresh"}),
    ("array6-pes", {"arch": "array", "pes": 6, "broadcast_word_us": 1.0, "controller_theta": "fresh",
                    "law_on": "pes"}),
    ("array7-pes", {"arch": "array", "pes": 7, "broadcast_word_us": 1.0, "controller_theta": "fresh",
                    "law_on": "pes"}),
    ("array6-cpu-bypar", {"arch": "array", "pes": 6, "broadcast_word_us": 1.0, "controller_theta": "fresh",
                          "bank_split": "parameter"}),
    ("array7-pes-bypar", {"arch": "array", "pes": 7, "broadcast_word_us": 1.0, "controller_theta": "fresh",
                          "law_on": "pes", "bank_split": "parameter"}),
    ("pipeline", "pipeline_compensated"),   # the thesis's pipeline (Sect. 5.3.2), its shipped file, lag compensated
)
ALGORITHMS = ("actc/thesis", "actc/kalman", "actc/kalman-shared", "actc/kalman-split", "actc-predict/kalman-shared")


def toml(d: dict) -> str:
    return "".join(f"{k} = {json.dumps(v)}\n" for k, v in d.items())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", default="1.25,2.5,4.25")
    ap.add_argument("--md", default=None, help="also write the table here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for mname, keys in MACHINES:
            for alg in ALGORITHMS:
                ctl, _, ident = alg.partition("/")
                if isinstance(keys, dict) and keys.get("bank_split") and ident not in ("kalman", "kalman-split"):
                    continue  # splits a bank by parameter: only for per-output filters
                f = Path(tmp) / f"{mname}__{alg.replace('/', '_')}.toml"
                if isinstance(keys, str):  # a shipped file, its algorithm replaced (top-level keys, before its tables)
                    lines = (ROOT / "workloads" / "architectures" / f"{keys}.toml").read_text().splitlines()
                    cut = next((i for i, line in enumerate(lines) if line.startswith("[")), len(lines))
                    head = [line for line in lines[:cut]
                            if not line.startswith(("name", "controller", "identifier", "lag_mode"))]
                    ours = toml({"name": f.stem, "controller": ctl, "identifier": ident, "lag_mode": "compensated"})
                    f.write_text("\n".join(head) + "\n" + ours + "\n".join(lines[cut:]) + "\n")
                else:
                    f.write_text(toml({**keys, "name": f.stem, **BASE, "controller": ctl, "identifier": ident}))
                files.append(f)
        out = subprocess.run([ARCHSIM, "compare", *map(str, files), "--speeds", args.speeds, "--format", "json"],
                             capture_output=True, text=True)
        if out.returncode != 0:
            sys.stderr.write(out.stderr)
            return out.returncode
        rows = json.loads(out.stdout)
    speeds = [float(s) for s in args.speeds.split(",")]
    by = {}
    for r in rows:
        by.setdefault(r["config"], {})[r["speed_m_s"]] = r
    ops = {}
    for alg in ALGORITHMS:
        o = subprocess.run([ARCHSIM, "optable", "--algorithm", alg, "--format", "json"], capture_output=True, text=True)
        if o.returncode == 0:
            ops[alg] = json.loads(o.stdout)["totals"]
    head = ("| machine | algorithm | identifier ops (mult/add/div) | processors | latency ms | lag | "
            + " | ".join(f"{v:g} m/s" for v in speeds) + " |")
    lines = [head, "|" + "---|" * (6 + len(speeds))]
    for cfg, per in by.items():
        mname = cfg.partition("__")[0]
        r0 = next(iter(per.values()))
        alg = r0["algorithm"]
        t = ops.get(alg, {})
        ident = next((v for k, v in t.items() if not k.startswith(("actc", "ct", "pid"))), None)
        o = f"{ident['mult']}/{ident['add']}/{ident['div']}" if ident else "-"
        if not r0["keeps_up"]:
            timing, cells = "cannot keep up", ["-"] * len(speeds)
        else:
            timing = f"{r0['latency_s'] * 1e3:.2f} | {r0['lag_samples']}"
            cells = []
            for v in speeds:
                r = per.get(v)
                if r is None:
                    cells.append("-")
                elif r["diverged_at_s"] is not None:
                    cells.append(f"div {r['diverged_at_s']:.2f} s")
                else:
                    cells.append(f"{r['max_abs_error_rad']:.3f} {r['verdict']}")
        if timing == "cannot keep up":
            timing = "cannot keep up | -"
        lines.append(f"| {mname} | {alg} | {o} | {r0['processors']} | {timing} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    print(text)
    print(f"\n{len(rows)} runs of {len(by)} machine x algorithm rows in {time.perf_counter() - t0:.1f} s")
    if args.md:
        Path(args.md).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
