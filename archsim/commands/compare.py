"""``archsim compare``: architectures side by side, each at several speeds."""

from __future__ import annotations

import sys

from archsim.commands.executor_args import add_executor_arguments, executor_from_args, report_store, samples_from_args
from archsim.commands.loop_args import add_loop_arguments, values_from_args
from archsim.commands.run import TIMING_KEYS
from archsim.errors import ConfigError
from archsim.experiments.sweep import dimensions, parse_values

NAME = "compare"
HELP = "Schedule each architecture config, run its closed loop at each speed, and tabulate timing against tracking."
FORMATS = ("table", "csv", "md", "json")


def add_arguments(p):
    p.add_argument("configs", nargs="+", metavar="CONFIG.toml",
                   help="architecture configs (files, or names in workloads/architectures/)")
    p.add_argument("--speeds", default="1.25,1.5,2.5,3.5,4.25", metavar="LIST",
                   help="peak tool speeds, m/s: a comma list or a:b:step (default: 1.25,1.5,2.5,3.5,4.25)")
    p.add_argument("--format", default="table", help="stdout format: " + " | ".join(FORMATS) + " (default table)")
    p.add_argument("--out", default=None, metavar="DIR", help="also write compare.csv, .md, .parquet and plots here")
    p.add_argument("--samples", default="100", metavar="K", help="samples the DES schedules (default 100)")
    add_loop_arguments(p, skip=TIMING_KEYS + ("speed_m_s",))  # the architectures fix the timing; --speeds
    add_executor_arguments(p)


def with_algorithm_labels(df):
    """The table with each row's ``config`` naming its algorithm too, for the plots' legends."""
    def label(config, algorithm, lag_mode):
        mode = f", {lag_mode}" if isinstance(lag_mode, str) else ""
        return f"{config} ({algorithm}{mode})" if isinstance(algorithm, str) else config

    return df.assign(config=[label(c, a, m) for c, a, m in zip(df["config"], df.get("algorithm", [None] * len(df)),
                                                              df.get("lag_mode", [None] * len(df)))])


def run(args) -> int:
    if args.format not in FORMATS:
        raise ConfigError("--format", args.format, "one of " + ", ".join(FORMATS))
    from archsim.loop.config import LoopConfig

    speeds = parse_values(args.speeds, dimensions()["speed_m_s"], "--speeds")
    values = values_from_args(args, skip=TIMING_KEYS + ("speed_m_s",))
    base = LoopConfig().with_values(values)
    samples = samples_from_args(args)
    # Bad values are reported above, before the loop's numerics, pandas and Dask are imported.
    from archsim.experiments.compare import COLUMNS, SHOWN, TERMINAL_COLUMNS, compare, verdict_grid  # noqa: PLC0415
    from archsim.report.tables import render, text_table, use_colour, write_tables  # noqa: PLC0415

    executor = executor_from_args(args)
    # compare() resolves and checks every job before it runs any (bad input: nothing written).
    df = compare(args.configs, args.store, speeds, base, executor, samples, overrides=values)
    report_store(df)
    if args.format == "table":
        print(text_table(df, TERMINAL_COLUMNS, colour=use_colour(sys.stdout)))
        print()
        grid = verdict_grid(with_algorithm_labels(df))
        print(text_table(grid, list(grid.columns)))
    else:
        sys.stdout.write(render(df, COLUMNS, args.format).rstrip("\n") + "\n")
    if args.out:
        from archsim.report.sweep_plots import plot_all

        files = write_tables(df, args.out, "compare", SHOWN)
        plots = plot_all(with_algorithm_labels(df), args.out, series="config")
        sys.stderr.write(f"archsim: wrote {', '.join(str(f) for f in files + plots)}\n")
    return 0
