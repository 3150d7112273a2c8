"""The ``archsim`` command: one subcommand per module in ``archsim/commands/``.

Each command module defines ``NAME``, ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``.  Bad input anywhere becomes one line on stderr and exit
code 2 (:class:`archsim.errors.ConfigError`), with nothing half-written.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys

from archsim.version import __version__
from archsim.errors import ConfigError

# Module names under archsim.commands, in the order --help lists them.
COMMANDS = ("run", "compare", "sweep", "recommend", "reproduce", "schedule", "optable", "export_urdf", "check", "params")


class _Parser(argparse.ArgumentParser):
    """argparse, but its usage errors are our one-line errors with exit code 2."""

    def parse_known_args(self, args=None, namespace=None):  # noqa: D102 - argparse API
        self._argv = list(sys.argv[1:] if args is None else args)  # for error()'s hint
        return super().parse_known_args(args, namespace)

    def error(self, message: str):  # noqa: D102 - argparse API
        from archsim.suggest import flag_hint  # "did you mean --speeds?" for a mistyped flag

        argv = getattr(self, "_argv", sys.argv[1:])
        sys.stderr.write(f"archsim: error: {message}{flag_hint(self, message, argv)}\n")
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="archsim",
        description="archsim: what the computer in the loop does to an adaptive robot controller. "
        "Schedules the identifier and control law on SimPy models of multiprocessors and runs the "
        "PUMA 600 closed loop under the timing they produce.",
        epilog="See README.md and docs/; every command has --help.",
    )
    parser.add_argument("--version", action="version", version=f"archsim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        mod = importlib.import_module(f"archsim.commands.{name}")
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except ConfigError as exc:
        sys.stderr.write(f"archsim: error: {exc}\n")
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C: one line (what a sweep saved, how to resume), no traceback
        sys.stderr.write(f"archsim: {exc.args[0] if exc.args else 'interrupted'}\n")
        return 130
    except SystemError as exc:  # Ctrl-C while numba's compiled code called back into Python: numba wraps it
        if not _interrupted(exc):
            raise
        sys.stderr.write("archsim: interrupted\n")
        return 130
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    finally:
        if argv is None:  # the process is this command (not a caller of main): it exits next
            # The objects made so far (numba's, Pinocchio's, Dask's) move to the collector's permanent
            # generation, which the interpreter's final collections skip: about 0.2 s of CPU at the exit
            # of a command that loaded numba (a quarter of `archsim run`).  Exit itself (atexit
            # handlers, flushing, finalisers) is unchanged.
            gc.freeze()


def _interrupted(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is among the causes of ``exc`` (numba's ``SystemError: ... returned a
    result with an exception set`` has it as its cause)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


if __name__ == "__main__":
    sys.exit(main())
