"""The Kalman identifier's settings stored on disk (algorithms/kalman.py, algorithms/settings_store.py) are the ones the rule computes.

A new process reads them instead of re-running the rule; they must be bit for
bit what the rule gives, and a change of any input must be another entry.
"""

import numpy as np

from archsim.algorithms import kalman, settings_store
from archsim.loop.config import LoopConfig
from archsim.loop.run import context

RULE = kalman.__name__


def _ctx(speed=None):
    cfg = LoopConfig()
    return context(cfg.robot, cfg.trajectory, speed, cfg.timing.period_s)


def test_stored_settings_equal_the_rule(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(kalman, "_SETTINGS", {})
    ctx = _ctx()
    args = (1.0, 5.0, 10.0, 0.002, 100.0)
    computed = kalman._compute_settings(ctx, *args)
    first = kalman.kalman_settings(ctx, *args)          # computes and stores
    assert len(list((tmp_path / "settings" / "kalman_settings").glob("*.npz"))) == 1
    monkeypatch.setattr(kalman, "_SETTINGS", {})
    again = kalman.kalman_settings(ctx, *args)          # reads the file
    for f in kalman._FIELDS:
        np.testing.assert_array_equal(getattr(first, f), getattr(computed, f))
        np.testing.assert_array_equal(getattr(again, f), getattr(computed, f))


def test_other_inputs_are_other_entries(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    ctx = _ctx()
    key = (ctx.key, 1.0, 5.0, 10.0, 0.002, 100.0)
    paths = {settings_store._stored_path(ctx, key, "kalman_settings", RULE),
             settings_store._stored_path(ctx, key[:5] + (10.0,), "kalman_settings", RULE),
             settings_store._stored_path(_ctx(2.5), (_ctx(2.5).key,) + key[1:], "kalman_settings", RULE)}
    assert len(paths) == 3
    assert settings_store._stored_path(ctx, key, "kalman_settings", RULE) == settings_store._stored_path(ctx, key, "kalman_settings", RULE)


def test_unreadable_entry_is_recomputed(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(kalman, "_SETTINGS", {})
    ctx = _ctx()
    args = (1.0, 5.0, 10.0, 0.002, 100.0)
    path = settings_store._stored_path(ctx, (ctx.key,) + args, "kalman_settings", RULE)
    path.parent.mkdir(parents=True)
    for junk in (b"not an npz", b"PK\x03\x04 truncated zip"):
        path.write_bytes(junk)
        monkeypatch.setattr(kalman, "_SETTINGS", {})
        got = kalman.kalman_settings(ctx, *args)
        np.testing.assert_array_equal(got.r_var, kalman._compute_settings(ctx, *args).r_var)


def test_no_file_with_the_caches_off(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(kalman, "_SETTINGS", {})
    ctx = _ctx()
    args = (1.0, 5.0, 10.0, 0.002, 100.0)
    assert settings_store._stored_path(ctx, (ctx.key,) + args, "kalman_settings", RULE) is None
    got = kalman.kalman_settings(ctx, *args)
    np.testing.assert_array_equal(got.r_var, kalman._compute_settings(ctx, *args).r_var)
    assert not any(p.is_file() for p in tmp_path.rglob("*"))
