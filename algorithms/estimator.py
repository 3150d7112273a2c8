"""The velocity state estimator of the closed loop's law (``--velocity-estimator kalman``; docs/algorithms.md).

Without it (``difference``, the default) the law and the regressor read the measured position and the
differenced one: under encoder noise n_k the velocity is ``q'(k) + (n_k - n_(k-1)) / T`` (archsim.loop.run),
whose noise, sqrt(2) sigma / T, is 0.088 rad/s at the thesis's sigma = 0.001 rad and T = 16 ms.

``kalman``: one steady-state Kalman filter per joint on the tracking error (e, e') = (q_d - q, q_d' - q'),
a constant-velocity model of the error driven by a white acceleration error of standard deviation
``sigma_a`` (piecewise constant over a sample), measured through the encoder's position alone
(``z = q_d - q_m``, noise sigma).  Filtering the error rather than q keeps the commanded path out of
the model: the path's own motion is known exactly, what the filter must infer is how far the arm is off it.
Per sample k and joint j, with the gains ``(k_q, k_v)``::

    e^-  = e + T e'          (k > 0; at k = 0 the arm starts on the path at rest: e = e' = 0)
    r    = (q_d - q_m) - e^-
    e    = e^- + k_q r,   e' = e' + k_v r
    q^   = q_d - e,       q'^ = q_d' - e'

3 multiplications and 7 additions per joint (``archsim.algorithms.estimator_graph``).

The law reads (q^, q'^); the identifier keeps the differenced velocity (its y and regressor): its model
(4.13) predicts the one-sample change of the velocity that U(k-1) causes, and a filter's estimate shows
only part of that change in the sample (k_v T of it), so the filter's own dynamics would be identified as
the arm's (measured: with the estimate in the identifier as well, every seed of 1.25 m/s at sigma = 0.001
rad diverged).  The identifier's R already holds the differenced velocity's noise (archsim.algorithms.kalman).

Gains: the filter's steady state (the Riccati equation iterated to its fixed point in plain floats, the
same on every machine), from a rule fixed in advance (:func:`process_sigma`): ``sigma_a`` per joint is the
largest change over the commanded path of the commanded acceleration in one sample,
``max_k |q_d''(k+1) - q_d''(k)|``; R = sigma^2.  Why: with the path known, what the model cannot predict is
the arm's acceleration leaving the commanded one, and a law that acts on the state one sample old (the held
torque, the identifier's one-step model) misses the commanded acceleration by up to its change over that
sample.  The largest change, not a mean: the filter must follow the error at the ramps, where it is made (a
first reading, the rms change, gave a filter five times slower than the servo's 10 rad/s, and the loop
diverged).  A joint the path does not move gets a thousandth of the largest joint's, so its estimate still
follows its encoder.  Noise-free, the filter is the one designed for the thesis's sigma = 0.001 rad
(:func:`design_sigma`): valid, and what the estimator costs when there is no noise.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.estimator_graph import ESTIMATORS

#: The encoder noise of the thesis's Sect. 4.3, rad: the design noise of a noise-free run (:func:`design_sigma`).
THESIS_NOISE_RAD = 0.001
#: The least sigma_a of a joint, relative to the largest joint's (module docstring).
SIGMA_A_FLOOR = 1e-3


@njit(cache=True)
def estimate_step(k, q_d, qd_d, qm, gain, period_s, state, q_out, qd_out):
    """One sample of the per-joint error-state filter (module docstring), into ``q_out``, ``qd_out``.

    ``gain (2, n)``: k_q, k_v per joint; ``state (2, n)``: e, e' (updated in place).
    ``q_out`` may be ``qm`` itself (each joint reads its measurement before writing its estimate).
    """
    n = qm.shape[0]
    for i in range(n):
        e = state[0, i]
        ed = state[1, i]
        if k > 0:
            e = e + period_s * ed
        r = (q_d[i] - qm[i]) - e
        e = e + gain[0, i] * r
        ed = ed + gain[1, i] * r
        state[0, i] = e
        state[1, i] = ed
        q_out[i] = q_d[i] - e
        qd_out[i] = qd_d[i] - ed


def estimate_ref(k: int, q_d: np.ndarray, qd_d: np.ndarray, qm: np.ndarray, gain: np.ndarray, period_s: float,
                 state: tuple[np.ndarray, np.ndarray]):
    """NumPy reference of :func:`estimate_step`: ``(q^, q'^, (e, e'))`` from the state ``(e, e')`` before it."""
    e, ed = state
    if k > 0:
        e = e + period_s * ed
    r = (q_d - qm) - e
    e, ed = e + gain[0] * r, ed + gain[1] * r
    return q_d - e, qd_d - ed, (e, ed)


def process_sigma(qdd_des: np.ndarray) -> np.ndarray:
    """sigma_a per joint, rad/s^2: the largest per-sample change of the commanded acceleration (module docstring)."""
    step = np.abs(np.diff(np.asarray(qdd_des, dtype=float), axis=0))
    big = np.max(step, axis=0) if len(step) else np.zeros(qdd_des.shape[1])
    return np.maximum(big, SIGMA_A_FLOOR * float(np.max(big)) if big.size else 0.0)


def steady_gain(sigma_a: float, sigma: float, period_s: float, iterations: int = 100_000) -> tuple[float, float]:
    """(k_q, k_v) of the constant-velocity filter at its steady state: the Riccati recursion iterated in floats
    until it repeats itself (or ``iterations``); (1, 1/T), plain differencing, if there is neither noise."""
    t = period_s
    t2 = t * t  # products, not **: a power's last bit may depend on the C library
    q00, q01, q11 = sigma_a**2 * (t2 * t2) / 4.0, sigma_a**2 * (t2 * t) / 2.0, sigma_a**2 * t2
    r = sigma * sigma
    p00, p01, p11 = q00, q01, q11
    gain = (1.0, 1.0 / t)
    for _ in range(iterations):
        # predict: F P F^T + Q with F = [[1, T], [0, 1]]
        a00 = p00 + 2.0 * t * p01 + t * t * p11 + q00
        a01 = p01 + t * p11 + q01
        a11 = p11 + q11
        s = a00 + r
        if not s > 0.0:
            return 1.0, 1.0 / t
        new = (a00 / s, a01 / s)
        p00, p01, p11 = a00 - new[0] * a00, a01 - new[0] * a01, a11 - new[1] * a01
        if new == gain:
            break
        gain = new
    return gain


def design_sigma(noise_rad: float) -> float:
    """The encoder noise the filter is designed for: the run's, or the thesis's 0.001 rad (Sect. 4.3) if it has none.

    Why: with R = 0 the steady state is the deadbeat filter k_q = 1, k_v = 2 / T, whose velocity has a pole at
    z = -1 (it rings); a filter is built for the encoder it expects, and run noise-free it shows what it costs.
    """
    return float(noise_rad) if noise_rad > 0 else THESIS_NOISE_RAD


def gains(qdd_des: np.ndarray, noise_rad: float, period_s: float) -> np.ndarray:
    """The filter's gains (2, n) for a commanded path and an encoder noise (module docstring)."""
    sig = process_sigma(qdd_des)
    r = design_sigma(noise_rad)
    return np.array([steady_gain(float(s), r, period_s) for s in sig]).T.copy()


def code(name: str) -> int:
    """The compiled loop's code of an estimator."""
    return ESTIMATORS.index(name)

