"""Any robot (issue 11, items 2 and 3): URDF chains with any joint placements, their dynamics against
Pinocchio, the exported PUMA 600, unsupported robots, example-robot-data, --robot on every command
that simulates, and a robot without a trajectory file.

Two ways each: the compiled kernels (:mod:`archsim.dynamics.fastdyn`, kernel frames of
:mod:`archsim.dynamics.frames`) against Pinocchio's own parse of the URDF
(``pinocchio.buildModelFromUrdf``), never against archsim's model of it alone.
"""

import importlib.metadata
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from archsim.cli import main
from archsim.dynamics import fastdyn, integrate
from archsim.dynamics.robot import build_model, from_urdf, load_robot
from archsim.dynamics.trajectory import DEFAULT_CRUISE_S, default_move, load_move
from archsim.errors import ConfigError
from archsim.loop.config import LoopConfig
from archsim.loop.metrics import VERDICTS
from archsim.loop.run import simulate

SKEW = str(Path(__file__).parent / "data" / "skew_arm.urdf")


def exit_code(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def _sym(m):
    return np.triu(m) + np.triu(m, 1).T


def _close(got, want, tol=1e-9):
    """Equal to ``tol`` relative to the larger entry (torques reach ~1e3 N m)."""
    scale = max(1.0, float(np.max(np.abs(want))))
    assert float(np.max(np.abs(np.asarray(got) - np.asarray(want)))) <= tol * scale


def _rpy(rng):
    return rng.uniform(-np.pi, np.pi, 3)


def _unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _random_urdf(n: int, seed: int, axes=None, turned: bool = True) -> str:
    """A serial revolute chain with random joint origins (xyz, rpy unless not ``turned``), axes and full inertias."""
    rng = np.random.default_rng(seed)
    links = ['<link name="l0"/>']
    joints = []
    for i in range(n):
        a = rng.uniform(0.05, 0.3, 3)
        inertia = np.diag(a)
        links.append(
            f'<link name="l{i + 1}"><inertial><origin xyz="{" ".join(map(str, rng.uniform(-0.3, 0.3, 3)))}" '
            f'rpy="{" ".join(map(str, _rpy(rng)))}"/><mass value="{float(rng.uniform(0.5, 10.0))}"/>'
            f'<inertia ixx="{float(inertia[0, 0])}" ixy="0.001" ixz="-0.002" iyy="{float(inertia[1, 1])}" '
            f'iyz="0.0015" izz="{float(inertia[2, 2])}"/></inertial></link>')
        axis = _unit(rng) if axes is None else np.asarray(axes[i], dtype=float)
        joints.append(
            f'<joint name="j{i + 1}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
            f'<origin xyz="{" ".join(map(str, rng.uniform(-0.4, 0.4, 3)))}" rpy="{" ".join(map(str, _rpy(rng) * turned))}"/>'
            f'<axis xyz="{" ".join(repr(float(x)) for x in axis)}"/><limit lower="-3" upper="3" effort="100" velocity="2"/></joint>')
    return f'<?xml version="1.0"?><robot name="random{n}">{"".join(links)}{"".join(joints)}</robot>'


def _write(tmp_path, text, name="arm.urdf") -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def _check_against(model, spec, payload_kg=0.0, mass_scale=1.0, viscous=0.0, seed=0, states=25):
    """fastdyn.pack(spec, ...) against the Pinocchio ``model`` on random states: RNEA, CRBA, ABA, RK4."""
    arm = fastdyn.pack(spec, payload_kg, mass_scale, viscous)
    data = model.createData()
    b = np.full(spec.n, float(viscous))
    rng = np.random.default_rng(seed)
    for _ in range(states):
        q = rng.uniform(-np.pi, np.pi, spec.n)
        qd, qdd = rng.uniform(-3.0, 3.0, (2, spec.n))
        tau = rng.uniform(-50.0, 50.0, spec.n)
        _close(fastdyn.rnea(arm, q, qd, qdd), pin.rnea(model, data, q, qd, qdd))
        _close(fastdyn.bias(arm, q, qd), pin.rnea(model, data, q, qd, np.zeros(spec.n)))
        _close(fastdyn.mass_matrix(arm, q), _sym(pin.crba(model, data, q)))
        _close(fastdyn.forward_dynamics(arm, q, qd, tau), pin.aba(model, data, q, qd, tau - b * qd))
        q1, qd1 = integrate.rk4_zoh(arm, q, qd, tau, 1e-3, 3)
        q2, qd2 = integrate.rk4_zoh_pin(model, data, q, qd, tau, 1e-3, 3, viscous=b)
        _close(q1, q2)
        _close(qd1, qd2)


# --- the test arm and its dynamics --------------------------------------------------------------


def test_the_skew_arm_is_no_dh_arm():
    """Its axes are off z and its joint frames turned about all three axes: no DH table describes it; the kernel
    frames need joint offsets and translations off the common-normal plane (py != 0)."""
    spec = load_robot(SKEW)
    assert spec.n == 4 and spec.joint_names == ("base_yaw", "shoulder", "elbow", "wrist_roll")
    assert sum(not np.allclose(a, (0, 0, 1)) for a in spec.axis) == 3
    assert all(not np.allclose(r, np.diag(np.diag(r))) for r in spec.placement_rot)
    arm = fastdyn.pack(spec)
    assert np.min(np.abs(arm.offset)) > 1e-2 and np.min(np.abs(arm.position[1:, 1])) > 1e-3
    # The URDF's own limits, velocity limits and names.
    np.testing.assert_allclose(spec.q_min_rad, [-2.5, -1.8, -2.2, -3.0])
    np.testing.assert_allclose(spec.q_max_rad, [2.5, 1.6, 2.0, 3.0])
    np.testing.assert_allclose(spec.v_max_rad_s, [2.0, 2.0, 2.5, 3.0])
    np.testing.assert_allclose(spec.mass_kg, [8.0, 6.0, 3.5, 1.2])


@pytest.mark.parametrize("payload_kg, mass_scale, viscous", [(0.0, 1.0, 0.0), (2.5, 1.0, 0.7), (0.0, 0.8, 0.0)])
def test_skew_arm_dynamics_equal_pinocchio(payload_kg, mass_scale, viscous):
    spec = load_robot(SKEW)
    if payload_kg == 0.0 and mass_scale == 1.0:
        model = pin.buildModelFromUrdf(SKEW)  # Pinocchio's own reading of the file
    else:
        model = build_model(spec, payload_kg, mass_scale)
    _check_against(model, spec, payload_kg, mass_scale, viscous)


def test_our_model_of_a_urdf_is_pinocchios():
    """build_model(from_urdf(f)) has Pinocchio's dynamics of f; and the payload is a point mass at the tool frame."""
    spec = load_robot(SKEW)
    ref, ours = pin.buildModelFromUrdf(SKEW), build_model(spec)
    rd, od = ref.createData(), ours.createData()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd, qdd = rng.uniform(-2, 2, (3, spec.n))
        _close(pin.rnea(ours, od, q, qd, qdd), pin.rnea(ref, rd, q, qd, qdd), 1e-12)
        pin.framesForwardKinematics(ref, rd, q)
        pin.framesForwardKinematics(ours, od, q)
        _close(od.oMf[ours.getFrameId("tool")].translation, rd.oMf[ref.getFrameId("tool_link")].translation, 1e-12)


@pytest.mark.parametrize("n, seed", [(1, 1), (2, 2), (3, 3), (5, 4), (7, 5)])
def test_random_chains_equal_pinocchio(n, seed, tmp_path):
    path = _write(tmp_path, _random_urdf(n, seed))
    spec = from_urdf(path)
    _check_against(pin.buildModelFromUrdf(path), spec, seed=seed)
    _check_against(build_model(spec, 1.5, 1.2), spec, 1.5, 1.2, 0.3, seed=seed + 10, states=5)


def test_special_axes_and_near_parallel_axes_equal_pinocchio(tmp_path):
    """Axes exactly along -z, x, y, -y (the exact alignments) and two axes 1e-9 rad from parallel."""
    tilt = np.array([0.0, np.sin(1e-9), np.cos(1e-9)])
    axes = [(0, 0, -1), (1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), tilt]
    path = _write(tmp_path, _random_urdf(len(axes), 9, axes, turned=False))
    spec = from_urdf(path)
    _check_against(pin.buildModelFromUrdf(path), spec, seed=9)


# --- the PUMA 600 as URDF ------------------------------------------------------------------------


def test_exported_puma600_urdf_gives_the_same_run_as_the_toml_robot(tmp_path, capsys):
    out = tmp_path / "puma600.urdf"
    assert main(["export-urdf", "--robot", "puma600", str(out)]) == 0
    toml, urdf = load_robot("puma600"), load_robot(str(out))
    for field in ("placement_rot", "placement_m", "axis", "mass_kg", "com_m", "inertia_kg_m2", "q_min_rad",
                  "q_max_rad", "tool_rot", "tool_m"):
        np.testing.assert_allclose(getattr(urdf, field), getattr(toml, field), rtol=0, atol=1e-12, err_msg=field)
    # The file holds the arm to round-off (decimal text, rpy angles): runs that do not amplify round-off agree
    # to ~1e-15 rad; the Kalman-identified ACTC (the default) amplifies a 1e-15 relative change to ~1e-3 rad
    # (docs/plant.md; 1.8e-3 rad observed at the 4 ms step), so there the verdict agrees, and the error and
    # the paths to 5e-3 rad.
    # The thesis RLS at its default P(0) = 1000 I diverges and so amplifies round-off too: it runs at the
    # 4e-8 at which it is stable on this plant, where round-off stays round-off.
    for algorithm, atol in (("ct", 1e-12), ("actc/thesis", 1e-12), ("pid", 1e-12), ("actc/kalman", 5e-3)):
        values = dict(zip(("controller", "identifier"), algorithm.split("/")))
        if algorithm == "actc/thesis":
            values["identifier.thesis.alpha"] = 4e-8
            values["identifier.thesis.lambda"] = 1.0
        cfg = LoopConfig(trajectory="thesis").with_values(values)
        runs = [simulate(replace(cfg, robot=r)) for r in ("puma600", str(out))]
        s0, s1 = runs[0].summary(), runs[1].summary()
        assert s0["verdict"] == s1["verdict"], algorithm
        assert s1["max_abs_error_rad"] == pytest.approx(s0["max_abs_error_rad"], abs=max(atol, 1e-12)), algorithm
        np.testing.assert_allclose(runs[1].q_rad, runs[0].q_rad, rtol=0, atol=atol, err_msg=algorithm)


def test_dh_robots_pack_to_dh_kernel_frames():
    """A DH arm needs no offsets and no py: the kernels do the DH arithmetic they did before placements."""
    for name in ("puma600", "puma560"):
        spec = load_robot(name)
        arm = fastdyn.pack(spec)
        assert np.all(arm.offset == 0.0) and np.all(arm.position[:, 1] == 0.0)
        np.testing.assert_array_equal(arm.alpha[1:], spec.dh.alpha_rad[:-1])
        np.testing.assert_array_equal(arm.gravity, spec.gravity_m_s2)


# --- runs ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("controller", ["actc", "ct"])
def test_skew_arm_runs_to_a_verdict(controller):
    """ACTC (with the default identifier) and computed torque track the skew arm on its default move."""
    result = simulate(LoopConfig(robot=SKEW, controller=controller))
    s = result.summary()
    assert s["verdict"] == "tracks", s["max_abs_error_rad"]
    assert s["config"]["trajectory"] == "default" and len(s["max_error_rad"]) == 4


def test_a_three_joint_robot_runs_without_a_trajectory_file(tmp_path):
    shipped = (Path(__file__).parents[1] / "workloads" / "robots" / "puma560.toml").read_text()
    path = tmp_path / "three.toml"
    path.write_text("\n".join(line for line in shipped.splitlines() if not line.startswith("trajectory")))
    spec = load_robot(str(path))
    assert spec.n == 3 and spec.trajectory is None
    s = simulate(LoopConfig(robot=str(path))).summary()
    assert s["verdict"] in VERDICTS and s["config"]["trajectory"] == "default" and len(s["max_error_rad"]) == 3
    assert s["duration_s"] == pytest.approx(DEFAULT_CRUISE_S + 0.1 + 0.25, abs=0.016)
    # and from the command line, naming the robot and its trajectory
    assert exit_code(["run", "--robot", str(path)]) == 0


def test_default_move_rule():
    """Mid-range -/+ min(quarter range, 45 deg), every joint cruising for 90/35 s, inside the limits."""
    spec = load_robot(SKEW)
    move = default_move(spec)
    lo, hi = spec.q_min_rad, spec.q_max_rad
    half = np.minimum(0.25 * (hi - lo), np.radians(45.0))
    np.testing.assert_allclose(move.q_start_rad, (lo + hi) / 2 - half)
    np.testing.assert_allclose(move.q_end_rad, (lo + hi) / 2 + half)
    assert np.all(move.q_start_rad >= lo) and np.all(move.q_end_rad <= hi)
    np.testing.assert_allclose(np.abs(move.q_end_rad - move.q_start_rad) / move.v_max_rad_s, DEFAULT_CRUISE_S)
    assert move.cruise_s == pytest.approx(DEFAULT_CRUISE_S) and move.t_accel_s == 0.1
    # A robot's own: its file's trajectory, else the rule; an explicit one wins.
    assert load_move(None, load_robot("puma600")).name == "thesis"
    assert load_move(None, load_robot("puma560")).name == "puma560"
    assert load_move(None, spec).name == "default"
    assert load_move("default", load_robot("puma600")).name == "default"


# --- every command that simulates ----------------------------------------------------------------


def test_every_simulating_command_accepts_robot_and_reports_it(tmp_path, capsys):
    robot = "puma560"
    assert main(["run", "--robot", robot, "--speed", "1.0"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:3] == ["robot", robot, "(3"] and "trajectory puma560" in out
    assert main(["run", "--robot", robot, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["robot"] == robot

    store = str(tmp_path / "store")
    assert main(["compare", "uniprocessor", "--robot", robot, "--speeds", "1.0", "--samples", "5", "--store", store,
                 "--format", "json", "--quiet"]) == 0
    got = capsys.readouterr()
    rows = json.loads(got.out)
    assert {r["robot"] for r in rows} == {robot} and "archsim: robot puma560 (3 joints), trajectory puma560" in got.err

    assert main(["sweep", "--robot", robot, "--speed", "0.8,1.0", "--store", store, "--out", str(tmp_path / "sw"),
                 "--no-plots", "--format", "json", "--quiet"]) == 0
    got = capsys.readouterr()
    assert len(json.loads(got.out)) == 2 and "archsim: robot puma560 (3 joints), trajectory puma560" in got.err
    import csv

    with open(tmp_path / "sw" / "table.csv", newline="") as f:
        assert {(r["robot"], r["trajectory"]) for r in csv.DictReader(f)} == {(robot, "puma560")}

    assert main(["schedule", "array_thesis", "--robot", robot, "--samples", "5"]) == 0
    assert "robot             puma560 (3 joints" in capsys.readouterr().out
    assert main(["schedule", "array_thesis", "--robot", robot, "--samples", "5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["config"]["n"] == 3


def test_an_architecture_runs_the_loops_robot_with_its_n(capsys):
    """--robot with an architecture: the loop runs that robot and the DES schedules its n's task graphs."""
    assert main(["run", "--arch", "array_thesis", "--robot", "puma560", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["robot"] == "puma560" and len(s["max_error_rad"]) == 3 and s["config"]["trajectory"] == "puma560"
    # An architecture file's own robot is the loop's (hierarchy_puma560 names the PUMA 560 and its move).
    assert main(["run", "--arch", "hierarchy_puma560", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["robot"] == "puma560" and s["config"]["trajectory"] == "puma560"


# --- what is not supported -----------------------------------------------------------------------

_BODY = '<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'


def _joint(name, joint_type, parent, child, extra=""):
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>' if joint_type in ("revolute", "prismatic") else ""
    return (f'<joint name="{name}" type="{joint_type}"><parent link="{parent}"/><child link="{child}"/>'
            f'<axis xyz="0 0 1"/>{limit}{extra}</joint>')


def _robot(*joints):
    links = [j.split('<child link="', 1)[1].split('"', 1)[0] for j in joints]
    body = "".join(f'<link name="{x}">{_BODY}</link>' for x in links)
    return f'<robot name="bad"><link name="base"/>{body}{"".join(joints)}</robot>'


@pytest.mark.parametrize("text, joint, words", [
    (_robot(_joint("j1", "revolute", "base", "a"), _joint("slide", "prismatic", "a", "b")), "slide", "prismatic"),
    (_robot(_joint("j1", "revolute", "base", "a"), _joint("spin", "continuous", "a", "b")), "spin", "continuous"),
    (_robot(_joint("free", "floating", "base", "a")), "free", "floating"),
    (_robot(_joint("j1", "revolute", "base", "a"), _joint("j2", "revolute", "a", "b"),
            _joint("j3", "revolute", "a", "c")), "j3", "branching"),
    (_robot(_joint("j1", "revolute", "base", "a"),
            _joint("j2", "revolute", "a", "b", '<mimic joint="j1" multiplier="1"/>')), "j2", "mimic"),
])
def test_unsupported_robots_are_one_line_errors_naming_what(text, joint, words, tmp_path, capsys):
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_robot(path)
    assert err.value.value == joint and words in str(err.value)
    assert exit_code(["run", "--robot", path]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and joint in lines[0] and words in lines[0]


def test_a_robot_with_no_moving_joint_or_a_massless_chain_is_an_error(tmp_path):
    fixed = '<robot name="f"><link name="base"/><link name="a"/><joint name="j" type="fixed"><parent link="base"/>' \
            '<child link="a"/></joint></robot>'
    with pytest.raises(ConfigError, match="at least one moving joint"):
        load_robot(_write(tmp_path, fixed, "fixed.urdf"))
    massless = '<robot name="m"><link name="base"/><link name="a"/>' + _joint("j1", "revolute", "base", "a") + "</robot>"
    with pytest.raises(ConfigError, match="singular"):
        load_robot(_write(tmp_path, massless, "massless.urdf"))


def test_a_file_that_is_no_urdf_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="URDF"):
        load_robot(_write(tmp_path, "not xml <", "broken.urdf"))
    with pytest.raises(ConfigError, match="existing .urdf"):
        load_robot(str(tmp_path / "absent.urdf"))


# --- example-robot-data --------------------------------------------------------------------------


def _has_example_robot_data() -> bool:
    try:
        importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return False
    return True


def test_example_robot_data_missing_says_how_to_install(monkeypatch, capsys):
    def absent(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", absent)
    with pytest.raises(ConfigError, match=r"pip install 'archsim\[robots\]'"):
        load_robot("ur5")
    assert exit_code(["run", "--robot", "panda"]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "example-robot-data" in lines[0] and "pip install" in lines[0]


@pytest.mark.skipif(not _has_example_robot_data(), reason="the optional extra archsim[robots] is not installed")
@pytest.mark.parametrize("name, n, first", [("ur5", 6, "shoulder_pan_joint"), ("panda", 7, "panda_joint1")])
def test_example_robot_data_arms_by_name(name, n, first):
    spec = load_robot(name)
    assert spec.n == n and spec.joint_names[0] == first and spec.v_max_rad_s is not None
    model = build_model(spec)
    _check_against(model, spec, seed=n, states=5)
    if name == "ur5":  # no joint locked: our model is Pinocchio's reading of the file
        root = importlib.metadata.distribution("example-robot-data").locate_file(
            "cmeel.prefix/share/example-robot-data/robots")
        _check_against(pin.buildModelFromUrdf(str(Path(root) / "ur_description/urdf/ur5_joint_limited_robot.urdf")),
                       spec, seed=1, states=5)


def test_what_a_general_arm_adds_to_the_counted_kernels():
    """The graphs count a DH arm (py = 0, no offsets: algorithms/dynamics_graph.py); an arm that needs them adds
    one addition per offset and joint, and 10 mult + 9 add per mass-matrix subtree with py != 0, as documented."""
    from test_graph_counts import C, arm_inputs, count, counting_arm

    from archsim.algorithms.dynamics_graph import crba_ops, rnea_ops
    from archsim.algorithms.taskgraph import Ops

    n = 6
    arm, q, qd = arm_inputs(n)
    table = arm.table.copy()
    table[:, fastdyn._PY], table[:, fastdyn._OFF] = 0.3, 0.2
    general = arm._replace(table=table)
    assert count(fastdyn.mass_matrix, counting_arm(general), C(q)).ops == crba_ops(n) + Ops(mult=10 * (n - 1),
                                                                                             add=9 * (n - 1) + n)
    assert count(fastdyn.bias, counting_arm(general), C(q), C(qd)).ops == rnea_ops(n) + Ops(add=n)


def test_an_edited_robot_file_is_a_new_store_key(tmp_path):
    """A robot read by path is keyed by its content (shipped ones by the code fingerprint): no stale rows."""
    from archsim.runner.jobs import make_job

    path = tmp_path / "arm.urdf"
    path.write_text(Path(SKEW).read_text())
    first = make_job(LoopConfig(robot=str(path))).key
    assert make_job(LoopConfig(robot=str(path))).key == first
    path.write_text(Path(SKEW).read_text().replace('<mass value="1.2"/>', '<mass value="1.3"/>'))
    assert make_job(LoopConfig(robot=str(path))).key != first
    assert make_job(LoopConfig()).key == make_job(LoopConfig(trajectory="thesis")).key  # the robot's own, spelt out
