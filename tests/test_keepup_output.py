"""A machine that cannot keep up is a result everywhere; every table command's output alike.

"Cannot keep up" (archsim.des.keepup, one rule): compare, sweep and run --arch report it as a verdict
and simulate nothing; the result store gives it back.  Output: every "wrote" on stderr, --json and
--format on every table command, a plot not drawn says why, an --out folder holds only what the last
run wrote, plots of any number of series.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from archsim.arch import keep_up, load_config, schedule
from archsim.des.keepup import RULE_SAMPLES, VERDICT
from archsim.cli import main
from archsim.runner.store import ResultStore
from archsim.report.manifest import MANIFEST, OutFolder
from archsim.report.plot_style import series_colours, series_markers

ENGINE = ["--workers", "0", "--quiet"]


def _cli(capsys, *args) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


# --- the rule ------------------------------------------------------------------------------------

def test_uniprocessor_falls_behind_by_its_work_minus_the_period():
    """One CPU with W = 68.675 ms of work a sample (the drift lock's period) and T = 16 ms: W - T a sample."""
    ku, res = keep_up(load_config("uniprocessor"))
    assert not ku.keeps_up and ku.verdict == VERDICT and res.samples == RULE_SAMPLES
    assert res.periodic["lock"] == "drift" and res.periodic["period_samples"] == 1
    assert ku.drift_s == pytest.approx(res.periodic["period_s"] - 0.016, abs=1e-12)
    assert ku.drift_s == pytest.approx(0.052675, abs=1e-12)
    # the latency a K-sample schedule gives depends on K (what the rule replaces)
    lat = [schedule("uniprocessor", k).to_dict()["latency_s"] for k in (20, 100)]
    assert lat == pytest.approx([1.0695, 5.2835], abs=1e-9)


@pytest.mark.parametrize("name", ["array_thesis", "pipeline_thesis", "uniprocessor_separate", "hierarchy_puma560"])
def test_machines_that_keep_up_do(name):
    """A schedule that repeats keeps up, also one that skips (uniprocessor_separate misses its deadline)."""
    ku, _ = keep_up(load_config(name))
    assert ku.keeps_up and ku.drift_s == 0 and ku.verdict is None


# --- a result everywhere ---------------------------------------------------------------------------

def test_compare_reports_cannot_keep_up_and_the_store_gives_it_back(tmp_path, capsys):
    store = str(tmp_path / "store")
    args = ["compare", "uniprocessor", "array_thesis", "--speeds", "1.25,2.5", "--store", store, *ENGINE]
    code, out, err = _cli(capsys, *args, "--json")
    assert code == 0, err
    rows = json.loads(out)
    uni = [r for r in rows if r["config"] == "uniprocessor"]
    assert [r["verdict"] for r in uni] == [VERDICT, VERDICT]
    for r in uni:  # nothing made up: no error, lag, latency or control delay
        assert r["max_abs_error_rad"] is None and r["lag_samples"] is None and r["latency_s"] is None
        assert r["keeps_up"] is False and r["drift_s"] == pytest.approx(0.052675, abs=1e-12)
    assert all(r["verdict"] != VERDICT and r["keeps_up"] is True for r in rows if r["config"] == "array_thesis")
    # the table: the verdict in the grid, how fast it falls behind beside the schedule's columns
    code, out, err = _cli(capsys, *args)
    assert code == 0 and "computed" not in err
    grid = out.split("\n\n")[-2] if "behind_ms =" in out else out
    assert "uniprocessor  cannot keep up    cannot keep up" in grid
    assert "52.67" in out and "behind_ms = " in out
    # the stored rows round-trip the verdict (and are reused: nothing computed the second time)
    stored = ResultStore(store).read()
    behind = stored[stored["verdict"] == VERDICT]
    assert len(behind) == 2 and not behind["keeps_up"].any() and behind["lag_samples"].isna().all()
    assert behind["max_abs_error_rad"].isna().all() and behind["control_delay_s"].isna().all()


def test_sweep_reports_cannot_keep_up(tmp_path, capsys, figures):
    out = tmp_path / "out"
    code, text, err = _cli(capsys, "sweep", "--arch", "uniprocessor", "--speed", "1.25,2.5", "--store",
                           str(tmp_path / "store"), "--out", str(out), "--format", "csv", *ENGINE)
    assert code == 0, err
    table = pd.read_csv(out / "table.csv")
    assert table["verdict"].tolist() == [VERDICT, VERDICT] and table["max_abs_error_rad"].isna().all()
    assert f"2 {VERDICT}" in err
    # the heatmap draws them (grey, labelled 'behind'); nothing to draw against speed
    ax = figures.png(out / "verdicts.png").axes[0]
    assert sorted(t.get_text() for t in ax.texts) == ["behind", "behind"]
    assert "archsim: error_vs_speed.png not drawn: nothing was simulated" in err


def test_run_arch_reports_cannot_keep_up(capsys):
    code, out, err = _cli(capsys, "run", "--arch", "uniprocessor")
    assert code == 0, err
    assert out.splitlines()[0] == f"verdict            {VERDICT}" and "52.675 ms a sample" in out
    code, out, _ = _cli(capsys, "run", "--arch", "uniprocessor", "--json")
    doc = json.loads(out)
    assert doc["verdict"] == VERDICT and doc["simulated"] is False
    assert doc["drift_s"] == pytest.approx(0.052675, abs=1e-12)


def test_claims_rank_a_machine_that_cannot_keep_up_last():
    from archsim.experiments import claims

    behind = {"verdict": VERDICT, "drift_s": 0.0187, "speed_m_s": 3.5, "max_abs_error_rad": math.nan,
              "diverged_at_s": None}
    fails = {"verdict": "fails", "speed_m_s": 3.5, "max_abs_error_rad": 0.5, "diverged_at_s": 1.0,
             "failure": "tracking error beyond 1 rad", "lag_samples": 0, "control_delay_s": 0.0}
    measured, agrees, why = claims.judge_t9([behind], [fails])
    assert not agrees and f"array {VERDICT} (falls behind 18.7 ms a sample)" in measured
    assert "both fail" in why


# --- consistent output ---------------------------------------------------------------------------

def test_every_wrote_goes_to_stderr(tmp_path, capsys):
    png = tmp_path / "g.png"
    code, out, err = _cli(capsys, "schedule", "pipeline_thesis", "--samples", "5", "--gantt", str(png))
    assert code == 0 and "wrote" not in out and f"archsim: wrote {png}\n" in err
    urdf = tmp_path / "a.urdf"
    code, out, err = _cli(capsys, "export-urdf", str(urdf))
    assert code == 0 and out == "" and err.startswith(f"archsim: wrote {urdf}")


def test_params_shows_its_reasons_and_takes_json(capsys):
    from archsim.commands.params import rows

    code, out, _ = _cli(capsys, "params")
    assert code == 0
    lines = out.splitlines()
    assert max(map(len, lines)) <= 250
    reason = rows()[0]["reason"]
    assert reason.split()[0] in out and all(r["key"] in out for r in rows())
    text = " ".join(line.strip() for line in lines)
    assert all(" ".join(r["reason"].split()) in text for r in rows() if r["reason"])  # every reason, wrapped
    code, out, _ = _cli(capsys, "params", "--json")
    assert code == 0 and json.loads(out) == json.loads(json.dumps(rows()))
    code, out2, _ = _cli(capsys, "params", "--format", "json")
    assert out2 == out


@pytest.mark.parametrize("args", [["params"], ["optable"], ["schedule", "array_thesis", "--samples", "5"]])
def test_json_is_format_json_on_every_table_command(capsys, args):
    _, a, _ = _cli(capsys, *args, "--json")
    _, b, _ = _cli(capsys, *args, "--format", "json")
    strip = (lambda t: {k: v for k, v in json.loads(t).items() if k != "wall_s"}) if args[0] == "schedule" else json.loads
    assert strip(a) == strip(b)


@pytest.mark.parametrize("command", ["compare", "sweep", "run", "recommend", "reproduce", "schedule", "optable",
                                     "params"])
def test_every_table_command_takes_json_and_format(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert "--json" in out and "--format FORMAT" in out


def test_json_and_another_format_is_one_error(capsys):
    code, out, err = _cli(capsys, "params", "--json", "--format", "md")
    assert code == 2 and out == "" and err == ("archsim: error: --format = 'md': expected json with --json "
                                               "(or leave out one of the two)\n")


def test_format_none_on_compare(tmp_path, capsys):
    code, out, err = _cli(capsys, "compare", "array_thesis", "--speeds", "1.25", "--store", str(tmp_path / "s"),
                          "--format", "none", *ENGINE)
    assert code == 0 and out == ""


def test_a_plot_not_drawn_says_why(tmp_path, capsys, figures):
    """The README's friction sweep: no speed swept, so no error-vs-speed plot (said); the heatmap rows are
    the swept friction."""
    out = tmp_path / "out"
    code, _, err = _cli(capsys, "sweep", "--set", "plant.friction_nms_rad=0:2:1", "--lag", "3", "--store",
                        str(tmp_path / "s"), "--out", str(out), "--format", "none", *ENGINE)
    assert code == 0, err
    assert "archsim: error_vs_speed.png not drawn: one speed (" in err
    assert "archsim: vs_processors.png not drawn: no architecture (--arch)" in err
    ax = figures.png(out / "verdicts.png").axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["0", "1", "2"]


def test_unit_time_sweep_names_the_plots_it_leaves_out(tmp_path, capsys):
    code, _, err = _cli(capsys, "sweep", "--arch", "array_thesis", "--unit-us", "6:8:1", "--speed", "1.25",
                        "--store", str(tmp_path / "s"), "--out", str(tmp_path / "o"), "--format", "none", *ENGINE)
    assert code == 0, err
    assert "archsim: vs_processors.png not drawn: one processor count (7) and one configuration" in err
    assert "archsim: error_vs_speed.png not drawn: one speed (1.25 m/s)" in err
    assert (tmp_path / "o" / "verdicts.png").exists()


def test_an_out_rerun_leaves_no_stale_plot_and_never_removes_another_file(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["compare", "array_thesis", "--store", str(tmp_path / "s"), "--format", "none", "--out", str(out), *ENGINE]
    assert main(args[:2] + ["pipeline_thesis", "--speeds", "1.25,2.5"] + args[2:]) == 0
    first = {p.name for p in out.iterdir()}
    assert {"error_vs_speed.png", "verdicts.png", "vs_processors.png", "pareto.png", MANIFEST} <= first
    (out / "notes.txt").write_text("mine")
    (out / "pareto.png").write_bytes(b"edited by hand")  # archsim's once, but changed since: not removed
    capsys.readouterr()
    assert main(args + ["--speeds", "1.25"]) == 0
    err = capsys.readouterr().err
    left = {p.name for p in out.iterdir()}
    assert left == {"compare.csv", "compare.md", "compare.parquet", MANIFEST, "notes.txt", "pareto.png"}
    assert "removed what an earlier run wrote" in err and "error_vs_speed.png" in err
    assert set(json.loads((out / MANIFEST).read_text())["files"]) == {"compare.csv", "compare.md", "compare.parquet"}


def test_the_manifest_lists_only_plain_names_in_the_folder(tmp_path):
    (tmp_path / "a.png").write_text("x")
    other = tmp_path.parent / f"{tmp_path.name}-other.txt"
    other.write_text("not in the folder")
    (tmp_path / MANIFEST).write_text(json.dumps({"files": {"../" + other.name: [17, 0], "a.png": [0, 0]}}))
    folder = OutFolder(tmp_path)
    assert folder.finish() == []  # a listed file whose size or time differ is not archsim's any more
    assert other.exists() and (tmp_path / "a.png").exists()


def test_the_plots_of_13_speeds_are_drawn(tmp_path, capsys, figures):
    """Twelve markers used to run out: a KeyError after all the simulations, the folder half-written."""
    out = tmp_path / "out"
    code, _, err = _cli(capsys, "sweep", "--arch", "array_thesis", "--processors", "5,6", "--speed", "0.5:1.7:0.1",
                        "--store", str(tmp_path / "s"), "--out", str(out), "--format", "none", *ENGINE)
    assert code == 0, err
    fig = figures.png(out / "vs_processors.png")
    handles = fig.legends[0].legend_handles
    speeds = [h for h in handles if h.get_label().startswith("speed")]
    assert len(speeds) == 13 and len({(h.get_marker(), str(h.get_color())) for h in speeds}) == 13
    assert (out / "pareto.png").exists()


def test_compare_of_13_speeds_draws_its_plots(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = _cli(capsys, "compare", "array_thesis", "pipeline_thesis", "--speeds", "0.5:1.7:0.1",
                        "--store", str(tmp_path / "s"), "--out", str(out), "--format", "none", *ENGINE)
    assert code == 0, err
    assert {"error_vs_speed.png", "verdicts.png", "vs_processors.png", "pareto.png"} <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("n", [1, 10, 11, 40])
def test_any_number_of_series_gets_distinct_colours_and_markers(n):
    keys = list(range(n))
    colours = [tuple(np.round(np.atleast_1d(c if not isinstance(c, str) else hash(c)), 6)) for c in
               series_colours(keys).values()]
    assert len(set(colours)) == n
    markers = series_markers(keys)
    assert len(markers) == n and all(markers.values())
