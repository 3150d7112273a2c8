"""``archsim schedule``: the JSON it prints, the Gantt chart, and bad configs (exit 2, the key named)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from archsim.arch import timing_for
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
    assert main(["schedule", str(ARCH_DIR / f"{name}.toml"), "--samples", "40", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert KEYS <= set(d)
    assert d["processors"] == len(d["processor_names"]) >= 1
    assert set(d["processor_names"]) <= set(d["utilization"])
    assert all(0.0 <= u <= 1.0 for u in d["utilization"].values())
    assert d["latency_s"] > 0 and d["samples"] == 40
    Timing(**{**d["timing"], "lag_per_sample": tuple(d["timing"]["lag_per_sample"])})  # a valid Timing


def test_schedule_text_and_unit_override(capsys):
    assert main(["schedule", "array_thesis", "--samples", "10", "--unit-us", "40"]) == 0
    out = capsys.readouterr().out
    assert "deadline met      False" in out and "array.pe6" in out


def test_gantt_png(tmp_path, capsys):
    png = tmp_path / "g.png"
    assert main(["schedule", "pipeline_thesis", "--samples", "5", "--gantt", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_timing_for_api():
    tim, res = timing_for(str(ARCH_DIR / "pipeline_thesis.toml"), samples=10)
    assert isinstance(tim, Timing) and tim.lag_samples == 3
    assert res.to_dict()["lag_samples"] == 3
    assert list(res.trace.columns[:6]) == ["sample", "stage", "task", "step", "kind", "resource"]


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


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_configs_exit_2_naming_the_key(case, tmp_path, capsys):
    body, key = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(body)
    assert main(["schedule", str(path), "--samples", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("archsim: error: ")
    assert key in err and str(path) in err


@pytest.mark.parametrize("args,key", [(["--samples", "0"], "--samples"), (["--unit-us", "-3"], "--unit-us")])
def test_bad_arguments(args, key, capsys):
    assert main(["schedule", "array_thesis", *args]) == 2
    assert key in capsys.readouterr().err


def test_missing_config(capsys):
    assert main(["schedule", "no_such_arch.toml"]) == 2
    assert "CONFIG" in capsys.readouterr().err


def test_cli_exit_code_from_a_subprocess(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('arch = "array"\npes = 0\n')
    proc = subprocess.run([sys.executable, "-m", "archsim.cli", "schedule", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "pes" in proc.stderr and proc.stdout == ""
