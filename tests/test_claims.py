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
