"""The names result tables show the stored columns under (``compare``, ``sweep``, their files).

The store keeps its own layout (:data:`archsim.experiments.store.COLUMNS`); a table renames a few
columns so that each name says which quantity it is : the config's own ``name`` is its
``architecture``, what the DES built of it (``array.k6``) its ``plan``, the parallel width
``sweep --processors``/``--pes`` sets its ``pes`` (while ``processors`` counts every processor the
DES does), and per-joint columns carry their unit (``max_error_rad_j1``).
"""

from __future__ import annotations

import pandas as pd

#: A stored column -> the name the tables show it under: the config's own ``name`` is its
#: ``architecture``, what the DES built of it (``array.k6``) its ``plan``; the width ``--processors``
#: sets is the architecture's PEs (``pes``), while ``processors`` counts every processor the DES does.
SHOWN_AS = {"arch_width": "pes", "architecture": "plan", "arch_name": "architecture"}

#: Per-joint JSON list column -> the stem of its per-joint columns (``max_error_rad_j1`` ...).
JOINT_COLUMNS = {"max_error_rad": "max_error", "rms_error_rad": "rms_error", "peak_torque_nm": "peak_torque"}


def presented(df: pd.DataFrame) -> pd.DataFrame:
    """The result rows under the names the tables use (:data:`SHOWN_AS`); per-joint columns named with
    their unit (``max_error_j1`` -> ``max_error_rad_j1``)."""
    names = dict(SHOWN_AS)
    for listed, stem in JOINT_COLUMNS.items():
        names.update({c: listed + c[len(stem):] for c in joint_columns(df, stem)})
    out = df.rename(columns={k: v for k, v in names.items() if k in df.columns})
    out.attrs = dict(df.attrs)
    return out


def joint_columns(df: pd.DataFrame, column: str) -> list[str]:
    """``column_j1``, ``column_j2``, ... of ``df`` (a per-joint list spread over columns), in joint order."""
    found = [c for c in df.columns if c.startswith(column + "_j") and c[len(column) + 2:].isdigit()]
    return sorted(found, key=lambda c: int(c[len(column) + 2:]))
