"""Which identifiers and controllers the closed loop knows: name -> plug-in (:mod:`archsim.contract`).

Every plug-in comes through the ``archsim.plugins`` entry-point group (:func:`load_entry_points`, run
when this module is first imported): the shipped ones from archsim's own entry point, ``archsim``
(:data:`archsim.algorithms.shipped.PLUGINS`, whose declarations name their compiled code lazily, so
the registry and the parameter table import no numba), then those of installed packages.  One made in
a process (a test's toy identifier, a notebook's controller) is added with :func:`register_identifier`
or :func:`register_controller`.  All run in the compiled loop alike (:mod:`archsim.loop.build`
regenerates the dispatch); a plug-in's code in the compiled loop is its position in its list.
"""

from __future__ import annotations

from dataclasses import replace

from archsim.errors import ConfigError
from archsim.contract import LAG_MODES, Param
from archsim.loop.params import CORE
from archsim.contract import Controller, Identifier

_IDENTIFIERS: dict[str, Identifier] = {}
_CONTROLLERS: dict[str, Controller] = {}
#: The plug-ins archsim ships (they cannot be unregistered: the compiled loop numbers them); filled by
#: :func:`load_entry_points` from the ``archsim`` entry point.
_SHIPPED: set[str] = set()
DEFAULT_IDENTIFIER = "kalman"
DEFAULT_CONTROLLER = "actc"


#: The parameter table, built once per registry state (every config check reads it).
_TABLE: dict[str, Param] = {}
#: Bumped by every change of the registry: the compiled loop (archsim.loop.build) is cached by it.
_STATE = [0]


def state() -> int:
    """A number that changes whenever a plug-in is registered or removed."""
    return _STATE[0]


def _changed() -> None:
    _TABLE.clear()
    _STATE[0] += 1


def register_identifier(plugin: Identifier) -> None:
    """Add an identifier (or replace one of the same name, keeping its code)."""
    _check_params(plugin, "identifier")
    _IDENTIFIERS[plugin.name] = plugin
    _changed()


def register_controller(plugin: Controller) -> None:
    """Add a controller (or replace one of the same name, keeping its code)."""
    _check_params(plugin, "controller")
    _CONTROLLERS[plugin.name] = plugin
    _changed()


def unregister(name: str) -> None:
    """Remove a plug-in added by :func:`register_identifier` or :func:`register_controller` (not a shipped one)."""
    if name in _SHIPPED:
        raise ValueError(f"{name} is shipped; it cannot be removed")
    _IDENTIFIERS.pop(name, None)
    _CONTROLLERS.pop(name, None)
    _changed()


def _check_params(plugin, role: str) -> None:
    prefix = f"{role}.{plugin.name}."
    for p in plugin.params:
        if not p.key.startswith(prefix) or p.attr is not None:
            raise ValueError(f"{plugin.name}: parameter {p.key} must be named {prefix}* and kept in options")


def identifiers() -> list[Identifier]:
    return list(_IDENTIFIERS.values())


def controllers() -> list[Controller]:
    return list(_CONTROLLERS.values())


def identifier(name: str) -> Identifier:
    try:
        return _IDENTIFIERS[name]
    except KeyError:
        raise ConfigError("--identifier", name, "one of " + ", ".join(_IDENTIFIERS)) from None


def controller(name: str) -> Controller:
    try:
        return _CONTROLLERS[name]
    except KeyError:
        raise ConfigError("--controller", name, "one of " + ", ".join(_CONTROLLERS)) from None


def lag_modes() -> tuple[str, ...]:
    """The lag modes the registered identifiers implement: the loop's own (:data:`~archsim.contract.LAG_MODES`,
    in that order), then any other a plug-in's step implements.  The choices of ``--lag-mode``, of a space's
    and of an architecture file's ``lag_mode``."""
    declared = [m for i in _IDENTIFIERS.values() if i.adapts for m in i.lag_modes]
    return tuple(m for m in LAG_MODES if m in declared) + tuple(dict.fromkeys(m for m in declared if m not in LAG_MODES))


def check_lag_mode(mode, where: str = "--lag-mode"):
    """``mode`` if some registered identifier implements it (or None), else a ConfigError naming ``where``."""
    if mode is not None and mode not in lag_modes():
        raise ConfigError(where, mode, "one of " + ", ".join(lag_modes()))
    return mode


def identifier_index(name: str) -> int:
    """The identifier's position in the registry: the index the compiled loop dispatches on."""
    return list(_IDENTIFIERS).index(identifier(name).name)


def controller_index(name: str) -> int:
    """The controller's position in the registry: the index the compiled loop dispatches on."""
    return list(_CONTROLLERS).index(controller(name).name)


def params() -> dict[str, Param]:
    """Every parameter of the loop, by key: the core table and each plug-in's own (a copy; built once)."""
    if not _TABLE:
        _TABLE.update(_build_table())
    return dict(_TABLE)


def _build_table() -> dict[str, Param]:
    table = {p.key: p for p in CORE}
    table["controller"] = Param("controller", "choice", DEFAULT_CONTROLLER, "",
                                "Adaptive computed torque, the thesis's controller (Sect. 5.2).", "--controller",
                                choices=tuple(_CONTROLLERS), attr="controller")
    table["identifier"] = Param("identifier", "choice", DEFAULT_IDENTIFIER, "",
                                "archsim's scaled random-walk Kalman filter (docs/algorithms.md); thesis = "
                                "Sect. 5.1 as written.", "--identifier", choices=tuple(_IDENTIFIERS), attr="identifier")
    lag = table["identifier.lag_mode"]
    table[lag.key] = replace(lag, choices=lag_modes(), allowed_text="one of " + ", ".join(lag_modes()))
    for plugin in identifiers() + controllers():
        for p in plugin.params:
            table[p.key] = p
    return table


def param(key: str) -> Param:
    """One parameter by dotted key; a ConfigError listing the closest keys if there is none."""
    if not _TABLE:
        params()
    if key in _TABLE:
        return _TABLE[key]
    table = _TABLE
    import difflib  # noqa: PLC0415 - only for the error

    close = difflib.get_close_matches(key, table, n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(close)}?" if close else ""
    raise ConfigError("--set", key, f"a parameter key (archsim params lists them){hint}")


#: The entry-point group through which plug-ins are found (docs/algorithms.md, "Adding ..."); archsim's own
#: entry point in it, :data:`SHIPPED_ENTRY`, names the shipped plug-ins (pyproject.toml).
ENTRY_POINTS = "archsim.plugins"
SHIPPED_ENTRY = "archsim"
_SHIPPED_VALUE = "archsim.algorithms.shipped:PLUGINS"


def _register(found) -> list[str]:
    """Register what an entry point names: a plug-in, a list of them, or a function that returns one or a list."""
    if callable(found) and not isinstance(found, (Identifier, Controller)):
        found = found()
    names = []
    for plugin in found if isinstance(found, (list, tuple)) else (found,):
        if isinstance(plugin, Identifier):
            register_identifier(plugin)
        elif isinstance(plugin, Controller):
            register_controller(plugin)
        else:
            raise TypeError(f"{type(plugin).__name__} is not an archsim Identifier or Controller")
        names.append(plugin.name)
    return names


def load_entry_points() -> list[str]:
    """Register the plug-ins of the :data:`ENTRY_POINTS` group; returns their names.

    archsim's own entry point comes first (the shipped plug-ins, numbered in their declared order; an
    install whose metadata predates it loads the same list by name), then the others sorted by package
    and name, so the compiled loop numbers them the same on every machine that has the same packages.
    Each names an :class:`~archsim.contract.Identifier` or :class:`~archsim.contract.Controller`, a list
    of them, or a function that returns one or a list.  Run when this module is first imported, so a
    package's plug-in is known to every command, to the Python API and to every Dask worker (each imports
    archsim) with nothing else to do.  A third-party one that fails to load is reported in one line on
    stderr and left out; the shipped ones failing is an error.
    """
    import sys  # noqa: PLC0415
    from importlib.metadata import EntryPoint, entry_points  # noqa: PLC0415

    found = list(entry_points(group=ENTRY_POINTS))
    own = [ep for ep in found if ep.name == SHIPPED_ENTRY and ep.value == _SHIPPED_VALUE]
    others = sorted((ep for ep in found if ep not in own),
                    key=lambda ep: ((ep.dist.name if ep.dist else ""), ep.name, ep.value))
    shipped = _register((own or [EntryPoint(SHIPPED_ENTRY, _SHIPPED_VALUE, ENTRY_POINTS)])[0].load())
    _SHIPPED.update(shipped)
    names = list(shipped)
    for ep in others:
        try:
            names += _register(ep.load())
        except Exception as exc:  # noqa: BLE001 - a broken third-party plug-in must not stop archsim
            sys.stderr.write(f"archsim: plug-in entry point {ep.name} = {ep.value} left out: "
                             f"{type(exc).__name__}: {exc}\n")
    return names


load_entry_points()
