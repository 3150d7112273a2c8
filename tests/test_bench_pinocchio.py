"""The benchmark's hand-written Pinocchio loop (bench/pinocchio_loop.py) is the same job as ``--controller ct``.

``make bench`` compares their speed; this holds that the comparison is of the
same computation: same trajectory, period, control law and RK4, so the same
joint errors to the benchmark's stated tolerance (archsim's compiled dynamics
equal Pinocchio's to ~1e-12, tests/test_dynamics.py).  No wall time is asserted.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))

import pinocchio_loop  # noqa: E402

from archsim.loop.config import LoopConfig  # noqa: E402
from archsim.loop.run import simulate  # noqa: E402


def test_pinocchio_loop_is_the_ct_job():
    cfg = LoopConfig(controller="ct")
    ours = simulate(cfg)
    theirs = pinocchio_loop.pinocchio_loop(cfg)
    assert theirs.shape == ours.q_rad.shape
    diff = np.max(np.abs((ours.q_des_rad - ours.q_rad) - (ours.q_des_rad - theirs)))
    assert diff <= pinocchio_loop.TOLERANCE_RAD
    assert np.max(np.abs(ours.q_des_rad - theirs)) > 1e3 * pinocchio_loop.TOLERANCE_RAD  # it tracks, not trivially


def test_pinocchio_loop_differs_when_the_job_does():
    """The check can fail: another servo bandwidth is another job."""
    cfg = LoopConfig(controller="ct")
    ours = simulate(cfg.set("servo.omega_rad_s", 5.0))
    theirs = pinocchio_loop.pinocchio_loop(cfg)
    assert np.max(np.abs(ours.q_rad - theirs)) > pinocchio_loop.TOLERANCE_RAD
