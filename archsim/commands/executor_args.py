"""Options shared by the commands that run many simulations (sweep, compare): executor and store.

Not a subcommand (it is not in ``archsim.cli.COMMANDS``).
"""

from __future__ import annotations

import sys

from archsim.commands.run import number
from archsim.errors import ConfigError
from archsim.schema import MAX_DES_SAMPLES

DEFAULT_STORE = "results/store"


def add_executor_arguments(p) -> None:
    g = p.add_argument_group("executor and store (docs/sweeps.md)")
    g.add_argument("--workers", default=None, metavar="N",
                   help="local Dask worker processes (default: one per core; 0 = no Dask, run in this process)")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on an existing Dask cluster instead (dask scheduler + dask worker)")
    g.add_argument("--batch", default=None, metavar="N", help="simulations per batch and store part (default: about 4 per worker, <= 256)")
    g.add_argument("--store", default=DEFAULT_STORE, metavar="DIR",
                   help=f"result store; finished simulations are reused from it (default: {DEFAULT_STORE})")
    g.add_argument("--quiet", action="store_true", help="no progress line on stderr")


def executor_from_args(args):
    """The sweep's :class:`~archsim.runner.distributed.Executor` (Dask imported only when a command runs)."""
    from archsim.runner.distributed import Executor  # noqa: PLC0415 - pandas and Dask: not for --help

    workers = None if args.workers is None else number(args.workers, "--workers", int, "an integer >= 0")
    batch = None if args.batch is None else number(args.batch, "--batch", int, "an integer >= 1")
    return Executor(workers=workers, scheduler=args.scheduler, batch_size=batch, progress=not args.quiet)


def report_store(table) -> None:
    """Files of the store that were skipped, and what was reused, on stderr."""
    for line in table.attrs.get("store_report", []):
        sys.stderr.write(f"archsim: store: {line}\n")


def samples_from_args(args) -> int:
    """``--samples``: DES samples, checked even when no architecture uses them."""
    samples = number(args.samples, "--samples", int, f"an integer in 1..{MAX_DES_SAMPLES}")
    if not 1 <= samples <= MAX_DES_SAMPLES:
        raise ConfigError("--samples", args.samples, f"an integer in 1..{MAX_DES_SAMPLES}")
    return samples
