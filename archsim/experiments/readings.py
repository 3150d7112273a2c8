"""What each judged claim checks, in words, written from the constants its judge uses.

A reading is never typed beside its judge: the thresholds (:data:`archsim.loop.metrics.THRESHOLDS`),
the lags, speeds and rates (:mod:`archsim.experiments.claims`), the tolerances and ranges of
workloads/experiments/thesis.toml, the control graph and the lag reading all come from where the
judge reads them, so a changed constant changes the text with the verdict.  The Chapter 4 claims'
readings take the tolerance, the noise and the paths from :mod:`archsim.experiments.openloop`, T13's
speeds from :mod:`archsim.experiments.split_claim`.
"""

from __future__ import annotations

from archsim.experiments import claims
from archsim.loop.metrics import THRESHOLDS

#: What each lag reading means, as the readings state it (docs/algorithms.md, "Lag modes").
LAG_READINGS = {
    "literal": "lag read literally (Sect. 5.3.2: identifier steps 1-2 on the state N samples old, 6-7 on the newest; "
               "the law on Theta(k-N))",
    "compensated": "lag compensated (the innovation corrected to the newest Theta, P from P(k-N); the law on "
                   "Theta(k-N))",
    "controller": "controller's lag only (the identifier unlagged; the law on Theta(k-N))",
}


def _tracks() -> str:
    return (f"tracks (max |e| <= {THRESHOLDS.tracks_rad:g} rad over the arm, joints 1-3, and over the wrist, "
            "joints 4-6, the two panels of the thesis's figures)")


def _fails() -> str:
    return f"fails (max |e| > {THRESHOLDS.fails_rad:g} rad over the arm or the wrist, or diverged)"


def _list(values) -> str:
    values = [f"{v:g}" for v in values]
    return ", ".join(values[:-1]) + " and " + values[-1] if len(values) > 1 else values[0]


def reading(claim_id: str, mode: str, ref: dict) -> str | None:
    """The reading of a judged claim (its id as in claims.json, ``mode`` its lag reading); None: the claim's own."""
    base, _, variant = claim_id.partition(" (")
    variant = variant.rstrip(")")
    lag = "; " + LAG_READINGS[mode] if mode in LAG_READINGS else ""
    if base in ("T8", "T10", "T11", "T12", "T13"):
        return _chapter4_reading(base)
    if base in ("T1", "T2"):
        speed = claims.T1_SPEED if base == "T1" else claims.T2_SPEED
        return f"at {speed:g} m/s with no lag the run {_tracks()}"
    if base == "T3":
        lags = claims.PIPELINE_LAGS
        return (f"at {claims.T3_SPEED:g} m/s: lags N = {_list(lags[:3])} each {_tracks()}, and N = "
                f"{_list(lags[3:])} each {_fails()}" + lag)
    if base == "T4":
        low, *high = claims.T4_SPEEDS
        return (f"N = {claims.T4_LAG} does not fail at {low:g} m/s; at {_list(high)} m/s it is degraded or fails "
                f"({THRESHOLDS.tracks_rad:g} rad < max |e|, or worse) and ranks worse than no lag at the same speed"
                + lag)
    if base == "T5":
        how = ("updates skipped, the model still discretised at T" if variant.startswith("skip")
               else "the identifier's own period M T")
        return (f"with the identifier every M = {_list(claims.REDUCED_RATES)} samples ({variant.split(',')[0]} "
                f"reading: {how}) and the controller every sample, every run {_fails()}, while updating every "
                "sample does not fail")
    if base == "T6":
        c = ref["control"]
        return (f"the RLS task graph's per-step counts for n = 6 equal Table 5.1's rows (divisions counted with "
                f"multiplications, as the table does); the control law's counts, {variant} graph, within "
                f"{c['tolerance']:.0%} of 'about {c['mult']} + {c['add']}'")
    if base == "T7":
        a = ref["array"]
        reading_name, graph = (v.strip() for v in variant.split(","))
        u_lo, u_hi = a["unit_us"]
        tol = a["unit_tolerance"]
        band = f"{u_lo:g}-{u_hi:g} us" + (f" (+-{tol:.0%})" if tol else " (no tolerance: the range is the claim)")
        what = ("every processor's work of a sample within a period" if reading_name == "throughput"
                else "every processor's work within a period and the torque out within a period of its sample")
        p_lo, p_hi = a["processors"]
        return (f"{reading_name} reading ({what}), control by {graph}: the largest unit time at which {a['pes']} "
                f"PEs + 1 control processor fit lies in {band}, and at {u_lo:g} and {u_hi:g} us the fewest PEs "
                f"that fit lie in {p_lo}-{p_hi} (DES of {a['config']})")
    if base == "T9":
        speeds = _list(ref["pipeline"]["high_speeds_m_s"])
        if variant.startswith("thesis timing"):
            timing = (f"under the thesis's own timing (Sect. 5.3.3): the array with no lag and no delay, the "
                      f"pipeline with lag N = {ref['pipeline']['lag']} and no delay")
        else:
            timing = (f"under the Timing the DES of each architecture ({ref['array']['config']}, "
                      f"{ref['pipeline']['config']}) gives for the identifier it runs")
        return (f"at {speeds} m/s the array's run ranks better than the pipeline's (verdict first, then max |e|; "
                f"two failed runs rank equal), {timing}" + lag)
    return None


def _chapter4_reading(base: str) -> str:
    """T8, T10-T12 (identification under the stabilising servo) and T13, from their judges' constants."""
    from archsim.experiments import openloop, split_claim  # noqa: PLC0415 - openloop imports the claims' judges

    tol, sigma = openloop.TRACKS_REL, openloop.NOISE_RAD
    if base == "T8":
        return (f"with sigma = {sigma:g} rad the median relative error of D or P over the run's second half is above "
                f"{tol:g} while the noise-free run's is at most {tol:g} (the noise is what spoils it); judged on the "
                "settled excitation, also run on the thesis-like move, and marked as depending on the excitation "
                "where the two differ")
    if base == "T10":
        return f"noise-free, the median relative error of each of D, Q and P over the run's second half is at most {tol:g}"
    if base == "T11":
        return ("first a power check: where the neglected terms (rms |C' V|) are below the position model's own "
                "one-step error (rms, the arm's own parameters), the test cannot see them and the verdict is "
                f"inconclusive; else noise-free, the Koivo-Guo model's D errs more than {tol:g} (median, second half) "
                f"while the position model's errs at most {tol:g} (neglecting the Coriolis terms is what biases it)")
    if base == "T12":
        return (f"the property judged: from the noise-free to the noisy run (sigma = {sigma:g} rad) the "
                f"model-reference identifier's median relative error of each of D, Q, P (second half) moves by at "
                f"most {tol:g}; the RLS's move with the same known blocks is reported beside")
    speeds = ", ".join(f"{v:g}" for v in split_claim.SPEEDS)
    return (f"noise-free, no lag, at {speeds} m/s: the decomposition (kalman-split) tracks at none, while the full "
            "model (kalman) tracks at one at least; a speed where the split tracks refutes it")
