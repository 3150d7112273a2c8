"""``archsim recommend``: per speed, the cheapest architecture of a space that tracks (docs/recommend.md)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from archsim.commands.ensemble_args import add_ensemble_argument, ensemble_from_args
from archsim.commands.executor_args import add_executor_arguments, executor_from_args, report_store
from archsim.commands.loop_args import add_loop_arguments, values_from_args
from archsim.commands.output_args import add_output_arguments, output_format
from archsim.commands.writable import writable_dir
from archsim.commands.run import TIMING_KEYS, number
from archsim.errors import ConfigError

NAME = "recommend"
HELP = ("Search a space of architectures (kinds, processors, unit times, pipeline splits, rates, algorithms) and "
        "print, per speed, the cheapest that tracks, its margins and the Pareto front of cost against error.")
#: Loop parameters the candidates fix (their schedules give the timing; --speeds gives the speed).
SKIP = TIMING_KEYS + ("speed_m_s",)
#: Exit status when at one of the speeds nothing in the space meets the requirement (2 is bad input).
NOTHING_MEETS = 3
EPILOG = (f"exit status: 0 when at every speed a candidate meets the requirement; {NOTHING_MEETS} when at one "
          "speed or more nothing does (the output and stderr say why: the best found and what the others missed); "
          "2 bad input; 130 interrupted (docs/recommend.md)")


def add_arguments(p):
    p.epilog = EPILOG
    p.add_argument("--speeds", default="1.25,1.5,2.5,3.5,4.25", metavar="LIST",
                   help="peak tool speeds, m/s: a comma list or a:b:step (default: 1.25,1.5,2.5,3.5,4.25)")
    g = p.add_argument_group("search space (docs/recommend.md)",
                             "--algorithm, --controller, --identifier and --lag-mode (closed loop, below) restrict "
                             "the space's algorithms; the other loop parameters are the conditions of every run")
    g.add_argument("--space", default="default", metavar="NAME|FILE.toml",
                   help="the space: 'default' (adaptive controllers), 'baselines' (the non-adaptive ones), 'chapter3' "
                        "(the thesis's Chapter 3 controllers), 'all' (all three) or a space file (default: default; "
                        "see --show-space)")
    g.add_argument("--show-space", action="store_true", help="print the space as TOML (a file to start from) and exit")
    g.add_argument("--kinds", default=None, metavar="LIST",
                   help="only these architecture kinds (comma list of uniprocessor, array, pipeline, dual-rate, "
                        "hierarchy; default: all the space has)")
    g.add_argument("--unit-us", default=None, metavar="VALUES",
                   help="every family's unit times instead of the space's (a:b:step or a comma list, us)")
    g.add_argument("--processors", default=None, metavar="VALUES",
                   help="every family's parallel width instead of the space's: the array's PEs, the dual-rate "
                        "identifier's processors (a:b or a comma list)")
    g.add_argument("--max-error-rad", default=None, metavar="RAD",
                   help="the largest max |e| a recommendation may have (default: the tracks threshold, 0.05 rad, "
                        "docs/verdicts.md); at most the fails threshold, 0.2 rad")
    g.add_argument("--robust", action="append", default=[], metavar="SET",
                   help="recommend what meets the requirement under every condition of a set (worst case): "
                        "'default' (noise 0 and 0.001 rad x payload 0 and 5 kg x model scale 0.8 and 1) or "
                        "KEY=VALUES[;KEY=VALUES] with parameter keys or flag names (payload-kg=0,5;seed=0:2); "
                        "repeatable, the set is the product; every condition with noise under --robust-seeds seeds")
    g.add_argument("--robust-seeds", default=None, metavar="N",
                   help="with --robust: noise seeds each condition with encoder noise runs under (default 8, from "
                        "--seed on); a candidate meets the requirement only under every one")
    g.add_argument("--samples", default="auto", metavar="K|auto",
                   help="samples the DES schedules per candidate (default auto: 100, or more: 8 periods of its "
                        "slowest rate, until its lag settles)")
    add_output_arguments(p, ("table", "json"))  # json: a list, one object per speed
    add_ensemble_argument(p)
    p.add_argument("--out", default=None, metavar="DIR",
                   help="write each speed's configuration as an architecture file DIR/<config>.toml, with "
                        "recommend.json and the table of every candidate (candidates.csv/.md/.parquet)")
    # Algorithm flags (--algorithm, --controller, --identifier, --lag-mode) restrict the space's algorithms.
    add_loop_arguments(p, skip=SKIP)
    add_executor_arguments(p)


def run(args) -> int:
    from archsim.arch.kinds import ARCH_KINDS
    from archsim.experiments.recommend import ROBUST_SEEDS, robust_texts, search
    from archsim.experiments.space import candidates, load_space, restrict, space_text
    from archsim.runner.store import ResultStore
    from archsim.experiments.sweep import ARCH_PARAMS, dimensions, parse_values
    from archsim.loop.algorithm import Algorithm
    from archsim.loop.config import LoopConfig
    from archsim.loop.metrics import THRESHOLDS
    from archsim.report.recommendation import jsonable, why_nothing_meets, conditions, record, text, write_out

    fmt = output_format(args)
    if args.show_space:
        sys.stdout.write(space_text(args.space)[0])
        return 0
    writable_dir(args.out, "--out")
    writable_dir(args.store, "--store")
    speeds = parse_values(args.speeds, dimensions()["speed_m_s"], "--speeds")
    values = values_from_args(args, skip=SKIP)
    algorithm = None
    if "controller" in values:
        algorithm = Algorithm(values["controller"], values.get("identifier"), values.get("identifier.lag_mode"))
    ident = values.get("identifier") if algorithm is None else None
    mode = values.get("identifier.lag_mode") if algorithm is None else None
    loop_values = {k: v for k, v in values.items() if k not in ("controller", "identifier", "identifier.lag_mode")}
    base = LoopConfig().with_values(loop_values)
    kinds = None
    if args.kinds is not None:
        kinds = [k.strip() for k in args.kinds.split(",")]
        for k in kinds:
            if k not in ARCH_KINDS:
                raise ConfigError("--kinds", args.kinds, "a comma list of " + ", ".join(ARCH_KINDS))
    unit_us = None if args.unit_us is None else parse_values(args.unit_us, ARCH_PARAMS["unit_us"], "--unit-us")
    processors = None if args.processors is None else parse_values(args.processors, ARCH_PARAMS["processors"],
                                                                   "--processors")
    requirement = THRESHOLDS.tracks_rad
    if args.max_error_rad is not None:
        requirement = number(args.max_error_rad, "--max-error-rad", float, "a max |e| in (0, 0.2] rad")
        if not 0 < requirement <= THRESHOLDS.fails_rad:
            raise ConfigError("--max-error-rad", args.max_error_rad, f"a max |e| in (0, {THRESHOLDS.fails_rad:g}] rad")
    samples = None
    if args.samples != "auto":
        from archsim.commands.executor_args import samples_from_args

        try:
            samples = samples_from_args(args)
        except ConfigError as exc:
            raise ConfigError("--samples", args.samples, "auto or " + exc.allowed) from None
    members = ensemble_from_args(args, loop_values)
    robust = robust_texts(args.robust, loop_values) if args.robust else None
    seeds = robust_seeds(args.robust_seeds, robust, ROBUST_SEEDS)
    space = load_space(args.space)
    if kinds is not None and not set(kinds) & set(space.kinds()):
        raise ConfigError("--kinds", args.kinds, "kinds the space has: " + ", ".join(space.kinds()))
    space = restrict(space, kinds, unit_us, processors, algorithm, ident, mode)
    restricted = algorithm is not None or ident is not None or mode is not None
    cands = candidates(space, base.robot, loop_values.get("trajectory"), check_hosting=restricted)
    if not cands:
        flag = "--algorithm" if algorithm is not None else ("--identifier" if ident else "--lag-mode")
        raise ConfigError(flag, algorithm.name if algorithm is not None else (ident or mode),
                          "an algorithm some family of the space (with --kinds) can host")
    executor = executor_from_args(args)
    found = search(cands, speeds, base, ResultStore(args.store), executor, robust, samples, requirement, members,
                   seeds)
    if len(found.runs):
        report_store(found.runs)
    runs = found.runs
    simulated = sum(1 for s in found.scheduled if s.keeps_up)
    sys.stderr.write(f"archsim: recommend: {len(cands)} candidates, {simulated} keep up; {len(runs)} runs "
                     f"({runs.attrs.get('computed', 0)} computed, {runs.attrs.get('reused', 0)} from {args.store})\n")
    header = conditions(found, base, loop_values, space, cands, speeds, requirement)
    notes = [choice_notes(c, found, cands) for c in found.choices]
    files = write_out(found, cands, header, args.out, notes) if args.out else {}
    records = [record(c, header, files, n) for c, n in zip(found.choices, notes)]
    if fmt == "json":
        sys.stdout.write(json.dumps(records, indent=2, default=jsonable) + "\n")
    else:
        sys.stdout.write(text(found, header, files, notes))
    if args.out:
        sys.stderr.write(f"archsim: wrote {', '.join(str(f) for f in files['written'])}\n")
    missing = [(c, n) for c, n in zip(found.choices, notes) if not c["found"]]
    for choice, notes in missing:
        sys.stderr.write(f"archsim: recommend: nothing meets max |e| <= {choice['requirement_rad']:g} rad at "
                         f"{choice['speed_m_s']:g} m/s: {why_nothing_meets(choice, notes)} (exit {NOTHING_MEETS})\n")
    return NOTHING_MEETS if missing else 0


def robust_seeds(text: str | None, robust: dict | None, default: int) -> int:
    """``--robust-seeds``: an integer >= 1, with --robust and a set that does not sweep the seed itself."""
    if text is None:
        return default
    if robust is None:
        raise ConfigError("--robust-seeds", text, "no value (it is the noise seeds of --robust, not given)")
    if "seed" in robust:
        raise ConfigError("--robust-seeds", text, "no value (the --robust set gives the seeds itself)")
    n = number(text, "--robust-seeds", int, "an integer >= 1")
    if n < 1:
        raise ConfigError("--robust-seeds", text, "an integer >= 1")
    return n


def choice_notes(choice: dict, found, cands) -> dict:
    """What the output adds to a choice: the edges of the space it sits on (:mod:`archsim.experiments.edges`)
    and, when nothing meets the requirement, why: the candidates that cannot keep up and the others' misses."""
    from archsim.experiments.edges import edges

    best = choice["best"]
    notes = {"edges": edges(best, cands, found.scheduled) if best is not None else []}
    if not choice["found"]:
        notes["excluded"] = {"cannot_keep_up": sum(1 for s in found.scheduled if not s.keeps_up),
                             "simulated": choice["simulated"], **choice["excluded"]}
    return notes




