"""``archsim sweep``: a grid over any parameter of the loop (and an architecture's processors and unit time)."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

from archsim.commands.executor_args import add_executor_arguments, executor_from_args, report_store, samples_from_args
from archsim.commands.loop_args import add_loop_arguments, check_idle, robot_note, algorithm_values, given
from archsim.commands.output_args import add_output_arguments, output_format, write_out
from archsim.commands.writable import writable_dir
from archsim.commands.run import arch_path
from archsim.experiments.sweep import ARCH_PARAMS, dimensions, parse_grid, sweep_jobs, varied
from archsim.loop.record import column_of
from archsim.loop import registry

NAME = "sweep"
HELP = "Run a grid of closed loops (e.g. --lag 0:8 --speed 0.5:4.5:0.5) on Dask into the result store; table and plots."
FORMATS = ("table", "csv", "md", "json", "none")

#: Metric columns of the printed table (after the swept dimensions' columns).
METRICS = ("max_abs_error_rad", "max_abs_error_arm_rad", "max_abs_error_wrist_rad", "rms_worst_rad", "gain_max", "gain_bound", "verdict", "diverged_at_s", "failure")
ARCH_COLUMNS = ("algorithm", "lag_mode", "processors", "unit_us", "latency_s", "lag_samples", "deadline_met", "drift_s")


#: Columns the terminal table keeps even when every row has the same value (what the sweep measured).
KEPT = ("max_abs_error_rad", "verdict")


def terminal_columns(df, columns: list[str]) -> tuple[list[str], list[str]]:
    """What ``--format table`` prints: ``columns`` without those equal in every row (stated once, below
    the table) and without ``diverged_at_s`` and ``failure`` (a stopped run's error says ``to T s``;
    the failures are listed once).  The files keep every column."""
    constant = [c for c in columns if c not in KEPT and c in df.columns and len(df) > 1
                and df[c].astype(str).nunique(dropna=False) == 1]
    cols = [c for c in columns if c not in constant and c not in ("diverged_at_s", "failure")]
    notes = []
    if constant:
        notes.append("same in every row: " + ", ".join(f"{c} {_cell(df[c].iloc[0])}" for c in constant))
    if "failure" in df.columns:
        failures = [f for f in dict.fromkeys(df["failure"]) if isinstance(f, str) and f]
        if failures:
            notes.append("stopped runs (max |e| ... to T s, up to the stop): " + "; ".join(failures))
    return cols, notes


def _cell(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def add_arguments(p):
    g = p.add_argument_group("architecture dimensions (need --arch; values: a:b, a:b:step, or a comma list)")
    for dim in ARCH_PARAMS.values():
        pes = dim.key == "processors"  # the PEs (column pes); the processors column counts them all
        g.add_argument(dim.flag, *(("--pes",) if pes else ()), dest=f"dim_{dim.key}", default=None, metavar="VALUES",
                       help=dim.allowed + ("; the architecture's PEs (array pes, dual-rate id_pes), column pes "
                                           "(the processors column counts every processor, control included)"
                                           if pes else ""))
    add_loop_arguments(p, values=True)
    p.add_argument("--arch", default=None, metavar="CONFIG.toml",
                   help="take each point's Timing from this architecture's schedule (needed by --processors, --unit-us)")
    p.add_argument("--samples", default="100", metavar="K", help="samples the DES schedules (default 100)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="where the table (table.csv/.md/.parquet) and plots go (default: results/sweeps/<sweep id>)")
    add_output_arguments(p, FORMATS)
    p.add_argument("--no-plots", action="store_true", help="write the table only")
    add_executor_arguments(p)


def run(args) -> int:
    fmt = output_format(args)
    writable_dir(args.out or Path("results") / "sweeps", "--out")
    writable_dir(args.store, "--store")
    from archsim.loop.config import LoopConfig

    texts = given(args)
    fixed = {k: registry.param(k).parse(t, where) for k, (where, t) in texts.items() if not registry.param(k).sweepable}
    swept = {k: v for k, v in texts.items() if k not in fixed}
    swept.update({key: (dim.flag, getattr(args, f"dim_{key}")) for key, dim in ARCH_PARAMS.items()
                  if getattr(args, f"dim_{key}") is not None})
    grid = parse_grid(swept)  # bad values are reported before the loop's numerics, pandas and Dask are imported
    from archsim.runner.distributed import run_jobs  # noqa: PLC0415
    from archsim.runner.store import ResultStore  # noqa: PLC0415
    from archsim.report.tables import render, use_colour, write_tables  # noqa: PLC0415

    base = LoopConfig().with_values({**fixed, **algorithm_values(args, fixed)})
    samples = samples_from_args(args)
    executor = executor_from_args(args)
    if args.arch:
        from archsim.arch.config import resolve_path

        arch_path(args.arch, resolve_path)
    jobs = sweep_jobs(grid, base, args.arch, samples, overrides={**fixed, **algorithm_values(args, fixed)})  # every point checked before anything runs
    check_idle([j.loop for j in jobs], texts)
    sweep_id = hashlib.sha256("\n".join(j.key for j in jobs).encode()).hexdigest()[:12]
    out = Path(args.out) if args.out else Path("results") / "sweeps" / sweep_id
    from archsim.report.conditions import conditions_line, per_row_columns, wrapped
    df = run_jobs(jobs, ResultStore(args.store), executor, label="sweep")  # the run record: the tables' names
    report_store(df)

    shown = [column_of(n) for n in dimensions() if n in grid] + ["speed_m_s", "lag_samples"]
    if args.arch:
        shown += list(ARCH_COLUMNS)
    shown = list(dict.fromkeys(shown + list(METRICS)))
    conditions = conditions_line(df)
    series = series_of(grid, df, bool(args.arch))
    if fmt in ("table", "md"):
        sys.stdout.write((wrapped(conditions) if fmt == "table" else conditions) + "\n\n")
    elif fmt != "none":
        sys.stderr.write(f"archsim: {conditions}\n")
    if fmt != "none":
        cols, notes = (terminal_columns(df, per_row_columns(df, shown)) if fmt == "table"  # the line states the rest
                       else (shown, []))
        text = render(df, cols, fmt, colour=use_colour(sys.stdout) and fmt == "table")
        sys.stdout.write(text.rstrip("\n") + "\n" + "".join(f"{note}\n" for note in notes))
    sys.stderr.write(robot_note(df))
    from archsim.des.keepup import ALL_VERDICTS, VERDICT

    counts = df["verdict"].value_counts()
    tally = ", ".join(f"{counts.get(v, 0)} {v}" for v in ALL_VERDICTS if v != VERDICT or counts.get(v, 0))
    sys.stderr.write(f"archsim: sweep {sweep_id}: {len(df)} runs ({df.attrs['computed']} computed, "
                     f"{df.attrs['reused']} from {args.store}): {tally}\n")
    write_out(out, lambda: write_tables(df, out, "table", shown, conditions),
              lambda: None if args.no_plots else (df, series))
    return 0


def series_of(grid: dict, df, arch: bool) -> str:
    """What the plots draw one series (and a heatmap row) of: the lag, else with an architecture its unit
    time or PEs, else the first other dimension swept (``--set plant.friction_nms_rad=0:2:0.5``)."""
    if "timing.lag_samples" in varied(grid):
        return "lag_samples"
    if arch and ("unit_us" in varied(grid) or "processors" in varied(grid)):
        return "unit_us" if "unit_us" in varied(grid) else "pes"
    swept = [column_of(k) for k in varied(grid) if k != "speed_m_s"]
    # with an architecture and nothing else swept, its algorithm: one row (the lag may be its schedule's or none)
    return next((c for c in swept if c in df.columns), "algorithm" if arch else "lag_samples")
