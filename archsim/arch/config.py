"""Architecture configs: one flat TOML file per architecture in ``workloads/architectures/``.

Every key is checked: unknown keys, wrong types and out-of-range values raise
:class:`archsim.errors.ConfigError` naming the file and the dotted key.
Units are in the key names.  Defaults and their reasons are in
docs/architectures.md.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from algorithms.rls_graph import rls_graph
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes
from archsim.errors import ConfigError, check_keys
from workloads import ROOT as WORKLOADS

ARCH_DIR = WORKLOADS / "architectures"
ARCHS = ("uniprocessor", "array", "pipeline", "dual-rate", "hierarchy")
_COMMON = frozenset({
    "arch", "name", "source", "robot", "joints", "period_s", "samples", "overrun", "jitter_frac", "seed",
    "unit_us", "t_mul_us", "t_add_us", "t_div_us", "bus_word_us", "broadcast_word_us", "count",
})
_ARCH_KEYS = {
    "uniprocessor": frozenset({"control_cpu", "controller_theta"}),
    "array": frozenset({"pes", "controller_theta"}),
    "pipeline": frozenset({"handoff", "module"}),
    "dual-rate": frozenset({"variant", "id_pes", "id_every", "model_every", "id_mode"}),
    "hierarchy": frozenset({"master_period_s", "master_work_us", "setpoint_words"}),
}
_MODULE_KEYS = frozenset({"name", "group"})
_GROUP_KEYS = frozenset({"steps", "processors"})

#: Thesis Sect. 5.3.2: step 1 on one processor, step 2 on two concurrently (module 1);
#: steps 3-6 on one, step 7 on two starting with step 5 (module 2).
THESIS_MODULES = (
    ("m1", ((("1",), 1), (("2",), 2))),
    ("m2", ((("3", "4", "5", "6"), 1), (("7i", "7ii", "7iii"), 2))),
)


@dataclass(frozen=True)
class ArchConfig:
    """A validated architecture config (SI units; op times in us)."""

    arch: str
    name: str
    source: str
    where: str
    n: int
    robot: str | None
    period_s: float
    samples: int
    overrun: str
    jitter_frac: float
    seed: int
    ops: OpTimes
    link: Link
    count: tuple[str, ...]
    opts: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)

    def with_unit(self, unit_us: float) -> "ArchConfig":
        """The same config with every processor's op times from one unit (``--unit-us``)."""
        return replace(self, ops=OpTimes.from_unit(unit_us))

    def resolved(self) -> dict:
        """Every setting as used (defaults filled in), for the result record."""
        d = {k: v for k, v in self.raw.items()}
        d.update(arch=self.arch, name=self.name, n=self.n, period_s=self.period_s, samples=self.samples,
                 overrun=self.overrun, jitter_frac=self.jitter_frac, seed=self.seed,
                 t_mul_us=self.ops.t_mul_us, t_add_us=self.ops.t_add_us, t_div_us=self.ops.t_div_us,
                 bus_word_us=self.link.bus_word_us, broadcast_word_us=self.link.broadcast_word_us,
                 file=self.where)
        d.update({k: (list(v) if isinstance(v, tuple) else v) for k, v in self.opts.items() if k != "modules"})
        if "modules" in self.opts:
            d["module"] = [{"name": m, "group": [{"steps": list(s), "processors": q} for s, q in groups]}
                           for m, groups in self.opts["modules"]]
        return d


def resolve_path(name_or_path: str) -> Path:
    """A config by path, or by shipped name (``array_thesis`` -> workloads/architectures/array_thesis.toml)."""
    path = Path(name_or_path)
    if path.exists():
        return path
    shipped = ARCH_DIR / (name_or_path if name_or_path.endswith(".toml") else f"{name_or_path}.toml")
    if shipped.exists():
        return shipped
    names = ", ".join(sorted(p.stem for p in ARCH_DIR.glob("*.toml")))
    raise ConfigError("CONFIG", name_or_path, f"an existing .toml file or one of: {names}")


def _num(d, key, default, where, *, lo=None, lo_open=False, integer=False):
    value = d.get(key, default)
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type:
        raise ConfigError(key, value, "an integer" if integer else "a number", where)
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise ConfigError(key, value, f"a value {'>' if lo_open else '>='} {lo}", where)
    return value


def _choice(d, key, default, allowed, where):
    value = d.get(key, default)
    if value not in allowed:
        raise ConfigError(key, value, "one of " + ", ".join(map(str, allowed)), where)
    return value


def _auto_or_int(d, key, where):
    value = d.get(key, "auto")
    if value == "auto":
        return "auto"
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(key, value, '"auto" or an integer >= 1', where)
    return value


def _modules(value, where) -> tuple:
    if not isinstance(value, list) or not value:
        raise ConfigError("module", value, "a non-empty list of [[module]] tables", where)
    known = rls_graph(1).names
    seen: list[str] = []
    out = []
    for i, mod in enumerate(value):
        if not isinstance(mod, dict):
            raise ConfigError(f"module[{i}]", mod, "a table", where)
        check_keys(mod, _MODULE_KEYS, f"module[{i}]", where)
        name = mod.get("name", f"m{i + 1}")
        if not isinstance(name, str) or not name.isidentifier():
            raise ConfigError(f"module[{i}].name", name, "an identifier (letters, digits, _)", where)
        groups = mod.get("group")
        if not isinstance(groups, list) or not groups:
            raise ConfigError(f"module[{i}].group", groups, "a non-empty list of [[module.group]] tables", where)
        gout = []
        for j, grp in enumerate(groups):
            scope = f"module[{i}].group[{j}]"
            if not isinstance(grp, dict):
                raise ConfigError(scope, grp, "a table", where)
            check_keys(grp, _GROUP_KEYS, scope, where)
            steps = grp.get("steps")
            if not isinstance(steps, list) or not steps or any(s not in known for s in steps):
                raise ConfigError(f"{scope}.steps", steps, "a list of RLS steps from " + ", ".join(known), where)
            for s in steps:
                if s in seen:
                    raise ConfigError(f"{scope}.steps", steps, f"each step once (step {s} repeated)", where)
                seen.append(s)
            q = grp.get("processors", 1)
            if isinstance(q, bool) or not isinstance(q, int) or q < 1:
                raise ConfigError(f"{scope}.processors", q, "an integer >= 1", where)
            gout.append((tuple(steps), q))
        out.append((name, tuple(gout)))
    missing = [s for s in known if s not in seen]
    if missing:
        raise ConfigError("module", "steps " + ", ".join(missing) + " unassigned", "every RLS step in one group", where)
    mod_of = {s: mi for mi, (_, groups) in enumerate(out) for steps, _ in groups for s in steps}
    graph = rls_graph(1)
    for s in known:
        for a in graph.step(s).after:
            if mod_of[a] > mod_of[s]:
                raise ConfigError("module", f"step {s} before step {a}", "modules in data-flow order", where)
    return tuple(out)


def load_config(name_or_path: str) -> ArchConfig:
    """Read and validate an architecture config."""
    path = resolve_path(name_or_path)
    where = str(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", str(exc).splitlines()[0], "valid TOML", where) from None
    if "arch" not in data:
        raise ConfigError("arch", None, "one of " + ", ".join(ARCHS) + " (required)", where)
    arch = data["arch"]
    if arch not in ARCHS:
        raise ConfigError("arch", arch, "one of " + ", ".join(ARCHS), where)
    check_keys(data, _COMMON | _ARCH_KEYS[arch], "", where)
    for key in ("name", "source"):
        if key in data and not isinstance(data[key], str):
            raise ConfigError(key, data[key], "a string", where)
    # robot / n
    if "robot" in data and "joints" in data:
        raise ConfigError("joints", data["joints"], "either robot or joints, not both", where)
    robot = None
    if "joints" in data:
        n = _num(data, "joints", 6, where, lo=1, integer=True)
    else:
        robot = data.get("robot", "puma600")
        if not isinstance(robot, str):
            raise ConfigError("robot", robot, "a robot name", where)
        from archsim.robot import load_robot  # only when a robot is named

        try:
            n = load_robot(robot).n
        except ConfigError as exc:
            raise ConfigError("robot", robot, exc.allowed, where) from None
    default_period = 0.000875 if arch == "hierarchy" else 0.016
    period_s = _num(data, "period_s", default_period, where, lo=0, lo_open=True)
    samples = _num(data, "samples", 100, where, lo=1, integer=True)
    overrun = _choice(data, "overrun", "late", ("late", "skip"), where)
    jitter = _num(data, "jitter_frac", 0.0, where, lo=0)
    seed = _num(data, "seed", 0, where, lo=0, integer=True)
    # op times
    explicit = [k for k in ("t_mul_us", "t_add_us", "t_div_us") if k in data]
    if "unit_us" in data and explicit:
        raise ConfigError(explicit[0], data[explicit[0]], "either unit_us or t_mul_us/t_add_us/t_div_us, not both", where)
    if explicit:
        t_mul = _num(data, "t_mul_us", None, where, lo=0) if "t_mul_us" in data else None
        t_add = _num(data, "t_add_us", None, where, lo=0) if "t_add_us" in data else None
        if t_mul is None or t_add is None:
            missing = "t_mul_us" if t_mul is None else "t_add_us"
            raise ConfigError(missing, None, "a time >= 0 us (required with the other t_*_us keys)", where)
        t_div = _num(data, "t_div_us", t_mul, where, lo=0)
        ops = OpTimes(float(t_mul), float(t_add), float(t_div))
    else:
        unit = _num(data, "unit_us", 25.0, where, lo=0, lo_open=True)
        ops = OpTimes.from_unit(float(unit))
    link = Link(float(_num(data, "bus_word_us", 1.0, where, lo=0)),
                float(_num(data, "broadcast_word_us", 1.0, where, lo=0)))
    count = data.get("count", [])
    if not isinstance(count, list) or any(not isinstance(c, str) or not c for c in count):
        raise ConfigError("count", count, "a list of resource names or dotted prefixes", where)
    opts: dict = {}
    if arch == "uniprocessor":
        opts["control_cpu"] = _choice(data, "control_cpu", "shared", ("shared", "separate"), where)
        opts["controller_theta"] = _choice(data, "controller_theta", "fresh", ("fresh", "newest"), where)
    elif arch == "array":
        opts["pes"] = _num(data, "pes", 6, where, lo=1, integer=True)
        opts["controller_theta"] = _choice(data, "controller_theta", "fresh", ("fresh", "newest"), where)
    elif arch == "pipeline":
        opts["handoff"] = _choice(data, "handoff", "latched", ("latched", "asap"), where)
        opts["modules"] = _modules(data["module"], where) if "module" in data else THESIS_MODULES
    elif arch == "dual-rate":
        opts["variant"] = _choice(data, "variant", "identifier", ("identifier", "model"), where)
        opts["id_pes"] = _num(data, "id_pes", 1, where, lo=1, integer=True)
        opts["id_every"] = _auto_or_int(data, "id_every", where)
        opts["model_every"] = _auto_or_int(data, "model_every", where)
        opts["id_mode"] = _choice(data, "id_mode", "skip", ("skip", "period"), where)
    elif arch == "hierarchy":
        opts["master_period_s"] = _num(data, "master_period_s", 0.028, where, lo=0, lo_open=True)
        opts["master_work_us"] = _num(data, "master_work_us", 20000.0, where, lo=0)
        opts["setpoint_words"] = _num(data, "setpoint_words", 1, where, lo=0, integer=True)
        ratio = opts["master_period_s"] / period_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ConfigError("master_period_s", opts["master_period_s"],
                              f"an integer multiple of period_s = {period_s}", where)
    return ArchConfig(arch, str(data.get("name", path.stem)), str(data.get("source", "")), where, int(n), robot,
                      float(period_s), int(samples), overrun, float(jitter), int(seed), ops, link,
                      tuple(count), opts, dict(data))
