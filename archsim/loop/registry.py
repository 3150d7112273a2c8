"""Which identifiers and controllers the closed loop knows: name -> plug-in (:mod:`archsim.contract`).

The shipped ones are listed here, one line each, from their declarations in
:mod:`archsim.algorithms.shipped` (which name their compiled code lazily, so
the registry and the parameter table import no numba); anything else (a test's
toy identifier, a user's controller) is added with :func:`register_identifier`
or :func:`register_controller` and runs in the compiled loop like them
(:mod:`archsim.loop.build` regenerates the dispatch).  A plug-in's code in the
compiled loop is its position in its list.
"""

from __future__ import annotations

from archsim.algorithms import shipped
from archsim.errors import ConfigError
from archsim.contract import Param
from archsim.loop.params import CORE
from archsim.contract import Controller, Identifier

_IDENTIFIERS: dict[str, Identifier] = {p.name: p for p in (
    shipped.KALMAN,         # the default: scaled random-walk Kalman filter per joint
    shipped.THESIS,         # the thesis's RLS, Sect. 5.1 as written
    shipped.FROZEN,         # no adaptation
    shipped.MODEL_REFERENCE,  # output error, Sect. 4.3.1 (Landau 1976)
    shipped.KALMAN_SHARED,  # one shared covariance for all joints: the RLS's cost
    shipped.KALMAN_SPLIT,   # the arm/wrist decomposition of Sect. 4.1.4
)}
_CONTROLLERS: dict[str, Controller] = {p.name: p for p in (
    shipped.ACTC,           # adaptive computed torque (Sect. 5.2)
    shipped.ACTC_PREDICT,   # ACTC on the state predicted at the instant its torque acts
    shipped.CT,             # computed torque with the fixed nominal model
    shipped.PID,
    shipped.PID_GRAVITY,
    shipped.ACTC_SPLIT,     # the ACTC law per joint group, on the arm/wrist decomposition (Sect. 4.1.4)
)}
#: The plug-ins archsim ships (they cannot be unregistered: the compiled loop numbers them).
_SHIPPED = frozenset(_IDENTIFIERS) | frozenset(_CONTROLLERS)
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


def _check_params(plugin, kind: str) -> None:
    prefix = f"{kind}.{plugin.name}."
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


def identifier_code(name: str) -> int:
    return list(_IDENTIFIERS).index(identifier(name).name)


def controller_code(name: str) -> int:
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


#: The entry-point group through which installed packages add plug-ins (docs/algorithms.md, "Adding ...").
ENTRY_POINTS = "archsim.plugins"


def load_entry_points() -> list[str]:
    """Register the plug-ins installed packages declare in the :data:`ENTRY_POINTS` group; returns their names.

    Each entry point names an :class:`~archsim.contract.Identifier` or :class:`~archsim.contract.Controller`,
    a list of them, or a function that returns one or a list.  Run when this module is first imported, so a
    package's plug-in is known to every command, to the Python API and to every Dask worker (each imports
    archsim) with nothing else to do.  One that fails to load is reported in one line on stderr and left out.
    """
    import sys  # noqa: PLC0415
    from importlib.metadata import entry_points  # noqa: PLC0415

    names = []
    for ep in entry_points(group=ENTRY_POINTS):
        try:
            found = ep.load()
            if callable(found) and not isinstance(found, (Identifier, Controller)):
                found = found()
            for plugin in found if isinstance(found, (list, tuple)) else (found,):
                if isinstance(plugin, Identifier):
                    register_identifier(plugin)
                elif isinstance(plugin, Controller):
                    register_controller(plugin)
                else:
                    raise TypeError(f"{type(plugin).__name__} is not an archsim Identifier or Controller")
                names.append(plugin.name)
        except Exception as exc:  # noqa: BLE001 - a broken third-party plug-in must not stop archsim
            sys.stderr.write(f"archsim: plug-in entry point {ep.name} = {ep.value} left out: "
                             f"{type(exc).__name__}: {exc}\n")
    return names


load_entry_points()
