"""Baseline controllers that identify nothing (Craig ch. 10).

* independent-joint PID (Craig (10.27)): ``tau = Kp e + Kd e' + Ki int e``;
* PID with gravity compensation (Craig (10.28)): the same plus ``G(q)`` of the nominal model;
* computed torque with a fixed model (exact or mismatched): ``tau = D(q) (qdd_d + K1 e' + K2 e) + H(q, qd) + G(q)``.

PID gains place the three poles of ``D_ii s^3 + Kd s^2 + Kp s + Ki`` at ``-w``
(``Kd = 3 D_ii w``, ``Kp = 3 D_ii w^2``, ``Ki = D_ii w^3``), with D_ii the nominal
inertia at q_0: the same bandwidth as the computed-torque gains, per joint.
"""

from __future__ import annotations

import numpy as np


def pid_gains(inertia_diag: np.ndarray, omega_rad_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Kp, Kd, Ki) with a triple pole at -omega per joint."""
    d = np.asarray(inertia_diag, dtype=float)
    return 3.0 * d * omega_rad_s**2, 3.0 * d * omega_rad_s, d * omega_rad_s**3


def pid_torque(e, e_dot, e_int, kp, kd, ki) -> np.ndarray:
    """Craig (10.27); add G(q) for (10.28)."""
    return kp * e + kd * e_dot + ki * e_int
