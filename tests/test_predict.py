"""Delay-compensated ACTC (``actc-predict``): the law for the state at the instant its torque acts."""

import json

import numpy as np
import pytest

from archsim.runner.jobs import ArchSpec, make_job, resolve_arch
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from archsim.loop.timing import Timing


@pytest.mark.parametrize("identifier", ["kalman", "thesis"])
def test_with_no_delay_it_is_actc_bit_for_bit(identifier):
    for timing in (Timing(), Timing(lag_samples=2)):
        a = simulate(LoopConfig(identifier=identifier, speed_m_s=2.5, timing=timing), record_theta=True)
        b = simulate(LoopConfig(controller="actc-predict", identifier=identifier, speed_m_s=2.5, timing=timing),
                     record_theta=True)
        for name in ("q_rad", "tau_nm", "gain", "theta"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def error(controller, delay_s, speed=1.25, identifier="kalman", options=()):
    return simulate(LoopConfig(controller=controller, identifier=identifier, speed_m_s=speed, options=options,
                               timing=Timing(control_delay_s=delay_s))).summary()["max_abs_error_rad"]


def test_it_recovers_part_of_what_the_delay_costs():
    # The thesis's array with the default identifier's timing as first reported: 18.6 ms after the sample.
    none, late, predicted = error("actc", 0.0), error("actc", 0.0186), error("actc-predict", 0.0186)
    assert none < predicted < late
    assert (late - predicted) / (late - none) > 0.5  # measured: 0.038 -> 0.022 with 0.012 for no delay
    # and the thesis's RLS at a P(0) at which it survives without delay (4e-8 I; its default, Sect. 2.7's
    # 1000 I, diverges either way) under the array's own 12.9 ms: from fails to degraded
    small = (("identifier.thesis.alpha", 4e-8), ("identifier.thesis.lambda", 1.0))
    assert error("actc-predict", 0.0129, identifier="thesis", options=small) < 0.2 \
        < error("actc", 0.0129, identifier="thesis", options=small)


def test_mapped_onto_the_array_its_prediction_is_scheduled_and_costs_its_ops():
    plain = resolve_arch(ArchSpec("array_thesis"))
    pred = resolve_arch(ArchSpec("array_thesis", controller="actc-predict"))
    steps = json.loads(pred.columns["schedule_json"])["scheduled_steps"]["control"]
    assert steps[:2] == ["predict", "reference"]
    # the prediction is work too: on the control CPU (16 ms of the plain law's 12.9) it no longer fits the
    # 16 ms period, so the array cannot keep up (1.06 ms later every sample): no Timing, nothing simulated
    assert plain.columns["keeps_up"] and not pred.columns["keeps_up"]
    assert pred.columns["drift_s"] == pytest.approx(0.0010625, abs=1e-9)
    job = make_job(LoopConfig(speed_m_s=1.25), ArchSpec("array_thesis", controller="actc-predict"))
    assert job.loop.controller == "actc-predict" and not job.keeps_up
