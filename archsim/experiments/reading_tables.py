"""Two small tables of the reproduction that state its conditions: the thesis RLS's settings, and the
pipeline's lag against its bus cost.

* :func:`rule_settings`: P(0) = alpha I and lambda of the thesis's RLS at each speed the claims run,
  from the rule (:mod:`archsim.algorithms.rls_rule`), and Sect. 2.7's sensitivity case beside them, so
  every table of thesis-RLS results says which P(0) and lambda it was made at.
* :func:`pipeline_lag_by_bus`: the lag N the pipeline's DES derives (:mod:`archsim.arch.pipeline`)
  with free transfers and at the shipped bus cost: the thesis's N = 3 (Sect. 5.3.2) is the shipped
  file's derived lag; with no transfer cost the stages' work alone gives its own N.
"""

from __future__ import annotations

from dataclasses import replace

from archsim.arch import build_plan, load_config, run_plan
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import context


def rule_settings(base: LoopConfig, speeds) -> list[dict]:
    """The rule's alpha, lambda and N_eff at each speed (the thesis's RLS on ``base``'s robot and path: its
    declaration's ``rule``)."""
    rule = registry.identifier("thesis").rule
    out = []
    for speed in speeds:
        cfg = replace(base, speed_m_s=float(speed))
        ctx = context(cfg.robot, cfg.trajectory, cfg.speed_m_s, cfg.timing.period_s)
        out.append({"speed_m_s": float(speed), **rule(cfg, ctx)})
    return out


def pipeline_lag_by_bus(config: str, bus_words_us=(0.0, None), samples: int = 8) -> list[dict]:
    """The pipeline's derived lag, latency and whether it keeps its period, at each bus cost (None: the file's)."""
    out = []
    for bus in bus_words_us:
        cfg = load_config(config)
        shipped = cfg.link.bus_word_us
        if bus is not None:
            cfg = replace(cfg, link=replace(cfg.link, bus_word_us=float(bus)))
        res = run_plan(build_plan(cfg), cfg, samples)
        d = res.to_dict()
        out.append({"config": config, "bus_word_us": cfg.link.bus_word_us, "shipped": bus is None or bus == shipped,
                    "lag_samples": int(d["lag_samples"]), "latency_s": float(d["latency_s"]),
                    "deadline_met": bool(res.deadline_met)})
    return out
