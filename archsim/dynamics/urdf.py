"""URDF export of a :class:`~archsim.dynamics.robot.RobotSpec` (the same arm as :func:`~archsim.dynamics.robot.build_model`).

Link i's URDF frame is Pinocchio's joint-i frame (DH frame i-1 turned by q_i);
its inertial origin is ``C_i`` applied to the CoM, with rpy ``(alpha_i, 0, 0)``
so the diagonal inertia stays diagonal.  A massless ``tool`` link sits at ``C_n``.
"""

from __future__ import annotations

import numpy as np

from archsim.dynamics.robot import RobotSpec


def _f(x: float) -> str:
    return repr(float(x))


def _origin(xyz, rpy) -> str:
    return f'<origin xyz="{" ".join(map(_f, xyz))}" rpy="{" ".join(map(_f, rpy))}"/>'


def write_urdf(spec: RobotSpec) -> str:
    """URDF text of ``spec`` (SI units, revolute joints about z)."""
    lines = ['<?xml version="1.0"?>', f'<robot name="{spec.name}">', '  <link name="base_link"/>']
    for i in range(spec.n):
        alpha = spec.alpha_rad[i]
        ca, sa = np.cos(alpha), np.sin(alpha)
        s = spec.com_m[i]
        # C_i = Tz(d) Tx(a) Rx(alpha): point s in frame i -> joint frame.
        com = np.array([spec.a_m[i] + s[0], ca * s[1] - sa * s[2], spec.d_m[i] + sa * s[1] + ca * s[2]])
        ixx, iyy, izz = spec.inertia_kg_m2[i]
        lines += [
            f'  <link name="link{i + 1}">',
            "    <inertial>",
            f"      {_origin(com, (alpha, 0.0, 0.0))}",
            f'      <mass value="{_f(spec.mass_kg[i])}"/>',
            f'      <inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/>',
            "    </inertial>",
            "  </link>",
        ]
        parent = "base_link" if i == 0 else f"link{i}"
        if i == 0:
            xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        else:
            xyz, rpy = (spec.a_m[i - 1], 0.0, spec.d_m[i - 1]), (spec.alpha_rad[i - 1], 0.0, 0.0)
        lines += [
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i + 1}"/>',
            f"    {_origin(xyz, rpy)}",
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_f(spec.q_min_rad[i])}" upper="{_f(spec.q_max_rad[i])}" effort="1e6" velocity="100"/>',
            "  </joint>",
        ]
    n = spec.n
    lines += [
        '  <link name="tool"/>',
        '  <joint name="tool_joint" type="fixed">',
        f'    <parent link="link{n}"/>',
        '    <child link="tool"/>',
        f"    {_origin((spec.a_m[n - 1], 0.0, spec.d_m[n - 1]), (spec.alpha_rad[n - 1], 0.0, 0.0))}",
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"
