"""The pipeline of Sect. 5.3.2: the lag N follows from the schedule (thesis: N = 3)."""

from __future__ import annotations

import dataclasses

import pytest

from archsim.arch import build_plan, load_config, run_plan, schedule, timing_for
from archsim.errors import ConfigError


def run(samples=12, **changes):
    cfg = load_config("pipeline_thesis")
    link = changes.pop("link", None)
    cfg = dataclasses.replace(cfg, opts={**cfg.opts, **changes})
    if link is not None:
        cfg = dataclasses.replace(cfg, link=link)
    return run_plan(build_plan(cfg), cfg, samples)


def test_thesis_pipeline_gives_n_3():
    tim, res = timing_for("pipeline_thesis", samples=20)
    # Theta(k) leaves module 2 at the end of its slot, (k + 2) T, and reaches the controller a bus
    # transfer later; the controller of sample k + 2 has already latched at (k + 2) T: it uses Theta(k - 1).
    assert tim.lag_samples == 3 and tim.lag_per_sample == ()
    assert res.lag[:3] == [1, 2, 3]   # the initial Theta until the first update arrives
    # steps 1-2 see Theta(k-3), P(k-3), as the thesis writes them (e(k) = y(k) - Theta^T(k-3) psi(k))
    assert set(max(v[3:]) for v in res.id_lag.values()) == {3}
    assert res.deadline_met
    assert len(res.processors) == 7   # 1 + 2, 1 + 2, control


def test_module_slots_hold_their_work():
    res = run(6)
    assert res.stage_latency_s("pipeline.m1") < 0.016
    assert res.stage_latency_s("pipeline.m2") < 0.016 + 0.001
    m2 = res.trace[(res.trace.stage == "pipeline.m2") & (res.trace["sample"] == 2)]
    assert m2.start_s.min() >= 3 * 0.016   # module 2 works on sample 2 in the slot [3T, 4T)


def test_free_transfers_give_n_2():
    # with zero transfer time Theta(k) is there exactly at (k + 2) T, when the controller latches
    cfg = load_config("pipeline_thesis")
    res = run(12, link=dataclasses.replace(cfg.link, bus_word_us=0.0, broadcast_word_us=0.0))
    assert res.timing().lag_samples == 2


def test_asap_handoff_gives_n_2():
    # data-flow handoff: Theta(k) is ready about 21 ms after k T, inside the next period
    res = run(12, handoff="asap")
    assert res.timing().lag_samples == 2


def test_three_processors_per_group_still_n_3():
    cfg = load_config("pipeline_thesis")
    mods = (("m1", ((("1",), 1), (("2",), 3))), ("m2", ((("3", "4", "5", "6"), 1), (("7i", "7ii", "7iii"), 3))))
    res = run(12, modules=mods)
    assert res.timing().lag_samples == 3 and len(res.processors) == 9
    assert res.stage_latency_s("pipeline.m1") < run(6).stage_latency_s("pipeline.m1")


def test_overloaded_pipeline_at_40us():
    res = schedule("pipeline_thesis", 10, unit_us=40.0)
    assert not res.deadline_met   # step 2 on two processors: 578 + 561 ops * 20 us = 22.8 ms > 16 ms


def test_bad_module_configs(tmp_path):
    base = 'arch = "pipeline"\n'
    cases = {
        'module[0].group[0].processors': '[[module]]\nname="a"\n[[module.group]]\nsteps=["1","2","3","4","5","6","7i","7ii","7iii"]\nprocessors=0\n',
        'module[0].group[0].steps[1]': '[[module]]\nname="a"\n[[module.group]]\nsteps=["1","8"]\n',
        'module': '[[module]]\nname="a"\n[[module.group]]\nsteps=["1","2"]\n',
    }
    for key, body in cases.items():
        path = tmp_path / "p.toml"
        path.write_text(base + body)
        with pytest.raises(ConfigError) as exc:
            load_config(str(path))
        assert exc.value.key == key  # the key as written in the file, with its indices
        assert str(exc.value).startswith(f"{path}: {key} = ")


def test_the_docs_worked_example_is_the_shipped_file():
    """docs/architectures.md, "Writing a pipeline": its TOML example is pipeline_thesis.toml, key for key."""
    from pathlib import Path

    from archsim.arch.config import ARCH_DIR

    doc = (Path(__file__).resolve().parent.parent / "docs" / "architectures.md").read_text()
    section = doc.split("## Writing a pipeline", 1)[1].split("\n## ", 1)[0]
    example = section.split("```toml\n", 1)[1].split("```", 1)[0]
    assert example == (ARCH_DIR / "pipeline_thesis.toml").read_text()
