"""The claims' judges on constructed inputs: each reading decides as written, whatever the simulations give."""

from archsim.experiments.claims import judge_t4


def run(speed, verdict, error, diverged=None, failure=None):
    return {"speed_m_s": speed, "verdict": verdict, "max_abs_error_rad": error, "diverged_at_s": diverged,
            "failure": failure}


def t4(low, high35, high425, base35, base425):
    return judge_t4({"T4.v1.25": low, "T4.v3.5": high35, "T4.v4.25": high425,
                     "T4.N0.v3.5": base35, "T4.N0.v4.25": base425})


def test_three_failing_runs_do_not_agree_with_t4():
    fail = lambda v: run(v, "fails", 0.002, diverged=0.06, failure="Kalman covariance lost positive definiteness")  # noqa: E731
    _, agrees, why = t4(fail(1.25), fail(3.5), fail(4.25), run(3.5, "tracks", 0.019), run(4.25, "tracks", 0.021))
    assert not agrees and "already fails at 1.25 m/s" in why


def test_n2_fine_at_low_speed_and_degraded_above_3_5_agrees():
    _, agrees, why = t4(run(1.25, "tracks", 0.04), run(3.5, "degraded", 0.10), run(4.25, "degraded", 0.14),
                        run(3.5, "tracks", 0.019), run(4.25, "tracks", 0.021))
    assert agrees and why == ""


def test_no_worse_than_without_the_lag_is_not_agreement():
    # degraded with N = 2, but no lag is just as degraded at that speed: the lag is not what degrades it
    _, agrees, why = t4(run(1.25, "degraded", 0.15), run(3.5, "degraded", 0.15), run(4.25, "fails", 0.3),
                        run(3.5, "degraded", 0.16), run(4.25, "fails", 0.25))
    assert not agrees and "3.50 m/s" in why and "4.25 m/s" in why


def test_windows_say_where_in_the_grid_a_claim_holds():
    from archsim.experiments.windows import describe, grid

    settings = grid("kalman")
    assert describe("kalman", settings, [False, False, True, True, False]) == \
        "holds at 2 of 5 settings of R factor: R factor=10000; R factor=1e+06"
    assert describe("kalman", settings, [True] * 5).startswith("holds at every setting of R factor (5: {1, 100,")
    assert describe("kalman", settings, [False] * 5) == \
        "holds at no setting of R factor (of 5: {1, 100, 10000, 1e+06, 1e+08})"


def test_the_windows_judge_each_setting_with_the_claims_own_judge():
    from archsim.experiments import claims, closed_loop, windows
    from archsim.loop.config import LoopConfig

    ref = claims.thesis_numbers()
    labels = [label for label, _, _ in windows.window_configs("kalman", LoopConfig(lag_mode="literal"), ref)]

    def summary(label, good):
        speed = 1.25 if "v1.25" in label or "T3" in label else 3.5
        if ".T4.v" in label and "N0" not in label:  # N = 2: fine at low speed, degraded above
            if "v1.25" in label:  # N = 2 at low speed: tracks where good, fails elsewhere
                return {**(run(speed, "tracks", 0.04) if good else run(speed, "fails", 0.5)), **timing}
            return {**run(speed, "degraded", 0.1), **timing}
        return {**run(speed, "tracks", 0.02), **timing}

    timing = {"lag_samples": 0, "control_delay_s": 0.0, "gain_max": 0.5}

    runs = {}
    for i, values in enumerate(windows.grid("kalman")):
        prefix = f"W.{windows.setting_name('kalman', values)}."
        runs.update({label: summary(label, i < 2) for label in labels if label.startswith(prefix)})
    out = {(w["lag_mode"], w["claim"]): w for w in windows.windows("kalman", runs, ref)}
    assert out[("literal", "T4")]["holds"] == [True, True, False, False, False]
    assert out[("controller", "T4 (controller lag)")]["holds"] == [True, True, False, False, False]
    assert out[("compensated", "T3 (compensated)")]["window"].startswith("holds at no setting of R factor")
    assert set(closed_loop.readings("kalman")) == {w["lag_mode"] for w in out.values()}


# --- Chapter 4 (Sect. 4.2-4.4): readings on the identified parameters' relative errors -----------------

def errs(d, q=None, p=None):
    out = {"D": d}
    if q is not None:
        out.update(Q=q, P=p)
    return out


def test_t10_needs_every_one_of_d_q_p_within_the_threshold():
    from archsim.experiments.claims import judge_t10

    variation = errs(0.04, 0.05, 0.08)
    assert judge_t10(errs(0.05, 0.08, 0.09), 0.1, variation)[1:] == (True, "")
    _, agrees, why = judge_t10(errs(0.05, 0.3, 0.09), 0.1, variation)
    assert not agrees and why.startswith("Q err(s) more than 0.1") and "the estimates" in why
    # where the actual parameters themselves move more than the threshold, that is the stated reason
    assert "floor" in judge_t10(errs(0.05, 0.08, 0.3), 0.1, errs(0.04, 0.05, 0.2))[2]


def test_t8_is_the_noise_turning_tracking_into_not_tracking():
    from archsim.experiments.claims import judge_t8

    assert judge_t8(errs(0.05, 0.5, 0.5), errs(0.4, 0.6, 0.7), 0.1)[1]              # D spoiled by the noise
    _, agrees, why = judge_t8(errs(0.2, 0.1, 0.5), errs(0.4, 0.2, 0.7), 0.1)        # already off noise-free
    assert not agrees and "already" in why
    _, agrees, why = judge_t8(errs(0.05, 0.05, 0.05), errs(0.06, 0.2, 0.07), 0.1)   # Q is not what Fig. 4.4 plots
    assert not agrees and "still" in why


def test_t11_is_the_koivo_guo_model_off_where_the_position_model_tracks():
    from archsim.experiments.claims import judge_t11

    assert judge_t11(errs(0.05), errs(0.3), 0.1)[1]
    assert "does not bias it" in judge_t11(errs(0.05), errs(0.06), 0.1)[2]
    assert "too" in judge_t11(errs(0.2), errs(0.3), 0.1)[2]


def test_t11_power_check_is_inconclusive_where_the_neglected_terms_are_below_the_models_error():
    from archsim.experiments.claims import judge_t11

    weak = {"neglected_rad": 1.6e-4, "model_error_rad": 1.7e-4}
    strong = {"neglected_rad": 4.2e-4, "model_error_rad": 3.1e-4}
    measured, agrees, why = judge_t11(errs(0.05), errs(0.3), 0.1, weak)  # the verdict would be "agrees" without it
    assert agrees is None and why.startswith("inconclusive") and "below" in measured
    measured, agrees, why = judge_t11(errs(0.05), errs(0.3), 0.1, strong)
    assert agrees is True and "above" in measured
    assert judge_t11(errs(0.4), errs(0.5), 0.1, strong)[1] is False


def test_t12_judges_how_the_noise_moves_the_model_reference_bias():
    from archsim.experiments.claims import judge_t12

    # model reference: noise-free -> noisy moves D, Q, P by at most 0.1: the cited property holds
    measured, agrees, why = judge_t12(errs(0.16, 0.18, 0.70), errs(0.15, 0.20, 0.75), errs(0.16, 0.18, 0.65),
                                      errs(0.16, 0.16, 1.35), 0.1)
    assert agrees and why == "" and "moves D -0.010, Q +0.020, P +0.050" in measured and "P +0.700" in measured
    # P's bias grows by 0.30 under the noise: not unbiased, though less than the RLS's 0.70
    _, agrees, why = judge_t12(errs(0.16, 0.18, 0.70), errs(0.15, 0.20, 1.00), errs(0.16, 0.18, 0.65),
                               errs(0.16, 0.16, 1.35), 0.1)
    assert not agrees and "error of P by more than 0.1" in why and "less than it moves the RLS's" in why


def test_a_chapter4_verdict_that_differs_on_the_thesis_like_move_is_marked():
    from archsim.experiments.claims import on_both_paths

    measured, agrees, why = on_both_paths(("a", True, ""), ("b", False, "noise-free, D already errs"))
    assert agrees is True and "[depends on the excitation]" in measured
    assert "agrees on the settled excitation, disagrees on the thesis-like move (noise-free, D already errs)" in why
    measured, agrees, why = on_both_paths(("a", False, "x"), ("b", False, "y"))
    assert "depends" not in measured and why == "x"


def test_t5_needs_the_every_sample_identifier_to_work():
    from archsim.experiments.claims import judge_t5

    def t5(base):
        runs = {f"T5.skip.M{m}": run(1.5, "fails", 0.5, diverged=0.5, failure="x") for m in (2, 3, 5)}
        return judge_t5({**runs, "T5.base": base}, "skip")

    assert t5(run(1.5, "degraded", 0.1))[1:] == (True, "")
    _, agrees, why = t5(run(1.5, "fails", 0.3, diverged=1.3, failure="torque beyond 1e5 N m"))
    assert not agrees and why.startswith("updating every sample already fails")


def split_run(verdict, error, arm=0.01):
    s = run(1.25, verdict, error)
    s["max_error_rad"] = "[%r, %r, %r, %r, %r, %r]" % (arm, arm, arm, error, error, error)  # as the store keeps it
    return s


def t13(pairs):
    """T13 from (full, split) (verdict, error) pairs at split_claim.SPEEDS."""
    from archsim.experiments.claims import _fmt
    from archsim.experiments.split_claim import FULL, SPEEDS, SPLIT, judge_t13

    results = {}
    for v, (full, split) in zip(SPEEDS, pairs):
        results[f"T13.{FULL}.v{v}"] = split_run(*full)
        results[f"T13.{SPLIT}.v{v}"] = split_run(*split)
    return judge_t13(results, {v: (0.25, (0, 4)) for v in SPEEDS}, _fmt)


def test_t13_the_split_failing_where_the_full_model_tracks_agrees():
    measured, agrees, why = t13([(("tracks", 0.01), ("degraded", 0.14)), (("tracks", 0.02), ("fails", 0.35)),
                                 (("tracks", 0.02), ("fails", 0.38))])
    assert agrees and why == ""
    assert "joints 1-3 0.010, joints 4-6 0.140" in measured and "coupling 0.25 (joints 1, 5)" in measured


def test_t13_one_speed_where_both_track_refutes_it():
    measured, agrees, why = t13([(("tracks", 0.01), ("tracks", 0.04)), (("tracks", 0.02), ("fails", 0.35)),
                                 (("tracks", 0.02), ("fails", 0.38))])
    assert not agrees and "1.25 m/s" in why and "apart" in why


def test_t13_the_split_tracking_where_the_full_model_does_not_refutes_it_too():
    _, agrees, why = t13([(("tracks", 0.01), ("degraded", 0.1)), (("degraded", 0.06), ("fails", 0.4)),
                          (("fails", 0.3), ("tracks", 0.03))])
    assert not agrees and "4.25 m/s" in why


def test_t13_needs_the_full_model_to_track_somewhere():
    _, agrees, _ = t13([(("degraded", 0.06), ("fails", 0.3)), (("degraded", 0.06), ("fails", 0.3)),
                        (("tracks", 0.05), ("fails", 0.3))])
    assert agrees  # one speed of contrast is enough
    _, agrees, why = t13([(("fails", 0.3), ("fails", 0.3))] * 3)
    assert not agrees and "none of the speeds" in why
