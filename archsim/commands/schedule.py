"""``archsim schedule``: run an architecture's DES and print its timing (and a Gantt chart)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from archsim.commands.loop_args import add_robot_argument, robot_from_args
from archsim.commands.output_args import add_output_arguments, output_format
from archsim.errors import ConfigError

NAME = "schedule"
HELP = "Schedule K samples of an architecture (workloads/architectures/*.toml) and report its Timing."


def add_arguments(p):
    p.add_argument("config", metavar="CONFIG.toml", help="architecture config (path or shipped name)")
    p.add_argument("--samples", type=int, default=None, metavar="K", help="samples to schedule (default: config, 100)")
    p.add_argument("--unit-us", type=float, default=None, metavar="U",
                   help="one unit of computation (1 mult + 1 add) in us, for every processor")
    p.add_argument("--algorithm", default=None, metavar="NAME",
                   help="schedule this algorithm (controller[/identifier], e.g. actc/kalman) instead of the file's")
    p.add_argument("--lag-mode", default=None, metavar="MODE", help="literal | compensated | controller (default: the file's, "
                   "else the identifier's own)")
    add_robot_argument(p)
    p.add_argument("--gantt", metavar="PNG", default=None, help="draw the first samples as a Gantt chart")
    add_output_arguments(p, ("table", "json"))


def run(args) -> int:
    fmt = output_format(args)
    if args.unit_us is not None and not (math.isfinite(args.unit_us) and args.unit_us > 0):
        raise ConfigError("--unit-us", args.unit_us, "a time > 0 us")
    if args.gantt is not None and not Path(args.gantt).parent.exists():
        raise ConfigError("--gantt", args.gantt, "a path in an existing directory")
    from archsim.commands.writable import writable_file

    writable_file(args.gantt, "--gantt")
    cfg = args.config
    if args.algorithm is not None or args.lag_mode is not None:
        from archsim.arch import load_config
        from archsim.loop.algorithm import Algorithm

        from archsim.loop.registry import check_lag_mode

        check_lag_mode(args.lag_mode)
        cfg = load_config(args.config)
        text = args.algorithm or cfg.algorithm.name
        cfg = cfg.with_algorithm(Algorithm.parse(text, args.lag_mode))
    robot = robot_from_args(args)
    if robot is not None:
        from archsim.arch import load_config
        from archsim.runner.jobs import arch_for_robot, check_arch_joints

        cfg = arch_for_robot(load_config(cfg) if isinstance(cfg, str) else cfg, robot)
        check_arch_joints(robot, cfg.n, args.config)
    from archsim.arch import keep_up, load_config, schedule  # noqa: PLC0415 - SimPy: after the checks, not for --help

    cfg = load_config(cfg) if isinstance(cfg, str) else cfg
    cfg = cfg.with_unit(args.unit_us) if args.unit_us is not None else cfg
    res = schedule(cfg, args.samples)
    keeping, rule = keep_up(cfg)  # the one rule, on its own schedule: the same whatever --samples
    if args.gantt:
        from archsim.report.gantt import plot_gantt

        plot_gantt(res, args.gantt)
    d = res.to_dict()
    if not keeping.keeps_up:  # what grows with the samples scheduled is no result
        d.update(latency_s=None, latency_mean_s=None, lag_samples=None, control_delay_s=None, timing=None)
    d["keeps_up"] = keeping.to_dict()
    if fmt == "json":
        print(json.dumps(d, indent=2, default=str))
    else:
        print("\n".join(report(res, d) if keeping.keeps_up else behind_report(rule, keeping)))
    if args.gantt:
        sys.stderr.write(f"archsim: wrote {args.gantt}\n")
    return 0


def _head(d: dict, samples: bool = True) -> list[str]:
    robot = d["config"].get("robot")
    alg, mode = d["config"].get("algorithm"), d["config"].get("lag_mode")
    return [f"{d['architecture']}  ({d['source']})",
            f"  robot             {robot if robot else 'none named'} ({d['config']['n']} joints: the op counts' n)",
            f"  period            {d['period_s'] * 1e3:.3f} ms, " + (f"{d['samples']} samples, " if samples else "")
            + f"overrun policy '{d['overrun']}'",
            f"  algorithm         {alg}{f' ({mode})' if mode else ''}; scheduled {' + '.join(d['scheduled'])}"]


def _tail(d: dict) -> list[str]:
    return ([f"  processors        {d['processors']}  ({', '.join(d['processor_names'])})"]
            + [f"  util {name:<24} {u * 100:6.1f} %" for name, u in d["utilization"].items()])


def behind_report(rule, keeping) -> list[str]:
    """The text for a machine that cannot keep up: the rule's own schedule (docs/des.md, "Keeping up"), so
    nothing in it depends on ``--samples``."""
    d = rule.to_dict()
    p = d["periodic"]
    lines = _head(d, samples=False) + [f"  verdict           {keeping.text(d['period_s'])}"]
    if p.get("lock") == "drift":
        n = p["period_samples"]
        lines.append(f"  drift             from front sample {p['from_sample']}: {n} sample{'s' if n != 1 else ''} done "
                     f"every {p['period_s'] * 1e3:.3f} ms (the DES's drift lock, docs/des.md)")
    lines.append("  latency, lag      none: they grow without bound, so those of K samples are K's (no Timing; "
                 "compare, sweep and run --arch say 'cannot keep up' and simulate nothing)")
    lines += [f"  stage {name:<22} " + (f"falls behind {v * 1e3:.3f} ms a sample" if v > 0 else "keeps up")
              for name, v in keeping.stages.items()]
    return lines + _tail(d)


def report(res, d: dict) -> list[str]:
    """The text for a machine that keeps up: its K-sample schedule's latency, lag and Timing."""
    tim = res.timing()
    lines = _head(d)
    if d["periodic"]:  # the DES stopped once its state repeated (docs/des.md)
        p = d["periodic"]
        lines.append(f"  periodic          from sample {p['from_sample']}, period {p['period_samples']} samples; "
                     f"simulated {p['simulated_samples']} samples ({d['events']} events), the rest repeats")
    lines += [
        f"  keeps up          yes (docs/des.md, Keeping up)",
        f"  latency (max)     {d['latency_s'] * 1e3:.3f} ms   (mean {d['latency_mean_s'] * 1e3:.3f} ms)",
        f"  lag N             {d['lag_samples']}" + (f"  per sample {list(tim.lag_per_sample)}" if tim.lag_per_sample else ""),
        f"  control delay     {d['control_delay_s'] * 1e3:.3f} ms",
        f"  id_every          {tim.id_every}   model_every {tim.model_every}   model_age {tim.model_age}",
    ]
    throughput = "met" if d["deadline_met"] else "missed"
    late = d["latency_s"] is not None and d["latency_s"] > d["period_s"]
    latency = (f"{d['latency_s'] * 1e3:.2f} ms > T" if late else "within T") if d["latency_s"] is not None else "-"
    lines.append(f"  throughput        {throughput}: every processor's work of a sample within a period "
                 f"({d['misses']} misses, {d['actions_total']} policy actions)")
    lines.append(f"  latency           {latency} (the torque {'after' if late else 'before'} the next sample)")
    lines.append(f"  processors        {d['processors']}  ({', '.join(d['processor_names'])})")
    for name, st in d["stages"].items():
        span = st["max_span_s"]
        lines.append(f"  stage {name:<22} every {st['every']:<3} max span "
                     f"{span * 1e3 if span is not None else float('nan'):8.3f} ms  missed {st['missed']}  skipped {st['skipped']}")
    return lines + _tail(d)[1:]
