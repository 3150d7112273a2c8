"""Architecture configs: one flat TOML file per architecture in ``workloads/architectures/``.

``arch`` names the kind (:data:`archsim.arch.kinds.ARCH_KINDS`); every key is
checked against :func:`archsim.arch.kinds.architecture_table` (the common keys
of :data:`archsim.schema.ARCH_COMMON`, then the kind's own): unknown keys,
wrong types and out-of-range values raise :class:`archsim.errors.ConfigError`
naming the file and the dotted key.  The rules that relate common keys (robot
or joints, op times) are here; those of one kind are its ``check``.  Units are
in the key names.  Defaults and their reasons are in docs/architectures.md.
"""

from __future__ import annotations

from pathlib import Path

from archsim import schema
from archsim.arch.interconnect import Link
from archsim.arch.kind import ArchConfig
from archsim.arch.kinds import architecture_table, arch_kind
from archsim.arch.processor import OpTimes
from archsim.errors import ConfigError
from archsim.workloads import ROOT as WORKLOADS

ARCH_DIR = WORKLOADS / "architectures"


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


def load_config(name_or_path: str) -> ArchConfig:
    """Read and validate an architecture config (schema: :func:`archsim.arch.kinds.architecture_table`)."""
    path = resolve_path(name_or_path)
    return config_of(schema.read_toml(path), str(path))


def config_of(raw: dict, where: str) -> ArchConfig:
    """Validate an architecture config given as its table, what :func:`load_config` reads from a file
    (``archsim recommend``'s candidates are built so, never written and read back).  ``where`` names it
    in errors and in the Timing's source; a file the table names by a relative path is ``where``'s folder's."""
    path = Path(where)
    # The kind decides which keys are allowed, so it is checked first.
    kind = arch_kind(raw.get("arch"), where, required="arch" not in raw)
    data = schema.validate(raw, architecture_table(kind.name), where)
    for key in ("robot", "trajectory"):  # a file named in the config: relative to the config's folder
        if key in data:
            data[key] = schema.relative_to(data[key], path)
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
    period_s = data.get("period_s", kind.period_s)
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
    opts = {k: data[k] for k in kind.keys if k in data}
    if kind.check is not None:
        opts = kind.check(opts, period_s, where)
    algorithm = file_algorithm(data, where)
    return ArchConfig(kind, str(data.get("name", path.stem)), str(data.get("source", "")), where, int(n), robot,
                      float(period_s), int(data["samples"]), data["overrun"], float(data["jitter_frac"]),
                      int(data["seed"]), ops, link, tuple(data["count"]), opts, dict(raw), algorithm,
                      data.get("trajectory"))


def file_algorithm(data: dict, where: str):
    """The algorithm a file says it was built for: ``controller`` and ``identifier`` (default: the thesis's,
    actc with its RLS: what an architecture that names none was designed around), ``lag_mode``."""
    from archsim.loop.algorithm import Algorithm  # noqa: PLC0415 - the loop's registry, only when reading a file

    controller = data.get("controller", "actc")
    identifier = data.get("identifier", "thesis" if "controller" not in data else None)
    from archsim.loop.registry import check_lag_mode  # noqa: PLC0415

    try:
        check_lag_mode(data.get("lag_mode"))
        alg = Algorithm(controller, identifier, data.get("lag_mode"))
    except ConfigError as exc:
        key = {"--controller": "controller", "--identifier": "identifier", "--lag-mode": "lag_mode"}.get(exc.key, "controller")
        raise ConfigError(key, data.get(key), exc.allowed, where) from None
    for key in ("identifier", "lag_mode"):  # a key that would do nothing is an error
        if alg.identifier is None and key in data:
            raise ConfigError(key, data[key], f"no value (controller = {controller!r} uses no identifier: the key "
                              "would do nothing)", where)
    return alg
