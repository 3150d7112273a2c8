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
        elif dtype == "Int64":
            cols[name] = pd.array([None if _isnull(v) else int(v) for v in col], dtype="Int64")
        elif dtype == "boolean":
            cols[name] = pd.array([None if _isnull(v) else bool(v) for v in col], dtype="boolean")
        else:
            cols[name] = pd.Series([None if _isnull(v) else v for v in col], dtype="object", index=index)
    joints = sorted((c for c in df.columns if _JOINT_COLUMN.match(c)), key=_joint_order)
    for name in joints:
        col = df[name]
        cols[name] = col if col.dtype == _F8 else pd.to_numeric(col, errors="coerce").astype(_F8)
    for name in df.columns:
        if name not in cols:
            cols[name] = df[name]
    return pd.DataFrame(cols, index=index)


def _joint_order(name: str):
    stem, j = name.rsplit("_j", 1)
    return stem, int(j)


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

    def write_part(self, rows: list[dict]) -> Path | None:
        """Write ``rows`` as one new part, atomically (tmp file, fsync, rename). None if no rows."""
        if not rows:
            return None
        self.path.mkdir(parents=True, exist_ok=True)
        # Nanoseconds first: names sort in write order (within a process; across
        # processes up to clock resolution), which is the order read() keeps.
        name = f"{PART_PREFIX}{time.time_ns():020d}-{os.getpid()}-{secrets.token_hex(4)}.parquet"
        # The host and pid in the tmp name tell a later writer whether its writer is gone.
        tmp = self.path / f"{TMP_PREFIX}{HOST_TAG}-{name}"
        table = pa.Table.from_pandas(normalize(pd.DataFrame(rows)), preserve_index=False)
        with open(tmp, "wb") as fh:
            pq.write_table(table, fh)
            fh.flush()
            os.fsync(fh.fileno())
        final = self.path / name
        os.replace(tmp, final)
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

    def _parts(self, report: ReadReport, columns: list[str] | None = None):
        """(name, DataFrame) of every readable part of ours, in name order; the rest goes to ``report``."""
        if not self.path.is_dir():
            return
        for p in sorted(self.path.iterdir()):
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
                names = pf.schema_arrow.names
                why = _foreign(names)
                if why is None:
                    df = pf.read(columns=None if columns is None else [c for c in columns if c in names]).to_pandas()
            except Exception as exc:  # truncated, empty or not Parquet at all: never fatal
                report.skipped.append((p.name, f"unreadable ({type(exc).__name__}: {str(exc)[:80]})"))
                continue
            if why is not None:
                report.skipped.append((p.name, why))
                continue
            if self.code is not None and "code_sha256" in df.columns:
                other = (df["code_sha256"] != self.code).to_numpy()
                if other.any():
                    report.other_code[p.name] = int(other.sum())
                    df = df[~other]
            elif self.code is not None:  # written before rows recorded their code: never current
                report.other_code[p.name] = len(df)
                df = df.iloc[:0]
            yield p.name, df

    def read(self, keys: set[str] | None = None) -> pd.DataFrame:
        """All rows (or those with a key in ``keys``), one per key; report in ``last_report``.

        Parts are read in name order and the first row of a key wins, so the
        result does not depend on how many parts hold it.
        """
        report = ReadReport()
        frames = []
        for name, df in self._parts(report):
            if keys is not None:
                df = df[df["key"].isin(keys)]
                if df.empty:  # nothing wanted here: no need to check or convert it
                    report.parts += 1
                    continue
            try:
                frames.append(normalize(df))
            except (TypeError, ValueError) as exc:  # columns of ours by name, not by content
                report.skipped.append((name, f"foreign part (columns do not fit: {type(exc).__name__}: "
                                             f"{str(exc)[:80]})"))
                continue
            report.parts += 1
        if frames:
            allrows = pd.concat(frames, ignore_index=True)
        else:
            allrows = normalize(pd.DataFrame({"key": pd.Series([], dtype="object")}))
        before = len(allrows)
        allrows = allrows.drop_duplicates(subset="key", keep="first").reset_index(drop=True)
        report.duplicates = before - len(allrows)
        report.rows = len(allrows)
        self.last_report = report
        return allrows

    def keys(self) -> set[str]:
        """Keys already in the store: a cheap read of the ``key`` column of the parts :meth:`read` accepts."""
        out: set[str] = set()
        for _, df in self._parts(ReadReport(), columns=["key", "code_sha256"]):
            out.update(df["key"])
        return out
