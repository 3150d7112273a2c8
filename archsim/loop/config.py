"""One closed-loop run's configuration: the values of the parameter table (:mod:`archsim.loop.params`).

The loop's own parameters are fields (their defaults come from the table);
the Timing is the seam with the architecture models; an identifier's or
controller's own parameters (``identifier.kalman.q_factor``) are ``options``.
Any of them is read with :meth:`LoopConfig.get` and set with
:meth:`LoopConfig.set` by its dotted key.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.params import CORE
from archsim.loop.timing import Timing

_DEFAULT = {p.key: p.default for p in CORE}

#: The loop's own keys that only the identifier reads: a controller without one ignores them.
IDENTIFIER_KEYS = ("identifier", "identifier.lag_mode", "identifier.input", "timing.lag_samples",
                   "timing.id_every", "timing.id_mode")

#: The identifier's safeguards, which act only under encoder noise (docs/algorithms.md, "Safeguards").
SAFEGUARD_KEYS = ("identifier.kalman.gate_chi2", "identifier.kalman.box_sigmas", "identifier.kalman.cap_factor")
#: The ACTC law's guard (docs/algorithms.md, "The law's guard"): under noise only, for a law that has it.
LAW_GUARD_KEY = "law.guard_factor"

#: Most RK4 sub-steps per sample (docs/plant.md, "The step"): RK4's error falls as h^4, below the round-off
#: a run accumulates from about 100 steps per 16 ms sample on; 1024 leaves a factor of 10 past that for
#: checks against a finer reference, and bounds a run's cost at 256 times the default step's.
MAX_SUBSTEPS = 1024


@dataclass(frozen=True)
class LoopConfig:
    """Everything one closed-loop run depends on (keys, defaults and reasons: docs/parameters.md)."""

    robot: str = _DEFAULT["robot"]
    trajectory: str | None = _DEFAULT["trajectory"]   # None: the robot's own (resolved_trajectory)
    speed_m_s: float | None = _DEFAULT["speed_m_s"]
    controller: str = registry.DEFAULT_CONTROLLER
    identifier: str = registry.DEFAULT_IDENTIFIER
    timing: Timing = field(default_factory=Timing)
    payload_kg: float = _DEFAULT["plant.payload_kg"]
    model_scale: float = _DEFAULT["model.scale"]
    friction_nms_rad: float = _DEFAULT["plant.friction_nms_rad"]
    noise_rad: float = _DEFAULT["plant.noise_rad"]
    velocity_estimator: str = _DEFAULT["sensor.velocity_estimator"]
    seed: int = _DEFAULT["seed"]
    omega_rad_s: float = _DEFAULT["servo.omega_rad_s"]
    substep_s: float = _DEFAULT["plant.substep_s"]
    id_input: str = _DEFAULT["identifier.input"]
    lag_mode: str | None = _DEFAULT["identifier.lag_mode"]   # None: the identifier's own default
    options: tuple[tuple[str, object], ...] = ()   # (key, value) of plug-in parameters, sorted by key

    def get(self, key: str):
        """The value of any parameter by dotted key (its default if not set)."""
        p = registry.param(key)
        if p.attr is None:
            return dict(self.options).get(key, p.default)
        if p.attr.startswith("timing."):
            return getattr(self.timing, p.attr.split(".", 1)[1])
        return getattr(self, p.attr)

    def set(self, key: str, value) -> "LoopConfig":
        """This config with one parameter changed (checked by :meth:`validate`)."""
        return self.with_values({key: value})

    def with_values(self, values: dict) -> "LoopConfig":
        """This config with several parameters changed, by dotted key."""
        fields, timing, options = {}, {}, dict(self.options)
        for key, value in values.items():
            p = registry.param(key)
            if p.attr is None:
                options[key] = value
            elif p.attr.startswith("timing."):
                name = p.attr.split(".", 1)[1]
                timing[name] = value
                if name == "lag_samples":
                    timing["lag_per_sample"] = ()   # a lag given by hand replaces a schedule's pattern
            else:
                fields[p.attr] = value
        if timing:
            fields["timing"] = replace(self.timing, **timing)
        return replace(self, **fields, options=tuple(sorted(options.items())))

    def validate(self) -> None:
        """Every value against the table; a ConfigError naming the flag, the value and what is allowed."""
        if not isinstance(self.timing, Timing):
            raise ConfigError("timing", self.timing, "an archsim.loop.timing.Timing")
        table = registry.params()
        for key, value in self.options:
            if key not in table:
                registry.param(key)  # raises, with the closest keys
            if table[key].attr is not None:
                raise ConfigError("options", key, "a plug-in parameter (set the loop's own with its field)")
        for p in table.values():
            if p.attr is None or not p.attr.startswith("timing."):  # the Timing checks its own fields
                p.check(self.get(p.key))
        self.check_step()
        self.resolved_lag_mode()

    def check_step(self) -> None:
        """The RK4 step against T: not longer (the default 4 ms means "or T if shorter"), at most
        :data:`MAX_SUBSTEPS` per sample."""
        period, step = self.timing.period_s, self.substep_s
        if step > period and step != _DEFAULT["plant.substep_s"]:
            raise ConfigError("--substep-s", step, f"a step <= the sample period T = {period:g} s (the plant is "
                              "integrated in steps of T at most: docs/plant.md, The step)")
        if period / step > MAX_SUBSTEPS * (1 + 1e-9):
            if step == _DEFAULT["plant.substep_s"]:  # the step was not asked for: the period is what is too long
                raise ConfigError("--period-s", period, f"a period of at most {MAX_SUBSTEPS} steps of the default "
                                  f"{step:g} s RK4 step ({MAX_SUBSTEPS * step:g} s), or a coarser --substep-s")
            raise ConfigError("--substep-s", step, f"a step >= T / {MAX_SUBSTEPS} = {period / MAX_SUBSTEPS:.3g} s "
                              f"(at most {MAX_SUBSTEPS} RK4 steps per sample; a finer one buys no accuracy: "
                              "docs/plant.md, The step)")

    def idle(self, keys) -> dict[str, str]:
        """Of the parameter ``keys`` given, those that change nothing in this run, each with why.

        Given by hand, such a key is an error (docs/validation.md, "A flag that does nothing"): a plug-in's
        option when another plug-in runs, the identifier's keys under a controller without one, the reading
        of a reduced-rate identifier that updates every sample, ``model_every`` and ``model_age`` for a controller
        that keeps no model terms, the identifier's input without a delay (applied = computed), the seed, the
        identifier's safeguards and the law's guard without noise, the law's guard for a law without one.  The velocity estimator is never idle: noise-free it still
        estimates the velocity from the positions (docs/algorithms.md, "Velocity estimator").
        """
        ctrl = registry.controller(self.controller)
        ident = self.identifier if ctrl.uses_identifier else None
        owners = {p.key: ("--identifier", i.name) for i in registry.identifiers() for p in i.params}
        owners.update({p.key: ("--controller", c.name) for c in registry.controllers() for p in c.params})
        none = f"--controller {self.controller} uses no identifier"
        out = {}
        for key in keys:
            why = None
            if key in owners:
                flag, name = owners[key]
                used = self.controller if flag == "--controller" else ident
                if name != used:
                    why = f"it is an option of {flag} {name}, " + (f"and this run's is {used}" if used else "and " + none)
            elif key in IDENTIFIER_KEYS and ident is None:
                why = none
            elif key in IDENTIFIER_KEYS and key != "identifier" and not registry.identifier(ident).adapts:
                why = f"--identifier {ident} does not adapt (Theta stays its value at q_0)"
            elif key == "timing.id_mode" and self.timing.id_every == 1:
                why = "the identifier updates every sample (--id-every 1), where both readings are one"
            elif key in ("timing.model_every", "timing.model_age") and not ctrl.refreshes_model:
                why = f"--controller {self.controller} keeps no model terms to refresh"
            elif key == "identifier.input" and self.timing.control_delay_s == 0:
                why = "without a control delay the torque that acted over an interval is the one computed"
            elif key == "seed" and self.noise_rad == 0:
                why = "it seeds the encoder noise, and --noise-rad is 0"
            if why is None and key in SAFEGUARD_KEYS and self.noise_rad == 0:
                why = "the identifier's safeguards act only under encoder noise, and --noise-rad is 0"
            if why is None and key == LAW_GUARD_KEY:
                if not ctrl.guards_law:
                    why = f"--controller {self.controller} has no law guard (actc and actc-predict have)"
                elif self.noise_rad == 0:
                    why = "the law's guard acts only under encoder noise, and --noise-rad is 0"
            if why:
                out[key] = why
        return out

    def resolved_lag_mode(self) -> str | None:
        """The lag mode the run uses: :func:`archsim.loop.algorithm.lag_mode_of` (the one given, else its
        identifier's default; None without an identifier)."""
        from archsim.loop.algorithm import lag_mode_of  # noqa: PLC0415 - the algorithm's graphs: not for --help

        return lag_mode_of(self.controller, self.identifier, self.lag_mode)

    def resolved_trajectory(self) -> str:
        """The trajectory the run uses: the one given, else the robot's own (its file's, else ``default``: docs/trajectory.md)."""
        if self.trajectory is not None:
            return self.trajectory
        from archsim.dynamics.robot import load_robot
        from archsim.dynamics.trajectory import own_trajectory

        return own_trajectory(load_robot(self.robot))

    def active_options(self) -> dict:
        """The options of this run's controller and identifier (defaults filled in), and any other set."""
        uses_identifier = registry.controller(self.controller).uses_identifier
        own = list(registry.controller(self.controller).params)
        if uses_identifier:
            own += list(registry.identifier(self.identifier).params)
        out = {p.key: p.default for p in own}
        out.update(dict(self.options))
        return dict(sorted(out.items()))

    def to_dict(self) -> dict:
        # Every field but timing and options (both replaced below) is a scalar or a string: a shallow
        # copy is what asdict's deep one gives, at a fifth of the cost (it is made for every run's row).
        d = {f.name: getattr(self, f.name) for f in _FIELDS}
        d["timing"] = self.timing.to_dict()
        d["options"] = self.active_options()
        d["lag_mode"] = self.resolved_lag_mode()  # as run: the default spelt out, so both spellings are one key
        d["trajectory"] = self.resolved_trajectory()  # likewise
        return d


#: LoopConfig's fields, in order (:meth:`LoopConfig.to_dict`).
_FIELDS = fields(LoopConfig)
