"""The parameter table: declared once, reached from every command, by flag or --set, and sweepable."""

import json
import re
from pathlib import Path

import pandas as pd
import pytest

from archsim.cli import main
from archsim.commands.params import markdown
from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from archsim.loop.timing import Timing

DOCS = Path(__file__).resolve().parent.parent / "docs" / "parameters.md"
P3 = ["--robot", "puma560", "--trajectory", "puma560"]


def run_json(capsys, *args):
    assert main(["run", *P3, *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_every_default_is_allowed_and_every_flag_and_key_is_unique():
    table = registry.params()
    flags = [f for p in table.values() for f in (p.flag,) + p.aliases]
    assert len(flags) == len(set(flags))
    for p in table.values():
        assert p.check(p.default) == p.default
        assert p.reason, p.key
        if p.attr is None and p.key not in ("ensemble.member", "law.guard_factor"):  # a plug-in's own key: named
            # after it (the member index and the law's guard, shared by two laws, are kept in the options too,
            # so that a plain run's record and key are what they were)
            assert re.fullmatch(r"(identifier|controller)\.[\w-]+\.\w+", p.key), p.key
    # The loop's config holds every key with the table's default.
    cfg = LoopConfig()
    for key, p in table.items():
        assert cfg.get(key) == p.default, key


@pytest.mark.parametrize("key, value, field", [
    ("plant.payload_kg", "2", lambda c: c["payload_kg"]),
    ("identifier.kalman.q_factor", "10", lambda c: c["options"]["identifier.kalman.q_factor"]),
    ("timing.lag_samples", "1", lambda c: c["timing"]["lag_samples"]),
])
def test_set_reaches_the_loop_for_each_kind_of_key(capsys, key, value, field):
    by_set = run_json(capsys, "--set", f"{key}={value}")
    flag = registry.param(key).flag
    by_flag = run_json(capsys, flag, value)
    api = simulate(LoopConfig(robot="puma560", trajectory="puma560").set(key, registry.param(key).parse(value)))
    default = run_json(capsys)
    assert field(by_set["config"]) == field(by_flag["config"]) == registry.param(key).parse(value)
    assert by_set["max_error_rad"] == by_flag["max_error_rad"] == api.summary()["max_error_rad"]
    assert by_set["max_error_rad"] != default["max_error_rad"]  # it changed the run


def test_set_errors_name_the_key_and_suggest_close_ones(capsys):
    for args, text in ((["--set", "plant.payload=1"], "did you mean plant.payload_kg"),
                       (["--set", "plant.payload_kg"], "KEY=VALUE"),
                       (["--set", "plant.payload_kg=-1"], "a mass >= 0 kg"),
                       (["--payload-kg", "1", "--set", "plant.payload_kg=2"], "not also given as --payload-kg"),
                       (["--set", "identifier.thesis.lambda=1.5"], "a forgetting factor in (0, 1]")):
        assert main(["run", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and text in err[0] and "--set" in err[0] or "--payload" in err[0], err
    with pytest.raises(ConfigError, match="--set"):
        LoopConfig().set("plant.mass_kg", 1.0)


def test_a_sweep_over_keys_that_were_not_sweepable_before(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", *P3, "--set", "plant.friction_nms_rad=0,0.5", "--q-factor", "10,100", "--workers", "0",
                 "--quiet", "--no-plots", "--format", "none", "--store", str(tmp_path / "s"), "--out", str(out)]) == 0
    table = pd.read_parquet(out / "table.parquet")
    assert list(table["identifier.kalman.q_factor"]) == [10.0, 100.0, 10.0, 100.0]
    assert list(table["plant.friction_nms_rad"]) == [0.0, 0.0, 0.5, 0.5]
    assert table["robot"].eq("puma560").all()  # a fixed (non-swept) value given to sweep
    for _, row in table.iterrows():
        cfg = LoopConfig(robot="puma560", trajectory="puma560", friction_nms_rad=row["plant.friction_nms_rad"]).set(
            "identifier.kalman.q_factor", row["identifier.kalman.q_factor"])
        assert row["max_abs_error_rad"] == simulate(cfg).summary()["max_abs_error_rad"]
    assert table["max_abs_error_rad"].nunique() == 4


def test_sweep_rejects_sweeping_a_key_that_cannot_be_swept(tmp_path, capsys):
    assert main(["sweep", "--robot", "puma560,puma600", "--workers", "0", "--store", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("archsim: error: --robot") and "puma560,puma600" in err


def test_with_values_replaces_a_schedules_lag_pattern_and_keeps_the_rest():
    cfg = LoopConfig(timing=Timing(lag_per_sample=(0, 2, 1), control_delay_s=0.004))
    new = cfg.set("timing.lag_samples", 3)
    assert new.timing.lag_per_sample == () and new.timing.lag_samples == 3 and new.timing.control_delay_s == 0.004
    assert cfg.set("plant.payload_kg", 1.0).payload_kg == 1.0 and cfg.payload_kg == 0.0


def test_docs_parameter_reference_is_the_table():
    text = DOCS.read_text()
    begin, end = "<!-- params:begin (archsim params --format md) -->\n", "<!-- params:end -->"
    assert begin in text and end in text
    assert text.split(begin, 1)[1].split(end, 1)[0] == markdown()


def test_to_dict_is_the_deep_copy_of_every_field():
    # to_dict copies LoopConfig's fields shallowly; that equals dataclasses.asdict (a deep copy) as long
    # as every field but timing and options is a scalar or a string: checked here for a config that
    # sets every kind of field.
    import dataclasses

    cfg = LoopConfig(speed_m_s=2.5, payload_kg=1.0, noise_rad=0.001, seed=3, lag_mode="literal",
                     timing=Timing(lag_per_sample=(0, 2, 1), control_delay_s=0.004),
                     options=(("identifier.kalman.r_factor", 10.0),))
    for c in (LoopConfig(), cfg):
        deep = dataclasses.asdict(c)
        d = c.to_dict()
        for name, value in deep.items():
            if name not in ("timing", "options", "lag_mode", "trajectory"):
                assert d[name] == value and type(d[name]) is type(value), name
                assert not isinstance(value, (list, dict, tuple)), name
        assert set(d) == set(deep)


def test_docs_plugin_table_is_the_registry():
    from archsim.commands.params import plugins_markdown

    text = (DOCS.parent / "algorithms.md").read_text()
    begin, end = "<!-- plugins:begin (archsim params --plugins --format md) -->\n", "<!-- plugins:end -->"
    assert begin in text and end in text
    assert text.split(begin, 1)[1].split(end, 1)[0] == plugins_markdown()
