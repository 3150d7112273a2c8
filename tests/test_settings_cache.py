"""The Kalman identifier's settings stored on disk (algorithms/kalman_rule.py, algorithms/settings_store.py) are the ones the rule computes.

A new process reads them instead of re-running the rule; they must be bit for
bit what the rule gives, and a change of any input must be another entry.
"""

import pytest
import numpy as np

from archsim.algorithms import kalman_rule, settings_store
from archsim.loop.config import LoopConfig
from archsim.loop.run import context

RULE = kalman_rule.__name__


def _ctx(speed=None):
    cfg = LoopConfig()
    return context(cfg.robot, cfg.trajectory, speed, cfg.timing.period_s)


def test_stored_settings_equal_the_rule(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", str(tmp_path))
    monkeypatch.setattr(kalman_rule, "_SETTINGS", {})
    ctx = _ctx()
    args = (1.0, 5.0, 10.0, 0.002, 100.0)
    computed = kalman_rule._compute_settings(ctx, *args)
    first = kalman_rule.kalman_settings(ctx, *args)          # computes and stores
    assert len(list((tmp_path / "settings" / "kalman_settings").glob("*.npz"))) == 1
    monkeypatch.setattr(kalman_rule, "_SETTINGS", {})
    again = kalman_rule.kalman_settings(ctx, *args)          # reads the file
    for f in kalman_rule._FIELDS:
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
    monkeypatch.setattr(kalman_rule, "_SETTINGS", {})
    ctx = _ctx()
    args = (1.0, 5.0, 10.0, 0.002, 100.0)
    path = settings_store._stored_path(ctx, (ctx.key,) + args, "kalman_settings", RULE)
    path.parent.mkdir(parents=True)
    for junk in (b"not an npz", b"PK\x03\x04 truncated zip"):
        path.write_bytes(junk)
        monkeypatch.setattr(kalman_rule, "_SETTINGS", {})
        got = kalman_rule.kalman_settings(ctx, *args)
        np.testing.assert_array_equal(got.r_var, kalman_rule._compute_settings(ctx, *args).r_var)


def test_no_file_with_the_caches_off(tmp_path, monkeypatch):
    monkeypatch.setenv("ARCHSIM_CACHE", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(kalman_rule, "_SETTINGS", {})
    ctx = _ctx()
    args = (1.0, 5.0, 10.0, 0.002, 100.0)
    assert settings_store._stored_path(ctx, (ctx.key,) + args, "kalman_settings", RULE) is None
    got = kalman_rule.kalman_settings(ctx, *args)
    np.testing.assert_array_equal(got.r_var, kalman_rule._compute_settings(ctx, *args).r_var)
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


def _hand_ct_run(spec, ctx, omega_rad_s: float, substep_s: float):
    """The nominal computed-torque run written out by hand (the code the settings rule had of its own): the
    check that the loop's run (Context.nominal_run) is that run, bit for bit."""
    from archsim.algorithms.actc import critically_damped_gains
    from archsim.dynamics import fastdyn, integrate, portable

    arm = fastdyn.pack(spec, 0.0, 1.0, 0.0)
    n_sub = integrate.substeps(ctx.period_s, substep_s)
    h = ctx.period_s / n_sub
    k1, k2 = critically_damped_gains(spec.n, omega_rad_s)
    q, qd = ctx.q_des[0].copy(), np.zeros(spec.n)
    qs, qds, taus = [q], [qd], []
    for k in range(len(ctx.t_s) - 1):
        mass, bias = fastdyn.mass_matrix(arm, q), fastdyn.bias(arm, q, qd)
        u = portable.matvec(mass, ctx.qdd_des[k] + k1 * (ctx.qd_des[k] - qd) + k2 * (ctx.q_des[k] - q)) + bias
        taus.append(u)
        q, qd = integrate.rk4_zoh(arm, q, qd, u, h, n_sub)
        qs.append(q)
        qds.append(qd)
    return np.array(qs), np.array(qds), np.array(taus)


@pytest.mark.parametrize("robot, trajectory, speed, period_s, omega, substep", [
    ("puma600", "thesis", None, 0.016, 10.0, 0.004), ("puma600", "thesis", 4.25, 0.016, 20.0, 0.002),
    ("puma560", "puma560", None, 0.008, 10.0, 0.004)])
def test_the_rules_nominal_run_is_the_loops_and_the_hand_written_one_bit_for_bit(robot, trajectory, speed, period_s,
                                                                                omega, substep):
    ctx = context(robot, trajectory, speed, period_s)
    got = ctx.nominal_run(omega, substep)
    for a, b in zip(got, _hand_ct_run(ctx.spec, ctx, omega, substep)):
        np.testing.assert_array_equal(a, b)
