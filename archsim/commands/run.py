"""``archsim run``: one closed-loop run of the PUMA under a controller and a Timing."""

from __future__ import annotations

import json
import math
import sys

from archsim.errors import ConfigError
from archsim.loop.run import CONTROLLERS, LoopConfig, simulate
from archsim.loop.identifiers import IDENTIFIERS
from archsim.dynamics.plant import BACKENDS
from archsim.loop.timing import ID_MODES, Timing

NAME = "run"
HELP = "Run one closed loop (robot, trajectory, controller, timing) and print its metrics and verdict."


def add_arguments(p):
    p.add_argument("--robot", default="puma600", help="shipped robot name or robot .toml (default: puma600)")
    p.add_argument("--trajectory", default="thesis", help="shipped trajectory name or .toml (default: thesis, Sect. 3.10)")
    p.add_argument("--controller", default="actc", help="one of " + ", ".join(CONTROLLERS) + " (default: actc; ct = exact model every sample)")
    p.add_argument("--identifier", default="kalman", help="one of " + ", ".join(IDENTIFIERS) + " (default: kalman; thesis = Sect. 5.1 as written)")
    p.add_argument("--speed", type=str, default=None, metavar="M_PER_S", help="peak linear tool speed; default: the trajectory's own (about 1.45 m/s)")
    p.add_argument("--arch", default=None, metavar="CONFIG.toml", help="take the Timing from this architecture's schedule (overrides --lag/--id-every/--delay-s)")
    p.add_argument("--lag", type=str, default="0", metavar="N", help="parameter lag N in samples (controller uses Theta(k-N)); default 0")
    p.add_argument("--id-every", type=str, default="1", metavar="M", help="identifier updates every M samples (default 1)")
    p.add_argument("--id-mode", default="skip", help="reduced-rate reading: " + " | ".join(ID_MODES) + " (default skip)")
    p.add_argument("--delay-s", type=str, default="0", metavar="S", help="torque applied S seconds after its sample (default 0)")
    p.add_argument("--period-s", type=str, default="0.016", metavar="T", help="sample period (default 0.016 s, thesis Sect. 3.10)")
    p.add_argument("--payload-kg", type=str, default="0", metavar="KG", help="point mass at the tool, unknown to the controller")
    p.add_argument("--model-scale", type=str, default="1", metavar="F", help="controller's nominal model = true masses and inertias times F")
    p.add_argument("--friction", type=str, default="0", metavar="B", help="viscous friction in the plant, N m s/rad (unknown to the controller)")
    p.add_argument("--noise-rad", type=str, default="0", metavar="S", help="encoder noise standard deviation (thesis Sect. 4.3: 0.001)")
    p.add_argument("--seed", type=str, default="0", metavar="S", help="seed of every random number (default 0)")
    p.add_argument("--omega", type=str, default="10", metavar="W", help="servo bandwidth w: K1 = 2w, K2 = w^2 (default 10 rad/s)")
    p.add_argument("--alpha", type=str, default="4e-8", help="thesis RLS: P(0) = alpha I (default 4e-8)")
    p.add_argument("--q-factor", type=str, default="100", help="default identifier: Q = factor x the rule's random-walk variance (default 100, docs/parameters.md)")
    p.add_argument("--r-factor", type=str, default="1", help="default identifier: R (measurement-noise variance) times this factor (default 1)")
    p.add_argument("--id-input", default="applied", help="U(k-1) the identifier sees: applied (time average of the torque that acted; default) | computed")
    p.add_argument("--engine", default="numba", help="loop engine: numba (compiled) | python (the reference); default numba")
    p.add_argument("--plant", default="numba", help="plant backend: " + " | ".join(BACKENDS) + " (default numba)")
    p.add_argument("--plot", default=None, metavar="PNG", help="draw the per-joint tracking error over time (like thesis Fig. 4.1)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text summary")


def number(text: str, key: str, kind=float, allowed: str = "a number"):
    """Parse a CLI number, or a ConfigError naming the argument."""
    try:
        value = kind(text)
    except (TypeError, ValueError):
        raise ConfigError(key, text, allowed) from None
    if kind is float and not math.isfinite(value):
        raise ConfigError(key, text, allowed)
    return value


def arch_path(name: str, resolve) -> None:
    """An ``--arch`` that names no file is an error about ``--arch`` (not the positional CONFIG)."""
    try:
        resolve(name)
    except ConfigError as exc:
        raise ConfigError("--arch", name, exc.allowed) from None


def config_from_args(args) -> LoopConfig:
    period = number(args.period_s, "--period-s", allowed="a period > 0 s")
    if args.arch:
        from archsim.arch import timing_for
        from archsim.arch.config import resolve_path

        from archsim.experiments.jobs import check_arch_joints

        arch_path(args.arch, resolve_path)
        timing, sched = timing_for(args.arch)
        check_arch_joints(args.robot, sched.to_dict()["config"].get("n"), args.arch)
    else:
        timing = Timing(
            period_s=period,
            lag_samples=number(args.lag, "--lag", int, "an integer >= 0"),
            id_every=number(args.id_every, "--id-every", int, "an integer >= 1"),
            id_mode=args.id_mode,
            control_delay_s=number(args.delay_s, "--delay-s", allowed="a delay >= 0 s"),
        )
    speed = None if args.speed is None else number(args.speed, "--speed", allowed="a peak tool speed > 0 m/s")
    if speed is not None and not speed > 0:
        raise ConfigError("--speed", args.speed, "a peak tool speed > 0 m/s")
    return LoopConfig(
        robot=args.robot,
        trajectory=args.trajectory,
        speed_m_s=speed,
        controller=args.controller,
        identifier=args.identifier,
        timing=timing,
        payload_kg=number(args.payload_kg, "--payload-kg", allowed="a mass >= 0 kg"),
        model_scale=number(args.model_scale, "--model-scale", allowed="a factor > 0"),
        friction_nms_rad=number(args.friction, "--friction", allowed="a coefficient >= 0"),
        noise_rad=number(args.noise_rad, "--noise-rad", allowed="a standard deviation >= 0 rad"),
        seed=number(args.seed, "--seed", int, "an integer >= 0"),
        omega_rad_s=number(args.omega, "--omega", allowed="a bandwidth > 0 rad/s"),
        thesis_alpha=number(args.alpha, "--alpha", allowed="P(0) scale > 0"),
        kalman_q_factor=number(args.q_factor, "--q-factor", allowed="a factor >= 0"),
        kalman_r_factor=number(args.r_factor, "--r-factor", allowed="a factor > 0"),
        engine=args.engine,
        id_input=args.id_input,
        plant=args.plant,
    )


def run(args) -> int:
    cfg = config_from_args(args)
    cfg.validate()
    result = simulate(cfg)
    summary = result.summary()
    if args.plot:
        from archsim.report.plots import plot_tracking_error

        plot_tracking_error(result, args.plot)
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(format_summary(summary))
    return 0


def format_summary(s: dict) -> str:
    joints = "  ".join(f"{e:.4f}" for e in s["max_error_rad"])
    lines = [
        f"verdict            {s['verdict']}",
        f"max |e|            {s['max_abs_error_rad']:.4f} rad",
        f"max |e| per joint  {joints}",
        f"rms e per joint    " + "  ".join(f"{e:.4f}" for e in s["rms_error_rad"]),
        f"peak |tau|         " + "  ".join(f"{t:.4g}" for t in s["peak_torque_nm"]) + " N m",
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
    lines.append(f"timing             T = {t['period_s'] * 1e3:g} ms" + "".join(f"; {x}" for x in extras) + f" [{t['source']}]")
    lines.append(f"duration           {s['duration_s']:.3f} s")
    if s["diverged_at_s"] is not None:
        lines.append(f"diverged at        {s['diverged_at_s']:.3f} s ({s['failure']})")
    if s["gain_median"] is not None:
        lines.append(f"identifier gain g  median {s['gain_median']:.3f}, max {s['gain_max']:.3f} (lag bound {s['gain_bound']:.3f})")
    lines.append(f"wall               {s['wall_s'] * 1e3:.1f} ms")
    return "\n".join(lines)
