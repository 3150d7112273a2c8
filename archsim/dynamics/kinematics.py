"""Forward kinematics in the compiled dynamics' frames: how fast the tool point moves.

The trajectory is scaled until the tool point's peak linear speed equals the
thesis's figure (1.25 ... 4.25 m/s), so that speed decides every sample of a
run.  It is computed here, with the kernels' frames and sine and cosine
(:mod:`archsim.dynamics.fastdyn`, :mod:`archsim.dynamics.portable`), rather than
by Pinocchio, whose C-library sine and cosine differ by CPU in their last bit
(docs/plant.md, "The same bits on every machine").  Tests hold it equal to
Pinocchio's frame velocity.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.dynamics import portable
from archsim.dynamics.fastdyn import _CA, _NWORK, _PX, _PY, _PZ, _SA, _WC, _WS, _cross, _rot_t, _trig
from archsim.dynamics.frames import kernel_frames
from archsim.dynamics.robot import RobotSpec


def tool_point(spec: RobotSpec) -> np.ndarray:
    """The tool point (m) in kernel frame n (the frame :func:`tool_speed` takes it in)."""
    return portable.chain(kernel_frames(spec)[2][-1].T, spec.tool_m)


@njit(cache=True)
def tool_speed(arm, tool, q, qd):
    """|v| of the tool point (m/s): joint velocities propagated out along the chain (forward kinematics).

    ``tool`` from :func:`tool_point`.  A frame's origin moves at ``R^T (v_p + omega_p x p)``, its
    angular velocity is ``R^T omega_p + qd e_z``; the speed is the same in every frame, so no base
    rotation is needed.
    """
    n = q.shape[0]
    tab = arm.table
    work = np.empty((n, _NWORK))
    _trig(tab, q, work)
    w0 = w1 = w2 = 0.0
    v0 = v1 = v2 = 0.0
    for k in range(n):
        ca, sa, px, py, pz = tab[k, _CA], tab[k, _SA], tab[k, _PX], tab[k, _PY], tab[k, _PZ]
        cq, sq = work[k, _WC], work[k, _WS]
        t0, t1, t2 = _cross(w0, w1, w2, px, py, pz)
        v0, v1, v2 = _rot_t(ca, sa, cq, sq, v0 + t0, v1 + t1, v2 + t2)
        w0, w1, w2 = _rot_t(ca, sa, cq, sq, w0, w1, w2)
        w2 += qd[k]
    t0, t1, t2 = _cross(w0, w1, w2, tool[0], tool[1], tool[2])
    return np.sqrt((v0 + t0) * (v0 + t0) + (v1 + t1) * (v1 + t1) + (v2 + t2) * (v2 + t2))


@njit(cache=True)
def peak_tool_speed(arm, tool, q, qd):
    """The largest :func:`tool_speed` over the rows of ``q``, ``qd`` (K, n): a path's peak, in one call."""
    peak = 0.0
    for k in range(q.shape[0]):
        v = tool_speed(arm, tool, q[k], qd[k])
        if v > peak:
            peak = v
    return peak
