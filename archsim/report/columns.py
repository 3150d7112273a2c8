"""The per-joint columns of the result tables.

The tables show the run record's columns under their own names (:mod:`archsim.loop.record`: the store
keeps the same); a per-joint list (``max_error_rad``, JSON text) is also spread over per-joint columns
(``max_error_rad_j1`` ...), which CSV and Parquet hold instead of the text.
"""

from __future__ import annotations

import pandas as pd

from archsim.loop.record import JOINT_LISTS

#: The per-joint list columns, each spread over ``<name>_j1``, ``<name>_j2`` ...
JOINT_COLUMNS = JOINT_LISTS


def joint_columns(df: pd.DataFrame, column: str) -> list[str]:
    """``column_j1``, ``column_j2``, ... of ``df`` (a per-joint list spread over columns), in joint order."""
    found = [c for c in df.columns if c.startswith(column + "_j") and c[len(column) + 2:].isdigit()]
    return sorted(found, key=lambda c: int(c[len(column) + 2:]))
