"""The search space of ``archsim recommend``: families of architectures, expanded into candidate files.

A space is a TOML table with ``name``, ``source`` and one or more
``[[family]]`` tables.  A family names an architecture kind (``arch``), the
algorithms to map onto it (``algorithm``, ``CONTROLLER[/IDENTIFIER]``, and
optionally ``lag_mode``) and any key of that kind's architecture files
(docs/architectures.md, docs/validation.md); a key given a list of values is a
dimension, and the family is the Cartesian product of its dimensions and its
algorithms.  ``split = [[a, b], ...]`` is the pipeline's split in the thesis's
layout (Sect. 5.3.2: step 1 on one processor and step 2 on ``a`` in module 1;
steps 3-6 on one and step 7 on ``b`` in module 2).

Each point of a family is a :class:`Candidate`: a complete architecture file
(its text, named after the values that distinguish it) that ``archsim check``
and ``archsim compare`` accept as it is.  The default space is
:data:`archsim.experiments.spaces.DEFAULT_SPACE` (TOML text, printed by
``archsim recommend --show-space``).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from archsim.loop import registry
from archsim.errors import ConfigError, check_keys
from archsim.experiments.spaces import SPACES

#: Keys of an architecture file that recommend sets itself (the arm, the algorithm, the name).
RESERVED = ("arch", "name", "source", "robot", "trajectory", "controller", "identifier", "lag_mode", "joints",
            "samples")
#: A family's own keys besides those of its kind's files.
FAMILY_KEYS = ("arch", "algorithm", "lag_mode", "split")
#: The thesis's pipeline layout with step 2 on ``a`` and step 7 on ``b`` processors (Sect. 5.3.2).
_SPLIT_STEPS = ((("1",), ("2",)), (("3", "4", "5", "6"), ("7i", "7ii", "7iii")))


@dataclass(frozen=True)
class Family:
    """One ``[[family]]``: a kind, its dimensions (key -> values, in the file's order) and algorithms."""

    index: int
    kind: str
    dims: dict
    algorithms: tuple  # of archsim.loop.algorithm.Algorithm

    @property
    def varying(self) -> list[str]:
        return [k for k, v in self.dims.items() if len(v) > 1]


@dataclass(frozen=True)
class Space:
    name: str
    source: str
    where: str
    families: tuple
    text: str = field(default="", repr=False)

    def algorithms(self) -> list[str]:
        """Every algorithm of the space with its lag mode, in order of first appearance."""
        return list(dict.fromkeys(a.label for f in self.families for a in f.algorithms))

    def kinds(self) -> list[str]:
        return list(dict.fromkeys(f.kind for f in self.families))


@dataclass(frozen=True)
class Candidate:
    """One architecture file of the space: its name, what it sets, and its text."""

    name: str
    kind: str
    family: int
    algorithm: str
    lag_mode: str | None
    options: dict
    text: str
    where: str = ""   # the space it came from, for errors
    table: dict = field(default_factory=dict, repr=False)   # the file as a table: what ``text`` reads as

    @property
    def sha(self) -> str:
        """Its file's content hash (of ``text``): what a job's key covers, as for a file given by path."""
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def file_name(self) -> str:
        """``<name>.toml``: the name its file has when written (``archsim recommend --write``)."""
        return f"{self.name}.toml"

    def config(self):
        """The candidate as an :class:`~archsim.arch.kind.ArchConfig`, built from its table (no file)."""
        from archsim.arch.config import config_of

        return config_of(copy.deepcopy(self.table), self.file_name)


def space_text(name_or_path: str) -> tuple[str, str]:
    """``(text, where)`` of a shipped space by name or of a TOML file."""
    if name_or_path in SPACES:
        return SPACES[name_or_path], f"space {name_or_path}"
    path = Path(name_or_path)
    if not path.is_file():
        raise ConfigError("--space", name_or_path, "one of " + ", ".join(SPACES) + " or an existing .toml file")
    try:
        return path.read_text(encoding="utf-8"), str(path)
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("--space", name_or_path, f"a readable UTF-8 .toml file ({exc})") from None


def load_space(name_or_path: str = "default") -> Space:
    """Read and check a space; every error names the space and the key (``family[2].pes``)."""
    text, where = space_text(name_or_path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", str(exc), "valid TOML", where) from None
    check_keys(raw, frozenset(("name", "source", "family")), "", where)
    families = raw.get("family")
    if not isinstance(families, list) or not families or not all(isinstance(f, dict) for f in families):
        raise ConfigError("family", families, "one or more [[family]] tables", where)
    for key in ("name", "source"):
        if key in raw and not isinstance(raw[key], str):
            raise ConfigError(key, raw[key], "a string", where)
    return Space(str(raw.get("name", Path(where).stem)), str(raw.get("source", "")), where,
                 tuple(_family(i, f, where) for i, f in enumerate(families)), text)


def _family(index: int, raw: dict, where: str) -> Family:
    from archsim.arch.kinds import arch_kind, architecture_table
    from archsim.schema import validate

    scope = f"family[{index}]"
    try:
        kind = arch_kind(raw.get("arch"), where, required="arch" not in raw)
    except ConfigError as exc:
        raise ConfigError(f"{scope}.arch", exc.value, exc.allowed, where) from None
    table = architecture_table(kind.name)
    allowed = [k for k in table if k not in RESERVED] + list(FAMILY_KEYS)
    if kind.name != "pipeline":
        allowed.remove("split")
    check_keys(raw, frozenset(allowed), scope, where)
    algorithms = _algorithms(raw, scope, where)
    dims: dict[str, list] = {}
    for key, value in raw.items():
        if key in FAMILY_KEYS and key != "split":
            continue
        if key == "split":
            dims["module"] = [_split_modules(v, f"{scope}.split[{i}]", where) for i, v in enumerate(_listed(
                value, f"{scope}.split", where, "a list of [a, b] pairs (processors of step 2 and step 7)"))]
            continue
        scalar_key = table[key].type not in ("vector", "tables")
        values = value if scalar_key and isinstance(value, list) else [value]
        if not values:
            raise ConfigError(f"{scope}.{key}", value, "a value or a non-empty list of values", where)
        for i, v in enumerate(values):
            name = f"{scope}.{key}" + (f"[{i}]" if scalar_key and isinstance(value, list) else "")
            try:
                validate({"arch": kind.name, key: v}, table, where)
            except ConfigError as exc:
                raise ConfigError(name + exc.key[len(key):], exc.value, exc.allowed, where) from None
        dims[key] = list(dict.fromkeys(json.dumps(v, sort_keys=True) for v in values))
        dims[key] = [json.loads(v) for v in dims[key]]
    if "module" in raw and "split" in raw:
        raise ConfigError(f"{scope}.split", raw["split"], "either split or [[family.module]] tables, not both", where)
    return Family(index, kind.name, dims, algorithms)


def _listed(value, name: str, where: str, allowed: str) -> list:
    if not isinstance(value, list) or not value:
        raise ConfigError(name, value, allowed, where)
    return value


def _algorithms(raw: dict, scope: str, where: str) -> tuple:
    from archsim.loop.algorithm import Algorithm

    names = raw.get("algorithm")
    if isinstance(names, str):
        names = [names]
    names = _listed(names, f"{scope}.algorithm", where, "a list of CONTROLLER[/IDENTIFIER] names (required)")
    modes = raw.get("lag_mode", [None])
    modes = [modes] if isinstance(modes, str) else _listed(modes, f"{scope}.lag_mode", where,
                                                           "a list of " + ", ".join(registry.lag_modes()))
    out = []
    for i, name in enumerate(names):
        for mode in modes:
            if mode is not None and mode not in registry.lag_modes():
                raise ConfigError(f"{scope}.lag_mode", mode, "one of " + ", ".join(registry.lag_modes()), where)
            try:
                out.append(Algorithm.parse(name, mode, where=f"{scope}.algorithm[{i}]"))
            except ConfigError as exc:
                key = f"{scope}.lag_mode" if exc.key == "--lag-mode" else exc.key
                raise ConfigError(key, exc.value, exc.allowed, where) from None
    return tuple(dict.fromkeys(out))


def _split_modules(pair, name: str, where: str) -> list[dict]:
    if (not isinstance(pair, list) or len(pair) != 2
            or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 1 for x in pair)):
        raise ConfigError(name, pair, "a pair [a, b] of integers >= 1 (processors of step 2 and of step 7)", where)
    modules = []
    for (first, second), count in zip(_SPLIT_STEPS, pair):
        modules.append({"group": [{"steps": list(first), "processors": 1},
                                  {"steps": list(second), "processors": int(count)}]})
    return modules


def restrict(space: Space, kinds: list[str] | None = None, unit_us: list[float] | None = None,
             processors: list[int] | None = None, algorithm=None, identifier: str | None = None,
             lag_mode: str | None = None) -> Space:
    """The space with command-line overrides.

    ``kinds``: only their families.  ``unit_us``, ``processors``: every family's unit times (its
    ``t_*_us`` dropped) or parallel widths (``pes``, ``id_pes``) replaced.  ``algorithm`` (an
    :class:`~archsim.loop.algorithm.Algorithm`) replaces every family's algorithms; ``identifier``
    and ``lag_mode`` replace those of every algorithm that has an identifier, and the algorithms
    without one are left out.  Which kinds can host the result: :func:`candidates` with
    ``check_hosting``.
    """
    from archsim.arch.kinds import ARCH_KINDS
    from archsim.loop.algorithm import Algorithm

    families = []
    for fam in space.families:
        if kinds is not None and fam.kind not in kinds:
            continue
        dims = dict(fam.dims)
        if unit_us is not None:
            for key in ("t_mul_us", "t_add_us", "t_div_us"):
                dims.pop(key, None)
            dims["unit_us"] = list(unit_us)
        width = ARCH_KINDS[fam.kind].width_key
        if processors is not None and width is not None:
            dims[width] = list(processors)
        algs = fam.algorithms
        if algorithm is not None:
            algs = (algorithm,)
        elif identifier is not None or lag_mode is not None:
            algs = tuple(dict.fromkeys(
                Algorithm(a.controller, identifier or a.identifier,
                          lag_mode or (a.lag_mode if identifier is None else None))
                for a in algs if a.identifier is not None))
        if algs:
            families.append(Family(fam.index, fam.kind, dims, algs))
    return Space(space.name, space.source, space.where, tuple(families), space.text)


def candidates(space: Space, robot: str, trajectory: str | None = None, check_hosting: bool = False) -> list[Candidate]:
    """Every candidate of the space, for the loop's arm, in family order then the product's order.

    ``check_hosting`` (after :func:`restrict` replaced algorithms): the candidates whose kind cannot
    host their algorithm are left out (checked by compiling each).  Candidates that
    come out identical (two families giving the same file) are kept once; two different files that
    would get one name are told apart by their family (``_f2``).
    """
    out: list[Candidate] = []
    for fam in space.families:
        keys = list(fam.dims)
        for combo in itertools.product(*(fam.dims[k] for k in keys)):
            options = dict(zip(keys, combo))
            for alg in fam.algorithms:
                out.append(_candidate(space, fam, options, alg, robot, trajectory))
    if check_hosting:
        out = [c for c in out if hostable(c)]
    unique = list({c.text: c for c in out}.values())
    names = [c.name for c in unique]
    clash = {n for n in names if names.count(n) > 1}
    if clash:
        unique = [_renamed(c, f"{c.name}_f{c.family}", space, robot, trajectory) if c.name in clash else c
                  for c in unique]
    return unique


def hostable(candidate: Candidate) -> bool:
    """Whether its kind can host its algorithm (docs/architectures.md, "What each kind can host")."""
    from archsim.arch import build_plan

    try:
        build_plan(candidate.config())
    except ConfigError as exc:
        if "can host" in exc.allowed:
            return False
        raise
    return True


def _renamed(c: Candidate, name: str, space: Space, robot: str, trajectory: str | None) -> Candidate:
    from archsim.loop.algorithm import Algorithm

    fam = next(f for f in space.families if f.index == c.family)
    alg = Algorithm.parse(c.algorithm, c.lag_mode)
    return _candidate(space, fam, c.options, alg, robot, trajectory, name)


def _arm_value(value: str) -> str:
    """A robot or trajectory as the file names it: a path made absolute (the file lives elsewhere)."""
    path = Path(value)
    return str(path.resolve()) if path.suffix and path.is_file() else value


def _candidate(space: Space, fam: Family, options: dict, alg, robot: str, trajectory: str | None,
               name: str | None = None) -> Candidate:
    name = name or candidate_name(fam, options, alg)
    head = {"arch": fam.kind, "name": name, "source": f"archsim recommend, space {space.name}, family {fam.index}",
            "robot": _arm_value(robot)}
    if trajectory is not None:
        head["trajectory"] = _arm_value(trajectory)
    head["controller"] = alg.controller
    if alg.identifier is not None:
        head.update(identifier=alg.identifier, lag_mode=alg.lag_mode)
    comment = (f"# {name}: a candidate of archsim recommend (space {space.name}, family {fam.index}, "
               f"{fam.kind}); docs/recommend.md\n")
    table = file_order({**head, **options})
    return Candidate(name, fam.kind, fam.index, alg.name, alg.lag_mode, dict(options), comment + toml_text(table),
                     space.where, table)


def candidate_name(fam: Family, options: dict, alg) -> str:
    """``array_pes6_fresh_6.25us_actc-predict-kalman-compensated``: the kind, its width, the values
    the family varies or names (choices), the unit time and the algorithm with its lag mode."""
    from archsim.arch.kinds import ARCH_KINDS

    width = ARCH_KINDS[fam.kind].width_key
    shown = [k for k in options if k in (width, "module", "unit_us") or k in fam.varying or isinstance(options[k], str)]
    shown = [k for k in shown if k != "unit_us"] + (["unit_us"] if "unit_us" in shown else [])
    parts = [fam.kind] + [_name_part(k, options[k]) for k in shown]
    algo = alg.name.replace("/", "-") + (f"-{alg.lag_mode}" if alg.lag_mode else "")
    return "_".join(parts + [algo])


def _name_part(key: str, value) -> str:
    if key == "module":
        counts = [g["processors"] for m in value for g in m["group"]]
        if len(value) == 2 and [g["steps"] for m in value for g in m["group"]] == [
                list(s) for pair in _SPLIT_STEPS for s in pair] and counts[0] == counts[2] == 1:
            return f"split{counts[1]}-{counts[3]}"
        return "modules" + hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:6]
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return f"{key}-{str(value).lower()}"
    if isinstance(value, (int, float)):
        if key == "period_s":
            return f"T{value * 1000:g}ms"
        if key.endswith("_us"):
            prefix = "" if key == "unit_us" else key[:-3].replace("_", "")
            return f"{prefix}{value:g}us"
        if key.endswith("_s"):
            return f"{key[:-2].replace('_', '')}{value:g}s"
        return f"{key.replace('_', '')}{value:g}"
    return key + hashlib.sha256(json.dumps(value, sort_keys=True).encode()).hexdigest()[:6]


# --- TOML out: the candidate's file, for ``archsim recommend --write`` and its key -------------------

def file_order(data: dict) -> dict:
    """``data`` in the order its TOML text holds it (and reads back): values first, then arrays of tables."""
    flat = {k: v for k, v in data.items() if not _is_tables(v)}
    return {**flat, **{k: [file_order(row) for row in v] for k, v in data.items() if _is_tables(v)}}


def toml_text(data: dict) -> str:
    """A flat table with arrays of tables (``[[module]]``, ``[[module.group]]``) as TOML text."""
    lines: list[str] = []
    _write_table(data, "", lines)
    return "\n".join(lines).rstrip("\n") + "\n"


def _is_tables(value) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _write_table(data: dict, prefix: str, lines: list[str]) -> None:
    for key, value in data.items():
        if not _is_tables(value):
            lines.append(f"{key} = {_toml_value(value)}")
    for key, value in data.items():
        if _is_tables(value):
            name = f"{prefix}.{key}" if prefix else key
            for row in value:
                lines.append("")
                lines.append(f"[[{name}]]")
                _write_table(row, name, lines)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML for {value!r}")
