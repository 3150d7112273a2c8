"""``archsim reproduce thesis|chapter3``: the thesis's claims, thesis vs archsim (T1-T13; T14-T18 and the trade-off)."""

from __future__ import annotations

import json
import sys

from archsim.commands.output_args import add_output_arguments, output_format
from archsim.errors import ConfigError

NAME = "reproduce"
HELP = ("Reproduce the claims of Waknis 1988: 'thesis' (T1-T13), one table of thesis / archsim / agrees, "
        "figures like Fig. 4.1-4.4, 4.6, 5.4, the gain-vs-lag sweep and a report; 'chapter3' (T14-T18), the "
        "Chapter 3 controllers' claims and the algorithm x architecture trade-off at 25 us with its plot.")
TARGETS = ("thesis", "chapter3")


def add_arguments(p):
    p.add_argument("target", metavar="thesis|chapter3",
                   help="what to reproduce: 'thesis' (claims T1-T13, docs/reproduction.md) or 'chapter3' (T14-T18 and "
                        "the trade-off, docs/chapter3.md)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where claims.json, report.md and figures go (default results/TARGET)")
    p.add_argument("--store", default=None, metavar="DIR", help="result store (default DIR/store); a re-run computes only what is missing")
    p.add_argument("--workers", type=str, default=None, metavar="N", help="Dask workers on this machine (default one per core; 0 = no Dask)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    p.add_argument("--no-gain-sweep", action="store_true", help="thesis: skip the gain-vs-lag sweep")
    p.add_argument("--no-tradeoff", action="store_true", help="chapter3: the claims only, not the trade-off")
    p.add_argument("--robot", default="puma600", metavar="NAME",
                   help="the six-joint plant of the closed-loop claims (thesis: T1-T5, T9; chapter3: all) (default "
                        "puma600, Appendix II; "
                        "puma600-printed-d: fitted to the D(q) of Sect. 3.11, docs/robots.md)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_output_arguments(p, ("table", "json"))  # json: the document claims.json holds


def run(args) -> int:
    fmt = output_format(args)
    if args.target not in TARGETS:
        raise ConfigError("target", args.target, " or ".join(f"'{t}'" for t in TARGETS))
    if args.out is None:
        args.out = f"results/{args.target}"
    from archsim.commands.writable import writable_dir

    writable_dir(args.out, "--out")
    writable_dir(args.store, "--store")
    workers = None
    if args.workers is not None:
        try:
            workers = int(args.workers)
        except ValueError:
            raise ConfigError("--workers", args.workers, "an integer >= 0") from None
    from archsim.runner.distributed import Executor  # noqa: PLC0415 - pandas and Dask: not for --help

    from archsim.dynamics.robot import load_robot  # noqa: PLC0415 - Pinocchio: not for --help

    if load_robot(args.robot).n != 6:
        raise ConfigError("--robot", args.robot, "a six-joint robot (the claims' architectures and Table 5.1 are for n = 6)")
    executor = Executor(workers=workers, scheduler=args.scheduler, progress=not args.quiet)
    from archsim.loop.run import LoopConfig  # noqa: PLC0415

    if args.target == "chapter3":
        from archsim.experiments.chapter3 import run_chapter3  # noqa: PLC0415

        doc = run_chapter3(args.out, executor=executor, store=args.store, base=LoopConfig(robot=args.robot),
                           with_tradeoff=not args.no_tradeoff)
    else:
        from archsim.experiments.reproduce import run_thesis  # noqa: PLC0415

        base = LoopConfig(lag_mode="literal", robot=args.robot)  # Sect. 5.3.2's lag as written, as run_thesis's default
        doc = run_thesis(args.out, executor=executor, store=args.store, gain_sweep=not args.no_gain_sweep, base=base)
    if fmt == "json":
        json.dump(doc, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_table(doc))
    sys.stderr.write(f"archsim: wrote {args.out}/claims.json, report.md, {len(doc['figures'])} figures "
                     f"({doc['wall_s']} s)\n")
    return 0


def format_table(doc: dict) -> str:
    """claim, identifier, agrees, then what the thesis says and what archsim measured (one line each)."""
    lines = []
    width = max(len(e["claim"]) for e in doc["claims"])
    for e in doc["claims"]:
        verdict = "INC" if e.get("verdict") == "inconclusive" else ("yes" if e["agrees"] else "NO")
        lines.append(f"{e['claim']:<{width}}  {e['identifier']:<15}  {verdict:<3}  "
                     f"thesis: {e['thesis']}")
        lines.append(f"{'':<{width}}  {'':<15}  {'':<3}  archsim: {e['archsim']}")
    return "\n".join(lines)
