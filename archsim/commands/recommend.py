"""``archsim recommend``: per speed, the cheapest architecture of a space that tracks (docs/recommend.md)."""

from __future__ import annotations

import json
import math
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
#: A row's ensemble figures (--ensemble K > 1), in its JSON object too.
ENSEMBLE = ("ensemble", "straddles", "members_stopped", "max_abs_error_median", "max_abs_error_min", "max_abs_error_max")


def add_arguments(p):
    p.epilog = EPILOG
    p.add_argument("--speeds", default="1.25,1.5,2.5,3.5,4.25", metavar="LIST",
                   help="peak tool speeds, m/s: a comma list or a:b:step (default: 1.25,1.5,2.5,3.5,4.25)")
    g = p.add_argument_group("search space (docs/recommend.md)",
                             "--algorithm, --controller, --identifier and --lag-mode (closed loop, below) restrict "
                             "the space's algorithms; the other loop parameters are the conditions of every run")
    g.add_argument("--space", default="default", metavar="NAME|FILE.toml",
                   help="the space: 'default' (adaptive controllers), 'all' (and the non-adaptive baselines) or a "
                        "space file (default: default; see --show-space)")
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
    from archsim.experiments.store import ResultStore
    from archsim.experiments.sweep import ARCH_PARAMS, dimensions, parse_values
    from archsim.loop.algorithm import Algorithm
    from archsim.loop.config import LoopConfig
    from archsim.loop.metrics import THRESHOLDS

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
        sys.stdout.write(json.dumps(records, indent=2, default=_jsonable) + "\n")
    else:
        sys.stdout.write(text(found, header, files, notes))
    if args.out:
        sys.stderr.write(f"archsim: wrote {', '.join(str(f) for f in files['written'])}\n")
    missing = [(c, n) for c, n in zip(found.choices, notes) if not c["found"]]
    for choice, notes in missing:
        sys.stderr.write(f"archsim: recommend: nothing meets max |e| <= {choice['requirement_rad']:g} rad at "
                         f"{choice['speed_m_s']:g} m/s: {_reason(choice, notes)} (exit {NOTHING_MEETS})\n")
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


def _reason(choice: dict, notes: dict) -> str:
    """Why nothing meets the requirement at a speed: the best found and what the others missed."""
    ex, best, req = notes["excluded"], choice["best"], choice["requirement_rad"]
    if best is None:
        return f"no candidate keeps up with its period ({ex['cannot_keep_up']} cannot)"
    head = (f"the best found, {best['config']}, diverged" if best["diverged"] else
            f"the best found, {best['config']}, has max |e| {best['max_abs_error_rad']:.4f} rad")
    if best.get("seeds", 1) > 1:
        head += f" (meets it under {best['seeds_meeting']} of {best['seeds']} noise seeds)"
    some = f", {ex['some_seeds']} of them meeting it under some noise seeds only" if ex["some_seeds"] else ""
    return (f"{head}; {ex['cannot_keep_up']} candidates cannot keep up with their period (not simulated); of the "
            f"{ex['simulated']} simulated, {ex['diverged']} diverged and {ex['over_requirement']} are over "
            f"{req:g} rad{some}")


def _jsonable(v):
    if hasattr(v, "item"):
        return v.item()
    raise TypeError(f"not JSON: {v!r}")


def _plain(v):
    """A table's value as JSON takes it: NumPy scalars as Python's, nan as None."""
    v = v.item() if hasattr(v, "item") else v
    return None if isinstance(v, float) and math.isnan(v) else v


def _num(v) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


#: The conditions the header names one by one; any other parameter given is listed after them.
HEADLINED = ("robot", "trajectory", "plant.noise_rad", "plant.payload_kg", "model.scale", "seed")


def conditions(found, base, given: dict, space, cands, speeds, requirement: float) -> dict:
    """What the search was made under, each value marked when it is the default (the output's header)."""
    from archsim.loop.metrics import THRESHOLDS

    table = found.table
    swept = {k: [c[k] for c in found.conditions] for k in (found.conditions[0] if found.conditions else {})}

    def value(key, unit=""):
        if key in swept:
            return {"values": sorted(set(swept[key])), "unit": unit, "default": False, "robust": True}
        return {"value": base.get(key), "unit": unit, "default": key not in given}

    periods = {}
    for s, c in zip(found.scheduled, cands):
        if s.columns.get("period_s") is not None:
            periods.setdefault(c.kind, set()).add(s.columns["period_s"])
    robots = sorted(set(table["robot"])) if len(table) else [base.robot]
    trajectories = sorted(set(table["trajectory"])) if len(table) else [base.trajectory]
    return {
        "robot": {"value": ", ".join(robots), "default": "robot" not in given},
        "trajectory": {"value": ", ".join(trajectories), "default": "trajectory" not in given},
        "speeds_m_s": [float(s) for s in speeds],
        "space": {"name": space.name, "where": space.where, "kinds": space.kinds(), "candidates": len(cands),
                  "algorithms": space.algorithms()},
        "noise_rad": value("plant.noise_rad", "rad"),
        "payload_kg": value("plant.payload_kg", "kg"),
        "model_scale": value("model.scale"),
        "seed": value("seed"),
        "other": {k: v for k, v in given.items() if k not in HEADLINED}
                 | {k: sorted(set(v)) for k, v in swept.items() if k not in HEADLINED},
        "period_s": {k: sorted(v) for k, v in periods.items()},
        "thresholds_rad": {"tracks": THRESHOLDS.tracks_rad, "fails": THRESHOLDS.fails_rad},
        "requirement_rad": float(requirement),
        "conditions": len(found.conditions),
        "cost": "processors x 25 us / unit_us",
        "omega_rad_s": base.get("servo.omega_rad_s"),
        "noise_seeds": sorted({c["seed"] for c in found.conditions
                               if "seed" in c and c.get("plant.noise_rad", base.noise_rad) > 0}),
        **({"ensemble": int(table["ensemble"].iloc[0])} if len(table) and "ensemble" in table.columns else {}),
    }


def record(choice: dict, header: dict, files: dict, notes: dict) -> dict:
    """One speed's JSON object (``notes``: :func:`choice_notes`)."""
    from archsim.experiments.recommend import margins

    best = choice["best"]
    out = {"speed_m_s": choice["speed_m_s"], "found": choice["found"], "requirement_rad": choice["requirement_rad"]}
    if best is None:
        out.update(config=None, config_file=None, architecture=None, kind=None, processors=None, unit_us=None,
                   cost=None, algorithm=None, lag_mode=None, max_abs_error_rad=None, verdict=None, margin_rad=None,
                   margin_fails_rad=None, diverged_at_s=None)
    else:
        out.update(_row(best), config_file=files.get(best["config"]), **margins(best, choice["requirement_rad"]))
    nxt = choice["next_cheaper"]
    out["next_cheaper"] = None if nxt is None else {
        **_row(nxt), **margins(nxt, choice["requirement_rad"]), "cost_less": float(best["cost"] - nxt["cost"]),
        "error_more_rad": None if nxt["diverged"] or best["diverged"] else float(
            nxt["max_abs_error_rad"] - best["max_abs_error_rad"])}
    out["pareto"] = [_row(r) for r in choice["pareto"]]
    out["simulated"] = choice["simulated"]
    out["edges"] = notes["edges"]
    if "excluded" in notes:
        out["excluded"] = notes["excluded"]
    out["conditions"] = header
    return out


def _row(r: dict) -> dict:
    return {"config": r["config"], "architecture": r["architecture"], "kind": r["kind"],
            "processors": int(r["processors"]), "unit_us": float(r["unit_us"]), "cost": float(r["cost"]),
            "algorithm": r["algorithm"], "lag_mode": r["lag_mode"], "lag_samples": int(r["lag_samples"]),
            "control_delay_s": float(r["control_delay_s"]), "max_abs_error_rad": float(r["max_abs_error_rad"]),
            "verdict": r["verdict"], "diverged_at_s": _num(r["diverged_at_s"]),
            "failure": r["failure"] if isinstance(r["failure"], str) else None,
            **({k: _plain(r[k]) for k in ENSEMBLE if k in r} if r.get("ensemble", 1) > 1 else {}),
            **({"seeds": int(r["seeds"]), "seeds_meeting": int(r["seeds_meeting"]),
                "seed_fraction": r["seeds_meeting"] / r["seeds"]} if r.get("seeds", 1) > 1 else {})}


def write_out(found, cands, header: dict, out: str, notes: list[dict]) -> dict:
    """Each speed's configuration as DIR/<config>.toml (its candidate file as simulated), the table, the JSON."""
    from archsim.report.tables import write_tables

    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    by_name = {c.name: c for c in cands}
    files: dict = {"written": []}
    for choice in found.choices:
        best = choice["best"]
        if best is None or best["config"] in files:
            continue
        path = directory / f"{best['config']}.toml"
        path.write_text(by_name[best["config"]].text, encoding="utf-8")
        files[best["config"]] = str(path)
        files["written"].append(path)
    if len(found.table):
        files["written"] += write_tables(found.table, directory, "candidates", list(found.table.columns))
    path = directory / "recommend.json"
    path.write_text(json.dumps([record(c, header, files | {"written": None}, n) for c, n in
                                zip(found.choices, notes)], indent=2, default=_jsonable) + "\n", encoding="utf-8")
    files["written"].append(path)
    return files


# --- text --------------------------------------------------------------------------------------

def _mark(item: dict, fmt=lambda v: f"{v:g}") -> str:
    if "values" in item:
        return ", ".join(fmt(v) for v in item["values"]) + (f" {item['unit']}" if item.get("unit") else "") + " (robust)"
    v = item["value"]
    return f"{fmt(v) if isinstance(v, (int, float)) else v}" + (f" {item['unit']}" if item.get("unit") else "") + (
        " (default)" if item.get("default") else "")


def header_lines(h: dict) -> list[str]:
    by_period: dict = {}
    for kind, periods in h["period_s"].items():
        for p in periods:
            by_period.setdefault(p, []).append(kind)
    periods = "; ".join(f"{p * 1000:g} ms ({', '.join(kinds)})" for p, kinds in sorted(by_period.items(), reverse=True))
    model = _mark(h["model_scale"])
    if h["model_scale"].get("value") == 1.0:
        model = model.replace("(default)", "(default: the exact nominal model)") if h["model_scale"]["default"] else (
            model + " (the exact nominal model)")
    space = h["space"]
    other = "".join(f", {k} {v}" for k, v in h["other"].items())
    return [
        f"archsim recommend: robot {_mark(h['robot'])}, trajectory {_mark(h['trajectory'])}, "
        f"speeds {', '.join(f'{s:g}' for s in h['speeds_m_s'])} m/s",
        f"conditions: noise {_mark(h['noise_rad'])}, payload {_mark(h['payload_kg'])}, model scale {model}, "
        f"seed {_mark(h['seed'])}, servo w {h['omega_rad_s']:g} rad/s{other}"
        + (f"; worst case over the {h['conditions']} combinations" if h["conditions"] > 1 else ""),
        f"period: {periods}" if periods else "period: none scheduled",
        f"thresholds: tracks <= {h['thresholds_rad']['tracks']:g} rad, fails > {h['thresholds_rad']['fails']:g} rad "
        f"or diverged (docs/verdicts.md); required: max |e| <= {h['requirement_rad']:g} rad and no divergence",
        f"space: {space['name']} ({space['where']}): {space['candidates']} candidates of "
        f"{', '.join(space['kinds'])}; algorithms {', '.join(space['algorithms'])}",
        f"cost: {h['cost']} (thesis-speed processors, docs/recommend.md)",
    ] + ([f"noise seeds: {len(h['noise_seeds'])} ({', '.join(map(str, h['noise_seeds']))}) for every condition with "
          "noise; a candidate meets the requirement only under every seed"] if len(h["noise_seeds"]) > 1 else []) + (
        [f"ensemble: {h['ensemble']} members a run, q(0) moved by a few ulps (docs/spread.md); a candidate is "
          "judged by its worst member: a marginal one does not meet the requirement"] if h.get("ensemble") else [])


def _describe(r: dict, requirement: float) -> str:
    from archsim.loop.metrics import THRESHOLDS

    seeds = f"; {r['seeds_meeting']} of {r['seeds']} noise seeds meet it" if r.get("seeds", 1) > 1 else ""
    if r["diverged"]:
        when = f" at {r['diverged_at_s']:.2f} s" if _num(r["diverged_at_s"]) is not None else ""
        return f"diverged{when} ({r['failure']}): fails{seeds}"
    e = r["max_abs_error_rad"]
    m = requirement - e
    where = f"{m:.4f} rad under the required {requirement:g}" if m >= 0 else f"{-m:.4f} rad over the required {requirement:g}"
    spread = ""
    if r.get("ensemble", 1) > 1:
        straddles = f" {r['straddles']}" if isinstance(r.get("straddles"), str) else ""
        spread = (f" (worst of {r['ensemble']} members; median {r['max_abs_error_median']:.4f}, "
                  f"range {r['max_abs_error_min']:.4f}-{r['max_abs_error_max']:.4f})")
        if straddles:
            spread += f", marginal{straddles}: not all members meet it"
    margin = THRESHOLDS.fails_rad - e  # how far from failing; nothing to say of a run that already fails
    to_fail = f" ({margin:.4f} rad from fails)" if margin > 0 else ""
    return f"max|e| {e:.4f} rad{spread}, {r['verdict']}: {where}{to_fail}{seeds}"


def _machine(r: dict) -> str:
    return (f"{r['architecture']}: {r['processors']} processors x {r['unit_us']:g} us = cost {r['cost']:.4g}; "
            f"{r['algorithm']}" + (f" ({r['lag_mode']})" if isinstance(r["lag_mode"], str) else "")
            + f", lag {r['lag_samples']}, torque {r['control_delay_s'] * 1000:.2f} ms after its sample")


def text(found, header: dict, files: dict, notes: list[dict]) -> str:
    from archsim.experiments.edges import edge_line

    lines = header_lines(header)
    sched = found.scheduled
    behind = sum(1 for s in sched if not s.keeps_up)
    lines.append(f"schedules: {len(sched) - behind} candidates keep up with their period and were simulated; "
                 f"{behind} cannot keep up (their latency grows without bound): not simulated")
    for choice, note in zip(found.choices, notes):
        lines.append("")
        best, req = choice["best"], choice["requirement_rad"]
        speed = f"{choice['speed_m_s']:g} m/s"
        if best is None:
            lines.append(f"{speed}: nothing simulated (no candidate keeps up with its period)")
            continue
        if choice["found"]:
            lines.append(f"{speed}: {best['config']}")
        else:
            lines.append(f"{speed}: NOTHING in the space meets max |e| <= {req:g} rad; best found: {best['config']}")
        lines.append(f"    {_machine(best)}")
        lines.append(f"    {_describe(best, req)}")
        if not choice["found"]:
            lines.append(f"    why: {_reason(choice, note)}")
        edge = edge_line(choice["found"], note["edges"])
        if edge:
            lines.append(f"    {edge}")
        if not isinstance(best["lag_mode"], str) and header["conditions"] == 1:
            lines.append(f"    note: {best['algorithm']} identifies nothing: it is judged under the conditions above only; "
                         "--robust default adds an unknown payload and model error")
        if best["conditions"] > 1:
            lines.append(f"    worst of {best['conditions']} conditions: {_condition(found, best['worst_condition'])}")
        if best["config"] in files:
            lines.append(f"    file: {files[best['config']]}")
        nxt = choice["next_cheaper"]
        if nxt is None:
            lines.append("    next cheaper: none (the cheapest candidate that keeps up)")
        else:
            lines.append(f"    next cheaper: {nxt['config']} (cost {nxt['cost']:.4g}, {best['cost'] - nxt['cost']:.4g} "
                         f"less): {_describe(nxt, req)}")
        lines.append(f"    Pareto front, cost against max|e| ({len(choice['pareto'])} of {choice['simulated']}; "
                     "diverged runs left out):")
        width = max([len(r["config"]) for r in choice["pareto"]] + [6])
        lines.append(f"      {'cost':>7}  {'max|e| rad':>10}  {'verdict':<8}  config")
        for r in choice["pareto"]:
            mark = "  <- recommended" if r["config"] == best["config"] and choice["found"] else ""
            seeds = f"  {r['seeds_meeting']}/{r['seeds']} seeds" if r.get("seeds", 1) > 1 else ""
            lines.append(f"      {r['cost']:>7.4g}  {r['max_abs_error_rad']:>10.4f}  {r['verdict']:<8}  "
                         f"{r['config']:<{width}}{mark}{seeds}".rstrip())
    return "\n".join(lines) + "\n"


def _condition(found, index: int) -> str:
    cond = found.conditions[index] if index < len(found.conditions) else {}
    return ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}" for k, v in cond.items()) or "base"
