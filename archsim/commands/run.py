"""``archsim run``: one closed-loop run of a robot under a controller and a Timing."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from archsim.commands.ensemble_args import add_ensemble_argument, ensemble_from_args
from archsim.commands.loop_args import add_loop_arguments, check_idle, given, values_from_args
from archsim.commands.output_args import add_output_arguments, output_format
from archsim.errors import ConfigError

NAME = "run"
HELP = "Run one closed loop (robot, trajectory, controller, timing) and print its metrics and verdict."
#: Parameters an architecture's schedule fixes (``--arch``): given with it, they are an error.
FORMATS = ("table", "json")
TIMING_KEYS = ("timing.lag_samples", "timing.id_every", "timing.id_mode", "timing.control_delay_s",
               "timing.model_every", "timing.model_age", "timing.period_s")


def add_arguments(p):
    p.add_argument("--arch", default=None, metavar="CONFIG.toml",
                   help="take the Timing from this architecture's schedule of the algorithm it was built for (or "
                        "of --algorithm; then no timing.* parameter may be given)")
    p.add_argument("--plot", default=None, metavar="PNG", help="draw the per-joint tracking error over time (like thesis Fig. 4.1)")
    add_output_arguments(p, FORMATS)
    add_ensemble_argument(p)
    add_loop_arguments(p)


def number(text: str, key: str, value_type=float, allowed: str = "a number"):
    """Parse a CLI number, or a ConfigError naming the argument."""
    try:
        value = value_type(text)
    except (TypeError, ValueError):
        raise ConfigError(key, text, allowed) from None
    if value_type is float and not math.isfinite(value):
        raise ConfigError(key, text, allowed)
    return value


def arch_path(name: str, resolve) -> None:
    """An ``--arch`` that names no file is an error about ``--arch`` (not the positional CONFIG)."""
    try:
        resolve(name)
    except ConfigError as exc:
        raise ConfigError("--arch", name, exc.allowed) from None


def job_from_args(args):
    """The run as a :class:`~archsim.runner.jobs.Job`: the table's defaults, the given parameters, the
    architecture's Timing (``keeps_up`` False: the architecture cannot keep up, and has none)."""
    from archsim.loop.config import LoopConfig

    values = values_from_args(args)
    cfg = LoopConfig().with_values(values)
    if args.arch:
        from archsim.arch.config import resolve_path
        from archsim.runner.jobs import ArchSpec, make_job
        from archsim.loop import registry

        arch_path(args.arch, resolve_path)
        fixed = [k for k in values if k in TIMING_KEYS]
        if fixed:
            p = registry.param(fixed[0])
            raise ConfigError(p.flag, values[fixed[0]], "no value with --arch (the architecture's schedule fixes the timing)")
        # The architecture's algorithm, arm and Timing (make_job), unless given here.
        job = make_job(cfg, ArchSpec(args.arch).with_overrides(values))
        if job.keeps_up:
            job.loop.validate()
            check_idle([job.loop], given(args))
        return job
    cfg.validate()
    check_idle([cfg], given(args))
    from archsim.runner.jobs import Job

    return Job(cfg, "")


def run(args) -> int:
    from archsim.commands.writable import writable_file

    fmt = output_format(args)
    writable_file(args.plot, "--plot")
    job = job_from_args(args)  # bad input is reported before numba and Pinocchio are imported
    members = ensemble_from_args(args, values_from_args(args))
    if not job.keeps_up:  # a result, not an error: there is no Timing to run the loop on
        return cannot_keep_up(job, args, fmt)
    cfg = job.loop
    from archsim.loop.run import simulate  # noqa: PLC0415

    shown = RunProgress(sys.stderr)
    try:
        result = simulate(job.loop, progress=shown)
    finally:
        shown.end()
    summary = result.summary()
    if members > 1:  # member 0 is this run; the rest add the spread (docs/spread.md)
        from archsim.loop.ensemble import member_config, summaries_figures  # noqa: PLC0415

        rest = [simulate(member_config(cfg, i)).summary() for i in range(1, members)]
        summary["ensemble"] = summaries_figures([summary] + rest)
        summary["verdict"] = summary["ensemble"]["verdict"]
    if args.plot:
        from archsim.report.plots import plot_tracking_error

        plot_tracking_error(result, args.plot)
        sys.stderr.write(f"archsim: wrote {Path(args.plot).resolve()}\n")
    if fmt == "json":
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(format_summary(summary))
    return 0


class RunProgress:
    """``run: 1200/20000 samples (6%), 4.1 s`` on stderr while a long run goes on (:mod:`archsim.loop.watch`
    calls it every 0.5 s): redrawn in place on a terminal, else the first line and one every 10 s."""

    def __init__(self, stream):
        import time

        self.stream, self.clock = stream, time.perf_counter
        self.t0, self.last, self.drawn = self.clock(), None, False
        self.tty = bool(getattr(stream, "isatty", lambda: False)())

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        line = f"run: {done}/{total} samples ({100 * done / total:.0f}%), {now - self.t0:.1f} s"
        if self.tty:
            self.stream.write("\r" + line)
            self.drawn = True
        elif self.last is None or now - self.last >= 10.0:
            self.stream.write(line + "\n")
            self.last = now
        self.stream.flush()

    def end(self) -> None:
        """End a redrawn line, so what follows starts on a line of its own."""
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()


def cannot_keep_up(job, args, fmt: str) -> int:
    """``archsim run --arch`` of a machine that cannot keep up: its verdict and drift (nothing simulated)."""
    from archsim.des.keepup import VERDICT

    c = job.arch_columns
    period_s = job.loop.timing.period_s
    cfg = job.loop
    doc = {"verdict": VERDICT, "architecture": c["architecture"], "plan": c["plan"], "robot": cfg.robot,
           "algorithm": c["algorithm"], "controller": cfg.controller, "identifier": c["algorithm"].partition("/")[2]
           or None, "period_s": period_s, "drift_s": c["drift_s"], "simulated": False,
           "config": {**cfg.to_dict(), "timing": None}}  # no Timing: the schedule's grows with its samples
    if args.plot:
        sys.stderr.write(f"archsim: no plot {args.plot}: nothing was simulated ({VERDICT})\n")
    if fmt == "json":
        json.dump(doc, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"verdict            {VERDICT}\n"
          f"architecture       {doc['architecture']} ({doc['plan']}), {doc['algorithm']}, robot {doc['robot']}\n"
          f"falls behind       {doc['drift_s'] * 1e3:.3f} ms a sample (period {period_s * 1e3:g} ms): its latency "
          f"grows without bound, so there is no Timing and the loop was not run (archsim schedule {args.arch})")
    return 0


def format_summary(s: dict) -> str:
    joints = "  ".join(f"{e:.4f}" for e in s["max_error_rad"])
    lines = [
        f"robot              {s['robot']} ({len(s['max_error_rad'])} joints), trajectory {s['config']['trajectory']}",
        f"verdict            {s['verdict']}" + (f" ({' / '.join(s['ensemble']['straddles'])}: the members straddle "
                                                   "a threshold)" if s.get("ensemble", {}).get("straddles") else ""),
        f"max |e|            {s['max_abs_error_rad']:.4f} rad"
        + (f" (up to {s['diverged_at_s']:.3f} s, when it stopped)" if s["diverged_at_s"] is not None else ""),
        *ensemble_lines(s.get("ensemble")),
        f"max |e| per joint  {joints}",
        "max |e| arm, wrist " + ", ".join("-" if v != v else f"{v:.4f}" for v in
                                          (s.get("max_abs_error_arm_rad", math.nan), s.get("max_abs_error_wrist_rad", math.nan)))
        + " rad (joints 1-3, 4-n: the thesis's figures' panels)",
        "rms e per joint    " + "  ".join(f"{e:.4f}" for e in s["rms_error_rad"]),
        "peak |tau|         " + "  ".join(f"{t:.4g}" for t in s["peak_torque_nm"]) + " N m",
        f"speed              {s['speed_m_s']:.3f} m/s (peak tool speed)",
        f"lag                {s['lag_samples']} samples",
    ]
    t = s["config"]["timing"]
    extras = []
    if t["control_delay_s"] > 0:
        extras.append(f"torque {t['control_delay_s'] * 1e3:.2f} ms after its sample")
    if t["id_every"] > 1:
        extras.append(f"identifier every {t['id_every']} samples ({t['id_mode']})")
    if t["model_every"] > 1:
        extras.append(f"model terms every {t['model_every']} samples")
    if t["model_age"] > 0:
        extras.append(f"model from the state {t['model_age']} samples before its first use")
    lines.append(f"timing             T = {t['period_s'] * 1e3:g} ms" + "".join(f"; {x}" for x in extras) + f" [{t['source']}]")
    lines.append(f"duration           {s['duration_s']:.3f} s")
    if s["diverged_at_s"] is not None:
        lines.append(f"diverged at        {s['diverged_at_s']:.3f} s ({s['failure']})")
    if s["gain_median"] is not None:
        lines.append(f"identifier gain g  median {s['gain_median']:.3f}, max {s['gain_max']:.3f} (lag bound {s['gain_bound']:.3f})")
    lines.append(f"wall               {s['wall_s'] * 1e3:.1f} ms")
    from archsim.report.conditions import conditions_line, summary_frame, wrapped

    lines.append(wrapped(conditions_line(summary_frame(s)), 110))
    return "\n".join(lines)


def ensemble_lines(ens: dict | None) -> list[str]:
    """The ensemble's lines of the text summary (none for a plain run)."""
    if not ens:
        return []

    def rng(f):
        return f"median {f['median']:.4f}, range {f['min']:.4f}-{f['max']:.4f} rad ({100 * f['relative_range']:.2g} %)"

    stopped = f"; {ens['stopped']} stopped early" if ens["stopped"] else ""
    return [f"ensemble           {ens['members']} members ({ens['perturbation']}, docs/spread.md){stopped}",
            f"  max |e|          {rng(ens['max_abs_error_rad'])}",
            f"  worst rms e      {rng(ens['rms_worst_rad'])}"]
