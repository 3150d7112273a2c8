"""Every cache of archsim: where the disk caches live, the code keys that decide when they go stale, the memos.

Disk.  One setting, ``ARCHSIM_CACHE``: the root folder (default
``$XDG_CACHE_HOME/archsim``, else ``~/.cache/archsim``), one subfolder per cache
(:func:`folder`): ``kernels/`` (the generated loop modules and numba's
compilations of them, :mod:`archsim.loop.build`), ``schedules/``
(:mod:`archsim.des.cache`), ``settings/`` (the identifiers' settings rules,
:mod:`archsim.algorithms.settings_store`), ``imports/`` (each module's import statements, by
the hash of its source: parsing is most of a code key's cost).  ``ARCHSIM_CACHE=off`` turns the disk
caches off; the kernels, which numba can only compile from a file, then go to a
temporary folder of the process (:func:`kernel_folder`).

Code keys.  :func:`code_key` is the SHA-256 of the source of the import closure of
the named modules within archsim (:func:`closure`): the modules they import,
anywhere in their source (in functions too), and so on, found by reading the
source with :mod:`ast` (nothing is imported; ``archsim.algorithms`` and
``archsim.workloads`` are the top-level folders ``algorithms/`` and
``workloads/``, found with :func:`importlib.util.find_spec`).  A cache keyed by
the closure of the code that computes its values goes stale exactly when that
code (or anything it calls) changes, and not when an unrelated module does; no
list of files is kept by hand.  :func:`function_key` keys a function by its code
object (for plug-ins defined outside archsim, in a script or a notebook).

Memos.  :func:`memo` is :func:`functools.lru_cache` that also registers the
cache, so :func:`clear_memos` empties every in-process memo at once (tests).

This module is a leaf: it imports the standard library only, so every layer can use it.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import json
import os
import sys
import tempfile
import types
from pathlib import Path
from typing import Callable

#: ``ARCHSIM_CACHE=off`` turns the disk caches off.
OFF = "off"
#: The installed names of archsim's source folders (pyproject.toml's package-dir).
PACKAGES = ("archsim", "archsim.algorithms", "archsim.workloads")

_CLEARERS: list[Callable[[], None]] = []


# --- memos -------------------------------------------------------------------------------------------


def memo(maxsize: int | None = 128):
    """:func:`functools.lru_cache` (``cache_clear``, ``__wrapped__`` as usual), cleared by :func:`clear_memos`."""
    def wrap(fn):
        cached = functools.lru_cache(maxsize=maxsize)(fn)
        _CLEARERS.append(cached.cache_clear)
        return cached
    return wrap


def on_clear(clear: Callable[[], None]) -> Callable[[], None]:
    """Register another in-process cache's ``clear`` with :func:`clear_memos`; returns it."""
    _CLEARERS.append(clear)
    return clear


def clear_memos() -> None:
    """Empty every registered in-process memo (the disk caches stay)."""
    for clear in _CLEARERS:
        clear()


# --- folders -----------------------------------------------------------------------------------------


def root() -> Path | None:
    """The cache root: ``$ARCHSIM_CACHE``, else ``$XDG_CACHE_HOME/archsim``, else ``~/.cache/archsim``;
    None when ``ARCHSIM_CACHE=off``."""
    env = os.environ.get("ARCHSIM_CACHE", "").strip()
    if env.lower() == OFF:
        return None
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "archsim"


def folder(name: str) -> Path | None:
    """The folder of one disk cache (``kernels``, ``schedules``, ``settings``); None when the caches are off."""
    base = root()
    return None if base is None else base / name


@functools.lru_cache(maxsize=1)  # not a memo: the folder must outlive clear_memos (its modules are imported)
def _private_kernels() -> Path:
    return Path(tempfile.mkdtemp(prefix="archsim-kernels-"))


def kernel_folder() -> Path:
    """Where the generated kernels are written: ``kernels/`` of the root, created; a temporary folder of
    this process when the caches are off or the root cannot be written (numba compiles from a file)."""
    path = folder("kernels")
    if path is not None:
        try:
            path.mkdir(parents=True, exist_ok=True)
            return path
        except OSError:  # a read-only home: compile privately (no cache across processes)
            pass
    return _private_kernels()


def write_atomic(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` whole (a temporary file, renamed: no reader sees half a file); a
    cache that cannot be written is no error (False)."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
        return True
    except OSError:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        return False


# --- the import graph ----------------------------------------------------------------------------------


def product_roots() -> dict[str, Path]:
    """Installed name -> folder of archsim's source trees (without importing them, but for ``archsim`` itself)."""
    roots = {}
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        roots[name] = Path(spec.submodule_search_locations[0]).resolve()
    return roots


def product_modules(roots: dict[str, Path]) -> dict[str, Path]:
    """Dotted module name -> source file, for every ``.py`` under the roots (a package is its ``__init__.py``)."""
    modules = {}
    for prefix, top in roots.items():
        for here, dirs, files in os.walk(top):  # symbolic links are not followed
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            rel = Path(here).relative_to(top).parts
            for name in sorted(files):
                if not name.endswith(".py"):
                    continue
                parts = rel if name == "__init__.py" else (*rel, name[:-3])
                modules[".".join((prefix, *parts))] = Path(here) / name
    return modules


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The product module ``import name`` loads last: the longest prefix of ``name`` that is one."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        candidate = ".".join(parts[:i])
        if candidate in modules:
            return candidate
    return None


def _from_base(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module a ``from X import ...`` reads from, relative imports resolved."""
    if not node.level:
        return node.module or ""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    package = package[: len(package) - (node.level - 1)]
    return ".".join(package + ([node.module] if node.module else []))


def _dynamic_import(node: ast.Call) -> str | None:
    """``importlib.import_module("a.b")`` or ``import_module(f"a.b.{x}")``: the literal name or prefix."""
    func = node.func
    name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None
    if name not in ("import_module", "__import__") or not node.args:
        return None
    arg = node.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return arg.value
    if isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
        return str(arg.values[0].value) + "*"
    return None


def import_statements(module: str, path: Path, source: bytes | None = None) -> list[tuple[str, str, int, bool]]:
    """The imports written in a module's source, unresolved: ``(kind, name, line, in a function)``, kind
    ``import`` (``name``: the dotted name), ``from`` (``base:name``, relative bases made absolute) or
    ``dynamic`` (``import_module``'s literal name, or its f-string's prefix and ``*``)."""
    source = path.read_bytes() if source is None else source
    tree = ast.parse(source, str(path))
    # Import statements are statements: only the statement tree is walked (a tenth of the nodes); the
    # expressions only in a file that names a dynamic import at all.
    dynamic = b"import_module" in source or b"__import__" in source
    found = []
    todo: list[tuple[ast.AST, bool]] = [(tree, False)]
    while todo:
        node, inside = todo.pop()
        if isinstance(node, ast.Import):
            found += [("import", alias.name, node.lineno, inside) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(module, path, node)
            found += [("from", f"{base}:{alias.name}", node.lineno, inside) for alias in node.names]
        elif isinstance(node, ast.Call):
            name = _dynamic_import(node)
            if name is not None:
                found.append(("dynamic", name, node.lineno, inside))
        inside = inside or isinstance(node, _FUNCTIONS)
        children = ast.iter_child_nodes(node) if dynamic else (c for b in _BLOCKS for c in getattr(node, b, ()))
        todo += [(c, inside) for c in children]
    return sorted(found, key=lambda f: (f[2], f))


def resolve_imports(module: str, statements, modules: dict[str, Path], body_only: bool = False) -> dict[str, int]:
    """Product modules the statements import -> first line.

    ``import a.b.c`` imports ``a.b.c``; ``from a.b import c`` imports ``a.b.c`` if that
    is a module, else ``a.b`` (``c`` is a name in it); ``import_module(f"a.b.{x}")``
    imports every module under ``a.b``.  ``body_only``: only those the module's body runs
    when imported, not those in its functions.
    """
    found: dict[str, int] = {}

    def add(target: str | None, line: int) -> None:
        if target is not None and target != module and target not in found:
            found[target] = line

    for kind, name, line, inside in statements:  # in line order
        if body_only and inside:
            continue
        if kind == "from":
            base, attr = name.rsplit(":", 1)
            sub = f"{base}.{attr}"
            add(sub if sub in modules else _resolve(base, modules), line)
        elif kind == "dynamic" and name.endswith("*"):
            for target in modules:
                if target.startswith(name[:-1]):
                    add(target, line)
        else:
            add(_resolve(name, modules), line)
    return found


def imports_of(module: str, path: Path, modules: dict[str, Path], body_only: bool = False) -> dict[str, int]:
    """Product modules ``module`` imports anywhere in its source (in functions too) -> first line
    (:func:`import_statements`, :func:`resolve_imports`)."""
    return resolve_imports(module, import_statements(module, path), modules, body_only)


_FUNCTIONS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)
_BLOCKS = ("body", "orelse", "finalbody", "handlers", "cases")


def import_graph(roots: dict[str, Path]) -> dict[str, dict[str, int]]:
    """Every product module -> the product modules it imports (-> first line)."""
    modules = product_modules(roots)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def _parents(module: str, modules: dict[str, Path]) -> list[str]:
    """The packages importing ``module`` runs first (``a`` and ``a.b`` for ``a.b.c``)."""
    parts = module.split(".")
    return [p for p in (".".join(parts[:i]) for i in range(1, len(parts))) if p in modules]


def closure_of(starts, modules: dict[str, Path], imports: Callable[[str, bool], dict[str, int]]) -> list[str]:
    """The modules reached from ``starts`` by imports, sorted.  A module's packages are in it, with what
    their bodies import: importing ``a.b`` runs ``a/__init__.py``, but not the functions in it (archsim's
    lazy public API, say, is a function of ``archsim/__init__.py`` that imports every layer)."""
    seen: dict[str, bool] = {}  # module -> reached as imported (True) or only as a package run first
    todo = [(m, True) for m in starts]
    while todo:
        name, whole = todo.pop()
        if seen.get(name, False) or (name in seen and not whole):
            continue
        seen[name] = whole
        todo += [(m, True) for m in imports(name, not whole)]
        todo += [(m, False) for m in _parents(name, modules)]
    return sorted(seen)


@functools.lru_cache(maxsize=1)  # the source tree of this process: not cleared with the memos
def _modules() -> dict[str, Path]:
    return product_modules(product_roots())


def modules() -> dict[str, Path]:
    """archsim's modules (dotted name -> source file), listed once per process."""
    return dict(_modules())


@functools.lru_cache(maxsize=None)
def _statements(module: str) -> list[tuple[str, str, int, bool]]:
    """:func:`import_statements` of an archsim module, kept in ``imports/`` of the root by the hash of the
    module's name and source (parsing is most of a code key's cost; reading a file is a tenth of it)."""
    path = _modules()[module]
    source = path.read_bytes()
    base = folder("imports")
    stored = None
    if base is not None:
        name = hashlib.sha256(module.encode() + b"\0" + source).hexdigest()[:32]
        stored = base / f"{name}.json"
        try:
            return [tuple(s) for s in json.loads(stored.read_text())]
        except (OSError, ValueError, TypeError):
            pass  # none yet, or unreadable: parsed again
    statements = import_statements(module, path, source)
    if stored is not None:
        write_atomic(stored, json.dumps(statements).encode())
    return statements


@functools.lru_cache(maxsize=None)
def _imports(module: str, body_only: bool = False) -> dict[str, int]:
    return resolve_imports(module, _statements(module), _modules(), body_only)


def closure(*modules: str) -> list[str]:
    """The import closure of the named archsim modules within archsim, sorted (read once per process)."""
    known = _modules()
    missing = [m for m in modules if m not in known]
    if missing:
        raise KeyError(f"not modules of archsim: {', '.join(missing)}")
    return closure_of(modules, known, _imports)


def digest(names, modules: dict[str, Path]) -> str:
    """SHA-256 of each named module's name and source bytes, in the order given."""
    h = hashlib.sha256()
    for name in names:
        h.update(name.encode() + b"\0" + modules[name].read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=None)
def code_key(*modules: str) -> str:
    """SHA-256 of the names and bytes of the modules of :func:`closure` (once per process)."""
    return digest(closure(*modules), _modules())


def module_key(name: str) -> str:
    """:func:`code_key` of a module of archsim; of another module, :func:`file_key` of its source file
    (found without importing it, but for its packages); else (a built-in, say) a hash of its name."""
    if name in _modules():
        return code_key(name)
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        spec = None
    origin = getattr(spec, "origin", None)
    if origin and origin.endswith(".py") and Path(origin).is_file():
        return file_key(origin)
    return hashlib.sha256(name.encode()).hexdigest()


def file_key(path: str | Path) -> str:
    """SHA-256 of a source file outside archsim (a script, a plug-in's module) and of the archsim code it imports."""
    path = Path(path)
    known = _modules()
    h = hashlib.sha256(path.read_bytes())
    for name, p in known.items():
        if p == path.resolve():  # a module of archsim after all
            return code_key(name)
    reached = sorted(imports_of("__file__", path, known))
    h.update(code_key(*reached).encode() if reached else b"")
    return h.hexdigest()


def _code_bytes(code: types.CodeType, h) -> None:
    """Hash the parts of a code object that decide what it does: its bytecode, names and constants,
    nested code objects recursively (not its file name or line numbers)."""
    h.update(code.co_code)
    h.update(repr(code.co_names).encode() + repr(code.co_varnames).encode())
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            _code_bytes(const, h)
        else:
            h.update(repr(const).encode())


def function_key(fn) -> str:
    """SHA-256 of a function's code (a numba dispatcher: of its ``py_func``) and of its module's code:
    :func:`code_key` for a module of archsim, :func:`file_key` for another file, nothing more when it
    has none (defined in a notebook or ``-c``)."""
    fn = getattr(fn, "py_func", fn)
    h = hashlib.sha256()
    code = getattr(fn, "__code__", None)
    if code is None:  # a callable object, not a function: its class's methods
        code = getattr(type(fn).__call__, "__code__", None)
        h.update(repr(type(fn)).encode())
    if code is not None:
        _code_bytes(code, h)
    module = getattr(fn, "__module__", None) or ""
    if module in _modules():
        h.update(code_key(module).encode())
    else:
        path = getattr(sys.modules.get(module), "__file__", None)
        if path and Path(path).is_file() and path.endswith(".py"):
            h.update(file_key(path).encode())
    return h.hexdigest()
