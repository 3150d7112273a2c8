"""Coordinated joint-space moves (Paul 1981) and their speed in metres per second.

A move from ``q_start`` to ``q_end`` with per-joint velocity limits ``v_max``
is coordinated so that every joint finishes together (Paul 1981; thesis
Sect. 3.10): the cruise time is ``T_c = max_i |dq_i| / v_max_i`` and joint i
cruises at ``dq_i / T_c``.  Full velocity is reached in ``t_accel_s`` through
Paul's quartic transition, i.e. a velocity ramp ``3 h^2 - 2 h^3`` (position,
velocity and acceleration continuous).  The move lasts ``T_c + t_accel_s``.

Speed is the peak linear speed of the tool point (thesis 4.1.3, 5.3.2 state
speeds that way), found by forward kinematics.  A target speed is reached by
scaling ``v_max`` by one factor with ``t_accel_s`` kept at the thesis's 0.1 s
(see docs/trajectory.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from archsim import schema
from archsim.errors import ConfigError
from archsim.dynamics import fastdyn, kinematics
from archsim.dynamics.robot import RobotSpec
from archsim.workloads import ROOT as WORKLOADS

TRAJ_DIR = WORKLOADS / "trajectories"


@dataclass(frozen=True)
class Move:
    """A coordinated point-to-point joint move (angles in rad)."""

    name: str
    q_start_rad: np.ndarray
    q_end_rad: np.ndarray
    v_max_rad_s: np.ndarray
    t_accel_s: float = 0.1
    hold_s: float = 0.25

    @property
    def n(self) -> int:
        return len(self.q_start_rad)

    @property
    def cruise_s(self) -> float:
        """T_c: time from the start of the ramp up to the start of the ramp down."""
        dq = np.abs(self.q_end_rad - self.q_start_rad)
        return float(np.max(dq / self.v_max_rad_s))

    @property
    def move_s(self) -> float:
        return self.cruise_s + self.t_accel_s

    @property
    def duration_s(self) -> float:
        return self.move_s + self.hold_s

    def scaled(self, factor: float) -> "Move":
        """The same path with every velocity limit multiplied by ``factor``."""
        return replace(self, v_max_rad_s=self.v_max_rad_s * factor)

    def sample(self, t_s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired (q, qd, qdd) at time(s) ``t_s``; arrays of shape (len(t), n)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))[:, None]
        tc, ta = self.cruise_s, self.t_accel_s
        vel = (self.q_end_rad - self.q_start_rad) / tc
        pos_up, vel_up, acc_up = _ramp(t, ta)
        pos_dn, vel_dn, acc_dn = _ramp(t - tc, ta)
        q = self.q_start_rad + vel * (pos_up - pos_dn)
        qd = vel * (vel_up - vel_dn)
        qdd = vel * (acc_up - acc_dn)
        return q, qd, qdd


def _ramp(t: np.ndarray, ta: float):
    """Integral, value and slope of the smooth unit step ``s(t) = 3 h^2 - 2 h^3``, h = t / ta."""
    # Powers as products: NumPy's power of an array runs a CPU-dependent loop (SVML on AVX-512) whose
    # last bits differ from the C library's pow; h * h * h is the same on every CPU (docs/plant.md).
    h = np.clip(t / ta, 0.0, 1.0)
    h2 = h * h
    h3 = h2 * h
    s = 3 * h2 - 2 * h3
    ds = np.where((t > 0) & (t < ta), (6 * h - 6 * h2) / ta, 0.0)
    integral = np.where(t < ta, ta * (h3 - 0.5 * (h2 * h2)), ta * 0.5 + (t - ta))
    integral = np.where(t <= 0, 0.0, integral)
    return integral, s, ds


#: The name of the rule-built move (:func:`default_move`); no shipped trajectory file has it.
DEFAULT_NAME = "default"
#: The rule's fractions and timing (docs/trajectory.md): each joint moves between mid-range -/+ the
#: smaller of a quarter of its range and 45 deg, cruising for the thesis's time (Sect. 3.10: joint 2,
#: 90 deg at 35 deg/s = 2.571 s), with the thesis's 0.1 s ramps and archsim's 0.25 s hold.
DEFAULT_RANGE_FRACTION = 0.25
DEFAULT_MAX_HALF_MOVE_RAD = math.radians(45.0)
DEFAULT_CRUISE_S = 90.0 / 35.0
DEFAULT_T_ACCEL_S = 0.1
DEFAULT_HOLD_S = 0.25


def default_move(robot: RobotSpec) -> Move:
    """The move of a robot that names no trajectory (docs/trajectory.md): every joint, coordinated, inside its limits.

    Joint i goes from ``m_i - h_i`` to ``m_i + h_i``, ``m_i`` the middle of its
    range and ``h_i = min(DEFAULT_RANGE_FRACTION * range_i, 45 deg)``, every
    joint cruising for :data:`DEFAULT_CRUISE_S` (``v_max_i = 2 h_i / T_c``, so all
    finish together as Paul's coordination makes them), with the thesis's ramps.
    ``--speed`` rescales it like any move.
    """
    lo, hi = np.asarray(robot.q_min_rad, dtype=float), np.asarray(robot.q_max_rad, dtype=float)
    mid = 0.5 * (lo + hi)
    half = np.minimum(DEFAULT_RANGE_FRACTION * (hi - lo), DEFAULT_MAX_HALF_MOVE_RAD)
    return Move(name=DEFAULT_NAME, q_start_rad=mid - half, q_end_rad=mid + half,
                v_max_rad_s=2.0 * half / DEFAULT_CRUISE_S, t_accel_s=DEFAULT_T_ACCEL_S, hold_s=DEFAULT_HOLD_S)


def own_trajectory(robot: RobotSpec) -> str:
    """The trajectory a run of ``robot`` uses when none is given: its file's, else the rule's (``default``)."""
    return robot.trajectory if robot.trajectory is not None else DEFAULT_NAME


def load_move(name_or_path: str | None, robot: RobotSpec | None = None) -> Move:
    """Load a move by shipped name (``thesis``) or TOML path, checked against ``robot``'s joints and limits.

    ``None`` is ``robot``'s own (:func:`own_trajectory`); ``default`` is the rule
    of :func:`default_move`.  Schema: :data:`archsim.schema.TRAJECTORY`; here
    the checks that relate keys (one value per joint, some joint moves, ramps
    that do not overlap, targets within the joint limits).
    """
    if name_or_path is None:
        if robot is None:
            raise ConfigError("--trajectory", None, "a trajectory name or file (no robot to take its own from)")
        name_or_path = own_trajectory(robot)
    if name_or_path == DEFAULT_NAME:
        if robot is None:
            raise ConfigError("--trajectory", name_or_path, "a trajectory file (the default rule needs a robot)")
        return default_move(robot)
    try:
        path = schema.shipped_or_path(name_or_path, TRAJ_DIR, "--trajectory", "trajectory")
    except ConfigError as exc:
        if Path(name_or_path).suffix:
            raise
        raise ConfigError(exc.key, exc.value, f"{exc.allowed}, or {DEFAULT_NAME} (the rule of docs/trajectory.md)") from None
    where = str(path)
    data = schema.validate(schema.read_toml(path), schema.TRAJECTORY, where)
    arrays = {key: np.asarray(data[key], dtype=float) for key in ("q_start_deg", "q_end_deg", "v_max_deg_s")}
    n = robot.n if robot is not None else len(arrays["q_start_deg"])
    for key, arr in arrays.items():
        if arr.shape != (n,):
            raise ConfigError(key, data[key], f"{n} joint values (one per joint of the robot)", where)
    if np.all(arrays["q_start_deg"] == arrays["q_end_deg"]):
        raise ConfigError("q_end_deg", data["q_end_deg"], "a target different from q_start_deg", where)
    move = Move(
        name=str(data.get("name", path.stem)),
        q_start_rad=np.deg2rad(arrays["q_start_deg"]),
        q_end_rad=np.deg2rad(arrays["q_end_deg"]),
        v_max_rad_s=np.deg2rad(arrays["v_max_deg_s"]),
        t_accel_s=float(data["t_accel_s"]),
        hold_s=float(data["hold_s"]),
    )
    if move.cruise_s < move.t_accel_s:
        # Faster than this, the ramps up and down overlap and no joint reaches its v_max (docs/validation.md).
        raise ConfigError("t_accel_s", data["t_accel_s"], f"a ramp no longer than the cruise time "
                          f"max |dq| / v_max = {move.cruise_s:.4g} s", where)
    if robot is not None:
        for key, q in (("q_start_deg", move.q_start_rad), ("q_end_deg", move.q_end_rad)):
            bad = np.flatnonzero((q < robot.q_min_rad - 1e-12) | (q > robot.q_max_rad + 1e-12))
            if bad.size:
                i = int(bad[0])
                raise ConfigError(
                    f"{key}[{i}]",
                    data[key][i],
                    f"within joint {i + 1}'s limits [{np.rad2deg(robot.q_min_rad[i]):g}, {np.rad2deg(robot.q_max_rad[i]):g}] deg",
                    where,
                )
    return move


def peak_tool_speed_m_s(move: Move, robot: RobotSpec, dt_s: float = 1e-3) -> float:
    """Peak linear speed of the tool point over the move, from forward kinematics (J(q) qd).

    By the compiled dynamics' frames (:func:`archsim.dynamics.kinematics.tool_speed`), not Pinocchio's,
    whose sine and cosine are the C library's: the speed scales the whole trajectory, so its last
    bit must be the same on every CPU (docs/plant.md).
    """
    arm = fastdyn.pack(robot)
    tool = kinematics.tool_point(robot)
    t = np.arange(0.0, move.move_s + dt_s, dt_s)
    q, qd, _ = move.sample(t)
    return float(kinematics.peak_tool_speed(arm, tool, np.ascontiguousarray(q, dtype=float),
                                            np.ascontiguousarray(qd, dtype=float)))


def move_at_speed(move: Move, robot: RobotSpec, speed_m_s: float, tol: float = 1e-6,
                  max_duration_s: float | None = None) -> tuple[Move, float]:
    """Scale ``move``'s velocity limits until its peak tool speed equals ``speed_m_s``.

    Returns the scaled move and the factor.  The peak speed is close to
    proportional to the factor (exactly so but for the fixed 0.1 s ramps), so a
    fixed-point iteration on the ratio converges in a few steps.

    A speed the trajectory cannot reach is a ConfigError naming ``--speed``
    (docs/validation.md): faster than the factor at which the cruise time
    shrinks to the ramp time (beyond it the ramps overlap and the profile is no
    longer the one the thesis describes), or so slow that the run would last
    longer than ``max_duration_s``.
    """
    if not (isinstance(speed_m_s, (int, float)) and not isinstance(speed_m_s, bool)
            and math.isfinite(speed_m_s) and speed_m_s > 0):
        raise ConfigError("--speed", speed_m_s, "a peak tool speed > 0 m/s")
    peak_nominal = peak_tool_speed_m_s(move, robot)
    if peak_nominal <= 0:
        raise ConfigError("--speed", speed_m_s, "a trajectory whose tool point moves (this one does not)")
    factor_max = move.cruise_s / move.t_accel_s
    peak_max = peak_tool_speed_m_s(move.scaled(factor_max), robot)
    if speed_m_s > peak_max * (1 + tol):
        raise ConfigError("--speed", speed_m_s, f"a peak tool speed <= {peak_max:.4g} m/s for this trajectory "
                          f"(faster, its {move.t_accel_s:g} s ramps would overlap: no joint would reach its scaled v_max)")
    if max_duration_s is not None:
        room = max_duration_s - move.t_accel_s - move.hold_s
        factor_min = move.cruise_s / room if room > 0 else math.inf
        # Slower moves peak at least in proportion (more of the path is at cruise), so this estimate
        # of the factor is an upper bound: below factor_min, the move is surely too long.
        if speed_m_s / peak_nominal < factor_min:
            raise ConfigError("--speed", speed_m_s, f"a peak tool speed >= {factor_min * peak_nominal:.3g} m/s "
                              f"(slower, the run would last longer than {max_duration_s:g} s: docs/validation.md)")
    factor = 1.0
    peak = peak_nominal
    for _ in range(50):
        if abs(peak - speed_m_s) <= tol * speed_m_s:
            return move.scaled(factor), factor
        factor = min(factor * speed_m_s / peak, factor_max)
        peak = peak_tool_speed_m_s(move.scaled(factor), robot)
    raise ConfigError("--speed", speed_m_s, "a speed this trajectory can reach (the scaling did not converge)")
