"""An algorithm: what the closed loop computes each sample, and so what an architecture must schedule.

An :class:`Algorithm` is a controller plus, for an adaptive one, an identifier
and its lag handling.  Its task graphs (the plug-ins' ``graph``, op counts
derived from n) are what the architecture models schedule (:mod:`archsim.arch`),
and its plug-ins' compiled steps are what the loop then runs: one job, one
algorithm (docs/architectures.md, "Algorithm and architecture").

Names: ``actc/kalman``, ``actc/thesis``, ``actc/frozen``, ``ct``, ``pid``,
``pid-gravity`` (``CONTROLLER[/IDENTIFIER]``); the lag mode is
``--lag-mode`` (default: the identifier's own).
"""

from __future__ import annotations

from dataclasses import dataclass

from archsim.algorithms.control_graph import GUARD_STEP, with_guard
from archsim.algorithms.estimator_graph import ESTIMATORS, with_estimator
from archsim.errors import ConfigError
from archsim.loop import registry


@dataclass(frozen=True)
class Algorithm:
    controller: str
    identifier: str | None = None   # None for a controller that identifies nothing
    lag_mode: str | None = None     # resolved: the identifier's own default if not given
    velocity_estimator: str = "difference"  # sensor.velocity_estimator: its step leads the law's graph
    law_guard: bool = False         # the ACTC law's guard acts (law.guard_factor > 0 under noise): a model step

    def __post_init__(self):
        if self.velocity_estimator not in ESTIMATORS:
            raise ConfigError("--velocity-estimator", self.velocity_estimator, "one of " + ", ".join(ESTIMATORS))
        ctrl = registry.controller(self.controller)
        if not ctrl.guards_law:
            object.__setattr__(self, "law_guard", False)
        if not ctrl.uses_identifier:
            object.__setattr__(self, "identifier", None)
            object.__setattr__(self, "lag_mode", None)
            return
        ident = registry.identifier(self.identifier or registry.DEFAULT_IDENTIFIER)
        object.__setattr__(self, "identifier", ident.name)
        object.__setattr__(self, "lag_mode", lag_mode_of(self.controller, ident.name, self.lag_mode or None))

    @property
    def name(self) -> str:
        """``actc/kalman`` or ``ct``: the algorithm's name on the command line and in tables."""
        return self.controller if self.identifier is None else f"{self.controller}/{self.identifier}"

    @property
    def label(self) -> str:
        """The name with the lag mode: ``actc/kalman (compensated)``."""
        label = self.name if self.lag_mode is None else f"{self.name} ({self.lag_mode})"
        if self.velocity_estimator != "difference":
            label = f"{label} [{self.velocity_estimator} velocity]"
        return f"{label} [law guard]" if self.law_guard else label

    @classmethod
    def parse(cls, text: str, lag_mode: str | None = None, where: str = "--algorithm") -> "Algorithm":
        """``CONTROLLER[/IDENTIFIER]`` -> Algorithm; a ConfigError naming ``where`` otherwise."""
        controller, _, identifier = str(text).partition("/")
        names = ", ".join(known_names())
        known = {c.name: c for c in registry.controllers()}
        if identifier and controller in known and not known[controller].uses_identifier:
            raise ConfigError(where, text, f"{controller} alone ({controller} uses no identifier) or one of {names}")
        try:
            return cls(controller, identifier or None, lag_mode)
        except ConfigError as exc:
            if exc.key == "--lag-mode":
                raise
            raise ConfigError(where, text, f"one of {names}") from None

    @classmethod
    def of(cls, cfg) -> "Algorithm":
        """The algorithm a :class:`~archsim.loop.config.LoopConfig` runs."""
        return cls(cfg.controller, cfg.identifier, cfg.lag_mode, cfg.velocity_estimator, law_guard_acts(cfg))

    def loop_values(self) -> dict:
        """The loop parameters that make a LoopConfig run this algorithm."""
        out = {"controller": self.controller}
        if self.identifier is not None:
            out.update({"identifier": self.identifier, "identifier.lag_mode": self.lag_mode})
        if self.velocity_estimator != "difference":
            out["sensor.velocity_estimator"] = self.velocity_estimator
        return out

    def identifier_graph(self, n: int):
        """The identifier's task graph (None without one); a ConfigError if it has none to schedule."""
        if self.identifier is None:
            return None
        ident = registry.identifier(self.identifier)
        if ident.graph is None:
            return None
        return ident.graph(n, self.lag_mode)

    def control_graph(self, n: int):
        ctrl = registry.controller(self.controller)
        if ctrl.graph is None:
            raise ConfigError("--algorithm", self.name, "an algorithm with a task graph (its controller has none)")
        g = with_estimator(ctrl.graph(n), self.velocity_estimator)
        return with_guard(g) if self.law_guard else g

    @property
    def model_steps(self) -> tuple[str, ...]:
        steps = registry.controller(self.controller).model_steps
        return steps + (GUARD_STEP,) if self.law_guard else steps

    @property
    def reads_theta(self) -> bool:
        """Whether the control law reads an identified Theta (ACTC) rather than a fixed model."""
        return registry.controller(self.controller).uses_identifier

    def graph_names(self) -> list[str]:
        """What the DES schedules for it: ``["identifier", "control"]`` or ``["control"]``."""
        has_identifier = self.identifier is not None and registry.identifier(self.identifier).graph is not None
        return (["identifier"] if has_identifier else []) + ["control"]


def lag_mode_of(controller: str, identifier: str | None, lag_mode: str | None) -> str | None:
    """The lag mode a run uses, the one rule: ``lag_mode`` if given (one of the identifier's ``lag_modes``,
    else a ConfigError), else the identifier's own default, its ``lag_modes[0]``; None for a controller that
    identifies nothing.  ``identifier`` None: the default identifier."""
    if not registry.controller(controller).uses_identifier:
        return None
    ident = registry.identifier(identifier or registry.DEFAULT_IDENTIFIER)
    if lag_mode is None:
        return ident.lag_modes[0]
    if lag_mode not in ident.lag_modes:
        raise ConfigError("--lag-mode", lag_mode, f"one of {', '.join(ident.lag_modes)} for --identifier {ident.name}")
    return lag_mode


def law_guard_acts(cfg) -> bool:
    """Whether a run's law guard acts: ``law.guard_factor`` > 0 under encoder noise (for a law that has it)."""
    return bool(cfg.noise_rad > 0 and cfg.get("law.guard_factor") > 0
                and registry.controller(cfg.controller).guards_law)


def known_names() -> list[str]:
    out = []
    for ctrl in registry.controllers():
        if ctrl.uses_identifier:
            out += [f"{ctrl.name}/{i.name}" for i in registry.identifiers()]
        else:
            out.append(ctrl.name)
    return out
