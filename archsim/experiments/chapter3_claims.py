"""The thesis's Chapter 3 claims T14-T18 (docs/chapter3.md): their runs, what is measured, how each is judged.

The readings were registered before the runs (docs/chapter3.md, "The reading registered in advance"); each
claim's reading below is written from the constants its judge uses, so a changed constant changes the text
with the verdict.  Every run is the PUMA 600 along the Sect. 3.10 move at T = 16 ms with the ideal computer
(no lag, no control delay), each controller at its settings rule; verdicts use the one set of thresholds of
:mod:`archsim.loop.metrics`, the parameters' change Chapter 4's (:data:`CONVERGED_REL`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from archsim.experiments.claims import Claim, _fmt
from archsim.experiments.openloop import TRACKS_REL
from archsim.loop.config import LoopConfig
from archsim.loop.ensemble import PERTURBATION, member_config
from archsim.loop.metrics import THRESHOLDS

#: The three controllers the thesis simulated in Sect. 3.10, and the other decentralized one, reported beside.
SECT_3_10 = ("pidc", "gstc", "dapc")
BESIDE = ("ppst",)
#: Largest relative change of a joint's parameters over the run's last quarter that still counts as converged:
#: Chapter 4's tracking threshold for identified parameters, the one the Chapter 4 claims judge with.
CONVERGED_REL = TRACKS_REL
#: T16's grid of guess factors: 2^(i/2), i = -8 .. 8, and the declared windows' ends (0.01, 100).
GUESS_FACTORS = tuple(sorted({0.01, 100.0, *(math.ldexp(1.0 if i % 2 == 0 else math.sqrt(2.0), (i - i % 2) // 2)
                                              for i in range(-8, 9))}))
#: T16: "extremely sensitive" = the working guesses span at most this factor (two octaves).
SENSITIVE_SPAN = 4.0
#: T16's spread, reported beside its verdict (not judged): every guess run again as ensemble members 1..7
#: (q(0) moved by a few ulps, docs/spread.md): the adaptive loop amplifies last bits, and a window of two
#: guesses may be one draw.
GUESS_MEMBERS = 8
#: T17's and T18's conditions: speeds (m/s), payloads (kg), encoder noise (rad; T17 only) and its seed.
SPEEDS_M_S = (1.25, 2.5, 4.25)
PAYLOADS_KG = (0.0, 5.0)
NOISES_RAD = (0.0, 0.001)
NOISE_SEED = 0
#: T17's spread, reported beside its verdict (not judged): the noisy conditions again with these seeds.
SPREAD_SEEDS = tuple(range(1, 8))
#: T17's "algorithms discussed": (controller, identifier or None); ACTC with the default identifier first.
DISCUSSED = (("actc", "kalman"), ("actc", "thesis"), ("capc", None), ("alc", None), ("pidc", None), ("gstc", None),
             ("ppst", None), ("dapc", None))
#: T18's non-adaptive controllers, each with its model's mass scale (ct's wrong model: recommend's robust set's 0.8).
NON_ADAPTIVE = (("pid", 1.0), ("pid-gravity", 1.0), ("ct", 0.8))


def _factors() -> str:
    return f"{GUESS_FACTORS[0]:g} to {GUESS_FACTORS[-1]:g} ({len(GUESS_FACTORS)} values, 2^(i/2) and the windows' ends)"


def _speeds() -> str:
    return ", ".join(f"{v:g}" for v in SPEEDS_M_S) + " m/s"


CLAIMS = (
    Claim("T14", "3.10", "PIDC, GSTC and DAPC do not give satisfactory performance; their parameters do not converge "
          "and control fails",
          f"each of {', '.join(SECT_3_10)} at the nominal speed: verdict fails (max |e| > {THRESHOLDS.fails_rad:g} rad "
          f"or diverged) and its parameters do not converge (the run diverged, or the largest joint's relative change "
          f"over the last quarter is above {CONVERGED_REL:g})"),
    Claim("T15", "3.11 (1)", "DAPC's linearized joint model is non-minimum phase",
          "the nominal DAPC run: at least one joint's identified zero -b1/b0 has median |z| above 1 over the second "
          "half of the samples the run lasted"),
    Claim("T16", "3.11 (3), Ch. 6 (3)", "the decentralized models are extremely sensitive to the initial guess",
          f"each of {', '.join(SECT_3_10)} over the guess factor {_factors()}: the factors at which it does not fail "
          f"are some, and the largest is at most {SENSITIVE_SPAN:g} x the smallest"),
    Claim("T17", "Ch. 6 (5)", "ACTC is the most robust of the algorithms discussed in terms of stability and "
          "tracking accuracy",
          f"over {_speeds()} x payload {', '.join(f'{m:g}' for m in PAYLOADS_KG)} kg x noise "
          f"{', '.join(f'{s:g}' for s in NOISES_RAD)} rad ({len(SPEEDS_M_S) * len(PAYLOADS_KG) * len(NOISES_RAD)} "
          "conditions): ACTC has at least as many runs without divergence as every other controller discussed and "
          "a smaller median max |e| (diverged = infinite)"),
    Claim("T18", "Ch. 6 (1)", "non-adaptive controllers (PID, PID with gravity, computed torque with a wrong model) "
          "are not suitable for wide range of manipulator motions and payloads",
          f"over {_speeds()} x payload {', '.join(f'{m:g}' for m in PAYLOADS_KG)} kg, noise-free: each of "
          + ", ".join(f"{c}" + (f" (model masses x {s:g})" if s != 1.0 else "") for c, s in NON_ADAPTIVE)
          + f" does not track (max |e| > {THRESHOLDS.tracks_rad:g} rad or diverged) in at least one condition"),
)
CLAIM_BY_ID = {c.id: c for c in CLAIMS}


# -- the runs -------------------------------------------------------------------------------------------------

def state_runs(base: LoopConfig) -> dict[str, LoopConfig]:
    """T14's and T15's runs, whose controller state is logged (``simulate(record_state=True)``): each
    decentralized controller at the nominal speed, keyed ``T14.<controller>``."""
    return {f"T14.{c}": replace(base, controller=c, speed_m_s=None) for c in SECT_3_10 + BESIDE}


def guess_label(controller: str, factor: float) -> str:
    return f"T16.{controller}.g{factor:.6g}"


def member_label(controller: str, factor: float, member: int) -> str:
    return f"{guess_label(controller, factor)}.m{member}"


def condition_label(prefix: str, algorithm: str, speed: float, payload: float, noise: float) -> str:
    return f"{prefix}.{algorithm}.v{speed:g}.m{payload:g}.s{noise:g}"


def seed_label(algorithm: str, speed: float, payload: float, seed: int) -> str:
    """A noisy T17 condition run again with another noise seed (:data:`SPREAD_SEEDS`)."""
    return condition_label("T17", algorithm, speed, payload, max(NOISES_RAD)) + f".seed{seed}"


def algorithm_name(controller: str, identifier: str | None) -> str:
    return controller if identifier is None else f"{controller}/{identifier}"


def loop_runs(base: LoopConfig) -> dict[str, LoopConfig]:
    """T16's, T17's and T18's closed loops, keyed by label (run through the executor and its store)."""
    runs = {}
    for c in SECT_3_10 + BESIDE:
        for f in GUESS_FACTORS:
            runs[guess_label(c, f)] = replace(base, controller=c, speed_m_s=None).with_values(
                {f"controller.{c}.guess_factor": f})
            for member in range(1, GUESS_MEMBERS):
                runs[member_label(c, f, member)] = member_config(runs[guess_label(c, f)], member)
    for ctrl, ident in DISCUSSED:
        cfg = replace(base, controller=ctrl, **({"identifier": ident} if ident else {}))
        for v in SPEEDS_M_S:
            for m in PAYLOADS_KG:
                for s in NOISES_RAD:
                    runs[condition_label("T17", algorithm_name(ctrl, ident), v, m, s)] = replace(
                        cfg, speed_m_s=v, payload_kg=m, noise_rad=s, seed=NOISE_SEED)
        for v in SPEEDS_M_S:
            for m in PAYLOADS_KG:
                for seed in SPREAD_SEEDS:
                    runs[seed_label(algorithm_name(ctrl, ident), v, m, seed)] = replace(
                        cfg, speed_m_s=v, payload_kg=m, noise_rad=max(NOISES_RAD), seed=seed)
    for ctrl, scale in NON_ADAPTIVE + (("actc", 1.0),):
        for v in SPEEDS_M_S:
            for m in PAYLOADS_KG:
                runs[condition_label("T18", ctrl, v, m, 0.0)] = replace(base, controller=ctrl, speed_m_s=v,
                                                                        payload_kg=m, model_scale=scale)
    return runs


# -- what is measured -----------------------------------------------------------------------------------------

def parameter_change(theta_log: np.ndarray) -> float:
    """The largest over the joints of ||theta_j(K) - theta_j(3K/4)|| / ||theta_j(K)||: how much the
    identified parameters (``(K, n, p)``, :attr:`archsim.contract.Controller.parameters`) still move over
    the last quarter of the samples; nan for fewer than 4 samples."""
    k = len(theta_log)
    if k < 4:
        return math.nan
    last, before = theta_log[-1], theta_log[k - 1 - k // 4]
    return float(np.max(np.linalg.norm(last - before, axis=1) / np.linalg.norm(last, axis=1)))


def median_zeros(zeros: np.ndarray) -> np.ndarray:
    """Per joint, the median |z| over the second half of the samples (``zeros``: (K, n))."""
    return np.median(np.abs(zeros[len(zeros) // 2:]), axis=0)


# -- the judges -----------------------------------------------------------------------------------------------

def _converges(s: dict, change: float) -> bool:
    return s.get("diverged_at_s") is None and math.isfinite(change) and change <= CONVERGED_REL


def _change_text(s: dict, change: float) -> str:
    if s.get("diverged_at_s") is not None:
        return f"parameters still moving when it diverged (last-quarter change {change:.3f})"
    return f"last-quarter parameter change {change:.3f}"


def judge_t14(runs: dict[str, dict], changes: dict[str, float]) -> tuple[str, bool, str]:
    """T14: ``runs`` the summaries of :func:`state_runs` by controller, ``changes`` their
    :func:`parameter_change`."""
    parts = [f"{c}: {_fmt(runs[c])}, {_change_text(runs[c], changes[c])}" for c in SECT_3_10 + BESIDE if c in runs]
    measured = "; ".join(parts)
    reasons = []
    for c in SECT_3_10:
        if runs[c]["verdict"] != "fails":
            reasons.append(f"{c} does not fail ({_fmt(runs[c])})")
        if _converges(runs[c], changes[c]):
            reasons.append(f"{c}'s parameters converge (they change by {changes[c]:.3f} <= {CONVERGED_REL:g} over "
                           "the last quarter" + (", while its control fails" if runs[c]["verdict"] == "fails" else "")
                           + ")")
    return measured, not reasons, "; ".join(reasons)


def judge_t15(zeros_median: np.ndarray, s: dict, beside: tuple[float, np.ndarray, dict] | None = None
              ) -> tuple[str, bool, str]:
    """T15: ``zeros_median`` per joint (:func:`median_zeros`) of the DAPC run summarised by ``s``; ``beside``
    (guess factor, its zeros, its summary): a run at a guess where DAPC does not fail, reported, not judged."""
    nmp = [j + 1 for j, z in enumerate(zeros_median) if z > 1.0]
    measured = (f"median |z| of the identified zeros, joints 1-{len(zeros_median)}: "
                + ", ".join(f"{z:.3f}" for z in zeros_median) + f" (run: {_fmt(s)})")
    if beside is not None:
        f, z, sb = beside
        measured += (f"; beside, at guess factor {f:.3g} ({_fmt(sb)}): " + ", ".join(f"{x:.3f}" for x in z))
    if nmp:
        return measured + f"; non-minimum phase: joint(s) {', '.join(map(str, nmp))}", True, ""
    return measured, False, "every joint's identified zero lies inside the unit circle (median over the second half)"


def window(results: dict[float, dict]) -> list[float]:
    """The guess factors at which the run does not fail, in order."""
    return [f for f in sorted(results) if results[f]["verdict"] != "fails"]


def _window_text(c: str, w: list[float], total: int) -> str:
    if not w:
        return f"{c}: fails at every factor of {total}"
    return f"{c}: does not fail at {len(w)} of {total} factors, {w[0]:.3g} to {w[-1]:.3g} (span x{w[-1] / w[0]:.3g})"


def judge_t16(by_controller: dict[str, dict[float, dict]]) -> tuple[str, bool, str]:
    """T16: per controller, the summaries by guess factor (:data:`GUESS_FACTORS`)."""
    parts, reasons = [], []
    for c, results in by_controller.items():
        w = window(results)
        parts.append(_window_text(c, w, len(results)))
        if c not in SECT_3_10:
            continue
        if not w:
            best = min(results.items(), key=lambda kv: _effective(kv[1]))
            reasons.append(f"{c} fails at every guess tried (best {_fmt(best[1])} at factor {best[0]:.3g}), so no "
                           "window of guesses that works exists: its failure is not the guess's")
        elif w[-1] > SENSITIVE_SPAN * w[0]:
            reasons.append(f"{c} works over a factor {w[-1] / w[0]:.3g} of the guess, more than {SENSITIVE_SPAN:g}")
    return "; ".join(parts), not reasons, "; ".join(reasons)


def t16_spread(by_member: dict[int, dict[str, dict[float, dict]]]) -> str:
    """T16 over ensemble members (``by_member``: member -> controller -> factor -> summary): per controller,
    at each factor where some member does not fail, how many do; the text reported beside the verdict."""
    members = sorted(by_member)
    parts = []
    for c in by_member[members[0]]:
        counts = {f: sum(by_member[m][c][f]["verdict"] != "fails" for m in members) for f in by_member[members[0]][c]}
        works = [f"{f:.3g} ({k}/{len(members)})" for f, k in sorted(counts.items()) if k]
        parts.append(f"{c}: " + (", ".join(works) if works else "every member fails at every factor"))
    return f"over {len(members)} ensemble members ({PERTURBATION}), the factors where members do not fail: " + \
        "; ".join(parts)


def _effective(s: dict) -> float:
    e = s.get("max_abs_error_rad")
    return math.inf if s.get("diverged_at_s") is not None or e is None or not math.isfinite(e) else float(e)


def robustness(results: list[dict]) -> tuple[int, int, float]:
    """(runs without divergence, runs that track, median max |e| with diverged = inf) over one condition set."""
    stable = sum(1 for s in results if s.get("diverged_at_s") is None and math.isfinite(_effective(s)))
    tracks = sum(1 for s in results if s["verdict"] == "tracks")
    return stable, tracks, float(np.median([_effective(s) for s in results]))


def _robust_text(name: str, r: tuple[int, int, float], total: int) -> str:
    med = "inf" if not math.isfinite(r[2]) else f"{r[2]:.3f} rad"
    return f"{name}: {r[0]}/{total} stable, {r[1]}/{total} track, median max |e| {med}"


def judge_t17(by_algorithm: dict[str, list[dict]], actc: str) -> tuple[str, bool, str]:
    """T17: per algorithm, its summaries over the condition set; ``actc`` the row judged (an ACTC algorithm);
    the other ACTC algorithms (another identifier) are not its rivals."""
    scores = {a: robustness(rs) for a, rs in by_algorithm.items()}
    total = len(by_algorithm[actc])
    measured = "; ".join(_robust_text(a, r, total) for a, r in scores.items())
    own = scores[actc]
    rivals = {a: r for a, r in scores.items() if not a.startswith("actc")}
    reasons = [f"{a} has more stable runs ({r[0]} against {own[0]})" for a, r in rivals.items() if r[0] > own[0]]
    if not math.isfinite(own[2]):
        reasons.append(f"{actc} diverges in {total - own[0]} of {total} conditions, so its median max |e| is infinite")
    else:
        reasons += [f"{a}'s median max |e| {r[2]:.3f} rad is not larger than {own[2]:.3f} rad" for a, r in rivals.items()
                    if r[2] <= own[2]]
    return measured, not reasons, "; ".join(reasons)


def t17_spread(by_seed: dict[int, dict[str, list[dict]]], actc: str) -> str:
    """T17's verdict over noise seeds: ``by_seed`` the condition set's summaries per seed (the noise-free
    conditions are the same in each), per algorithm; the text reported beside the registered seed's verdict."""
    held = [seed for seed, by_alg in by_seed.items() if judge_t17(by_alg, actc)[1]]
    seeds = sorted(by_seed)
    return (f"over noise seeds {seeds[0]}-{seeds[-1]} (the registered verdict is seed {NOISE_SEED}'s) the reading "
            f"holds for {len(held)} of {len(seeds)}")


def judge_t18(by_controller: dict[str, list[dict]], actc: list[dict] | None = None) -> tuple[str, bool, str]:
    """T18: per non-adaptive controller, its summaries over the conditions; ``actc`` the same conditions'
    ACTC runs, reported beside."""
    parts, reasons = [], []
    for c, results in by_controller.items():
        off = [s for s in results if s["verdict"] != "tracks"]
        parts.append(f"{c}: tracks in {len(results) - len(off)} of {len(results)} conditions"
                     + (f", worst {_fmt(max(results, key=_effective))}" if results else ""))
        if not off:
            reasons.append(f"{c} tracks in every condition (worst {_fmt(max(results, key=_effective))})")
    if actc:
        parts.append(f"beside: actc tracks in {sum(s['verdict'] == 'tracks' for s in actc)} of {len(actc)}")
    return "; ".join(parts), not reasons, "; ".join(reasons)
