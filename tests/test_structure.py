"""The product code's shape: no import cycle, no function over 12 parameters, no module over 500 lines.

The product is ``archsim/``, ``algorithms/`` and ``workloads/`` (installed as
``archsim.algorithms`` and ``archsim.workloads``).  The checks read the source
with :mod:`ast` and import nothing of it; the import graph is
:func:`archsim.cache.import_graph`, the one the caches' code keys follow
(:func:`archsim.cache.closure`).  Each checker is tested first on a small
module tree written into ``tmp_path`` that breaks its rule, so a checker that
cannot see a violation fails here too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from archsim.cache import import_graph, product_modules, product_roots

REPO = Path(__file__).resolve().parents[1]

#: Import name prefix -> folder of the repository it is installed from (pyproject.toml's package-dir).
PRODUCT = {"archsim": REPO / "archsim", "archsim.algorithms": REPO / "algorithms", "archsim.workloads": REPO / "workloads"}

MAX_PARAMETERS = 12
MAX_MODULE_LINES = 500


# --- the checkers (the import graph is archsim.cache's, the one the caches' code keys follow) --------


def import_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle ``[a, b, ..., a]`` through each strongly connected group of modules (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return [_cycle_in(group, graph) for group in sorted(groups)]


def _cycle_in(group: list[str], graph: dict[str, dict[str, int]]) -> list[str]:
    """A shortest cycle through the group's first module (breadth-first search inside the group)."""
    start, members = group[0], set(group)
    came_from: dict[str, str | None] = {start: None}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return path[::-1] + [start]
                if w in members and w not in came_from:
                    came_from[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start} in {group}")


def describe_cycle(cycle: list[str], graph: dict[str, dict[str, int]]) -> str:
    """``a (line 3) -> b (line 10) -> a``: each module with the line of its import of the next."""
    return " -> ".join([f"{a} (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:])] + [cycle[-1]])


def parameter_count(node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) -> int:
    """Parameters as written: positional-only, positional, keyword-only, and *args, **kwargs each one."""
    a = node.args
    return len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)


def too_many_parameters(roots: dict[str, Path], limit: int = MAX_PARAMETERS) -> list[str]:
    """``path:line name: N parameters`` of every function and lambda over ``limit``, in file and line order."""
    out = []
    for path in product_modules(roots).values():
        found = []
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                n = parameter_count(node)
                if n > limit:
                    label = "lambda" if isinstance(node, ast.Lambda) else node.name
                    found.append((node.lineno, f"{_rel(path)}:{node.lineno} {label}: {n} parameters"))
        out += [text for _, text in sorted(found)]
    return out


def too_long_modules(roots: dict[str, Path], limit: int = MAX_MODULE_LINES) -> list[str]:
    """``path: N lines`` of every module over ``limit`` lines."""
    out = []
    for path in product_modules(roots).values():
        lines = len(path.read_text().splitlines())
        if lines > limit:
            out.append(f"{_rel(path)}: {lines} lines")
    return out


def _rel(path: Path) -> str:
    try:
        return str(path.relative_to(REPO))
    except ValueError:
        return str(path)


# --- the checkers on small trees that break (or keep) each rule -------------------------------------


def _tree(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def _roots(tmp_path: Path) -> dict[str, Path]:
    return {"prod": tmp_path / "prod", "prod.alg": tmp_path / "alg"}


def test_a_layered_tree_has_no_cycle(tmp_path):
    _tree(tmp_path, {
        "prod/__init__.py": "",
        "prod/core/__init__.py": "from prod.core.model import Model\nfrom .solve import solve\n",
        "prod/core/model.py": "import numpy as np\nfrom prod.core import solve as _solve_module\n",
        "prod/core/solve.py": "import os.path\n",
        "prod/edge.py": "def f():\n    from prod.core import Model\n    import prod.alg.law\n",
        "alg/__init__.py": "",
        "alg/law.py": "from prod.core.solve import solve\n",
    })
    graph = import_graph(_roots(tmp_path))
    assert set(graph) == {"prod", "prod.core", "prod.core.model", "prod.core.solve", "prod.edge", "prod.alg",
                          "prod.alg.law"}
    assert graph["prod.core"] == {"prod.core.model": 1, "prod.core.solve": 2}
    assert graph["prod.core.model"] == {"prod.core.solve": 2}  # `from package import submodule`: the submodule
    assert graph["prod.edge"] == {"prod.core": 2, "prod.alg.law": 3}  # lazy imports count
    assert graph["prod.alg.law"] == {"prod.core.solve": 1}
    assert import_cycles(graph) == []


@pytest.mark.parametrize("files, cycle", [
    # a lazy import inside a function closes the cycle
    ({"prod/__init__.py": "", "prod/a.py": "from prod.b import g\n",
      "prod/b.py": "def g():\n    from prod.a import f\n"}, ["prod.a", "prod.b", "prod.a"]),
    # relative imports, two levels
    ({"prod/__init__.py": "", "prod/x/__init__.py": "", "prod/x/a.py": "from ..y import b\n",
      "prod/y/__init__.py": "", "prod/y/b.py": "from ..x.a import thing\n"}, ["prod.x.a", "prod.y.b", "prod.x.a"]),
    # `from package import submodule` is an import of the submodule
    ({"prod/__init__.py": "", "prod/a.py": "from prod import b\n", "prod/b.py": "import prod.a\n"},
     ["prod.a", "prod.b", "prod.a"]),
    # across the two roots: prod.alg.* is the alg/ folder
    ({"prod/__init__.py": "", "prod/run.py": "def go():\n    import prod.alg.law\n",
      "alg/__init__.py": "", "alg/law.py": "from prod.run import go\n"}, ["prod.alg.law", "prod.run", "prod.alg.law"]),
    # a package's __init__ is the package: importing `prod.p` imports prod/p/__init__.py
    ({"prod/__init__.py": "", "prod/p/__init__.py": "from prod.q import z\n", "prod/q.py": "import prod.p\n"},
     ["prod.p", "prod.q", "prod.p"]),
    # three modules, and a dynamic import_module with a literal prefix
    ({"prod/__init__.py": "", "prod/cli.py": "import importlib\nm = importlib.import_module(f'prod.cmd.{1}')\n",
      "prod/cmd/__init__.py": "", "prod/cmd/run.py": "from prod.util import u\n", "prod/util.py": "from prod import cli\n"},
     ["prod.cli", "prod.cmd.run", "prod.util", "prod.cli"]),
])
def test_the_cycle_check_finds_a_cycle(tmp_path, files, cycle):
    _tree(tmp_path, files)
    graph = import_graph(_roots(tmp_path))
    assert import_cycles(graph) == [cycle]


def test_parameter_and_length_checks_flag_what_breaks_the_rule(tmp_path):
    twelve = ", ".join(f"a{i}" for i in range(12))
    _tree(tmp_path, {
        "prod/__init__.py": "",
        "prod/ok.py": f"def f({twelve}):\n    pass\n\n\ng = lambda {twelve}: 0\n" + "x = 1\n" * (MAX_MODULE_LINES - 5),
        "prod/bad.py": (f"def f({twelve}, extra):\n    pass\n\n\n"
                        f"class C:\n    def m(self, {', '.join(f'a{i}' for i in range(11))}, *, k):\n        pass\n\n\n"
                        "def star(a, b, c, d, e, f, g, h, i, j, k, *args, **kwargs):\n    pass\n\n\n"
                        "def pos(a, b, c, d, e, f, /, g, h, i, j, k, l, m):\n    pass\n\n\n"
                        f"h = lambda {twelve}, z: 0\n"
                        "async def co(" + ", ".join(f"b{i}" for i in range(13)) + "):\n    pass\n"),
        "alg/long.py": "x = 1\n" * (MAX_MODULE_LINES + 1),
    })
    roots = _roots(tmp_path)
    assert [o.split(" ", 1)[1] for o in too_many_parameters(roots)] == [
        "f: 13 parameters", "m: 13 parameters", "star: 13 parameters", "pos: 13 parameters", "lambda: 13 parameters",
        "co: 13 parameters"]
    assert too_long_modules(roots) == [f"{tmp_path / 'alg' / 'long.py'}: {MAX_MODULE_LINES + 1} lines"]
    assert len((tmp_path / "prod/ok.py").read_text().splitlines()) == MAX_MODULE_LINES  # at the limit: fine


# --- the product ------------------------------------------------------------------------------------


def test_the_installed_folders_are_the_repository_s():
    assert product_roots() == {name: path.resolve() for name, path in PRODUCT.items()}


def test_the_product_modules_are_found():
    modules = product_modules(PRODUCT)
    assert {"archsim", "archsim.cli", "archsim.loop.run", "archsim.arch", "archsim.algorithms.rls",
            "archsim.workloads"} <= set(modules)
    assert modules["archsim.algorithms.rls"] == REPO / "algorithms" / "rls.py"
    assert not any(".algorithms." in m and not m.startswith("archsim.algorithms.") for m in modules)


def test_no_import_cycle_in_the_product():
    graph = import_graph(PRODUCT)
    cycles = [describe_cycle(c, graph) for c in import_cycles(graph)]
    assert not cycles, "import cycles (each through one group of modules):\n" + "\n".join(cycles)


def test_no_function_over_12_parameters():
    offenders = too_many_parameters(PRODUCT)
    assert not offenders, f"functions over {MAX_PARAMETERS} parameters:\n" + "\n".join(offenders)


def test_no_module_over_500_lines():
    offenders = too_long_modules(PRODUCT)
    assert not offenders, f"modules over {MAX_MODULE_LINES} lines:\n" + "\n".join(offenders)
