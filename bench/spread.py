"""The spread of max |e| under last-bit perturbations, per algorithm and speed (docs/spread.md).

Every controller of the registry, each with every identifier where it takes one,
at 1.25, 2.5 and 4.25 m/s (PUMA 600, thesis trajectory, T = 16 ms, no lag,
noise-free): an ensemble of K members (:mod:`archsim.loop.ensemble`; member 0 is
the plain run), and of each the median, min, max and relative range of max |e|.
Prints the Markdown table of docs/spread.md; ``--json PATH`` also writes the
figures (``tests/data/spread.json`` is this file, read by ``tests/spread.py``
for the tolerance of golden numbers of chaotic quantities).

    .venv/bin/python bench/spread.py [--members 16] [--speeds 1.25,2.5,4.25] [--json tests/data/spread.json]
"""

from __future__ import annotations

import argparse
import json
import time

from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.ensemble import PERTURBATION, member_config, summaries_figures
from archsim.loop.run import simulate

SPEEDS = (1.25, 2.5, 4.25)
MEMBERS = 16


def algorithms() -> list[tuple[str, str | None]]:
    """(controller, identifier) of every registered combination: each identifier for a controller that takes one."""
    out = []
    for c in registry.controllers():
        if c.uses_identifier:
            out += [(c.name, i.name) for i in registry.identifiers()]
        else:
            out.append((c.name, None))
    return out


def measure(members: int = MEMBERS, speeds=SPEEDS) -> tuple[list[dict], float]:
    """One record per (algorithm, speed): its ensemble's figures; and the mean wall time of a member, s."""
    simulate(LoopConfig())  # compiles the loop (or loads it from numba's cache) outside the timing
    rows, wall, runs = [], 0.0, 0
    for controller, identifier in algorithms():
        base = LoopConfig(controller=controller, **({"identifier": identifier} if identifier else {}))
        for speed in speeds:
            cfg = base.with_values({"speed_m_s": float(speed)})
            t0 = time.perf_counter()
            summaries = [simulate(member_config(cfg, i)).summary() for i in range(members)]
            wall += time.perf_counter() - t0
            runs += members
            f = summaries_figures(summaries)
            rows.append({"algorithm": controller + (f"/{identifier}" if identifier else ""), "speed_m_s": float(speed),
                         "members": members, "verdict": f["verdict"], "straddles": f["straddles"],
                         "stopped": f["stopped"], "plain": summaries[0]["max_abs_error_rad"],
                         **{k: f["max_abs_error_rad"][k] for k in ("median", "min", "max", "relative_range")}})
    return rows, wall / runs


def markdown(rows: list[dict]) -> str:
    lines = ["| algorithm | speed m/s | plain (member 0) rad | median rad | min rad | max rad | relative range | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        verdict = r["verdict"] + (f" {'/'.join(r['straddles'])}" if r["straddles"] else "")
        stopped = f" ({r['stopped']} of {r['members']} stopped)" if r["stopped"] else ""
        rel = "-" if r["relative_range"] is None else f"{r['relative_range']:.2g}"
        lines.append(f"| {r['algorithm']} | {r['speed_m_s']:g} | {r['plain']:.5g} | {r['median']:.5g} | "
                     f"{r['min']:.5g} | {r['max']:.5g} | {rel} | {verdict}{stopped} |")
    return "\n".join(lines)


_MEASURED: list = []


def figures() -> list[dict]:
    """For ``make bench``'s summary: the wall time of one ensemble member (no target)."""
    if not _MEASURED:
        _MEASURED.append(measure(4)[1])
    return [{"figure": "ensemble: wall time of one member (ms)", "measured": round(_MEASURED[0] * 1e3, 2),
             "target": None, "met": None}]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--members", type=int, default=MEMBERS)
    ap.add_argument("--speeds", default=",".join(f"{s:g}" for s in SPEEDS))
    ap.add_argument("--json", default=None, metavar="PATH")
    args = ap.parse_args(argv)
    rows, per_member = measure(args.members, [float(s) for s in args.speeds.split(",")])
    _MEASURED[:] = [per_member]
    print(f"K = {args.members} members ({PERTURBATION}); {per_member * 1e3:.2f} ms a member\n")
    print(markdown(rows))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"members": args.members, "perturbation": PERTURBATION, "rows": rows}, fh, indent=1)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
