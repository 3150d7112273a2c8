"""A plug-in from an installed package, through the ``archsim.plugins`` entry-point group alone.

The package (``epplug``: an identifier, its code named lazily as the shipped ones are) is written into a
folder with its ``dist-info``, as ``pip install`` leaves it, and put on ``PYTHONPATH``: nothing in archsim
or in the test names it.  It must run from ``archsim run --identifier NAME`` and in a sweep on Dask workers.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ARCHSIM = str(Path(sys.executable).parent / "archsim")

PACKAGE = {
    "epplug/__init__.py": '''
        """A normalised-gradient identifier, declared for archsim (its code in epplug.code, imported lazily)."""
        from archsim.contract import Identifier, Lazy, Param

        GRADIENT = Identifier(
            name="epgrad", summary="normalised gradient (an installed plug-in)",
            params=(Param("identifier.epgrad.mu", "float", 1e-3, "", "step size", "--epgrad-mu", low=0,
                          low_open=True, high=2),),
            failure="", setup=Lazy("epplug.code:setup"), step=Lazy("epplug.code:step"),
            theta=Lazy("epplug.code:theta"),
        )
        ''',
    "epplug/code.py": '''
        import numpy as np
        from numba import njit

        from archsim.contract import IdentifierSetup


        @njit(cache=True)
        def step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
            npar, nout = rows_prev.shape
            norm = 1.0
            for i in range(nout, npar):
                norm += psi[i] * psi[i]
            for j in range(nout):
                e = y[j]
                for i in range(npar):
                    e -= rows_lag[i, j] * psi[i]
                for i in range(npar):
                    rows_out[i, j] = rows_prev[i, j] + (consts[0] * psi[i] * e / norm if i >= nout else 0.0)
            return consts[0] * (norm - 1.0) / norm, True


        @njit(cache=True)
        def theta(rows, consts, out):
            out[:] = rows


        def setup(cfg, ctx, theta0, samples_per_step):
            return IdentifierSetup(rows0=theta0.copy(), cov0=np.zeros((1, 1, 1)),
                                   consts=np.array([cfg.get("identifier.epgrad.mu")]), work_size=1, q_trace=None)
        ''',
    "epplug-0.1.dist-info/METADATA": "Metadata-Version: 2.1\nName: epplug\nVersion: 0.1\n",
    "epplug-0.1.dist-info/entry_points.txt": "[archsim.plugins]\nepgrad = epplug:GRADIENT\n",
    "epplug-0.1.dist-info/RECORD": "",
}


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    site = tmp_path_factory.mktemp("site")
    for rel, text in PACKAGE.items():
        (site / rel).parent.mkdir(parents=True, exist_ok=True)
        (site / rel).write_text(textwrap.dedent(text).lstrip())
    env = {**os.environ, "PYTHONPATH": str(site) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "XDG_CACHE_HOME": str(tmp_path_factory.mktemp("cache"))}
    env.pop("ARCHSIM_CACHE", None)
    return site, env


def _archsim(env, *args, cwd):
    return subprocess.run([ARCHSIM, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=900)


def test_the_installed_identifier_runs_from_the_command_line(installed, tmp_path):
    _, env = installed
    done = _archsim(env, "run", "--identifier", "epgrad", "--epgrad-mu", "0.002", "--robot", "puma560",
                    "--trajectory", "puma560", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout)
    assert summary["identifier"] == "epgrad"
    assert summary["config"]["options"] == {"identifier.epgrad.mu": 0.002}
    listed = _archsim(env, "params", cwd=tmp_path)
    assert "identifier.epgrad.mu" in listed.stdout


def test_the_installed_identifier_runs_on_dask_workers(installed, tmp_path):
    _, env = installed
    done = _archsim(env, "sweep", "--identifier", "epgrad", "--robot", "puma560", "--trajectory", "puma560",
                    "--speed", "0.5,0.6", "--workers", "2", "--out", str(tmp_path / "out"), "--store",
                    str(tmp_path / "store"), "--no-plots", "--quiet", "--format", "csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    import pandas as pd

    table = pd.read_parquet(tmp_path / "out" / "table.parquet")
    assert table["identifier"].tolist() == ["epgrad", "epgrad"] and table["max_abs_error_rad"].notna().all()


def test_a_broken_entry_point_is_one_line_and_left_out(installed, tmp_path):
    site, env = installed
    broken = tmp_path / "broken"
    (broken / "bad-0.1.dist-info").mkdir(parents=True)
    (broken / "bad-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: bad\nVersion: 0.1\n")
    (broken / "bad-0.1.dist-info" / "entry_points.txt").write_text("[archsim.plugins]\nbad = no_such_module:X\n")
    env = {**env, "PYTHONPATH": str(broken) + os.pathsep + env["PYTHONPATH"]}
    done = _archsim(env, "params", cwd=tmp_path)
    assert done.returncode == 0
    assert "archsim: plug-in entry point bad = no_such_module:X left out: ModuleNotFoundError" in done.stderr
    assert "Traceback" not in done.stderr and "identifier.epgrad.mu" in done.stdout
