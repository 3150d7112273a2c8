"""One schema for every input file: robots, trajectories, architectures, experiments.

Each file type is a :data:`Table` of :class:`Key` s: type, whether required,
default, range, choices, vector length, nested tables.  :func:`validate`
checks a parsed TOML document against it (unknown keys, missing keys, wrong
types, non-finite numbers, out-of-range values) and returns it with the
defaults filled in; the loaders (:func:`archsim.dynamics.robot.load_robot`,
:func:`archsim.dynamics.trajectory.load_move`, :func:`archsim.arch.config.load_config`,
:func:`archsim.experiments.claims.load_experiment`) then add only the checks that relate
keys to each other (q_min < q_max, a joint target within the robot's limits).
An architecture file's table is :data:`ARCH_COMMON` plus its kind's own keys,
which each kind declares in its module (:func:`archsim.arch.kinds.architecture_table`);
this module knows no architecture kind.
Every failure is one :class:`~archsim.errors.ConfigError`:
``FILE: key = value: expected ...``.  Every rule and its reason: docs/validation.md.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from archsim.errors import ConfigError, check_keys

#: The types of input file (``archsim check --file-type``).
FILE_TYPES = ("robot", "trajectory", "architecture", "experiment", "space")

#: Most processors in one place (array PEs, a pipeline group, the dual-rate identifier's):
#: far more than the 595 upper-triangle entries of P that the widest step splits for n = 6,
#: and few enough that the DES stays quick (1024 PEs: about 1 s per 5 samples).
MAX_PROCESSORS = 1024
#: Most samples the DES schedules (100 are enough for every shipped timing to settle).
MAX_DES_SAMPLES = 100_000


@dataclass(frozen=True)
class Key:
    """One key of a config table.

    ``type`` is one of ``number`` (int or float, finite; never a bool),
    ``integer`` (never a bool or float), ``string``, ``choice`` (one of
    ``choices``), ``auto_or_int`` (``"auto"`` or an integer in range),
    ``vector`` (a list of ``item`` = number | integer | string, of ``length``
    entries if given, else at least one; each entry in range / in ``choices``),
    ``table`` (a sub-table checked against ``table``) and ``tables`` (an
    array of tables, ``[[name]]``, at least one).
    """

    type: str
    required: bool = False
    default: object = None
    low: float | None = None
    low_open: bool = False
    high: float | None = None
    high_open: bool = False
    choices: tuple = ()
    item: str = "number"
    length: int | None = None
    table: dict | None = None
    allowed: str = ""  # the words of the error message; derived from the above if empty
    why: str = ""      # the reason, for docs/validation.md

    def words(self) -> str:
        """What the key accepts, in words (the ``expected ...`` of the error)."""
        if self.allowed:
            return self.allowed
        rng = _range_words(self)
        if self.type == "number":
            return "a number" + rng
        if self.type == "integer":
            return "an integer" + rng
        if self.type == "string":
            return "a string"
        if self.type == "choice":
            return "one of " + ", ".join(map(str, self.choices))
        if self.type == "auto_or_int":
            return '"auto" or an integer' + rng
        if self.type == "vector":
            what = {"number": "numbers", "integer": "integers", "string": "strings"}[self.item]
            if self.choices:
                what = "entries from " + ", ".join(map(str, self.choices))
            count = f"{self.length} " if self.length else ""
            return f"a list of {count}{what}{rng}"
        if self.type == "table":
            return "a table"
        return "one or more tables"

    def item_words(self) -> str:
        """What one entry of a vector accepts (the error for ``key[i]``)."""
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        return {"number": "a number", "integer": "an integer", "string": "a string"}[self.item] + _range_words(self)


Table = dict  # str -> Key


def _range_words(k: Key) -> str:
    parts = []
    if k.low is not None:
        parts.append(f"{'>' if k.low_open else '>='} {k.low:g}")
    if k.high is not None:
        parts.append(f"{'<' if k.high_open else '<='} {k.high:g}")
    return (" " + " and ".join(parts)) if parts else ""


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_integer(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _in_range(v, k: Key) -> bool:
    if k.low is not None and (v <= k.low if k.low_open else v < k.low):
        return False
    if k.high is not None and (v >= k.high if k.high_open else v > k.high):
        return False
    return True


def _scalar_ok(v, scalar_type: str, k: Key) -> bool:
    if scalar_type == "number":
        return _is_number(v) and _in_range(v, k)
    if scalar_type == "integer":
        return _is_integer(v) and _in_range(v, k)
    if scalar_type == "string":
        return isinstance(v, str) and (not k.choices or v in k.choices)
    raise AssertionError(scalar_type)


def validate(data: dict, table: Table, where: str | None, scope: str = "") -> dict:
    """Check ``data`` against ``table``; a copy with the defaults filled in, or a ConfigError.

    Keys are checked in the table's order, so the first error is the same on
    every run.  Scoped names: ``link[2].mass_kg``, ``module[0].group[1].processors``.
    """
    if not isinstance(data, dict):
        raise ConfigError(scope or "file", data, "a table", where)
    _suggest_key(data, table, scope, where)
    check_keys(data, frozenset(table), scope, where)
    out = {}
    for name, k in table.items():
        dotted = f"{scope}.{name}" if scope else name
        if name not in data:
            if k.required:
                raise ConfigError(dotted, None, k.words() + " (required)", where)
            if k.default is not None:
                out[name] = k.default
            continue
        out[name] = _value(data[name], k, dotted, where)
    return out


def _suggest_key(data: dict, table: Table, scope: str, where: str | None) -> None:
    """An unknown key that is close to a known one: the error says which (``did you mean unit_us?``)."""
    from archsim.suggest import closest  # noqa: PLC0415 - only for the error

    for key in data:
        if key not in table:
            match = closest(str(key), table)
            if match:
                name = f"{scope}.{key}" if scope else key
                raise ConfigError(name, data[key], f"a known key: did you mean {match[0]}? (one of "
                                  + ", ".join(sorted(table)) + ")", where)


def _value(v, k: Key, dotted: str, where: str | None):
    bad = ConfigError(dotted, v, k.words(), where)
    if k.type in ("number", "integer", "string"):
        if not _scalar_ok(v, k.type, k):
            raise bad
        return v
    if k.type == "choice":
        if isinstance(v, bool) or v not in k.choices:
            raise bad
        return v
    if k.type == "auto_or_int":
        if v == "auto" or (_is_integer(v) and _in_range(v, k)):
            return v
        raise bad
    if k.type == "vector":
        if not isinstance(v, list) or not v or (k.length is not None and len(v) != k.length):
            raise bad
        for i, x in enumerate(v):
            if not _scalar_ok(x, k.item, k):
                raise ConfigError(f"{dotted}[{i}]", x, k.item_words(), where)
        return list(v)
    if k.type == "table":
        if not isinstance(v, dict):
            raise bad
        return validate(v, k.table, where, dotted)
    if k.type == "tables":
        if not isinstance(v, list) or not v:
            raise bad
        rows = []
        for i, row in enumerate(v):
            if not isinstance(row, dict):
                raise ConfigError(f"{dotted}[{i}]", row, "a table", where)
            rows.append(validate(row, k.table, where, f"{dotted}[{i}]"))
        return rows
    raise AssertionError(k.type)


# --- reading files ----------------------------------------------------------------------------


def shipped_or_path(name_or_path: str, directory: Path, flag: str, what: str) -> Path:
    """A workload by shipped name (a stem in ``directory``) or by path; else a ConfigError naming ``flag``."""
    path = Path(name_or_path)
    if not path.suffix:
        path = directory / f"{name_or_path}.toml"
        if not path.exists():
            names = ", ".join(sorted(p.stem for p in directory.glob("*.toml")))
            raise ConfigError(flag, name_or_path, f"one of {names} or a .toml file")
    if not path.is_file():
        raise ConfigError(flag, name_or_path, f"an existing {what} .toml file")
    return path


def relative_to(value: str, config: str | Path) -> str:
    """A file named inside a config (``robot = "arm.toml"``): a relative path is the config's folder's,
    not the current directory's.  Shipped names (no suffix) and absolute paths are returned as given;
    the path is written relative to the current directory when it is below it (tables stay short)."""
    path = Path(value)
    if not path.suffix or path.is_absolute():
        return value
    resolved = (Path(config).parent / path).resolve()
    try:
        return str(resolved.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(resolved)


_AT_LINE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


def read_toml(path: str | Path) -> dict:
    """Parse a TOML file; unreadable files and syntax errors are one-line ConfigErrors.

    A syntax error names the file and line (``FILE:3: toml = 'Invalid value': expected
    valid TOML (line 3, column 5)``).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file", str(path), "an existing .toml file") from None
    except IsADirectoryError:
        raise ConfigError("file", str(path), "a .toml file, not a directory") from None
    except UnicodeDecodeError as exc:
        raise ConfigError("file", str(path), f"UTF-8 text (byte {exc.start} is not)") from None
    except OSError as exc:
        raise ConfigError("file", str(path), f"a readable file ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc).splitlines()[0] if str(exc) else "invalid TOML"
        if msg.endswith("(at end of document)"):
            line = str(max(1, text.count("\n")))
            raise ConfigError("toml", msg[: -len(" (at end of document)")].rstrip(),
                              "valid TOML (at the end of the file)", f"{path}:{line}") from None
        m = _AT_LINE.search(msg)
        if m:
            line, col = m.group(1), m.group(2)
            raise ConfigError("toml", msg[: m.start()], f"valid TOML (line {line}, column {col})",
                              f"{path}:{line}") from None
        raise ConfigError("toml", msg, "valid TOML", str(path)) from None


def detect_file_type(path: str | Path, data: dict) -> str:
    """The file's type (one of :data:`FILE_TYPES`): from its directory (``robots/`` ...), else from its content.

    Content: ``[[link]]`` = robot, ``q_start_deg`` = trajectory, ``arch`` =
    architecture, ``[table_5_1]`` = experiment, ``[[family]]`` = a search space of ``archsim recommend``.
    """
    parent = Path(path).parent.name
    by_dir = {"robots": "robot", "trajectories": "trajectory", "architectures": "architecture",
              "experiments": "experiment", "spaces": "space"}
    if parent in by_dir:
        return by_dir[parent]
    for key, file_type in (("link", "robot"), ("q_start_deg", "trajectory"), ("arch", "architecture"),
                           ("table_5_1", "experiment"), ("family", "space")):
        if key in data:
            return file_type
    raise ConfigError("file type", None, "a robot ([[link]]), trajectory (q_start_deg), architecture (arch = ...) or "
                      "experiment ([table_5_1]) file, a recommend space ([[family]]), or --file-type", str(path))


# --- the schemas ------------------------------------------------------------------------------

_TEXT = Key("string")

LINK = {
    "alpha_deg": Key("number", required=True, why="DH twist alpha_i"),
    "a_m": Key("number", required=True, why="DH length a_i"),
    "d_m": Key("number", required=True, why="DH offset d_i"),
    "q_min_deg": Key("number", required=True, why="joint limit; q_min_deg < q_max_deg is checked with it"),
    "q_max_deg": Key("number", required=True, why="joint limit"),
    "mass_kg": Key("number", required=True, low=0, low_open=True, allowed="a mass > 0 kg",
                   why="a massless link makes D(q) singular"),
    "com_m": Key("vector", required=True, length=3, why="CoM in DH frame i"),
    "inertia_kg_m2": Key("vector", required=True, length=3, low=0, allowed="3 moments >= 0 kg m^2",
                         why="principal moments about the CoM (the triangle inequality is not enforced: Appendix I's PUMA 560 link 3 breaks it)"),
    "inertia_products_kg_m2": Key("vector", length=3, default=[0.0, 0.0, 0.0],
                                  why="products of inertia (xy, xz, yz) about the CoM in DH frame i; 0: inertia_kg_m2 "
                                      "are principal moments along the DH axes (bench/printed_d.py's fit needs them)"),
}

ROBOT = {
    "name": _TEXT,
    "source": _TEXT,
    "gravity_m_s2": Key("vector", length=3, default=[0.0, 0.0, -9.81], why="gravity in the base frame"),
    "trajectory": Key("string", why="the robot's own trajectory: a shipped name or a .toml path (relative to this file)"),
    "link": Key("tables", required=True, table=LINK, allowed="one or more [[link]] tables"),
}

TRAJECTORY = {
    "name": _TEXT,
    "source": _TEXT,
    "q_start_deg": Key("vector", required=True, allowed="a list of joint values in deg (one per joint)"),
    "q_end_deg": Key("vector", required=True, allowed="a list of joint values in deg (one per joint)"),
    "v_max_deg_s": Key("vector", required=True, low=0, low_open=True, allowed="a list of velocities > 0 deg/s",
                       why="Paul's coordination divides by v_max"),
    "t_accel_s": Key("number", default=0.1, low=0, low_open=True, allowed="a time > 0 s",
                     why="the ramp to full velocity (thesis: 0.1 s)"),
    "hold_s": Key("number", default=0.25, low=0, allowed="a time >= 0 s", why="simulated time after the move"),
}

_PROCESSORS = dict(low=1, high=MAX_PROCESSORS)

#: The keys every architecture file has.  ``arch`` (its choices are the registered kinds)
#: and each kind's own keys are added by :func:`archsim.arch.kinds.architecture_table`.
ARCH_COMMON = {
    "name": _TEXT,
    "source": _TEXT,
    "robot": Key("string", why="a shipped robot name or .toml; gives n"),
    "trajectory": Key("string", why="the move the loop runs on it; a shipped name or .toml (default: the robot's)"),
    "controller": Key("string", why="the algorithm the architecture was built for (docs/architectures.md)"),
    "identifier": Key("string", why="its identifier, for an adaptive controller"),
    "lag_mode": Key("string", why="how its identifier handles the lag: one of the lag modes it declares"),
    "joints": Key("integer", low=1, high=64, why="n without a robot file; 64 bounds the task graphs' sizes"),
    "period_s": Key("number", low=0, low_open=True, allowed="a period > 0 s"),
    "samples": Key("integer", default=100, low=1, high=MAX_DES_SAMPLES),
    "overrun": Key("choice", default="late", choices=("late", "skip")),
    "jitter_frac": Key("number", default=0.0, low=0, why="stretches compute tasks by 1 + jitter_frac u"),
    "seed": Key("integer", default=0, low=0),
    "unit_us": Key("number", low=0, low_open=True, why="one multiply + one add; a unit of zero would make every processor free (use t_*_us = 0 for that)"),
    "t_mul_us": Key("number", low=0, why="zero is a free operation: isolates the cost of communication"),
    "t_add_us": Key("number", low=0),
    "t_div_us": Key("number", low=0),
    "bus_word_us": Key("number", default=1.0, low=0, why="zero is an ideal interconnect, a legitimate what-if"),
    "broadcast_word_us": Key("number", default=1.0, low=0),
    "count": Key("vector", item="string", default=[], allowed="a list of resource names or dotted prefixes"),
}

_PAIR = dict(type="vector", item="integer", length=2, low=0, required=True)

def experiment_table(steps: tuple[str, ...]) -> Table:
    """The experiment file's schema (the thesis's numbers), its ``table_5_1`` keyed by the RLS's ``steps``
    (the rows of Table 5.1: :data:`archsim.experiments.claims.EXPERIMENT` passes the graph's; the schema sits
    below the algorithms, docs/layout.md)."""
    return {
        "table_5_1": Key("table", required=True, table={
            "source": _TEXT,
            **{s: Key(**_PAIR, allowed="[multiplications, additions], integers >= 0") for s in steps},
            "total": Key(**_PAIR, allowed="[multiplications, additions], integers >= 0"),
        }),
        "control": Key("table", required=True, table={
            "source": _TEXT,
            "mult": Key("integer", required=True, low=1),
            "add": Key("integer", required=True, low=1),
            "tolerance": Key("number", required=True, low=0, high=1, high_open=True),
        }),
        "array": Key("table", required=True, table={
            "source": _TEXT,
            "config": Key("string", required=True, allowed="an architecture (file or shipped name)"),
            "pes": Key("integer", required=True, **_PROCESSORS),
            "unit_us": Key("vector", required=True, length=2, low=0, low_open=True,
                           allowed="[low, high] unit times > 0 us"),
            "unit_tolerance": Key("number", required=True, low=0, high=1, high_open=True),
            "processors": Key("vector", required=True, item="integer", length=2, **_PROCESSORS,
                              allowed=f"[fewest, most] processors, integers in 1..{MAX_PROCESSORS}"),
        }),
        "printed_d": Key("table", required=True, table={
            "source": _TEXT,
            "q_deg": Key("vector", required=True, length=6, allowed="the 6 joint angles (deg) of Sect. 3.11"),
            **{f"row{i}": Key("vector", required=True, item="string", length=6,
                              allowed=f"row {i} of the printed 6 x 6 D, as printed (strings)") for i in range(1, 7)},
        }),
        "pipeline": Key("table", required=True, table={
            "source": _TEXT,
            "config": Key("string", required=True, allowed="an architecture (file or shipped name)"),
            "lag": Key("integer", required=True, low=0),
            "high_speeds_m_s": Key("vector", required=True, low=0, low_open=True, allowed="a list of speeds > 0 m/s"),
        }),
    }


SCHEMAS = {"robot": ROBOT, "trajectory": TRAJECTORY}  # an experiment's: archsim.experiments.claims.EXPERIMENT

