"""Where each closed-loop claim holds: the settings of the identifier's gain at which it agrees.

The thesis gives no P(0) and no lambda for Chapters 4-5; the thesis RLS's default is a rule fixed in
advance (:mod:`archsim.algorithms.rls_rule`) and Sect. 2.7's 1000 I with lambda = 1 is its
sensitivity case.  So instead of one setting's verdict the report gives, for every closed-loop
claim (T1-T5, T9) in every lag reading, the settings of a grid fixed in advance (docs/reproduction.md)
at which it holds as written: for the thesis's RLS alpha x lambda, the grid containing both the
rule's setting (``None``: the rule's value at each run's own speed) and Sect. 2.7's; for the default
identifier its noise ratio (R times a factor).
"""

from __future__ import annotations

import itertools

from archsim.experiments import closed_loop
from archsim.loop import registry
from archsim.loop.config import LoopConfig


def settings_of(identifier: str) -> tuple:
    """The identifier's grid, from its declaration's ``windows``: (key, name in the report, the values
    tried) per parameter; None = the rule's value."""
    grid = registry.identifier(identifier).windows
    if not grid:
        raise ValueError(f"no windows for identifier {identifier!r} (its declaration has none)")
    return tuple((s.key, s.name, s.values) for s in grid)


def _text(value) -> str:
    return "rule" if value is None else f"{value:g}"


def grid(identifier: str) -> list[tuple]:
    """Every setting of ``identifier``'s grid, as a tuple of values (one per key)."""
    return list(itertools.product(*(values for _, _, values in settings_of(identifier))))


def setting_name(identifier: str, values: tuple) -> str:
    """``alpha=rule,lambda=0.99``: a setting as the run labels and the report write it."""
    return ",".join(f"{name}={_text(v)}" for (_, name, _), v in zip(settings_of(identifier), values))


def window_configs(identifier: str, base: LoopConfig, ref: dict) -> list[tuple[str, LoopConfig, object]]:
    """(label, config, architecture or None) of every run the windows need: every closed-loop claim's,
    per setting and lag reading."""
    out = []
    for values in grid(identifier):
        cfg = base.with_values({key: v for (key, _, _), v in zip(settings_of(identifier), values)})
        prefix = f"W.{setting_name(identifier, values)}."
        for label, (run, arch) in closed_loop.all_runs(identifier, cfg, ref).items():
            out.append((prefix + label, run, arch))
    return out


def windows(identifier: str, runs: dict[str, dict], ref: dict) -> list[dict]:
    """Per claim (with its lag reading): where in the grid it holds, and in words."""
    holds: dict[str, list[bool]] = {}
    settings = grid(identifier)
    for values in settings:
        prefix = f"W.{setting_name(identifier, values)}."
        picked = {k[len(prefix):]: v for k, v in runs.items() if k.startswith(prefix)}
        for claim, (_, agrees, _) in closed_loop.judge_all(picked, ref).items():
            holds.setdefault(claim, []).append(bool(agrees))
    names = [name for _, name, _ in settings_of(identifier)]
    out = []
    for claim, flags in holds.items():
        out.append({"identifier": identifier, "setting": " x ".join(names), "lag_mode": closed_loop.mode_of(claim),
                    "claim": claim, "values": [setting_name(identifier, v) for v in settings], "holds": flags,
                    "window": describe(identifier, settings, flags)})
    return out


def describe(identifier: str, settings: list[tuple], holds: list[bool]) -> str:
    """Where it holds: ``holds at 2 of 27 settings of alpha x lambda: alpha=1e-08,lambda=0.99; ...``."""
    names = " x ".join(name for _, name, _ in settings_of(identifier))
    shown = " x ".join(f"{{{', '.join(_text(v) for v in values)}}}" for _, _, values in settings_of(identifier))
    where = [setting_name(identifier, v) for v, ok in zip(settings, holds) if ok]
    if not where:
        return f"holds at no setting of {names} (of {len(settings)}: {shown})"
    if len(where) == len(settings):
        return f"holds at every setting of {names} ({len(settings)}: {shown})"
    return f"holds at {len(where)} of {len(settings)} settings of {names}: " + "; ".join(where)
