"""``archsim check``: validate config files against the schema without running anything."""

from __future__ import annotations

import sys
from pathlib import Path

from archsim import schema
from archsim.errors import ConfigError

NAME = "check"
HELP = ("Validate robot, trajectory, architecture, experiment and recommend-space files (file type from the directory or the "
        "content) without running anything: 'ok FILE (file type)' per valid file, one error line per invalid one, exit 2 if any.")


def add_arguments(p):
    p.add_argument("files", nargs="+", metavar="FILE", help="TOML files (workloads/*/*.toml and your own), or .urdf robots")
    p.add_argument("--file-type", "--kind", dest="file_type", default=None, choices=schema.FILE_TYPES,
                   help="the files' type (default: detected per file; --kind is its older spelling)")
    p.add_argument("--robot", default=None,
                   help="robot a trajectory is checked against (default: every shipped robot with its number of joints)")


def check_file(path: str, file_type: str | None = None, robot: str | None = None) -> tuple[str, str]:
    """Validate one file as its loader would: ``(file type, detail)`` or a ConfigError."""
    if Path(path).suffix.lower() == ".urdf":  # a URDF robot (docs/robots.md)
        from archsim.dynamics.robot import load_robot

        spec = load_robot(path)
        return "robot", f"{spec.n} joints, URDF"
    data = schema.read_toml(path)
    file_type = file_type or schema.detect_file_type(path, data)
    if file_type == "robot":
        from archsim.dynamics.robot import build_model, load_robot

        spec = load_robot(path)
        build_model(spec)
        if spec.trajectory is not None:  # the trajectory the file names must fit it
            from archsim.dynamics.trajectory import load_move

            load_move(None, spec)
        return file_type, f"{spec.n} joints"
    if file_type == "trajectory":
        from archsim.dynamics.robot import available_robots, load_robot
        from archsim.dynamics.trajectory import load_move

        if robot is not None:
            robots = [load_robot(robot)]
        else:
            n = len(schema.validate(data, schema.TRAJECTORY, path)["q_start_deg"])
            robots = [r for r in map(load_robot, available_robots()) if r.n == n]
        for spec in robots:
            load_move(path, spec)
        if not robots:
            load_move(path, None)
            return file_type, "no shipped robot has its number of joints: limits not checked"
        return file_type, "for " + ", ".join(r.name for r in robots)
    if file_type == "architecture":
        from archsim.arch import build_plan, load_config

        cfg = load_config(path)
        build_plan(cfg)
        arm = f"robot {cfg.robot}" if cfg.robot else f"{cfg.n} joints"
        return file_type, f"{cfg.arch} {cfg.name!r}, {arm}, {cfg.algorithm.name}"
    if file_type == "experiment":
        from archsim.experiments.claims import load_experiment

        load_experiment(path)
        return file_type, ""
    if file_type == "space":
        from archsim.experiments.space import load_space

        space = load_space(path)
        return file_type, f"{space.name!r}, {len(space.families)} families"
    raise ConfigError("--file-type", file_type, "one of " + ", ".join(schema.FILE_TYPES))


def run(args) -> int:
    bad = 0
    for path in args.files:
        try:
            if not Path(path).suffix:  # a bare name would be looked up among the shipped files
                raise ConfigError("file", path, "a path to a .toml file")
            file_type, detail = check_file(path, args.file_type, args.robot)
        except ConfigError as exc:
            bad += 1
            sys.stderr.write(f"archsim: error: {exc}\n")
            continue
        print(f"ok {path} ({file_type}{', ' + detail if detail else ''})")
    return 2 if bad else 0
