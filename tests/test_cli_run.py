"""``archsim run`` and ``archsim export-urdf`` from the command line, bad arguments, and every command's --help."""

import argparse
import importlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from archsim.cli import COMMANDS, build_parser, main
from archsim.commands.run import format_summary
from archsim.loop.run import LoopConfig, simulate
from archsim.loop.timing import Timing

DOCUMENTED = ("verdict", "max_abs_error_rad", "max_error_rad", "rms_error_rad", "peak_torque_nm", "lag_samples",
              "speed_m_s", "duration_s", "diverged_at_s", "wall_s")


def exit_code(argv: list[str]) -> int:
    """``archsim.cli.main`` in this process; argparse's own errors and --help leave by SystemExit."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def without_wall(summary: dict) -> dict:
    """A summary as JSON would carry it, without the wall time (the one field two equal runs differ in)."""
    return {k: v for k, v in json.loads(json.dumps(summary)).items() if k != "wall_s"}


def test_run_json_is_the_summary_of_the_same_run_through_the_api(capsys):
    assert main(["run", "--json", "--lag", "0"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert set(DOCUMENTED) <= set(printed)
    # The command's defaults are LoopConfig's: the same run through the Python API, field for field.
    assert without_wall(printed) == without_wall(simulate(LoopConfig(timing=Timing(lag_samples=0))).summary())
    assert printed["verdict"] == "tracks" and printed["diverged_at_s"] is None
    assert 1.3 < printed["speed_m_s"] < 1.7  # the trajectory's own speed, thesis Fig. 4.1: 1.5 m/s


def test_run_text_and_plot_show_the_run(tmp_path, capsys, figures):
    png = tmp_path / "err.png"
    assert main(["run", "--controller", "ct", "--speed", "2.5", "--plot", str(png)]) == 0
    out = capsys.readouterr().out.splitlines()
    result = simulate(LoopConfig(controller="ct", speed_m_s=2.5))
    summary = result.summary()

    def shown(lines):
        return [line for line in lines if not line.startswith("wall")]

    assert shown(out) == shown(format_summary(summary).splitlines())
    rows = {line.split()[0]: line for line in out}
    assert rows["verdict"].split() == ["verdict", summary["verdict"]] and "2.500 m/s" in rows["speed"]

    # The picture is the per-joint error of that run: joints 1-3 above, 4-6 below (like thesis Fig. 4.1).
    fig = figures.png(png)
    assert len(fig.axes) == 2
    lines = [line for ax in fig.axes for line in ax.get_lines()]
    assert [line.get_label() for line in lines] == [f"joint {j}" for j in range(1, 7)]
    for j, line in enumerate(lines):
        np.testing.assert_array_equal(line.get_xdata(), result.t_s)
        np.testing.assert_array_equal(line.get_ydata(), result.error_rad[:, j])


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
        (["run", "--robot", "no_such_arm.urdf"], "--robot"),
        (["run", "--no-such-option"], "--no-such-option"),  # argparse's own error, the same one line
    ],
)
def test_bad_arguments_exit_2_with_one_line_naming_the_argument(args, name, tmp_path, capsys):
    code = exit_code([*args, "--plot", str(tmp_path / "err.png")])
    got = capsys.readouterr()
    lines = got.err.splitlines()
    assert code == 2, got.err
    assert len(lines) == 1 and lines[0].startswith("archsim: error: ") and name in lines[0], got.err
    assert got.out == ""
    assert not any(tmp_path.iterdir())  # no plot, no partial file


def test_the_console_script_exits_2_with_one_line_and_no_traceback(tmp_path):
    """End to end through the installed ``archsim`` script: its exit code is main()'s return value."""
    script = Path(sys.executable).with_name("archsim")
    assert script.is_file(), f"no console script next to {sys.executable}: is archsim installed (pip install -e .)?"
    proc = subprocess.run([str(script), "run", "--lag", "-1", "--plot", str(tmp_path / "err.png")],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("archsim: error: ") and "--lag" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert not any(tmp_path.iterdir())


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


# --- --help ---------------------------------------------------------------------------------------


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _squeezed(text: str) -> str:
    """Text without whitespace: argparse re-wraps help text, so compare it unwrapped."""
    return "".join(text.split())


def _assert_help_lists_every_action(parser: argparse.ArgumentParser, text: str) -> None:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            continue
        names = action.option_strings or [action.metavar or action.dest]
        for name in names:
            assert name in text, f"{parser.prog} --help does not mention {name}"
        if action.help and action.help is not argparse.SUPPRESS:
            expanded = parser._get_formatter()._expand_help(action)  # %(default)s and the like, as printed
            assert _squeezed(expanded) in _squeezed(text), (parser.prog, names)


def test_top_level_help_names_every_command(capsys):
    parser = build_parser()
    assert exit_code(["--help"]) == 0
    got = capsys.readouterr()
    assert got.out.startswith("usage: archsim ") and got.err == ""
    names = [importlib.import_module(f"archsim.commands.{m}").NAME for m in COMMANDS]
    assert list(_subcommands(parser)) == names
    for name in names:
        assert f"    {name}" in got.out, name  # the command list: one indented row per command
    _assert_help_lists_every_action(parser, got.out)


@pytest.mark.parametrize("module", COMMANDS)
def test_every_command_has_help(module, capsys):
    mod = importlib.import_module(f"archsim.commands.{module}")
    parser = _subcommands(build_parser())[mod.NAME]
    assert exit_code([mod.NAME, "--help"]) == 0
    got = capsys.readouterr()
    assert got.out.startswith(f"usage: archsim {mod.NAME} ") and got.err == ""
    assert _squeezed(mod.HELP) in _squeezed(got.out)
    assert len(parser._actions) > 1  # more than -h: the command has options of its own
    _assert_help_lists_every_action(parser, got.out)
