"""Identifier settings cached in the process and on disk, under a hash of what they are computed from.

The settings rules (:func:`archsim.algorithms.kalman_rule.kalman_settings`, the thesis RLS's
:mod:`archsim.algorithms.rls_rule`) run a nominal closed loop along the path (about 80 ms); a
new process (a command, a Dask worker) reads their result from the ``settings/`` folder of the
cache root (:mod:`archsim.cache`; none with ``ARCHSIM_CACHE=off``) instead.  The key hashes the
robot, the commanded path, the arguments and the code that computes them: the import closure
of the rule's module and of the loop that runs the nominal closed loop with its computed-torque law
(:data:`NOMINAL_RUN`; :func:`archsim.cache.code_key`).
"""

from __future__ import annotations

import hashlib
import io
import pickle
import zipfile
from pathlib import Path

import numpy as np

from archsim import cache


def cached(memo: dict, ctx, key: tuple, compute, folder: str, cls, fields: tuple[str, ...], rule: str):
    """``compute()``'s settings for ``key``: from ``memo`` (this process), else the disk
    (:func:`_stored_path`), else computed and stored in both.  ``rule``: the module that computes them."""
    if key in memo:
        return memo[key]
    path = _stored_path(ctx, key, folder, rule)
    settings = _read_stored(path, cls, fields) if path is not None else None
    if settings is None:
        settings = compute()
        if path is not None:
            _store(path, settings, fields)
    if len(memo) >= 64:
        memo.pop(next(iter(memo)))
    memo[key] = settings
    return settings


#: The code of the nominal closed loop a rule reaches through its ``ctx`` (:meth:`archsim.loop.run.Context.nominal_run`):
#: the loop and the computed-torque law it runs (named lazily by the declarations, so not in the loop's closure).
NOMINAL_RUN = ("archsim.loop.run", "archsim.algorithms.baselines")


def _stored_path(ctx, key, folder: str, rule: str) -> Path | None:
    """Where the settings of ``key`` are stored: a hash of the inputs and of the code that computes them
    (the closure of the module ``rule``), in ``folder`` of the settings cache; None when the caches are off."""
    base = cache.folder("settings")
    if base is None:
        return None
    h = hashlib.sha256(repr(key[1:]).encode() + repr(ctx.key).encode())
    try:
        h.update(pickle.dumps(ctx.spec, protocol=4))
    except Exception:  # noqa: BLE001 - an unpicklable spec: its repr
        h.update(repr(ctx.spec).encode())
    for a in (ctx.t_s, ctx.q_des, ctx.qd_des, ctx.qdd_des):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(cache.code_key(rule, *NOMINAL_RUN).encode())
    return base / folder / f"{h.hexdigest()[:24]}.npz"


def _read_stored(path: Path, cls, fields: tuple[str, ...]):
    """The ``cls`` stored at ``path`` (its ``fields``), or None."""
    try:
        with np.load(path) as z:
            return cls(*(z[f].copy() for f in fields))
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):  # none yet, or unreadable: computed again
        return None


def _store(path: Path, settings, fields: tuple[str, ...]) -> None:
    """Written whole and renamed (:func:`archsim.cache.write_atomic`); a folder that cannot be written: not stored."""
    buffer = io.BytesIO()
    np.savez(buffer, **{f: getattr(settings, f) for f in fields})
    cache.write_atomic(path, buffer.getvalue())
