"""Result tables as text: an aligned terminal table, Markdown, CSV, JSON, and the files of ``--out``.

The terminal table marks verdicts so they stand out: ``FAILS`` in capitals,
and on a colour terminal green / yellow / red, an ensemble's ``marginal`` magenta
(``NO_COLOR`` turns colour off).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from archsim.report.columns import JOINT_COLUMNS, joint_columns  # noqa: F401 - re-exported

_COLOUR = {"tracks": "\033[32m", "degraded": "\033[33m", "fails": "\033[1;31m", "marginal": "\033[35m"}
_RESET = "\033[0m"


def use_colour(stream) -> bool:
    return bool(getattr(stream, "isatty", lambda: False)()) and "NO_COLOR" not in os.environ


def cell(value, column: str = "") -> str:
    """One value as table text: 4 significant digits, '-' for missing, verdicts marked."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if column == "verdict":
        return "FAILS" if value == "fails" else str(value)
    if column == "scheduled" and isinstance(value, str):
        try:
            return "+".join(json.loads(value))
        except (TypeError, ValueError):
            return value
    if column.endswith("_json") or column in ("max_error_rad", "rms_error_rad", "peak_torque_nm"):
        try:
            return " ".join(f"{v:.3g}" for v in json.loads(value))
        except (TypeError, ValueError):
            return str(value)
    if isinstance(value, bool) or type(value).__name__ in ("bool_", "bool"):
        return "yes" if value else "no"
    if isinstance(value, float):
        if value == 0:
            return "0"
        return f"{value:.4g}"
    return str(value)


#: Error columns of a run that stopped early (diverged, or its identifier failed): the error of the
#: samples before the stop only, so they are shown with the stop time (``0.0075 to 0.08 s``).
STOPPED_ERROR_COLUMNS = ("max_abs_error_rad", "max_abs_error_arm_rad", "max_abs_error_wrist_rad", "rms_worst_rad")


def row_cells(df: pd.DataFrame, cols: list[str]) -> list[list[str]]:
    """Each row's cells; the error of a run that stopped is marked with its stop time."""
    stops = df["diverged_at_s"].tolist() if "diverged_at_s" in df.columns else [None] * len(df)
    body = []
    for row, stop in zip(df[cols].itertuples(index=False), stops):
        cells = [cell(v, c) for c, v in zip(cols, row)]
        if stop is not None and not (isinstance(stop, float) and math.isnan(stop)) and stop is not pd.NA:
            cells = [f"{t} to {float(stop):.2f} s" if c in STOPPED_ERROR_COLUMNS and t != "-" else t
                     for c, t in zip(cols, cells)]
        body.append(cells)
    return body


def text_table(df: pd.DataFrame, columns: Sequence[str], colour: bool = False) -> str:
    """Aligned columns with a header rule; numbers right-aligned."""
    cols = [c for c in columns if c in df.columns]
    body = row_cells(df, cols)
    widths = [max([len(c)] + [len(r[i]) for r in body]) for i, c in enumerate(cols)]
    numeric = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in cols]

    def fmt(cells, paint):
        out = []
        for i, (text, w) in enumerate(zip(cells, widths)):
            padded = text.rjust(w) if numeric[i] else text.ljust(w)
            if paint and cols[i] == "verdict":
                key = "fails" if text == "FAILS" else text
                if key in _COLOUR:
                    padded = _COLOUR[key] + padded + _RESET
            out.append(padded)
        return "  ".join(out).rstrip()

    lines = [fmt(cols, False), "  ".join("-" * w for w in widths)]
    lines += [fmt(r, colour) for r in body]
    return "\n".join(lines)


def markdown_table(df: pd.DataFrame, columns: Sequence[str]) -> str:
    """A GitHub Markdown table; verdicts in bold when the run fails."""
    cols = [c for c in columns if c in df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in row_cells(df, cols):
        cells = [f"**{text}**" if c == "verdict" and text == "FAILS" else text for c, text in zip(cols, row)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: Columns stored as JSON text (per-joint lists, the scheduled graphs): lists again in JSON output.
JSON_LIST_COLUMNS = ("max_error_rad", "rms_error_rad", "peak_torque_nm", "scheduled")


def json_records(df: pd.DataFrame, columns: Sequence[str] | None = None) -> str:
    cols = [c for c in (columns or df.columns) if c in df.columns]
    records = json.loads(df[cols].to_json(orient="records"))
    for rec in records:
        for c in JSON_LIST_COLUMNS:
            if isinstance(rec.get(c), str):
                rec[c] = json.loads(rec[c])
    return json.dumps(records, indent=2)


def flat_columns(df: pd.DataFrame, columns: Sequence[str]) -> list[str]:
    """``columns`` with each per-joint list (stored as JSON text) replaced by its per-joint columns."""
    out = []
    for c in columns:
        spread = joint_columns(df, c) if c in JOINT_COLUMNS else []
        out += spread or ([c] if c in df.columns else [])
    return list(dict.fromkeys(out))


def flat(df: pd.DataFrame) -> pd.DataFrame:
    """What CSV and Parquet hold: every column, per-joint values as columns (no ``"[...]"`` text),
    and the verdict thresholds the rows were judged by (``tracks_limit_rad``, ``fails_limit_rad``)."""
    from archsim.loop.metrics import THRESHOLDS  # noqa: PLC0415 - tables import nothing of the loop otherwise

    out = df[flat_columns(df, list(df.columns))].copy()
    out["tracks_limit_rad"] = THRESHOLDS.tracks_rad
    out["fails_limit_rad"] = THRESHOLDS.fails_rad
    return out


def render(df: pd.DataFrame, columns: Sequence[str], fmt: str, colour: bool = False) -> str:
    """The table in ``fmt``: table, csv, md or json (per-joint values: columns in CSV, lists in JSON)."""
    if fmt == "table":
        return text_table(df, columns, colour)
    if fmt == "md":
        return markdown_table(df, columns)
    if fmt == "csv":
        return df[flat_columns(df, columns)].to_csv(index=False)
    if fmt == "json":
        return json_records(df, columns)
    raise ValueError(fmt)


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".tmp-{path.name}")
    write(tmp)
    os.replace(tmp, path)


def write_tables(df: pd.DataFrame, out_dir: str | os.PathLike, stem: str, md_columns: Sequence[str],
                 conditions: str | None = None) -> list[Path]:
    """``stem.csv`` and ``stem.parquet`` with every column (:func:`flat`), ``stem.md`` with ``md_columns``;
    atomically.  ``conditions`` (:func:`archsim.report.conditions.conditions_line`) heads the Markdown and
    is the Parquet's ``archsim.conditions`` metadata."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.csv", out / f"{stem}.md", out / f"{stem}.parquet"]
    rows = flat(df)
    head = f"{conditions}\n\n" if conditions else ""
    _atomic_write(paths[0], lambda p: rows.to_csv(p, index=False))
    _atomic_write(paths[1], lambda p: p.write_text(head + markdown_table(df, md_columns)))
    _atomic_write(paths[2], lambda p: _write_parquet(rows, p, conditions))
    return paths


def _write_parquet(df: pd.DataFrame, path: Path, conditions: str | None) -> None:
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    table = pa.Table.from_pandas(df, preserve_index=False)
    if conditions:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                               b"archsim.conditions": conditions.encode()})
    pq.write_table(table, path)
