"""Bad input is one line naming file, key, value and what is allowed; numerical trouble is a result.

The rules and their reasons are in docs/validation.md; the fuzzed versions of
these checks are tests/test_fuzz_configs.py and tests/test_fuzz_cli.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from archsim.algorithms.kalman import kf_step
from archsim.algorithms.rls import rls_step
from archsim import schema
from archsim.experiments import claims
from archsim.arch import pipeline
from archsim.arch.kinds import ARCH_KINDS, architecture_table
from archsim.loop import kernel as loop_kernel
from archsim.cli import main
from archsim.runner.distributed import Executor, run_configs
from archsim.errors import ConfigError
from archsim.loop.config import LoopConfig
from archsim.loop.run import MAX_RUN_SAMPLES, simulate
from oracle_loop import run_oracle
from archsim.dynamics.robot import ROBOT_DIR, load_robot
from archsim.loop.timing import Timing
from archsim.dynamics.trajectory import TRAJ_DIR, load_move, move_at_speed
from archsim.workloads import ROOT as WORKLOADS

SHIPPED = sorted(str(p) for p in WORKLOADS.rglob("*.toml"))
P3 = {"robot": "puma560", "trajectory": "puma560"}


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("archsim: error: ") and "Traceback" not in err
    return lines[0]


# -- archsim check ------------------------------------------------------------------------------

def test_every_shipped_config_validates(capsys):
    assert len(SHIPPED) >= 12
    assert main(["check", *SHIPPED]) == 0
    out = capsys.readouterr()
    assert out.err == ""
    lines = out.out.splitlines()
    assert len(lines) == len(SHIPPED)
    file_types = {re.match(r"ok (\S+) \((\w+)", line).groups() for line in lines}
    assert {k for _, k in file_types} == set(schema.FILE_TYPES)


def test_check_detects_the_file_type_from_the_content(tmp_path, capsys):
    for src in (ROBOT_DIR / "puma560.toml", TRAJ_DIR / "thesis.toml", WORKLOADS / "architectures" / "array_thesis.toml",
                WORKLOADS / "experiments" / "thesis.toml", WORKLOADS / "spaces" / "default.toml"):
        dst = tmp_path / src.name.replace(".toml", f"_{src.parent.name}.toml")
        dst.write_text(src.read_text())
    assert main(["check", *sorted(map(str, tmp_path.iterdir()))]) == 0
    out = capsys.readouterr().out
    for file_type in schema.FILE_TYPES:
        assert f"({file_type}" in out


def test_check_reports_every_bad_file_on_its_own_line_and_exits_2(tmp_path, capsys):
    bad_arch = tmp_path / "a.toml"
    bad_arch.write_text('arch = "array"\npes = 0\n')
    bad_toml = tmp_path / "b.toml"
    bad_toml.write_text('arch = "array"\npes = \n')
    good = WORKLOADS / "robots" / "puma600.toml"
    assert main(["check", str(bad_arch), str(good), str(bad_toml), str(tmp_path / "missing.toml")]) == 2
    out = capsys.readouterr()
    errors = out.err.splitlines()
    assert len(errors) == 3 and out.out.count("ok ") == 1
    assert f"{bad_arch}: pes = 0: expected an integer >= 1" in errors[0]
    assert f"{bad_toml}:2: toml" in errors[1] and "line 2" in errors[1]
    assert "missing.toml" in errors[2]


def test_a_file_of_unknown_type_needs_file_type(tmp_path, capsys):
    path = tmp_path / "what.toml"
    path.write_text("x = 1\n")
    assert main(["check", str(path)]) == 2
    assert "--file-type" in one_error_line(capsys)
    for flag in ("--file-type", "--kind"):  # --kind: the older spelling, still taken
        assert main(["check", flag, "robot", str(path)]) == 2
        assert "x = 1" in one_error_line(capsys)


# -- the schema: keys, types, ranges ------------------------------------------------------------

def _robot_text(**replace_lines) -> str:
    text = (ROBOT_DIR / "puma560.toml").read_text()
    for old, new in replace_lines.items():
        assert old in text
        text = text.replace(old, new, 1)
    return text


@pytest.mark.parametrize("old, new, key", [
    ("mass_kg = 2.27", 'mass_kg = "heavy"', "link[0].mass_kg"),
    ("mass_kg = 2.27", "mass_kg = true", "link[0].mass_kg"),
    ("mass_kg = 2.27", "mass_kg = 0.0", "link[0].mass_kg"),
    ("mass_kg = 2.27", "mass_kg = nan", "link[0].mass_kg"),
    ("mass_kg = 2.27", "mass_kg = inf", "link[0].mass_kg"),
    ("mass_kg = 2.27", "", "link[0].mass_kg"),
    ("mass_kg = 2.27", "mass_kg = 2.27\nmass_lb = 5.0", "link[0].mass_lb"),
    ("com_m = [0.0, 0.0, 0.073]", "com_m = [0.0, 0.073]", "link[0].com_m"),
    ("com_m = [0.0, 0.0, 0.073]", 'com_m = [0.0, "a", 0.073]', "link[0].com_m[1]"),
    ("inertia_kg_m2 = [0.0071, 0.0267, 0.0267]", "inertia_kg_m2 = [0.0071, -0.0267, 0.0267]", "link[0].inertia_kg_m2[1]"),
    ("q_min_deg = -160.0", "q_min_deg = 170.0", "link[0].q_min_deg"),
    ('name = "puma560"', 'name = 560', "name"),
    ("gravity_m_s2 = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, -9.81]", "gravity"),
])
def test_robot_errors_name_the_key(tmp_path, old, new, key):
    path = tmp_path / "r.toml"
    path.write_text(_robot_text(**{old: new}))
    with pytest.raises(ConfigError) as exc:
        load_robot(str(path))
    assert exc.value.key == key and exc.value.where == str(path)
    assert str(exc.value).startswith(f"{path}: {key} = ")


def test_a_bool_is_not_an_integer_and_a_float_is_not_one_either(tmp_path):
    for value in ("true", "6.0", '"6"'):
        path = tmp_path / "a.toml"
        path.write_text(f'arch = "array"\npes = {value}\n')
        with pytest.raises(ConfigError, match=r": pes = .*expected an integer"):
            schema_load_arch(path)


def schema_load_arch(path):
    from archsim.arch.config import load_config

    return load_config(str(path))


def test_toml_syntax_error_names_file_and_line(tmp_path):
    path = tmp_path / "t.toml"
    path.write_text('name = "x"\nq_start_deg = [0, 1\n')
    with pytest.raises(ConfigError) as exc:
        load_move(str(path))
    assert exc.value.where == f"{path}:2" and exc.value.key == "toml"
    assert "\n" not in str(exc.value)


def test_unreadable_and_missing_files_are_one_line(tmp_path):
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="UTF-8"):
        load_robot(str(binary))
    with pytest.raises(ConfigError, match="--robot"):
        load_robot(str(tmp_path / "none.toml"))
    with pytest.raises(ConfigError, match="--trajectory"):
        load_move(str(tmp_path))


def test_trajectory_rules(tmp_path):
    arm = load_robot("puma560")
    base = (TRAJ_DIR / "puma560.toml").read_text()
    cases = {
        "q_end_deg[1]": base.replace("q_end_deg = [90.0, -135.0, 135.0]", "q_end_deg = [90.0, -300.0, 135.0]"),
        "q_start_deg": base.replace("q_start_deg = [0.0, -45.0, 45.0]", "q_start_deg = [0.0, -45.0]"),
        "v_max_deg_s[2]": base.replace("v_max_deg_s = [80.0, 35.0, 120.0]", "v_max_deg_s = [80.0, 35.0, 0.0]"),
        "t_accel_s": base.replace("t_accel_s = 0.1", "t_accel_s = 5.0"),  # ramps longer than the 2.57 s cruise
        "hold_s": base.replace("hold_s = 0.25", "hold_s = -1.0"),
    }
    for key, text in cases.items():
        assert text != base, key
        path = tmp_path / "m.toml"
        path.write_text(text)
        with pytest.raises(ConfigError) as exc:
            load_move(str(path), arm)
        assert exc.value.key == key, (key, str(exc.value))


def test_docs_name_every_key_of_every_schema():
    text = (Path(__file__).resolve().parent.parent / "docs" / "validation.md").read_text()
    tables = [schema.ROBOT, schema.LINK, schema.TRAJECTORY, *map(architecture_table, ARCH_KINDS), pipeline.MODULE,
              pipeline.GROUP, claims.EXPERIMENT]
    missing = sorted({k for t in tables for k in t if f"`{k}`" not in text})
    assert not missing, missing


# -- speeds, periods, lags and delays a run cannot have -----------------------------------------

def test_a_speed_beyond_the_ramps_is_rejected_with_the_largest_reachable_one():
    arm = load_robot("puma600")
    move = load_move("thesis", arm)
    with pytest.raises(ConfigError) as exc:
        move_at_speed(move, arm, 40.0)
    top = float(re.search(r"<= ([\d.]+) m/s", exc.value.allowed).group(1))
    scaled, factor = move_at_speed(move, arm, top * 0.999)
    assert factor == pytest.approx(move.cruise_s / move.t_accel_s, rel=0.01)
    assert scaled.cruise_s >= scaled.t_accel_s


def test_a_speed_so_slow_the_run_exceeds_the_sample_cap_is_rejected_before_any_work():
    with pytest.raises(ConfigError, match="--speed") as exc:
        simulate(LoopConfig(speed_m_s=1e-5))
    assert "m/s" in exc.value.allowed
    with pytest.raises(ConfigError, match="--period-s"):
        simulate(LoopConfig(timing=Timing(period_s=1e-6)))
    assert MAX_RUN_SAMPLES == 20_000


@pytest.mark.parametrize("timing, key", [
    (Timing(period_s=0.2), "--period-s"),          # longer than the 0.1 s ramp
    (Timing(lag_samples=500), "--lag"),
])
def test_timing_beyond_the_run(timing, key):
    with pytest.raises(ConfigError, match=key):
        simulate(LoopConfig(**P3, timing=timing))


def test_an_architectures_delay_beyond_the_run_is_a_result_not_an_overflow_and_a_hand_given_one_an_error():
    # A too slow architecture (the shipped uniprocessor at 25 us: 5.8 s) delays the torque past the run.
    for delay in (10.0, 1e300):
        slow = Timing(control_delay_s=delay, source="uniprocessor_thesis.toml")
        fast = simulate(LoopConfig(**P3, timing=slow))
        ref = run_oracle(LoopConfig(**P3, timing=slow))
        assert fast.summary()["verdict"] == "fails" and fast.failure == ref.failure
        np.testing.assert_array_equal(fast.q_rad, ref.q_rad)
        with pytest.raises(ConfigError, match="--delay-s") as exc:  # by hand: the torque would never act
            simulate(LoopConfig(**P3, timing=Timing(control_delay_s=delay)))
        assert "shorter than the run" in exc.value.allowed


@pytest.mark.parametrize("kwargs, key", [
    ({"payload_kg": "2"}, "--payload-kg"),
    ({"omega_rad_s": True}, "--omega"),
    ({"seed": 1.0}, "--seed"),
    ({"speed_m_s": "fast"}, "--speed"),
    ({"noise_rad": float("inf")}, "--noise-rad"),
    ({"robot": None}, "--robot"),
])
def test_wrong_types_through_the_api_are_config_errors(kwargs, key):
    with pytest.raises(ConfigError, match=key):
        simulate(LoopConfig(**kwargs))
    with pytest.raises(ConfigError, match="--delay-s"):
        Timing(control_delay_s=float("inf"))


@pytest.mark.parametrize("args, key", [
    (["run", "--lag", "500"], "--lag"),
    (["run", "--speed", "100"], "--speed"),
    (["run", "--speed", "1e-6"], "--speed"),
    (["run", "--period-s", "1e-9"], "--period-s"),
    (["run", "--delay-s", "-0.001"], "--delay-s"),
    (["schedule", "array_thesis", "--samples", "1000000"], "--samples"),
    (["sweep", "--arch", "array_thesis", "--processors", "1:5000"], "--processors"),
])
def test_cli_rejects_what_the_run_cannot_do_in_one_line(args, key, tmp_path, capsys):
    if args[0] == "sweep":
        args = [*args, "--workers", "0", "--store", str(tmp_path / "store"), "--out", str(tmp_path / "out")]
    assert main(args) == 2
    assert key in one_error_line(capsys)
    assert list(tmp_path.iterdir()) == []


# -- numerical trouble is a result --------------------------------------------------------------

def test_the_step_kernels_report_non_finite_input_as_a_nan_gain():
    p, n = 4, 2
    nan_p = np.eye(p)
    nan_p[1, 1] = np.nan
    temp, gain = rls_step(np.zeros((p, n)), nan_p, np.zeros((p, n)), nan_p, np.ones(p), np.ones(n), 1.0,
                          np.empty((p, n)), np.empty((p, p)), np.empty(p), np.empty(n))
    assert np.isnan(temp) and np.isnan(gain)
    temp, gain = rls_step(np.zeros((p, n)), -np.eye(p), np.zeros((p, n)), -np.eye(p), np.ones(p), np.ones(n), 1.0,
                          np.empty((p, n)), np.empty((p, p)), np.empty(p), np.empty(n))
    assert temp < 0 and gain == np.inf  # lost definiteness, not non-finite
    m = 3
    p3 = np.stack([np.eye(m), np.eye(m)])
    p3[1, 0, 0] = np.inf
    gain, s_min = kf_step(np.zeros((n, m)), p3, np.zeros((n, m)), p3, np.ones(m), np.ones(n), np.zeros((n, m)),
                          np.ones(n), np.empty((n, m)), np.empty((n, m, m)), np.empty(m), (0.0, np.full((n, m), np.inf)))
    assert np.isnan(gain)


def test_identifier_health_orders_the_reasons():
    theta, p = np.zeros((3, 2)), np.eye(3)[None]
    assert loop_kernel.identifier_health(True, 0.5, theta, p, 10.0) == loop_kernel.OK
    assert loop_kernel.identifier_health(True, np.nan, theta, p, 10.0) == loop_kernel.FAIL_ID_NONFINITE
    assert loop_kernel.identifier_health(False, np.inf, theta, p, 10.0) == loop_kernel.FAIL_COVARIANCE
    assert loop_kernel.identifier_health(True, 0.5, theta, p, 2.0) == loop_kernel.FAIL_BLOWUP
    bad = theta.copy()
    bad[2, 1] = np.inf
    assert loop_kernel.identifier_health(True, 0.5, bad, p, 10.0) == loop_kernel.FAIL_ID_NONFINITE


def test_a_sweep_with_failing_runs_completes_with_them_marked(tmp_path):
    configs = [
        LoopConfig(**P3),                                                     # tracks
        LoopConfig(**P3, identifier="thesis").set("identifier.thesis.lambda", 0.5).set("identifier.thesis.alpha", 4e-8),  # covariance blows up
        LoopConfig(**P3, identifier="thesis").set("identifier.thesis.alpha", 1e305).set("identifier.thesis.lambda", 1.0),  # error beyond 1 rad
        LoopConfig(**P3, lag_mode="literal", timing=Timing(lag_samples=10)),  # Kalman covariance lost
        LoopConfig(**P3, controller="pid", omega_rad_s=200),                 # torque beyond bound
    ]
    df = run_configs(configs, tmp_path / "store", Executor(workers=0, progress=False))
    assert len(df) == len(configs)
    assert df["verdict"].iloc[0] == "tracks" and df["failure"].iloc[0] is None
    failed = df.iloc[1:]
    assert (failed["verdict"] == "fails").all()
    assert failed["diverged_at_s"].notna().all()
    reasons = list(failed["failure"])
    assert reasons[0].startswith("identifier covariance blew up")
    assert reasons[1] == "tracking error beyond 1 rad"
    assert reasons[2] == "Kalman covariance lost positive definiteness"
    assert reasons[3].startswith("torque beyond")
