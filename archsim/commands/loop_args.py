"""The closed loop's parameters on the command line, all from the one table (:mod:`archsim.loop.params`).

Every parameter has its flag (``--payload-kg``) on ``run``, ``compare`` and
``sweep``, and any parameter can be given as ``--set KEY=VALUE``
(``--set identifier.kalman.q_factor=10``), desmod style; ``sweep`` takes
value lists (``a:b:step`` or a comma list) for both.  Not a subcommand.
"""

from __future__ import annotations

from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.contract import Param


def add_robot_argument(parser) -> None:
    """``--robot`` alone, for a command without the loop's other parameters (``schedule``): as the table's."""
    p = registry.param("robot")
    parser.add_argument(p.flag, dest=dest(p.key), default=None, metavar="NAME|FILE", help=_help(p, False))


def robot_from_args(args) -> str | None:
    """The ``--robot`` given (checked: it loads), or None."""
    text = getattr(args, dest("robot"), None)
    if text is not None:
        from archsim.dynamics.robot import load_robot

        load_robot(text)
    return text


def dest(key: str) -> str:
    return "param__" + key.replace(".", "__")


def _help(p: Param, values: bool) -> str:
    default = p.default_shown
    unit = f" {p.unit}" if p.unit and p.default is not None and p.value_type in ("float", "int") else ""
    what = f"{p.allowed}" + (" (values: a:b, a:b:step or a comma list)" if values and p.sweepable else "")
    return f"{p.key}: {what}; default {default}{unit}"


def add_loop_arguments(parser, skip: tuple[str, ...] = (), values: bool = False) -> None:
    """A flag per parameter (except ``skip``), and ``--set KEY=VALUE`` (repeatable)."""
    g = parser.add_argument_group("closed loop (every key, its default and reason: docs/parameters.md)")
    for p in registry.params().values():
        if p.key in skip:
            continue
        g.add_argument(p.flag, *p.aliases, dest=dest(p.key), default=None,
                       metavar="VALUES" if values and p.sweepable else p.value_type.upper(), help=_help(p, values))
    g.add_argument("--algorithm", default=None, metavar="NAME",
                   help="controller[/identifier], e.g. actc/thesis, ct, pid (= --controller and --identifier); with "
                        "an architecture, the algorithm mapped onto it instead of the one its file names")
    g.add_argument("--set", dest="set_values", action="append", default=[], metavar="KEY=VALUE",
                   help="any parameter by its dotted key (repeatable), e.g. --set plant.payload_kg=2"
                        + ("; sweeps take value lists: --set plant.payload_kg=0:5:1" if values else ""))


def given(args, skip: tuple[str, ...] = ()) -> dict[str, tuple[str, str]]:
    """``{key: (where, text)}`` of the parameters given on the command line, by flag or ``--set``."""
    out: dict[str, tuple[str, str]] = {}
    table = registry.params()
    for p in table.values():
        text = getattr(args, dest(p.key), None)
        if text is not None:
            out[p.key] = (p.flag, text)
    for item in getattr(args, "set_values", []) or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError("--set", item, "KEY=VALUE with a parameter key (docs/parameters.md)")
        p = registry.param(key)
        if key in skip:
            raise ConfigError("--set", item, f"a key this command does not fix otherwise ({key} comes from elsewhere here)")
        if key in out:
            raise ConfigError("--set", item, f"a key not also given as {out[key][0]}")
        out[key] = ("--set " + key, text)
    return out


def check_idle(configs, texts: dict[str, tuple[str, str]]) -> None:
    """A parameter given (``texts``: :func:`given`) that changes nothing in every one of ``configs`` is an
    error saying why (:meth:`archsim.loop.config.LoopConfig.idle`); one that matters in some is kept (a
    sweep across controllers: docs/validation.md)."""
    idle, seen = None, set()
    for cfg in configs:
        what = (cfg.controller, cfg.identifier, cfg.timing.id_every, cfg.noise_rad == 0, cfg.timing.control_delay_s == 0)
        if what in seen:
            continue
        seen.add(what)
        here = cfg.idle(texts if idle is None else idle)
        idle = here if idle is None else {k: idle[k] for k in idle if k in here}
        if not idle:
            return
    for key, why in (idle or {}).items():
        where, text = texts[key]
        raise ConfigError(where, text, f"no value ({why}: the flag would do nothing)")


def values_from_args(args, skip: tuple[str, ...] = ()) -> dict:
    """The given parameters parsed and checked: ``{key: value}`` (``--algorithm`` as its controller and identifier)."""
    values = {key: registry.param(key).parse(text, where) for key, (where, text) in given(args, skip).items()}
    return {**values, **algorithm_values(args, values)}


def algorithm_values(args, values: dict) -> dict:
    """``--algorithm CONTROLLER[/IDENTIFIER]`` as loop parameters; given with --controller/--identifier it is an error."""
    text = getattr(args, "algorithm", None)
    if text is None:
        return {}
    from archsim.loop.algorithm import Algorithm

    clash = [k for k in ("controller", "identifier") if k in values]
    if clash:
        raise ConfigError("--algorithm", text, f"either --algorithm or --{clash[0]}, not both")
    alg = Algorithm.parse(text, values.get("identifier.lag_mode"))
    out = {"controller": alg.controller}
    if alg.identifier is not None:
        out["identifier"] = alg.identifier
    return out


def robot_note(df) -> str:
    """``archsim: robot NAME (n joints), trajectory T``: what a table's runs simulated (every distinct pair)."""
    from archsim.dynamics.robot import load_robot

    pairs = []
    for robot, trajectory in zip(df["robot"], df["trajectory"] if "trajectory" in df else [None] * len(df)):
        text = f"{robot} ({load_robot(robot).n} joints), trajectory {trajectory}"
        if text not in pairs:
            pairs.append(text)
    return "archsim: robot " + "; ".join(pairs) + "\n"
