"""What a run cannot do, or would do pointlessly, is one line and exit 2 before anything runs or is written.

Each case was measured as a traceback, or as accepted though meaningless (issue 17); each calls the
CLI's ``main`` in-process: exit 2, one stderr line naming the argument, nothing on stdout, nothing in
the output folder or the store.  The rules: docs/validation.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from archsim.cli import _interrupted, main
from archsim.commands.writable import IMAGE_FORMATS
from archsim.errors import ConfigError
from archsim.loop import kernel, watch
from archsim.loop.config import MAX_SUBSTEPS, LoopConfig
from archsim.loop.run import simulate
from archsim.loop.timing import Timing

ROOT = Path(__file__).resolve().parent.parent

#: Two joints; link l1 has no mass and no inertia, and l2 is a point mass on joint j1's axis when q2 = 0:
#: M(q) is singular there, which the trajectory (from q2 = -0.5 to 1.5 rad) crosses, but not at mid-range.
URDF = """<?xml version="1.0"?>
<robot name="mini">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 0.5" rpy="0 0 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="AXIS"/><limit lower="-1" upper="1" effort="100" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-0.5" upper="1.5" effort="100" velocity="2"/></joint>
</robot>
"""


@pytest.fixture
def places(tmp_path):
    """An output folder and a store that must stay untouched, and a regular file to put paths under."""
    afile = tmp_path / "afile"
    afile.write_text("not a folder\n")
    return {"out": tmp_path / "out", "store": tmp_path / "store", "file": afile, "tmp": tmp_path}


def refused(argv: list[str], key: str, capsys, places, *, more: str = "") -> str:
    """``main(argv)`` exits 2 with one line naming ``key`` (and ``more``), and nothing was written."""
    assert main([str(a) for a in argv]) == 2
    got = capsys.readouterr()
    lines = got.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("archsim: error: ") and "Traceback" not in got.err, got.err
    assert got.out == ""
    assert key in lines[0] and more in lines[0], lines[0]
    assert not places["out"].exists() and not places["store"].exists()
    assert places["file"].read_text() == "not a folder\n"
    assert sorted(p.name for p in places["tmp"].iterdir()) <= sorted(["afile", "arm.urdf"])
    return lines[0]


def test_a_massless_link_that_leaves_a_joint_without_inertia_on_the_trajectory(places, capsys):
    (places["tmp"] / "arm.urdf").write_text(URDF.replace("AXIS", "0 0 1"))
    line = refused(["run", "--robot", places["tmp"] / "arm.urdf", "--plot", places["out"] / "e.png"], "--robot",
                   capsys, places, more="singular at sample")
    assert "joint j1 carries no mass or inertia" in line


def test_a_joint_axis_of_zero_length(places, capsys):
    (places["tmp"] / "arm.urdf").write_text(URDF.replace("AXIS", "0 0 0"))
    refused(["run", "--robot", places["tmp"] / "arm.urdf"], "joint j1 axis", capsys, places, more="non-zero")
    refused(["check", places["tmp"] / "arm.urdf"], "joint j1 axis", capsys, places)


def test_a_plot_name_without_an_image_format(places, capsys):
    refused(["run", "--plot", places["out"] / "errors"], "--plot", capsys, places, more=".png")
    refused(["schedule", "array_thesis", "--gantt", places["tmp"] / "gantt"], "--gantt", capsys, places)


@pytest.mark.parametrize("where", ["under_a_file", "proc"])
def test_outputs_that_cannot_be_written_are_refused_before_anything_runs(where, places, capsys):
    # Root writes a chmod'ed folder, so the unwritable places are ones root cannot write either.
    bad = places["file"] / "sub" if where == "under_a_file" else Path("/proc/archsim-test")
    out, store = ["--out", places["out"]], ["--store", places["store"]]
    cases = [
        (["compare", "array_thesis", "--speeds", "1.25", "--workers", "0", "--out", bad, *store], "--out"),
        (["compare", "array_thesis", "--speeds", "1.25", "--workers", "0", *out, "--store", bad], "--store"),
        (["sweep", "--lag", "0,1", "--workers", "0", "--out", bad, *store], "--out"),
        (["sweep", "--lag", "0,1", "--workers", "0", *out, "--store", bad], "--store"),
        (["recommend", "--speeds", "1.25", "--workers", "0", "--out", bad, *store], "--out"),
        (["recommend", "--speeds", "1.25", "--workers", "0", "--store", bad], "--store"),
        (["reproduce", "thesis", "--workers", "0", "--out", bad], "--out"),
        (["reproduce", "thesis", "--workers", "0", *out, "--store", bad], "--store"),
        (["run", "--plot", bad / "e.png"], "--plot"),
        (["export-urdf", bad / "arm.urdf"], "OUT.urdf"),
    ]
    for argv, key in cases:
        refused(argv, key, capsys, places, more="a path in a folder archsim can write")


def test_reproduce_takes_a_six_joint_robot_only(places, capsys):
    dirs = ["--out", places["out"], "--store", places["store"]]
    refused(["reproduce", "thesis", "--workers", "0", *dirs, "--robot", "puma560"], "--robot", capsys, places,
            more="a six-joint robot")
    refused(["reproduce", "thesis", "--workers", "0", *dirs, "--robot", "nosuch"], "--robot", capsys, places)


def test_reproduce_names_its_targets(places, capsys):
    dirs = ["--out", places["out"], "--store", places["store"]]
    refused(["reproduce", "chapter4", "--workers", "0", *dirs], "target", capsys, places,
            more="'thesis' or 'chapter3'")


def test_an_out_folder_that_is_a_file(places, capsys):
    refused(["sweep", "--lag", "0,1", "--workers", "0", "--out", places["file"], "--store", places["store"]],
            "--out", capsys, places, more="a folder")
    refused(["compare", "array_thesis", "--workers", "0", "--store", places["file"]], "--store", capsys, places)


def test_a_writable_folder_is_left_as_it_was(tmp_path):
    from archsim.commands.writable import writable_dir, writable_file

    writable_dir(tmp_path / "a" / "b", "--out")
    writable_file(tmp_path / "c" / "plot.svg", "--plot")
    assert list(tmp_path.iterdir()) == []  # nothing created, the probe removed


def test_the_image_formats_are_ones_matplotlib_writes():
    from matplotlib.backend_bases import FigureCanvasBase

    assert set(IMAGE_FORMATS) <= set(FigureCanvasBase.get_supported_filetypes())


@pytest.mark.parametrize("args, key, more", [
    (["--delay-s", "8"], "--delay-s", "shorter than the run (2.928 s"),
    (["--delay-s", "2.928"], "--delay-s", "never acts"),
    (["--substep-s", "1e-9"], "--substep-s", f"T / {MAX_SUBSTEPS}"),
    (["--substep-s", "0.1"], "--substep-s", "<= the sample period T = 0.016 s"),
    (["--friction", "1e4"], "--friction", f"at most {MAX_SUBSTEPS} steps per sample"),
    (["--controller", "pid", "--lag", "3"], "--lag", "--controller pid uses no identifier"),
    (["--controller", "ct", "--identifier", "thesis"], "--identifier", "--controller ct uses no identifier"),
    (["--algorithm", "ct", "--lag", "2"], "--lag", "--controller ct uses no identifier"),
    (["--algorithm", "ct/thesis"], "--algorithm", "ct alone"),
    (["--identifier", "thesis", "--q-factor", "10"], "--q-factor", "an option of --identifier kalman"),
    (["--controller", "ct", "--set", "identifier.kalman.q_factor=3"], "--set identifier.kalman.q_factor", "ct uses no"),
    (["--controller", "pid-gravity", "--model-every", "2"], "--model-every", "no model terms"),
    (["--id-mode", "period"], "--id-mode", "--id-every 1"),
    (["--id-input", "computed"], "--id-input", "without a control delay"),
    (["--seed", "3"], "--seed", "--noise-rad is 0"),
    (["--identifier", "frozen", "--lag", "3"], "--lag", "--identifier frozen does not adapt"),
    (["--identifier", "frozen", "--lag-mode", "compensated"], "--lag-mode", "does not adapt"),
])
def test_run_refuses_pathological_and_idle_settings(args, key, more, places, capsys):
    refused(["run", *args, "--plot", places["out"] / "e.png"], key, capsys, places, more=more)


def test_the_same_settings_through_their_active_counterparts_run():
    # Each refused flag does something once what it needs is there (a quick ct/pid run each).
    assert LoopConfig(controller="pid").idle(["timing.control_delay_s", "servo.omega_rad_s", "model.scale"]) == {}
    cfg = LoopConfig(noise_rad=0.001, timing=Timing(id_every=2, control_delay_s=0.002))
    assert cfg.idle(["seed", "timing.id_mode", "identifier.input", "timing.lag_samples", "timing.model_every",
                     "identifier.kalman.q_factor"]) == {}
    LoopConfig(timing=Timing(period_s=0.001)).validate()  # the default 4 ms step means min(4 ms, T)
    with pytest.raises(ConfigError, match="--substep-s"):
        LoopConfig(substep_s=0.002, timing=Timing(period_s=0.001)).validate()
    LoopConfig(substep_s=0.016 / MAX_SUBSTEPS).validate()


def test_an_architecture_file_naming_an_identifier_for_ct(places, capsys):
    path = places["tmp"] / "arm.urdf"  # the name the folder check allows; the content is an architecture
    path.write_text('arch = "uniprocessor"\ncontroller = "ct"\nidentifier = "thesis"\n')
    refused(["schedule", path], "identifier = 'thesis'", capsys, places, more="uses no identifier")


def test_sweeps_and_compare_refuse_a_key_idle_at_every_point_and_keep_one_that_matters_somewhere(places, capsys):
    common = ["--workers", "0", "--store", str(places["store"]), "--out", str(places["out"])]
    refused(["sweep", "--controller", "pid", "--lag", "0,2", *common], "--lag", capsys, places)
    refused(["sweep", "--substep-s", "0.002,0.1", *common], "--substep-s", capsys, places)
    refused(["compare", "array_thesis", "--seed", "3", *common], "--seed", capsys, places)
    # Across controllers, the lag matters to actc: the sweep runs (pid's rows repeat one run: docs/validation.md).
    assert main(["sweep", "--controller", "actc,pid", "--lag", "0,2", "--speed", "1.25", "--format", "none",
                 "--no-plots", "--quiet", *common]) == 0
    assert (places["out"] / "table.csv").exists()


# -- Ctrl-C in the compiled loop (the subprocess case: tests/test_interrupt.py) -------------------------

def test_the_kernel_stops_at_the_next_sample_once_its_flag_is_set(monkeypatch):
    got = {}

    def call(fn, args, flags, substeps, progress=None):  # as watch.call does on Ctrl-C, before the first sample
        flags[0] = 1
        got["result"], got["at"] = fn(*args), int(flags[1])
        raise KeyboardInterrupt

    monkeypatch.setattr(watch, "call", call)
    with pytest.raises(KeyboardInterrupt):
        simulate(LoopConfig(controller="ct"))
    assert got == {"result": (1, 0, kernel.INTERRUPTED, 0), "at": 0}


def test_a_watched_run_equals_a_direct_one_bit_for_bit(monkeypatch):
    cfg = LoopConfig(speed_m_s=3.5, noise_rad=0.001, seed=2, timing=Timing(control_delay_s=0.005, lag_samples=1))
    direct = simulate(cfg)
    monkeypatch.setattr(watch, "WATCHED_SUBSTEPS", 0)  # every run in a worker thread
    seen = []
    watched = simulate(cfg, progress=lambda done, total: seen.append((done, total)))
    np.testing.assert_array_equal(direct.q_rad, watched.q_rad)
    np.testing.assert_array_equal(direct.tau_nm, watched.tau_nm)
    np.testing.assert_array_equal(direct.gain, watched.gain)
    assert all(0 <= d < t for d, t in seen)


def test_a_numba_system_error_caused_by_ctrl_c_is_the_interrupt():
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as inner:
            raise SystemError("returned a result with an exception set") from inner
    except SystemError as exc:
        assert _interrupted(exc)
    assert not _interrupted(SystemError("something else"))
    assert kernel.INTERRUPTED not in (kernel.OK, kernel.FAIL_COVARIANCE, kernel.FAIL_BLOWUP)
