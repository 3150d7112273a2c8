"""A fingerprint of the code and data a simulation's result depends on.

The result store keys each row by its inputs *and* this fingerprint
(:func:`archsim.store.key_of`), so changing the numerics (the loop, an
identifier, the plant, the DES) or a robot/trajectory file makes the store
recompute instead of serving rows of the old code; the package version alone
is not bumped on every such change.  The edge (CLI, commands, plots, tables,
the reproduction's report) is left out, so editing it keeps the store.
Architecture files are not in it: a job's key covers its own file's content.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent

#: Package-relative paths that do not change a result row.
EDGE = frozenset({
    "archsim/cli.py", "archsim/plots.py", "archsim/sweep_plots.py", "archsim/gantt.py", "archsim/tables.py",
    "archsim/compare.py", "archsim/reproduce.py", "archsim/claims.py", "archsim/codehash.py",
    "archsim/distributed.py", "archsim/sweep.py",
    "archsim/store.py",  # keys and dtypes: a changed key_of changes every key anyway; read() normalises
})
#: Experiments only choose configs (which are in the key); architectures are hashed per job.
EDGE_DIRS = ("archsim/commands/", "workloads/architectures/", "workloads/experiments/")


def engine_files() -> list[Path]:
    """The files the fingerprint covers, in a fixed order."""
    files = []
    for pattern in ("archsim/**/*.py", "algorithms/**/*.py", "workloads/**/*.py", "workloads/**/*.toml"):
        for p in _ROOT.glob(pattern):
            rel = p.relative_to(_ROOT).as_posix()
            if "__pycache__" in rel or rel in EDGE or rel.startswith(EDGE_DIRS):
                continue
            files.append(p)
    return sorted(set(files), key=lambda p: p.relative_to(_ROOT).as_posix())


@lru_cache(maxsize=1)
def code_sha256() -> str:
    """SHA-256 over the engine files' relative paths and bytes (once per process)."""
    h = hashlib.sha256()
    for p in engine_files():
        h.update(p.relative_to(_ROOT).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()
