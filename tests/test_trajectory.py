"""The thesis trajectory (Sect. 3.10) and speed as peak tool speed."""

import numpy as np
import pytest

from archsim.errors import ConfigError
from archsim.dynamics.robot import load_robot
from archsim.dynamics.trajectory import load_move, move_at_speed, peak_tool_speed_m_s


@pytest.fixture(scope="module")
def arm():
    return load_robot("puma600")


@pytest.fixture(scope="module")
def move(arm):
    return load_move("thesis", arm)


def test_coordinated_move_ends_together_at_rest(move):
    q, qd, qdd = move.sample([0.0, move.move_s, move.duration_s])
    np.testing.assert_allclose(np.rad2deg(q[0]), [0, 45, 45, 45, -45, -180])
    np.testing.assert_allclose(np.rad2deg(q[1]), [90, -45, 135, 105, 15, -120], atol=1e-9)
    np.testing.assert_allclose(qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    # joint 2 (90 deg at 35 deg/s) sets the pace: T_c = 90/35 s, plus the 0.1 s ramp
    assert move.move_s == pytest.approx(90 / 35 + 0.1)


def test_velocity_limits_and_derivatives(move):
    t = np.linspace(0, move.duration_s, 20001)
    q, qd, qdd = move.sample(t)
    assert np.all(np.abs(qd) <= move.v_max_rad_s + 1e-12)
    assert np.isclose(np.max(np.abs(qd[:, 1])), move.v_max_rad_s[1])  # the pacing joint reaches its limit
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.diff(q, axis=0) / dt, 0.5 * (qd[1:] + qd[:-1]), atol=1e-6)
    np.testing.assert_allclose(np.diff(qd, axis=0) / dt, 0.5 * (qdd[1:] + qdd[:-1]), atol=1e-2)  # qdd has kinks at the ramp ends


def test_nominal_peak_speed_is_near_the_thesis_1_5_m_s(arm, move):
    # Thesis Fig. 4.1: "maximum linear speed 1.5 m/s" for this trajectory.
    assert 1.3 < peak_tool_speed_m_s(move, arm) < 1.7


@pytest.mark.parametrize("speed", [0.5, 1.25, 4.25])
def test_speed_scaling_hits_the_target(arm, move, speed):
    scaled, factor = move_at_speed(move, arm, speed)
    assert peak_tool_speed_m_s(scaled, arm) == pytest.approx(speed, rel=1e-5)
    assert (factor > 1) == (speed > 1.45)


def test_bad_speed_and_limits(arm, move, tmp_path):
    with pytest.raises(ConfigError, match="--speed"):
        move_at_speed(move, arm, 0.0)
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'q_start_deg = [0, 45, 45, 45, -45, -180]\nq_end_deg = [170, -45, 135, 105, 15, -120]\n'
        "v_max_deg_s = [80, 35, 120, 70, 60, 90]\n"
    )
    with pytest.raises(ConfigError, match=r"q_end_deg\[0\]"):
        load_move(str(bad), arm)
    bad.write_text('q_start_deg = [0, 0]\nq_end_deg = [1, 1]\nv_max_deg_s = [1, 1]\nextra = 3\n')
    with pytest.raises(ConfigError, match="extra"):
        load_move(str(bad), arm)
