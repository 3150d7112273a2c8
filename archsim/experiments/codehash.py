"""A fingerprint of the code and data a simulation's result depends on.

The result store keys each row by its inputs *and* this fingerprint
(:func:`archsim.experiments.store.key_of`), so changing the numerics (the loop,
an identifier, the plant, the DES) or a robot/trajectory file makes the store
recompute instead of serving rows of the old code; the package version alone
is not bumped on every such change.  The edge (CLI, commands, reports, the
experiments layer that only chooses configs and stores rows) is left out, so
editing it keeps the store.  Architecture files are not in it: a job's key
covers its own file's content.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import archsim.algorithms
import archsim.workloads

#: The folders the fingerprint reads, by the name their files are listed under.
ROOTS = {
    "archsim": Path(__file__).resolve().parents[1],  # the package folder (this file is in experiments/)
    "algorithms": Path(archsim.algorithms.__file__).resolve().parent,
    "workloads": Path(archsim.workloads.__file__).resolve().parent,
}
#: Files that do not change a result row: the CLI and the experiments that only choose configs
#: (which are in the key) or move rows (``jobs.py``, which makes a row, is covered).
EDGE = frozenset({"archsim/cli.py", "archsim/suggest.py", "archsim/api.py"} | {f"archsim/experiments/{m}.py" for m in (
    "compare", "reproduce", "claims", "codehash", "distributed", "sweep",
    "store",  # keys and dtypes: a changed key_of changes every key anyway; read() normalises
    # They choose or present configurations; every run they ask for is keyed by its own content.
    "recommend", "space", "spaces", "windows", "gainsweep", "ensemble",
    "closed_loop", "readings", "reading_tables",  # the claims' runs, their words, their condition tables
    "rows", "compaction",  # the store's row conversion and part merging, like store itself
)})
#: Folders that do not: commands and reports; architectures are hashed per job, experiments are configs.
EDGE_DIRS = ("archsim/commands/", "archsim/report/", "workloads/architectures/", "workloads/experiments/",
             "workloads/spaces/")


def code_files() -> list[tuple[str, Path]]:
    """The files the fingerprint covers as (listed name, path), in a fixed order."""
    files = {}
    for label, root in ROOTS.items():
        for pattern in ("**/*.py", "**/*.toml"):
            for p in root.glob(pattern):
                rel = f"{label}/{p.relative_to(root).as_posix()}"
                if "__pycache__" in rel or rel in EDGE or rel.startswith(EDGE_DIRS):
                    continue
                if label == "archsim" and p.suffix == ".toml":
                    continue
                files[rel] = p
    return sorted(files.items())


@lru_cache(maxsize=1)
def code_sha256() -> str:
    """SHA-256 over the covered files' listed names and bytes (once per process)."""
    h = hashlib.sha256()
    for rel, p in code_files():
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()
