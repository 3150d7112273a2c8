"""The model-reference (output-error) identifier of thesis Sect. 4.3.1 (Landau 1976), as a plug-in.

RLS fits the measured output to a regressor made of measured outputs (the
"series-parallel" model); with measurement noise the regressor is noisy and
correlated with the equation error, so the estimates are biased (Sect. 4.3,
(4.38)-(4.40)).  Landau's model-reference identifier runs a *parallel model*
M(Theta) beside the system, driven by the same input (Fig. 4.5): the
output-dependent entries of its regressor are the model's own outputs, which
the measurement noise never enters, and the parameters are adapted on the
difference between measured and model output.  Landau (1976, IEEE Trans.
Autom. Control 21, 194-202) shows the estimates asymptotically unbiased under
noise independent of the input, with a decreasing (RLS-type) adaptation gain
and a fixed compensator on the output error such that the error system is
strictly positive real.

Here the compensator is the model's known output dynamics, so the adapted
error is an equation error whose regressor holds model quantities only:

* ``MODEL_VELOCITY`` (0), the velocity model (4.17) of the closed loop: ``Theta^T = [I | A' | B' | C']``,
  the I known; compensator 1 - z^-1; ``psi_model = [U(k-1); -1; -yhat_c(k-1)]``,
  error ``y(k) - y(k-1) - W^T psi_model``, model ``yhat(k) = yhat(k-1) + W^T psi_model``.
* ``MODEL_POSITION`` (1), the position model (4.31): ``Theta^T = [2I | I | A' | B' | C']``, 2I and I known;
  compensator (1 - z^-1)^2; ``psi_model = [U(k-2); 1; Vhat(k-2)]`` with Vhat the products of the
  model's velocities (yhat(k-1) - yhat(k-2)) / T; error ``Y(k) - 2Y(k-1) + Y(k-2) - W^T psi_model``;
  model ``yhat(k) = 2 yhat(k-1) - yhat(k-2) + W^T psi_model``.
* ``MODEL_LINEAR`` (2), a linear model in the thesis's form (2.7), ``psi = [-y(k-1) .. -y(k-na); u ...]``:
  Landau's parallel model itself, nothing known, no compensator; ``psi_model = [-yhat(k-1) ..; u ...]``,
  error ``y(k) - W^T psi_model``, a posteriori model output ``yhat(k) = W(k)^T psi_model``.

W (the unknown rows of Theta) and the adaptation gain F follow steps 1-7 of
Sect. 5.1 with ``psi_model`` for ``psi`` and the compensated error (:func:`archsim.algorithms.rls.rls_step`;
F(0) = alpha I by the same rule as the thesis's RLS, Sect. 2.7's 1000 I).  Plug-in state
(:mod:`archsim.contract`): rows = Theta (p x n) then ``h`` rows of model outputs,
newest first; covariance = F as (1, w, w); consts = [model, lambda, 1/T, h, known row blocks,
model input given].  The regression always uses the system's input (psi's, known exactly); a
model placed in its own loop (the Chapter 4 experiments) is driven by its own input, passed after psi.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.rls import rls_step
from archsim.contract import IdentifierSetup

#: Which model the plug-in identifies (consts[0]; module docstring).
MODEL_VELOCITY, MODEL_POSITION, MODEL_LINEAR = 0, 1, 2
KNOWN_ROWS = {MODEL_VELOCITY: 1, MODEL_POSITION: 2, MODEL_LINEAR: 0}  # known rows of Theta, in blocks of n
HISTORY = {MODEL_VELOCITY: 1, MODEL_POSITION: 2}  # model outputs kept (MODEL_LINEAR: na, its number of output lags)


@njit(cache=True)
def model_regressor(model, psi, rows, npar, n, inv_t, known, psi_model):
    """psi_model, the model's regressor: psi's input entries with every output-dependent entry taken from the model (module docstring)."""
    w = npar - known
    if model == MODEL_VELOCITY:
        yh = rows[npar]
        for i in range(w - n * (n + 1) // 2):
            psi_model[i] = psi[known + i]  # U(k-1), -1
        m = w - n * (n + 1) // 2
        for i in range(n):
            for j in range(i, n):
                psi_model[m] = -yh[i] * yh[j]
                m += 1
    elif model == MODEL_POSITION:
        y1, y2 = rows[npar], rows[npar + 1]
        for i in range(n + 1):
            psi_model[i] = psi[known + i]  # U(k-2), 1
        m = n + 1
        for i in range(n):
            vi = (y1[i] - y2[i]) * inv_t
            for j in range(i, n):
                psi_model[m] = vi * (y1[j] - y2[j]) * inv_t
                m += 1
    else:
        na = rows.shape[0] - npar
        for lag in range(na):
            for i in range(n):
                psi_model[lag * n + i] = -rows[npar + lag, i]
        for i in range(na * n, w):
            psi_model[i] = psi[i]


@njit(cache=True)
def compensated_error_target(model, psi, y, n, target):
    """What the unknown rows must explain: the measured output through the compensator (module docstring)."""
    for i in range(n):
        if model == MODEL_VELOCITY:
            target[i] = y[i] - psi[i]
        elif model == MODEL_POSITION:
            target[i] = y[i] - 2.0 * psi[i] - psi[n + i]
        else:
            target[i] = y[i]


@njit(cache=True)
def model_reference_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    """One update: the model's regressor, the RLS-type adaptation on the compensated error, the model's new output."""
    model = int(consts[0])
    lam, inv_t, hist, known_blocks = consts[1], consts[2], int(consts[3]), int(consts[4])
    n = rows_prev.shape[1]
    npar = rows_prev.shape[0] - hist
    known = known_blocks * n
    w = npar - known
    psi_model = work[:w]
    target = work[w:w + n]
    gwork = work[w + n:2 * w + n]
    err = work[2 * w + n:2 * w + 2 * n]
    model_regressor(model, psi, rows_prev, npar, n, inv_t, known, psi_model)
    compensated_error_target(model, psi, y, n, target)
    for i in range(known):
        for j in range(n):
            rows_out[i, j] = rows_prev[i, j]
    temp, gain = rls_step(rows_prev[known:npar], cov_prev[0], rows_lag[known:npar], cov_lag[0], psi_model, target, lam,
                          rows_out[known:npar], cov_out[0], gwork, err)
    # The model's a posteriori output, then the history shifted by one.  With a model input given
    # (consts[5]: the n entries after psi's p), the model is driven by it instead of psi's input.
    model_input = consts[5] > 0.5
    for j in range(n):
        acc = 0.0
        for i in range(w):
            x = psi_model[i]
            if model_input and model != MODEL_LINEAR and i < n:
                x = psi[npar + i]
            acc += rows_out[known + i, j] * x
        if model == MODEL_VELOCITY:
            acc += rows_prev[npar, j]
        elif model == MODEL_POSITION:
            acc += 2.0 * rows_prev[npar, j] - rows_prev[npar + 1, j]
        err[j] = acc
    for h in range(hist - 1, 0, -1):
        for j in range(n):
            rows_out[npar + h, j] = rows_prev[npar + h - 1, j]
    for j in range(n):
        rows_out[npar, j] = err[j]
    return gain, temp > 0.0 and np.isfinite(gain)


@njit(cache=True)
def model_reference_theta(rows, consts, out):
    out[:] = rows[:out.shape[0]]


def consts_for(model: int, n: int, lam: float, period_s: float, history: int, model_input: bool = False) -> np.ndarray:
    """The plug-in's constants; ``model_input``: psi carries, after its p entries, the n inputs of the model."""
    return np.array([float(model), float(lam), 1.0 / period_s, float(history), float(KNOWN_ROWS[model]),
                     1.0 if model_input else 0.0])


def initial_rows(theta0: np.ndarray, outputs: np.ndarray) -> np.ndarray:
    """Rows of the state: Theta(0) and the model's outputs at the start (newest first, (h, n))."""
    return np.vstack([theta0, np.atleast_2d(outputs)])


def work_size(w: int, n: int) -> int:
    return 2 * w + 2 * n


class ModelReferenceIdentifier:
    """:func:`model_reference_step` written out in Python on (rows, F) (the oracle's reference,
    :class:`~archsim.contract.IdentifierSetup`): the model's regressor and the compensated error
    by the module docstring's formulas, the adaptation by :func:`~archsim.algorithms.rls.rls_step`
    (the thesis's RLS reference calls it too), the model's output and its history."""

    def __init__(self, consts: np.ndarray, f0: np.ndarray, outputs0: np.ndarray):
        self.consts, self.f0, self.outputs0 = consts, f0, outputs0
        self.model, self.lam, self.inv_t = int(consts[0]), consts[1], consts[2]
        self.hist, self.known_blocks, self.model_input = int(consts[3]), int(consts[4]), consts[5] > 0.5

    def initial_state(self, theta0: np.ndarray):
        return (initial_rows(theta0, self.outputs0), self.f0.copy())

    def theta(self, state) -> np.ndarray:
        return state[0][: state[0].shape[0] - self.hist]

    def _psi_model(self, psi, rows, npar, n, w):
        known, model = self.known_blocks * n, self.model
        if model == MODEL_LINEAR:
            na = rows.shape[0] - npar
            return np.concatenate([-rows[npar:npar + na].reshape(-1), psi[na * n:w]])
        if model == MODEL_VELOCITY:
            yh = rows[npar]
            heads, outer = psi[known:known + w - n * (n + 1) // 2], [-yh[i] * yh[j] for i in range(n) for j in range(i, n)]
        else:
            dv = [(rows[npar, i] - rows[npar + 1, i]) for i in range(n)]
            heads = psi[known:known + n + 1]
            outer = [dv[i] * self.inv_t * dv[j] * self.inv_t for i in range(n) for j in range(i, n)]
        return np.concatenate([heads, outer])

    def update(self, prev, lag, psi, y, n_lag=1):
        rows_prev, f_prev = prev
        rows_lag, f_lag = lag
        n = rows_prev.shape[1]
        npar, known = rows_prev.shape[0] - self.hist, self.known_blocks * n
        w = npar - known
        psi_model = self._psi_model(psi, rows_prev, npar, n, w)
        target = {MODEL_VELOCITY: y - psi[:n], MODEL_POSITION: y - 2.0 * psi[:n] - psi[n:2 * n], MODEL_LINEAR: y.copy()}[self.model]
        rows, f = rows_prev.copy(), np.empty_like(f_prev)
        temp, gain = rls_step(rows_prev[known:npar], f_prev, rows_lag[known:npar], f_lag, psi_model, target, self.lam,
                              rows[known:npar], f, np.empty(w), np.empty(n))
        x = psi_model.copy()
        if self.model_input and self.model != MODEL_LINEAR:
            x[:n] = psi[npar:npar + n]
        out = np.empty(n)
        for j in range(n):
            acc = 0.0
            for i in range(w):
                acc += rows[known + i, j] * x[i]
            if self.model == MODEL_VELOCITY:
                acc += rows_prev[npar, j]
            elif self.model == MODEL_POSITION:
                acc += 2.0 * rows_prev[npar, j] - rows_prev[npar + 1, j]
            out[j] = acc
        rows[npar + 1:] = rows_prev[npar:-1]
        rows[npar] = out
        ok = temp > 0.0 and np.isfinite(gain)
        return (rows, f), gain, ok, ("" if ok else "model-reference adaptation gain lost positive definiteness")


def _setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup:
    npar, n = theta0.shape
    w = npar - n
    rows = initial_rows(theta0, np.zeros(n))  # the closed loop starts at rest: model velocity 0
    consts = consts_for(MODEL_VELOCITY, n, cfg.get("identifier.model-reference.lambda"), ctx.period_s * samples_per_step, 1)
    cov0 = cfg.get("identifier.model-reference.alpha") * np.eye(w)
    return IdentifierSetup(rows0=rows, cov0=cov0[None], consts=consts, work_size=work_size(w, n), q_trace=0.0,
                           reference=ModelReferenceIdentifier(consts, cov0, np.zeros(n)))
