"""The controllers' declared windows: where each works over the grids its declaration gives.

Where the thesis finds a setting only by "trial and error" (Sect. 3.11-3.12: the initial guess of the
decentralized self-tuners, CAPC's Q and R, ALC's R and P(0)), archsim's default is a rule fixed in advance
and the declaration's ``windows`` (:attr:`archsim.contract.Controller.windows`) keep the thesis's
sensitivity.  This study runs every value of every declared grid, one parameter at a time with the others
at their rule, on the Sect. 3.10 move at T = 16 ms with the ideal computer (the claims' conditions,
docs/chapter3.md), and tabulates the verdicts: reported, not judged.
"""

from __future__ import annotations

from dataclasses import replace

from archsim.experiments.claims import _fmt
from archsim.loop import registry
from archsim.loop.config import LoopConfig


def _label(controller: str, key: str, value) -> str:
    return f"CW.{controller}.{key}={value:g}"


def grids() -> list[tuple[str, object]]:
    """(controller, Setting) of every declared window, in the registry's order."""
    return [(c.name, s) for c in registry.controllers() for s in c.windows]


def window_runs(base: LoopConfig) -> dict[str, LoopConfig]:
    """Every value of every declared grid (the rule's None left out: it is the claims' own run), by label."""
    runs = {}
    for ctrl, s in grids():
        cfg = replace(base, controller=ctrl, speed_m_s=None).with_values(dict(s.fixed))
        for v in s.values:
            if v is not None:
                runs[_label(ctrl, s.key, v)] = cfg.with_values({s.key: v})
    return runs


def windows(runs: dict[str, dict]) -> list[dict]:
    """One row per controller and grid: its values, each value's run text and verdict, and where it works
    (the values at which the run does not fail)."""
    out = []
    for ctrl, s in grids():
        values = [v for v in s.values if v is not None]
        results = [runs[_label(ctrl, s.key, v)] for v in values]
        works = [v for v, r in zip(values, results) if r["verdict"] != "fails"]
        out.append({"controller": ctrl, "setting": s.name, "key": s.key, "values": values,
                    "runs": [_fmt(r) for r in results], "verdicts": [r["verdict"] for r in results],
                    "works": works})
    return out


def markdown(rows: list[dict]) -> list[str]:
    """The report's section: one line per controller and grid."""
    lines = ["## The controllers' declared windows (their sensitivity, Sect. 3.11-3.12)", "",
             "Each value of each grid a controller declares, one parameter at a time (the others at their rule), "
             "on the Sect. 3.10 move at T = 16 ms, ideal computer: reported, not judged.", "",
             "| controller | setting | where it does not fail | every value |", "| --- | --- | --- | --- |"]
    for r in rows:
        works = ", ".join(f"{v:g}" for v in r["works"]) or "nowhere"
        every = "; ".join(f"{v:g}: {text}" for v, text in zip(r["values"], r["runs"]))
        lines.append(f"| {r['controller']} | {r['setting']} | {works} | {every.replace('|', chr(92) + '|')} |")
    return lines
