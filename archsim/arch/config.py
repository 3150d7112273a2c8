"""Architecture configs: one flat TOML file per architecture in ``archsim.workloads/architectures/``.

Every key is checked against :func:`archsim.schema.architecture_table`: unknown
keys, wrong types and out-of-range values raise
:class:`archsim.errors.ConfigError` naming the file and the dotted key; the
rules that relate keys (modules, op times, the master period) are here.
Units are in the key names.  Defaults and their reasons are in
docs/architectures.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from archsim.algorithms.rls_graph import rls_graph
from archsim import schema
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes
from archsim.errors import ConfigError
from archsim.workloads import ROOT as WORKLOADS

ARCH_DIR = WORKLOADS / "architectures"
ARCHS = ("uniprocessor", "array", "pipeline", "dual-rate", "hierarchy")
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
    """A config by path, or by shipped name (``array_thesis`` -> archsim.workloads/architectures/array_thesis.toml)."""
    path = Path(name_or_path)
    if path.exists():
        return path
    shipped = ARCH_DIR / (name_or_path if name_or_path.endswith(".toml") else f"{name_or_path}.toml")
    if shipped.exists():
        return shipped
    names = ", ".join(sorted(p.stem for p in ARCH_DIR.glob("*.toml")))
    raise ConfigError("CONFIG", name_or_path, f"an existing .toml file or one of: {names}")


def _modules(modules: list, where) -> tuple:
    """``[[module]]`` tables (already schema-checked) as ``((name, ((steps, processors), ...)), ...)``.

    Checked here: module names, each RLS step in exactly one group, modules in data-flow order.
    """
    known = rls_graph(1).names
    seen: list[str] = []
    out = []
    for i, mod in enumerate(modules):
        name = mod.get("name", f"m{i + 1}")
        if not name.isidentifier():
            raise ConfigError(f"module[{i}].name", name, "an identifier (letters, digits, _)", where)
        gout = []
        for j, grp in enumerate(mod["group"]):
            steps = grp["steps"]
            for s in steps:
                if s in seen:
                    raise ConfigError(f"module[{i}].group[{j}].steps", steps, f"each step once (step {s} repeated)", where)
                seen.append(s)
            gout.append((tuple(steps), grp["processors"]))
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
    """Read and validate an architecture config (schema: :func:`archsim.schema.architecture_table`)."""
    path = resolve_path(name_or_path)
    where = str(path)
    raw = schema.read_toml(path)
    if not isinstance(raw.get("arch"), str) or raw["arch"] not in ARCHS:
        # The kind decides which keys are allowed, so it is checked first.
        raise ConfigError("arch", raw.get("arch"), "one of " + ", ".join(ARCHS) + ("" if "arch" in raw else " (required)"),
                          where)
    arch = raw["arch"]
    data = schema.validate(raw, schema.architecture_table(arch), where)
    # robot / n
    if "robot" in data and "joints" in data:
        raise ConfigError("joints", data["joints"], "either robot or joints, not both", where)
    robot = None
    if "joints" in data:
        n = data["joints"]
    else:
        robot = data.get("robot", "puma600")
        from archsim.dynamics.robot import load_robot  # only when a robot is named

        try:
            n = load_robot(robot).n
        except ConfigError as exc:
            raise ConfigError("robot", robot, exc.allowed, where) from None
    period_s = data.get("period_s", 0.000875 if arch == "hierarchy" else 0.016)
    # op times
    explicit = [k for k in ("t_mul_us", "t_add_us", "t_div_us") if k in data]
    if "unit_us" in data and explicit:
        raise ConfigError(explicit[0], data[explicit[0]], "either unit_us or t_mul_us/t_add_us/t_div_us, not both", where)
    if explicit:
        for key in ("t_mul_us", "t_add_us"):
            if key not in data:
                raise ConfigError(key, None, "a time >= 0 us (required with the other t_*_us keys)", where)
        ops = OpTimes(float(data["t_mul_us"]), float(data["t_add_us"]), float(data.get("t_div_us", data["t_mul_us"])))
    else:
        ops = OpTimes.from_unit(float(data.get("unit_us", 25.0)))
    link = Link(float(data["bus_word_us"]), float(data["broadcast_word_us"]))
    if any(not c for c in data["count"]):
        raise ConfigError("count", data["count"], "a list of resource names or dotted prefixes", where)
    opts = {k: data[k] for k in schema.ARCH_SPECIFIC[arch] if k in data and k != "module"}
    if arch == "pipeline":
        opts["modules"] = _modules(data["module"], where) if "module" in data else THESIS_MODULES
    elif arch == "hierarchy":
        ratio = opts["master_period_s"] / period_s
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ConfigError("master_period_s", opts["master_period_s"],
                              f"an integer multiple of period_s = {period_s}", where)
    return ArchConfig(arch, str(data.get("name", path.stem)), str(data.get("source", "")), where, int(n), robot,
                      float(period_s), int(data["samples"]), data["overrun"], float(data["jitter_frac"]),
                      int(data["seed"]), ops, link, tuple(data["count"]), opts, dict(raw))
