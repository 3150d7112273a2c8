"""Robots as data: a serial revolute chain (joint placements, axes, link inertias, limits) and its Pinocchio model.

Three sources give the same :class:`RobotSpec` (docs/robots.md):

* a DH table with mass properties (``workloads/robots/*.toml``), converted to
  joint placements by :func:`from_dh`;
* a URDF file (``--robot arm.urdf``), parsed by Pinocchio
  (``pinocchio.buildModelFromUrdf``) and read back by :func:`from_model`;
* a robot of the optional ``example-robot-data`` package by name
  (``--robot ur5``; ``pip install 'archsim[robots]'``).

The spec is in Pinocchio's convention: joint frame i sits at
``placement_i`` (rotation, translation) in joint frame i-1 (the base for
i = 0) and turns by ``q_i`` about ``axis_i``; link i's mass, CoM and inertia
about the CoM are in joint frame i; the tool point is ``tool`` in joint frame
n-1.  DH convention (docs/plant.md): standard (Paul) DH,
``T(i-1,i) = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``, so joint i+1 is placed at
``C_i = Tz(d_i) Tx(a_i) Rx(alpha_i)`` in joint frame i, axes along z, and
link i's inertia (given in DH frame i) is ``C_i.act(Inertia(m_i, s_i, I_i))``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from archsim import schema
from archsim.dynamics import portable
from archsim.dynamics.frames import rx
from archsim.errors import ConfigError
from archsim.workloads import ROOT as WORKLOADS

ROBOT_DIR = WORKLOADS / "robots"

#: Arms of the optional ``example-robot-data`` package by name (docs/robots.md):
#: URDF under its ``robots/`` folder, the tool frame, joints locked at 0 (a gripper's fingers).
EXAMPLE_ROBOTS = {
    "ur3": ("ur_description/urdf/ur3_joint_limited_robot.urdf", "tool0", ()),
    "ur5": ("ur_description/urdf/ur5_joint_limited_robot.urdf", "tool0", ()),
    "ur10": ("ur_description/urdf/ur10_joint_limited_robot.urdf", "tool0", ()),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2")),
    "z1": ("z1_description/urdf/z1.urdf", "gripperMover", ()),
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum.urdf", None, ()),
}
INSTALL_HINT = "pip install 'archsim[robots]' (the example-robot-data package)"


@dataclass(frozen=True)
class DHTable:
    """The DH description a TOML robot was written in (kept for the URDF export and the Newton-Euler check)."""

    alpha_rad: np.ndarray
    a_m: np.ndarray
    d_m: np.ndarray
    com_m: np.ndarray          # (n, 3), in DH frame i
    inertia_kg_m2: np.ndarray  # (n, 3), the diagonal (xx, yy, zz) about the CoM, in DH frame i
    products_kg_m2: np.ndarray  # (n, 3), the products (xy, xz, yz) about the CoM, in DH frame i (0 for Appendix II)

    def inertia_tensor(self, i: int) -> np.ndarray:
        """Link i's 3x3 inertia about its CoM, in DH frame i."""
        (xx, yy, zz), (xy, xz, yz) = self.inertia_kg_m2[i], self.products_kg_m2[i]
        return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


@dataclass(frozen=True)
class RobotSpec:
    """A serial revolute arm as data (SI units, angles in rad); arrays indexed by joint i = 0..n-1.

    Attributes
    ----------
    placement_rot, placement_m : (n, 3, 3), (n, 3)
        Joint frame i (at q_i = 0) in joint frame i-1 (in the base for i = 0).
    axis : (n, 3)
        Unit joint axis in joint frame i.
    mass_kg, com_m, inertia_kg_m2 : (n,), (n, 3), (n, 3, 3)
        Link i's mass, CoM and inertia about the CoM, in joint frame i.
    tool_rot, tool_m : (3, 3), (3,)
        The tool frame in joint frame n-1 (its origin is the tool point).
    v_max_rad_s : (n,) or None
        The file's joint velocity limits (URDF ``<limit velocity>``), if it has any.
    trajectory : str or None
        The robot file's own trajectory (a shipped name or a path), if it names one.
    dh : DHTable or None
        The DH table of a TOML robot.
    """

    name: str
    source: str
    joint_names: tuple
    placement_rot: np.ndarray
    placement_m: np.ndarray
    axis: np.ndarray
    mass_kg: np.ndarray
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray
    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    gravity_m_s2: np.ndarray
    tool_rot: np.ndarray
    tool_m: np.ndarray
    v_max_rad_s: np.ndarray | None = None
    trajectory: str | None = None
    dh: DHTable | None = None

    @property
    def n(self) -> int:
        return len(self.mass_kg)


def available_robots() -> list[str]:
    return sorted(p.stem for p in ROBOT_DIR.glob("*.toml"))


def from_dh(name: str, source: str, alpha_rad, a_m, d_m, q_min_rad, q_max_rad, mass_kg, com_m, inertia_kg_m2,
            gravity_m_s2, trajectory: str | None = None) -> RobotSpec:
    """The spec of a standard-DH arm (module docstring): ``C_i = Tz(d_i) Tx(a_i) Rx(alpha_i)``, axes along z.

    ``inertia_kg_m2``: each link's inertia about its CoM in DH frame i, either its diagonal (n, 3) (the
    principal axes along the DH frame's, as in Appendix II) or the full tensors (n, 3, 3)."""
    alpha, a, d = (np.asarray(x, dtype=float) for x in (alpha_rad, a_m, d_m))
    com_dh = np.asarray(com_m, dtype=float).reshape(-1, 3)
    n = len(alpha)
    given = np.asarray(inertia_kg_m2, dtype=float)
    tensors = given if given.ndim == 3 else np.array([np.diag(m) for m in given.reshape(-1, 3)])
    table = DHTable(alpha, a, d, com_dh, np.array([np.diag(t) for t in tensors]).reshape(n, 3),
                    tensors[:, [0, 0, 1], [1, 2, 2]].reshape(n, 3))
    rot = np.empty((n, 3, 3))
    pos = np.zeros((n, 3))
    com = np.empty((n, 3))
    inertia = np.empty((n, 3, 3))
    rot[0] = np.eye(3)
    for i in range(n):
        turn = rx(alpha[i])
        if i + 1 < n:
            rot[i + 1], pos[i + 1] = turn, (a[i], 0.0, d[i])
        com[i] = np.array([a[i], 0.0, d[i]]) + portable.chain(turn, com_dh[i])
        inertia[i] = portable.chain(turn, table.inertia_tensor(i), turn.T)
    return RobotSpec(
        name=name, source=source, joint_names=tuple(f"joint{i + 1}" for i in range(n)),
        placement_rot=rot, placement_m=pos, axis=np.tile([0.0, 0.0, 1.0], (n, 1)),
        mass_kg=np.asarray(mass_kg, dtype=float), com_m=com, inertia_kg_m2=inertia,
        q_min_rad=np.asarray(q_min_rad, dtype=float), q_max_rad=np.asarray(q_max_rad, dtype=float),
        gravity_m_s2=np.asarray(gravity_m_s2, dtype=float),
        tool_rot=rx(alpha[-1]), tool_m=np.array([a[-1], 0.0, d[-1]]),
        trajectory=trajectory, dh=table,
    )


#: Robots read in this process, by their file's content (:func:`_content_key`): a sweep builds thousands
#: of jobs on one arm, and parsing and checking its file each time cost ~1.7 ms a job.
_LOADED: dict[tuple, RobotSpec] = {}


def file_digest(name_or_path: str, directory: Path) -> str | None:
    """What a workload named ``name_or_path`` holds: the SHA-256 of its file (a shipped stem in ``directory``,
    or a path), the example-robot-data version for one of its arms, else ``None`` (a rule, or no such file).

    The caches keyed by a robot's or trajectory's name (a run's context, its nominal model, the Kalman
    settings on disk) add this, so an edited file is never run, or stored, as it was."""
    path = Path(str(name_or_path))
    if not path.suffix:
        path = directory / f"{name_or_path}.toml"
        if not path.exists():
            if str(name_or_path) in EXAMPLE_ROBOTS:
                import importlib.metadata  # noqa: PLC0415

                try:
                    return "example-robot-data " + importlib.metadata.version("example-robot-data")
                except importlib.metadata.PackageNotFoundError:
                    return None
            return None
    try:
        st = path.stat()
        stamp = (str(path), st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)
        digest = _DIGESTS.get(stamp)
        if digest is None:
            import hashlib  # noqa: PLC0415

            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            if len(_DIGESTS) >= 256:
                _DIGESTS.clear()
            _DIGESTS[stamp] = digest
        return digest
    except OSError:
        return None


#: SHA-256 of the files :func:`file_digest` read, by path and what stat says of the file (inode, size,
#: modification and change times, in ns): a file is hashed again once anything writes it (as git
#: and make decide a file changed), not on each of the ~5 lookups of every run.
_DIGESTS: dict[tuple, str] = {}


def _content_key(name_or_path: str) -> tuple | None:
    """Where a robot is read from and what its file holds (:func:`file_digest`); ``None``: do not cache."""
    digest = file_digest(name_or_path, ROBOT_DIR)
    if digest is None:
        return None  # no such file or package: the load raises its error (errors are not cached)
    where = str(Path(name_or_path).resolve()) if Path(name_or_path).suffix else str(name_or_path)
    return (where, digest)


def load_robot(name_or_path: str) -> RobotSpec:
    """A robot by shipped name (``puma600``), example-robot-data name (``ur5``), or ``.toml``/``.urdf`` path.

    A file read before in this process, unchanged (the same SHA-256), is not parsed again;
    the spec's arrays are read-only, so the copy every caller shares cannot be changed by one of them.
    """
    name_or_path = str(name_or_path)
    key = _content_key(name_or_path)
    if key is not None and key in _LOADED:
        return _LOADED[key]
    robot = _read_robot(name_or_path)
    for value in vars(robot).values():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    if robot.dh is not None:
        for value in vars(robot.dh).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
    if key is not None:
        if len(_LOADED) >= 64:
            _LOADED.clear()
        _LOADED[key] = robot
    return robot


def _read_robot(name_or_path: str) -> RobotSpec:
    """:func:`load_robot` without the cache."""
    path = Path(name_or_path)
    if path.suffix.lower() == ".urdf":
        if not path.is_file():
            raise ConfigError("--robot", name_or_path, "an existing .urdf file")
        return from_urdf(path)
    if not path.suffix and not (ROBOT_DIR / f"{name_or_path}.toml").exists():
        return _example_robot(name_or_path)
    path = schema.shipped_or_path(name_or_path, ROBOT_DIR, "--robot", "robot")
    where = str(path)
    data = schema.validate(schema.read_toml(path), schema.ROBOT, where)
    links = data["link"]
    arr = {k: np.asarray([link[k] for link in links], dtype=float) for k in schema.LINK}
    for i in range(len(links)):
        if not arr["q_min_deg"][i] < arr["q_max_deg"][i]:
            raise ConfigError(f"link[{i}].q_min_deg", links[i]["q_min_deg"],
                              f"a limit below q_max_deg = {links[i]['q_max_deg']:g}", where)
    trajectory = data.get("trajectory")
    if trajectory is not None and Path(trajectory).suffix:
        trajectory = str((path.parent / trajectory).resolve()) if not Path(trajectory).is_absolute() else trajectory
    (xx, yy, zz), (xy, xz, yz) = arr["inertia_kg_m2"].T, arr["inertia_products_kg_m2"].T
    tensors = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1), np.stack([xz, yz, zz], -1)], 1)
    return from_dh(
        str(data.get("name", path.stem)), str(data.get("source", "")), np.deg2rad(arr["alpha_deg"]), arr["a_m"],
        arr["d_m"], np.deg2rad(arr["q_min_deg"]), np.deg2rad(arr["q_max_deg"]), arr["mass_kg"], arr["com_m"],
        tensors, data["gravity_m_s2"], trajectory,
    )


def _example_robot(name: str) -> RobotSpec:
    """A robot of example-robot-data by name, or the ConfigError saying what names exist and how to install it."""
    import importlib.metadata

    shipped = ", ".join(available_robots())
    try:
        root = Path(importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots"))
    except importlib.metadata.PackageNotFoundError:
        if name in EXAMPLE_ROBOTS:
            raise ConfigError("--robot", name, f"a robot of example-robot-data, which is not installed: {INSTALL_HINT}") from None
        raise ConfigError("--robot", name, f"one of {shipped}, a .toml or .urdf file, or an example-robot-data "
                          f"arm ({', '.join(EXAMPLE_ROBOTS)}: {INSTALL_HINT})") from None
    if name not in EXAMPLE_ROBOTS:
        raise ConfigError("--robot", name, f"one of {shipped}, {', '.join(EXAMPLE_ROBOTS)} (example-robot-data), "
                          "or a .toml or .urdf file")
    rel, tool, locked = EXAMPLE_ROBOTS[name]
    path = root / rel
    return from_urdf(path, name=name, tool_frame=tool, locked=locked,
                     source=f"example-robot-data {importlib.metadata.version('example-robot-data')}: {rel}")


# Pinocchio's joint models (shortname) that archsim simulates, with their axis; the rest are named in the error.
_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0),
             "JointModelRevoluteUnaligned": None}
_JOINT_TYPES = {
    "JointModelPX": "prismatic", "JointModelPY": "prismatic", "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic", "JointModelFreeFlyer": "floating", "JointModelPlanar": "planar",
    "JointModelSpherical": "spherical", "JointModelSphericalZYX": "spherical", "JointModelTranslation": "translation",
    "JointModelRUBX": "continuous (no limits)", "JointModelRUBY": "continuous (no limits)",
    "JointModelRUBZ": "continuous (no limits)", "JointModelRevoluteUnboundedUnaligned": "continuous (no limits)",
    "JointModelMimic": "mimic", "JointModelHelicalX": "helical", "JointModelHelicalY": "helical",
    "JointModelHelicalZ": "helical", "JointModelHelicalUnaligned": "helical", "JointModelUniversal": "universal",
    "JointModelComposite": "composite",
}


def from_urdf(path: str | Path, name: str | None = None, tool_frame: str | None = None, locked: tuple = (),
              source: str | None = None) -> RobotSpec:
    """The spec of a URDF file (Pinocchio parses it); a chain archsim cannot simulate is a ConfigError naming why.

    ``locked`` names joints fixed at 0 first (``pinocchio.buildReducedModel``), e.g. a gripper's fingers.
    """
    path = Path(path)
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8")
        root = ET.fromstring(text)
    except (OSError, UnicodeDecodeError, ET.ParseError) as exc:
        raise ConfigError("--robot", where, f"a readable URDF (XML) file ({exc})") from None
    for joint in root.iter("joint"):
        if joint.find("mimic") is not None and joint.get("name") not in locked:
            raise ConfigError("joint", joint.get("name"), "a joint without <mimic>: mimic joints are not supported "
                              "(archsim simulates serial revolute chains, docs/robots.md)", where)
    model, said = _quietly(pin.buildModelFromUrdf, str(path))
    if model is None:
        raise ConfigError("--robot", where, f"a URDF Pinocchio can parse ({said})")
    if locked:
        ids = [model.getJointId(j) for j in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return from_model(model, name or root.get("name") or path.stem, where if source is None else source,
                      tool_frame=tool_frame, where=where)


def _quietly(parse, *args):
    """``(parse(*args), None)``, or ``(None, reason)`` if it raises; what the C++ parser writes to stderr
    (urdfdom's "Error: ..." lines) is kept out of the terminal and its first line becomes the reason."""
    import os
    import sys
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            return parse(*args), None
        except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with its own message
            failure = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        sink.seek(0)
        said = [line.strip() for line in sink.read().decode("utf-8", "replace").splitlines() if line.strip()]
    return None, (said[0] if said else failure)[:200]


def from_model(model: pin.Model, name: str, source: str, tool_frame: str | None = None,
               where: str | None = None) -> RobotSpec:
    """Read a fixed-base Pinocchio model back as a spec; anything but a serial revolute chain with limits is a ConfigError."""
    n = model.njoints - 1
    if n < 1:
        raise ConfigError("--robot", name, "a robot with at least one moving joint (this one has none)", where)
    axes = np.empty((n, 3))
    for j in range(1, n + 1):
        joint, short = model.names[j], model.joints[j].shortname()
        if short not in _REVOLUTE:
            joint_type = _JOINT_TYPES.get(short, short)
            raise ConfigError("joint", joint, f"a revolute joint with limits, not {joint_type}: archsim simulates serial "
                              "revolute chains (docs/robots.md)", where)
        if model.parents[j] != j - 1:
            raise ConfigError("joint", joint, f"a joint whose parent is the previous joint "
                              f"({model.names[j - 1]}), not {model.names[model.parents[j]]}: a branching robot "
                              "is not a serial chain (docs/robots.md)", where)
        axis = _REVOLUTE[short]
        axes[j - 1] = axis if axis is not None else np.asarray(model.joints[j].extract().axis, dtype=float)
        norm = float(np.linalg.norm(axes[j - 1]))
        if not (np.isfinite(norm) and norm > 1e-9):  # <axis xyz="0 0 0"/>: no direction to turn about
            raise ConfigError(f"joint {joint} axis", tuple(float(x) for x in axes[j - 1]),
                              "a non-zero direction x y z (the axis the joint turns about)", where)
    lo, hi = np.asarray(model.lowerPositionLimit, dtype=float), np.asarray(model.upperPositionLimit, dtype=float)
    for i in range(n):
        if not (np.isfinite(lo[i]) and np.isfinite(hi[i]) and lo[i] < hi[i]):
            raise ConfigError(f"joint {model.names[i + 1]} limits", (float(lo[i]), float(hi[i])),
                              "finite limits lower < upper (rad)", where)
    frames = [f for f in model.frames if f.parentJoint == n and f.type == pin.FrameType.BODY]
    if tool_frame is not None:
        if not model.existFrame(tool_frame):
            raise ConfigError("tool frame", tool_frame, "a frame of the URDF", where)
        tool = model.frames[model.getFrameId(tool_frame)]
        if tool.parentJoint != n:
            raise ConfigError("tool frame", tool_frame, f"a frame on the last joint {model.names[n]}", where)
    else:
        tool = frames[-1] if frames else None
    tool_se3 = tool.placement if tool is not None else pin.SE3.Identity()
    vel = np.asarray(model.velocityLimit, dtype=float)
    spec = RobotSpec(
        name=str(name), source=str(source),
        joint_names=tuple(model.names[1:]),
        placement_rot=np.array([model.jointPlacements[j].rotation for j in range(1, n + 1)]),
        placement_m=np.array([model.jointPlacements[j].translation for j in range(1, n + 1)]),
        axis=np.array([a / portable.norm(a) for a in axes]).reshape(-1, 3),
        mass_kg=np.array([model.inertias[j].mass for j in range(1, n + 1)]),
        com_m=np.array([model.inertias[j].lever for j in range(1, n + 1)]),
        inertia_kg_m2=np.array([model.inertias[j].inertia for j in range(1, n + 1)]),
        q_min_rad=lo.copy(), q_max_rad=hi.copy(),
        gravity_m_s2=np.asarray(model.gravity.linear, dtype=float).copy(),
        tool_rot=np.array(tool_se3.rotation), tool_m=np.array(tool_se3.translation),
        v_max_rad_s=vel.copy() if np.all(np.isfinite(vel) & (vel > 0)) else None,
    )
    check_mass_matrix(spec, where)
    return spec


def check_mass_matrix(spec: RobotSpec, where: str | None = None, q_path: np.ndarray | None = None) -> None:
    """Every joint must move some inertia: M(q) positive definite at mid-range; along ``q_path``, M(q)
    invertible at every row (what the controllers' set-up and the friction rate do with it: a zero-mass,
    zero-inertia link whose children's mass lies on a joint's axis at some pose breaks them; an
    ill-conditioned one is a result, the loop's "singular A'").  The ConfigError names the joint and, for
    a path, the first pose."""
    model = build_model(spec)
    data = model.createData()
    poses = np.atleast_2d(0.5 * (spec.q_min_rad + spec.q_max_rad) if q_path is None else q_path)
    mm = np.empty((len(poses), spec.n, spec.n))
    for k, q in enumerate(poses):
        mm[k] = pin.crba(model, data, np.ascontiguousarray(q, dtype=float))
    mm = np.triu(mm) + np.swapaxes(np.triu(mm, 1), 1, 2)  # crba fills the upper triangle
    if q_path is None:
        eig = np.linalg.eigvalsh(mm)
        bad = np.flatnonzero(~(eig[:, 0] > 1e-12 * np.maximum(1.0, eig[:, -1])))
    else:
        bad = np.array([] if _invertible(mm) else [k for k in range(len(mm)) if not _invertible(mm[k])], dtype=int)
    if bad.size:
        k = int(bad[0])
        joint = spec.joint_names[int(np.argmin(np.diag(mm[k])))]
        at = "" if q_path is None else f" at sample {k} of the trajectory, q = {np.round(poses[k], 4).tolist()} rad"
        raise ConfigError("--robot", spec.name, f"links whose inertia every joint moves (M(q) is singular{at}: "
                          f"joint {joint} carries no mass or inertia about its axis)", where)


def _invertible(m: np.ndarray) -> bool:
    try:
        np.linalg.inv(m)
    except np.linalg.LinAlgError:
        return False
    return True


def _joint_model(axis: np.ndarray):
    for short, unit in (("JointModelRX", (1.0, 0.0, 0.0)), ("JointModelRY", (0.0, 1.0, 0.0)),
                        ("JointModelRZ", (0.0, 0.0, 1.0))):
        if np.array_equal(axis, unit):
            return getattr(pin, short)()
    return pin.JointModelRevoluteUnaligned(np.asarray(axis, dtype=float))


def build_model(
    spec: RobotSpec,
    payload_kg: float = 0.0,
    mass_scale: float = 1.0,
) -> pin.Model:
    """Pinocchio model of ``spec``.

    Parameters
    ----------
    payload_kg : float
        Point mass at the tool point, e.g. a grasped load.
    mass_scale : float
        Multiplies every link's mass and inertia (a nominal-model scaling error).
    """
    model = pin.Model()
    model.name = spec.name
    model.gravity = pin.Motion(spec.gravity_m_s2, np.zeros(3))
    parent = 0
    for i in range(spec.n):
        placement = pin.SE3(spec.placement_rot[i].copy(), spec.placement_m[i].copy())
        jid = model.addJoint(parent, _joint_model(spec.axis[i]), placement, spec.joint_names[i])
        model.lowerPositionLimit[i] = spec.q_min_rad[i]
        model.upperPositionLimit[i] = spec.q_max_rad[i]
        inertia = pin.Inertia(mass_scale * spec.mass_kg[i], spec.com_m[i].copy(), mass_scale * spec.inertia_kg_m2[i])
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    tool = pin.SE3(spec.tool_rot.copy(), spec.tool_m.copy())
    if payload_kg > 0:
        model.appendBodyToJoint(parent, pin.Inertia(payload_kg, spec.tool_m.copy(), np.zeros((3, 3))), pin.SE3.Identity())
    model.addFrame(pin.Frame("tool", parent, parent, tool, pin.FrameType.OP_FRAME))
    return model


def tool_position(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Position of the tool point in the base frame (m)."""
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId("tool")].translation.copy()
