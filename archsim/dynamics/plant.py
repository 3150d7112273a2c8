"""The plant: the true arm, integrated with fixed-step RK4 under a zero-order hold of the torque.

Two backends compute the same thing (``tests/test_dynamics.py`` holds them to
1e-9): ``numba`` (:mod:`archsim.dynamics.fastdyn`, CRBA + Cholesky in one compiled call
per held-torque interval, the default because sweeps run thousands of loops)
and ``pinocchio`` (``pin.aba`` per RK4 stage, the reference).  The true arm may
carry a payload at the tool and viscous friction, neither known to the
controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from archsim.dynamics import fastdyn, integrate
from archsim.dynamics.robot import RobotSpec, build_model

BACKENDS = ("numba", "pinocchio")


@dataclass
class Plant:
    """The true arm; :meth:`advance` integrates it over one held-torque interval."""

    spec: RobotSpec
    payload_kg: float = 0.0
    viscous_nms_rad: float = 0.0
    backend: str = "numba"

    def __post_init__(self):
        # Trusts its input: the loop's parameters are checked once, by archsim.loop.config.LoopConfig.validate.
        self._arm = fastdyn.pack(self.spec, self.payload_kg, 1.0, self.viscous_nms_rad)
        if self.backend == "pinocchio":
            self._model = build_model(self.spec, payload_kg=self.payload_kg)
            self._data = self._model.createData()
            self._viscous = np.full(self.spec.n, float(self.viscous_nms_rad))

    @property
    def arm(self) -> fastdyn.Arm:
        """The true arm (payload and friction included) as :func:`archsim.dynamics.fastdyn.pack` arrays, for compiled loops."""
        return self._arm

    def advance(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, dt_s: float, n_sub: int):
        """State after ``n_sub`` RK4 steps of ``dt_s`` with ``tau`` held constant."""
        if n_sub <= 0:
            return q, qd
        if self.backend == "numba":
            return integrate.rk4_zoh(self._arm, q, qd, tau, dt_s, n_sub)
        return integrate.rk4_zoh_pin(self._model, self._data, q, qd, tau, dt_s, n_sub, self._viscous)
