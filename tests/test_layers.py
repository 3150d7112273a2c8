"""The packages' layers (docs/layout.md, "Layers"): each imports only the layers below it.

The order is the data flow's.  An exception would be listed in :data:`KNOWN` with what would end it (the
list is empty); the test fails on any other upward import and on a listed one that is gone (so the list
only shrinks).  The checker is tried first on a small tree built to break it.
"""

from __future__ import annotations

import collections
from pathlib import Path

from test_structure import PRODUCT, _roots, _tree, import_graph

#: Lowest first: a package may import the packages before it.  ``archsim`` is the package's
#: ``__init__`` (the lazy public API); top-level modules are their own layers.
LAYERS = ("version", "errors", "cache", "contract", "suggest", "schema", "workloads", "dynamics", "algorithms", "loop", "des", "arch",
          "report", "runner", "experiments", "commands", "cli", "api", "archsim")

#: Upward imports allowed for now, each with what would end it: none is left.
KNOWN: dict[tuple[str, str], str] = {}


def layer_of(module: str, root: str = "archsim") -> str:
    parts = module.split(".")
    return root if len(parts) == 1 else parts[1]


def upward_imports(graph: dict[str, dict[str, int]], layers: tuple[str, ...], root: str = "archsim") -> dict:
    """``{(from layer, to layer): [module -> module, ...]}`` of every import of a layer not below the importer."""
    rank = {name: i for i, name in enumerate(layers)}
    found = collections.defaultdict(list)
    for a, targets in graph.items():
        for b in targets:
            la, lb = layer_of(a, root), layer_of(b, root)
            if la != lb and rank[lb] >= rank[la]:
                found[(la, lb)].append(f"{a} -> {b}")
    return dict(found)


def test_every_layer_is_named():
    graph = import_graph(PRODUCT)
    assert {layer_of(m) for m in graph} <= set(LAYERS)


def test_the_checker_finds_an_upward_import(tmp_path):
    _tree(tmp_path, {"prod/__init__.py": "", "prod/low.py": "def f():\n    from prod.high import g\n",
                     "prod/high.py": "from prod.low import f\n"})
    graph = import_graph(_roots(tmp_path))
    assert upward_imports(graph, ("low", "high", "prod"), "prod") == {("low", "high"): ["prod.low -> prod.high"]}
    assert upward_imports(graph, ("high", "low", "prod"), "prod") == {("high", "low"): ["prod.high -> prod.low"]}


def test_the_layers_hold_but_for_the_known():
    found = upward_imports(import_graph(PRODUCT), LAYERS)
    new = {k: v for k, v in found.items() if k not in KNOWN}
    assert not new, "imports against the layers (docs/layout.md):\n" + "\n".join(
        f"{a} -> {b}: " + ", ".join(v[:3]) for (a, b), v in new.items())
    gone = set(KNOWN) - set(found)
    assert not gone, f"fixed, so take them off KNOWN: {sorted(gone)}"


def test_the_layers_are_the_documented_ones():
    text = (Path(__file__).resolve().parents[1] / "docs" / "layout.md").read_text()
    assert " < ".join(f"`{name}`" for name in LAYERS) in text
