"""The thesis's claims T1-T13 (docs/reproduction.md), the runs that test them, and how each is judged.

Every judgement uses the one set of verdict thresholds of :mod:`archsim.loop.metrics`
(tracks <= 0.05 rad, fails > 0.2 rad or diverged), fixed before any result was
seen; the reading of each claim's words as a condition on verdicts is written
down here and in docs/reproduction.md, once, for both identifiers.  A claim
that archsim does not reproduce gets an ``explanation`` built from the
measured numbers.  The Chapter 4 claims (T8, T10-T12) judge identified
parameters instead of tracking errors, with one threshold of their own
(:data:`archsim.experiments.openloop.TRACKS_REL`, a relative error of 0.1).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from archsim.algorithms.control_graph import MODEL_STEPS, actc_graph, control_graph
from archsim.algorithms.rls_graph import rls_graph
from archsim import schema
from archsim.arch import build_plan, load_config, run_plan
from archsim.des.keepup import ALL_VERDICTS, VERDICT as KEEPUP_VERDICT
from archsim.errors import ConfigError
from archsim.loop.algorithm import Algorithm
from archsim.loop.run import LoopConfig
from archsim.loop.metrics import THRESHOLDS, lag_gain_bound
from archsim.loop.timing import Timing
from archsim.workloads import ROOT

#: The experiment file's schema: :func:`archsim.schema.experiment_table` with Table 5.1's rows, the RLS graph's steps.
EXPERIMENT = schema.experiment_table(tuple(rls_graph(1).names))
IDENTIFIERS = ("thesis", "kalman")
PIPELINE_LAGS = (3, 4, 5, 6, 7)
REDUCED_RATES = (2, 3, 5)
#: The speeds the closed-loop claims are run at (m/s): T1, T2 (Sect. 4.1.3), T3 and T4 (Sect. 5.3.2).
T1_SPEED, T2_SPEED, T3_SPEED = 1.5, 4.25, 1.25
T4_SPEEDS = (1.25, 3.5, 4.25)
T4_LAG = 2


@dataclass(frozen=True)
class Claim:
    id: str
    section: str
    thesis: str
    reading: str  # the condition archsim checks, in words


CLAIMS = (
    Claim("T1", "4.1.3, Fig. 4.1", "ACTC tracks the six-joint PUMA 600 at 1.5 m/s maximum linear speed",
          "verdict at 1.5 m/s, no lag, is tracks"),
    Claim("T2", "4.1.3, Fig. 4.2", "ACTC still tracks at 4.25 m/s",
          "verdict at 4.25 m/s, no lag, is tracks"),
    Claim("T3", "5.3.2, Fig. 5.4", "pipelining with N = 3, 4, 5 tracks satisfactorily up to 1.25 m/s; N = 6 and 7 fail to track",
          "at 1.25 m/s: N = 3, 4, 5 track and N = 6, 7 fail"),
    Claim("T4", "5.3.2", "above 3.5 m/s tracking degrades even with N = 2",
          "N = 2 does not fail at 1.25 m/s; at 3.5 and 4.25 m/s it is degraded or fails and worse than no lag at "
          "the same speed"),
    Claim("T5", "5.3.2", "identifier updated every N samples, controller every sample at 60 Hz: unsuccessful",
          "with the identifier every M = 2, 3, 5 samples at the nominal speed, every run fails, while updating every "
          "sample does not fail"),
    Claim("T6", "5.1, 5.2, Table 5.1", "Table 5.1 operation counts; control ~500 multiplications + ~500 additions",
          "the task graph's per-step counts for n = 6 equal Table 5.1's rows; the control law's counts are within 20% of 500"),
    Claim("T7", "5.3.1", "array: 5-8 processors needed; with 6 PEs + 1 control processor a unit of computation must take 25-30 us to fit 16 ms",
          "the largest unit time at which 6 PEs + 1 control processor meet 16 ms lies in 25-30 us (+-20%); at 25-30 us the fewest PEs that meet 16 ms lies in 5-8"),
    Claim("T8", "4.3, Fig. 4.4", "with measurement noise sigma = 0.001 rad the RLS estimates of the position-output model "
          "(4.31), identified open loop on the three-joint PUMA 560, do not track the actual parameters",
          "with sigma = 0.001 rad the median relative error of D or P over the run's second half is above 0.1 "
          "while the noise-free run's is at most 0.1 (the noise is what spoils it); judged on the settled "
          "excitation, also run on the thesis-like move, and marked as depending on the excitation where the two differ"),
    Claim("T9", "5.3.3", "the array processor tracks better than the pipeline at high speed",
          "at 3.5 and 4.25 m/s the array's max |e| is below the pipeline's (both under the Timing their DES produces)"),
    Claim("T10", "4.2, Fig. 4.3", "noise-free, the position-output model (4.22)-(4.35) identified open loop on the "
          "three-joint PUMA 560 tracks the actual parameters",
          "noise-free, the median relative error of each of D, Q and P over the run's second half is at most 0.1"),
    Claim("T11", "4.4, Fig. 4.6", "the Koivo-Guo model (3.7), which neglects Coriolis and centrifugal terms, identified "
          "open loop on the PUMA 560, does not track the actual parameters",
          "first a power check: where the neglected terms (rms |C' V|) are below the position model's own one-step "
          "error (rms, the arm's own parameters), the test cannot see them and the verdict is inconclusive; else "
          "noise-free, the Koivo-Guo model's D errs more than 0.1 (median, second half) while the position model's "
          "errs at most 0.1 (neglecting the Coriolis terms is what biases it)"),
    Claim("T12", "4.3.1", "a cited property, not an experiment the thesis reports: the model-reference technique "
          "(Landau 1976) gives asymptotically unbiased estimates under measurement noise",
          "the property judged: from the noise-free to the noisy run (sigma = 0.001 rad) the model-reference "
          "identifier's median relative error of each of D, Q, P (second half) moves by at most 0.1; the RLS's "
          "move with the same known blocks is reported beside"),
    Claim("T13", "4.1.4", "separating the arm (joints 1-3) and the wrist (4-6) into two independent models is not "
          "possible for the PUMA, by observation of the D-matrix: a full-order model has to be used",
          "noise-free, no lag, at 1.25, 2.5, 4.25 m/s: the decomposition (kalman-split) tracks at none, while the full "
          "model (kalman) tracks at one at least; a speed where the split tracks refutes it"),
)

CLAIM_BY_ID = {c.id: c for c in CLAIMS}


def loop_runs(identifier: str, base: LoopConfig | None = None) -> dict[str, LoopConfig]:
    """The closed-loop runs of claims T1-T5 for one identifier, keyed by a label."""
    base = base or LoopConfig(lag_mode="literal")  # Sect. 5.3.2 as written
    cfg = replace(base, controller="actc", identifier=identifier)
    runs = {
        "T1": replace(cfg, speed_m_s=T1_SPEED),
        "T2": replace(cfg, speed_m_s=T2_SPEED),
        "T3.N0": replace(cfg, speed_m_s=T3_SPEED),
    }
    for n in PIPELINE_LAGS:
        runs[f"T3.N{n}"] = replace(cfg, speed_m_s=T3_SPEED, timing=Timing(lag_samples=n))
    for speed in T4_SPEEDS:
        runs[f"T4.v{speed}"] = replace(cfg, speed_m_s=speed, timing=Timing(lag_samples=T4_LAG))
        runs[f"T4.N0.v{speed}"] = replace(cfg, speed_m_s=speed)  # the same speed, no lag
    runs["T5.base"] = cfg
    for mode in ("skip", "period"):
        for m in REDUCED_RATES:
            runs[f"T5.{mode}.M{m}"] = replace(cfg, timing=Timing(id_every=m, id_mode=mode))
    return runs


def _fmt(s: dict) -> str:
    if s["verdict"] == KEEPUP_VERDICT:  # nothing was simulated: no error to give
        return f"{KEEPUP_VERDICT} (falls behind {s['drift_s'] * 1e3:.1f} ms a sample)"
    if s.get("diverged_at_s") is not None:  # its max |e| is up to where it stopped, not a tracking error
        return f"diverged at {s['diverged_at_s']:.2f} s, fails" + _panels(s, " up to then")
    return f"{s['max_abs_error_rad']:.3f} rad {s['verdict']}" + _panels(s)


def _panels(s: dict, when: str = "") -> str:
    """`` (arm 0.010, wrist 0.013)``: max |e| over the arm and the wrist (the thesis's figures' panels (a), (b));
    '-' for an empty group, nothing if the summary has neither."""
    if s.get("max_abs_error_arm_rad") is None and s.get("max_abs_error_wrist_rad") is None:
        return ""
    def cell(v):
        return "-" if v is None or v != v else f"{v:.3f}"
    return f" (arm {cell(s.get('max_abs_error_arm_rad'))}, wrist {cell(s.get('max_abs_error_wrist_rad'))}{when})"


def judge_t1_t2(claim: str, s: dict) -> tuple[str, bool, str]:
    agrees = s["verdict"] == "tracks"
    measured = ("" if s.get("diverged_at_s") is not None else "max |e| ") + f"{_fmt(s)} at {s['speed_m_s']:.2f} m/s"
    why = "" if agrees else _why_not_tracking(s)
    return measured, agrees, why


def judge_t3(runs: dict[str, dict]) -> tuple[str, bool, str]:
    verdicts = {n: runs[f"T3.N{n}"]["verdict"] for n in PIPELINE_LAGS}
    base = runs["T3.N0"]
    measured = "; ".join(f"N={n}: {_fmt(runs[f'T3.N{n}'])}" for n in PIPELINE_LAGS) + f" (no lag: {_fmt(base)})"
    agrees = all(verdicts[n] == "tracks" for n in (3, 4, 5)) and all(verdicts[n] == "fails" for n in (6, 7))
    if agrees:
        return measured, True, ""
    reasons = []
    if base["verdict"] != "tracks":
        reasons.append(f"this identifier does not track even without lag ({_fmt(base)}), so no lag can 'track satisfactorily'")
    tolerated = [n for n in PIPELINE_LAGS if verdicts[n] != "fails"]
    if tolerated:
        reasons.append(f"lags that do not fail: N = {', '.join(map(str, tolerated))}")
    failing = [n for n in (3, 4, 5) if verdicts[n] == "fails"]
    g = runs["T3.N0"].get("gain_max")
    for n in failing:
        s = runs[f"T3.N{n}"]
        how = _why_not_tracking(s) if s.get("diverged_at_s") is not None else f"max |e| {s['max_abs_error_rad']:.3f} rad > 0.2 rad"
        side = "above" if g is not None and g >= lag_gain_bound(n) else "below"
        gtxt = f"; the unlagged run's gain g = {g:.2f} is {side} the lag bound {lag_gain_bound(n):.2f}" if g is not None else ""
        reasons.append(f"N = {n} fails ({how}){gtxt}")
    diverged = [n for n in PIPELINE_LAGS if runs[f"T3.N{n}"].get("diverged_at_s") is not None]
    if diverged == [6, 7]:
        reasons.append("in terms of stability the thesis's pattern holds: N = 3, 4, 5 do not diverge, N = 6, 7 do")
    survivors = [n for n in (6, 7) if verdicts[n] != "fails"]
    if survivors:
        reasons.append(f"N = {', '.join(map(str, survivors))} do not fail")
    return measured, False, "; ".join(reasons)


def judge_t4(runs: dict[str, dict]) -> tuple[str, bool, str]:
    """T4, read as written: N = 2 is fine at 1.25 m/s (it must not fail there), and above 3.5 m/s N = 2
    degrades tracking: at 3.5 and 4.25 m/s it is degraded or fails and does worse than no lag at the same
    speed.  Three failing runs are not agreement: a claim about N = 2 at high speed needs N = 2 to work at
    low speed, and a comparison with no lag to say the lag is what degrades."""
    low = runs["T4.v1.25"]
    high = [runs["T4.v3.5"], runs["T4.v4.25"]]
    base = {s["speed_m_s"]: s for s in (runs["T4.N0.v3.5"], runs["T4.N0.v4.25"])}
    measured = ("N=2: " + "; ".join(f"{s['speed_m_s']:.2f} m/s {_fmt(s)}" for s in [low, *high])
                + " (no lag: " + "; ".join(f"{v:.2f} m/s {_fmt(s)}" for v, s in base.items()) + ")")
    if low["verdict"] == "fails":
        return measured, False, "N = 2 already fails at 1.25 m/s: " + _why_not_tracking(low)
    worse = [s for s in high if s["verdict"] in ("degraded", "fails") and _rank(s) > _rank(base[s["speed_m_s"]])]
    if len(worse) == len(high):
        return measured, True, ""
    fine = [s for s in high if s not in worse]
    return measured, False, ("with N = 2 at " + ", ".join(f"{s['speed_m_s']:.2f} m/s" for s in fine)
                             + " tracking is not worse than without the lag (or still tracks)")


def judge_t5(runs: dict[str, dict], mode: str) -> tuple[str, bool, str]:
    picked = {m: runs[f"T5.{mode}.M{m}"] for m in REDUCED_RATES}
    measured = f"{mode} reading: " + "; ".join(f"M={m}: {_fmt(s)}" for m, s in picked.items())
    base = runs["T5.base"]
    measured += f" (every sample: {_fmt(base)})"
    if base["verdict"] == "fails":  # "unsuccessful" contrasts with updating every sample, which must then work
        return measured, False, "updating every sample already fails: " + _why_not_tracking(base)
    agrees = all(s["verdict"] == "fails" for s in picked.values())
    if agrees:
        return measured, True, ""
    ok = [m for m, s in picked.items() if s["verdict"] != "fails"]
    why = f"M = {', '.join(map(str, ok))} do not fail in the '{mode}' reading"
    worst = max(picked[m]["max_abs_error_rad"] for m in ok)
    if worst <= 1.2 * base["max_abs_error_rad"]:
        why += (f": updating every sample errs {base['max_abs_error_rad']:.3f} rad and every M samples at most "
                f"{worst:.3f} rad, so this identifier's adaptation contributes little to the loop either way")
    elif mode == "skip":
        why += f": the model stays discretised at T, so skipped updates only slow the identifier (at most {worst:.3f} rad against {base['max_abs_error_rad']:.3f})"
    return measured, False, why


def _rank(s: dict) -> tuple[int, float]:
    """Order runs by verdict, then by error; two failed runs rank equal (neither tracks)."""
    order = ALL_VERDICTS.index(s["verdict"])
    return order, (0.0 if s["verdict"] in ("fails", KEEPUP_VERDICT) else s["max_abs_error_rad"])


def _why_not_tracking(s: dict) -> str:
    if s["verdict"] == KEEPUP_VERDICT:
        return _fmt(s)
    if s.get("diverged_at_s") is not None:
        return f"diverged at {s['diverged_at_s']:.2f} s ({s['failure']})"
    return f"max |e| {s['max_abs_error_rad']:.3f} rad is above the {THRESHOLDS.tracks_rad:g} rad 'tracks' threshold"


def printed_d() -> tuple[tuple[float, ...], tuple[tuple[str, ...], ...]]:
    """Sect. 3.11's configuration (deg) and the D printed with it, as printed (6 x 6 strings), from thesis.toml."""
    p = load_experiment("thesis")["printed_d"]
    return tuple(float(x) for x in p["q_deg"]), tuple(tuple(p[f"row{i}"]) for i in range(1, 7))


def load_experiment(name_or_path: str = "thesis") -> dict:
    """An experiment file (shipped name or path), checked against :data:`EXPERIMENT`.

    Also checked: both architectures exist and load, and each ``[low, high]``
    pair is ordered.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = ROOT / "experiments" / f"{name_or_path}.toml"
    where = str(path)
    data = schema.validate(schema.read_toml(path), EXPERIMENT, where)
    for table in ("array", "pipeline"):
        try:
            load_config(data[table]["config"])
        except ConfigError as exc:
            raise ConfigError(f"{table}.config", data[table]["config"], f"a valid architecture ({exc})", where) from None
    for key in ("unit_us", "processors"):
        low, high = data["array"][key]
        if low > high:
            raise ConfigError(f"array.{key}", data["array"][key], "[low, high] with low <= high", where)
    return data


def thesis_numbers() -> dict:
    """The thesis's own numbers (workloads/experiments/thesis.toml), validated."""
    return load_experiment("thesis")


#: T6 and T7 are judged with both control graphs: the thesis's law (the explicit inverse of A' that
#: Sect. 5.2's "approximately 500" counts) and the elimination the loop's kernel computes and the DES
#: schedules by default (algorithms/control_graph.py).
CONTROL_GRAPHS = ("explicit inverse", "elimination")


def _control(graph: str, n: int):
    return control_graph(n) if graph == "explicit inverse" else actc_graph(n)


@dataclass(frozen=True)
class _ExplicitInverse(Algorithm):
    """The same algorithm with the thesis's control law scheduled: A'^-1 formed (model rate), then applied."""

    def control_graph(self, n: int):
        return control_graph(n)

    @property
    def model_steps(self) -> tuple[str, ...]:
        return MODEL_STEPS


def judge_t6(n: int = 6, graph: str = "explicit inverse") -> tuple[str, bool, str]:
    """Table 5.1 and the control count against the task graphs (counts derived from n and p)."""
    ref = thesis_numbers()
    table = {k: v for k, v in ref["table_5_1"].items() if k not in ("source", "total")}
    rls = rls_graph(n)
    mismatched = []
    for step, (mult, add) in table.items():
        ops = rls.step(step).ops
        if (ops.mult + ops.div, ops.add) != (mult, add):
            mismatched.append(f"step {step}: {ops.mult + ops.div}/{ops.add} vs {mult}/{add}")
    tot = rls.total
    ctl = _control(graph, n).total
    c = ref["control"]
    ctl_ok = abs(ctl.mult + ctl.div - c["mult"]) <= c["tolerance"] * c["mult"] and abs(ctl.add - c["add"]) <= c["tolerance"] * c["add"]
    measured = (f"RLS {tot.mult + tot.div} mult (incl. {tot.div} div) + {tot.add} add, every row "
                f"{'equal' if not mismatched else 'NOT equal'}; control ({graph}) {ctl.mult + ctl.div} mult "
                f"(incl. {ctl.div} div) + {ctl.add} add")
    notes = []
    t_mult, t_add = ref["table_5_1"]["total"]
    row_sum = sum(m for m, _ in table.values())
    if t_mult != row_sum:
        notes.append(f"Table 5.1's printed multiplication total {t_mult} is not the sum of its rows ({row_sum})")
    agrees = not mismatched and ctl_ok
    why = "; ".join(mismatched + ([] if ctl_ok else [f"control count ({graph}) outside {c['tolerance']:.0%} of "
                                                     f"{c['mult']}+{c['add']}"]))
    if notes:
        measured += " (" + "; ".join(notes) + ")"
    return measured, agrees, why


def _array_meets(path: str, pes: int, unit_us: float, samples: int = 4,
                 graph: str = "elimination") -> tuple[bool, float]:
    """Does the array with ``pes`` PEs meet its period at ``unit_us``?  (deadline_met, latency_s)"""
    cfg = load_config(path).with_unit(unit_us)
    cfg = replace(cfg, opts={**cfg.opts, "pes": pes})
    if graph == "explicit inverse":
        a = cfg.algorithm
        cfg = cfg.with_algorithm(_ExplicitInverse(a.controller, a.identifier, a.lag_mode))
    res = run_plan(build_plan(cfg), cfg, samples)
    return bool(res.deadline_met), float(res.to_dict()["latency_s"])


def _fits(path: str, pes: int, unit_us: float, reading: str, graph: str = "elimination") -> bool:
    """T7's two readings of "all the computations must be done within 16 ms" (Sect. 5.2, 5.3.1):
    ``throughput``, every processor's work of a sample within a period (the schedule's deadline);
    ``latency``, the torque out within T of its sample as well."""
    met, latency_s = _array_meets(path, pes, unit_us, graph=graph)
    return met if reading == "throughput" else met and latency_s <= load_config(path).period_s + 1e-12


def judge_t7(reading: str = "throughput", graph: str = "elimination") -> tuple[str, bool, str]:
    """The largest unit time for 6 PEs + 1 control processor, and the fewest PEs at 25-30 us, in one reading,
    with one control graph (:data:`CONTROL_GRAPHS`) scheduled."""
    ref = thesis_numbers()["array"]
    path, pes = ref["config"], ref["pes"]
    lo, hi = 1.0, 200.0
    if not _fits(path, pes, lo, reading, graph):
        return f"{pes} PEs miss 16 ms even at {lo} us", False, "the array cannot meet its period at any unit time tried"
    while hi - lo > 0.05:  # bisection on the unit time (both readings are monotone in it)
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _fits(path, pes, mid, reading, graph) else (lo, mid)
    fewest = {}
    for unit in ref["unit_us"]:
        fewest[unit] = next((k for k in range(1, 35) if _fits(path, k, unit, reading, graph)), None)
    u_lo, u_hi = ref["unit_us"]
    tol = ref["unit_tolerance"]
    p_lo, p_hi = ref["processors"]
    unit_ok = (1 - tol) * u_lo <= lo <= (1 + tol) * u_hi
    count_ok = all(v is not None and p_lo <= v <= p_hi for v in fewest.values())
    what = "every processor's work within 16 ms" if reading == "throughput" else "the torque within 16 ms of its sample"
    measured = (f"{reading}, control by {graph}: {pes} PEs + 1 control processor fit ({what}) up to a unit of {lo:.1f} us; fewest PEs "
                "that fit: " + ", ".join(f"{v if v is not None else 'none of 1-34'} at {u:g} us" for u, v in fewest.items()))
    reasons = []
    if not unit_ok:
        ops = rls_graph(6).total
        band = f"{u_lo:g}-{u_hi:g} us" + (f" +-{tol:.0%}" if tol else "")
        reasons.append(f"the break-even unit {lo:.1f} us is outside {band}: archsim's derived op counts "
                       f"({ops.mult + ops.div} mult incl. div + {ops.add} add) and bus costs are its own, "
                       "the thesis's timing assumptions are not given")
    if not count_ok:
        reasons.append(f"fewest PEs {fewest} outside {p_lo}-{p_hi}")
    return measured, unit_ok and count_ok, "; ".join(reasons)


def _errs(e: dict) -> str:
    return ", ".join(f"{k} {v:.3f}" for k, v in e.items())


def judge_t8(clean: dict, noisy: dict, tracks: float) -> tuple[str, bool, str]:
    """T8: the noise turns D or P (the elements Fig. 4.4 plots) from tracking to not tracking."""
    measured = f"median relative error, noise-free: {_errs(clean)}; sigma = 0.001 rad: {_errs(noisy)}"
    spoiled = [k for k in ("D", "P") if clean[k] <= tracks < noisy[k]]
    if spoiled:
        return measured, True, ""
    already = [k for k in ("D", "P") if clean[k] > tracks]
    if already:
        return measured, False, (f"noise-free, {', '.join(already)} already err(s) more than {tracks:g}, so the "
                                 "noise cannot be what keeps them from tracking; "
                                 + _noise_effect(clean, noisy))
    return measured, False, f"with the noise D and P still err at most {tracks:g}; " + _noise_effect(clean, noisy)


def on_both_paths(settled: tuple[str, bool, str], move: tuple[str, bool, str]) -> tuple[str, bool, str]:
    """A Chapter 4 judgement on the settled excitation, with the thesis-like move's beside it.

    The verdict is the settled excitation's (fixed before the move was run); where the move's differs the
    claim is marked as depending on the excitation, with the move's reason."""
    measured = f"settled excitation: {settled[0]}; thesis-like move: {move[0]}"
    if settled[1] == move[1]:
        return measured, settled[1], settled[2]
    verdict = lambda a: "inconclusive" if a is None else ("agrees" if a else "disagrees")  # noqa: E731
    note = (f"depends on the excitation: {verdict(settled[1])} on the settled excitation, {verdict(move[1])} on the "
            "thesis-like move" + (f" ({move[2]})" if move[2] else ""))
    return measured + " [depends on the excitation]", settled[1], "; ".join(x for x in (settled[2], note) if x)


def _noise_effect(clean: dict, noisy: dict) -> str:
    return "the noise changes the errors by " + ", ".join(f"{k} x{noisy[k] / clean[k]:.2f}" for k in clean if k in noisy)


def judge_t10(clean: dict, tracks: float, variation: dict) -> tuple[str, bool, str]:
    """T10: noise-free, every one of D, Q, P within ``tracks``."""
    measured = f"median relative error, noise-free: {_errs(clean)}"
    off = [k for k, v in clean.items() if v > tracks]
    if not off:
        return measured, True, ""
    floor = [k for k in off if variation[k] > tracks]
    why = f"{', '.join(off)} err(s) more than {tracks:g}; along the run the actual parameters vary by {_errs(variation)}"
    if floor:
        return measured, False, why + (f" (median distance from their mean): for {', '.join(floor)} more than {tracks:g}, "
                                       "the floor for an identifier with lambda = 1, whose memory is the whole run")
    return measured, False, why + (", so even their mean over the run would be within the threshold: the estimates, "
                                   "not the parameters' motion, are off")


def power_check(power: dict) -> tuple[bool, str]:
    """Whether T11 can see what it tests: the neglected terms above the position model's own error."""
    seen = power["neglected_rad"] > power["model_error_rad"]
    return seen, (f"neglected terms rms {power['neglected_rad']:.2e} rad {'above' if seen else 'below'} the position "
                  f"model's own one-step error {power['model_error_rad']:.2e} rad")


def judge_t11(position: dict, koivo: dict, tracks: float, power: dict | None = None) -> tuple[str, bool | None, str]:
    """T11: the Koivo-Guo model's D does not track where the position model's does; ``None`` = inconclusive.

    ``power`` (:func:`archsim.experiments.openloop.power`): where the terms the Koivo-Guo model neglects are
    below the position model's own error, the experiment cannot tell the two models apart: inconclusive."""
    measured = f"D's median relative error, noise-free: Koivo-Guo {koivo['D']:.3f}, position model {position['D']:.3f}"
    if power is not None:
        seen, text = power_check(power)
        measured += f" (power check: {text})"
        if not seen:
            return measured, None, ("inconclusive: the terms the Koivo-Guo model neglects are below the position model's "
                                    "own discretisation error, so this run cannot show what neglecting them does")
    if position["D"] <= tracks < koivo["D"]:
        return measured, True, ""
    if koivo["D"] <= tracks:
        return measured, False, f"the Koivo-Guo model's D errs at most {tracks:g}: neglecting the Coriolis terms does not bias it here"
    return measured, False, (f"the position model's D errs more than {tracks:g} too, so the neglected Coriolis terms "
                             "are not what keeps the Koivo-Guo model from tracking")


def judge_t12(mr_clean: dict, mr_noisy: dict, rls_clean: dict, rls_noisy: dict, tracks: float) -> tuple[str, bool, str]:
    """T12, the property the thesis cites (Landau 1976): the noise adds no bias to the model-reference estimates.

    Judged per D, Q, P as the change of the median relative error from the noise-free to the noisy run
    (at most ``tracks``); the RLS with the same known blocks (``rls_*``) is reported beside."""
    def moves(clean: dict, noisy: dict) -> dict:
        return {k: noisy[k] - clean[k] for k in noisy}

    mr, rls = moves(mr_clean, mr_noisy), moves(rls_clean, rls_noisy)
    signed = lambda d: ", ".join(f"{k} {v:+.3f}" for k, v in d.items())  # noqa: E731
    measured = (f"noise-free -> sigma = 0.001 rad, median relative error: model reference {_errs(mr_clean)} -> "
                f"{_errs(mr_noisy)} (moves {signed(mr)}); RLS with 2I, I known {_errs(rls_clean)} -> {_errs(rls_noisy)} "
                f"(moves {signed(rls)})")
    off = [k for k, v in mr.items() if abs(v) > tracks]
    if not off:
        return measured, True, ""
    why = f"the noise moves the model-reference error of {', '.join(off)} by more than {tracks:g}"
    less = [k for k in off if abs(mr[k]) < abs(rls[k])]
    if less:
        why += f" (for {', '.join(less)} less than it moves the RLS's)"
    return measured, False, why


def _timing_text(s: dict) -> str:
    if s["verdict"] == KEEPUP_VERDICT:
        return f"{KEEPUP_VERDICT}, no Timing"
    return f"lag {s['lag_samples']}, torque {s['control_delay_s'] * 1e3:.1f} ms after its sample"


def judge_t9(array_runs: list[dict], pipeline_runs: list[dict]) -> tuple[str, bool, str]:
    parts, better = [], []
    for a, p in zip(array_runs, pipeline_runs):
        parts.append(f"{a['speed_m_s']:.2f} m/s: array {_fmt(a)}, pipeline {_fmt(p)}")
        better.append(_rank(a) < _rank(p))
    a0, p0 = array_runs[0], pipeline_runs[0]
    timing = f" (array: {_timing_text(a0)}; pipeline: {_timing_text(p0)})"
    measured = "; ".join(parts) + timing
    agrees = all(better)
    if agrees:
        return measured, True, ""
    worse = [f"{a['speed_m_s']:.2f} m/s" for a, b in zip(array_runs, better) if not b]
    if all(a["verdict"] in ("fails", KEEPUP_VERDICT) and p["verdict"] in ("fails", KEEPUP_VERDICT)
           for a, p in zip(array_runs, pipeline_runs)):
        why = "both fail at " + ", ".join(worse) + ": " + "; ".join(
            f"array {_why_not_tracking(a)}, pipeline {_why_not_tracking(p)}" for a, p in zip(array_runs, pipeline_runs))
    else:
        why = "the array does not do better at " + ", ".join(worse)
    if a0["verdict"] != KEEPUP_VERDICT and a0["control_delay_s"] > 0.5 * a0.get("period_s", 0.016):
        why += (f"; the array's controller waits for Theta(k), so its torque comes {a0['control_delay_s'] * 1e3:.1f} ms after the sample, "
                "a delay the thesis's simulation (which gave the array no lag and no delay) did not include")
    return measured, False, why
