"""Where each lag claim holds: the window of the identifier's gain setting in which it agrees.

The thesis's RLS has no P(0) for Chapter 5 (Sect. 2.7's 1000 I is archsim's default), and what
its lag claims come to depends on it (the gain sweep shows how).  So instead of
one setting's verdict, the report gives, for T3 and T4 in both lag modes, the
settings over decades at which the claim holds as written: "T3 holds for
alpha in [a, b]" is the honest form of the result.  The same for the default
identifier's noise ratio (R times a factor).
"""

from __future__ import annotations

from dataclasses import replace

from archsim.experiments import claims
from archsim.loop.config import LoopConfig

#: identifier -> (its gain setting's key, its name in the report, the values tried: decades around the default)
SETTINGS = {
    # every decade from far below the gain at which the lag bound bites (~1e-8 on this plant) to the default 1000
    "thesis": ("identifier.thesis.alpha", "alpha", tuple(10.0**e for e in range(-10, 4))),
    "kalman": ("identifier.kalman.r_factor", "R factor", (1.0, 1e2, 1e4, 1e6, 1e8)),
}
MODES = ("literal", "compensated")
JUDGES = {"T3": claims.judge_t3, "T4": claims.judge_t4}


def window_configs(identifier: str, base: LoopConfig) -> list[tuple[str, LoopConfig]]:
    """(label, config) of every run the windows need: T3's and T4's, per setting and lag mode."""
    key, _, values = SETTINGS[identifier]
    out = []
    for mode in MODES:
        for value in values:
            cfg = replace(base, lag_mode=mode).set(key, value)
            for label, run in claims.loop_runs(identifier, cfg).items():
                if label.startswith(tuple(JUDGES)):
                    out.append((f"W.{mode}.{value:g}.{label}", run))
    return out


def windows(identifier: str, runs: dict[str, dict]) -> list[dict]:
    """Per lag mode and claim: the settings at which it holds, as ``[a, b]`` ranges over the values tried."""
    _, name, values = SETTINGS[identifier]
    out = []
    for mode in MODES:
        for claim, judge in JUDGES.items():
            holds = []
            for value in values:
                prefix = f"W.{mode}.{value:g}."
                picked = {k[len(prefix):]: v for k, v in runs.items() if k.startswith(prefix)}
                holds.append(bool(judge(picked)[1]))
            out.append({"identifier": identifier, "setting": name, "lag_mode": mode, "claim": claim,
                        "values": list(values), "holds": holds, "window": describe(values, holds, name)})
    return out


def describe(values, holds, name: str) -> str:
    """``alpha in [1e-08, 4e-08]`` (one range per contiguous run of holding values), or where it does not."""
    ranges, start = [], None
    for i, ok in enumerate(list(holds) + [False]):
        if ok and start is None:
            start = i
        elif not ok and start is not None:
            lo, hi = values[start], values[i - 1]
            ranges.append(f"[{lo:g}, {hi:g}]" if lo != hi else f"{{{lo:g}}}")
            start = None
    if not ranges:
        return f"holds for no {name} in {values[0]:g} ... {values[-1]:g}"
    return f"holds for {name} in " + " and ".join(ranges) + f" (of {values[0]:g} ... {values[-1]:g})"
