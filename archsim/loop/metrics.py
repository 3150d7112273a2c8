"""Metrics of one closed-loop run and its verdict, from thresholds fixed in one place.

The verdict thresholds were fixed before any result was looked at
(docs/verdicts.md): a run *tracks* if its max |e| over all joints and samples
is at most 0.05 rad, *fails* if it exceeds 0.2 rad or the run diverged, and is
*degraded* in between.  Errors form a continuum; divergence (|e| > 1 rad,
non-finite state, torque beyond bound, lost or blown-up covariance,
non-finite identified parameters, singular A') is the only natural gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

VERDICTS = ("tracks", "degraded", "fails")


@dataclass(frozen=True)
class Thresholds:
    tracks_rad: float = 0.05
    fails_rad: float = 0.2
    divergence_error_rad: float = 1.0
    divergence_torque_nm: float = 1e5
    #: An identifier's covariance has blown up when trace P exceeds this times trace P(0) + trace Q:
    #: P - L PHI^T then cancels 12 of the 16 digits, so P's small directions are round-off.
    covariance_growth: float = 1e12


THRESHOLDS = Thresholds()


def verdict(max_abs_error_rad: float, diverged: bool, thresholds: Thresholds = THRESHOLDS) -> str:
    if diverged or not np.isfinite(max_abs_error_rad) or max_abs_error_rad > thresholds.fails_rad:
        return "fails"
    if max_abs_error_rad <= thresholds.tracks_rad:
        return "tracks"
    return "degraded"


#: The verdict of an ensemble whose members do not all get the same one (docs/verdicts.md, Marginal).
MARGINAL = "marginal"


def ensemble_verdict(verdicts) -> tuple[str, tuple[str, ...]]:
    """An ensemble's verdict and what it straddles: the members' one verdict and ``()`` if they agree,
    else ``"marginal"`` and the best and worst of the members' verdicts (``("tracks", "degraded")``).

    The thresholds stay where they are; a member's verdict is :func:`verdict` of its run, so an
    ensemble is marginal exactly when its range of max |e| crosses a threshold (or some members
    diverge and others do not).
    """
    # A verdict not of the loop's (the architecture's "cannot keep up": no member was simulated) ranks last.
    seen = sorted(set(verdicts), key=lambda v: VERDICTS.index(v) if v in VERDICTS else len(VERDICTS))
    if not seen:
        raise ValueError("an ensemble of no members")
    if len(seen) == 1:
        return seen[0], ()
    return MARGINAL, (seen[0], seen[-1])


def verdict_text(verdict_name: str, straddles) -> str:
    """How a table writes an ensemble's verdict: ``marginal tracks/degraded``, else the verdict itself."""
    return f"{verdict_name} {'/'.join(straddles)}" if straddles else verdict_name


def arm_wrist(n: int) -> tuple[range, range]:
    """The joints of the arm and of the wrist (0-based), as the thesis's figures plot them (Fig. 4.1, 4.2, 5.4:
    (a) the first three joints, (b) the last three): arm = the first min(3, n), wrist = the rest (empty for
    n <= 3; its error is then nan, "-" in tables).  docs/reproduction.md."""
    split = min(3, n)
    return range(split), range(split, n)


def group_max(abs_e: np.ndarray, joints: range) -> float:
    """max |e| over the samples and ``joints`` of ``abs_e`` (K, n); nan for no joints or no samples."""
    return float(np.max(abs_e[:, joints.start:joints.stop])) if len(joints) and abs_e.shape[0] else float("nan")


def error_metrics(error_rad: np.ndarray, tau_nm: np.ndarray) -> dict:
    """Per-joint max |e| and RMS e (rad), overall max |e| and over the arm and the wrist (:func:`arm_wrist`),
    per-joint peak |tau| (N m)."""
    abs_e = np.abs(error_rad)
    arm, wrist = arm_wrist(abs_e.shape[1] if abs_e.ndim == 2 else 0)
    return {
        "max_abs_error_rad": float(np.max(abs_e)) if abs_e.size else float("nan"),
        "max_abs_error_arm_rad": group_max(abs_e, arm),
        "max_abs_error_wrist_rad": group_max(abs_e, wrist),
        "max_error_rad": np.max(abs_e, axis=0).tolist(),
        "rms_error_rad": np.sqrt(np.mean(error_rad**2, axis=0)).tolist(),
        "peak_torque_nm": np.max(np.abs(tau_nm), axis=0).tolist() if tau_nm.size else [],
    }


def lag_gain_bound(lag_samples: int) -> float:
    """Largest stable per-sample gain g of an identifier whose innovation is N samples stale.

    The lagged update ``d(k) = d(k-1) - g d(k-N)`` has characteristic polynomial
    ``z^N - z^(N-1) + g``; its roots reach the unit circle at
    ``g = 2 sin(pi / (2 (2N - 1)))`` (N = 1: 2; N = 2: 1; N = 3: 0.62; ...).
    ``lag_samples`` is the identifier's lag N' = max(N, 1).
    """
    n_id = max(int(lag_samples), 1)
    return 2.0 * math.sin(math.pi / (2.0 * (2 * n_id - 1)))  # not np.sin: its loop differs by CPU (AVX-512)
