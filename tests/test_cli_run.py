"""``archsim run`` and ``archsim export-urdf`` from the command line."""

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from archsim.cli import main


def cli(*args):
    return subprocess.run([sys.executable, "-m", "archsim.cli", *args], capture_output=True, text=True, timeout=300)


def test_run_json_has_the_documented_fields(capsys):
    assert main(["run", "--json", "--lag", "0"]) == 0
    s = json.loads(capsys.readouterr().out)
    for key in ("verdict", "max_abs_error_rad", "max_error_rad", "rms_error_rad", "peak_torque_nm", "lag_samples",
                "speed_m_s", "duration_s", "diverged_at_s", "wall_s"):
        assert key in s, key
    assert isinstance(s["max_abs_error_rad"], float)
    assert s["verdict"] == "tracks" and s["diverged_at_s"] is None
    assert 1.3 < s["speed_m_s"] < 1.7


def test_run_text_and_plot(tmp_path, capsys):
    png = tmp_path / "err.png"
    assert main(["run", "--controller", "ct", "--speed", "2.5", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "verdict" in out and "2.500 m/s" in out
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, name",
    [
        (["run", "--lag", "-1"], "--lag"),
        (["run", "--lag", "two"], "--lag"),
        (["run", "--robot", "puma9000"], "--robot"),
        (["run", "--speed", "0"], "--speed"),
        (["run", "--speed", "nan"], "--speed"),
        (["run", "--id-every", "0"], "--id-every"),
        (["run", "--delay-s", "-0.1"], "--delay-s"),
        (["run", "--controller", "lqr"], "--controller"),
        (["run", "--noise-rad", "-1"], "--noise-rad"),
        (["run", "--arch", "array_thesis", "--robot", "puma560", "--trajectory", "puma560"], "--robot"),
    ],
)
def test_bad_arguments_exit_2_with_one_line_naming_the_argument(args, name):
    proc = cli(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in proc.stderr
    assert proc.stdout == ""


def test_export_urdf_loads_into_the_same_dynamics(tmp_path):
    from archsim.dynamics.robot import build_model, load_robot

    out = tmp_path / "puma600.urdf"
    assert main(["export-urdf", "--robot", "puma600", str(out)]) == 0
    urdf = pin.buildModelFromUrdf(str(out))
    ours = build_model(load_robot("puma600"))
    urdf.gravity = ours.gravity
    rng = np.random.default_rng(3)
    du, do = urdf.createData(), ours.createData()
    for _ in range(5):
        q, v, a = rng.normal(size=(3, 6))
        np.testing.assert_allclose(pin.rnea(urdf, du, q, v, a), pin.rnea(ours, do, q, v, a), atol=1e-9)


def test_every_command_has_help():
    for cmd in ("run", "export-urdf"):
        proc = cli(cmd, "--help")
        assert proc.returncode == 0 and "usage" in proc.stdout
