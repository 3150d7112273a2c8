"""Why the pipelining claims come out as they do: identifier gain against lag N and speed.

A lagged identifier applies each innovation to a state N samples old; a scalar
parameter error then obeys ``d(k) = d(k-1) - g d(k-N)``, stable only while the
per-sample gain g stays below ``2 sin(pi / (2 (2N - 1)))``
(:func:`archsim.loop.metrics.lag_gain_bound`).  The sweep varies the identifier's
gain (P(0) = alpha I for the thesis's RLS, lambda = 1; the measurement-noise ratio, R times a
factor, for the default Kalman filter) against N and speed, measures g along
each unlagged run, and compares the lag each setting tolerates in closed loop
with the lag the bound predicts from the measured g.

g is taken as its largest value along the unlagged (N = 1) run: both
identifiers start with their largest covariance, and the early samples are
where a lagged update first overshoots.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.metrics import lag_gain_bound
from archsim.loop.timing import Timing

LAGS = tuple(range(1, 9))
SPEEDS_M_S = (1.25, 3.5)


def sweep_configs(
    identifier: str,
    values=None,
    lags=LAGS,
    speeds=SPEEDS_M_S,
    base: LoopConfig | None = None,
) -> list[tuple[dict, LoopConfig]]:
    """(meta, config) pairs of the gain sweep of one identifier: its declaration's ``gain`` (the parameter, its
    values unless ``values`` are given, and what the sweep holds fixed)."""
    gain = registry.identifier(identifier).gain
    if gain is None:
        raise ValueError(f"no gain sweep for identifier {identifier!r} (its declaration has no gain)")
    base = replace(base or LoopConfig(lag_mode="literal"), controller="actc", identifier=identifier)
    base = base.with_values(dict(gain.fixed))
    values = gain.values if values is None else values
    param, key = gain.name, gain.key
    out = []
    for value in values:
        for speed in speeds:
            for lag in lags:
                cfg = replace(base, speed_m_s=float(speed), timing=Timing(lag_samples=int(lag))).set(key, float(value))
                out.append(({"identifier": identifier, "param": param, "value": float(value), "speed_m_s": float(speed), "lag": int(lag)}, cfg))
    return out


def lag_limits(df: pd.DataFrame) -> pd.DataFrame:
    """Measured against predicted lag limit per (identifier, gain setting, speed).

    ``df`` has one row per run with columns identifier, param, value, speed_m_s,
    lag, verdict, gain_max, diverged_at_s and failure.  The bound predicts
    stability, not accuracy, so the measured limit is the largest N such that no
    lag 1..N diverges; the predicted limit is the largest N whose bound exceeds
    the g measured on the N = 1 run.  ``first_failure`` says how the first
    diverging lag diverged (the scalar analysis knows only the innovation loop;
    a lagged covariance update can also lose positive definiteness).
    """
    rows = []
    for (ident, param, value, speed), grp in df.groupby(["identifier", "param", "value", "speed_m_s"], sort=True):
        grp = grp.sort_values("lag")
        measured = 0
        first_failure = ""
        for _, r in grp.iterrows():
            if pd.notna(r["diverged_at_s"]):
                first_failure = f"N={int(r['lag'])}: {r['failure']} at {float(r['diverged_at_s']):.2f} s"
                break
            measured = int(r["lag"])
        first = grp[grp["lag"] == grp["lag"].min()].iloc[0]
        g = first["gain_max"]
        g = float(g) if g is not None and np.isfinite(g) else float("nan")
        lags = sorted(int(x) for x in grp["lag"])
        predicted = 0
        for n in lags:
            if np.isfinite(g) and g < lag_gain_bound(n):
                predicted = n
            else:
                break
        rows.append(
            {
                "identifier": ident,
                "param": param,
                "value": value,
                "speed_m_s": speed,
                "gain_max": g,
                "measured_lag_limit": measured,
                "predicted_lag_limit": predicted,
                "max_lag_swept": max(lags),
                "agree_within_one": abs(measured - predicted) <= 1,
                "error_no_lag_rad": float(first["max_abs_error_rad"]),
                "first_failure": first_failure,
            }
        )
    return pd.DataFrame(rows)
