"""A result row's columns and their dtypes, and rows as the Arrow tables a store's parts hold.

:data:`COLUMNS` fixes the dtype of every known column, so parts written by
different batches (some with all-null columns) read back alike
(:func:`normalize`); :func:`table_of_rows` is a part's table, :func:`frame` the
rows of several parts as one DataFrame, converted once.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa

# COLUMNS: column -> pandas dtype of every column of the run record (archsim.loop.record), so parts written
# by different batches (some with all-None columns) read back with the same dtypes.
from archsim.loop.record import COLUMNS, JOINT_COLUMN as _JOINT_COLUMN, current_names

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


class _Unfit(Exception):
    """A part's columns do not convert to the store's dtypes."""


_ARROW_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "Int64": pa.int64(), "boolean": pa.bool_(),
                "object": pa.string()}


def _conform(table: pa.Table) -> pa.Table:
    """A part's table with the record's column names (a part written before them: :func:`~archsim.loop.record.current_names`)
    and the known columns cast to the store's Arrow types; :class:`_Unfit` if they do not cast."""
    cols, names = [], []
    for name, col in zip(current_names(table.column_names), table.columns):  # an old store's, in the record's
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
