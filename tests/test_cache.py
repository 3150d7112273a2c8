"""One cache module (archsim/cache.py): the root and its folders, the code keys, the memos.

A code key is the hash of an import closure.  The closure is checked on small
trees written to ``tmp_path`` (imports in functions, relative imports, the
packages a module's import runs, the other root) and on the product: the store's
fingerprint covers the loop, the plug-ins' code and the plant, and not the CLI,
the commands, the reports or the studies.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from archsim import cache
from archsim.runner import codehash
from test_structure import _roots, _tree


def _key(roots, *starts):
    modules = cache.product_modules(roots)

    def imports(name, body_only):
        return cache.imports_of(name, modules[name], modules, body_only)

    names = cache.closure_of(starts, modules, imports)
    return names, cache.digest(names, modules)


TREE = {
    "prod/__init__.py": "def __getattr__(name):\n    from prod import edge\n",  # a lazy API: not run by imports
    "prod/core/__init__.py": "from .model import Model\n",
    "prod/core/model.py": "import numpy as np\nclass Model: pass\n",
    "prod/core/solve.py": "def solve():\n    from prod.alg import law\n",
    "prod/edge.py": "from prod.core.solve import solve\n",
    "prod/other.py": "x = 1\n",
    "alg/__init__.py": "",
    "alg/law.py": "from ..core import model\n",
}


def test_a_closure_follows_every_import_and_the_packages_run_first(tmp_path):
    _tree(tmp_path, TREE)
    names, _ = _key(_roots(tmp_path), "prod.core.solve")
    # solve's lazy import of the law, the law's relative import of model, the packages prod, prod.core (whose body
    # imports model) and prod.alg; not prod.edge (only a function of prod/__init__.py imports it), not prod.other.
    assert names == ["prod", "prod.alg", "prod.alg.law", "prod.core", "prod.core.model", "prod.core.solve"]
    names, _ = _key(_roots(tmp_path), "prod")  # imported itself: its functions' imports count
    assert "prod.edge" in names


def test_a_code_key_changes_with_its_closure_only(tmp_path):
    _tree(tmp_path, TREE)
    roots = _roots(tmp_path)
    _, before = _key(roots, "prod.core.solve")
    (tmp_path / "prod/other.py").write_text("x = 2\n")
    (tmp_path / "prod/edge.py").write_text("x = 2\n")
    assert _key(roots, "prod.core.solve")[1] == before
    (tmp_path / "alg/law.py").write_text("from ..core import model\nY = 3\n")
    assert _key(roots, "prod.core.solve")[1] != before


def test_the_store_fingerprint_covers_the_numerics_and_not_the_edge():
    names = {rel for rel, _ in codehash.code_files()}
    inside = {"archsim/loop/kernel.py", "archsim/loop/run.py", "archsim/loop/build.py", "algorithms/kalman.py",
              "algorithms/rls.py", "algorithms/rls_rule.py", "algorithms/actc.py", "archsim/des/simulation.py",
              "archsim/arch/pipeline.py", "archsim/dynamics/fastdyn.py", "archsim/dynamics/integrate.py",
              "archsim/runner/jobs.py", "workloads/robots/puma560.toml", "workloads/trajectories/thesis.toml"}
    assert inside <= names, inside - names
    edge = {n for n in names if n.startswith(("archsim/commands/", "archsim/report/", "workloads/architectures/",
                                               "workloads/experiments/", "workloads/spaces/"))}
    studies = {f"archsim/experiments/{m}.py" for m in ("sweep", "compare", "reproduce", "claims", "recommend",
                                                      "distributed", "gainsweep", "ensemble", "closed_loop")}
    assert not edge and not (names & (studies | {"archsim/cli.py", "archsim/api.py"})), edge | (names & studies)
    assert codehash.code_sha256() == codehash.code_sha256.__wrapped__()


def test_every_shipped_plug_in_module_is_in_the_fingerprint():
    from archsim.loop import registry

    modules = set(cache.closure(*codehash.ROW_MODULES, *codehash.plugin_modules()))
    for plugin in registry.identifiers() + registry.controllers():
        for field in ("setup", "step", "theta", "graph"):
            fn = getattr(plugin, field, None)
            if fn is not None and hasattr(fn, "module"):
                assert fn.module in modules, (plugin.name, field)


def test_the_root_and_off(tmp_path, monkeypatch):
    monkeypatch.delenv("ARCHSIM_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.root() == tmp_path / "xdg" / "archsim"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache.root() == Path.home() / ".cache" / "archsim"
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path / "mine"))
    assert [cache.folder(n) for n in ("kernels", "schedules")] == [tmp_path / "mine" / "kernels",
                                                                   tmp_path / "mine" / "schedules"]
    assert cache.kernel_folder() == tmp_path / "mine" / "kernels" and cache.kernel_folder().is_dir()
    monkeypatch.setenv("ARCHSIM_CACHE", "OFF")
    assert cache.root() is None and cache.folder("schedules") is None
    private = cache.kernel_folder()  # numba compiles from a file: a temporary folder of the process
    assert private.is_dir() and not private.is_relative_to(tmp_path) and cache.kernel_folder() == private


def test_memos_are_cleared_together():
    calls = []

    @cache.memo(maxsize=4)
    def twice(x):
        calls.append(x)
        return 2 * x

    assert twice(3) == twice(3) == 6 and calls == [3]
    cache.clear_memos()
    assert twice(3) == 6 and calls == [3, 3]


def test_a_function_key_follows_the_code_not_the_place():
    def f(x):
        return x + 1

    first = cache.function_key(f)

    def f(x):  # noqa: F811 - the same code again, on other lines
        return x + 1

    assert cache.function_key(f) == first

    def f(x):  # noqa: F811 - other code under the same name
        return x + 2

    assert cache.function_key(f) != first

    def g(x):
        def inner():
            return x * 3
        return inner

    def h(x):
        def inner():
            return x * 4
        return inner

    assert cache.function_key(g) != cache.function_key(h)  # a nested function's constants count


def test_module_keys(tmp_path):
    assert cache.module_key("archsim.loop.kernel") == cache.code_key("archsim.loop.kernel")
    script = tmp_path / "plugin.py"
    script.write_text("from archsim.contract import Lazy\n")
    key = cache.file_key(script)
    script.write_text("from archsim.contract import Lazy\nX = 1\n")
    assert cache.file_key(script) != key
    assert cache.module_key("math") == hashlib.sha256(b"math").hexdigest()  # built in: no file
    with pytest.raises(KeyError):
        cache.closure("archsim.no_such_module")


def test_the_parsed_imports_are_kept_on_disk_and_a_bad_file_is_parsed_again(fresh_caches):
    name = "archsim.loop.build"
    path = cache.modules()[name]
    parsed = cache.import_statements(name, path)
    cache._statements.cache_clear()
    assert cache._statements(name) == parsed
    stored = list((cache.root() / "imports").glob("*.json"))
    assert len(stored) == 1
    stored[0].write_text("{not json")
    cache._statements.cache_clear()
    assert cache._statements(name) == parsed
    cache._statements.cache_clear()
