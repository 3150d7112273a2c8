"""Adaptive computed-torque control: the model (4.13)-(4.21) and the control law of Sect. 5.2.

Model (4.17): ``y(k) = y(k-1) + A' U(k-1) - B' - C' y_c(k-1)`` with
``A' = T D^-1``, ``B' = T D^-1 G``, ``C' = T D^-1 H1`` (4.10)-(4.12), (4.16).
Theta (p x n) stacks ``Theta^T = [I | A' | B' | C']`` (4.18), so that
``y(k) = Theta^T psi(k)`` (4.20) with psi of (4.19).

Control law (Sect. 5.2, (4.15) multiplied by T): solve
``A' U(k) = T (qdd_d + K1 e' + K2 e) + B' + C' y_c(k)`` for U.  The scan of the
thesis shows T on the acceleration term only; multiplying (4.15) by T puts it on
the whole servo term, which is what is implemented (docs/algorithms.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from archsim.algorithms.dims import n_params
from archsim.algorithms.regressor import product_pairs, products
from archsim.dynamics import fastdyn, portable
from archsim.contract import FAIL_SINGULAR, OK
from archsim.contract import ControllerSetup, Path


def coriolis_columns(arm: fastdyn.Arm, q: np.ndarray) -> np.ndarray:
    """H1(q) of (4.2): ``H(q, qd) = H1(q) y_c(qd)``, H the Coriolis/centrifugal torque.

    Column of ``q_i'^2`` is ``H(q, e_i)``; column of ``q_i' q_j'`` is
    ``H(q, e_i + e_j) - H(q, e_i) - H(q, e_j)`` (H is a quadratic form in qd).
    From the compiled dynamics (``arm`` from :func:`archsim.dynamics.fastdyn.pack`), not
    Pinocchio, whose sine and cosine are the C library's: the same bits on every CPU.
    """
    q = np.ascontiguousarray(q, dtype=float)
    n = q.shape[0]
    eye = np.eye(n)
    g = fastdyn.bias(arm, q, np.zeros(n))
    single = [fastdyn.bias(arm, q, eye[i]) - g for i in range(n)]
    cols = []
    for i, j in product_pairs(n):
        if i == j:
            cols.append(single[i])
        else:
            both = fastdyn.bias(arm, q, eye[i] + eye[j]) - g
            cols.append(both - single[i] - single[j])
    return np.column_stack(cols)


def nominal_blocks(arm: fastdyn.Arm, q: np.ndarray, period_s: float):
    """(A', B', C') of the nominal model ``arm`` at q (4.16)."""
    q = np.ascontiguousarray(q, dtype=float)
    mass = fastdyn.mass_matrix(arm, q)
    dinv = portable.inv(mass)  # fixed-order sums: the same bits on every CPU (archsim.dynamics.portable)
    g = fastdyn.bias(arm, q, np.zeros(q.shape[0]))
    h1 = coriolis_columns(arm, q)
    return period_s * dinv, period_s * portable.matvec(dinv, g), period_s * portable.matmul(dinv, h1)


def theta_from_blocks(a_p: np.ndarray, b_p: np.ndarray, c_p: np.ndarray) -> np.ndarray:
    """Theta (p x n) with ``Theta^T = [I | A' | B' | C']`` (4.18)."""
    n = a_p.shape[0]
    return np.vstack([np.eye(n), a_p.T, b_p[None, :], c_p.T])


def nominal_theta(arm: fastdyn.Arm, q: np.ndarray, period_s: float) -> np.ndarray:
    """Theta of the nominal model at q: the thesis's initialisation "once the initial position is known" (4.1.3)."""
    return theta_from_blocks(*nominal_blocks(arm, q, period_s))


@njit(cache=True)
def model_terms(theta: np.ndarray, y: np.ndarray, a_out: np.ndarray, b_out: np.ndarray, yc_work: np.ndarray) -> None:
    """From Theta (p x n) and y(k): ``A'`` and ``B' + C' y_c(k)`` of the control law."""
    n = theta.shape[1]
    products(y, yc_work)
    m = yc_work.shape[0]
    for i in range(n):
        for j in range(n):
            a_out[i, j] = theta[n + j, i]
        acc = theta[2 * n, i]
        for r in range(m):
            acc += theta[2 * n + 1 + r, i] * yc_work[r]
        b_out[i] = acc


@njit(cache=True)
def gauss_solve(a: np.ndarray, b: np.ndarray, x_out: np.ndarray, work: np.ndarray) -> float:
    """Solve ``a x = b`` by Gaussian elimination with partial pivoting (Sect. 5.2).

    ``work`` is an (n, n+1) scratch array.  Returns the smallest |pivot| relative
    to the largest |entry| of ``a``: 0 (or tiny) means A' is singular, which the
    loop reports as a failure instead of dividing by it.
    """
    n = a.shape[0]
    scale = 0.0
    for i in range(n):
        for j in range(n):
            work[i, j] = a[i, j]
            if abs(a[i, j]) > scale:
                scale = abs(a[i, j])
        work[i, n] = b[i]
    if not scale > 0.0:
        return 0.0
    min_pivot = np.inf
    for c in range(n):
        p = c
        for r in range(c + 1, n):
            if abs(work[r, c]) > abs(work[p, c]):
                p = r
        if p != c:
            for j in range(c, n + 1):
                tmp = work[c, j]
                work[c, j] = work[p, j]
                work[p, j] = tmp
        piv = work[c, c]
        if abs(piv) < min_pivot:
            min_pivot = abs(piv)
        if piv == 0.0:
            return 0.0
        for r in range(c + 1, n):
            f = work[r, c] / piv
            for j in range(c + 1, n + 1):
                work[r, j] -= f * work[c, j]
    for i in range(n - 1, -1, -1):
        acc = work[i, n]
        for j in range(i + 1, n):
            acc -= work[i, j] * x_out[j]
        x_out[i] = acc / work[i, i]
    return min_pivot / scale


@njit(cache=True)
def servo_term(q, qd, q_d, qd_d, qdd_d, k1, k2, period_s, out):
    """``T (qdd_d + K1 (qd_d - qd) + K2 (q_d - q))`` of the control law (K1, K2 diagonal)."""
    for i in range(q.shape[0]):
        out[i] = period_s * (qdd_d[i] + k1[i] * (qd_d[i] - qd[i]) + k2[i] * (q_d[i] - q[i]))


def control_law_ref(theta, q, qd, q_d, qd_d, qdd_d, k1, k2, period_s):
    """NumPy reference of the whole control law: U from Theta and the measured state."""
    n = theta.shape[1]
    a_p = theta[n : 2 * n].T
    b_p = theta[2 * n]
    c_p = theta[2 * n + 1 :].T
    iu = np.triu_indices(n)
    yc = np.outer(qd, qd)[iu]
    rhs = period_s * (qdd_d + k1 * (qd_d - qd) + k2 * (q_d - q)) + b_p + c_p @ yc
    return np.linalg.solve(a_p, rhs)


def critically_damped_gains(n: int, omega_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """K1 = 2 w, K2 = w^2 on every joint: error dynamics e'' + K1 e' + K2 e = 0 critically damped (Craig 9.4)."""
    return np.full(n, 2.0 * omega_rad_s), np.full(n, omega_rad_s**2)


# The plug-in (archsim.contract): consts = [K1 (n), K2 (n), the guard's bound (1)]; state = A' (n n),
# B' + C' y_c (n), y_c (n(n+1)/2), servo term (n), right-hand side (n), elimination work (n (n+1)), and for
# the guard a candidate A' (n n) and B' + C' y_c (n) and its factorisation's work (n n).
#: consts entries of the law (actc-predict's follow them).
LAW_CONSTS_PER_JOINT, LAW_CONSTS_EXTRA = 2, 1


@njit(cache=True)
def state_size(n):
    """Length of the law's state array (its layout: :func:`actc_solve`)."""
    return n * n + 3 * n + n * (n + 1) // 2 + n * (n + 1) + 2 * n * n + n


@njit(cache=True)
def inertia_plausible(a, bound, work):
    """The law's guard: whether ``A' + A'^T - bound I`` is positive definite, by an LDL^T factorisation
    (``work``, n x n) whose pivots must all be > 0 (docs/algorithms.md, "The law's guard").

    A' = T D^-1 with D the arm's inertia, symmetric positive definite; ``bound = 2 T / (F max tr D)`` asks
    every eigenvalue of A''s symmetric part (a lower bound of its smallest singular value) to be at least
    that of an arm F times as heavy as the nominal one: an A' that fails would solve for an inertia no
    arm of this kind has, and the torque with it.  Stops at the first pivot <= 0.
    """
    n = a.shape[0]
    for i in range(n):
        for j in range(i + 1):
            work[i, j] = a[i, j] + a[j, i]
        work[i, i] = work[i, i] - bound
    for j in range(n):
        for i in range(j, n):
            acc = work[i, j]
            for c in range(j):
                acc -= work[i, c] * work[j, c] * work[c, c]
            if i == j:
                if not acc > 0.0:
                    return False
                work[j, j] = acc
            else:
                work[i, j] = acc / work[j, j]
    return True


@njit(cache=True)
def refresh_terms(theta, qd, bound, a_mat, b_vec, a_new, b_new, yc_work, guard_work):
    """The model terms from Theta into ``a_mat``, ``b_vec``; with a guard (``bound > 0``) only where the new
    A' passes :func:`inertia_plausible`, else the last accepted terms stay.  Returns whether they were taken."""
    if not bound > 0.0:
        model_terms(theta, qd, a_mat, b_vec, yc_work)
        return True
    model_terms(theta, qd, a_new, b_new, yc_work)
    if not inertia_plausible(a_new, bound, guard_work):
        return False
    a_mat[:, :] = a_new
    b_vec[:] = b_new
    return True


@njit(cache=True)
def actc_solve(refresh, consts, state, q, qd, q_d, qd_d, qdd_d, theta, period_s, u):
    """The ACTC law for a state (q, qd) and a reference (q_d, qd_d, qdd_d): model terms from Theta
    when due, servo term, solve ``A' U = rhs`` into ``u``; ``OK`` or ``FAIL_SINGULAR``."""
    n = q.shape[0]
    m = n * (n + 1) // 2
    k1 = consts[:n]
    k2 = consts[n:2 * n]
    a_mat = state[:n * n].reshape((n, n))
    o = n * n
    b_vec = state[o:o + n]
    yc_work = state[o + n:o + n + m]
    servo = state[o + n + m:o + 2 * n + m]
    rhs = state[o + 2 * n + m:o + 3 * n + m]
    o2 = o + 3 * n + m + n * (n + 1)
    gauss_work = state[o + 3 * n + m:o2].reshape((n, n + 1))
    if refresh:
        a_new = state[o2:o2 + n * n].reshape((n, n))
        b_new = state[o2 + n * n:o2 + n * n + n]
        guard_work = state[o2 + n * n + n:o2 + 2 * n * n + n].reshape((n, n))
        refresh_terms(theta, qd, consts[2 * n], a_mat, b_vec, a_new, b_new, yc_work, guard_work)
    servo_term(q, qd, q_d, qd_d, qdd_d, k1, k2, period_s, servo)
    for i in range(n):
        rhs[i] = servo[i] + b_vec[i]
        u[i] = 0.0
    rel_pivot = gauss_solve(a_mat, rhs, u, gauss_work)
    if not rel_pivot > 1e-14:
        return FAIL_SINGULAR
    return OK


@njit(cache=True)
def actc_step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u):
    """The compiled control law: :func:`actc_solve` on the measurement and the path's sample k."""
    return actc_solve(refresh, consts, state, qm, qdm, path.q[k], path.qd[k], path.qdd[k], theta, period_s, u)


class ActcReference:
    """The ACTC law step by step in Python (the oracle's, :class:`~archsim.contract.ControllerSetup`):
    the model terms kept from the last refresh, the servo term, Gaussian elimination of ``A' U = rhs``."""

    bitwise = True

    def __init__(self, n: int, k1: np.ndarray, k2: np.ndarray, period_s: float, path, bound: float = 0.0):
        self.k1, self.k2, self.period_s, self.path, self.bound = k1, k2, period_s, path, float(bound)
        self.a_mat, self.b_vec = np.zeros((n, n)), np.zeros(n)
        self._yc, self._servo, self._work = np.zeros(n * (n + 1) // 2), np.zeros(n), np.zeros((n, n + 1))
        self.refused = 0  # refreshes the guard refused (the run's count: RunResult.summary's law_refusals)

    def solve(self, refresh, q, qd, q_d, qd_d, qdd_d, theta):
        """(U, code) for a state and a reference, as :func:`actc_solve`."""
        if refresh:
            self.refresh(theta, qd)
        servo_term(q, qd, q_d, qd_d, qdd_d, self.k1, self.k2, self.period_s, self._servo)
        u = np.zeros(len(q))
        rel_pivot = gauss_solve(self.a_mat, self._servo + self.b_vec, u, self._work)
        return u, (OK if rel_pivot > 1e-14 else FAIL_SINGULAR)

    def refresh(self, theta, qd):
        """The model terms from Theta, or (the guard refusing its A') the last accepted ones."""
        if not self.bound > 0.0:
            model_terms(theta, qd, self.a_mat, self.b_vec, self._yc)
            return
        n = len(qd)
        a_new, b_new = np.zeros((n, n)), np.zeros(n)
        model_terms(theta, qd, a_new, b_new, self._yc)
        if inertia_plausible_ref(a_new, self.bound):
            self.a_mat[:], self.b_vec[:] = a_new, b_new
        else:
            self.refused += 1

    def torque(self, k, refresh, qm, qdm, theta):
        p = self.path
        return self.solve(refresh, qm, qdm, p.q[k], p.qd[k], p.qdd[k], theta)


def inertia_plausible_ref(a: np.ndarray, bound: float) -> bool:
    """Plain-Python :func:`inertia_plausible`, the same operations in the same order (a bitwise oracle)."""
    n = a.shape[0]
    w = [[0.0] * n for _ in range(n)]
    for i in range(n):
        for j in range(i + 1):
            w[i][j] = float(a[i, j]) + float(a[j, i])
        w[i][i] = w[i][i] - bound
    for j in range(n):
        for i in range(j, n):
            acc = w[i][j]
            for c in range(j):
                acc -= w[i][c] * w[j][c] * w[c][c]
            if i == j:
                if not acc > 0.0:
                    return False
                w[j][j] = acc
            else:
                w[i][j] = acc / w[j][j]
    return True


def guard_bound(cfg, ctx) -> float:
    """The guard's bound ``2 T / (F max_k tr D(q_d(k)))`` of a run (:func:`inertia_plausible`), D the
    controller's nominal inertia along the commanded path, F = ``law.guard_factor``; 0 (no guard) without
    encoder noise or with F = 0: a noise-free run is the law unguarded, bit for bit."""
    factor = float(cfg.get("law.guard_factor"))
    if cfg.noise_rad == 0 or factor == 0:
        return 0.0
    arm = fastdyn.pack(ctx.spec, 0.0, float(cfg.model_scale))
    largest = 0.0
    for q in ctx.q_des:
        mass = fastdyn.mass_matrix(arm, np.ascontiguousarray(q, dtype=float))
        trace = 0.0
        for i in range(mass.shape[0]):
            trace += float(mass[i, i])
        largest = max(largest, trace)
    return 2.0 * float(cfg.timing.period_s) / (factor * largest)


def _setup(cfg, ctx, nominal) -> ControllerSetup:
    n = ctx.spec.n
    k1, k2 = critically_damped_gains(n, cfg.omega_rad_s)
    bound = guard_bound(cfg, ctx)
    ref = ActcReference(n, k1, k2, cfg.timing.period_s, commanded_path(ctx), bound)
    return ControllerSetup(consts=np.concatenate([k1, k2, [bound]]), state_size=state_size(n), reference=ref)


def commanded_path(ctx) -> Path:
    """The run's commanded path as the compiled steps get it."""
    return Path(ctx.q_des, ctx.qd_des, ctx.qdd_des)


__all__ = [
    "coriolis_columns",
    "nominal_blocks",
    "nominal_theta",
    "theta_from_blocks",
    "model_terms",
    "gauss_solve",
    "inertia_plausible",
    "guard_bound",
    "servo_term",
    "control_law_ref",
    "critically_damped_gains",
    "n_params",
]
