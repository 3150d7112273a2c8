"""Encoder noise over many seeds: divergence of the lag-compensated identifier, and tracking per velocity estimator.

Two studies (docs/algorithms.md, "Encoder noise: velocity estimator and safeguards"):

``diverge``: the default identifier (kalman, compensated lag mode) at lags N, speeds and seeds under a small
noise (default sigma = 1e-4 rad): the fraction of seeds whose run diverges (``verdict == fails``), per lag and
speed, with the failure texts.  ``--safeguard off`` turns every safeguard off (the "before");
``--law-guard off`` the law's guard alone.

``track``: sigma = 0.001 rad, kalman identifier, lag 0 (or a Timing given by ``--lag``/``--delay-s``), per
velocity estimator: the fraction of seeds that track (max |e| <= 0.05 rad) and the median and worst max |e|.

    .venv/bin/python bench/noise.py diverge [--seeds 1000] [--lags 0-8] [--speeds 1.25,2.5,4.25] [--safeguard off]
        [--law-guard off] [--law-guard-factor F] [--first-seed 1000]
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
#: Every safeguard off (the identifier's and the law's): the "before" of the divergence study.
SAFEGUARD_OFF = {"identifier.kalman.gate_chi2": 0.0, "identifier.kalman.cap_factor": 0.0, "identifier.kalman.box_sigmas": 0.0,
                 "law.guard_factor": 0.0}
#: Only the law's guard off (the identifier's gate on): the "before" of the law's guard.
LAW_GUARD_OFF = {"law.guard_factor": 0.0}


def _lags(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def _guards(safeguard: bool, law_guard: bool, law_guard_factor: float | None) -> dict:
    """The loop values a study's safeguard switches set: every one off, the law's alone off, or its factor."""
    if not safeguard:
        return dict(SAFEGUARD_OFF)
    if not law_guard:
        return dict(LAW_GUARD_OFF)
    return {} if law_guard_factor is None else {"law.guard_factor": float(law_guard_factor)}


def diverge(seeds: int, lags, speeds, noise_rad: float, safeguard: bool, law_guard: bool = True,
            first_seed: int = 0, law_guard_factor: float | None = None) -> list[dict]:
    rows = []
    for speed in speeds:
        for lag in lags:
            base = LoopConfig(speed_m_s=float(speed), noise_rad=noise_rad, lag_mode="compensated")
            values = {"timing.lag_samples": int(lag)}
            values.update(_guards(safeguard, law_guard, law_guard_factor))
            base = base.with_values(values)
            fails, why, errs = 0, collections.Counter(), []
            t0 = time.perf_counter()
            for seed in range(first_seed, first_seed + seeds):
                s = simulate(base.with_values({"seed": seed})).summary()
                if s["diverged_at_s"] is not None:
                    fails += 1
                    why[s["failure"]] += 1
                else:
                    errs.append(s["max_abs_error_rad"])
            rows.append({"speed_m_s": speed, "lag": lag, "seeds": seeds, "first_seed": first_seed,
                         "law_guard": safeguard and law_guard, "law_guard_factor": base.get("law.guard_factor"),
                         "diverged": fails,
                         "fraction": fails / seeds, "median_max_e": float(np.median(errs)) if errs else None,
                         "worst_max_e_completed": float(np.max(errs)) if errs else None,
                         "why": dict(why), "wall_s": time.perf_counter() - t0})
            print(json.dumps(rows[-1]), flush=True)
    return rows


def track(seeds: int, speeds, estimators, lag: int, delay_s: float, noise_rad: float, controller: str = "actc",
          safeguard: bool = True, law_guard: bool = True, law_guard_factor: float | None = None) -> list[dict]:
    rows = []
    for est in estimators:
        for speed in speeds:
            base = LoopConfig(speed_m_s=float(speed), noise_rad=noise_rad, controller=controller)
            values = {"sensor.velocity_estimator": est}
            if lag:
                values["timing.lag_samples"] = int(lag)
            if delay_s:
                values["timing.control_delay_s"] = float(delay_s)
            values.update(_guards(safeguard, law_guard, law_guard_factor))
            base = base.with_values(values)
            errs = []
            for seed in range(seeds):
                s = simulate(base.with_values({"seed": seed})).summary()
                errs.append(np.inf if s["diverged_at_s"] is not None else s["max_abs_error_rad"])
            errs = np.array(errs)
            rows.append({"estimator": est, "controller": controller, "safeguard": safeguard,
                         "law_guard": safeguard and law_guard, "law_guard_factor": base.get("law.guard_factor"),
                         "speed_m_s": speed, "lag": lag, "delay_s": delay_s, "seeds": seeds,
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
    ap.add_argument("--safeguard", choices=("on", "off"), default="on", help="off: every safeguard off")
    ap.add_argument("--law-guard", choices=("on", "off"), default="on", help="off: the law's guard alone off")
    ap.add_argument("--law-guard-factor", type=float, default=None, help="the guard's F (default: the table's)")
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first-seed .. first-seed + seeds - 1")
    ap.add_argument("--estimators", default="difference,kalman")
    ap.add_argument("--lag", type=int, default=0)
    ap.add_argument("--delay-s", type=float, default=0.0)
    ap.add_argument("--controller", default="actc")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    speeds = [float(s) for s in a.speeds.split(",")]
    simulate(LoopConfig())  # compile (or load) the loop outside the study
    if a.study == "diverge":
        rows = diverge(a.seeds or 1000, _lags(a.lags), speeds, a.noise_rad or 1e-4, a.safeguard == "on",
                       a.law_guard == "on", a.first_seed, a.law_guard_factor)
    else:
        rows = track(a.seeds or 100, speeds, a.estimators.split(","), a.lag, a.delay_s, a.noise_rad or 1e-3,
                     a.controller, a.safeguard == "on", a.law_guard == "on", a.law_guard_factor)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
