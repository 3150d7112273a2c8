"""Fast rigid-body dynamics of a serial revolute arm (numba, nopython).

Why this exists: the closed loop integrates the plant with fixed-step RK4
(4 forward-dynamics calls per sub-step, 4 or more sub-steps per 16 ms sample:
docs/plant.md, "The step"), and the sweeps run thousands of closed loops.  ``pin.aba`` called from Python costs
~3.6 us per call plus the Python overhead of every RK4 stage; these kernels do
a whole sample in one compiled call.  Pinocchio stays the reference:
:func:`archsim.dynamics.integrate.rk4_zoh_pin` is the same integrator on ``pin.aba``, and
``tests/test_dynamics.py`` / ``tests/test_urdf_robot.py`` check every kernel
here against Pinocchio (and Pinocchio against an independent Newton-Euler
written from the DH table).

The arm is the one :func:`archsim.dynamics.robot.build_model` builds
(docs/plant.md): any serial chain of revolute joints, each a fixed placement
(rotation, translation) in its parent's frame and an axis, link i's mass
properties in joint frame i, optional payload = point mass at the tool point,
``mass_scale`` on every link mass and inertia.  Nothing assumes six joints.

Kernel frames.  :func:`pack` re-chooses each link's frame (a rotation about
its own axis, which commutes with the joint's turn, and an alignment of the
axis with z) so that every link-to-parent rotation has the DH form
``Rx(alpha_k) Rz(q_k + theta_k)``: any fixed rotation is
``Rz(phi) Rx(alpha) Rz(psi)`` (z-x-z Euler angles); ``Rz(psi)`` joins the
joint's own turn as the offset ``theta_k``, ``Rz(phi)`` turns the parent's frame
about the parent's axis (offset ``theta_{k-1}``).  The translation stays a
general ``(px, py, pz)`` (no common normal is sought, so near-parallel axes
are not ill-conditioned).  A DH arm packs to ``theta = 0``, ``py = 0``, and
the kernels skip the offset additions and the mass matrix's py terms when
they are 0: the same arithmetic (and operation counts) as the DH-only
kernels that preceded these (docs/plant.md).

Friction: :func:`rnea`, :func:`bias` and :func:`mass_matrix` are rigid body
only.  :func:`forward_dynamics` (and so :func:`archsim.dynamics.integrate.rk4_zoh`) adds viscous friction
``tau_f = b * qd`` opposing motion: they solve
``M(q) qdd = tau - b qd - h(q, qd)``, so ``rnea(q, qd, qdd) + b qd = tau``.

Forward dynamics is RNEA (bias) + composite-rigid-body mass matrix +
Cholesky rather than the articulated-body algorithm: for n near 6 the
operation counts of the two are comparable (Featherstone, *Rigid Body
Dynamics Algorithms*, 2008, on efficiency), and this way reuses the two
kernels that are checked against Pinocchio anyway.  ABA was not written here,
so no measured comparison with it exists; the measured cost of this one is in
``docs/plant.md`` (``bench/dynamics.py``).

Costs (see ``docs/plant.md``): ~0.9 us per forward-dynamics evaluation inside
compiled code for n = 6, but ~5 us when called from Python, almost all of it
numba typing the :class:`Arm` argument.  Hot loops should therefore call
:func:`rk4_zoh` once per control sample (or call the kernels from their own
numba code).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from archsim.dynamics import portable
from archsim.dynamics.frames import kernel_frames, rx, rz
from archsim.dynamics.portable import sincos1
from archsim.dynamics.robot import RobotSpec

__all__ = [
    "Arm",
    "pack",
    "rnea",
    "bias",
    "mass_matrix",
    "forward_dynamics",
]


# Columns of Arm.table (row k describes kernel frame k and link k).
_CA, _SA, _PX, _PY, _PZ = 0, 1, 2, 3, 4  # cos, sin alpha_k; (px, py, pz): kernel frame k's origin in frame k-1
_OFF = 5  # joint offset theta_k: frame k turns by Rz(q_k + theta_k)
_M = 6  # mass
_H = 7  # 7..9: first moment m c in kernel frame k
_IO = 10  # 10..18: inertia about the frame's origin, row-major
_B = 19  # viscous friction
_NCOL = 20

# Columns of the work array (row k: joint k).
_WC, _WS = 0, 1  # cos, sin (q + theta)
_WV = 2  # 2..7: omega, omegadot
_WA = 8  # 8..10: origin acceleration (gravity folded in)
_WF = 11  # 11..16: force, moment about the origin
_WHC = 17  # 17..19: composite first moment
_WIC = 20  # 20..28: composite origin inertia, row-major
_NWORK = 29


class Arm(NamedTuple):
    """A serial revolute arm as plain float64 arrays (n links), for the kernels.

    ``table`` and ``gravity`` are all the kernels read; the other fields
    describe the kernel frames for a reader.  Treat an ``Arm`` as constant;
    make a new one with :func:`pack` to change it.

    Attributes
    ----------
    alpha : (n,) twist alpha_k of the rotation ``Rx(alpha_k) Rz(q_k + theta_k)`` (rad).
    offset : (n,) joint offsets theta_k (rad).
    position : (n, 3) kernel frame k's origin in frame k-1 (m; unused for k = 0).
    mass : (n,) link masses (kg), mass_scale and payload included.
    com : (n, 3) CoM of link k in kernel frame k (m), payload included.
    inertia : (n, 3, 3) inertia of link k about its CoM in kernel frame k (kg m^2),
        mass_scale and payload included.
    gravity : (3,) gravity in kernel frame -1 (the base turned by the first offset) (m/s^2).
    viscous : (n,) viscous friction coefficients b_k (N m s/rad).
    table : (n, 20) row k: ``cos alpha_k, sin alpha_k, px, py, pz, theta_k``,
        mass, first moment ``m c`` (3) and inertia about the origin (9,
        row-major) in kernel frame k, viscous b_k.  One array rather than many,
        because numba reference-counts every array argument of every call.
    """

    alpha: np.ndarray
    offset: np.ndarray
    position: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray
    viscous: np.ndarray
    table: np.ndarray


def _point_inertia(c: np.ndarray) -> np.ndarray:
    """``|c|^2 E - c c^T``: the inertia of a unit point mass at ``c`` about the origin."""
    return portable.dot(c, c) * np.eye(3) - np.outer(c, c)


def pack(
    spec: RobotSpec,
    payload_kg: float = 0.0,
    mass_scale: float = 1.0,
    viscous_nms_rad: float | np.ndarray | None = None,
) -> Arm:
    """The kernels' arrays for ``spec`` (same arm as ``build_model(spec, payload_kg, mass_scale)``).

    Parameters
    ----------
    spec : RobotSpec
    payload_kg : float
        Point mass at the tool point, merged into link n.
        Not scaled by ``mass_scale`` (as in :func:`archsim.dynamics.robot.build_model`).
    mass_scale : float
        Multiplies every link's mass and inertia.
    viscous_nms_rad : float or array of n floats, optional
        Viscous friction b_i (N m s/rad); a scalar applies to every joint.  Default 0.

    Returns
    -------
    Arm
    """
    n = spec.n
    if payload_kg < 0:
        raise ValueError(f"payload_kg = {payload_kg!r}: expected a mass >= 0 kg")
    angles, beta, frame, poss, rots = kernel_frames(spec)
    alpha = np.array([a[1] for a in angles])
    offset = np.array([angles[k][2] + beta[k] for k in range(n)])
    position = np.array([portable.chain(rz(-angles[k][0]), poss[k]) for k in range(n)])
    for k in range(n):
        rebuilt = portable.chain(rz(angles[k][0]), rx(alpha[k]), rz(angles[k][2]))
        assert np.allclose(rebuilt, rots[k], rtol=0.0, atol=1e-12), "z-x-z decomposition"
    mass = mass_scale * np.asarray(spec.mass_kg, dtype=float)
    com = np.array([portable.chain(frame[k].T, spec.com_m[k]) for k in range(n)], dtype=float).reshape(n, 3)
    inertia = np.array([mass_scale * portable.chain(frame[k].T, spec.inertia_kg_m2[k], frame[k]) for k in range(n)],
                       dtype=float).reshape(n, 3, 3)
    if payload_kg > 0:
        # Merge the point mass at the tool point into link n (parallel-axis theorem).
        tool = portable.chain(frame[-1].T, spec.tool_m)
        m, s = mass[-1], com[-1].copy()
        total = m + payload_kg
        c = (m * s + payload_kg * tool) / total
        inertia[-1] = inertia[-1] + m * _point_inertia(s - c) + payload_kg * _point_inertia(tool - c)
        mass[-1], com[-1] = total, c
    if viscous_nms_rad is None:
        viscous = np.zeros(n)
    else:
        viscous = np.broadcast_to(np.asarray(viscous_nms_rad, dtype=float), (n,)).copy()
    table = np.zeros((n, _NCOL))
    table[:, _CA], table[:, _SA] = [a[3] for a in angles], [a[4] for a in angles]
    table[:, _PX:_PZ + 1] = position
    table[:, _OFF] = offset
    for k in range(n):
        table[k, _M] = mass[k]
        table[k, _H:_H + 3] = mass[k] * com[k]
        table[k, _IO:_IO + 9] = (inertia[k] + mass[k] * _point_inertia(com[k])).ravel()
    table[:, _B] = viscous
    beta0 = angles[0][0]
    return Arm(
        alpha=alpha,
        offset=offset,
        position=position,
        mass=mass,
        com=com,
        inertia=inertia,
        gravity=portable.chain(rz(-beta0), spec.gravity_m_s2),
        viscous=viscous,
        table=table,
    )

# --- frame changes --------------------------------------------------------------------------
# R = Rx(alpha) Rz(q) maps child joint-frame coordinates to the parent's.


@njit(cache=True)
def _rot(ca, sa, cq, sq, v0, v1, v2):
    """``R v`` (child -> parent)."""
    u1 = sq * v0 + cq * v1
    return cq * v0 - sq * v1, ca * u1 - sa * v2, sa * u1 + ca * v2


@njit(cache=True)
def _rot_t(ca, sa, cq, sq, v0, v1, v2):
    """``R^T v`` (parent -> child)."""
    u1 = ca * v1 + sa * v2
    return cq * v0 + sq * u1, -sq * v0 + cq * u1, -sa * v1 + ca * v2


@njit(cache=True)
def _cross(x0, x1, x2, y0, y1, y2):
    return x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0


@njit(cache=True)
def _trig(tab, q, work):
    """``cos, sin (q_k + theta_k)`` into ``work`` (theta_k: the joint offset of :func:`pack`; a DH arm has none)."""
    for k in range(q.shape[0]):
        x = q[k]
        if tab[k, _OFF] != 0.0:
            x = x + tab[k, _OFF]
        work[k, _WS], work[k, _WC] = sincos1(x)  # not libm's: the same bits on every CPU (portable.py)


@njit(cache=True)
def _rnea_into(tab, gravity, qd, qdd, with_qdd, work, tau):
    """Rigid-body inverse dynamics (recursive Newton-Euler) in joint frames, into ``tau``.

    Needs ``cos q, sin q`` in ``work`` (:func:`_trig`).  ``qdd`` is read only
    if ``with_qdd`` (else taken as 0).  Gravity enters as a base acceleration ``-g``.
    """
    n = qd.shape[0]
    w0 = w1 = w2 = 0.0
    wd0 = wd1 = wd2 = 0.0
    a0, a1, a2 = -gravity[0], -gravity[1], -gravity[2]
    for k in range(n):
        ca, sa, px, py, pz = tab[k, _CA], tab[k, _SA], tab[k, _PX], tab[k, _PY], tab[k, _PZ]
        cq, sq = work[k, _WC], work[k, _WS]
        # Acceleration of this joint frame's origin, in the parent frame, then rotated in.
        t0, t1, t2 = _cross(w0, w1, w2, px, py, pz)
        u0, u1, u2 = _cross(w0, w1, w2, t0, t1, t2)
        s0, s1, s2 = _cross(wd0, wd1, wd2, px, py, pz)
        a0, a1, a2 = _rot_t(ca, sa, cq, sq, a0 + s0 + u0, a1 + s1 + u1, a2 + s2 + u2)
        r0, r1, r2 = _rot_t(ca, sa, cq, sq, w0, w1, w2)
        wd0, wd1, wd2 = _rot_t(ca, sa, cq, sq, wd0, wd1, wd2)
        qdk = qd[k]
        # omegadot = R^T omegadot_p + (R^T omega_p) x (qd e_z) + qdd e_z
        wd0 += r1 * qdk
        wd1 -= r0 * qdk
        if with_qdd:
            wd2 += qdd[k]
        w0, w1, w2 = r0, r1, r2 + qdk
        m = tab[k, _M]
        h0, h1, h2 = tab[k, _H], tab[k, _H + 1], tab[k, _H + 2]
        i00, i01, i02 = tab[k, _IO], tab[k, _IO + 1], tab[k, _IO + 2]
        i10, i11, i12 = tab[k, _IO + 3], tab[k, _IO + 4], tab[k, _IO + 5]
        i20, i21, i22 = tab[k, _IO + 6], tab[k, _IO + 7], tab[k, _IO + 8]
        # f = m a + omegadot x h + omega x (omega x h)
        t0, t1, t2 = _cross(w0, w1, w2, h0, h1, h2)
        u0, u1, u2 = _cross(w0, w1, w2, t0, t1, t2)
        s0, s1, s2 = _cross(wd0, wd1, wd2, h0, h1, h2)
        work[k, _WF] = m * a0 + s0 + u0
        work[k, _WF + 1] = m * a1 + s1 + u1
        work[k, _WF + 2] = m * a2 + s2 + u2
        # n = I_o omegadot + omega x (I_o omega) + h x a
        l0 = i00 * w0 + i01 * w1 + i02 * w2
        l1 = i10 * w0 + i11 * w1 + i12 * w2
        l2 = i20 * w0 + i21 * w1 + i22 * w2
        t0, t1, t2 = _cross(w0, w1, w2, l0, l1, l2)
        s0, s1, s2 = _cross(h0, h1, h2, a0, a1, a2)
        work[k, _WF + 3] = i00 * wd0 + i01 * wd1 + i02 * wd2 + t0 + s0
        work[k, _WF + 4] = i10 * wd0 + i11 * wd1 + i12 * wd2 + t1 + s1
        work[k, _WF + 5] = i20 * wd0 + i21 * wd1 + i22 * wd2 + t2 + s2
    # Backward pass: add each link's force, moved into its parent's frame.
    for k in range(n - 1, 0, -1):
        tau[k] = work[k, _WF + 5]
        ca, sa, px, py, pz = tab[k, _CA], tab[k, _SA], tab[k, _PX], tab[k, _PY], tab[k, _PZ]
        cq, sq = work[k, _WC], work[k, _WS]
        f0, f1, f2 = _rot(ca, sa, cq, sq, work[k, _WF], work[k, _WF + 1], work[k, _WF + 2])
        n0, n1, n2 = _rot(ca, sa, cq, sq, work[k, _WF + 3], work[k, _WF + 4], work[k, _WF + 5])
        t0, t1, t2 = _cross(px, py, pz, f0, f1, f2)
        work[k - 1, _WF] += f0
        work[k - 1, _WF + 1] += f1
        work[k - 1, _WF + 2] += f2
        work[k - 1, _WF + 3] += n0 + t0
        work[k - 1, _WF + 4] += n1 + t1
        work[k - 1, _WF + 5] += n2 + t2
    tau[0] = work[0, _WF + 5]


@njit(cache=True)
def _crba_into(tab, work, mm):
    """Joint-space mass matrix (composite rigid body algorithm) into the lower triangle of ``mm``.

    Needs ``cos q, sin q`` in ``work``.  The composite first moment and origin
    inertia of the subtree k..n-1 (joint frame k) are built in ``work``; its
    mass is a running sum.
    """
    n = work.shape[0]
    for k in range(n):
        for i in range(3):
            work[k, _WHC + i] = tab[k, _H + i]
        for i in range(9):
            work[k, _WIC + i] = tab[k, _IO + i]
    mc = 0.0
    for k in range(n - 1, 0, -1):
        mc += tab[k, _M]
        ca, sa, px, py, pz = tab[k, _CA], tab[k, _SA], tab[k, _PX], tab[k, _PY], tab[k, _PZ]
        c, s = work[k, _WC], work[k, _WS]
        # h_r = R h; I_r = R I R^T (rotate the columns, then the rows; I is symmetric).
        r0, r1, r2 = _rot(ca, sa, c, s, work[k, _WHC], work[k, _WHC + 1], work[k, _WHC + 2])
        b00, b10, b20 = _rot(ca, sa, c, s, work[k, _WIC], work[k, _WIC + 3], work[k, _WIC + 6])
        b01, b11, b21 = _rot(ca, sa, c, s, work[k, _WIC + 1], work[k, _WIC + 4], work[k, _WIC + 7])
        b02, b12, b22 = _rot(ca, sa, c, s, work[k, _WIC + 2], work[k, _WIC + 5], work[k, _WIC + 8])
        i00, i01, i02 = _rot(ca, sa, c, s, b00, b01, b02)
        i10, i11, i12 = _rot(ca, sa, c, s, b10, b11, b12)
        i20, i21, i22 = _rot(ca, sa, c, s, b20, b21, b22)
        # Move the origin by p = (px, py, pz): + m (|p|^2 E - p p^T) + 2 (p.h_r) E - p h_r^T - h_r p^T.
        # A DH arm has py = 0 (p = (a, 0, d)); the py terms are done only when py is not 0.
        j = k - 1
        pp = px * px + pz * pz
        ph = px * r0 + pz * r2
        x01 = -px * r1
        x12 = -pz * r1
        if py != 0.0:
            pp += py * py
            ph += py * r1
            i11 -= py * (mc * py + 2.0 * r1)
            x01 -= py * (mc * px + r0)
            x12 -= py * (mc * pz + r2)
            work[j, _WHC + 1] += mc * py
        i00 += mc * (pp - px * px) + 2.0 * ph - 2.0 * px * r0
        i11 += mc * pp + 2.0 * ph
        i22 += mc * (pp - pz * pz) + 2.0 * ph - 2.0 * pz * r2
        x02 = -mc * px * pz - px * r2 - r0 * pz
        work[j, _WHC] += r0 + mc * px
        work[j, _WHC + 1] += r1
        work[j, _WHC + 2] += r2 + mc * pz
        work[j, _WIC] += i00
        work[j, _WIC + 1] += i01 + x01
        work[j, _WIC + 2] += i02 + x02
        work[j, _WIC + 3] += i10 + x01
        work[j, _WIC + 4] += i11
        work[j, _WIC + 5] += i12 + x12
        work[j, _WIC + 6] += i20 + x02
        work[j, _WIC + 7] += i21 + x12
        work[j, _WIC + 8] += i22
    for k in range(n):
        # Spatial force of subtree k for a unit qdd_k: f = e_z x h, n = I e_z; carried to the root.
        f0, f1, f2 = -work[k, _WHC + 1], work[k, _WHC], 0.0
        n0, n1, n2 = work[k, _WIC + 2], work[k, _WIC + 5], work[k, _WIC + 8]
        mm[k, k] = n2
        for j in range(k, 0, -1):
            ca, sa, px, py, pz = tab[j, _CA], tab[j, _SA], tab[j, _PX], tab[j, _PY], tab[j, _PZ]
            f0, f1, f2 = _rot(ca, sa, work[j, _WC], work[j, _WS], f0, f1, f2)
            n0, n1, n2 = _rot(ca, sa, work[j, _WC], work[j, _WS], n0, n1, n2)
            t0, t1, t2 = _cross(px, py, pz, f0, f1, f2)
            n0 += t0
            n1 += t1
            n2 += t2
            mm[k, j - 1] = n2


@njit(cache=True)
def _cholesky_solve(mm, x):
    """Solve ``mm x = b`` in place (``x`` holds b); only the lower triangle of ``mm`` is read, and it is overwritten by L."""
    n = x.shape[0]
    for j in range(n):
        s = mm[j, j]
        for k in range(j):
            s -= mm[j, k] * mm[j, k]
        ljj = np.sqrt(s)
        mm[j, j] = ljj
        for i in range(j + 1, n):
            s = mm[i, j]
            for k in range(j):
                s -= mm[i, k] * mm[j, k]
            mm[i, j] = s / ljj
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= mm[i, k] * x[k]
        x[i] = s / mm[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= mm[k, i] * x[k]
        x[i] = s / mm[i, i]


@njit(cache=True)
def _fd_into(tab, gravity, q, qd, tau, work, mm, qdd):
    """``qdd = M^-1 (tau - b qd - h)`` with the work arrays ``work`` (n, 29) and ``mm`` (n, n)."""
    _trig(tab, q, work)
    _rnea_into(tab, gravity, qd, qd, False, work, qdd)
    for k in range(q.shape[0]):
        qdd[k] = tau[k] - tab[k, _B] * qd[k] - qdd[k]
    _crba_into(tab, work, mm)
    _cholesky_solve(mm, qdd)



# --- public kernels -------------------------------------------------------------------------


@njit(cache=True)
def rnea(arm, q, qd, qdd):
    """Rigid-body inverse dynamics ``tau = M(q) qdd + h(q, qd)`` (recursive Newton-Euler).

    Parameters
    ----------
    arm : Arm
        From :func:`pack`.
    q, qd, qdd : (n,) float64 arrays
        Joint positions (rad), velocities (rad/s), accelerations (rad/s^2).

    Returns
    -------
    tau : (n,) float64 array
        Joint torques (N m), gravity included, friction *not* included.
    """
    n = q.shape[0]
    work = np.empty((n, _NWORK))
    tau = np.empty(n)
    _trig(arm.table, q, work)
    _rnea_into(arm.table, arm.gravity, qd, qdd, True, work, tau)
    return tau


@njit(cache=True)
def bias(arm, q, qd):
    """``h(q, qd)`` = gravity + Coriolis/centrifugal torques (N m), i.e. ``rnea(q, qd, 0)``; no friction."""
    n = q.shape[0]
    work = np.empty((n, _NWORK))
    tau = np.empty(n)
    _trig(arm.table, q, work)
    _rnea_into(arm.table, arm.gravity, qd, qd, False, work, tau)
    return tau


@njit(cache=True)
def mass_matrix(arm, q):
    """Joint-space inertia matrix ``M(q)`` (n, n), symmetric (composite rigid body algorithm)."""
    n = q.shape[0]
    work = np.empty((n, _NWORK))
    mm = np.empty((n, n))
    _trig(arm.table, q, work)
    _crba_into(arm.table, work, mm)
    for i in range(n):
        for j in range(i + 1, n):
            mm[i, j] = mm[j, i]
    return mm


@njit(cache=True)
def forward_dynamics(arm, q, qd, tau):
    """Joint accelerations ``qdd`` solving ``M(q) qdd = tau - b qd - h(q, qd)``.

    RNEA for ``h``, composite-rigid-body mass matrix, Cholesky solve (see the
    module docstring).  Viscous friction ``b`` is ``arm.viscous``.

    Parameters
    ----------
    arm : Arm
    q, qd, tau : (n,) float64 arrays
        rad, rad/s, N m.

    Returns
    -------
    qdd : (n,) float64 array (rad/s^2)
    """
    n = q.shape[0]
    qdd = np.empty(n)
    _fd_into(arm.table, arm.gravity, q, qd, tau, np.empty((n, _NWORK)), np.empty((n, n)), qdd)
    return qdd

