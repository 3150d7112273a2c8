"""Ensembles over last-bit perturbations: what a chaotic figure's spread is (docs/spread.md).

The adaptive loop amplifies a change in its last bits to about 1 % of max |e|
within a run: the figure a single run prints is one draw of a spread.  An
ensemble of K members states it.  Member 0 is the plain run, bit for bit;
member i > 0 (the parameter ``ensemble.member``, kept in the config's options
so that a plain run's config and key are what they were) starts the arm at

    q_j(0) + k_ij * ulp(max(|q_j(0)|, 1 rad)),   k_ij in {-4..-1, 1..4},

the k_ij drawn from i alone (:data:`ENTROPY`), so a member is the same on any
worker, in any batch and in any ensemble size.  Why that size: it is the
rounding error of the state itself (a few ulps: what any one reordering of a
sum leaves behind), with 1 rad as the least scale so that a joint at 0 is
moved too (the ulp of 0 is a denormal that the first addition erases).
"""

from __future__ import annotations

import numpy as np

#: Key of the member index in the parameter table (archsim.loop.params).
MEMBER_KEY = "ensemble.member"
#: The fixed entropy the members' perturbations are drawn with (with the member index).
ENTROPY = 0x5EED_0017
#: The largest perturbation, in ulps of max(|q_j(0)|, 1 rad).
MAX_ULPS = 4


def start_offsets(n: int, member: int) -> np.ndarray:
    """The integers k_j (in ulps) member ``member`` moves each of ``n`` joints by: zeros for member 0."""
    if member == 0:
        return np.zeros(n, dtype=np.int64)
    rng = np.random.default_rng([ENTROPY, int(member)])
    size = rng.integers(1, MAX_ULPS + 1, n)
    sign = rng.choice(np.array([-1, 1]), n)
    return (size * sign).astype(np.int64)


def start_state(q0: np.ndarray, member: int) -> np.ndarray:
    """The arm's q(0) for ``member``: ``q0`` itself (a copy) for member 0, else moved by :func:`start_offsets`."""
    q = np.array(q0, dtype=float)
    if member == 0:
        return q
    return q + start_offsets(len(q), member) * np.spacing(np.maximum(np.abs(q), 1.0))


def spread(values) -> dict:
    """Median, min, max and relative range ((max - min) / median) of an ensemble's figures (nan left out)."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {"median": None, "min": None, "max": None, "relative_range": None}
    med = float(np.median(x))
    lo, hi = float(np.min(x)), float(np.max(x))
    return {"median": med, "min": lo, "max": hi, "relative_range": (hi - lo) / med if med else None}


#: How the perturbation is stated with every ensemble's figures.
PERTURBATION = f"q(0) moved 1-{MAX_ULPS} ulps a joint"


def member_config(cfg, member: int):
    """The config of ensemble member ``member``: ``cfg`` itself for member 0 (the plain run and its key)."""
    return cfg if member == 0 else cfg.with_values({MEMBER_KEY: int(member)})


def figures(max_errors, rms_worsts, verdicts, stopped) -> dict:
    """An ensemble's figures from its members' (in member order): the spread of max |e| and of the worst
    joint's RMS e (:func:`spread`), the verdict and what it straddles
    (:func:`archsim.loop.metrics.ensemble_verdict`), and how many members stopped early."""
    from archsim.loop.metrics import ensemble_verdict

    name, straddles = ensemble_verdict(list(verdicts))
    return {"members": len(verdicts), "perturbation": PERTURBATION, "verdict": name, "straddles": list(straddles),
            "max_abs_error_rad": spread(max_errors), "rms_worst_rad": spread(rms_worsts),
            "stopped": int(sum(bool(s) for s in stopped)),
            "member_max_abs_error_rad": [float(e) for e in max_errors]}


def summaries_figures(summaries: list[dict]) -> dict:
    """:func:`figures` of the members' :meth:`archsim.loop.run.RunResult.summary` dicts."""
    return figures([s["max_abs_error_rad"] for s in summaries],
                   [max(s["rms_error_rad"]) if s["rms_error_rad"] else None for s in summaries],
                   [s["verdict"] for s in summaries], [s["diverged_at_s"] is not None for s in summaries])
