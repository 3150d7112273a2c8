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


def test_windows_are_described_as_ranges_over_the_values_tried():
    from archsim.experiments.windows import describe

    values = (1e-10, 1e-9, 1e-8, 4e-8, 1e-7)
    assert describe(values, [False, False, True, True, False], "alpha") == \
        "holds for alpha in [1e-08, 4e-08] (of 1e-10 ... 1e-07)"
    assert describe(values, [True, False, False, True, False], "alpha") == \
        "holds for alpha in {1e-10} and {4e-08} (of 1e-10 ... 1e-07)"
    assert describe(values, [False] * 5, "alpha") == "holds for no alpha in 1e-10 ... 1e-07"


def test_the_windows_judge_each_setting_with_the_claims_own_judge():
    from archsim.experiments import windows

    def t4_runs(prefix, low_verdict):
        runs = {f"{prefix}T4.v1.25": run(1.25, low_verdict, 0.04), f"{prefix}T4.v3.5": run(3.5, "degraded", 0.1),
                f"{prefix}T4.v4.25": run(4.25, "degraded", 0.14), f"{prefix}T4.N0.v3.5": run(3.5, "tracks", 0.02),
                f"{prefix}T4.N0.v4.25": run(4.25, "tracks", 0.02)}
        lags = {f"{prefix}T3.N{n}": run(1.25, "fails", 0.5) for n in (0, 3, 4, 5, 6, 7)}
        return {**runs, **lags}

    _, _, values = windows.SETTINGS["kalman"]
    runs = {}
    for i, v in enumerate(values):
        for mode in windows.MODES:
            runs.update(t4_runs(f"W.{mode}.{v:g}.", "tracks" if i < 2 else "fails"))
    out = {(w["lag_mode"], w["claim"]): w for w in windows.windows("kalman", runs)}
    assert out[("literal", "T4")]["holds"] == [True, True, False, False, False]
    assert out[("compensated", "T3")]["window"].startswith("holds for no R factor")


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


def test_t12_needs_the_model_reference_to_track_under_noise_and_reports_its_bias_against_rls():
    from archsim.experiments.claims import judge_t12

    measured, agrees, why = judge_t12(errs(0.5, 0.7, 1.4), errs(0.16, 0.16, 1.35), errs(0.05, 0.06, 0.08),
                                      errs(0.05, 0.05, 0.07), 0.1)
    assert agrees and why == "" and "D +0.450" in measured and "D +0.110" in measured
    _, agrees, why = judge_t12(errs(0.5, 0.7, 1.4), errs(0.16, 0.16, 1.35), errs(0.16, 0.2, 1.0),
                               errs(0.16, 0.18, 0.7), 0.1)
    assert not agrees and "D, Q, P err more than 0.1" in why and "for Q more than the RLS's" in why and "noise-free" in why


def test_t5_needs_the_every_sample_identifier_to_work():
    from archsim.experiments.claims import judge_t5

    def t5(base):
        runs = {f"T5.skip.M{m}": run(1.5, "fails", 0.5, diverged=0.5, failure="x") for m in (2, 3, 5)}
        return judge_t5({**runs, "T5.base": base}, "skip")

    assert t5(run(1.5, "degraded", 0.1))[1:] == (True, "")
    _, agrees, why = t5(run(1.5, "fails", 0.3, diverged=1.3, failure="torque beyond 1e5 N m"))
    assert not agrees and why.startswith("updating every sample already fails")
