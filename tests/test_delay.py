"""Exact control delays: the torque switches at the delay instant itself, not on the RK4 grid."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate, split_delay
from archsim.loop.timing import Timing
from oracle_loop import run_oracle

H = 0.002  # an RK4 sub-step (8 per 16 ms sample)


def max_error(cfg):
    r = simulate(cfg)
    return float(np.max(np.abs(r.q_des_rad - r.q_rad)))


@given(delay=st.floats(0.0, 0.5, allow_nan=False))
@settings(max_examples=300, deadline=None, derandomize=True)
def test_the_split_reproduces_the_delay_to_1e_12_s(delay):
    whole, frac = split_delay(delay, H, 10**6)
    assert 0.0 <= frac < H
    assert abs(whole * H + frac - delay) <= 1e-12


def test_on_grid_delays_are_not_split():
    for k in range(0, 40):
        assert split_delay(k * H, H, 10**6) == (k, 0.0)
        assert split_delay(k * H * (1 + 1e-13), H, 10**6) == (k, 0.0)
    assert split_delay(1e300, H, 5000) == (5000, 0.0)


# A delay of exactly k sub-steps integrates as before the split existed: max |e| and the sum of the
# final joint angles as the rounding loop gave them (commit 05f4efa, before exact delays), at the
# 2 ms RK4 step they were recorded with.  Computed torque is not chaotic: exact.  The two adaptive
# runs amplify a last bit (docs/spread.md), and their old figures were summed by a CPU-dependent
# BLAS: they compare within a tolerance from their measured spread.  Over 16 runs with the speed
# moved by 0-15 ulp, max |e| spread by 1.5e-7 (kalman) and 2.2e-7 (thesis) relative, the final q
# sum by 2.3e-10 and 3.5e-7 rad; the tolerance is about 5 times that.
ON_GRID = [
    (LoopConfig(controller="ct", speed_m_s=3.5, substep_s=0.002, timing=Timing(control_delay_s=0.008)),
     0.03624655537933075, 3.1357333328493926, 0.0, 0.0),
    (LoopConfig(speed_m_s=3.5, substep_s=0.002, timing=Timing(control_delay_s=0.006)),
     0.09324851259917466, 3.139644040857585, 1e-6, 2e-6),
    (LoopConfig(identifier="thesis", speed_m_s=1.25, substep_s=0.002,
                timing=Timing(control_delay_s=0.018, lag_samples=1),
                options=(("identifier.thesis.alpha", 4e-8), ("identifier.thesis.lambda", 1.0))),  # the P(0) the numbers were recorded with
     0.603264777930987, 3.4703304833208746, 1e-6, 2e-6),
]


@pytest.mark.parametrize("cfg, err, q_sum, err_rel, q_sum_rad", ON_GRID)
def test_a_delay_of_whole_sub_steps_gives_the_previous_result(cfg, err, q_sum, err_rel, q_sum_rad):
    r = simulate(cfg)
    assert float(np.max(np.abs(r.q_des_rad - r.q_rad))) == pytest.approx(err, rel=err_rel, abs=0.0)
    assert float(r.q_rad[-1].sum()) == pytest.approx(q_sum, rel=0.0, abs=q_sum_rad)


def test_no_jump_at_sub_step_boundaries():
    # Computed torque at 3.5 m/s: the error grows smoothly with the delay (0.24 mrad per 0.1 ms);
    # on either side of the 8 ms boundary, 1 us apart, it moves by less than 1e-5 rad.  Rounding to
    # the grid made it jump by a whole sub-step's worth (~5 mrad) there.
    base = LoopConfig(controller="ct", speed_m_s=3.5)
    at = max_error(base.set("timing.control_delay_s", 0.008))
    for d in (0.008 - 1e-6, 0.008 + 1e-6):
        assert abs(max_error(base.set("timing.control_delay_s", d)) - at) < 1e-5
    scan = [max_error(base.set("timing.control_delay_s", float(d))) for d in np.linspace(0.0075, 0.0105, 31)]
    steps = np.diff(scan)
    assert np.all(steps > 0) and steps.max() < 1.5 * steps.min()


def test_a_split_sub_step_equals_a_finer_grid_on_which_the_delay_falls():
    # 5 ms is 1.25 sub-steps of the default 4 ms (split) and 5 sub-steps of 1 ms (on the grid): the two runs
    # differ only by RK4's accuracy.  A switch at 4 or 6 ms would put them ~1e-3 rad apart.
    delay = Timing(control_delay_s=0.005)
    split = simulate(LoopConfig(controller="ct", speed_m_s=3.5, timing=delay))
    fine = simulate(LoopConfig(controller="ct", speed_m_s=3.5, substep_s=0.001, timing=delay))
    np.testing.assert_allclose(split.q_rad, fine.q_rad, rtol=0, atol=1e-7)
    early = simulate(LoopConfig(controller="ct", speed_m_s=3.5, timing=Timing(control_delay_s=0.004)))
    assert np.max(np.abs(early.q_rad - fine.q_rad)) > 1e-5


def test_close_delays_give_close_errors_with_the_default_identifier():
    # The example at 3.5 m/s: 8.9 and 9.1 ms gave 0.094 and 0.040 rad when rounded to the grid.
    a, b = (max_error(LoopConfig(speed_m_s=3.5, timing=Timing(control_delay_s=d))) for d in (0.0089, 0.0091))
    assert abs(a - b) <= 0.1 * max(a, b)


@pytest.mark.parametrize("delay", [0.0003, 0.0057, 0.0161, 0.0321])
def test_split_delays_equal_the_oracle(delay):
    for cfg in (LoopConfig(robot="puma560", trajectory="puma560", timing=Timing(control_delay_s=delay)),
                LoopConfig(robot="puma560", trajectory="puma560", identifier="thesis", id_input="computed",
                           timing=Timing(control_delay_s=delay, lag_samples=1))):
        fast, ref = simulate(cfg), run_oracle(cfg)
        np.testing.assert_array_equal(fast.q_rad, ref.q_rad)
        np.testing.assert_array_equal(fast.tau_nm, ref.tau_nm)
