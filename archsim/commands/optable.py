"""``archsim optable``: the operation counts of the identifier and control task graphs (Table 5.1)."""

from __future__ import annotations

import csv
import io
import json

from archsim.algorithms.control_graph import control_graph
from archsim.algorithms.dims import n_params
from archsim.algorithms.rls_graph import rls_graph
from archsim.commands.output_args import add_output_arguments, output_format
from archsim.errors import ConfigError

NAME = "optable"
HELP = ("Per-step multiplications, additions and divisions of RLS (Sect. 5.1) and control (Sect. 5.2) for n joints, "
        "or of any algorithm's identifier and control law (--algorithm).")

def thesis_notes() -> list[str]:
    """Where our derived counts (n = 6) differ from the numbers the thesis prints (workloads/experiments/thesis.toml)."""
    from archsim.algorithms.control_graph import control_graph
    from archsim.experiments.claims import thesis_numbers

    ref = thesis_numbers()
    rows = {k: v for k, v in ref["table_5_1"].items() if k not in ("source", "total")}
    printed_mult, _ = ref["table_5_1"]["total"]
    row_sum = sum(m for m, _ in rows.values())
    rls = rls_graph(6).total
    ctl = control_graph(6).total
    c = ref["control"]
    notes = ["Table 5.1 lists steps 4 (PHI/TEMP) and 7iii (P/lambda) under multiplications; they are divisions here."]
    if printed_mult != row_sum:
        notes.append(f"Table 5.1's multiplication total ({printed_mult}, n = 6) is not the sum of its column "
                     f"({row_sum}); derived here: {rls.mult + rls.div} = mult + div.")
    notes.append(f"Sect. 5.2 says 'approximately {c['mult']} multiplications and {c['add']} additions' for the control; "
                 f"the derived count for n = 6 is {ctl.mult} mult + {ctl.div} div and {ctl.add} add "
                 "(inversion on [A'|I], see docs/architectures.md).")
    return notes


def add_arguments(p):
    g = p.add_mutually_exclusive_group()
    g.add_argument("--robot", default=None, help="robot name or .toml (n from its links; default puma600)")
    g.add_argument("--joints", type=int, default=None, metavar="N", help="number of joints n")
    p.add_argument("--algorithm", default=None, metavar="NAME",
                   help="the graphs of this algorithm (controller[/identifier], e.g. actc/kalman-shared) instead of "
                        "the thesis's RLS and control law")
    p.add_argument("--lag-mode", default=None, metavar="MODE",
                   help="with --algorithm: the identifier's lag mode (default its own)")
    add_output_arguments(p, ("table", "csv", "json"))


def _graphs(args, n: int) -> tuple:
    """The task graphs to list: the thesis's (Table 5.1 and Sect. 5.2), or those of ``--algorithm``."""
    if args.algorithm is None:
        if args.lag_mode is not None:
            raise ConfigError("--lag-mode", args.lag_mode, "no value without --algorithm")
        return rls_graph(n), control_graph(n)
    from archsim.loop.algorithm import Algorithm

    alg = Algorithm.parse(args.algorithm, args.lag_mode)
    return tuple(g for g in (alg.identifier_graph(n), alg.control_graph(n)) if g is not None)


def _n(args) -> int:
    if args.joints is not None:
        if args.joints < 1:
            raise ConfigError("--joints", args.joints, "an integer >= 1")
        return args.joints
    from archsim.dynamics.robot import load_robot

    return load_robot(args.robot or "puma600").n


def run(args) -> int:
    fmt = output_format(args)
    n = _n(args)
    graphs = _graphs(args, n)
    rows = [r for g in graphs for r in g.rows()]
    totals = {g.name: dict(g.total._asdict()) for g in graphs}
    notes = thesis_notes() if args.algorithm is None else [note for g in graphs for note in g.notes]
    if fmt == "json":
        print(json.dumps({"n": n, "p": n_params(n), "rows": rows, "totals": totals, "notes": notes}, indent=2))
        return 0
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        print(buf.getvalue(), end="")
        return 0
    arm = f"--joints {n}" if args.joints is not None else (f"robot {args.robot}" if args.robot else "robot puma600 (default)")
    print(f"{arm}: n = {n} joints, p = {n_params(n)} parameters (op counts depend on n only)")
    for g in graphs:
        print(f"\n{g.name}: {g.source}")
        print(f"  {'step':<8}{'mult':>7}{'add':>7}{'div':>7}  {'split':<6} computation")
        for r in g.rows():
            print(f"  {r['step']:<8}{r['mult']:>7}{r['add']:>7}{r['div']:>7}  {r['split']:<6} {r['title']}")
        t = g.total
        print(f"  {'total':<8}{t.mult:>7}{t.add:>7}{t.div:>7}   (mult + div = {t.mult + t.div})")
    print("\nnotes:")
    for note in notes:
        print(f"  - {note}")
    return 0
