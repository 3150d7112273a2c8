"""Operation counts of fastdyn's rigid-body kernels, derived from n (the model part of computed torque).

:func:`archsim.dynamics.fastdyn.bias` (recursive Newton-Euler with qdd = 0)
and :func:`archsim.dynamics.fastdyn.mass_matrix` (composite rigid body
algorithm) as they execute, counted from their source and checked against
the code by ``tests/test_graph_counts.py``.  Conventions (as for every graph
of :mod:`archsim.algorithms`): a sum the code starts at the constant 0.0
costs one addition fewer than its terms (Table 5.1's convention); a negation
counts as an addition; multiplications by constant zeros the code performs
(the 0 in the joint offset ``(px, 0, pz)``) are counted.  ``cos q``, ``sin q``
(:func:`fastdyn._trig`) are trigonometric evaluations, not in mult/add/div:
:func:`trig_evaluations`.

The counts are those of a DH arm, whose kernel frames have ``py = 0`` and no
joint offset theta (every DH robot packs so, and the thesis's arm is one).
An arm whose frames need them (a URDF arm, docs/plant.md) also executes,
per kernel call, one addition per joint with an offset (before cos and sin)
and, per subtree of the mass matrix whose translation has py != 0, 10 mult
and 9 add (RNEA's cross products with p count py's products either way);
the graphs, functions of n alone, do not count these.
"""

from __future__ import annotations

from archsim.algorithms.taskgraph import Ops

# Building blocks of fastdyn (per call): R v or R^T v with R = Rx(alpha) Rz(q); a cross product.
_ROT = Ops(mult=8, add=4)      # _rot: u1 = s v0 + c v1, then three 2-term sums
_ROT_T = Ops(mult=8, add=6)    # _rot_t: the same, plus 2 negations (-sq v0, -sa v1)
_CROSS = Ops(mult=6, add=3)


def trig_evaluations(n: int) -> int:
    """cos q_k and sin q_k for every joint: 2n per call of a kernel (each kernel evaluates its own)."""
    return 2 * n


def rnea_ops(n: int, with_qdd: bool = False) -> Ops:
    """Recursive Newton-Euler in joint frames (``fastdyn._rnea_into``); ``with_qdd`` False is ``fastdyn.bias``.

    Per link, forward: origin acceleration (3 cross products, 2 sums of 3
    vectors), omega, omegadot and a rotated in (3 R^T), omegadot += omega x qd
    e_z (2 mult, 2 add), omega_z += qd (1 add), [omegadot_z += qdd], force
    m a + omegadot x h + omega x (omega x h) (3 cross, 3 mult, 6 add), moment
    I omegadot + omega x (I omega) + h x a (I omega: 9 mult 6 add, 2 cross,
    I omegadot + two vectors: 9 mult 12 add).  Per link but the first,
    backward: force and moment rotated to the parent (2 R), p x f (1 cross),
    6 accumulations and 3 additions of p x f.  Once: base acceleration -g
    (3 negations).
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    forward = (_CROSS.scale(3) + Ops(add=6) + _ROT_T.scale(3) + Ops(mult=2, add=3 + int(with_qdd))
               + _CROSS.scale(3) + Ops(mult=3, add=6) + Ops(mult=9, add=6) + _CROSS.scale(2) + Ops(mult=9, add=12))
    backward = _ROT.scale(2) + _CROSS + Ops(add=9)
    return forward.scale(n) + backward.scale(n - 1) + Ops(add=3)


def crba_ops(n: int) -> Ops:
    """Composite rigid body mass matrix (``fastdyn._crba_into``; the mirror into the upper triangle is copies).

    Per link k = n-1..1, the subtree's first moment and origin inertia are
    rotated into the parent frame (R h, R I R^T: 7 R) and moved by the joint
    offset p (|p|^2 and p.h: 4 mult 2 add; the inertia's diagonal 12 mult 10
    add; its off-diagonal 6 mult 2 add and 3 negations) and accumulated (first
    moment 2 mult 5 add, inertia 15 add); the subtree masses are a running
    sum (n-1 masses, n-2 additions).  Then for each column k, a unit qdd_k's
    force is carried from joint k down to the root: 1 negation, and for each
    of the k joints crossed 2 R, 1 cross product and 3 additions.
    """
    if n < 1:
        raise ValueError("n must be >= 1")
    subtree = _ROT.scale(7) + Ops(mult=4, add=2) + Ops(mult=12, add=10) + Ops(mult=6, add=2 + 3) + Ops(mult=2, add=5 + 15)
    masses = Ops(add=max(n - 2, 0))
    carry = _ROT.scale(2) + _CROSS + Ops(add=3)
    return subtree.scale(n - 1) + masses + Ops(add=n) + carry.scale(n * (n - 1) // 2)
