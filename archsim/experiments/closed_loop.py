"""The closed-loop claims (T1-T5, T9): their runs in each lag reading, and their judgements.

Three lag readings (docs/reproduction.md, "The reading registered in advance"):
``literal`` (Sect. 5.3.2 as printed), ``compensated`` (docs/algorithms.md) and
``controller`` (only the law is lagged; the identifier runs unlagged).  The
lag-free claims (T1, T2, T5) are the same arithmetic in every reading and are
run once, in ``literal``; T3, T4 and T9 in all three.  One set of runs and one
judgement serve the claims table, the Sect. 2.7 sensitivity case and every
setting of the windows (:mod:`archsim.experiments.windows`).
"""

from __future__ import annotations

from dataclasses import replace

from archsim.algorithms.dims import n_params
from archsim.experiments import claims
from archsim.runner.jobs import ArchSpec
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.timing import Timing

#: A run label's prefix per lag reading (literal's labels are the claims' own).
PREFIX = {"literal": "", "compensated": "C.", "controller": "K."}
#: How a claim's id names its lag reading: ``T3 (compensated)``, ``T3 (controller lag)``.
TAG = {"literal": "", "compensated": "compensated", "controller": "controller lag"}
LAGGED = ("T3", "T4", "T9")


def runs(identifier: str, base: LoopConfig, mode: str, ref: dict) -> dict[str, tuple[LoopConfig, ArchSpec | None]]:
    """label -> (config, architecture or None) of the closed-loop claims in one lag reading."""
    cfg_mode = replace(base, lag_mode=mode)
    p = PREFIX[mode]
    out = {}
    for label, cfg in claims.loop_runs(identifier, cfg_mode).items():
        if mode == "literal" or label.startswith(LAGGED):
            out[p + label] = (cfg, None)
    for speed in ref["pipeline"]["high_speeds_m_s"]:
        cfg = replace(cfg_mode, controller="actc", identifier=identifier, speed_m_s=float(speed))
        for kind in ("array", "pipeline"):
            out[f"{p}T9.{kind}.v{speed}"] = (cfg, ArchSpec(ref[kind]["config"]))
        # T9 under the thesis's own conditions (Sect. 5.3.3): the array with no lag and no delay,
        # the pipeline with its lag N and no delay
        out[f"{p}T9t.array.v{speed}"] = (cfg, None)
        out[f"{p}T9t.pipeline.v{speed}"] = (replace(cfg, timing=Timing(lag_samples=int(ref["pipeline"]["lag"]))), None)
    return out


def readings(identifier: str) -> tuple[str, ...]:
    """The lag readings the claims are judged in for ``identifier``: those of :data:`TAG` its declaration's
    ``lag_modes`` has (literal, Sect. 5.3.2 as written, first)."""
    declared = registry.identifier(identifier).lag_modes
    return tuple(mode for mode in TAG if mode in declared)


def all_runs(identifier: str, base: LoopConfig, ref: dict) -> dict[str, tuple[LoopConfig, ArchSpec | None]]:
    """:func:`runs` in every lag reading of ``identifier``."""
    out = {}
    for mode in readings(identifier):
        out.update(runs(identifier, base, mode, ref))
    return out


def claim_id(claim: str, mode: str) -> str:
    """``T3``, ``T3 (compensated)``, ``T9 (thesis timing, controller lag)``."""
    tag = TAG[mode]
    if "(" in claim:
        return claim[:-1] + (f", {tag})" if tag else ")")
    return f"{claim} ({tag})" if tag else claim


def judge(r: dict[str, dict], mode: str, ref: dict) -> dict[str, tuple[str, bool, str]]:
    """The claims of one lag reading judged on the runs' summaries ``r`` (labels as :func:`runs`)."""
    p = PREFIX[mode]
    s = {k[len(p):]: v for k, v in r.items() if k.startswith(p)} if p else r
    speeds = ref["pipeline"]["high_speeds_m_s"]
    out = {}
    if mode == "literal":
        out.update({
            "T1": claims.judge_t1_t2("T1", s["T1"]),
            "T2": claims.judge_t1_t2("T2", s["T2"]),
        })
    out.update({"T3": claims.judge_t3(s), "T4": claims.judge_t4(s)})
    if mode == "literal":
        out.update({"T5 (skip)": claims.judge_t5(s, "skip"), "T5 (period)": claims.judge_t5(s, "period")})
    out.update({
        "T9 (thesis timing)": claims.judge_t9([s[f"T9t.array.v{v}"] for v in speeds],
                                              [s[f"T9t.pipeline.v{v}"] for v in speeds]),
        "T9 (DES timing)": claims.judge_t9([s[f"T9.array.v{v}"] for v in speeds],
                                           [s[f"T9.pipeline.v{v}"] for v in speeds]),
    })
    return {claim_id(k, mode): v for k, v in out.items()}


def judge_all(r: dict[str, dict], ref: dict) -> dict[str, tuple[str, bool, str]]:
    """:func:`judge` in every lag reading that ``r`` has runs of, literal's first."""
    out = {}
    for mode in TAG:
        if mode == "literal" or any(k.startswith(PREFIX[mode]) for k in r):
            out.update(judge(r, mode, ref))
    return out


def mode_of(claim: str) -> str:
    """The lag reading a claim id names (literal if none)."""
    for mode, tag in TAG.items():
        if tag and tag in claim:
            return mode
    return "literal"


def sect_2_7(n: int) -> dict:
    """Sect. 2.7 in full for an n-joint arm: P(0) = 1000 I, lambda = 1, and the identify-only start-up of
    p = 2n + 1 + n(n+1)/2 samples (docs/reproduction.md)."""
    return {"identifier.thesis.alpha": 1000.0, "identifier.thesis.lambda": 1.0,
            "identifier.thesis.startup_samples": n_params(n)}


def cases(identifiers, base: LoopConfig) -> list[tuple[str, str, LoopConfig, str]]:
    """(case, identifier, base config, setting) of the claims table: each identifier at its rule's setting,
    and the thesis's RLS at Sect. 2.7's too (the labelled sensitivity case)."""
    from archsim.dynamics.robot import load_robot  # noqa: PLC0415

    out = []
    for ident in identifiers:
        out.append((ident, ident, base, "rule"))
        if ident == "thesis":
            out.append(("thesis@2.7", ident, base.with_values(sect_2_7(load_robot(base.robot).n)), SECT_2_7))
    return out


#: The sensitivity case's name in the claims table.
SECT_2_7 = "Sect. 2.7"
