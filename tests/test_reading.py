"""Issue 19's reading: the thesis RLS's settings rule, its windows, the arm and the wrist apart, the third lag
reading, and readings written from their judges (docs/reproduction.md, "The reading registered in advance")."""

import math

import numpy as np
import pandas as pd
import pytest

from archsim.experiments import claims, closed_loop, readings, windows
from archsim.loop.config import LoopConfig
from archsim.loop.metrics import THRESHOLDS, arm_wrist, error_metrics


def run(speed, verdict, error, diverged=None, arm=None, wrist=None):
    return {"speed_m_s": speed, "verdict": verdict, "max_abs_error_rad": error, "diverged_at_s": diverged,
            "failure": "x" if diverged is not None else None, "max_abs_error_arm_rad": arm if arm is not None else error,
            "max_abs_error_wrist_rad": wrist if wrist is not None else error, "gain_max": 0.5, "lag_samples": 0,
            "control_delay_s": 0.0, "drift_s": 0.0}


# --- The windows span both settings ------------------------------------------------------------------------

def test_the_thesis_rls_windows_contain_the_rules_setting_and_sect_2_7s():
    grid = windows.grid("thesis")
    assert (None, None) in grid                       # the rule's alpha and lambda
    s27 = closed_loop.sect_2_7(6)
    assert (s27["identifier.thesis.alpha"], s27["identifier.thesis.lambda"]) in grid   # Sect. 2.7: 1000 I, 1
    assert (1000.0, 1.0) in grid                      # Sect. 2.7 (thesis) as the expectation, not the code's constant
    assert len(grid) == 27


def test_the_window_runs_are_set_up_at_the_rules_values_and_at_sect_2_7s():
    from archsim.algorithms.rls_rule import thesis_settings
    from archsim.loop.run import context, setup

    ref = claims.thesis_numbers()
    picked = {label: cfg for label, cfg, _ in windows.window_configs("thesis", LoopConfig(lag_mode="literal"), ref)
              if label.endswith(".T1")}
    assert len(picked) == 27
    rule = setup(picked["W.alpha=rule,lambda=rule.T1"]).ident.reference
    s27 = setup(picked["W.alpha=1000,lambda=1.T1"]).ident.reference
    cfg = picked["W.alpha=rule,lambda=rule.T1"]
    want = thesis_settings(context(cfg.robot, cfg.trajectory, cfg.speed_m_s, cfg.timing.period_s), cfg.model_scale,
                           5.0, cfg.omega_rad_s, cfg.substep_s)
    assert (rule.alpha, rule.lam) == (float(want.alpha), float(want.lam))
    assert (s27.alpha, s27.lam) == (1000.0, 1.0)
    assert 0.0 < rule.lam < 1.0  # the commanded path moves the nominal Theta: the rule forgets


def test_every_closed_loop_claim_gets_a_window_judged_by_its_own_judge():
    ref = claims.thesis_numbers()
    base = LoopConfig(lag_mode="literal")
    labels = [label for label, _, _ in windows.window_configs("thesis", base, ref)]
    tracking, failing = run(1.5, "tracks", 0.01), run(1.5, "fails", 0.5, diverged=0.3)
    runs = {}
    for values in windows.grid("thesis"):
        prefix = f"W.{windows.setting_name('thesis', values)}."
        good = values == (1e-8, 0.99)   # only here does every run track
        for label in labels:
            if label.startswith(prefix):
                runs[label] = tracking if good else failing
    out = {w["claim"]: w for w in windows.windows("thesis", runs, ref)}
    for claim in ("T1", "T2", "T3", "T4", "T5 (skip)", "T5 (period)", "T9 (thesis timing)", "T9 (DES timing)",
                  "T3 (compensated)", "T3 (controller lag)", "T4 (controller lag)", "T9 (DES timing, controller lag)"):
        assert claim in out, claim
    assert out["T1"]["holds"].count(True) == 1 and "alpha=1e-08,lambda=0.99" in out["T1"]["window"]
    assert out["T3"]["holds"] == [False] * 27            # tracking at every lag: N = 6, 7 must fail
    assert out["T3 (controller lag)"]["lag_mode"] == "controller"
    assert out["T5 (skip)"]["window"].startswith("holds at no setting")


# --- The thesis RLS's rule -----------------------------------------------------------------------------------

def test_the_rule_on_a_constructed_path():
    from archsim.algorithms.rls_rule import thesis_rule

    n, p = 1, 3  # Theta rows: identity, A', B'
    k = 11
    path = np.zeros((k, p, n))
    path[:, 0, 0] = 1.0
    path[:, 1, 0] = 2.0 + 0.01 * np.arange(k)   # A' drifts 0.01 a sample, 0.1 in all
    path[:, 2, 0] = 5.0                          # B' does not move
    payload = path[0].copy()
    payload[2, 0] = 5.2                          # the payload moves B' by 0.2
    s = thesis_rule(path, payload, np.array([1e-4]))
    # prior variances / r: A' 0.1^2 / 1e-4 = 100, B' 0.2^2 / 1e-4 = 400; the mean over A', B' (not the identity)
    assert float(s.alpha) == pytest.approx(250.0)
    # N_eff = sqrt(500 / (0.01^2 / 1e-4)) = sqrt(500): the samples over which Theta moves by its uncertainty
    assert float(s.n_eff) == pytest.approx(math.sqrt(500.0))
    assert float(s.lam) == pytest.approx(1.0 - 1.0 / math.sqrt(500.0))
    still = path.copy()
    still[:, 1, 0] = 2.0
    assert float(thesis_rule(still, payload, np.array([1e-4])).lam) == 1.0  # time-invariant: Sect. 2.7's lambda


# --- Arm and wrist apart ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("n, arm, wrist", [(6, [0, 1, 2], [3, 4, 5]), (3, [0, 1, 2], []), (2, [0, 1], []),
                                           (7, [0, 1, 2], [3, 4, 5, 6])])
def test_the_arm_is_the_first_three_joints_and_the_wrist_the_rest(n, arm, wrist):
    a, w = arm_wrist(n)
    assert (list(a), list(w)) == (arm, wrist)
    e = np.zeros((4, n))
    e[2, :] = -np.arange(1, n + 1) / 100.0
    m = error_metrics(e, np.zeros((4, n)))
    assert m["max_abs_error_arm_rad"] == pytest.approx(len(arm) / 100.0)
    if wrist:
        assert m["max_abs_error_wrist_rad"] == pytest.approx(n / 100.0)
    else:
        assert math.isnan(m["max_abs_error_wrist_rad"])
    assert m["max_abs_error_rad"] == max(m["max_abs_error_arm_rad"], 0 if not wrist else m["max_abs_error_wrist_rad"])


def test_the_arm_and_wrist_columns_appear_in_compare_and_sweep(tmp_path):
    from archsim.commands.sweep import METRICS
    from archsim.experiments.compare import COLUMNS, compare
    from archsim.report.tables import render

    for cols in (COLUMNS, METRICS):
        assert {"max_abs_error_arm_rad", "max_abs_error_wrist_rad"} <= set(cols)
    df = compare(["array_thesis"], tmp_path / "store", speeds=(4.25,), samples=8,
                 base=LoopConfig(identifier="thesis"), overrides={"identifier": "thesis"})
    r = df.iloc[0]
    assert r["keeps_up"]
    per_joint = __import__("json").loads(r["max_error_rad"])
    assert r["max_abs_error_arm_rad"] == max(per_joint[:3])
    assert r["max_abs_error_wrist_rad"] == max(per_joint[3:])
    csv = pd.read_csv(__import__("io").StringIO(render(df, COLUMNS, "csv")))
    assert csv["max_abs_error_wrist_rad"].iloc[0] == pytest.approx(r["max_abs_error_wrist_rad"])


def test_the_judges_report_the_arm_and_the_wrist():
    measured, agrees, _ = claims.judge_t1_t2("T1", run(1.5, "degraded", 0.09, arm=0.02, wrist=0.09))
    assert "arm 0.020, wrist 0.090" in measured and not agrees
    assert "wrist 0.650 up to then" in claims.judge_t1_t2("T1", run(1.5, "fails", 0.65, 1.2, 0.14, 0.65))[0]


# --- The third lag reading -----------------------------------------------------------------------------------------

def test_the_controller_lag_reading_is_judged_for_t3_t4_and_t9_only():
    ref = claims.thesis_numbers()
    runs = closed_loop.runs("thesis", LoopConfig(lag_mode="literal"), "controller", ref)
    assert {label.split(".")[1] for label in runs} == {"T3", "T4", "T9", "T9t"}
    assert {cfg.lag_mode for cfg, _ in runs.values()} == {"controller"}
    assert closed_loop.mode_of("T9 (DES timing, controller lag)") == "controller"


def test_the_controller_lag_reading_runs_the_identifier_unlagged():
    """Controller lag N: the identifier's Theta is the unlagged run's, sample by sample; the law reads it N old."""
    from dataclasses import replace

    from archsim.loop.run import simulate
    from archsim.loop.timing import Timing

    cfg = LoopConfig(identifier="thesis", speed_m_s=1.25, lag_mode="controller").with_values(
        {"identifier.thesis.alpha": 1e-8, "identifier.thesis.lambda": 1.0})
    lagged = simulate(replace(cfg, timing=Timing(lag_samples=3)), record_theta=True)
    # the first 3 samples: the law has Theta(0) in both, so the runs agree there; the identifier's update at
    # k = 1 is on the same data, unlagged in both
    plain = simulate(cfg, record_theta=True)
    np.testing.assert_array_equal(lagged.theta[1], plain.theta[1])
    literal = simulate(replace(cfg, lag_mode="literal", timing=Timing(lag_samples=3)), record_theta=True)
    assert lagged.summary()["config"]["lag_mode"] == "controller"
    assert not np.array_equal(literal.theta[: len(lagged.theta)][5], lagged.theta[5])


# --- Readings written from their judges ---------------------------------------------------------------------------

def test_readings_state_the_judges_numbers():
    ref = claims.thesis_numbers()
    t7 = readings.reading("T7 (throughput, explicit inverse)", "literal", ref)
    assert "+-20" not in t7 and f"{ref['array']['unit_us'][0]:g}-{ref['array']['unit_us'][1]:g} us" in t7
    assert "explicit inverse" in t7
    t6 = readings.reading("T6 (elimination)", "literal", ref)
    assert f"{ref['control']['tolerance']:.0%}" in t6 and "elimination" in t6
    timed = {c: readings.reading(c, "literal", ref) for c in ("T9 (thesis timing)", "T9 (DES timing)")}
    assert "thesis's own timing" in timed["T9 (thesis timing)"] and "DES" not in timed["T9 (thesis timing)"]
    assert "DES of each architecture" in timed["T9 (DES timing)"]
    t3 = readings.reading("T3 (controller lag)", "controller", ref)
    assert f"{THRESHOLDS.tracks_rad:g} rad" in t3 and "controller's lag only" in t3


def test_t6_and_t7_are_judged_with_both_control_graphs():
    explicit = claims.judge_t6(graph="explicit inverse")[0]
    elimination = claims.judge_t6(graph="elimination")[0]
    assert "control (explicit inverse) 487 mult" in explicit and "421 add" in explicit   # docs/architectures.md
    assert "control (elimination)" in elimination and "487" not in elimination
    # the explicit inverse is more work on the control processor: it cannot fit a larger unit
    assert claims._fits("array_thesis", 6, 30.0, "throughput", "elimination")
    assert not (claims._fits("array_thesis", 6, 40.0, "throughput", "explicit inverse")
                and not claims._fits("array_thesis", 6, 40.0, "throughput", "elimination"))


def test_the_chapter4_and_t13_readings_follow_their_judges_constants(monkeypatch):
    from archsim.experiments import openloop, readings, split_claim

    ref = claims.thesis_numbers()
    monkeypatch.setattr(openloop, "TRACKS_REL", 0.25)
    monkeypatch.setattr(openloop, "NOISE_RAD", 0.002)
    monkeypatch.setattr(split_claim, "SPEEDS", (1.0, 3.0))
    for claim_id in ("T8", "T10", "T11", "T12"):
        text = readings.reading(claim_id, "none (servo-stabilised identification)", ref)
        assert "0.25" in text and "0.1" not in text, claim_id
    assert "sigma = 0.002 rad" in readings.reading("T8", "none", ref)
    assert "at 1, 3 m/s" in readings.reading("T13", "compensated", ref)
