"""``archsim export-urdf``: write a robot as URDF so other tools load the same arm."""

from __future__ import annotations

import sys
from pathlib import Path

NAME = "export-urdf"
HELP = "Write a robot (any --robot: shipped, .toml, .urdf, example-robot-data) as a URDF file (loads into pinocchio.buildModelFromUrdf)."


def add_arguments(p):
    p.add_argument("--robot", default="puma600", help="shipped robot name, .toml or .urdf path, or example-robot-data arm (default: puma600; docs/robots.md)")
    p.add_argument("out", metavar="OUT.urdf", help="file to write")


def run(args) -> int:
    from archsim.commands.writable import writable_file

    writable_file(args.out, "OUT.urdf", formats=None)
    from archsim.dynamics.robot import load_robot  # noqa: PLC0415 - Pinocchio: not for --help
    from archsim.dynamics.urdf import write_urdf  # noqa: PLC0415

    spec = load_robot(args.robot)
    text = write_urdf(spec)
    out = Path(args.out)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    sys.stderr.write(f"archsim: wrote {out} ({spec.name}, {spec.n} joints)\n")
    return 0
