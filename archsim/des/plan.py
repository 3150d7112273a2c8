"""A compiled architecture: resources, and stages of tasks instantiated every sample.

What :class:`archsim.des.simulation.Simulation` runs (the model is described in
that module's docstring and docs/architectures.md, "The simulation"); each
kind's ``build`` makes one from its config.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: What a task does on its resources (:attr:`Task.activity`, the trace's ``activity`` column).
ACTIVITIES = ("compute", "broadcast", "transfer")
#: What a resource is (:attr:`Plan.resources`).
RESOURCE_TYPES = ("cpu", "pe", "cu", "bus")
POLICIES = ("late", "skip")


@dataclass(frozen=True)
class Task:
    """One piece of work of a stage's per-sample job.

    Attributes
    ----------
    name : str
        Unique within its stage (``"step2.pe3"``).
    resources : tuple of str
        Acquired in this order and held for the whole duration; the first is
        the processor it runs on (a transfer holds its sender and the bus).
    duration_us : float
        Nominal duration.
    activity : {"compute", "broadcast", "transfer"}
        What it does: compute on its processor, or move data over the bus.
    after : tuple of str
        Tasks of the same job that must finish first.
    waits : tuple of (str, int)
        ``(datum, offset)``: the newest version <= k + offset must be ready.
    provides, latches : tuple of str
        Data this task delivers / reads at its start (see module docstring).
    release_s : float or None
        Earliest start, seconds after the sample instant; None = the stage's.
    step : str
        The task-graph step it computes (``"2"``, ``"invert"``), for reports.
    """

    name: str
    resources: tuple[str, ...]
    duration_us: float
    activity: str = "compute"
    after: tuple[str, ...] = ()
    waits: tuple[tuple[str, int], ...] = ()
    provides: tuple[str, ...] = ()
    latches: tuple[str, ...] = ()
    release_s: float | None = None
    step: str = ""

    def __post_init__(self):
        if self.activity not in ACTIVITIES:
            raise ValueError(f"task {self.name}: activity {self.activity!r} not in {ACTIVITIES}")
        if not self.resources:
            raise ValueError(f"task {self.name}: no resource")
        if self.duration_us < 0:
            raise ValueError(f"task {self.name}: negative duration")


@dataclass(frozen=True)
class Stage:
    """A group of tasks instantiated every ``every`` samples, released at ``k T + release_s``."""

    name: str
    tasks: tuple[Task, ...]
    release_s: float = 0.0
    every: int = 1
    skippable: bool = True
    deadline: bool = True
    relay: bool = False  # moves data between stages: a task whose input was skipped is dropped

    def __post_init__(self):
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"stage {self.name}: duplicate task names")
        for t in self.tasks:
            for a in t.after:
                if a not in names:
                    raise ValueError(f"stage {self.name}: task {t.name} after unknown {a}")


@dataclass(frozen=True)
class Plan:
    """A compiled architecture: resources, stages and what the Timing is read from.

    Attributes
    ----------
    resources : dict
        Resource name -> its type (cpu, pe, cu, bus), in display order.
    output_stage, output_tasks :
        The torque is out when these tasks of the stage's job have finished
        (per-sample latency and control delay).
    lag_stage, lag_datum :
        The controller's latch of Theta: N_k = k - version latched.
    id_lag : tuple of (stage, datum)
        Latches of the identifier's own Theta / P (steps 1-2), reported.
    model_latch : (stage, datum), optional
        The servo's latch of model terms computed on another processor (dual rate): the
        Timing's ``model_age`` is read from it.
    """

    name: str
    period_s: float
    resources: dict[str, str]
    stages: tuple[Stage, ...]
    output_stage: str
    output_tasks: tuple[str, ...]
    lag_stage: str | None = None
    lag_datum: str | None = None
    id_lag: tuple[tuple[str, str], ...] = ()
    model_latch: tuple[str, str] | None = None
    counted: tuple[str, ...] = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        for r, resource_type in self.resources.items():
            if resource_type not in RESOURCE_TYPES:
                raise ValueError(f"resource {r}: type {resource_type!r}")
        for st in self.stages:
            for t in st.tasks:
                for r in t.resources:
                    if r not in self.resources:
                        raise ValueError(f"task {st.name}.{t.name} uses unknown resource {r}")
