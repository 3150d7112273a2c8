"""Compaction of a result store: small parts merged into larger ones, safe against kills at any moment.

See :func:`compact` and docs/sweeps.md (Compaction).  The store's reader knows
the one thing compaction adds to a part: the ``archsim.replaces`` footer entry
naming the parts whose rows it holds (:data:`archsim.runner.store.REPLACES_META`).
"""

from __future__ import annotations

import os

import pandas as pd
import pyarrow as pa

from archsim.runner.rows import _concat, _conform
from archsim.runner.store import _PART_NS, LOCK_NAME, ReadReport, ResultStore, _Vanished

#: Compaction: when at least this many parts are small ...
COMPACT_MIN_PARTS = 64
#: ... (fewer rows than this), they are merged into parts of at most MAX_PART_ROWS rows.
SMALL_ROWS = 2048
MAX_PART_ROWS = 16384


def compact(store: ResultStore, min_parts: int | None = None, small_rows: int | None = None,
            max_rows: int | None = None) -> list[str]:
    """Merge small parts into larger ones; one report line per part written.

    Does nothing unless at least ``min_parts`` (default :data:`COMPACT_MIN_PARTS`)
    live parts hold fewer than ``small_rows`` rows (:data:`SMALL_ROWS`).  Those
    are merged in name order into parts of at most ``max_rows`` rows
    (:data:`MAX_PART_ROWS`), each key once.  A merged part is written like
    any part (tmp file, fsync, rename); its footer names the parts it
    replaces, and only then are they deleted, so a kill at any moment leaves
    every row readable exactly once: before the rename the sources are the
    live parts; after it the merged part is, and readers leave out the
    sources it names until :func:`tidy` (or the next compaction) deletes them.
    Parts whose columns do not convert are left alone.  One compaction runs
    at a time per store (an advisory lock; another caller returns at once).
    """
    min_parts = COMPACT_MIN_PARTS if min_parts is None else min_parts
    small_rows = SMALL_ROWS if small_rows is None else small_rows
    max_rows = MAX_PART_ROWS if max_rows is None else max_rows
    if len(store.part_files()) < min_parts:  # a listing of names: nothing to merge, no lock taken
        return []
    import fcntl  # noqa: PLC0415 - POSIX only; the store's other operations do not need it

    with open(store.path / LOCK_NAME, "a") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # another process compacts this store now
            return []
        out = remove_replaced(store)
        try:
            parts = [p for p in store._scan(ReadReport()) if p.rows < small_rows]
        except _Vanished:  # another process tidied the store meanwhile: next time
            return out
        if len(parts) < min_parts:
            return out
        groups, group, rows = [], [], 0
        for part in parts:
            if group and rows + part.rows > max_rows:
                groups.append(group)
                group, rows = [], 0
            group.append(part)
            rows += part.rows
        groups.append(group)
        for group in groups:
            tables, used = [], []
            for part in group:
                try:
                    tables.append(_conform(part.pf.read()))
                    used.append(part)
                except Exception:  # noqa: BLE001 - unreadable or unfit: it stays as it is, reported on read
                    continue
            if len(used) < 2:
                continue
            try:
                table = _concat(tables)
            except (pa.ArrowInvalid, pa.ArrowTypeError):  # other columns disagree: leave the group alone
                continue
            keys = table.column("key").to_numpy(zero_copy_only=False)
            dup = pd.Series(keys, dtype=object).duplicated(keep="first").to_numpy()
            if dup.any():
                table = table.filter(pa.array(~dup))
            replaces = sorted({p.path.name for p in used} | {n for p in used for n in p.replaces})
            m = _PART_NS.match(used[0].path.name)
            final = store._write_table(table, int(m.group(1)) if m else None, replaces)
            for part in used:
                try:
                    os.unlink(part.path)
                except FileNotFoundError:
                    pass
            out.append(f"compacted {len(used)} parts ({table.num_rows} rows) into {final.name}")
        return out


def remove_replaced(store: ResultStore) -> list[str]:
    """Delete parts whose rows a live merged part holds (a compaction killed before it deleted them)."""
    report = ReadReport()
    try:
        store._scan(report)
    except _Vanished:
        return []
    out = []
    for name in report.replaced:
        try:
            os.unlink(store.path / name)
        except FileNotFoundError:
            continue
        out.append(f"removed {name}: its rows are in a compacted part (a compaction was interrupted)")
    return out


def tidy(store: ResultStore) -> list[str]:
    """What a run does first: remove stale ``.tmp-`` files and parts a compaction already replaced."""
    return store.remove_stale_tmp() + remove_replaced(store)
