"""The result store: a directory of Parquet parts, one row per finished simulation.

Layout (docs/sweeps.md)::

    results/store/
        part-<unix ns>-<pid>-<random>.parquet    one per finished batch
        .tmp-...parquet                          a part being written (never read)

A part is written under a temporary name and renamed with :func:`os.replace`,
so a reader sees either the whole part or nothing; a process killed mid-write
leaves at most a ``.tmp-`` file, which names the host and process that wrote
it, so the next writer on that host can remove it once that process is gone
(:meth:`ResultStore.remove_stale_tmp`).  Every row carries a ``key``: the
SHA-256 of the canonical JSON of what the simulation depends on
(:func:`key_of`), so a re-run finds what is already done, and two parts holding
the same key (two sweeps racing, or an interrupted batch redone) collapse to one
row on reading.  Files that are not parts, parts that cannot be read
(truncated, zero bytes, not Parquet) and foreign parts (other columns) are
skipped and reported, never fatal; so are rows computed by other simulation code
when the store is given the current fingerprint.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from archsim.loop.record import COLUMNS
from archsim.runner.rows import _Unfit, _conform, _concat, frame, normalize, table_of_rows

PART_PREFIX = "part-"
TMP_PREFIX = ".tmp-"
#: The advisory lock one compaction at a time holds (never read as a part).
LOCK_NAME = ".lock-compact"
#: Footer metadata of a merged part: the JSON list of the parts it replaces.
REPLACES_META = b"archsim.replaces"
_PART_NS = re.compile(r"^part-(\d{20})-")

#: This host, as it appears in the names of the ``.tmp-`` files it writes.
HOST_TAG = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]
_TMP_NAME = re.compile(r"^\.tmp-(?P<host>[0-9a-f]{8})-part-\d{20}-(?P<pid>\d+)-[0-9a-f]{8}\.parquet$")

#: Columns a part must have: the key, the record, and the integer columns that cannot be null.
REQUIRED = ("key", "config_json", "lag_samples", "id_every", "model_every", "seed")

#: Columns whose values differ between two runs of the same simulation (timing of the host).
VOLATILE_COLUMNS = ("wall_s",)

def canonical_json(obj) -> str:
    """JSON with sorted keys and no spaces: the same object always gives the same text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True, default=_jsonable)


def _jsonable(obj):
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.ndarray, tuple)):
        return list(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def key_of(loop: dict, arch: dict | None = None, code: str | None = None) -> str:
    """Key of one simulation: SHA-256 (hex) of the canonical JSON of its inputs.

    Parameters
    ----------
    loop : dict
        The resolved :class:`~archsim.loop.run.LoopConfig` as ``to_dict()`` (Timing included).
    arch : dict, optional
        What the Timing came from, if an architecture: its file's content hash and
        any override (processors, unit_us, samples).  None for a Timing given by hand.
    code : str, optional
        The simulation code's fingerprint (:func:`archsim.runner.codehash.code_sha256`), so rows
        of older numerics are not reused.
    """
    return hashlib.sha256(canonical_json({"loop": loop, "arch": arch, "code": code}).encode()).hexdigest()


@dataclass
class ReadReport:
    """What :meth:`ResultStore.read` found besides rows."""

    parts: int = 0
    rows: int = 0
    duplicates: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (file name, reason)
    other_code: dict[str, int] = field(default_factory=dict)      # part name -> rows of other simulation code
    replaced: list[str] = field(default_factory=list)             # parts left out: a compacted part holds their rows

    def copy(self) -> "ReadReport":
        return ReadReport(self.parts, self.rows, self.duplicates, list(self.skipped), dict(self.other_code),
                          list(self.replaced))

    def lines(self) -> list[str]:
        out = [f"skipped {name}: {why}" for name, why in self.skipped]
        if self.other_code:
            names = sorted(self.other_code)
            more = f" and {len(names) - 1} more" if len(names) > 1 else ""
            out.append(f"not used: {sum(self.other_code.values())} rows of other simulation code in {len(names)} "
                       f"parts ({names[0]}{more}); they are never reused (docs/sweeps.md, Keys)")
        return out


def _pid_running(pid: int) -> bool:
    """Whether a process ``pid`` exists here (when unsure, yes: its file is then left alone)."""
    if pid <= 0:  # kill(0, ...) would address our own process group
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):  # another user's process; a pid beyond the range
        return True
    return True


def _tmp_state(name: str) -> tuple[str, int | None]:
    """("stale" | "live" | "unknown", pid) of a ``.tmp-`` file from its name."""
    m = _TMP_NAME.match(name)
    if m is None or m.group("host") != HOST_TAG:
        return "unknown", None if m is None else int(m.group("pid"))
    pid = int(m.group("pid"))
    return ("live" if _pid_running(pid) else "stale"), pid


def _foreign(names) -> str | None:
    """Why a part with these columns is not one of ours, or None."""
    missing = [c for c in REQUIRED if c not in names]
    return f"foreign part (no {', '.join(missing)} column{'s' if len(missing) > 1 else ''})" if missing else None


class ResultStore:
    """A directory of Parquet parts holding result rows keyed by ``key`` (module docstring).

    Parameters
    ----------
    path : path
        The directory (created by the first write).
    code : str, optional
        The current simulation-code fingerprint (:func:`archsim.runner.codehash.code_sha256`).
        When given, :meth:`read` and :meth:`keys` leave out rows of other code
        (reported), which could never match a current key anyway.
    """

    def __init__(self, path: str | os.PathLike, code: str | None = None):
        self.path = Path(path)
        self.code = code
        self.last_report = ReadReport()

    def __repr__(self) -> str:
        return f"ResultStore({str(self.path)!r})"

    def part_files(self) -> list[Path]:
        if not self.path.is_dir():
            return []
        return sorted(p for p in self.path.iterdir()
                      if p.name.startswith(PART_PREFIX) and p.suffix == ".parquet" and p.is_file())

    def write_part(self, rows: list[dict] | pd.DataFrame | pa.Table) -> Path | None:
        """Write ``rows`` as one new part, atomically (tmp file, fsync, rename). None if no rows.

        ``rows``: row dicts, a DataFrame, or an Arrow table of :func:`normalize`d rows (:func:`table_of_rows`).
        """
        table = rows if isinstance(rows, pa.Table) else table_of_rows(rows)
        if table is None or table.num_rows == 0:
            return None
        return self._write_table(table)

    def _write_table(self, table: pa.Table, ns: int | None = None, replaces: list[str] | None = None) -> Path:
        self.path.mkdir(parents=True, exist_ok=True)
        # Nanoseconds first: names sort in write order (within a process; across
        # processes up to clock resolution), which is the order read() keeps.  A
        # merged part takes the place (the nanoseconds) of the first part it replaces.
        name = f"{PART_PREFIX}{time.time_ns() if ns is None else ns:020d}-{os.getpid()}-{secrets.token_hex(4)}.parquet"
        if replaces:
            table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                                   REPLACES_META: json.dumps(replaces).encode()})
        # The host and pid in the tmp name tell a later writer whether its writer is gone.
        tmp = self.path / f"{TMP_PREFIX}{HOST_TAG}-{name}"
        try:
            with open(tmp, "wb") as fh:
                pq.write_table(table, fh)
                fh.flush()
                os.fsync(fh.fileno())
            final = self.path / name
            os.replace(tmp, final)
        except BaseException:  # an exception (Ctrl-C) mid-write: leave no tmp file behind
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        return final

    def remove_stale_tmp(self) -> list[str]:
        """Delete the ``.tmp-`` files left by killed writers of this host; one report line each.

        A tmp file is removed only when its name says it was written on this
        host by a process that no longer runs: a live writer's file (another
        sweep writing now) and files from other hosts are left alone.
        """
        out = []
        if not self.path.is_dir():
            return out
        for p in sorted(self.path.iterdir()):
            if not p.name.startswith(TMP_PREFIX):
                continue
            state, pid = _tmp_state(p.name)
            if state != "stale":
                continue
            try:
                p.unlink()
            except FileNotFoundError:  # removed by another writer just now
                continue
            out.append(f"removed {p.name}: unfinished part of process {pid}, which no longer runs (killed mid-write)")
        return out

    # -- reading: one scan of the directory, one index of the keys --------------------------------

    def _scan(self, report: ReadReport) -> list[_Part]:
        """The live parts of ours (name order): their footers read once; the rest goes to ``report``.

        A part named in another live part's ``replaces`` (a compaction that was
        killed before it deleted its sources) is left out: its rows are in the
        part that replaces it.
        """
        if not self.path.is_dir():
            return []
        parts = []
        for p in sorted(self.path.iterdir()):
            if p.name == LOCK_NAME:
                continue
            if p.name.startswith(TMP_PREFIX):
                state, pid = _tmp_state(p.name)
                why = {"live": f"being written by process {pid}",
                       "stale": f"unfinished part of process {pid}, which no longer runs (killed mid-write)"}
                report.skipped.append((p.name, why.get(state, "unfinished part (a writer was interrupted "
                                                              "or is still writing)")))
                continue
            if not (p.name.startswith(PART_PREFIX) and p.suffix == ".parquet" and p.is_file()):
                report.skipped.append((p.name, "not a part"))
                continue
            try:
                pf = pq.ParquetFile(p)
                schema = pf.schema_arrow
                rows = pf.metadata.num_rows
            except FileNotFoundError:  # compacted away since the listing
                raise _Vanished(p.name) from None
            except Exception as exc:  # truncated, empty or not Parquet at all: never fatal
                report.skipped.append((p.name, f"unreadable ({type(exc).__name__}: {str(exc)[:80]})"))
                continue
            why = _foreign(schema.names)
            if why is not None:
                report.skipped.append((p.name, why))
                continue
            meta = schema.metadata or {}
            replaces = tuple(json.loads(meta[REPLACES_META])) if REPLACES_META in meta else ()
            parts.append(_Part(p, pf, rows, replaces, schema.names))
        replaced = {name for part in parts for name in part.replaces}
        report.replaced = [part.path.name for part in parts if part.path.name in replaced]
        return [part for part in parts if part.path.name not in replaced]

    def index(self) -> StoreIndex:
        """Every key of the live parts, read once (the ``key`` and ``code_sha256`` columns of each part).

        Rows of other simulation code (with ``code`` given) are left out and
        counted in the report; see :class:`StoreIndex`.
        """
        for attempt in range(5):  # a compaction may delete a part between the listing and its reading
            try:
                return self._index()
            except _Vanished:
                if attempt == 4:
                    raise
        raise AssertionError("unreachable")

    def _index(self) -> StoreIndex:
        report = ReadReport()
        parts = self._scan(report)
        keys, part_no, row_no = [], [], []
        for i, part in enumerate(parts):
            cols = ["key"] + (["code_sha256"] if "code_sha256" in part.names else [])
            try:
                t = part.pf.read(columns=cols)
            except FileNotFoundError:
                raise _Vanished(part.path.name) from None
            except Exception as exc:
                report.skipped.append((part.path.name, f"unreadable ({type(exc).__name__}: {str(exc)[:80]})"))
                continue
            k = t.column("key").to_numpy(zero_copy_only=False)
            rows = np.arange(len(k))
            if self.code is not None:
                if "code_sha256" in cols:
                    mine = (t.column("code_sha256").to_numpy(zero_copy_only=False) == self.code)
                else:  # written before rows recorded their code: never current
                    mine = np.zeros(len(k), dtype=bool)
                if not mine.all():
                    report.other_code[part.path.name] = int((~mine).sum())
                    k, rows = k[mine], rows[mine]
            keys.append(k.astype(object))
            part_no.append(np.full(len(k), i))
            row_no.append(rows)
        return StoreIndex(parts,
                          np.concatenate(keys) if keys else np.array([], dtype=object),
                          np.concatenate(part_no) if part_no else np.array([], dtype=int),
                          np.concatenate(row_no) if row_no else np.array([], dtype=int), report)

    def read(self, keys: set[str] | None = None, index: StoreIndex | None = None) -> pd.DataFrame:
        """All rows (or those with a key in ``keys``), one per key; report in ``last_report``.

        Parts are read in name order and the first row of a key wins, so the
        result does not depend on how many parts hold it.  The keys are looked
        up once, in an index of the whole store (``index``, or one built now);
        only the parts holding a wanted row are read whole, and the rows are
        converted to the store's dtypes once, all parts together.
        """
        for attempt in range(5):
            try:
                return self._read(keys, index if attempt == 0 else None)
            except _Vanished:
                if attempt == 4:
                    raise
        raise AssertionError("unreachable")

    def _read(self, keys, index) -> pd.DataFrame:
        idx = index if index is not None else self.index()
        report = idx.report.copy()
        wanted = np.ones(len(idx.keys), dtype=bool) if keys is None else \
            pd.Series(idx.keys, dtype=object).isin(list(keys)).to_numpy()
        bad: set[int] = set()
        tables: dict[int, pa.Table] = {}
        while True:
            usable = wanted & ~np.isin(idx.part_no, list(bad)) if bad else wanted
            first = usable & ~pd.Series(idx.keys, dtype=object).where(usable).duplicated(keep="first").to_numpy()
            first &= usable
            need = sorted(set(idx.part_no[first].tolist()) - set(tables) - bad)
            if not need:
                break
            for i in need:
                part = idx.parts[i]
                try:
                    tables[i] = _conform(part.pf.read())
                except FileNotFoundError:
                    raise _Vanished(part.path.name) from None
                except _Unfit as exc:
                    report.skipped.append((part.path.name, f"foreign part (columns do not fit: {exc})"))
                    bad.add(i)
                except Exception as exc:
                    report.skipped.append((part.path.name, f"unreadable ({type(exc).__name__}: {str(exc)[:80]})"))
                    bad.add(i)
        chosen = []
        for i in sorted(set(idx.part_no[first].tolist())):
            rows = idx.row_no[first & (idx.part_no == i)]
            t = tables[i]
            chosen.append(t if len(rows) == t.num_rows else t.take(pa.array(rows)))
        allrows = frame(chosen)
        report.parts = len(idx.parts) - len(bad)
        report.duplicates = int(usable.sum() - first.sum())
        report.rows = len(allrows)
        self.last_report = report
        return allrows

    def keys(self) -> set[str]:
        """Keys already in the store: the ``key`` column of the parts :meth:`read` accepts."""
        return self.index().key_set()

    def live_parts(self) -> list[Path]:
        """The parts a read uses (name order): readable parts of ours that no compaction has replaced."""
        return [part.path for part in self._scan(ReadReport())]


class _Vanished(Exception):
    """A part listed a moment ago is gone (a compaction replaced it): read the directory again."""


@dataclass
class _Part:
    path: Path
    pf: pq.ParquetFile
    rows: int
    replaces: tuple[str, ...]
    names: list[str]


@dataclass
class StoreIndex:
    """The keys of a store, read once (:meth:`ResultStore.index`).

    ``keys[i]`` is in part ``parts[part_no[i]]`` at row ``row_no[i]``, in name
    order then row order (duplicates included: the first of a key wins).
    """

    parts: list[_Part]
    keys: np.ndarray
    part_no: np.ndarray
    row_no: np.ndarray
    report: ReadReport

    def key_set(self) -> set[str]:
        return set(self.keys.tolist())
