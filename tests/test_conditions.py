"""The conditions line (issue 11, item 4), did-you-mean for flags and keys, paths relative to a config,
and `run --plot` naming its file (item 6)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from archsim.cli import main
from archsim.report.conditions import conditions_line, per_row_columns, wrapped
from archsim.report.tables import flat, render

ROOT = Path(__file__).resolve().parents[1]


def _rows(**cols):
    base = {"robot": ["puma600"] * 2, "trajectory": ["thesis"] * 2, "speed_m_s": [1.5, 3.5],
            "algorithm": ["actc/kalman"] * 2, "lag_mode": ["compensated"] * 2, "noise_rad": [0.0, 0.0],
            "payload_kg": [0.0, 0.0], "model.scale": [1.0, 1.0], "period_s": [0.016, 0.016]}
    base.update(cols)
    return pd.DataFrame(base)


def test_the_line_states_shared_conditions_marks_defaults_and_says_what_varies():
    line = conditions_line(_rows())
    assert line.startswith("conditions: robot puma600*, trajectory thesis*, speed per row, algorithm actc/kalman, ")
    for part in ("noise 0 rad*", "payload 0 kg*", "model scale 1*", "period 16 ms*", "tracks <= 0.05 rad",
                 "fails > 0.2 rad", "(* = default)"):
        assert part in line, part
    noisy = conditions_line(_rows(noise_rad=[0.001, 0.001], payload_kg=[0.0, 2.0]))
    assert "noise 0.001 rad," in noisy and "payload per row" in noisy  # not the default: no mark
    assert "speed" not in conditions_line(_rows(), varying=None).split("verdict")[0]


def test_a_table_keeps_only_the_conditions_that_vary():
    cols = ["robot", "speed_m_s", "noise_rad", "max_abs_error_rad"]
    assert per_row_columns(_rows(max_abs_error_rad=[0.1, 0.2]), cols) == ["speed_m_s", "max_abs_error_rad"]
    mixed = _rows(lag_mode=["compensated", None])  # a ct row has no lag mode: the column stays
    assert "lag_mode" in per_row_columns(mixed, ["lag_mode"])


def test_wrapping_never_splits_a_condition():
    line = conditions_line(_rows())
    lines = wrapped(line, 60).splitlines()
    assert len(lines) > 2 and all(len(x) <= 61 for x in lines)
    assert " ".join(x.strip() for x in lines) == line


def test_per_joint_values_are_columns_in_csv_and_lists_in_json():
    df = pd.DataFrame({"max_error_rad": ["[0.1, 0.2]"], "max_error_rad_j1": [0.1], "max_error_rad_j2": [0.2],
                       "pes": [6], "plan": ["array.k6"], "architecture": ["mine"]})
    assert render(df, ["max_error_rad", "pes"], "csv").splitlines()[0] == "max_error_rad_j1,max_error_rad_j2,pes"
    assert '"max_error_rad": [\n      0.1,' in render(df, ["max_error_rad"], "json")
    assert "max_error_rad" not in flat(df).columns and "tracks_limit_rad" in flat(df).columns


@pytest.mark.parametrize("argv, hint", [
    (["compare", "array_thesis", "--sped", "1.5"], "(did you mean --speeds?)"),
    (["run", "--noize", "0.1", "--lagg", "2"], "(did you mean --noise for --noize, --lag for --lagg?)"),
    (["sweep", "--speed", "1", "--proccessors", "3"], "(did you mean --processors?)"),
])
def test_a_mistyped_flag_gets_the_closest_one(argv, hint, capsys, monkeypatch):
    monkeypatch.setattr("sys.argv", ["archsim", *argv])
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith(hint), err


def test_a_flag_like_nothing_gets_no_guess(capsys, monkeypatch):
    monkeypatch.setattr("sys.argv", ["archsim", "run", "--zzzzzz", "1"])
    with pytest.raises(SystemExit):
        main(["run", "--zzzzzz", "1"])
    assert "did you mean" not in capsys.readouterr().err


def test_a_mistyped_key_gets_the_closest_one(tmp_path, capsys):
    path = tmp_path / "a.toml"
    path.write_text('arch = "array"\npes = 4\ncontroler_theta = "newest"\n')
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "controler_theta" in err and "did you mean controller_theta?" in err


def test_paths_in_a_config_are_relative_to_its_folder(tmp_path, capsys, monkeypatch):
    (tmp_path / "cfg" / "arms").mkdir(parents=True)
    (tmp_path / "cfg" / "arms" / "arm.toml").write_text((ROOT / "workloads" / "robots" / "puma560.toml").read_text())
    (tmp_path / "cfg" / "a.toml").write_text('arch = "hierarchy"\nrobot = "arms/arm.toml"\ncontroller = "pid"\n'
                                             'trajectory = "puma560"\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # not the config's folder: the robot is still found
    assert main(["check", str(tmp_path / "cfg" / "a.toml")]) == 0
    from archsim.arch.config import load_config

    assert Path(load_config(str(tmp_path / "cfg" / "a.toml")).robot).resolve() == tmp_path / "cfg" / "arms" / "arm.toml"


def test_run_plot_says_where_it_wrote(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--controller", "ct", "--speed", "1.5", "--plot", "err.png"]) == 0
    out = capsys.readouterr()
    assert f"archsim: wrote {tmp_path / 'err.png'}" in out.err and (tmp_path / "err.png").stat().st_size > 5000
    assert "conditions: robot puma600*" in out.out


def test_a_configs_own_name_is_its_architecture_in_the_tables(tmp_path, capsys):
    text = (ROOT / "workloads" / "architectures" / "array_thesis.toml").read_text()
    cfg = tmp_path / "mine.toml"
    cfg.write_text(text.replace('name = "array_thesis"', 'name = "six_pe_array"'))
    args = ["compare", str(cfg), "--speeds", "1.5", "--workers", "0", "--quiet", "--store", str(tmp_path / "s")]
    assert main(args + ["--format", "csv"]) == 0
    out = capsys.readouterr()
    rows = pd.read_csv(__import__("io").StringIO(out.out))
    assert list(rows["config"]) == ["mine"] and list(rows["architecture"]) == ["six_pe_array"]
    assert list(rows["plan"]) == ["array.k6"] and list(rows["pes"]) == [6] and list(rows["processors"]) == [7]
    assert "rms_error_rad_j6" in rows.columns and "rms_error_rad" not in rows.columns
    assert out.err.startswith("archsim: conditions: robot puma600*")  # off stdout, which stays CSV
    assert main(args) == 0
    table = capsys.readouterr().out.splitlines()
    head = table.index("") + 1
    assert table[head].split()[:2] == ["config", "architecture"] and table[head + 2].split()[:2] == ["mine", "six_pe_array"]


def test_optable_and_check_name_what_they_describe(capsys):
    assert main(["optable", "--robot", "puma560"]) == 0
    assert capsys.readouterr().out.startswith("robot puma560: n = 3 joints")
    assert main(["check", str(ROOT / "workloads" / "architectures" / "hierarchy_puma560.toml")]) == 0
    assert "hierarchy 'hierarchy_puma560', robot puma560, pid" in capsys.readouterr().out


def test_sweep_pes_and_processors_say_which(tmp_path, capsys):
    """--pes (= --processors) sets the architecture's PEs: column pes; processors counts the control one too."""
    args = ["sweep", "--arch", "array_thesis", "--pes", "5", "--speed", "1.5", "--workers", "0", "--quiet",
            "--store", str(tmp_path / "s"), "--out", str(tmp_path / "o"), "--no-plots", "--format", "csv"]
    assert main(args) == 0
    out = capsys.readouterr()
    rows = pd.read_csv(__import__("io").StringIO(out.out))
    assert list(rows["pes"]) == [5] and list(rows["processors"]) == [6]
    assert "archsim: conditions: robot puma600*, trajectory thesis*, speed 1.5 m/s" in out.err
    table = pd.read_parquet(tmp_path / "o" / "table.parquet")
    assert list(table["architecture"]) == ["array_thesis"] and list(table["plan"]) == ["array.k5"]
    assert "arch_width" not in table.columns and "max_error_rad_j6" in table.columns


def test_markdown_on_stdout_is_headed_by_the_conditions(tmp_path, capsys):
    args = ["sweep", "--lag", "0", "--speed", "1.5", "--noise", "0.001", "--workers", "0", "--quiet", "--store",
            str(tmp_path / "s"), "--out", str(tmp_path / "o"), "--no-plots", "--format", "md"]
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("conditions: robot puma600*") and "noise 0.001 rad," in lines[0]
    assert lines[1] == "" and lines[2].startswith("| lag_samples")


def test_the_hint_reads_the_arguments_given_to_main_not_sys_argv(capsys, monkeypatch):
    monkeypatch.setattr("sys.argv", ["python"])  # main(argv) called from Python: sys.argv names no command
    with pytest.raises(SystemExit):
        main(["compare", "array_thesis", "--sped", "1.5"])
    assert capsys.readouterr().err.strip().endswith("(did you mean --speeds?)")
