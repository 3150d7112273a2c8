"""``archsim compare``: architectures side by side, each at several speeds."""

from __future__ import annotations

import sys

from archsim.commands.ensemble_args import add_ensemble_argument, ensemble_from_args
from archsim.commands.executor_args import add_executor_arguments, executor_from_args, report_store, samples_from_args
from archsim.commands.loop_args import add_loop_arguments, check_idle, given, robot_note, values_from_args
from archsim.commands.output_args import add_output_arguments, output_format
from archsim.commands.writable import writable_dir
from archsim.commands.run import TIMING_KEYS
from archsim.experiments.sweep import dimensions, parse_values

NAME = "compare"
HELP = "Schedule each architecture config, run its closed loop at each speed, and tabulate timing against tracking."
FORMATS = ("table", "csv", "md", "json", "none")


def add_arguments(p):
    p.add_argument("configs", nargs="+", metavar="CONFIG.toml",
                   help="architecture configs (files, or names in workloads/architectures/)")
    p.add_argument("--speeds", default="1.25,1.5,2.5,3.5,4.25", metavar="LIST",
                   help="peak tool speeds, m/s: a comma list or a:b:step (default: 1.25,1.5,2.5,3.5,4.25)")
    add_output_arguments(p, FORMATS)
    p.add_argument("--out", default=None, metavar="DIR", help="also write compare.csv, .md, .parquet and plots here")
    p.add_argument("--samples", default="100", metavar="K", help="samples the DES schedules (default 100)")
    add_ensemble_argument(p)
    add_loop_arguments(p, skip=TIMING_KEYS + ("speed_m_s",))  # the architectures fix the timing; --speeds
    add_executor_arguments(p)


def run(args) -> int:
    fmt = output_format(args)
    writable_dir(args.out, "--out")
    writable_dir(args.store, "--store")
    from archsim.loop.config import LoopConfig

    speeds = parse_values(args.speeds, dimensions()["speed_m_s"], "--speeds")
    skip = TIMING_KEYS + ("speed_m_s",)
    values = values_from_args(args, skip=skip)
    base = LoopConfig().with_values(values)
    samples = samples_from_args(args)
    members = ensemble_from_args(args, values)
    # Bad values are reported above, before the loop's numerics, pandas and Dask are imported.
    from archsim.experiments.compare import COLUMNS, SHOWN, compare  # noqa: PLC0415
    from archsim.runner.ensemble import with_ensemble  # noqa: PLC0415
    from archsim.report.comparison import terminal_report, with_algorithm_labels  # noqa: PLC0415
    from archsim.report.conditions import conditions_line  # noqa: PLC0415
    from archsim.report.tables import render, use_colour, write_tables  # noqa: PLC0415

    executor = executor_from_args(args)
    from archsim.experiments.compare import compare_jobs  # noqa: PLC0415

    check_idle([j.loop for j in compare_jobs(args.configs, speeds, base, samples, values)], given(args, skip))
    # compare() resolves and checks every job before it runs any (bad input: nothing written).
    df = compare(args.configs, args.store, speeds, base, executor, samples, overrides=values, ensemble=members)
    report_store(df)
    conditions = conditions_line(df)
    if fmt == "table":
        print(terminal_report(df, colour=use_colour(sys.stdout)))
    elif fmt != "none":  # Markdown is read: the line heads it; CSV and JSON carry the conditions as columns
        if fmt == "md":
            sys.stdout.write(conditions + "\n\n")
        else:
            sys.stderr.write(f"archsim: {conditions}\n")
        sys.stdout.write(render(df, with_ensemble(COLUMNS, members), fmt).rstrip("\n") + "\n")
    sys.stderr.write(robot_note(df))
    if args.out:
        from archsim.commands.output_args import write_out

        write_out(args.out, lambda: write_tables(df, args.out, "compare", with_ensemble(SHOWN, members), conditions),
                  lambda: (with_algorithm_labels(df), "config"))
    return 0
