"""The conditions a table or plot was made under, stated in one line.

Every result table (``compare``, ``sweep`` on stdout, their ``.md``, the Parquet's
metadata) and every plot title names the robot, trajectory, speed, algorithm,
noise, payload, friction, model error, period and verdict thresholds of its runs.  A
condition all rows share is written once, in the line; one that differs between
rows is written ``per row`` (the table keeps its column, the plot its axis or
panel).  A value equal to the parameter table's default is marked ``*``
(``archsim params`` lists the defaults and their reasons): runs are noise-free
unless asked, and the line says so.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from archsim.loop.metrics import THRESHOLDS

if TYPE_CHECKING:
    import pandas as pd

    #: A table: a DataFrame, or a list of row dicts (what ``archsim run`` has: no pandas to import).
    Table = pd.DataFrame | list[dict]

#: (result column, label, format, parameter key whose default marks the value) in the line's order.
CONDITIONS = (
    ("robot", "robot", "{}", "robot"),
    ("trajectory", "trajectory", "{}", "trajectory"),
    ("speed_m_s", "speed", "{:g} m/s", None),
    ("algorithm", "algorithm", "{}", None),
    ("lag_mode", "lag mode", "{}", None),
    ("noise_rad", "noise", "{:g} rad", "plant.noise_rad"),
    ("payload_kg", "payload", "{:g} kg", "plant.payload_kg"),
    ("plant.friction_nms_rad", "friction", "{:g} N m s/rad", "plant.friction_nms_rad"),
    ("model.scale", "model scale", "{:g}", "model.scale"),
    ("period_s", "period", "{:g} ms", "timing.period_s"),
)

#: The columns :data:`CONDITIONS` reads (a table may drop those the line states once).
CONDITION_COLUMNS = tuple(c for c, *_ in CONDITIONS)

DEFAULT_MARK = "*"


def _default(key: str | None):
    if key is None:
        return None
    from archsim.loop import registry  # noqa: PLC0415 - the parameter table, only when a line is made

    return registry.param(key).default


def _own_trajectory(robot):
    """The trajectory's default: the robot's own (docs/trajectory.md); none when the rows' robots differ."""
    if robot is None:
        return None
    from archsim.dynamics.robot import load_robot  # noqa: PLC0415 - only when a line is made
    from archsim.dynamics.trajectory import own_trajectory  # noqa: PLC0415

    try:
        return own_trajectory(load_robot(str(robot)))
    except Exception:  # noqa: BLE001 - a robot file gone since the run: no default to mark
        return None


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        try:
            return float(a) == float(b)
        except (TypeError, ValueError):
            return False
    return a == b


def _text(column: str, fmt: str, value) -> str:
    if column == "period_s":
        value = float(value) * 1e3
    return fmt.format(value)


def _columns(df: Table) -> dict[str, list]:
    """The condition columns of a table as lists of Python values."""
    if isinstance(df, list):
        names = {k for row in df for k in row}
        return {c: [row.get(c) for row in df] for c in CONDITION_COLUMNS if c in names}
    return {c: df[c].tolist() for c in CONDITION_COLUMNS if c in df.columns}


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and value != value)


def _shared(columns: dict[str, list]) -> dict[str, object]:
    out = {}
    for column, values in columns.items():
        if values and not any(_missing(v) for v in values):
            first = values[0]
            if all(v == first for v in values):
                out[column] = first
    return out


def shared(df: Table) -> dict[str, object]:
    """The condition columns of ``df`` with one value, the same in every row."""
    return _shared(_columns(df))


def thresholds_text() -> str:
    t = THRESHOLDS
    return (f"verdict: tracks <= {t.tracks_rad:g} rad, fails > {t.fails_rad:g} rad or diverged "
            f"(|e| > {t.divergence_error_rad:g} rad){DEFAULT_MARK}")


def conditions_line(df: Table, varying: str | None = "per row", prefix: str = "conditions: ",
                    shown=()) -> str:
    """``conditions: robot puma600*, trajectory thesis*, speed per row, ... (* = default)``.

    ``varying`` is what a condition that differs between rows says (``None``: leave it out);
    ``shown`` are the columns a plot's axes, panels or legend show, left out when they vary.
    """
    columns = _columns(df)
    same = _shared(columns)
    parts = []
    for column, label, fmt, key in CONDITIONS:
        if column not in columns or all(_missing(v) for v in columns[column]) or (column in shown and column not in same):
            continue
        if column in same:
            value = same[column]
            default = _own_trajectory(same.get("robot")) if column == "trajectory" else _default(key)
            mark = DEFAULT_MARK if key is not None and _same(value, default) else ""
            parts.append(f"{label} {_text(column, fmt, value)}{mark}")
        elif varying is not None:
            parts.append(f"{label} {varying}")
    parts.append(thresholds_text())
    return prefix + ", ".join(parts) + f" ({DEFAULT_MARK} = default)"


def wrapped(line: str, width: int = 110, indent: str = "  ") -> str:
    """The line folded at ``width`` columns for a terminal or a plot title, between its conditions
    (never inside one; continuations indented)."""
    lines, current = [], ""
    for part in line.split(", "):
        candidate = f"{current}, {part}" if current else part
        if current and len(candidate) + 1 > width:
            lines.append(current + ",")
            current = indent + part
        else:
            current = candidate
    return "\n".join(lines + [current])


def per_row_columns(df: Table, columns) -> list[str]:
    """``columns`` without the condition columns the line states once (those that do not vary)."""
    same = shared(df)
    return [c for c in columns if c not in same]


def summary_frame(summary: dict) -> list[dict]:
    """One run's summary (:meth:`archsim.loop.run.RunResult.summary`) as a one-row table of the condition
    columns (a list of one row dict), for :func:`conditions_line`."""
    c = summary["config"]
    algorithm = c["controller"] + (f"/{c['identifier']}" if summary.get("identifier") else "")
    return [{"robot": c["robot"], "trajectory": c["trajectory"], "speed_m_s": summary["speed_m_s"],
             "algorithm": algorithm, "lag_mode": c.get("lag_mode") if summary.get("identifier") else None,
             "noise_rad": c["noise_rad"], "payload_kg": c["payload_kg"],
             "plant.friction_nms_rad": c["friction_nms_rad"], "model.scale": c["model_scale"],
             "period_s": c["timing"]["period_s"]}]
