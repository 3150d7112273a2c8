"""The Chapter 3 claims T14-T18 (docs/chapter3.md): each judge on constructed inputs, the state log they read,
and the reading strings written from the judges' constants."""

from __future__ import annotations

import math

import numpy as np
import pytest

from archsim.experiments import chapter3_claims as c3
from archsim.loop import registry
from archsim.loop.config import LoopConfig


def run(verdict: str, error: float = 0.1, diverged: float | None = None, failure: str | None = None) -> dict:
    return {"verdict": verdict, "max_abs_error_rad": error, "diverged_at_s": diverged, "failure": failure,
            "speed_m_s": 1.447}


FAIL = run("fails", 0.5, diverged=0.2, failure="tracking error beyond 1 rad")


# -- T14 ----------------------------------------------------------------------------------------------------------

def test_t14_agrees_when_all_three_fail_with_moving_parameters():
    runs = {c: FAIL for c in c3.SECT_3_10}
    _, agrees, why = c3.judge_t14(runs, {c: 0.05 for c in c3.SECT_3_10})  # diverged: still moving, whatever the change
    assert agrees and why == ""


def test_t14_a_completed_failing_run_with_settled_parameters_disagrees():
    runs = {**{c: FAIL for c in c3.SECT_3_10}, "pidc": run("fails", 0.43)}
    changes = {c: 0.3 for c in c3.SECT_3_10} | {"pidc": 0.009}
    _, agrees, why = c3.judge_t14(runs, changes)
    assert not agrees and "pidc's parameters converge" in why and "while its control fails" in why


def test_t14_a_controller_that_tracks_disagrees():
    runs = {c: FAIL for c in c3.SECT_3_10} | {"gstc": run("tracks", 0.03)}
    _, agrees, why = c3.judge_t14(runs, {c: 0.5 for c in c3.SECT_3_10})
    assert not agrees and "gstc does not fail" in why


def test_parameter_change_is_the_worst_joints_over_the_last_quarter():
    theta = np.ones((8, 2, 4))
    theta[-1, 1] = 2.0                      # joint 2 doubles between sample 5 (3K/4 - 1) and the last
    assert c3.parameter_change(theta) == pytest.approx(0.5)
    assert math.isnan(c3.parameter_change(theta[:3]))


# -- T15 ----------------------------------------------------------------------------------------------------------

def test_t15_one_joint_outside_the_unit_circle_is_non_minimum_phase():
    measured, agrees, _ = c3.judge_t15(np.array([0.9, 1.2, 0.5]), FAIL)
    assert agrees and "joint(s) 2" in measured
    _, agrees, why = c3.judge_t15(np.array([0.9, 0.99, 0.5]), FAIL)
    assert not agrees and "inside the unit circle" in why


def test_t15_reports_the_run_beside_without_judging_it():
    measured, agrees, _ = c3.judge_t15(np.array([0.9, 0.8]), FAIL, beside=(0.125, np.array([1.5, 1.0]), FAIL))
    assert not agrees and "beside, at guess factor 0.125" in measured and "1.500, 1.000" in measured


def test_the_guess_is_the_sampled_double_integrator_with_its_zero_on_the_unit_circle():
    # b0 = b1: the zero-order-hold image of 1 / (D s^2) has its zero at z = -1 (Astrom, Hagander and Sternby
    # 1984), whatever D: identification error moves it to either side of the circle (docs/chapter3.md, T15).
    from archsim.algorithms import dapc

    z = dapc.identified_zeros(dapc.initial_theta(np.array([0.5, 3.0, 40.0]), 0.016, 1.0))
    np.testing.assert_array_equal(z, [-1.0, -1.0, -1.0])


def test_median_zeros_reads_the_second_half():
    z = np.array([[5.0], [5.0], [0.5], [0.7]])
    assert c3.median_zeros(z)[0] == pytest.approx(0.6)


# -- T16 ----------------------------------------------------------------------------------------------------------

def _guesses(working: dict[float, str]) -> dict[float, dict]:
    return {f: run(working.get(f, "fails"), 0.04 if f in working else 0.5) for f in c3.GUESS_FACTORS}


def test_guess_grid_is_two_per_octave_with_the_windows_ends():
    assert len(c3.GUESS_FACTORS) == 19 and c3.GUESS_FACTORS[0] == 0.01 and c3.GUESS_FACTORS[-1] == 100.0
    assert 1.0 in c3.GUESS_FACTORS and 0.0625 in c3.GUESS_FACTORS and 16.0 in c3.GUESS_FACTORS
    octave = [f for f in c3.GUESS_FACTORS if 1.0 <= f <= 2.0]
    assert octave == [1.0, math.sqrt(2.0), 2.0]


def test_t16_narrow_windows_agree_wide_or_empty_ones_do_not():
    narrow = _guesses({1.0: "tracks", 2.0: "degraded"})
    by = {c: narrow for c in c3.SECT_3_10}
    _, agrees, _ = c3.judge_t16(by)
    assert agrees
    wide = _guesses({f: "tracks" for f in c3.GUESS_FACTORS if 0.25 <= f <= 4.0})
    _, agrees, why = c3.judge_t16(by | {"gstc": wide})
    assert not agrees and "gstc works over a factor 16" in why
    _, agrees, why = c3.judge_t16(by | {"dapc": _guesses({})})
    assert not agrees and "dapc fails at every guess" in why


def test_t16_ppst_is_reported_not_judged():
    narrow = _guesses({1.0: "tracks"})
    measured, agrees, _ = c3.judge_t16({**{c: narrow for c in c3.SECT_3_10}, "ppst": _guesses({})})
    assert agrees and "ppst: fails at every factor of 19" in measured


def test_t16_spread_counts_the_members_that_work_at_each_factor():
    from archsim.loop.ensemble import MEMBER_KEY

    g = math.sqrt(2.0) / 8.0                      # 0.177, a factor of the grid
    works, fails = _guesses({0.125: "tracks", g: "degraded"}), _guesses({0.125: "tracks"})
    by_member = {0: {"dapc": works, "pidc": _guesses({})}, 1: {"dapc": fails, "pidc": _guesses({})}}
    text = c3.t16_spread(by_member)
    assert "over 2 ensemble members" in text and "dapc: 0.125 (2/2), 0.177 (1/2)" in text
    assert "pidc: every member fails at every factor" in text
    cfg = c3.loop_runs(LoopConfig())[c3.member_label("gstc", 2.0, 3)]
    assert cfg.get(MEMBER_KEY) == 3 and cfg.get("controller.gstc.guess_factor") == 2.0


# -- T17 ----------------------------------------------------------------------------------------------------------

def test_t17_actc_most_stable_and_most_accurate_agrees():
    by = {"actc/kalman": [run("tracks", 0.03)] * 3 + [run("degraded", 0.1)],
          "capc": [run("tracks", 0.04)] * 2 + [FAIL] * 2,
          "actc/thesis": [FAIL] * 4}             # another ACTC: not a rival of actc/kalman
    measured, agrees, why = c3.judge_t17(by, "actc/kalman")
    assert agrees, why
    assert "actc/kalman: 4/4 stable, 3/4 track" in measured


def test_t17_a_rival_with_more_stable_runs_or_a_smaller_median_disagrees():
    by = {"actc/thesis": [FAIL] * 2 + [run("tracks", 0.03)] * 2, "capc": [run("degraded", 0.1)] * 4}
    _, agrees, why = c3.judge_t17(by, "actc/thesis")
    assert not agrees and "capc has more stable runs (4 against 2)" in why and "median max |e| is infinite" in why
    by["actc/thesis"] = [run("tracks", 0.03)] * 2 + [run("degraded", 0.08)] * 2
    _, agrees, why = c3.judge_t17(by, "actc/thesis")
    assert agrees, why
    by["capc"] = [run("tracks", 0.02)] * 4
    _, agrees, why = c3.judge_t17(by, "actc/thesis")
    assert not agrees and why == "capc's median max |e| 0.020 rad is not larger than 0.055 rad"


def test_t17_spread_counts_the_seeds_where_the_reading_holds():
    good = {"actc/kalman": [run("tracks", 0.03)] * 2, "capc": [FAIL] * 2}
    bad = {"actc/kalman": [FAIL] * 2, "capc": [run("tracks", 0.03)] * 2}
    text = c3.t17_spread({0: good, 1: bad, 2: good}, "actc/kalman")
    assert text.endswith("the reading holds for 2 of 3") and "seeds 0-2" in text
    seeded = c3.loop_runs(LoopConfig())[c3.seed_label("capc", 2.5, 5.0, 3)]
    assert (seeded.seed, seeded.noise_rad, seeded.payload_kg) == (3, max(c3.NOISES_RAD), 5.0)


def test_robustness_counts_a_diverged_run_as_infinite():
    stable, tracks, median = c3.robustness([FAIL, FAIL, run("tracks", 0.01)])
    assert (stable, tracks) == (1, 1) and median == math.inf


# -- T18 ----------------------------------------------------------------------------------------------------------

def test_t18_each_non_adaptive_controller_must_miss_somewhere():
    ok = [run("tracks", 0.02)] * 6
    some = ok[:5] + [run("degraded", 0.1)]
    _, agrees, _ = c3.judge_t18({"pid": some, "pid-gravity": some, "ct": some}, ok)
    assert agrees
    measured, agrees, why = c3.judge_t18({"pid": some, "pid-gravity": some, "ct": ok}, ok)
    assert not agrees and why.startswith("ct tracks in every condition") and "beside: actc tracks in 6 of 6" in measured


# -- the runs and their readings ----------------------------------------------------------------------------------

def test_the_runs_cover_every_condition_once():
    runs = c3.loop_runs(LoopConfig())
    n17 = len(c3.DISCUSSED) * len(c3.SPEEDS_M_S) * len(c3.PAYLOADS_KG) * (len(c3.NOISES_RAD) + len(c3.SPREAD_SEEDS))
    n18 = (len(c3.NON_ADAPTIVE) + 1) * len(c3.SPEEDS_M_S) * len(c3.PAYLOADS_KG)
    n16 = len(c3.SECT_3_10 + c3.BESIDE) * len(c3.GUESS_FACTORS) * c3.GUESS_MEMBERS
    assert len(runs) == n16 + n17 + n18
    cfg = runs[c3.guess_label("dapc", 0.125)]
    assert cfg.controller == "dapc" and cfg.get("controller.dapc.guess_factor") == 0.125 and cfg.speed_m_s is None
    ct = runs[c3.condition_label("T18", "ct", 2.5, 5.0, 0.0)]
    assert ct.model_scale == 0.8 and ct.payload_kg == 5.0
    noisy = runs[c3.condition_label("T17", "actc/thesis", 4.25, 0.0, 0.001)]
    assert (noisy.identifier, noisy.noise_rad, noisy.seed) == ("thesis", 0.001, c3.NOISE_SEED)


def test_readings_are_written_from_the_judges_constants():
    by = c3.CLAIM_BY_ID
    assert f"above {c3.CONVERGED_REL:g}" in by["T14"].reading
    assert "19 values" in by["T16"].reading and f"{c3.SENSITIVE_SPAN:g} x the smallest" in by["T16"].reading
    assert "12 conditions" in by["T17"].reading
    assert "ct (model masses x 0.8)" in by["T18"].reading


# -- the controller's state log -----------------------------------------------------------------------------------

def test_the_state_log_is_the_controllers_state_and_changes_nothing():
    from archsim.algorithms import dapc
    from archsim.loop.run import setup, simulate

    cfg = LoopConfig(controller="dapc", speed_m_s=1.25)
    plain, logged = simulate(cfg), simulate(cfg, record_state=True)
    np.testing.assert_array_equal(plain.q_rad, logged.q_rad)
    assert plain.ctrl_state is None and logged.ctrl_state.shape == (len(logged.tau_nm), dapc.state_size(6))
    theta = registry.controller("dapc").parameters(logged.ctrl_state, 6)
    assert theta.shape == (len(logged.tau_nm), 6, dapc.NPAR)
    consts = setup(cfg).ctrl.consts               # theta(0), the guess, after sample 0 (no update yet)
    np.testing.assert_array_equal(theta[0], consts[dapc.HEAD:dapc.HEAD + 6 * dapc.NPAR].reshape(6, dapc.NPAR))
    np.testing.assert_array_equal(dapc.identified_zeros(theta[-1]), dapc.identified_zeros(logged.ctrl_state[-1]))


@pytest.mark.parametrize("name", ["pidc", "gstc", "ppst", "dapc"])
def test_every_per_joint_self_tuner_declares_how_its_model_is_read(name):
    ctrl = registry.controller(name)
    assert ctrl.parameters is not None and ctrl.joint_graph is not None
    mod = __import__(f"archsim.algorithms.{name}", fromlist=["STRIDE"])
    state = np.arange(6 * mod.STRIDE + mod.SCRATCH, dtype=float)
    rows = ctrl.parameters(state, 6)
    assert rows.shape == (6, mod.NPAR)
    np.testing.assert_array_equal(rows[2], state[2 * mod.STRIDE:2 * mod.STRIDE + mod.NPAR])


# -- the controllers' declared windows ----------------------------------------------------------------------------

def test_every_declared_window_value_is_run_once_and_tabulated():
    from archsim.experiments import controller_windows as cw

    grids = cw.grids()
    assert {c for c, _ in grids} == {"capc", "alc", "pidc", "gstc", "ppst", "dapc"}
    runs = cw.window_runs(LoopConfig())
    assert len(runs) == sum(len([v for v in s.values if v is not None]) for _, s in grids)
    capc_r = next(s for c, s in grids if c == "capc" and s.name == "R factor")
    cfg = runs[cw._label("capc", capc_r.key, 10.0)]
    assert cfg.controller == "capc" and cfg.get(capc_r.key) == 10.0 and cfg.speed_m_s is None
    results = {k: run("fails") for k in runs} | {cw._label("capc", capc_r.key, 0.1): run("tracks", 0.01)}
    rows = cw.windows(results)
    row = next(r for r in rows if r["controller"] == "capc" and r["setting"] == "R factor")
    assert row["works"] == [0.1] and row["verdicts"][row["values"].index(0.1)] == "tracks"
    text = "\n".join(cw.markdown(rows))
    assert "| capc | R factor | 0.1 |" in text and "| alc | P(0) | nowhere |" in text
