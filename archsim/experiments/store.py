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

PART_PREFIX = "part-"
TMP_PREFIX = ".tmp-"
#: The advisory lock one compaction at a time holds (never read as a part).
LOCK_NAME = ".lock-compact"
#: Footer metadata of a merged part: the JSON list of the parts it replaces.
REPLACES_META = b"archsim.replaces"
_PART_NS = re.compile(r"^part-(\d{20})-")

#: Compaction (:meth:`ResultStore.compact`): when at least this many parts are small ...
COMPACT_MIN_PARTS = 64
#: ... (fewer rows than this), they are merged into parts of at most MAX_PART_ROWS rows.
SMALL_ROWS = 2048
MAX_PART_ROWS = 16384

#: This host, as it appears in the names of the ``.tmp-`` files it writes.
HOST_TAG = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]
_TMP_NAME = re.compile(r"^\.tmp-(?P<host>[0-9a-f]{8})-part-\d{20}-(?P<pid>\d+)-[0-9a-f]{8}\.parquet$")

#: Columns a part must have: the key, the record, and the integer columns that cannot be null.
REQUIRED = ("key", "config_json", "lag_samples", "id_every", "model_every", "seed")

#: Columns whose values differ between two runs of the same simulation (timing of the host).
VOLATILE_COLUMNS = ("wall_s",)

_JOINT_COLUMN = re.compile(r"^(max_error|rms_error|peak_torque)_j\d+$")

#: Column -> pandas dtype of every known column, so parts written by different
#: batches (some with all-None columns) read back with the same dtypes.
COLUMNS: dict[str, str] = {
    "key": "object",
    "verdict": "object",
    "max_abs_error_rad": "float64",
    "max_error_rad": "object",        # JSON list, per joint
    "rms_error_rad": "object",        # JSON list, per joint
    "peak_torque_nm": "object",       # JSON list, per joint
    "rms_worst_rad": "float64",       # max over joints of rms_error_rad
    "lag_samples": "int64",
    "speed_m_s": "float64",
    "duration_s": "float64",
    "diverged_at_s": "float64",
    "failure": "object",
    "gain_median": "float64",
    "gain_max": "float64",
    "gain_bound": "float64",
    "controller": "object",
    "identifier": "object",
    "robot": "object",
    "trajectory": "object",
    "payload_kg": "float64",
    "noise_rad": "float64",
    "period_s": "float64",
    "algorithm": "object",           # controller[/identifier] (archsim.loop.algorithm)
    "lag_mode": "object",
    "scheduled": "object",           # JSON list: the task graphs the DES scheduled
    "stopped_by": "object",          # "identifier" (its update failed), "loop" (diverged), or null
    "id_every": "int64",
    "id_mode": "object",
    "control_delay_s": "float64",
    "model_every": "int64",
    "timing_source": "object",
    "architecture": "object",
    "arch_name": "object",
    "arch_sha256": "object",
    "processors": "Int64",            # processors the DES counts (CPUs and PEs)
    "arch_width": "Int64",            # the overridable width: array PEs, dual-rate id_pes
    "unit_us": "float64",
    "latency_s": "float64",
    "deadline_met": "boolean",
    "utilization": "object",          # JSON dict
    "schedule_json": "object",        # ScheduleResult.to_dict() as JSON
    "arch_json": "object",            # the architecture's resolved settings as JSON
    "seed": "int64",
    "archsim_version": "object",
    "code_sha256": "object",          # fingerprint of the simulation code that computed the row
    "config_json": "object",          # LoopConfig.to_dict() as canonical JSON
    "wall_s": "float64",
}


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
        The simulation code's fingerprint (:func:`archsim.experiments.codehash.code_sha256`), so rows
        of older numerics are not reused.
    """
    return hashlib.sha256(canonical_json({"loop": loop, "arch": arch, "code": code}).encode()).hexdigest()


_F8, _I8 = np.dtype("float64"), np.dtype("int64")


def normalize(df: pd.DataFrame) -> pd.DataFrame:
    """Give the known columns their dtypes (missing ones added as nulls), known columns first.

    Built column by column into one new frame (assigning into a wide frame
    column by column costs ~40 ms a part, which dominated a sweep of small batches).
    """
    index = df.index
    nulls = pd.Series([None] * len(df), dtype="object", index=index)
    cols: dict[str, object] = {}
    for name, dtype in COLUMNS.items():
        col = df[name] if name in df.columns else nulls
        if dtype == "float64":
            cols[name] = col if col.dtype == _F8 else pd.to_numeric(col, errors="coerce").astype(_F8)
        elif dtype == "int64":
            cols[name] = col if col.dtype == _I8 else col.astype(_I8)
        elif dtype in ("Int64", "boolean"):
            cols[name] = _nullable(col, dtype)
        else:  # object: the values as they are, every null as None (vectorised: 10^5 rows x 25 columns)
            values = col.to_numpy(dtype=object, na_value=None) if col.dtype != object else col.to_numpy()
            if col.dtype == object:
                values = values.copy()
                values[pd.isna(col).to_numpy()] = None
            cols[name] = pd.Series(values, dtype="object", index=index)
    joints = sorted((c for c in df.columns if _JOINT_COLUMN.match(c)), key=_joint_order)
    for name in joints:
        col = df[name]
        cols[name] = col if col.dtype == _F8 else pd.to_numeric(col, errors="coerce").astype(_F8)
    for name in df.columns:
        if name not in cols:
            cols[name] = df[name]
    return pd.DataFrame(cols, index=index)


def table_of_rows(rows: list[dict] | pd.DataFrame) -> pa.Table | None:
    """Rows as the Arrow table a part holds (normalised); None for no rows."""
    if len(rows) == 0:
        return None
    df = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(rows)
    return pa.Table.from_pandas(normalize(df), preserve_index=False)


def _joint_order(name: str):
    stem, j = name.rsplit("_j", 1)
    return stem, int(j)


def _nullable(col: pd.Series, dtype: str):
    """``col`` as a nullable Int64 or boolean array (whole numbers / truth values; nulls kept)."""
    if col.dtype == dtype:
        return col.array
    try:
        return col.astype(dtype).array
    except (TypeError, ValueError):  # mixed objects: one by one, as int() / bool() read them
        cast = int if dtype == "Int64" else bool
        return pd.array([None if _isnull(v) else cast(v) for v in col], dtype=dtype)


def _isnull(v) -> bool:
    return v is None or (isinstance(v, float) and np.isnan(v)) or v is pd.NA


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
        The current simulation-code fingerprint (:func:`archsim.experiments.codehash.code_sha256`).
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

    # -- compaction ----------------------------------------------------------------------------------

    def compact(self, min_parts: int | None = None, small_rows: int | None = None,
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
        sources it names until :meth:`tidy` (or the next compaction) deletes them.
        Parts whose columns do not convert are left alone.  One compaction runs
        at a time per store (an advisory lock; another caller returns at once).
        """
        min_parts = COMPACT_MIN_PARTS if min_parts is None else min_parts
        small_rows = SMALL_ROWS if small_rows is None else small_rows
        max_rows = MAX_PART_ROWS if max_rows is None else max_rows
        if len(self.part_files()) < min_parts:  # a listing of names: nothing to merge, no lock taken
            return []
        import fcntl  # noqa: PLC0415 - POSIX only; the store's other operations do not need it

        with open(self.path / LOCK_NAME, "a") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # another process compacts this store now
                return []
            out = self._remove_replaced()
            try:
                parts = [p for p in self._scan(ReadReport()) if p.rows < small_rows]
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
                final = self._write_table(table, int(m.group(1)) if m else None, replaces)
                for part in used:
                    try:
                        os.unlink(part.path)
                    except FileNotFoundError:
                        pass
                out.append(f"compacted {len(used)} parts ({table.num_rows} rows) into {final.name}")
            return out

    def _remove_replaced(self) -> list[str]:
        """Delete parts whose rows a live merged part holds (a compaction killed before it deleted them)."""
        report = ReadReport()
        try:
            self._scan(report)
        except _Vanished:
            return []
        out = []
        for name in report.replaced:
            try:
                os.unlink(self.path / name)
            except FileNotFoundError:
                continue
            out.append(f"removed {name}: its rows are in a compacted part (a compaction was interrupted)")
        return out

    def tidy(self) -> list[str]:
        """What a run does first: remove stale ``.tmp-`` files and parts a compaction already replaced."""
        return self.remove_stale_tmp() + self._remove_replaced()


class _Vanished(Exception):
    """A part listed a moment ago is gone (a compaction replaced it): read the directory again."""


class _Unfit(Exception):
    """A part's columns do not convert to the store's dtypes."""


_ARROW_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "Int64": pa.int64(), "boolean": pa.bool_(),
                "object": pa.string()}


def _conform(table: pa.Table) -> pa.Table:
    """A part's table with the known columns cast to the store's Arrow types; :class:`_Unfit` if they do not cast."""
    cols, names = [], []
    for name, col in zip(table.column_names, table.columns):
        dtype = COLUMNS.get(name) or ("float64" if _JOINT_COLUMN.match(name) else None)
        if dtype is not None:
            target = _ARROW_TYPES[dtype]
            if dtype == "int64" and col.null_count:
                raise _Unfit(f"{name} has nulls")
            if col.type != target:
                if dtype == "object" and not (pa.types.is_string(col.type) or pa.types.is_large_string(col.type)
                                              or pa.types.is_null(col.type)):
                    raise _Unfit(f"{name} is {col.type}, not text")
                try:
                    col = col.cast(target)
                except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as exc:
                    raise _Unfit(f"{name}: {str(exc)[:60]}") from None
        cols.append(col)
        names.append(name)
    return pa.table(cols, names=names)


def _concat(tables: list[pa.Table]) -> pa.Table:
    tables = [t.replace_schema_metadata(None) for t in tables]
    return pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]


def frame(tables: list[pa.Table]) -> pd.DataFrame:
    """The rows of ``tables`` (in order) as one normalised DataFrame."""
    if not tables:
        return normalize(pd.DataFrame({"key": pd.Series([], dtype="object")}))
    try:
        df = _concat(tables).to_pandas()
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # other columns of other types: concatenate as pandas does
        df = pd.concat([t.to_pandas() for t in tables], ignore_index=True)
    return normalize(df)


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
