"""Delay-compensated ACTC: the law computed for the state at the instant its torque will act.

An architecture whose controller waits for Theta(k) delivers U(k) a control
delay d after its sample (the thesis's array: 12.9 ms at 25 us a unit, for the
thesis's RLS).  ``actc-predict`` knows d (the Timing's ``control_delay_s``)
and, before the ACTC law of Sect. 5.2, predicts the state at kT + d with the
identified model itself, (4.13) read as ``T qdd = A' U - B' - C' y_c(qd)``:
:data:`PIECES` equal steps over the delay (Heun's rule for q), each under the
torque that is acting then (the ones computed before, or the hold torque
before the first), and takes the reference at kT + d (linear between samples).
It then solves the ACTC law for that state and reference.  With d = 0 it is
ACTC exactly.  Its cost is a row of its task graph (:func:`predict_graph`).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numba import njit

from archsim.algorithms.actc import state_size as actc_state_size
from archsim.algorithms.actc import (ActcReference, actc_solve, commanded_path, critically_damped_gains, guard_bound,
                                     model_terms)
from archsim.algorithms.control_graph import actc_graph
from archsim.algorithms.taskgraph import Ops, Step, TaskGraph
from archsim.dynamics import fastdyn
from archsim.contract import ControllerSetup

#: Prediction steps over the delay, fixed in advance: 2 (a delay of up to about a period, as the
#: thesis's array gives, is two torque pieces at most; more pieces add cost, not accuracy, at 16 ms).
PIECES = 2
#: Rounding guard of the index of the torque acting at a time (a time on a switch belongs to the new torque).
_EPS = 1e-9


@njit(cache=True)
def predict_state(k, consts, state, qm, qdm, theta, period_s):
    """q, qd at kT + d from the identified model (module docstring), into the state's q, qd slots."""
    n = qm.shape[0]
    m = n * (n + 1) // 2
    delay = consts[2 * n + 1]
    hist_len = int(consts[2 * n + 2])
    hold = consts[2 * n + 3:3 * n + 3]
    o = actc_state_size(n)
    hist = state[o:o + hist_len * n].reshape((hist_len, n))
    o += hist_len * n
    q = state[o:o + n]
    qd = state[o + n:o + 2 * n]
    qd_new = state[o + 2 * n:o + 3 * n]
    b = state[o + 3 * n:o + 4 * n]
    yc = state[o + 4 * n:o + 4 * n + m]
    a = state[o + 4 * n + m:o + 4 * n + m + n * n].reshape((n, n))
    q[:] = qm
    qd[:] = qdm
    dt = delay / PIECES
    for piece in range(PIECES):
        # the torque acting at kT + piece dt: U(j) acts from jT + d on
        j = k + int(math.floor((piece * dt - delay) / period_s + _EPS))
        model_terms(theta, qd, a, b, yc)
        for i in range(n):
            acc = -b[i]
            for c in range(n):
                acc += a[i, c] * (hist[j % hist_len, c] if j >= 0 else hold[c])
            qd_new[i] = qd[i] + dt * acc / period_s
        for i in range(n):
            q[i] = q[i] + dt * 0.5 * (qd[i] + qd_new[i])
            qd[i] = qd_new[i]
    return q, qd


@njit(cache=True)
def predict_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """The compiled law: predict (q, qd) at kT + d, take the reference there, solve ACTC, remember U(k)."""
    n = qm.shape[0]
    m = n * (n + 1) // 2
    delay = consts[2 * n + 1]
    hist_len = int(consts[2 * n + 2])
    q, qd = predict_state(k, consts, state, qm, qdm, theta, period_s)
    o = actc_state_size(n) + hist_len * n + 4 * n + m + n * n
    ref = state[o:o + 3 * n].reshape((3, n))
    x = k + delay / period_s
    last = path.q.shape[0] - 1
    if x > last:  # past the end of the path: its last sample
        x = float(last)
    i0 = min(int(math.floor(x)), last - 1)
    w = x - i0
    for i in range(n):
        ref[0, i] = path.q[i0, i] + w * (path.q[i0 + 1, i] - path.q[i0, i])
        ref[1, i] = path.qd[i0, i] + w * (path.qd[i0 + 1, i] - path.qd[i0, i])
        ref[2, i] = path.qdd[i0, i] + w * (path.qdd[i0 + 1, i] - path.qdd[i0, i])
    code = actc_solve(refresh, consts, state, q, qd, ref[0], ref[1], ref[2], theta, period_s, u)
    hist = state[actc_state_size(n):actc_state_size(n) + hist_len * n].reshape((hist_len, n))
    hist[k % hist_len] = u
    return code


def predict_graph(n: int) -> TaskGraph:
    """The ACTC law (:func:`~archsim.algorithms.control_graph.actc_graph`) after the prediction.

    Per piece, as :func:`predict_state` computes it: y_c (m mult), B' + C' y_c (n m mult, n m add),
    A' U - b (n^2 mult, n^2 add, n negations), qd (n mult, n add, n div), q (2n mult, 2n add), and
    the time of the torque acting (1 mult, 2 add, 1 div); the step d / PIECES (1 div).  Then the
    reference at kT + d: 3 mult and 6 add per joint, the index and weight (1 div, 2 add).  The
    prediction runs every sample (it needs the measured state).
    """
    m = n * (n + 1) // 2
    piece = Ops(mult=m + n * m + n * n + 3 * n + 1, add=n * m + n * n + 4 * n + 2, div=n + 1)
    law = actc_graph(n)
    predict = (
        Step("predict", f"q, qd at kT + d: {PIECES} model steps of d / {PIECES} (4.13)", "none", 1,
             per_item=piece.scale(PIECES) + Ops(div=1), inputs=("y", "theta", "U"), outputs=("y",), prev=("U",)),
        Step("reference", "q_d, qd_d, qdd_d at kT + d (linear between samples)", "n", n,
             per_item=Ops(mult=3, add=6), per_part=Ops(add=2, div=1), inputs=("yd",), outputs=("yd",)),
    )
    reads = {"servo": (("yd",), ("predict", "reference")), "yc": ((), ("predict",))}
    steps = predict + tuple(
        replace(s, inputs=s.inputs + reads.get(s.name, ((), ()))[0], after=s.after + reads.get(s.name, ((), ()))[1])
        for s in law.steps)
    sizes = {**law.sizes, "U": n, "yd": 3 * n}
    return TaskGraph("actc-predict", "archsim.algorithms.predict.predict_step", n, steps, sizes, law.notes)


class PredictReference:
    """The prediction and the law step by step in Python (the oracle's): (4.13) over the delay in
    :data:`PIECES` steps under the torques acting then, the reference at kT + d, then :class:`ActcReference`."""

    bitwise = True

    def __init__(self, law: ActcReference, delay_s: float, hold: np.ndarray):
        self.law, self.delay_s, self.hold = law, delay_s, hold
        self.u_past: dict[int, np.ndarray] = {}
        n = len(hold)
        self._a, self._b, self._yc = np.zeros((n, n)), np.zeros(n), np.zeros(n * (n + 1) // 2)

    def predicted(self, k, qm, qdm, theta):
        """(q, qd) at kT + d."""
        period_s, delay = self.law.period_s, self.delay_s
        q, qd = qm.copy(), qdm.copy()
        dt = delay / PIECES
        for piece in range(PIECES):
            j = k + math.floor((piece * dt - delay) / period_s + _EPS)
            acting = self.u_past[j] if j >= 0 else self.hold
            model_terms(theta, qd, self._a, self._b, self._yc)
            qd_new = np.array([qd[i] + dt * _acc(-self._b[i], self._a[i], acting) / period_s for i in range(len(q))])
            q = np.array([q[i] + dt * 0.5 * (qd[i] + qd_new[i]) for i in range(len(q))])
            qd = qd_new
        return q, qd

    def torque(self, k, refresh, qm, qdm, theta):
        q, qd = self.predicted(k, qm, qdm, theta)
        path = self.law.path
        last = len(path.q) - 1
        x = min(k + self.delay_s / self.law.period_s, float(last))
        i0 = min(math.floor(x), last - 1)
        w = x - i0
        ref = [a[i0] + w * (a[i0 + 1] - a[i0]) for a in (path.q, path.qd, path.qdd)]
        u, code = self.law.solve(refresh, q, qd, *ref, theta)
        self.u_past[k] = u
        return u, code


def _acc(start: float, row, x) -> float:
    """``start + sum_c row_c x_c``, summed in :func:`predict_state`'s order (from ``start``, left to right)."""
    acc = start
    for a, b in zip(row, x):
        acc += a * b
    return acc


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n = ctx.spec.n
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)
    delay = float(cfg.timing.control_delay_s)
    period = float(cfg.timing.period_s)
    hist_len = max(1, int(math.ceil(delay / period - 1e-9))) + 1
    hist_len = min(hist_len, len(ctx.t_s) + 1)  # a delay beyond the run: predicting it is pointless anyway
    # The hold torque as the loop's: the nominal model's gravity at q_0, from the compiled dynamics.
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))
    hold = fastdyn.bias(arm, np.ascontiguousarray(ctx.q_des[0], dtype=float), np.zeros(n))
    m = n * (n + 1) // 2
    bound = guard_bound(cfg, ctx)  # the law's guard (actc's consts first: K1, K2, the bound)
    consts = np.concatenate([k1, k2, [bound, min(delay, hist_len * period), float(hist_len)], hold])
    size = actc_state_size(n) + hist_len * n + 4 * n + m + n * n + 3 * n
    ref = PredictReference(ActcReference(n, k1, k2, period, commanded_path(ctx), bound), float(consts[2 * n + 1]),
                           hold)
    return ControllerSetup(consts=consts, state_size=size, reference=ref)

