"""The closed loop: tracking with and without lag, baselines, timing effects, determinism, failures as results."""

import numpy as np
import pytest

from archsim.errors import ConfigError
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from oracle_loop import run_oracle
from archsim.loop.timing import Timing


@pytest.fixture(scope="module")
def nominal():
    return simulate(LoopConfig()).summary()


def test_actc_tracks_the_thesis_trajectory_at_its_nominal_speed(nominal):
    # Thesis 4.1.3, Fig. 4.1: ACTC tracks at ~1.5 m/s.
    assert nominal["verdict"] == "tracks"
    assert nominal["max_abs_error_rad"] <= 0.02  # the target for the default identifier
    assert 1.3 < nominal["speed_m_s"] < 1.7
    assert nominal["diverged_at_s"] is None
    assert len(nominal["max_error_rad"]) == len(nominal["rms_error_rad"]) == 6


def test_default_identifier_meets_the_target_at_exactly_1_5_m_s():
    s = simulate(LoopConfig(speed_m_s=1.5)).summary()
    assert s["verdict"] == "tracks" and s["max_abs_error_rad"] <= 0.02
    assert s["speed_m_s"] == pytest.approx(1.5)


def test_exact_model_yardstick_beats_adaptation_beats_no_adaptation(nominal):
    ct = simulate(LoopConfig(controller="ct")).summary()
    frozen = simulate(LoopConfig(identifier="frozen")).summary()
    # The exact-model yardstick: exact model ~0.006 rad at w = 10; frozen Theta ~0.3 rad.
    assert ct["max_abs_error_rad"] < 0.01
    assert ct["max_abs_error_rad"] < nominal["max_abs_error_rad"] < frozen["max_abs_error_rad"]
    assert frozen["max_abs_error_rad"] > 0.1


def test_a_large_lag_does_not_track():
    s = simulate(LoopConfig(lag_mode="literal", timing=Timing(lag_samples=10))).summary()
    assert s["verdict"] == "fails"
    s = simulate(LoopConfig(identifier="thesis", speed_m_s=1.25, timing=Timing(lag_samples=10))).summary()
    assert s["verdict"] == "fails"


def test_divergence_is_a_result_with_time_and_reason():
    s = simulate(LoopConfig(identifier="thesis").set("identifier.thesis.alpha", 1.0).set("identifier.thesis.lambda", 1.0)).summary()
    assert s["verdict"] == "fails"
    assert s["diverged_at_s"] is not None and 0 < s["diverged_at_s"] < s["duration_s"] + 1e-9
    assert s["failure"] == "tracking error beyond 1 rad"


def test_same_seed_same_numbers_different_seed_different_numbers():
    cfg = LoopConfig(noise_rad=0.001, seed=7)
    a, b = simulate(cfg), simulate(cfg)
    np.testing.assert_array_equal(a.q_rad, b.q_rad)
    np.testing.assert_array_equal(a.tau_nm, b.tau_nm)
    c = simulate(LoopConfig(noise_rad=0.001, seed=8))
    assert not np.array_equal(a.q_rad, c.q_rad)


def test_control_delay_and_reduced_rate_change_the_result():
    base = simulate(LoopConfig(controller="ct")).summary()["max_abs_error_rad"]
    late = simulate(LoopConfig(controller="ct", timing=Timing(control_delay_s=0.008))).summary()["max_abs_error_rad"]
    assert late > base
    skip = simulate(LoopConfig(timing=Timing(id_every=3, id_mode="skip"))).summary()
    period = simulate(LoopConfig(timing=Timing(id_every=3, id_mode="period"))).summary()
    assert skip["max_abs_error_rad"] != period["max_abs_error_rad"]


def test_a_tiny_delay_is_not_rounded_away_and_changes_little():
    a = simulate(LoopConfig(controller="ct", timing=Timing(control_delay_s=0.0)))
    b = simulate(LoopConfig(controller="ct", timing=Timing(control_delay_s=1e-5)))  # exact: not rounded to 0
    assert not np.array_equal(a.q_rad, b.q_rad)
    assert np.max(np.abs(a.q_rad - b.q_rad)) < 1e-4


def test_baselines_run_and_gravity_compensation_helps():
    # Independent-joint PID at the computed-torque bandwidth (w = 10 rad/s, gains from the inertia at
    # q_0) cannot hold the PUMA 600 on the thesis's path: the coupled arm drives it past 1e5 N m.
    # Gravity compensation (Craig 10.28) keeps it going longer and closer to the path.
    pid = simulate(LoopConfig(controller="pid")).summary()
    pidg = simulate(LoopConfig(controller="pid-gravity")).summary()
    for s in (pid, pidg):
        assert s["verdict"] == "fails" and s["failure"] == "torque beyond 1e5 N m"
        assert s["identifier"] is None and s["gain_max"] is None
    assert pidg["diverged_at_s"] > pid["diverged_at_s"]
    assert pidg["max_abs_error_rad"] < pid["max_abs_error_rad"]


def test_plant_backends_agree_in_closed_loop():
    # The compiled plant (fastdyn RK4) against the oracle loop on pin.aba, computed torque on the PUMA 600.
    a = simulate(LoopConfig(controller="ct"))
    b = run_oracle(LoopConfig(controller="ct"), plant_backend="pinocchio")
    np.testing.assert_allclose(a.q_rad, b.q_rad, atol=1e-9)


def test_three_joint_puma560_runs():
    s = simulate(LoopConfig(robot="puma560", trajectory="puma560")).summary()
    assert len(s["max_error_rad"]) == 3
    assert s["verdict"] == "tracks"


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"controller": "foo"}, "--controller"),
        ({"identifier": "bar"}, "--identifier"),
        ({"payload_kg": -1.0}, "--payload-kg"),
        ({"robot": "nope"}, "--robot"),
        ({"speed_m_s": 0.0}, "--speed"),
        ({"timing": Timing(lag_samples=5000)}, "--lag"),
    ],
)
def test_bad_config_names_the_key(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        simulate(LoopConfig(**kwargs))


def test_identifier_input_is_the_applied_torque_under_delay():
    """With no delay the applied and computed torques are the same; with one, the identifier told
    the torque that actually acted tracks better than one told the computed torque."""
    a = simulate(LoopConfig(id_input="applied"))
    b = simulate(LoopConfig(id_input="computed"))
    np.testing.assert_array_equal(a.q_rad, b.q_rad)
    delayed = Timing(control_delay_s=0.01135)
    applied = simulate(LoopConfig(speed_m_s=3.5, timing=delayed)).summary()
    computed = simulate(LoopConfig(speed_m_s=3.5, timing=delayed, id_input="computed")).summary()
    assert applied["max_abs_error_rad"] < computed["max_abs_error_rad"]


def test_a_run_does_not_depend_on_what_ran_before_it():
    # The identifier's ring buffers start as the initial state, never as uninitialised memory, and
    # the per-configuration caches (plant arm, nominal model) are only read: the same config gives
    # the same run first, after another identifier's run, and again.
    frozen = LoopConfig(identifier="frozen")
    first = simulate(frozen)
    simulate(LoopConfig())
    again = simulate(frozen)
    third = simulate(frozen)
    for run in (again, third):
        assert run.failure == first.failure == ""
        assert np.array_equal(run.q_rad, first.q_rad) and np.array_equal(run.tau_nm, first.tau_nm)
