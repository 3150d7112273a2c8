"""Claim T13 (Sect. 4.1.4): "the arm/wrist decomposition is not possible for the PUMA" -- its runs and judgement.

The reading (docs/reproduction.md, "The arm/wrist decomposition (T13)"), fixed
before the runs: noise-free, no lag, at :data:`SPEEDS`, the decomposition
(``kalman-split``) and the full model (``kalman``) on the same conditions; the
verdict agrees if the split tracks at none of the speeds while the full model
tracks at one at least (the contrast), and a speed at which the split tracks
refutes it.  Reported, not judged: each run's max |e| over the arm's and the
wrist's joints, and the coupling of D the
split neglects (:func:`coupling`).
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np

from archsim.algorithms.kalman_split_graph import groups
from archsim.loop.config import LoopConfig

SPEEDS = (1.25, 2.5, 4.25)
FULL, SPLIT = "kalman", "kalman-split"


def runs(base: LoopConfig) -> dict[str, LoopConfig]:
    """The claim's closed loops, keyed ``T13.<identifier>.v<speed>``: both identifiers at each speed, no lag."""
    cfg = replace(base, controller="actc")
    return {f"T13.{ident}.v{v}": replace(cfg, identifier=ident, speed_m_s=v) for ident in (FULL, SPLIT) for v in SPEEDS}


def cross_coupling(mass: np.ndarray) -> tuple[float, tuple[int, int]]:
    """Largest |D_ij| / sqrt(D_ii D_jj) over i in the arm and j in the wrist (:func:`groups`), and its (i, j), 0-based."""
    parts = groups(mass.shape[0])
    if len(parts) < 2:
        return 0.0, (0, 0)
    (a0, a1), (w0, w1) = parts
    d = np.sqrt(np.diag(mass))
    block = np.abs(mass[a0:a1, w0:w1]) / np.outer(d[a0:a1], d[w0:w1])
    i, j = np.unravel_index(int(np.argmax(block)), block.shape)
    return float(block[i, j]), (a0 + int(i), w0 + int(j))


def coupling(cfg: LoopConfig) -> tuple[float, tuple[int, int]]:
    """:func:`cross_coupling` of the nominal model's D at the commanded positions of ``cfg``'s path, its largest."""
    from archsim.dynamics import fastdyn  # noqa: PLC0415 - the engine, imported when the claim runs
    from archsim.loop.run import context  # noqa: PLC0415

    ctx = context(cfg.robot, cfg.resolved_trajectory(), cfg.speed_m_s, cfg.timing.period_s)
    arm = fastdyn.pack(ctx.spec, 0.0, cfg.model_scale)
    return max((cross_coupling(fastdyn.mass_matrix(arm, np.ascontiguousarray(q, dtype=float))) for q in ctx.q_des),
               key=lambda c: c[0])


def group_errors(s: dict) -> str:
    """A run's max |e| over each joint group, from its per-joint ``max_error_rad`` (a list or its JSON)."""
    per_joint = s.get("max_error_rad")
    if isinstance(per_joint, str):
        per_joint = json.loads(per_joint)
    if not per_joint:
        return "no per-joint errors"
    return ", ".join(f"joints {g0 + 1}-{g1} {max(per_joint[g0:g1]):.3f}" for g0, g1 in groups(len(per_joint)))


def judge_t13(results: dict[str, dict], couplings: dict[float, tuple[float, tuple[int, int]]],
              fmt) -> tuple[str, bool, str]:
    """T13 as read (module docstring).  ``results`` by the labels of :func:`runs`, ``couplings`` by speed
    (:func:`coupling`); ``fmt`` is the claims' own text of a run (:func:`archsim.experiments.claims._fmt`)."""
    parts, full_tracks, split_tracks = [], [], []
    for v in SPEEDS:
        full, split = results[f"T13.{FULL}.v{v}"], results[f"T13.{SPLIT}.v{v}"]
        c, (i, j) = couplings[v]
        parts.append(f"{v:.2f} m/s: full {fmt(full)} ({group_errors(full)}), split {fmt(split)} "
                     f"({group_errors(split)}), coupling {c:.2f} (joints {i + 1}, {j + 1})")
        if full["verdict"] == "tracks":
            full_tracks.append(v)
        if split["verdict"] == "tracks":
            split_tracks.append(v)
    measured = "; ".join(parts)
    if split_tracks:
        return measured, False, ("the split tracks at " + ", ".join(f"{v:.2f} m/s" for v in split_tracks)
                                 + ": there the arm and the wrist can be controlled apart")
    if not full_tracks:
        return measured, False, "the full model tracks at none of the speeds either, so the split's failing says nothing"
    return measured, True, ""
