"""The result store: a directory of Parquet parts, one row per finished simulation.

Layout (docs/sweeps.md)::

    results/store/
        part-<unix ns>-<pid>-<random>.parquet    one per finished batch
        .tmp-...parquet                          a part being written (never read)

A part is written under a temporary name and renamed with :func:`os.replace`,
so a reader sees either the whole part or nothing; a process killed mid-write
leaves at most a ``.tmp-`` file.  Every row carries a ``key``: the SHA-256 of
the canonical JSON of what the simulation depends on (:func:`key_of`), so a
re-run finds what is already done, and two parts holding the same key (two
sweeps racing, or an interrupted batch redone) collapse to one row on reading.
Files that are not parts, or parts that cannot be read (truncated, foreign
schema), are skipped and reported, never fatal.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import secrets
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

PART_PREFIX = "part-"
TMP_PREFIX = ".tmp-"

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
    "code_sha256": "object",          # fingerprint of the engine code that computed the row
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
        The resolved :class:`~archsim.loop.LoopConfig` as ``to_dict()`` (Timing included).
    arch : dict, optional
        What the Timing came from, if an architecture: its file's content hash and
        any override (processors, unit_us, samples).  None for a Timing given by hand.
    code : str, optional
        The engine's fingerprint (:func:`archsim.codehash.code_sha256`), so rows
        of older numerics are not reused.
    """
    return hashlib.sha256(canonical_json({"loop": loop, "arch": arch, "code": code}).encode()).hexdigest()


def normalize(df: pd.DataFrame) -> pd.DataFrame:
    """Give the known columns their dtypes (missing ones added as nulls), known columns first."""
    out = df.copy()
    for name, dtype in COLUMNS.items():
        if name not in out.columns:
            out[name] = pd.Series([None] * len(out), dtype="object", index=out.index)
        col = out[name]
        if dtype == "float64":
            out[name] = pd.to_numeric(col, errors="coerce").astype("float64")
        elif dtype == "int64":
            out[name] = col.astype("int64")
        elif dtype == "Int64":
            out[name] = pd.array([None if _isnull(v) else int(v) for v in col], dtype="Int64")
        elif dtype == "boolean":
            out[name] = pd.array([None if _isnull(v) else bool(v) for v in col], dtype="boolean")
        else:
            out[name] = pd.Series([None if _isnull(v) else v for v in col], dtype="object", index=out.index)
    for name in out.columns:
        if _JOINT_COLUMN.match(name):
            out[name] = pd.to_numeric(out[name], errors="coerce").astype("float64")
    known = [c for c in COLUMNS if c in out.columns]
    joints = sorted((c for c in out.columns if _JOINT_COLUMN.match(c)), key=_joint_order)
    rest = [c for c in out.columns if c not in COLUMNS and c not in joints]
    return out[known + joints + rest]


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

    def lines(self) -> list[str]:
        return [f"skipped {name}: {why}" for name, why in self.skipped]


class ResultStore:
    """A directory of Parquet parts holding result rows keyed by ``key`` (module docstring)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.last_report = ReadReport()

    def __repr__(self) -> str:
        return f"ResultStore({str(self.path)!r})"

    def part_files(self) -> list[Path]:
        if not self.path.is_dir():
            return []
        return sorted(p for p in self.path.iterdir() if p.name.startswith(PART_PREFIX) and p.suffix == ".parquet")

    def write_part(self, rows: list[dict]) -> Path | None:
        """Write ``rows`` as one new part, atomically (tmp file, fsync, rename). None if no rows."""
        if not rows:
            return None
        self.path.mkdir(parents=True, exist_ok=True)
        # Nanoseconds first: names sort in write order (within a process; across
        # processes up to clock resolution), which is the order read() keeps.
        name = f"{PART_PREFIX}{time.time_ns():020d}-{os.getpid()}-{secrets.token_hex(4)}.parquet"
        tmp = self.path / f"{TMP_PREFIX}{name}"
        table = pa.Table.from_pandas(normalize(pd.DataFrame(rows)), preserve_index=False)
        with open(tmp, "wb") as fh:
            pq.write_table(table, fh)
            fh.flush()
            os.fsync(fh.fileno())
        final = self.path / name
        os.replace(tmp, final)
        return final

    def read(self, keys: set[str] | None = None) -> pd.DataFrame:
        """All rows (or those with a key in ``keys``), one per key; report in ``last_report``.

        Parts are read in name order and the first row of a key wins, so the
        result does not depend on how many parts hold it.
        """
        report = ReadReport()
        frames = []
        if self.path.is_dir():
            for p in sorted(self.path.iterdir()):
                if p.name.startswith(TMP_PREFIX):
                    report.skipped.append((p.name, "unfinished part (a writer was interrupted or is still writing)"))
                    continue
                if not (p.name.startswith(PART_PREFIX) and p.suffix == ".parquet"):
                    report.skipped.append((p.name, "not a part"))
                    continue
                try:
                    df = pq.read_table(p).to_pandas()
                except Exception as exc:  # truncated or not Parquet at all: never fatal
                    report.skipped.append((p.name, f"unreadable ({type(exc).__name__}: {str(exc)[:80]})"))
                    continue
                if "key" not in df.columns or "config_json" not in df.columns:
                    report.skipped.append((p.name, "foreign part (no key/config_json columns)"))
                    continue
                report.parts += 1
                if keys is not None:
                    df = df[df["key"].isin(keys)]
                frames.append(normalize(df))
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
        """Keys already in the store (a cheap read of the ``key`` column only)."""
        out: set[str] = set()
        for p in self.part_files():
            try:
                out.update(pq.read_table(p, columns=["key"]).column("key").to_pylist())
            except Exception:
                continue
        return out
