"""Shared test helpers: every cache in a temporary folder; which matplotlib figure a PNG on disk came from.

No test reads or writes the user's caches (``~/.cache/archsim``: the compiled
kernels, the identifiers' settings, the schedules; :mod:`archsim.cache`).  Before
collection, :func:`pytest_configure` points ``ARCHSIM_CACHE`` (the root of them
all) and ``XDG_CACHE_HOME`` (its default, and that of any other tool's cache)
at one temporary folder for the session, in ``os.environ``, so the
subprocesses of the tests (commands, Dask workers, the fault server) inherit
it; the autouse fixture :func:`session_caches` sets them again for every test,
so a test that changed them cannot hand its change on.  The session shares one
folder because the compiled kernel costs about 35 s of CPU to build; a test of
cache behaviour takes :func:`fresh_caches`, an empty root of its own (with the
in-process memos emptied, :func:`archsim.cache.clear_memos`, so nothing is served
from them either).

A plot test that only checks that a file exists passes for an empty or a wrong
picture.  :func:`recording_figures` records every figure saved while it is
active, keyed by the bytes of the file written (so it does not matter whether
the writer saves to a temporary name and renames it); ``figures.png(path)``
checks that ``path`` is a PNG of that figure's pixel size and hands the figure
back, so the test can compare the drawn data with the table it came from.
"""


from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import struct
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings as _hypothesis_settings

# Every property test is derandomized and replays no stored examples: the same examples on every run,
# so a test that asserts what its examples covered cannot pass on one run and fail on the next.
_hypothesis_settings.register_profile("archsim", database=None, derandomize=True)
_hypothesis_settings.load_profile("archsim")

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: The environment variables that decide where archsim caches, and their folder under the session's.
CACHE_VARS = {"XDG_CACHE_HOME": "xdg", "ARCHSIM_CACHE": "xdg/archsim"}
_SESSION_CACHE: list[Path] = []


def cache_env(base: Path) -> dict[str, str]:
    """The cache variables pointing into ``base``."""
    return {var: str(base / sub) for var, sub in CACHE_VARS.items()}


def pytest_configure(config):
    base = Path(tempfile.mkdtemp(prefix="archsim-test-cache-"))
    _SESSION_CACHE.append(base)
    os.environ.update(cache_env(base))


def pytest_unconfigure(config):
    for base in _SESSION_CACHE:
        shutil.rmtree(base, ignore_errors=True)


@pytest.fixture(autouse=True)
def session_caches(monkeypatch) -> Path:
    """The session's cache folder, set (again) for this test; see the module docstring."""
    base = _SESSION_CACHE[0]
    for var, value in cache_env(base).items():
        monkeypatch.setenv(var, value)
    return base


@pytest.fixture
def fresh_caches(monkeypatch, tmp_path) -> Path:
    """An empty cache root of this test's own (for tests of cache behaviour), the in-process memos emptied
    before and after; the root is ``fresh_caches / "xdg" / "archsim"``."""
    from archsim import cache

    base = tmp_path / "caches"
    for var, value in cache_env(base).items():
        monkeypatch.setenv(var, value)
    cache.clear_memos()
    yield base
    cache.clear_memos()


class SavedFigures:
    """The figures saved while recording, by the SHA-256 of the file each wrote."""

    def __init__(self) -> None:
        self._by_digest: dict[str, tuple[object, float]] = {}

    def record(self, fig, path, dpi: float) -> None:
        self._by_digest[hashlib.sha256(Path(path).read_bytes()).hexdigest()] = (fig, dpi)

    def png(self, path: str | Path, min_bytes: int = 10_000):
        """Assert ``path`` is a PNG of at least ``min_bytes`` drawn from a recorded figure; return the figure."""
        data = Path(path).read_bytes()
        assert data[:8] == PNG_SIGNATURE, f"{path} is not a PNG"
        assert len(data) >= min_bytes, f"{path}: {len(data)} bytes, a blank picture?"
        found = self._by_digest.get(hashlib.sha256(data).hexdigest())
        assert found is not None, f"{path} was not written by a figure saved during the test"
        fig, dpi = found
        width_px, height_px = struct.unpack(">II", data[16:24])  # the IHDR chunk follows the signature
        want = [round(x * dpi) for x in fig.get_size_inches()]
        assert [width_px, height_px] == want, (path, (width_px, height_px), want)
        return fig


@contextlib.contextmanager
def recording_figures():
    """Record every ``Figure.savefig`` to a file path while the block runs."""
    from matplotlib.figure import Figure

    saved = SavedFigures()
    original = Figure.savefig

    def savefig(fig, fname, *args, **kwargs):
        out = original(fig, fname, *args, **kwargs)
        dpi = kwargs.get("dpi")
        if isinstance(fname, (str, Path)):
            saved.record(fig, fname, dpi if isinstance(dpi, (int, float)) else fig.dpi)
        return out

    Figure.savefig = savefig
    try:
        yield saved
    finally:
        Figure.savefig = original


@pytest.fixture(scope="session")
def figure_recorder():
    """:func:`recording_figures`, for fixtures wider than one test."""
    return recording_figures


@pytest.fixture
def figures():
    """The figures saved during this test (:class:`SavedFigures`)."""
    with recording_figures() as saved:
        yield saved
