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


def with_algorithm_labels(df):
    """The table with each row's ``config`` naming its algorithm too, for the plots' legends."""
    def label(config, algorithm, lag_mode):
        mode = f", {lag_mode}" if isinstance(lag_mode, str) else ""
        return f"{config} ({algorithm}{mode})" if isinstance(algorithm, str) else config

    return df.assign(config=[label(c, a, m) for c, a, m in zip(df["config"], df.get("algorithm", [None] * len(df)),
                                                              df.get("lag_mode", [None] * len(df)))])


def terminal_report(df, colour: bool = False) -> str:
    """What ``--format table`` prints: the conditions line, one row per configuration, the verdict grid."""
    from archsim.experiments.compare import TERMINAL_COLUMNS, verdict_grid
    from archsim.report.conditions import conditions_line, wrapped
    from archsim.report.tables import text_table

    grid = verdict_grid(df)
    parts = [wrapped(conditions_line(df)), "", text_table(per_config(df), TERMINAL_COLUMNS), "",
             text_table(grid, list(grid.columns), colour=colour)]
    notes = stop_notes(df)
    if "behind_ms" in parts[2].splitlines()[0]:
        notes.append("behind_ms = how much later, each sample, a machine that cannot keep up finishes "
                     "(its latency grows without bound: no Timing, not simulated; docs/verdicts.md)")
    return "\n".join(parts + ([""] + notes if notes else []))


def per_config(df):
    """One row per configuration: what its schedule gives (:data:`TERMINAL_COLUMNS`, times in ms), the
    conditions it does not share with every other row, and its ``architecture`` (the file's ``name``)
    only where that is not the ``config`` label already."""
    from archsim.experiments.compare import TERMINAL_COLUMNS
    from archsim.report.conditions import per_row_columns

    first = df.drop_duplicates("config")
    out = first.assign(period_ms=first["period_s"] * 1e3, latency_ms=first["latency_s"] * 1e3,
                       lag=first["lag_samples"], deadline=first["deadline_met"])
    behind = first["keeps_up"].eq(False) if "keeps_up" in first.columns else None
    if behind is not None and behind.any():  # ms a sample a machine that cannot keep up falls further behind
        out = out.assign(behind_ms=(first["drift_s"] * 1e3).where(behind))
    cols = [c for c in per_row_columns(df, TERMINAL_COLUMNS) if c in out.columns]
    if df["period_s"].nunique(dropna=False) == 1:
        cols.remove("period_ms")
    if "architecture" in cols and (out["architecture"] == out["config"]).all():
        cols.remove("architecture")
    return out[cols].reset_index(drop=True)


def stop_notes(df) -> list[str]:
    """What the grid's ``id`` and ``div`` mean in this table: each code with the failures it stands for."""
    from archsim.experiments.compare import stop_code

    codes: dict[str, list[str]] = {}
    for by, d, failure in zip(df.get("stopped_by", [None] * len(df)), df["diverged_at_s"], df["failure"]):
        code = stop_code(by, d)
        if code is not None and isinstance(failure, str) and failure not in codes.setdefault(code, []):
            codes[code].append(failure)
    what = {"id": "the identifier's update failed at T s", "div": "the loop diverged at T s"}
    return [f"{code + ' T s':<8} = {what[code]} ({'; '.join(texts)})" for code, texts in codes.items()] + (
        ["(the max |e| of a stopped run, up to its stop: --format csv)"] if codes else [])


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
    from archsim.experiments.ensemble import with_ensemble  # noqa: PLC0415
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
