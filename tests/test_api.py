"""The public Python API (``import archsim``, archsim/api.py, docs/python.md) and the examples that use it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import archsim
from archsim.cli import main
from archsim.errors import ConfigError
from archsim.loop.config import LoopConfig
from archsim.report.tables import flat

ROOT = Path(__file__).resolve().parents[1]
#: Columns that differ between two computations of the same run: its wall time.
UNSTABLE = ("wall_s",)


def test_the_names_are_there_and_load_nothing_heavy_on_import():
    for name in archsim.__all__:
        assert getattr(archsim, name) is not None, name
    with pytest.raises(AttributeError):
        archsim.no_such_function  # noqa: B018
    code = "import sys, archsim; print(sorted(m for m in ('numba', 'pinocchio', 'pandas') if m in sys.modules))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"


def test_keywords_name_parameters_by_field_flag_or_key():
    cfg = archsim.config(noise_rad=1e-3, lag=2, q_factor=10, law_guard_factor=0)
    want = LoopConfig().with_values({"plant.noise_rad": 1e-3, "timing.lag_samples": 2,
                                     "identifier.kalman.q_factor": 10, "law.guard_factor": 0})
    assert cfg == want
    assert archsim.config(values={"timing.lag_samples": 2}).timing.lag_samples == 2
    with pytest.raises(ConfigError, match="bogus"):
        archsim.config(bogus=1)
    with pytest.raises(ConfigError, match="--speed"):
        archsim.config(speed_m_s=-1)


def test_a_run_is_the_row_the_command_line_stores(tmp_path):
    run = archsim.simulate(speed_m_s=1.25, lag=2)
    assert run.summary["lag_samples"] == 2 and run.result.q_rad.shape[1] == 6
    row = run.to_pandas()
    assert main(["sweep", "--speed", "1.25", "--lag", "2", "--out", str(tmp_path / "out"), "--store",
                 str(tmp_path / "store"), "--workers", "0", "--no-plots", "--quiet"]) == 0
    cli = pd.read_parquet(tmp_path / "out" / "table.parquet")
    mine = flat(row)   # what the command line's CSV and Parquet hold of a table
    assert len(mine) == len(cli) == 1
    assert set(mine.columns) == set(cli.columns)
    shared = [c for c in cli.columns if c not in UNSTABLE]
    pd.testing.assert_frame_equal(mine[shared].reset_index(drop=True), cli[shared].reset_index(drop=True),
                                  check_dtype=False)
    png = run.plot(tmp_path / "e.png")
    assert png.stat().st_size > 0


def test_a_run_on_an_architecture_and_its_schedule():
    sched = archsim.schedule("array_shared", samples=24)
    assert sched.timing.control_delay_s > 0
    jobs = sched.to_pandas()
    assert {"stage", "sample", "finish_s"} <= set(jobs.columns) and len(jobs)
    run = archsim.simulate(speed_m_s=1.25, arch="array_shared", samples=24)
    assert run.config.timing.lag_samples == sched.timing.lag_samples
    assert run.config.timing.control_delay_s == sched.timing.control_delay_s
    assert run.to_pandas()["architecture"].iloc[0] == "array_shared"  # the tables' name for the file's


def test_compare_and_sweep_are_the_commands_tables(tmp_path):
    table = archsim.compare(["array_shared"], speeds=[1.25], store=tmp_path / "store")
    df = table.to_pandas()
    assert df["config"].tolist() == ["array_shared"] and df["verdict"].iloc[0] == "tracks"
    swept = archsim.sweep({"lag": [0, 1]}, speed_m_s=2.5, store=tmp_path / "store").to_pandas()
    assert swept["lag_samples"].tolist() == [0, 1]
    one = archsim.simulate(speed_m_s=2.5, lag=1).to_pandas()
    np.testing.assert_array_equal(swept["max_abs_error_rad"].iloc[1], one["max_abs_error_rad"].iloc[0])


def test_reproduce_names_its_targets(tmp_path):
    with pytest.raises(ConfigError, match="target"):
        archsim.reproduce(tmp_path / "out", target="chapter4")
    assert not (tmp_path / "out").exists()


def test_register_takes_plug_ins_only():
    with pytest.raises(ConfigError, match="Identifier or Controller"):
        archsim.register(object())


@pytest.mark.parametrize("example", sorted((ROOT / "examples").glob("*.py")), ids=lambda p: p.name)
def test_every_example_runs(example, tmp_path):
    done = subprocess.run([sys.executable, str(example), str(tmp_path / "out")], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert any((tmp_path / "out").iterdir())


def test_the_loop_runs_as_plain_python_with_the_same_bits(tmp_path):
    """numba's own switch, ``NUMBA_DISABLE_JIT=1``, runs every kernel as the Python it is written in (for a
    debugger or print statements; docs/python.md): the run is the compiled one, bit for bit."""
    import os

    code = ("import archsim, hashlib, numpy as np; r = archsim.simulate(speed_m_s=1.25, noise_rad=1e-4, lag=3); "
            "print(float(r.summary['max_abs_error_rad']).hex(), hashlib.sha256(np.ascontiguousarray(r.result.q_rad)"
            ".tobytes()).hexdigest())")
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "XDG_CACHE_HOME": str(tmp_path)}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    r = archsim.simulate(speed_m_s=1.25, noise_rad=1e-4, lag=3)
    import hashlib

    want = f"{float(r.summary['max_abs_error_rad']).hex()} " \
           f"{hashlib.sha256(np.ascontiguousarray(r.result.q_rad).tobytes()).hexdigest()}"
    assert done.stdout.strip() == want


def test_recommend_gives_its_choice_and_table(tmp_path):
    space = tmp_path / "one.toml"
    space.write_text('name = "one"\n[[family]]\narch = "array"\npes = 6\ncontroller_theta = "fresh"\n'
                     'unit_us = 6.25\nalgorithm = ["actc/kalman"]\n')
    found = archsim.recommend([1.25], space=str(space), store=tmp_path / "store")
    (choice,) = found.choices
    assert choice["found"] and choice["best"]["config"] == "array_pes6_fresh_6.25us_actc-kalman-compensated"
    table = found.to_pandas()
    assert table["config"].tolist() == [choice["best"]["config"]] and table["verdict"].iloc[0] == "tracks"
