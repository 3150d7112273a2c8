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
