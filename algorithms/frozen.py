"""No adaptation: Theta stays at its q_0 value (the 'no adaptation' yardstick of the comparisons)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from archsim.contract import IdentifierSetup


@dataclass(frozen=True)
class FrozenIdentifier:
    """The NumPy-level identifier (the oracle loop's): its update keeps the state."""

    name: str = "frozen"

    def initial_state(self, theta0: np.ndarray):
        return (theta0.copy(),)

    def update(self, prev, lag, psi, y, n_lag=1):
        return prev, 0.0, True, ""

    @staticmethod
    def theta(state) -> np.ndarray:
        return state[0]


@njit(cache=True)
def frozen_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """The compiled update: the state carried over (rows and covariance), gain 0."""
    rows_out[:] = rows_prev
    cov_out[:] = cov_prev
    return 0.0, True


@njit(cache=True)
def frozen_theta(rows, consts, out):
    out[:] = rows


def _setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup:
    return IdentifierSetup(rows0=theta0.copy(), cov0=np.zeros((1, 1, 1)), consts=np.zeros(1), work_size=1,
                           q_trace=None, reference=FrozenIdentifier())

