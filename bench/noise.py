"""Encoder noise over many seeds: divergence of the lag-compensated identifier, and tracking per velocity estimator.

Two studies (docs/algorithms.md, "Encoder noise: velocity estimator and safeguards"):

``diverge``: the default identifier (kalman, compensated lag mode) at lags N, speeds and seeds under a small
noise (default sigma = 1e-4 rad): the fraction of seeds whose run diverges (``verdict == fails``), per lag and
speed, with the failure texts.  ``--safeguard off`` turns the identifier's safeguards off (the "before").

``track``: sigma = 0.001 rad, kalman identifier, lag 0 (or a Timing given by ``--lag``/``--delay-s``), per
velocity estimator: the fraction of seeds that track (max |e| <= 0.05 rad) and the median and worst max |e|.

    .venv/bin/python bench/noise.py diverge [--seeds 1000] [--lags 0-8] [--speeds 1.25,2.5,4.25] [--safeguard off]
    .venv/bin/python bench/noise.py track [--seeds 100] [--estimators difference,kalman] [--lag 0 --delay-s 0]
        [--controller actc]          (the array's Timing: --delay-s 0.0129105, array_thesis.toml at 25 us)
"""

from __future__ import annotations

import argparse
import collections
import json
import time

import numpy as np

from archsim.loop.config import LoopConfig
from archsim.loop.metrics import THRESHOLDS
from archsim.loop.run import simulate

SPEEDS = (1.25, 2.5, 4.25)
#: The identifier's safeguards off: the "before" of the divergence study.
SAFEGUARD_OFF = {"identifier.kalman.gate_chi2": 0.0, "identifier.kalman.cap_factor": 0.0, "identifier.kalman.box_sigmas": 0.0}


def _lags(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def diverge(seeds: int, lags, speeds, noise_rad: float, safeguard: bool) -> list[dict]:
    rows = []
    for speed in speeds:
        for lag in lags:
            base = LoopConfig(speed_m_s=float(speed), noise_rad=noise_rad, lag_mode="compensated")
            values = {"timing.lag_samples": int(lag)}
            if not safeguard:
                values.update(SAFEGUARD_OFF)
            base = base.with_values(values)
            fails, why, errs = 0, collections.Counter(), []
            t0 = time.perf_counter()
            for seed in range(seeds):
                s = simulate(base.with_values({"seed": seed})).summary()
                if s["diverged_at_s"] is not None:
                    fails += 1
                    why[s["failure"]] += 1
                else:
                    errs.append(s["max_abs_error_rad"])
            rows.append({"speed_m_s": speed, "lag": lag, "seeds": seeds, "diverged": fails,
                         "fraction": fails / seeds, "median_max_e": float(np.median(errs)) if errs else None,
                         "worst_max_e_completed": float(np.max(errs)) if errs else None,
                         "why": dict(why), "wall_s": time.perf_counter() - t0})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def track(seeds: int, speeds, estimators, lag: int, delay_s: float, noise_rad: float, controller: str = "actc",
          safeguard: bool = True) -> list[dict]:
    rows = []
    for est in estimators:
        for speed in speeds:
            base = LoopConfig(speed_m_s=float(speed), noise_rad=noise_rad, controller=controller)
            values = {"sensor.velocity_estimator": est}
            if lag:
                values["timing.lag_samples"] = int(lag)
            if delay_s:
                values["timing.control_delay_s"] = float(delay_s)
            if not safeguard:
                values.update(SAFEGUARD_OFF)
            base = base.with_values(values)
            errs = []
            for seed in range(seeds):
                s = simulate(base.with_values({"seed": seed})).summary()
                errs.append(np.inf if s["diverged_at_s"] is not None else s["max_abs_error_rad"])
            errs = np.array(errs)
            rows.append({"estimator": est, "controller": controller, "safeguard": safeguard, "speed_m_s": speed, "lag": lag, "delay_s": delay_s, "seeds": seeds,
                         "track": int(np.sum(errs <= THRESHOLDS.tracks_rad)), "fails": int(np.sum(~np.isfinite(errs))),
                         "median_max_e": float(np.median(errs)), "worst_max_e": float(np.max(errs))})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=("diverge", "track"))
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--lags", default="0-8")
    ap.add_argument("--speeds", default=",".join(map(str, SPEEDS)))
    ap.add_argument("--noise-rad", type=float, default=None)
    ap.add_argument("--safeguard", choices=("on", "off"), default="on")
    ap.add_argument("--estimators", default="difference,kalman")
    ap.add_argument("--lag", type=int, default=0)
    ap.add_argument("--delay-s", type=float, default=0.0)
    ap.add_argument("--controller", default="actc")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    speeds = [float(s) for s in a.speeds.split(",")]
    simulate(LoopConfig())  # compile (or load) the loop outside the study
    if a.study == "diverge":
        rows = diverge(a.seeds or 1000, _lags(a.lags), speeds, a.noise_rad or 1e-4, a.safeguard == "on")
    else:
        rows = track(a.seeds or 100, speeds, a.estimators.split(","), a.lag, a.delay_s, a.noise_rad or 1e-3,
                     a.controller, a.safeguard == "on")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
