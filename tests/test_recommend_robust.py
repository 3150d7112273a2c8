"""archsim recommend: noise seeds under --robust, the exit status when nothing meets, the edge of the space.

Each on a space of one or two candidates (docs/recommend.md); the seeds' verdicts
are checked against the same runs one seed at a time.
"""

from __future__ import annotations

import contextlib
import io
import json
import statistics
from types import SimpleNamespace

import pytest

from archsim.cli import main
from archsim.commands.recommend import NOTHING_MEETS
from archsim.experiments.edges import edges, widens
from archsim.report.recommendation import edge_line
from archsim.experiments.recommend import ROBUST_SEEDS, SEED_FRACTION, exclusions, meets, seeded_conditions
from archsim.experiments.space import candidates, load_space
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from test_recommend import _cli

ONE = 'name = "one"\n[[family]]\narch = "array"\npes = 6\ncontroller_theta = "fresh"\nunit_us = 6.25\n' \
      'algorithm = ["actc/kalman"]\n'
SEEDS = 4


@pytest.fixture(scope="module")
def one(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("robust")
    space = tmp / "one.toml"
    space.write_text(ONE)
    return ["recommend", "--space", str(space), "--speeds", "1.25", "--workers", "0", "--quiet",
            "--store", str(tmp / "store")]


def _per_seed(one) -> tuple[float, list[float]]:
    """The candidate's max |e| noise-free and under 0.001 rad with each seed, one recommend each."""
    errors = []
    for noise, seed in [(0, 0)] + [(0.001, s) for s in range(SEEDS)]:
        code, out, err = _cli(one + ["--json", "--noise-rad", str(noise), "--seed", str(seed),
                                     "--max-error-rad", "0.2"])
        (rec,) = json.loads(out)
        assert rec["diverged_at_s"] is None, err
        errors.append(rec["max_abs_error_rad"])
    return errors[0], errors[1:]


def test_robust_counts_the_seeds_that_meet_the_requirement(one):
    code, out, err = _cli(one + ["--json", "--robust", "noise=0,0.001", "--robust-seeds", str(SEEDS),
                                 "--max-error-rad", "0.2"])
    # 1 noise-free run (the seed draws the noise only) + 4 seeds under noise
    assert "5 runs (5 computed" in err
    free, noisy = _per_seed(one)          # the same runs, reused from the store
    requirement = statistics.median(noisy)
    assert free <= requirement < max(noisy)   # some seeds meet it, some do not
    code, out, err = _cli(one + ["--json", "--robust", "noise=0,0.001", "--robust-seeds", str(SEEDS),
                                 "--max-error-rad", repr(requirement)])
    (rec,) = json.loads(out)
    expect = sum(e <= requirement for e in noisy)
    assert (rec["seeds"], rec["seeds_meeting"]) == (SEEDS, expect) and 0 < expect < SEEDS
    assert rec["seed_fraction"] == expect / SEEDS
    assert rec["conditions"]["noise_seeds"] == list(range(SEEDS)) and rec["conditions"]["conditions"] == 1 + SEEDS
    assert rec["max_abs_error_rad"] == max(noisy + [free])     # the worst case over every seed
    assert rec["found"] is False and code == NOTHING_MEETS     # all seeds must meet it (SEED_FRACTION)
    assert rec["excluded"]["some_seeds"] == 1
    code, out, err = _cli(one + ["--robust", "noise=0,0.001", "--robust-seeds", str(SEEDS),
                                 "--max-error-rad", repr(max(noisy))])
    assert code == 0, err
    assert f"; {SEEDS} of {SEEDS} noise seeds meet it" in out
    assert f"noise seeds: {SEEDS} (0, 1, 2, 3) for every condition with noise" in out


def test_robust_default_runs_the_documented_number_of_seeds(one):
    grid, conditions = seeded_conditions({"plant.noise_rad": [0.0, 0.001], "plant.payload_kg": [0.0, 5.0]},
                                         LoopConfig(), ROBUST_SEEDS)
    assert ROBUST_SEEDS == 8 and SEED_FRACTION == 1.0      # docs/recommend.md, Robust mode
    assert grid["seed"] == list(range(8))
    # noise-free: one run per payload; with noise: 8 seeds per payload
    assert len(conditions) == 2 + 2 * 8
    assert sorted({c[2] for c in conditions if c[0] == 0.0}) == [0]
    # --seed S: seeds S..S+7; a set that sweeps the seed keeps its own
    assert seeded_conditions({"plant.noise_rad": [0.001]}, LoopConfig(seed=5), 8)[0]["seed"] == list(range(5, 13))
    assert seeded_conditions({"seed": [3, 4]}, LoopConfig(noise_rad=0.001), 8)[0] == {"seed": [3, 4]}


def test_meets_under_every_seed_is_the_worst_case_rule():
    row = {"diverged": False, "max_abs_error_rad": 0.06, "seeds": 4, "seeds_meeting": 3}
    assert not meets(row, 0.05)
    assert meets({**row, "max_abs_error_rad": 0.04, "seeds_meeting": 4}, 0.05)
    assert exclusions([row, {**row, "diverged": True, "seeds_meeting": 0}], 0.05) == {
        "diverged": 1, "over_requirement": 1, "some_seeds": 1}


def test_a_space_that_meets_everywhere_exits_0_and_one_that_does_not_exits_3(one):
    code, out, err = _cli(one + ["--max-error-rad", "0.2"])
    assert code == 0, err
    code, out, err = _cli(one + ["--max-error-rad", "0.001"])
    assert code == NOTHING_MEETS == 3, err
    assert "1.25 m/s: NOTHING in the space meets max |e| <= 0.001 rad" in out
    assert "archsim: recommend: nothing meets max |e| <= 0.001 rad at 1.25 m/s: the best found, " in err
    help_text = io.StringIO()
    with contextlib.redirect_stdout(help_text), pytest.raises(SystemExit):
        main(["recommend", "--help"])
    assert "exit status: 0 when at every speed a candidate meets the requirement; 3 when" in " ".join(
        help_text.getvalue().split())


def _fake(family, kind, unit_us, processors, name):
    cand = SimpleNamespace(family=family, name=name)
    sched = SimpleNamespace(columns={"unit_us": unit_us, "processors": processors})
    row = {"config": name, "family": family, "kind": kind, "unit_us": unit_us, "processors": processors}
    return cand, sched, row


def test_edges_by_hand():
    pts = [_fake(0, "array", u, p, f"a{u}_{p}") for u in (25.0, 12.5) for p in (3, 7)]
    pts += [_fake(1, "uniprocessor", 6.25, 2, "u"), _fake(2, "pipeline", 12.5, 9, "p")]
    cands, sched, rows = zip(*pts)
    by = {r["config"]: r for r in rows}

    def at(name, wider=lambda cand, key: True):
        return edges(by[name], cands, sched, wider)

    assert at("a25.0_3") == []                                              # slowest, narrowest: inside
    (fast,) = at("a12.5_3")
    assert (fast["edge"], fast["key"], fast["unit_us"]) == ("fastest unit", "unit_us", 12.5)
    (wide,) = at("a25.0_7")
    assert (wide["edge"], wide["key"], wide["processors"]) == ("widest", "pes", 7)
    assert "--processors" in wide["widen"]
    assert [e["key"] for e in at("a12.5_7")] == ["unit_us", "pes"]
    assert [e["key"] for e in at("a12.5_7", lambda cand, key: False)] == ["unit_us"]  # a key that widens nothing
    assert [e["key"] for e in at("u")] == ["unit_us"]                       # nothing widens a uniprocessor
    assert [e["key"] for e in at("p")] == ["unit_us", "split"]              # the family's only point
    line = edge_line(True, at("a12.5_7"))
    assert line.startswith("edge of the space: unit_us 12.5 us is the fastest family[0] (array) searches; "
                           "7 processors is the widest family[0] (array) searches (pes): a cheaper machine may lie")
    assert "widen it with unit times below 12.5 us (--unit-us, or the family's unit_us) and a larger pes" in line
    assert edge_line(True, []) is None


def test_a_width_key_widens_only_a_machine_it_changes(tmp_path):
    path = tmp_path / "w.toml"
    path.write_text('name = "w"\n[[family]]\narch = "array"\npes = 6\nalgorithm = ["actc/kalman"]\n'
                    '[[family]]\narch = "dual-rate"\nvariant = "identifier"\nid_pes = 2\nalgorithm = ["actc/kalman"]\n'
                    '[[family]]\narch = "dual-rate"\nvariant = "model"\nperiod_s = 0.004\nalgorithm = ["ct"]\n')
    array, ident, model = candidates(load_space(str(path)), "puma600")
    assert widens(array, "pes") and widens(ident, "id_pes")
    assert not widens(model, "id_pes")     # Craig's dual rate: no identifier for id_pes processors
    assert widens(model, "split")          # (the pipeline's key: always)


def test_the_choice_at_the_edge_says_so(one):
    code, out, err = _cli(one + ["--json"])
    (rec,) = json.loads(out)
    # the space's only point: its fastest unit and its widest machine
    assert [(e["edge"], e["key"]) for e in rec["edges"]] == [("fastest unit", "unit_us"), ("widest", "pes")]
    code, out, err = _cli(one)
    assert "    edge of the space: unit_us 6.25 us is the fastest family[0] (array) searches; 7 processors" in out


def test_a_space_can_name_every_registered_identifier(tmp_path):
    """The space's algorithms are the registry's: an identifier registered (a plug-in, kalman-shared) is a name
    a family can map."""
    for ident in registry.identifiers():
        path = tmp_path / f"{ident.name}.toml"
        path.write_text(f'name = "x"\n[[family]]\narch = "array"\npes = 6\nalgorithm = ["actc/{ident.name}"]\n')
        (cand,) = candidates(load_space(str(path)), "puma600")
        assert cand.algorithm == f"actc/{ident.name}" and f'identifier = "{ident.name}"' in cand.text
