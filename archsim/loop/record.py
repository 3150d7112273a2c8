"""The run record: one run's columns, named once, from the loop's result to the store to every table.

:data:`RECORD` declares every column of a result row: its name, its dtype and, for a column that
shows a loop parameter, that parameter's key (``payload_kg`` shows ``plant.payload_kg``; a parameter
that no column declares gets a column of its own dotted key).  :func:`archsim.runner.jobs.flatten`
builds a row of these names, the store keeps them (its dtypes are :data:`COLUMNS`) and the tables show
them as they are: ``architecture`` is the config's own ``name``, ``plan`` what the DES built of it
(``array.k6``), ``pes`` the parallel width ``sweep --processors`` sets (while ``processors`` counts
every processor the DES does), and the per-joint columns carry their unit (``max_error_rad_j1``).

A store written before the record had these names reads in them (:data:`OLD_NAMES`, :func:`current_name`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class Column:
    name: str
    dtype: str                 # pandas dtype: float64, int64, Int64 (nullable), boolean (nullable), object
    param: str | None = None   # the loop parameter whose value it holds


_C = Column
#: Every column of a run's row, in the store's order (docs/sweeps.md, Rows).
RECORD: tuple[Column, ...] = (
    _C("key", "object"),
    _C("verdict", "object"),
    _C("max_abs_error_rad", "float64"),
    _C("max_abs_error_arm_rad", "float64"),    # over joints 1-3 (the arm; archsim.loop.metrics.arm_wrist)
    _C("max_abs_error_wrist_rad", "float64"),  # over joints 4-n (the wrist; nan for n <= 3)
    _C("max_error_rad", "object"),        # JSON list, per joint (and per joint, max_error_rad_j1 ...)
    _C("rms_error_rad", "object"),        # JSON list, per joint
    _C("peak_torque_nm", "object"),       # JSON list, per joint
    _C("rms_worst_rad", "float64"),       # max over joints of rms_error_rad
    _C("lag_samples", "Int64", "timing.lag_samples"),  # null: a machine that cannot keep up (not simulated)
    _C("speed_m_s", "float64", "speed_m_s"),
    _C("duration_s", "float64"),
    _C("diverged_at_s", "float64"),
    _C("failure", "object"),
    _C("gain_median", "float64"),
    _C("gain_max", "float64"),
    _C("gain_bound", "float64"),
    _C("controller", "object", "controller"),
    _C("identifier", "object", "identifier"),
    _C("robot", "object", "robot"),
    _C("trajectory", "object", "trajectory"),
    _C("payload_kg", "float64", "plant.payload_kg"),
    _C("noise_rad", "float64", "plant.noise_rad"),
    _C("period_s", "float64", "timing.period_s"),
    _C("algorithm", "object"),           # controller[/identifier] (archsim.loop.algorithm)
    _C("lag_mode", "object", "identifier.lag_mode"),
    _C("scheduled", "object"),           # JSON list: the task graphs the DES scheduled
    _C("stopped_by", "object"),          # "identifier" (its update failed), "loop" (diverged), or null
    _C("id_every", "int64", "timing.id_every"),
    _C("id_mode", "object", "timing.id_mode"),
    _C("control_delay_s", "float64", "timing.control_delay_s"),
    _C("model_every", "int64", "timing.model_every"),
    _C("model_age", "Int64", "timing.model_age"),  # samples from the state the model terms came from to their first use
    _C("timing_source", "object"),
    _C("plan", "object"),                # what the DES built of the architecture (array.k6)
    _C("architecture", "object"),        # the architecture config's own name
    _C("arch_sha256", "object"),
    _C("processors", "Int64"),            # processors the DES counts (CPUs and PEs)
    _C("pes", "Int64", "processors"),     # the overridable width (sweep --processors): array PEs, dual-rate id_pes
    _C("unit_us", "float64"),
    _C("latency_s", "float64"),
    _C("deadline_met", "boolean"),
    _C("keeps_up", "boolean"),            # the machine keeps up with its period (archsim.des.keepup); null: no arch
    _C("drift_s", "float64"),             # s a sample its slowest stage falls behind (0 when it keeps up)
    _C("utilization", "object"),          # JSON dict
    _C("schedule_json", "object"),        # ScheduleResult.summary()'s record as JSON
    _C("arch_json", "object"),            # the architecture's resolved settings as JSON
    _C("seed", "int64", "seed"),
    _C("archsim_version", "object"),
    _C("code_sha256", "object"),          # fingerprint of the simulation code that computed the row
    _C("config_json", "object"),          # LoopConfig.to_dict() as canonical JSON
    _C("wall_s", "float64"),
)

#: Column -> pandas dtype (the store's, so parts written by different batches read back alike).
COLUMNS: dict[str, str] = {c.name: c.dtype for c in RECORD}
#: Parameter key (or sweep key: ``processors``) -> the column that shows it; every other parameter's column
#: is its key.
PARAM_COLUMNS: dict[str, str] = {c.param: c.name for c in RECORD if c.param is not None}
#: The per-joint lists, each also spread over per-joint columns ``<name>_j1``, ``<name>_j2`` ...
JOINT_LISTS = ("max_error_rad", "rms_error_rad", "peak_torque_nm")
JOINT_COLUMN = re.compile(r"^(max_error_rad|rms_error_rad|peak_torque_nm)_j\d+$")

#: A store written before the record's names: its column -> the record's (:func:`current_name`).  Such a
#: part has ``arch_name``, whose ``architecture`` was the plan.
OLD_NAMES = {"architecture": "plan", "arch_name": "architecture", "arch_width": "pes"}
_OLD_JOINT = re.compile(r"^(max_error|rms_error|peak_torque)_j(\d+)$")
_OLD_STEMS = {"max_error": "max_error_rad", "rms_error": "rms_error_rad", "peak_torque": "peak_torque_nm"}


def column_of(key: str) -> str:
    """The column that shows a parameter (:data:`PARAM_COLUMNS`, else the key itself)."""
    return PARAM_COLUMNS.get(key, key)


def current_names(names: list[str]) -> list[str]:
    """A part's column names in the record's: an old part's (it has ``arch_name``) renamed by
    :data:`OLD_NAMES`, its per-joint ``max_error_j1`` as ``max_error_rad_j1``; a current part's as they are."""
    if "arch_name" not in names and not any(_OLD_JOINT.match(n) for n in names):
        return list(names)
    old = "arch_name" in names
    out = []
    for n in names:
        m = _OLD_JOINT.match(n)
        out.append(f"{_OLD_STEMS[m.group(1)]}_j{m.group(2)}" if m else OLD_NAMES.get(n, n) if old else n)
    return out
