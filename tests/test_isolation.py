"""The suite keeps to itself: every cache in the session's temporary folder (tests/conftest.py), inherited by subprocesses."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from archsim import cache
from archsim.des import cache as schedule_cache
from conftest import CACHE_VARS

USER_CACHE = Path.home() / ".cache"
ENV_READ = re.compile(r"""(?:environ\.get\(|environ\[|getenv\()\s*["']([A-Z_]+)["']""")
WHERE = ("import json; from archsim.cache import kernel_folder; from archsim.des.cache import cache_dir; "
         "print(json.dumps([str(kernel_folder()), str(cache_dir())]))")


def _outside_the_user_cache(path: Path, base: Path) -> None:
    assert path.resolve().is_relative_to(base.resolve()), (path, base)
    assert not path.resolve().is_relative_to(USER_CACHE.resolve()), path


def test_every_cache_is_in_the_session_folder(session_caches):
    _outside_the_user_cache(cache.kernel_folder(), session_caches)
    _outside_the_user_cache(schedule_cache.cache_dir(), session_caches)
    assert cache.kernel_folder() != schedule_cache.cache_dir()


def test_the_kalman_settings_are_stored_in_the_session_folder(session_caches):
    from archsim.algorithms import kalman_rule, settings_store
    from archsim.loop.config import LoopConfig
    from archsim.loop.run import context

    cfg = LoopConfig()
    ctx = context(cfg.robot, cfg.trajectory, None, cfg.timing.period_s)
    path = settings_store._stored_path(ctx, (ctx.key, 1.0, 5.0, 10.0, 0.002, 100.0), "kalman_settings", kalman_rule.__name__)
    _outside_the_user_cache(path, session_caches)


def test_a_subprocess_inherits_the_session_caches(session_caches):
    res = subprocess.run([sys.executable, "-c", WHERE], capture_output=True, text=True, check=True)
    kernels, schedules = map(Path, json.loads(res.stdout))
    assert kernels == cache.kernel_folder() and schedules == schedule_cache.cache_dir()
    _outside_the_user_cache(kernels, session_caches)


def test_a_test_of_cache_behaviour_gets_empty_folders_of_its_own(fresh_caches, session_caches):
    assert fresh_caches != session_caches
    _outside_the_user_cache(cache.kernel_folder(), fresh_caches)
    _outside_the_user_cache(schedule_cache.cache_dir(), fresh_caches)
    assert not any(p.is_file() for p in fresh_caches.rglob("*"))


def test_every_cache_variable_archsim_reads_is_redirected():
    """Every environment variable the package reads that names a folder is one of conftest.CACHE_VARS."""
    root = Path(cache.__file__).resolve().parents[1]
    read = set()
    for folder in ("archsim", "algorithms"):
        for p in (root / folder).rglob("*.py"):
            read |= set(ENV_READ.findall(p.read_text()))
    folders = {v for v in read if any(w in v for w in ("CACHE", "DIR", "HOME", "PATH"))}
    assert {"ARCHSIM_CACHE", "XDG_CACHE_HOME"} <= folders, read
    assert folders <= set(CACHE_VARS), folders - set(CACHE_VARS)
