"""Architecture models: SimPy schedules of the identifier and controller, and the Timing they produce.

>>> timing, result = timing_for("workloads/architectures/array_thesis.toml")   # doctest: +SKIP

``load_config`` reads a TOML file of ``workloads/architectures/``;
``build_plan`` compiles it into resources and per-sample tasks (its kind's
``build``, :mod:`archsim.arch.kinds`); ``schedule`` runs the DES and returns a
:class:`ScheduleResult`.
"""

from __future__ import annotations

import time

from archsim.arch.config import load_config
from archsim.des.plan import Plan
from archsim.des.simulation import Simulation
from archsim.arch.kind import ArchConfig
from archsim.des.result import ScheduleResult
from archsim.errors import ConfigError
from archsim.schema import MAX_DES_SAMPLES
from archsim.loop.timing import Timing

__all__ = ["ArchConfig", "Plan", "ScheduleResult", "build_plan", "keep_up", "load_config", "schedule", "timing_for"]


def build_plan(cfg: ArchConfig) -> Plan:
    """Compile a config into a :class:`Plan` (resources + stages of tasks): its kind's ``build``."""
    return cfg.kind.build(cfg)


def run_plan(plan: Plan, cfg: ArchConfig, samples: int, cached: bool = False) -> ScheduleResult:
    """Run the DES of a compiled plan; ``cached``: the schedule of the same content if one was made
    (:mod:`archsim.des.cache`: in this process or on disk)."""
    t0 = time.perf_counter()
    if cached:
        from archsim.des.cache import simulate_cached

        raw = simulate_cached(plan, samples, cfg.overrun, cfg.jitter_frac, cfg.seed)
    else:
        raw = Simulation(plan, samples, cfg.overrun, cfg.jitter_frac, cfg.seed).run()
    source = f"{cfg.where} ({plan.name}, unit {cfg.ops.t_mul_us + cfg.ops.t_add_us:g} us)"
    res = ScheduleResult.from_raw(plan, raw, samples, cfg.overrun, cfg.resolved(), source)
    res.scheduled = scheduled_graphs(plan, cfg)
    res.wall_s = time.perf_counter() - t0
    return res


def scheduled_graphs(plan: Plan, cfg: ArchConfig) -> dict[str, list[str]]:
    """The algorithm's task graphs the plan schedules, and which of their steps: ``{"identifier": [...], ...}``.

    Read from the plan's tasks (their ``step``; a task may also stand for a whole
    graph, named by it, as a joint processor's PID cycle does).
    """
    steps = {t.step for st in plan.stages for t in st.tasks}
    alg = cfg.algorithm
    graphs = (("identifier", alg.identifier_graph(cfg.n)), ("control", alg.control_graph(cfg.n)))
    out = {}
    for role, g in graphs:
        if g is None:
            continue
        if g.name in steps:
            out[role] = list(g.names)
        elif any(name in steps for name in g.names):
            out[role] = [name for name in g.names if name in steps]
    return out


def schedule(cfg: ArchConfig | str, samples: int | None = None, unit_us: float | None = None) -> ScheduleResult:
    """Schedule ``samples`` samples (default: the config's ``samples``, 100) of an architecture."""
    if isinstance(cfg, str):
        cfg = load_config(cfg)
    if unit_us is not None:
        cfg = cfg.with_unit(unit_us)
    k = cfg.samples if samples is None else samples
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_DES_SAMPLES:
        raise ConfigError("--samples", k, f"an integer in 1..{MAX_DES_SAMPLES}")
    return run_plan(build_plan(cfg), cfg, k)


def keep_up(cfg: ArchConfig, plan: Plan | None = None):
    """Whether the machine keeps up (:mod:`archsim.des.keepup`, the one rule) and the schedule it was read from.

    Schedules :data:`archsim.des.keepup.RULE_SAMPLES` samples whatever the caller schedules (from the
    schedule cache when it has them).  Returns ``(KeepUp, ScheduleResult)``.
    """
    from archsim.des.keepup import RULE_SAMPLES, judge

    res = run_plan(plan if plan is not None else build_plan(cfg), cfg, RULE_SAMPLES, cached=True)
    return judge(res, cfg.jitter_frac), res


def timing_for(config_path: str, samples: int = 100, unit_us: float | None = None) -> tuple[Timing, ScheduleResult]:
    """The Timing an architecture config produces, and the schedule it came from.

    Parameters
    ----------
    config_path : str
        A TOML file (or the stem of one in ``workloads/architectures/``).
    samples : int
        Samples to schedule (K).
    unit_us : float, optional
        Override every processor's op times with one unit of computation.
    """
    result = schedule(config_path, samples, unit_us)
    return result.timing(), result
