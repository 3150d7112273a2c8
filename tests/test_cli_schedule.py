"""``archsim schedule``: the JSON it prints, the Gantt chart, and bad configs (exit 2, the key named)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from archsim.arch import keep_up, load_config, schedule, timing_for
from archsim.arch.config import ARCH_DIR
from archsim.cli import main
from archsim.loop.timing import Timing

SHIPPED = sorted(p.stem for p in ARCH_DIR.glob("*.toml"))
KEYS = {"period_s", "latency_s", "lag_samples", "control_delay_s", "deadline_met", "processors", "utilization"}


def test_thesis_configs_are_shipped():
    assert {"array_thesis", "pipeline_thesis", "dual_rate_identifier", "dual_rate_craig",
            "hierarchy_puma560", "uniprocessor"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_schedule_json(name, capsys):
    path = str(ARCH_DIR / f"{name}.toml")
    assert main(["schedule", path, "--samples", "40", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert KEYS <= set(d)
    keeping = d.pop("keeps_up")
    assert keeping == json.loads(json.dumps(keep_up(load_config(path))[0].to_dict()))  # the one rule
    # Field for field the summary of the same schedule through the API (the DES wall time aside); a machine
    # that cannot keep up has no latency, lag, control delay or Timing (they would be those of 40 samples).
    api = json.loads(json.dumps(schedule(path, 40).to_dict(), default=str))
    grows = ("latency_s", "latency_mean_s", "lag_samples", "control_delay_s", "timing")
    if not keeping["keeps_up"]:
        assert all(d[k] is None for k in grows) and keeping["verdict"] == "cannot keep up"
        api.update({k: None for k in grows})
    assert {k: v for k, v in d.items() if k != "wall_s"} == {k: v for k, v in api.items() if k != "wall_s"}
    assert d["processors"] == len(d["processor_names"]) >= 1
    assert set(d["processor_names"]) <= set(d["utilization"])
    assert all(0.0 <= u <= 1.0 for u in d["utilization"].values())
    assert d["samples"] == 40
    if keeping["keeps_up"]:
        assert d["latency_s"] > 0
        Timing(**{**d["timing"], "lag_per_sample": tuple(d["timing"]["lag_per_sample"])})  # a valid Timing


def test_schedule_text_and_unit_override(capsys):
    assert main(["schedule", "array_thesis", "--samples", "10", "--unit-us", "28"]) == 0
    out = capsys.readouterr().out.splitlines()
    d = schedule("array_thesis", 10, unit_us=28.0).to_dict()
    assert "unit 28 us" in out[0]
    assert "  keeps up          yes (docs/des.md, Keeping up)" in out
    assert f"  latency (max)     {d['latency_s'] * 1e3:.3f} ms   (mean {d['latency_mean_s'] * 1e3:.3f} ms)" in out
    assert (f"  throughput        met: every processor's work of a sample within a period ({d['misses']} misses, "
            f"{d['actions_total']} policy actions)") in out
    assert f"  processors        7  ({', '.join(d['processor_names'])})" in out
    assert d["processor_names"] == [f"array.pe{i}" for i in range(1, 7)] + ["control.cpu"]


def _text(capsys, *args) -> str:
    assert main(["schedule", *args]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("args", [("uniprocessor",), ("array_thesis", "--unit-us", "40")])
def test_a_machine_that_cannot_keep_up_says_so_whatever_the_samples(capsys, args):
    """No latency that depends on --samples (uniprocessor: 1069.5 ms at 20, 5283.5 ms at 100): the verdict and
    the rate it falls behind at, the same text for every K."""
    texts = {k: _text(capsys, *args, "--samples", str(k)) for k in (20, 100, 400)}
    assert texts[20] == texts[100] == texts[400]
    text = texts[100]
    assert "  verdict           cannot keep up: its " in text and "latency (max)" not in text
    assert "1069.5" not in text and "5283.5" not in text
    if args == ("uniprocessor",):  # one CPU, 68.675 ms of work a sample (the drift lock's period) against 16 ms
        assert "falls behind 52.675 ms a sample (period 16 ms)" in text
        assert "1 sample done every 68.675 ms" in text


def test_gantt_png_draws_the_schedule(tmp_path, capsys, figures):
    png = tmp_path / "g.png"
    assert main(["schedule", "pipeline_thesis", "--samples", "5", "--gantt", str(png)]) == 0
    (ax,) = figures.png(png).axes
    res = schedule("pipeline_thesis", 5)
    rows = list(res.plan.resources)
    assert [t.get_text() for t in ax.get_yticklabels()] == rows  # the components' dotted names, one row each
    # One bar per task of the first three samples, where and as long as the DES ran it.
    drawn = sorted((round(p.get_x(), 9), round(p.get_width(), 9), round(p.get_y() + p.get_height() / 2, 9))
                   for p in ax.patches)
    tr = res.trace[res.trace["sample"] < 3]
    want = sorted((round(r.start_s * 1e3, 9), round((r.finish_s - r.start_s) * 1e3, 9), float(rows.index(r.resource)))
                  for r in tr.itertuples())
    assert len(drawn) == len(tr) > 0
    np.testing.assert_allclose(np.array(drawn), np.array(want), atol=1e-9)


def test_timing_for_api():
    tim, res = timing_for(str(ARCH_DIR / "pipeline_thesis.toml"), samples=10)
    assert isinstance(tim, Timing) and tim.lag_samples == 3
    assert res.to_dict()["lag_samples"] == 3
    assert list(res.trace.columns[:6]) == ["sample", "stage", "task", "step", "activity", "resource"]


def test_engine_does_not_import_matplotlib():
    code = ("import sys; from archsim.arch import schedule; schedule('array_thesis', 2); "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


BAD = {
    "unknown architecture": ('arch = "systolic"\n', "arch"),
    "missing arch": ('pes = 6\n', "arch"),
    "zero PEs": ('arch = "array"\npes = 0\n', "pes"),
    "zero processors": ('arch = "pipeline"\n[[module]]\nname = "a"\n[[module.group]]\n'
                        'steps = ["1", "2", "3", "4", "5", "6", "7i", "7ii", "7iii"]\nprocessors = 0\n',
                        "module[0].group[0].processors"),
    "negative timing": ('arch = "array"\nt_mul_us = -1.0\nt_add_us = 1.0\n', "t_mul_us"),
    "negative bus": ('arch = "array"\nbus_word_us = -0.5\n', "bus_word_us"),
    "zero unit": ('arch = "array"\nunit_us = 0\n', "unit_us"),
    "zero period": ('arch = "uniprocessor"\nperiod_s = 0.0\n', "period_s"),
    "unknown key": ('arch = "array"\npe_count = 6\n', "pe_count"),
    "unknown group key": ('arch = "pipeline"\n[[module]]\nname = "a"\n[[module.group]]\nsteps = ["1"]\ncpus = 2\n',
                          "module[0].group[0].cpus"),
    "bad overrun": ('arch = "array"\noverrun = "drop"\n', "overrun"),
    "both unit and t_mul": ('arch = "array"\nunit_us = 25.0\nt_mul_us = 12.0\nt_add_us = 12.0\n', "t_mul_us"),
    "bad robot": ('arch = "array"\nrobot = "puma999"\n', "robot"),
    "master not a multiple": ('arch = "hierarchy"\nmaster_period_s = 0.03\n', "master_period_s"),
    "bad every": ('arch = "dual-rate"\nid_every = 0\n', "id_every"),
    "not toml": ('arch = array\n', "toml"),
}


def one_error_line(capsys) -> str:
    """The one stderr line of a rejected command (nothing on stdout)."""
    got = capsys.readouterr()
    lines = got.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("archsim: error: "), got.err
    assert got.out == ""
    return lines[0]


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_configs_exit_2_naming_the_key(case, tmp_path, capsys):
    body, key = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(body)
    gantt = tmp_path / "g.png"
    assert main(["schedule", str(path), "--samples", "2", "--gantt", str(gantt)]) == 2
    line = one_error_line(capsys)
    assert key in line and str(path) in line
    assert not gantt.exists()


@pytest.mark.parametrize("args,key", [(["--samples", "0"], "--samples"), (["--unit-us", "-3"], "--unit-us"),
                                      (["--gantt", "/no/such/dir/g.png"], "--gantt")])
def test_bad_arguments(args, key, tmp_path, capsys):
    argv = ["schedule", "array_thesis", *args]
    if "--gantt" not in args:
        argv += ["--gantt", str(tmp_path / "g.png")]
    assert main(argv) == 2
    assert key in one_error_line(capsys)
    assert not any(tmp_path.iterdir())


def test_missing_config(capsys):
    assert main(["schedule", "no_such_arch.toml"]) == 2
    line = one_error_line(capsys)
    assert "CONFIG" in line and "no_such_arch.toml" in line
