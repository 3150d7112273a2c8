"""``archsim schedule``: run an architecture's DES and print its timing (and a Gantt chart)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from archsim.commands.loop_args import add_robot_argument, robot_from_args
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
    p.add_argument("--lag-mode", default=None, metavar="MODE", help="literal | compensated (default: the file's, "
                   "else the identifier's own)")
    add_robot_argument(p)
    p.add_argument("--gantt", metavar="PNG", default=None, help="draw the first samples as a Gantt chart")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args) -> int:
    if args.unit_us is not None and not (math.isfinite(args.unit_us) and args.unit_us > 0):
        raise ConfigError("--unit-us", args.unit_us, "a time > 0 us")
    if args.gantt is not None and not Path(args.gantt).parent.exists():
        raise ConfigError("--gantt", args.gantt, "a path in an existing directory")
    from archsim.commands.outputs import writable_file

    writable_file(args.gantt, "--gantt")
    cfg = args.config
    if args.algorithm is not None or args.lag_mode is not None:
        from archsim.arch import load_config
        from archsim.loop.algorithm import Algorithm

        if args.lag_mode is not None and args.lag_mode not in ("literal", "compensated"):
            raise ConfigError("--lag-mode", args.lag_mode, "one of literal, compensated")
        cfg = load_config(args.config)
        text = args.algorithm or cfg.algorithm.name
        cfg = cfg.with_algorithm(Algorithm.parse(text, args.lag_mode))
    robot = robot_from_args(args)
    if robot is not None:
        from archsim.arch import load_config
        from archsim.experiments.jobs import arch_for_robot, check_arch_joints

        cfg = arch_for_robot(load_config(cfg) if isinstance(cfg, str) else cfg, robot)
        check_arch_joints(robot, cfg.n, args.config)
    from archsim.arch import schedule  # noqa: PLC0415 - SimPy: after the arguments are checked, not for --help

    res = schedule(cfg, args.samples, args.unit_us)
    if args.gantt:
        from archsim.report.gantt import plot_gantt

        plot_gantt(res, args.gantt)
    d = res.to_dict()
    if args.json:
        print(json.dumps(d, indent=2, default=str))
        return 0
    tim = res.timing()
    print(f"{d['architecture']}  ({d['source']})")
    robot = d["config"].get("robot")
    print(f"  robot             {robot if robot else 'none named'} ({d['config']['n']} joints: the op counts' n)")
    print(f"  period            {d['period_s'] * 1e3:.3f} ms, {d['samples']} samples, overrun policy '{d['overrun']}'")
    if d["periodic"]:  # the DES stopped once its state repeated (docs/des.md)
        p = d["periodic"]
        if p.get("kind") == "drift":  # a saturated machine: the same work, later every period (docs/des.md)
            n = p["period_samples"]
            print(f"  periodic          falls behind at a constant rate from front sample {p['from_sample']}: "
                  f"{n} sample{'s' if n != 1 else ''} done every {p['period_s'] * 1e3:.3f} ms; simulated "
                  f"{p['simulated_samples']} samples ({d['events']} events), the rest repeats, shifted")
        else:
            print(f"  periodic          from sample {p['from_sample']}, period {p['period_samples']} samples; "
                  f"simulated {p['simulated_samples']} samples ({d['events']} events), the rest repeats")
    alg = d["config"].get("algorithm")
    mode = d["config"].get("lag_mode")
    print(f"  algorithm         {alg}{f' ({mode})' if mode else ''}; scheduled {' + '.join(d['scheduled'])}")
    print(f"  latency (max)     {d['latency_s'] * 1e3:.3f} ms   (mean {d['latency_mean_s'] * 1e3:.3f} ms)")
    print(f"  lag N             {d['lag_samples']}" + (f"  per sample {list(tim.lag_per_sample)}" if tim.lag_per_sample else ""))
    print(f"  control delay     {d['control_delay_s'] * 1e3:.3f} ms")
    print(f"  id_every          {tim.id_every}   model_every {tim.model_every}")
    throughput = "met" if d["deadline_met"] else "missed"
    late = d["latency_s"] is not None and d["latency_s"] > d["period_s"]
    latency = (f"{d['latency_s'] * 1e3:.2f} ms > T" if late else "within T") if d["latency_s"] is not None else "-"
    print(f"  throughput        {throughput}: every processor's work of a sample within a period "
          f"({d['misses']} misses, {d['actions_total']} policy actions)")
    print(f"  latency           {latency} (the torque {'after' if late else 'before'} the next sample)")
    print(f"  processors        {d['processors']}  ({', '.join(d['processor_names'])})")
    for name, st in d["stages"].items():
        span = st["max_span_s"]
        print(f"  stage {name:<22} every {st['every']:<3} max span {span * 1e3 if span is not None else float('nan'):8.3f} ms"
              f"  missed {st['missed']}  skipped {st['skipped']}")
    for name, u in d["utilization"].items():
        print(f"  util {name:<24} {u * 100:6.1f} %")
    if args.gantt:
        print(f"wrote {args.gantt}")
    return 0
