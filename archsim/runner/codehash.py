"""A fingerprint of the code and data a simulation's result depends on.

The result store keys each row by its inputs *and* this fingerprint
(:func:`archsim.runner.store.key_of`), so changing the numerics (the loop,
an identifier, the plant, the DES) or a robot/trajectory file makes the store
recompute instead of serving rows of the old code; the package version alone
is not bumped on every such change.  The code covered is the import closure
(:func:`archsim.cache.closure`) of the modules that make a row
(:data:`ROW_MODULES`: the job, the loop run, the architectures, the dynamics)
and of the modules the shipped plug-ins name lazily (:func:`plugin_modules`:
no import statement shows them).  The edge (the CLI, the commands, the reports,
the studies that only choose configs and present rows) is outside that closure,
so editing it keeps the store; tests/test_cache.py checks that it is.
Architecture files are not in it: a job's key covers its own file's content.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from archsim import cache

#: The modules whose code decides a result row: the job (``jobs.make_row``), the loop, the DES kinds, the arm.
ROW_MODULES = ("archsim.runner.jobs", "archsim.loop.run", "archsim.arch", "archsim.arch.kinds",
               "archsim.dynamics")
#: The workload folders whose files a run reads (architectures are keyed per job, experiments are configs).
DATA_DIRS = ("robots", "trajectories")


def plugin_modules() -> tuple[str, ...]:
    """The modules the shipped plug-ins' :class:`~archsim.contract.Lazy` code names (sorted)."""
    from archsim.algorithms import shipped  # noqa: PLC0415 - declarations only: no numba
    from archsim.contract import Controller, Identifier, Lazy  # noqa: PLC0415

    found = set()
    for plugin in vars(shipped).values():
        if isinstance(plugin, (Identifier, Controller)):
            for field in ("setup", "step", "theta", "graph"):
                fn = getattr(plugin, field, None)
                if isinstance(fn, Lazy):
                    found.add(fn.module)
    return tuple(sorted(found))


def _listed(path: Path, roots: dict[str, Path]) -> str:
    """``archsim/loop/run.py``, ``algorithms/kalman.py``, ``workloads/robots/puma560.toml``."""
    for top in roots.values():
        if path.is_relative_to(top) and (top.name != "archsim" or not any(
                path.is_relative_to(r) for r in roots.values() if r != top and r.is_relative_to(top))):
            return f"{top.name}/{path.relative_to(top).as_posix()}"
    raise ValueError(f"{path} is not in archsim's source")


def code_files() -> list[tuple[str, Path]]:
    """The files the fingerprint covers as (listed name, path), in a fixed order."""
    roots = cache.product_roots()
    modules = cache.modules()
    files = {_listed(modules[m], roots): modules[m] for m in cache.closure(*ROW_MODULES, *plugin_modules())}
    for sub in DATA_DIRS:
        for p in (roots["archsim.workloads"] / sub).glob("**/*.toml"):
            files[_listed(p, roots)] = p
    return sorted(files.items())


@cache.memo(maxsize=1)
def code_sha256() -> str:
    """SHA-256 over the covered files' listed names and bytes (once per process)."""
    h = hashlib.sha256()
    for rel, p in code_files():
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()
