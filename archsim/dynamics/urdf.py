"""URDF export of a :class:`~archsim.dynamics.robot.RobotSpec` (the same arm as :func:`~archsim.dynamics.robot.build_model`).

Link i's URDF frame is joint frame i of the spec (Pinocchio's): the joint's
origin is the spec's placement (rotation as roll-pitch-yaw), its axis the
spec's axis; the link's inertial origin is its CoM with rpy 0, so the
inertia tensor is written in full (ixy, ixz, iyz included).  A massless
``tool`` link sits at the tool frame.  Reading the file back
(``--robot arm.urdf``, :func:`archsim.dynamics.robot.from_urdf`) gives the same
spec up to round-off (``tests/test_urdf_robot.py``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from archsim.dynamics.robot import RobotSpec


def _f(x: float) -> str:
    return repr(float(x))


def _origin(xyz, rot) -> str:
    rpy = pin.rpy.matrixToRpy(np.asarray(rot, dtype=float))
    return f'<origin xyz="{" ".join(map(_f, xyz))}" rpy="{" ".join(map(_f, rpy))}"/>'


def write_urdf(spec: RobotSpec) -> str:
    """URDF text of ``spec`` (SI units, revolute joints with the spec's limits)."""
    lines = ['<?xml version="1.0"?>', f'<robot name="{spec.name}">', '  <link name="base_link"/>']
    velocity = spec.v_max_rad_s if spec.v_max_rad_s is not None else np.full(spec.n, 100.0)
    for i in range(spec.n):
        inertia = spec.inertia_kg_m2[i]
        lines += [
            f'  <link name="link{i + 1}">',
            "    <inertial>",
            f"      {_origin(spec.com_m[i], np.eye(3))}",
            f'      <mass value="{_f(spec.mass_kg[i])}"/>',
            f'      <inertia ixx="{_f(inertia[0, 0])}" ixy="{_f(inertia[0, 1])}" ixz="{_f(inertia[0, 2])}" '
            f'iyy="{_f(inertia[1, 1])}" iyz="{_f(inertia[1, 2])}" izz="{_f(inertia[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]
        parent = "base_link" if i == 0 else f"link{i}"
        lines += [
            f'  <joint name="{spec.joint_names[i]}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="link{i + 1}"/>',
            f"    {_origin(spec.placement_m[i], spec.placement_rot[i])}",
            f'    <axis xyz="{" ".join(map(_f, spec.axis[i]))}"/>',
            f'    <limit lower="{_f(spec.q_min_rad[i])}" upper="{_f(spec.q_max_rad[i])}" effort="1e6" '
            f'velocity="{_f(velocity[i])}"/>',
            "  </joint>",
        ]
    n = spec.n
    lines += [
        '  <link name="tool"/>',
        '  <joint name="tool_joint" type="fixed">',
        f'    <parent link="link{n}"/>',
        '    <child link="tool"/>',
        f"    {_origin(spec.tool_m, spec.tool_rot)}",
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"
