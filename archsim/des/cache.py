"""Schedules cached by content: a sweep over speeds (or a second ``compare``) schedules each architecture once.

A schedule is a pure function of the compiled :class:`~archsim.des.plan.Plan`
(its resources and every task: what the architecture config and the
algorithm's task graphs make of each other), the simulation's settings
(samples, overrun policy, jitter, seed) and the DES code.  The key is a
SHA-256 of the three (:func:`schedule_key`); the cached value is the
:class:`~archsim.des.records.RawSchedule`, which
:meth:`~archsim.des.result.ScheduleResult.from_raw` turns into a result with
the caller's own config record.  Two levels: a memo in the process (emptied by
:func:`archsim.cache.clear_memos` too), and files ``<key>.pkl`` in :func:`cache_dir`
(``schedules/`` of the cache root, :mod:`archsim.cache`; none with ``ARCHSIM_CACHE=off``),
written atomically.  The DES code in the key is the import closure of the modules a
schedule is computed by (:data:`DES_MODULES`, :func:`archsim.cache.code_key`), so a change
of anything they import changes every key, and nothing else does.
"""

from __future__ import annotations

import hashlib
import pickle
from collections import OrderedDict
from dataclasses import fields
from pathlib import Path

from archsim import cache
from archsim.des.plan import Plan
from archsim.des.records import RawSchedule
from archsim.des.simulation import Simulation

_MEMO: OrderedDict[str, RawSchedule] = OrderedDict()
_MEMO_SIZE = 256
#: The modules whose code decides a RawSchedule (with what they import: :func:`archsim.cache.closure`).
DES_MODULES = ("archsim.des.simulation", "archsim.des.periodic", "archsim.des.records", "archsim.des.plan")


@cache.memo(maxsize=1)
def des_code_sha256() -> str:
    h = hashlib.sha256(cache.code_key(*DES_MODULES).encode())
    import simpy  # noqa: PLC0415 - its event order decides ties: a schedule cached on disk outlives an upgrade

    h.update(b"simpy " + simpy.__version__.encode())
    return h.hexdigest()


def schedule_key(plan: Plan, samples: int, overrun: str, jitter_frac: float, seed: int) -> str:
    """SHA-256 of the plan's content, the simulation's settings and the DES code."""
    text = repr((plan, int(samples), overrun, float(jitter_frac), int(seed), des_code_sha256()))
    return hashlib.sha256(text.encode()).hexdigest()


def cache_dir() -> Path | None:
    """Where schedules are kept on disk; None when ``ARCHSIM_CACHE=off``."""
    return cache.folder("schedules")


def simulate_cached(plan: Plan, samples: int, overrun: str = "late", jitter_frac: float = 0.0,
                    seed: int = 0) -> RawSchedule:
    """The RawSchedule of ``Simulation(plan, samples, overrun, jitter_frac, seed).run()``, made once per content."""
    key = schedule_key(plan, samples, overrun, jitter_frac, seed)
    raw = _MEMO.get(key)
    if raw is not None:
        _MEMO.move_to_end(key)
        return raw
    folder = cache_dir()
    path = folder / f"{key}.pkl" if folder is not None else None
    if path is not None and path.exists():
        try:
            with open(path, "rb") as fh:
                raw = pickle.load(fh)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError, TypeError):
            raw = None  # unreadable (a partial file cannot be: writes are atomic): schedule again
    if raw is None:
        raw = Simulation(plan, samples, overrun, jitter_frac, seed).run()
        if path is not None:
            _write(path, raw)
    _MEMO[key] = raw
    while len(_MEMO) > _MEMO_SIZE:
        _MEMO.popitem(last=False)
    return raw


def _write(path: Path, raw: RawSchedule) -> None:
    """Write atomically (:func:`archsim.cache.write_atomic`); a cache that cannot be written is no error."""
    bare = RawSchedule(**{f.name: getattr(raw, f.name) for f in fields(raw)})  # without the row views
    cache.write_atomic(path, pickle.dumps(bare, protocol=pickle.HIGHEST_PROTOCOL))


@cache.on_clear
def clear_memo() -> None:
    """Forget the in-process schedules (tests)."""
    _MEMO.clear()
