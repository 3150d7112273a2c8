"""Robots as data: a DH table with mass properties (``workloads/robots/*.toml``) and its Pinocchio model.

The spec is constant; each run builds (or shares) a ``pin.Model`` and creates
its own ``pin.Data``.  Convention (docs/plant.md): standard (Paul) DH,
``T(i-1,i) = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.  In Pinocchio every joint is
revolute about its own z; joint i+1 is placed at ``C_i = Tz(d_i) Tx(a_i) Rx(alpha_i)``
in joint i's frame, and link i's inertia (CoM ``s_i`` and diagonal inertia about
the CoM, both in DH frame i) is appended to joint i as ``C_i.act(Inertia(m_i, s_i, I_i))``.
The tool point is the origin of DH frame n.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from archsim import schema
from archsim.errors import ConfigError
from archsim.workloads import ROOT as WORKLOADS

ROBOT_DIR = WORKLOADS / "robots"


@dataclass(frozen=True)
class RobotSpec:
    """A serial revolute arm as data (SI units, angles in rad).

    Arrays are indexed by link i = 0..n-1 (joint i+1 of the thesis).
    """

    name: str
    source: str
    alpha_rad: np.ndarray
    a_m: np.ndarray
    d_m: np.ndarray
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    mass_kg: np.ndarray
    com_m: np.ndarray          # (n, 3), in DH frame i
    inertia_kg_m2: np.ndarray  # (n, 3), diagonal about the CoM, in DH frame i
    gravity_m_s2: np.ndarray

    @property
    def n(self) -> int:
        return len(self.mass_kg)


def available_robots() -> list[str]:
    return sorted(p.stem for p in ROBOT_DIR.glob("*.toml"))


def load_robot(name_or_path: str) -> RobotSpec:
    """Load a robot by shipped name (``puma600``) or from a TOML file path (schema: :data:`archsim.schema.ROBOT`)."""
    path = schema.shipped_or_path(name_or_path, ROBOT_DIR, "--robot", "robot")
    where = str(path)
    data = schema.validate(schema.read_toml(path), schema.ROBOT, where)
    links = data["link"]
    arr = {k: np.asarray([link[k] for link in links], dtype=float) for k in schema.LINK}
    for i in range(len(links)):
        if not arr["q_min_deg"][i] < arr["q_max_deg"][i]:
            raise ConfigError(f"link[{i}].q_min_deg", links[i]["q_min_deg"],
                              f"a limit below q_max_deg = {links[i]['q_max_deg']:g}", where)
    return RobotSpec(
        name=str(data.get("name", path.stem)),
        source=str(data.get("source", "")),
        alpha_rad=np.deg2rad(arr["alpha_deg"]),
        a_m=arr["a_m"],
        d_m=arr["d_m"],
        q_min_rad=np.deg2rad(arr["q_min_deg"]),
        q_max_rad=np.deg2rad(arr["q_max_deg"]),
        mass_kg=arr["mass_kg"],
        com_m=arr["com_m"],
        inertia_kg_m2=arr["inertia_kg_m2"],
        gravity_m_s2=np.asarray(data["gravity_m_s2"], dtype=float),
    )


def dh_placement(spec: RobotSpec, i: int) -> pin.SE3:
    """``C_i = Tz(d_i) Tx(a_i) Rx(alpha_i)``: DH frame i seen from joint i's frame."""
    ca, sa = np.cos(spec.alpha_rad[i]), np.sin(spec.alpha_rad[i])
    rot = np.array([[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]])
    return pin.SE3(rot, np.array([spec.a_m[i], 0.0, spec.d_m[i]]))


def build_model(
    spec: RobotSpec,
    payload_kg: float = 0.0,
    mass_scale: float = 1.0,
) -> pin.Model:
    """Pinocchio model of ``spec``.

    Parameters
    ----------
    payload_kg : float
        Point mass at the tool point (origin of DH frame n), e.g. a grasped load.
    mass_scale : float
        Multiplies every link's mass and inertia (a nominal-model scaling error).
    """
    model = pin.Model()
    model.name = spec.name
    model.gravity = pin.Motion(spec.gravity_m_s2, np.zeros(3))
    parent = 0
    placement = pin.SE3.Identity()
    for i in range(spec.n):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        model.lowerPositionLimit[i] = spec.q_min_rad[i]
        model.upperPositionLimit[i] = spec.q_max_rad[i]
        c_i = dh_placement(spec, i)
        inertia = pin.Inertia(
            mass_scale * spec.mass_kg[i], spec.com_m[i].copy(), mass_scale * np.diag(spec.inertia_kg_m2[i])
        )
        model.appendBodyToJoint(jid, c_i.act(inertia), pin.SE3.Identity())
        parent = jid
        placement = c_i
    if payload_kg > 0:
        tool = dh_placement(spec, spec.n - 1)
        model.appendBodyToJoint(parent, tool.act(pin.Inertia(payload_kg, np.zeros(3), np.zeros((3, 3)))), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", parent, parent, dh_placement(spec, spec.n - 1), pin.FrameType.OP_FRAME))
    return model


def tool_position(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Position of the tool point in the base frame (m)."""
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId("tool")].translation.copy()
