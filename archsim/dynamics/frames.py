"""Kernel frames: a serial revolute chain's frames re-chosen so that every link-to-parent rotation is DH-shaped.

A revolute joint's link frame may be turned about the joint's axis at will
(the turn commutes with the joint's own), and the axis may be aligned with z.
So any fixed placement rotation, written in z-x-z Euler angles
``Rz(phi) Rx(alpha) Rz(psi)``, can be carried by the rotation
``Rx(alpha) Rz(q + theta)`` of the compiled kernels (:mod:`archsim.dynamics.fastdyn`):
``Rz(psi)`` joins the joint's own turn, ``Rz(phi)`` turns the parent's frame
about the parent's axis (docs/plant.md).  These are the helpers of that
change of frames; :func:`archsim.dynamics.fastdyn.pack` applies them.
"""

from __future__ import annotations

import math

import numpy as np

from archsim.dynamics import portable


def rz(t: float) -> np.ndarray:
    """Rotation about z by ``t`` rad (exactly the identity for 0)."""
    if t == 0.0:
        return np.eye(3)
    c, s = portable.cos1(t), portable.sin1(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def align_z(axis: np.ndarray) -> np.ndarray:
    """A rotation A with ``A e_z = axis`` (the identity for z, Rx(pi) for -z: exact for the common axes)."""
    a = np.asarray(axis, dtype=float)
    if np.array_equal(a, (0.0, 0.0, 1.0)):
        return np.eye(3)
    if np.array_equal(a, (0.0, 0.0, -1.0)):
        return np.diag([1.0, -1.0, -1.0])
    if np.array_equal(a, (1.0, 0.0, 0.0)):
        return np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # Ry(pi/2)
    if np.array_equal(a, (0.0, 1.0, 0.0)):
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])  # Rx(-pi/2)
    v = np.cross((0.0, 0.0, 1.0), a)
    s2, c = portable.dot(v, v), float(a[2])
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    if s2 < 1e-24:  # along -z up to round-off
        return np.diag([1.0, -1.0, -1.0])
    return np.eye(3) + vx + portable.matmul(vx, vx) * ((1.0 - c) / s2)


def zxz(rot: np.ndarray) -> tuple[float, float, float, float, float]:
    """``(phi, alpha, psi, cos alpha, sin alpha)`` with ``rot = Rz(phi) Rx(alpha) Rz(psi)``, phi in (-pi/2, pi/2].

    A pure ``Rx(alpha)`` (a DH placement) gives ``phi = psi = 0`` and its own cos, sin alpha entries.
    """
    r02, r12 = rot[0, 2], rot[1, 2]
    phi = math.atan2(r02, -r12) if (r02 != 0.0 or r12 != 0.0) else 0.0
    if phi > math.pi / 2:
        phi -= math.pi
    elif phi <= -math.pi / 2:
        phi += math.pi
    nrm = portable.matmul(rz(-phi), np.asarray(rot, dtype=float))  # = Rx(alpha) Rz(psi)
    alpha = math.atan2(-nrm[1, 2], nrm[2, 2])
    psi = math.atan2(-nrm[0, 1], nrm[0, 0])
    return phi, alpha, psi, float(nrm[2, 2]), float(-nrm[1, 2])


def rx(alpha: float) -> np.ndarray:
    """Rotation about x by ``alpha`` rad."""
    ca, sa = portable.cos1(alpha), portable.sin1(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])


def kernel_frames(spec):
    """The change to kernel frames (module docstring) of a :class:`~archsim.dynamics.robot.RobotSpec`.

    Returns per joint the z-x-z angles of its axis-aligned placement rotation, the turn beta_k of
    its frame, kernel frame k in spec frame k, the axis-aligned placement positions and rotations.
    """
    n = spec.n
    # 1. Align every axis with z: frame k' = frame k A_k (A_k e_z = axis_k).
    align = [align_z(spec.axis[k]) for k in range(n)]
    rots, poss = [], []
    for k in range(n):
        parent = align[k - 1] if k > 0 else np.eye(3)
        rots.append(portable.chain(parent.T, spec.placement_rot[k], align[k]))
        poss.append(portable.chain(parent.T, spec.placement_m[k]))
    # 2. z-x-z: placement rotation Rz(phi_k) Rx(alpha_k) Rz(psi_k); kernel frame k = frame k' Rz(beta_k), beta_k = phi_{k+1}.
    angles = [zxz(r) for r in rots]
    beta = [angles[k + 1][0] if k + 1 < n else 0.0 for k in range(n)]
    frame = [portable.chain(align[k], rz(beta[k])) for k in range(n)]  # kernel frame k in spec frame k
    return angles, beta, frame, poss, rots
