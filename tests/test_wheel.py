"""The wheel, installed outside the repository: it holds every module and workload file, and runs.

The wheel is built from a copy of the tracked sources (pyproject.toml, README.md,
archsim/, algorithms/, workloads/) with this environment's setuptools
(``pip wheel --no-deps --no-build-isolation``: nothing downloaded), so the
build cannot see anything else of the checkout.  It is installed with
``--no-deps`` into a fresh venv whose one ``.pth`` file puts this environment's
site-packages (the dependencies: numpy, numba, Pinocchio ...) on its path, and
copies their ``.pth`` hooks (Pinocchio's ``cmeel``), all but archsim's own
editable hook, which points into the checkout.  That is fast (no download, no
reinstall of ~1 GB of dependencies) and honest: archsim itself can only come
from the wheel, which each command checks (``archsim.__file__`` under the new
venv, no path of the checkout on ``sys.path``), and every command runs in a
folder outside the repository.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: What the wheel is built from (the tracked sources a user's ``pip install .`` reads).
SOURCES = ("pyproject.toml", "README.md", "archsim", "algorithms", "workloads")
#: The folders of the repository and where they land in the wheel.
INSTALLED_AS = {"archsim": "archsim", "algorithms": "archsim/algorithms", "workloads": "archsim/workloads"}


def _repo_files() -> set[str]:
    """Every module and workload file of the checkout, named as the wheel must name it."""
    out = set()
    for folder, target in INSTALLED_AS.items():
        for p in (ROOT / folder).rglob("*"):
            if p.suffix in (".py", ".toml") and "__pycache__" not in p.parts:
                out.add(f"{target}/{p.relative_to(ROOT / folder).as_posix()}")
    return out


def _deps_pth(site: Path) -> str:
    """A ``.pth`` that adds ``site`` (this environment's dependencies) and runs its hooks but archsim's."""
    lines = [str(site)]
    for pth in sorted(site.glob("*.pth")):
        if "archsim" in pth.name:  # the editable install's finder: it maps archsim to the checkout
            continue
        for line in pth.read_text().splitlines():
            if line.startswith(("import ", "import\t")):
                lines.append(line)
            elif line.strip() and not line.startswith("#"):
                lines.append(str((site / line.strip()).resolve()))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv, wheel path, work folder outside the repository)."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    for name in SOURCES:
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(p, src / name)
    dist = base / "dist"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                            "-w", str(dist), str(src)], capture_output=True, text=True)
    assert build.returncode == 0, build.stdout + build.stderr
    assert "Warning" not in build.stdout + build.stderr, build.stdout + build.stderr  # no setuptools warnings
    wheel = next(dist.glob("archsim-*.whl"))

    venv = base / "venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", "--without-pip", str(venv)],
                   check=True)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "_archsim_test_deps.pth").write_text(_deps_pth(Path(sysconfig.get_paths()["purelib"])))
    inst = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index",
                           "--quiet", str(wheel)], capture_output=True, text=True)
    assert inst.returncode == 0, inst.stdout + inst.stderr
    work = base / "work"
    work.mkdir()
    return venv, wheel, work


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    return env | {"PYTHONSAFEPATH": "1"}  # nothing from the current folder either


def _archsim(installed, *args: str) -> subprocess.CompletedProcess:
    venv, _, work = installed
    return subprocess.run([str(venv / "bin" / "archsim"), *args], capture_output=True, text=True, cwd=work,
                          env=_env(), timeout=300)


def test_the_wheel_holds_every_module_and_every_workload_file(installed):
    _, wheel, _ = installed
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    want = _repo_files()
    assert want - names == set(), sorted(want - names)
    assert len([n for n in names if n.startswith("archsim/workloads/") and n.endswith(".toml")]) >= 16
    assert not any(n.startswith(("algorithms/", "workloads/", "tests/")) for n in names)  # all inside archsim


def test_the_installed_archsim_comes_from_the_wheel_not_the_checkout(installed):
    venv, _, work = installed
    code = "import archsim, archsim.workloads, sys, json; print(json.dumps([archsim.__file__, " \
           "archsim.workloads.__file__, sys.path]))"
    res = subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, cwd=work,
                         env=_env())
    assert res.returncode == 0, res.stderr
    module, workloads, path = json.loads(res.stdout)
    assert Path(module).is_relative_to(venv) and Path(workloads).is_relative_to(venv), (module, workloads)
    deps = Path(sys.prefix).resolve()  # this environment, which may live in the checkout (.venv)
    assert not any(p and Path(p).resolve().is_relative_to(ROOT) and not Path(p).resolve().is_relative_to(deps)
                   for p in path), path


def test_the_installed_check_validates_the_shipped_workload_files(installed):
    venv, _, _ = installed
    files = sorted(str(p) for p in venv.rglob("archsim/workloads/*/*.toml"))
    assert len(files) >= 16
    res = _archsim(installed, "check", *files)
    assert res.returncode == 0, res.stderr
    oks = [x for x in res.stdout.splitlines() if x.startswith("ok ")]
    assert len(oks) == len(files), res.stdout


def test_the_installed_run_and_compare_work_outside_the_repository(installed):
    _, _, work = installed
    run = _archsim(installed, "run", "--json")
    assert run.returncode == 0, run.stderr
    record = json.loads(run.stdout)
    assert record["verdict"] == "tracks" and record["failure"] is None and record["archsim_version"], record
    assert 0 < max(record["rms_error_rad"]) < 0.05, record
    cmp_ = _archsim(installed, "compare", "array_thesis", "--speeds", "1.25", "--format", "csv", "--out", "cmp")
    assert cmp_.returncode == 0, cmp_.stderr
    lines = cmp_.stdout.strip().splitlines()
    assert len(lines) == 2 and "array_thesis" in lines[1], cmp_.stdout
    assert (work / "cmp" / "compare.csv").exists()
    assert not (ROOT / "cmp").exists()
