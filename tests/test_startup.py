"""Start-up: ``archsim --help``, every command's ``--help`` and bad arguments import none of the heavy libraries.

Issue 12, item 3: the parsers come from the parameter table, which comes from
the plug-ins' declarations (:mod:`archsim.algorithms.shipped`); their compiled
code is named lazily, so answering ``--help`` or rejecting an argument must not
load numba, Pinocchio, Dask, pandas, matplotlib or SimPy.  Checked on
``sys.modules`` in a fresh interpreter (never on wall time).
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys

import pytest

from archsim.cli import COMMANDS

HEAVY = ("numba", "pinocchio", "dask", "distributed", "pandas", "matplotlib", "simpy", "pyarrow")

_PROBE = """
import json, sys
from archsim.cli import main
try:
    code = main(json.loads(sys.argv[1]))
except SystemExit as exc:
    code = exc.code
heavy = sorted({name.split(".")[0] for name in sys.modules} & set(json.loads(sys.argv[2])))
sys.stdout.write("\\n" + json.dumps({"code": code, "heavy": heavy}) + "\\n")
"""


def probe(argv: list[str]) -> dict:
    """Exit code of ``archsim ARGV`` in a fresh interpreter and the heavy modules it imported."""
    proc = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(HEAVY)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def command_names() -> list[str]:
    import importlib

    return [importlib.import_module(f"archsim.commands.{name}").NAME for name in COMMANDS]


def test_help_imports_no_heavy_library():
    r = probe(["--help"])
    assert r["code"] == 0
    assert r["heavy"] == []


@pytest.mark.parametrize("name", command_names())
def test_command_help_imports_no_heavy_library(name):
    r = probe([name, "--help"])
    assert r["code"] == 0
    assert r["heavy"] == [], name


@pytest.mark.parametrize("argv", [
    ["run", "--speed", "abc"],                       # a value the parameter table rejects
    ["run", "--set", "identifier.kalman.q_factr=1"],  # a key it does not have
    ["run", "--controller", "nope"],
    ["sweep", "--lag", "0:x"],
    ["compare", "--no-such-flag"],                    # argparse's own error
    ["schedule"],                                     # a missing positional
    ["schedule", "array_thesis", "--unit-us", "-1"],  # checked in the command's run()
    ["compare", "array_thesis", "--speeds", "x"],
])
def test_bad_argument_imports_no_heavy_library(argv):
    r = probe(argv)
    assert r["code"] == 2
    assert r["heavy"] == [], argv


def test_probe_sees_heavy_imports(tmp_path):
    """The probe can fail: a command that does its work imports what the work needs (Pinocchio here)."""
    r = probe(["export-urdf", str(tmp_path / "arm.urdf")])
    assert r["code"] == 0
    assert "pinocchio" in r["heavy"]


def test_lazy_reference():
    from archsim.contract import Lazy, resolve

    ref = Lazy("archsim.algorithms.regressor:n_params")
    assert ref(6) == 34
    assert resolve(ref) is resolve(Lazy("archsim.algorithms.regressor:n_params"))
    assert ref == Lazy("archsim.algorithms.regressor:n_params") and hash(ref) == hash(Lazy(ref.target))
    assert resolve(len) is len
    again = pickle.loads(pickle.dumps(ref))
    assert again == ref and again(6) == 34
    with pytest.raises(ValueError):
        Lazy("no_colon")
