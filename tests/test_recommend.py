"""archsim recommend: the cheapest configuration that tracks, against a brute-force sweep of the same space.

The brute force here does not use the space module: it writes each point's
architecture file by hand, runs ``archsim compare`` on all of them, and picks
the cheapest (processors x 25 us / unit_us) that keeps up with its period and
tracks.  ``recommend`` must name the same architecture, with the same error.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tomllib
from pathlib import Path

import pytest

from archsim.cli import main
from archsim.commands.recommend import NOTHING_MEETS
from archsim.errors import ConfigError
from archsim.des.result import MAX_CYCLE, cycle_of, steady_pattern
from archsim.experiments.recommend import choose, cost, pareto, robust_texts
from archsim.experiments.space import candidates, load_space, restrict, toml_text
from archsim.experiments.spaces import DEFAULT_SPACE, SPACES
from archsim.loop.metrics import THRESHOLDS

SPEEDS = (1.25, 3.5)

SMALL_SPACE = """\
name = "small"
source = "tests/test_recommend.py"

[[family]]
arch = "array"
pes = [4, 6]
controller_theta = "fresh"
unit_us = [8.0, 6.25]
algorithm = ["actc/kalman"]

[[family]]
arch = "dual-rate"
variant = "identifier"
id_pes = 1
unit_us = [25.0, 6.25]
algorithm = ["actc/thesis", "actc/kalman"]

[[family]]
arch = "uniprocessor"
control_cpu = "shared"
unit_us = 25.0
algorithm = ["actc/kalman"]
"""


def _hand_written(tmp: Path) -> list[Path]:
    """The small space's nine points, each written out as an architecture file by hand."""
    files = []
    for pes in (4, 6):
        for unit in (8.0, 6.25):
            files.append((f"bf_array_{pes}_{unit}", f'arch = "array"\npes = {pes}\ncontroller_theta = "fresh"\n'
                                                    f'unit_us = {unit}\ncontroller = "actc"\nidentifier = "kalman"\n'))
    for unit in (25.0, 6.25):
        for ident in ("thesis", "kalman"):
            files.append((f"bf_dr_{unit}_{ident}", f'arch = "dual-rate"\nvariant = "identifier"\nid_pes = 1\n'
                                                   f'unit_us = {unit}\ncontroller = "actc"\nidentifier = "{ident}"\n'))
    files.append(("bf_uni", 'arch = "uniprocessor"\ncontrol_cpu = "shared"\nunit_us = 25.0\ncontroller = "actc"\n'
                            'identifier = "kalman"\n'))
    out = []
    for name, body in files:
        path = tmp / f"{name}.toml"
        path.write_text(f'name = "{name}"\nrobot = "puma600"\n' + body)
        out.append(path)
    return out


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """recommend on the small space (JSON, files under --out) and the brute-force compare table."""
    tmp = tmp_path_factory.mktemp("recommend")
    space = tmp / "small.toml"
    space.write_text(SMALL_SPACE)
    store = str(tmp / "store")
    speeds = ",".join(map(str, SPEEDS))
    code, out, err = _cli(["recommend", "--space", str(space), "--speeds", speeds, "--json", "--workers", "0",
                           "--quiet", "--store", store, "--out", str(tmp / "out")])
    assert code == 0, err
    recommended = json.loads(out)
    (tmp / "brute").mkdir()
    code, out, err = _cli(["compare", *map(str, _hand_written(tmp / "brute")), "--speeds", speeds, "--format", "json",
                           "--workers", "0", "--quiet", "--store", str(tmp / "store-brute")])
    assert code == 0, err
    brute = json.loads(out)
    return {"tmp": tmp, "space": space, "store": store, "recommended": recommended, "brute": brute}


def _brute_choice(rows: list[dict], speed: float, requirement: float = THRESHOLDS.tracks_rad):
    """The cheapest row that keeps up, did not diverge and is within the requirement; else the lowest error."""
    at = [r for r in rows if r["speed_m_s"] == speed and r["keeps_up"]]
    for r in at:
        r["cost"] = r["processors"] * 25.0 / r["unit_us"]
    ok = [r for r in at if r["diverged_at_s"] is None and r["max_abs_error_rad"] <= requirement]
    if ok:
        return True, min(ok, key=lambda r: (r["cost"], r["max_abs_error_rad"]))
    finite = [r for r in at if r["diverged_at_s"] is None]
    return False, min(finite, key=lambda r: (r["max_abs_error_rad"], r["cost"]))


#: The same simulation both ways: recommend schedules as many samples as compare (100, or more for a slow
#: rate), and compare's JSON prints 10 decimals.
ABS = 1e-9


def _same_point(rec: dict, row: dict) -> None:
    assert (rec["processors"], rec["unit_us"], rec["algorithm"]) == (row["processors"], row["unit_us"], row["algorithm"])
    # compare's `architecture` is the file's own name; its machine layout is `plan`.
    assert rec["architecture"] == row["plan"]
    assert math.isclose(rec["max_abs_error_rad"], row["max_abs_error_rad"], rel_tol=0, abs_tol=ABS)
    assert rec["verdict"] == row["verdict"]


def test_recommend_names_the_configuration_a_brute_force_sweep_finds_cheapest(runs):
    by_speed = {r["speed_m_s"]: r for r in runs["recommended"]}
    assert sorted(by_speed) == list(SPEEDS)
    for speed in SPEEDS:
        found, row = _brute_choice(runs["brute"], speed)
        assert found, f"the test's space should hold a configuration that tracks at {speed} m/s"
        rec = by_speed[speed]
        assert rec["found"] is True
        _same_point(rec, row)
        assert rec["verdict"] == "tracks"
        assert math.isclose(rec["margin_rad"], THRESHOLDS.tracks_rad - row["max_abs_error_rad"], rel_tol=0, abs_tol=ABS)
        assert math.isclose(rec["cost"], row["cost"])
        # The choice is not trivial: something cheaper keeps up but does not track.
        cheaper = [r for r in runs["brute"] if r["speed_m_s"] == speed and r["keeps_up"] and r["cost"] < row["cost"]]
        assert cheaper and all(r["verdict"] != "tracks" for r in cheaper)
        nxt = rec["next_cheaper"]
        top = max(r["cost"] for r in cheaper)
        assert math.isclose(nxt["cost"], top)
        assert nxt["margin_rad"] < 0
        assert math.isclose(nxt["cost_less"], rec["cost"] - top)
        assert math.isclose(nxt["error_more_rad"], nxt["max_abs_error_rad"] - rec["max_abs_error_rad"])


def test_the_json_object_has_the_documented_fields(runs):
    need = {"speed_m_s", "config", "config_file", "architecture", "processors", "unit_us", "algorithm",
            "max_abs_error_rad", "verdict", "margin_rad", "cost", "lag_mode", "next_cheaper", "pareto", "conditions"}
    for rec in runs["recommended"]:
        assert need <= set(rec)
        cond = rec["conditions"]
        for key in ("robot", "trajectory", "noise_rad", "payload_kg", "model_scale", "period_s", "thresholds_rad"):
            assert key in cond
        assert cond["robot"]["value"] == "puma600" and cond["robot"]["default"] is True
        assert cond["thresholds_rad"] == {"tracks": THRESHOLDS.tracks_rad, "fails": THRESHOLDS.fails_rad}


def test_the_pareto_front_is_the_brute_force_front_without_diverged_runs(runs):
    for rec in runs["recommended"]:
        speed = rec["speed_m_s"]
        rows = [dict(r, cost=r["processors"] * 25.0 / r["unit_us"]) for r in runs["brute"]
                if r["speed_m_s"] == speed and r["keeps_up"] and r["diverged_at_s"] is None]
        front = [r for r in rows if not any(o["cost"] <= r["cost"] and o["max_abs_error_rad"] < r["max_abs_error_rad"]
                                            or o["cost"] < r["cost"] and o["max_abs_error_rad"] <= r["max_abs_error_rad"]
                                            for o in rows)]
        got = sorted((p["cost"], p["max_abs_error_rad"]) for p in rec["pareto"])
        want = sorted((r["cost"], r["max_abs_error_rad"]) for r in front)
        assert [c for c, _ in got] == [c for c, _ in want]
        assert all(math.isclose(a, b, rel_tol=0, abs_tol=ABS) for (_, a), (_, b) in zip(got, want))
        costs = [p["cost"] for p in rec["pareto"]]
        assert costs == sorted(costs)
        assert all(p["diverged_at_s"] is None for p in rec["pareto"])


def test_the_written_file_is_an_architecture_check_and_compare_accept_with_the_same_result(runs):
    rec = next(r for r in runs["recommended"] if r["speed_m_s"] == 3.5)
    path = rec["config_file"]
    assert Path(path).parent == runs["tmp"] / "out" and Path(path).name == rec["config"] + ".toml"
    data = tomllib.loads(Path(path).read_text())
    assert data["name"] == rec["config"] and data["controller"] == "actc" and data["identifier"] == "kalman"
    code, out, err = _cli(["check", path])
    assert code == 0 and out.startswith(f"ok {path} (architecture"), err
    code, out, err = _cli(["compare", path, "--speeds", "3.5", "--format", "json", "--workers", "0", "--quiet",
                           "--store", str(runs["tmp"] / "store-check")])
    assert code == 0, err
    (row,) = json.loads(out)
    _same_point(rec, row)
    assert (runs["tmp"] / "out" / "recommend.json").is_file() and (runs["tmp"] / "out" / "candidates.csv").is_file()


def test_a_second_run_reuses_the_store(runs):
    code, out, err = _cli(["recommend", "--space", str(runs["space"]), "--speeds", "3.5", "--json", "--workers", "0",
                           "--quiet", "--store", runs["store"]])
    assert code == 0, err
    assert "(0 computed" in err
    (rec,) = json.loads(out)
    first = next(r for r in runs["recommended"] if r["speed_m_s"] == 3.5)
    assert rec["config"] == first["config"] and rec["max_abs_error_rad"] == first["max_abs_error_rad"]


def test_says_so_when_nothing_meets_the_requirement_and_shows_the_best_found(runs):
    requirement = 0.005   # below every error of the space (the brute force checks that too)
    code, out, err = _cli(["recommend", "--space", str(runs["space"]), "--speeds", "1.25,3.5", "--json", "--workers",
                           "0", "--quiet", "--store", runs["store"], "--max-error-rad", str(requirement)])
    assert code == NOTHING_MEETS, err
    for rec in json.loads(out):
        found, row = _brute_choice(runs["brute"], rec["speed_m_s"], requirement)
        assert not found
        assert rec["found"] is False
        _same_point(rec, row)          # the best found: the smallest error
        assert rec["margin_rad"] < 0
        # why: the brute force's count of what cannot keep up, diverged, or is over the requirement
        at = [r for r in runs["brute"] if r["speed_m_s"] == rec["speed_m_s"]]
        simulated = [r for r in at if r["keeps_up"]]
        diverged = sum(r["diverged_at_s"] is not None for r in simulated)
        assert rec["excluded"] == {"cannot_keep_up": len(at) - len(simulated), "simulated": len(simulated),
                                   "diverged": diverged, "over_requirement": len(simulated) - diverged,
                                   "some_seeds": 0}
        assert len(at) > len(simulated) and diverged > 0   # the space has each kind of miss
    code, out, err = _cli(["recommend", "--space", str(runs["space"]), "--speeds", "3.5", "--workers", "0", "--quiet",
                           "--store", runs["store"], "--max-error-rad", str(requirement)])
    assert code == NOTHING_MEETS, err
    assert "3.5 m/s: NOTHING in the space meets max |e| <= 0.005 rad; best found:" in out
    (why,) = [line.strip() for line in out.splitlines() if line.strip().startswith("why: ")]
    (rec,) = [r for r in json.loads(_cli(["recommend", "--space", str(runs["space"]), "--speeds", "3.5", "--json",
                                          "--workers", "0", "--quiet", "--store", runs["store"], "--max-error-rad",
                                          str(requirement)])[1])]
    ex = rec["excluded"]
    assert why == (f"why: the best found, {rec['config']}, has max |e| {rec['max_abs_error_rad']:.4f} rad; "
                   f"{ex['cannot_keep_up']} candidates cannot keep up with their period (not simulated); of the "
                   f"{ex['simulated']} simulated, {ex['diverged']} diverged and {ex['over_requirement']} are over "
                   "0.005 rad")
    assert err.splitlines()[-1] == ("archsim: recommend: nothing meets max |e| <= 0.005 rad at 3.5 m/s: "
                                    + why[len("why: "):] + f" (exit {NOTHING_MEETS})")


def test_a_space_whose_algorithm_never_tracks_says_so(tmp_path, runs):
    space = tmp_path / "thesis_only.toml"
    space.write_text('name = "thesis_only"\n[[family]]\narch = "dual-rate"\nid_pes = 1\nunit_us = 25.0\n'
                     'algorithm = ["actc/thesis"]\n')
    code, out, err = _cli(["recommend", "--space", str(space), "--speeds", "3.5", "--workers", "0", "--quiet",
                           "--store", runs["store"]])
    assert code == NOTHING_MEETS, err
    assert "3.5 m/s: NOTHING in the space meets max |e| <= 0.05 rad; best found: dual-rate_idpes1_25us_actc-thesis-literal" in out


def test_the_header_states_the_conditions(runs):
    code, out, err = _cli(["recommend", "--space", str(runs["space"]), "--speeds", "3.5", "--workers", "0", "--quiet",
                           "--store", runs["store"], "--kinds", "array"])
    assert code == 0, err
    head = out.splitlines()[:6]
    assert head[0] == "archsim recommend: robot puma600 (default), trajectory thesis (default), speeds 3.5 m/s"
    assert head[1].startswith("conditions: noise 0 rad (default), payload 0 kg (default), model scale 1 (default: the "
                              "exact nominal model), seed 0 (default)")
    assert head[2] == "period: 16 ms (array)"
    assert head[3].startswith("thresholds: tracks <= 0.05 rad, fails > 0.2 rad or diverged")
    assert "4 candidates of array; algorithms actc/kalman (compensated)" in head[4]
    assert head[5].startswith("cost: processors x 25 us / unit_us")


def test_robust_recommends_on_the_worst_case_over_the_set(tmp_path, runs):
    space = tmp_path / "two.toml"
    space.write_text('name = "two"\n[[family]]\narch = "array"\npes = 6\ncontroller_theta = "fresh"\n'
                     'unit_us = [8.0, 6.25]\nalgorithm = ["actc/kalman"]\n')
    store = str(tmp_path / "store")
    code, out, err = _cli(["recommend", "--space", str(space), "--speeds", "1.25", "--json", "--workers", "0",
                           "--quiet", "--store", store, "--robust", "payload-kg=0,5"])
    assert code == 0, err
    (rec,) = json.loads(out)
    assert rec["conditions"]["payload_kg"]["values"] == [0.0, 5.0]
    # Each condition on its own: the configuration's error under each, by compare.
    worst = {}
    for payload in ("0", "5"):
        code, out, err = _cli(["recommend", "--space", str(space), "--speeds", "1.25", "--json", "--workers", "0",
                               "--quiet", "--store", store, "--payload-kg", payload])
        assert code == 0, err
        for p in json.loads(out)[0]["pareto"] + [json.loads(out)[0]]:
            worst[p["config"]] = max(worst.get(p["config"], 0.0), p["max_abs_error_rad"])
    assert math.isclose(rec["max_abs_error_rad"], worst[rec["config"]], rel_tol=1e-12)
    for p in rec["pareto"]:
        assert math.isclose(p["max_abs_error_rad"], worst[p["config"]], rel_tol=1e-12)


# -- bad input: one line, exit 2 ----------------------------------------------------------------------

@pytest.mark.parametrize("args, names", [
    (["--kinds", "systolic"], "--kinds = 'systolic'"),
    (["--speeds", "0"], "--speeds = '0'"),
    (["--speeds", "fast"], "--speeds = 'fast'"),
    (["--speeds", "1,40"], "--speeds = 40.0: expected a peak tool speed <= 36.48 m/s"),   # checked before any schedule
    (["--unit-us", "0"], "--unit-us"),
    (["--processors", "0"], "--processors"),
    (["--max-error-rad", "0.5"], "--max-error-rad = '0.5'"),
    (["--robust", "temperature=1,2"], "--robust = 'temperature=1,2'"),
    (["--robust", "lag=1,2"], "--robust = 'lag=1,2'"),
    (["--robust", "payload-kg"], "--robust = 'payload-kg'"),
    (["--robust", "payload-kg=-1"], "--robust payload-kg = '-1'"),
    (["--space", "nowhere.toml"], "--space = 'nowhere.toml'"),
    (["--samples", "0"], "--samples"),
    (["--algorithm", "pid", "--kinds", "array"], "--algorithm = 'pid'"),
    (["--payload-kg", "5", "--robust", "payload=0,5"], "--robust"),
    (["--robust-seeds", "4"], "--robust-seeds = '4': expected no value (it is the noise seeds of --robust"),
    (["--robust", "default", "--robust-seeds", "0"], "--robust-seeds = '0': expected an integer >= 1"),
    (["--robust", "default", "--robust-seeds", "two"], "--robust-seeds = 'two'"),
    (["--robust", "noise=0,0.001;seed=0:2", "--robust-seeds", "4"], "--robust-seeds = '4': expected no value (the "
                                                                    "--robust set gives the seeds itself)"),
])
def test_bad_input_is_one_line_and_exit_2(args, names, tmp_path):
    code, out, err = _cli(["recommend", "--workers", "0", "--quiet", "--store", str(tmp_path / "s"), *args])
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("archsim: error: ") and names in lines[0], err
    assert "Traceback" not in err and not (tmp_path / "s").exists()


@pytest.mark.parametrize("body, names", [
    ('[[family]]\narch = "systolic"\nalgorithm = ["actc/kalman"]\n', "family[0].arch = 'systolic'"),
    ('[[family]]\narch = "array"\npes = [6, 0]\nalgorithm = ["actc/kalman"]\n', "family[0].pes[1] = 0"),
    ('[[family]]\narch = "array"\nwidth = 6\nalgorithm = ["actc/kalman"]\n', "family[0].width = 6"),
    ('[[family]]\narch = "array"\n', "family[0].algorithm"),
    ('[[family]]\narch = "array"\nalgorithm = ["actc/magic"]\n', "family[0].algorithm[0] = 'actc/magic'"),
    ('[[family]]\narch = "array"\nalgorithm = ["actc/kalman"]\nlag_mode = ["sideways"]\n', "family[0].lag_mode"),
    ('[[family]]\narch = "array"\nalgorithm = ["actc/kalman"]\nsplit = [[1, 1]]\n', "family[0].split"),
    ('[[family]]\narch = "pipeline"\nalgorithm = ["actc/kalman"]\nsplit = [[1, 0]]\n', "family[0].split[0]"),
    ('[[family]]\narch = "hierarchy"\nalgorithm = ["actc/kalman"]\n', "family[0] (hierarchy_actc-kalman-compensated)"),
    ('name = 3\n[[family]]\narch = "array"\nalgorithm = ["actc/kalman"]\n', "name = 3"),
    ('family = 1\n', "family = 1"),
    ('speed = 3\n[[family]]\narch = "array"\nalgorithm = ["actc/kalman"]\n', "speed = 3"),
    ('[[family]\n', "valid TOML"),
])
def test_a_bad_space_file_names_the_key(body, names, tmp_path):
    space = tmp_path / "bad.toml"
    space.write_text(body)
    code, out, err = _cli(["recommend", "--space", str(space), "--speeds", "1.25", "--workers", "0", "--quiet",
                           "--store", str(tmp_path / "s")])
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"archsim: error: {space}: ") and names in lines[0], err


# -- the parts ----------------------------------------------------------------------------------------

def test_every_shipped_space_loads_and_prints(capsys):
    for name in SPACES:
        space = load_space(name)
        cands = candidates(space, "puma600")
        assert len({c.name for c in cands}) == len(cands) > (0 if name in ("baselines", "chapter3") else 50)
        for c in cands[:: max(1, len(cands) // 10)]:
            assert tomllib.loads(c.text)["name"] == c.name
    assert main(["recommend", "--show-space"]) == 0
    assert capsys.readouterr().out == DEFAULT_SPACE


def test_a_candidate_file_is_what_its_family_says(tmp_path):
    space_file = tmp_path / "p.toml"
    space_file.write_text('[[family]]\narch = "pipeline"\nsplit = [[2, 3]]\nunit_us = [25.0, 12.5]\n'
                          'algorithm = ["actc/thesis"]\nlag_mode = ["literal", "compensated"]\n')
    cands = candidates(load_space(str(space_file)), "puma600")
    assert [c.name for c in cands] == [
        "pipeline_split2-3_25us_actc-thesis-literal", "pipeline_split2-3_25us_actc-thesis-compensated",
        "pipeline_split2-3_12.5us_actc-thesis-literal", "pipeline_split2-3_12.5us_actc-thesis-compensated"]
    data = tomllib.loads(cands[1].text)
    assert data["lag_mode"] == "compensated" and data["unit_us"] == 25.0 and data["robot"] == "puma600"
    assert [[g["processors"] for g in m["group"]] for m in data["module"]] == [[1, 2], [1, 3]]
    assert [[g["steps"] for g in m["group"]] for m in data["module"]] == [[["1"], ["2"]],
                                                                         [["3", "4", "5", "6"], ["7i", "7ii", "7iii"]]]


def test_toml_text_reads_back():
    data = {"arch": "pipeline", "name": "x", "unit_us": 6.25, "pes": 3, "flag": True, "count": ["a", "b"],
            "quote": 'say "hi"', "module": [{"name": "m1", "group": [{"steps": ["1"], "processors": 2}]}]}
    assert tomllib.loads(toml_text(data)) == data


def test_restrict_replaces_widths_units_and_algorithms():
    space = load_space("default")
    narrow = restrict(space, kinds=["array", "dual-rate"], unit_us=[10.0], processors=[3])
    assert {f.kind for f in narrow.families} == {"array", "dual-rate"}
    for fam in narrow.families:
        assert fam.dims["unit_us"] == [10.0]
        assert fam.dims.get("pes", fam.dims.get("id_pes")) == [3]
    from archsim.loop.algorithm import Algorithm

    only = restrict(space, algorithm=Algorithm("actc-predict", "kalman"))
    cands = candidates(only, "puma600", check_hosting=True)
    assert cands and {c.algorithm for c in cands} == {"actc-predict/kalman"}
    mode = restrict(space, lag_mode="compensated")
    assert {a.lag_mode for f in mode.families for a in f.algorithms} == {"compensated"}


def test_cost_counts_thesis_speed_processors():
    assert cost(7, 25.0) == 7.0
    assert cost(7, 12.5) == 14.0
    assert math.isclose(cost(7, 110.0), 7 * 25 / 110)


def _r(name, c, e, diverged=False):
    return {"config": name, "cost": c, "max_abs_error_rad": e, "diverged": diverged, "speed_m_s": 1.0,
            "verdict": "fails" if diverged or e > 0.2 else ("tracks" if e <= 0.05 else "degraded")}


def test_choose_and_pareto_by_hand():
    import pandas as pd

    rows = [_r("a", 1.0, 0.004, diverged=True), _r("b", 2.0, 0.3), _r("c", 3.0, 0.08), _r("d", 3.0, 0.06),
            _r("e", 5.0, 0.04), _r("f", 5.0, 0.03), _r("g", 8.0, 0.035), _r("h", 9.0, 0.01)]
    assert [r["config"] for r in pareto(rows)] == ["b", "d", "f", "h"]    # a diverged: off the front
    choice = choose(pd.DataFrame(rows), 1.0, 0.05)
    assert choice["found"] and choice["best"]["config"] == "f"            # cheapest within 0.05; tie -> smaller error
    assert choice["next_cheaper"]["config"] == "d"                        # cost 3, the better of the two
    none = choose(pd.DataFrame(rows), 1.0, 0.001)
    assert not none["found"] and none["best"]["config"] == "h"            # the smallest error, not the diverged one


def test_one_cycle_rule_reads_the_second_half():
    assert cycle_of([0] * 10) == 1
    assert cycle_of([9, 9, 9, 9, 4, 5, 6, 3, 4, 5, 6, 3, 4, 5, 6, 3]) == 4
    assert cycle_of(list(range(20))) is None
    # one limit, the Timing's: a cycle longer than MAX_CYCLE is no pattern, for recommend as for the Timing
    long = [k % (MAX_CYCLE + 1) for k in range(8 * (MAX_CYCLE + 1))]
    assert cycle_of(long) is None and steady_pattern(long) == (MAX_CYCLE, ())
    assert steady_pattern([9, 9, 9, 9, 4, 5, 6, 3, 4, 5, 6, 3, 4, 5, 6, 3]) == (6, (4, 5, 6, 3))


def test_robust_texts():
    assert robust_texts(["default"], {}) == {"plant.noise_rad": ("--robust plant.noise_rad", "0,0.001"),
                                             "plant.payload_kg": ("--robust plant.payload_kg", "0,5"),
                                             "model.scale": ("--robust model.scale", "0.8,1")}
    assert robust_texts(["noise=0,0.001;seed=0:2"], {}) == {"plant.noise_rad": ("--robust noise", "0,0.001"),
                                                            "seed": ("--robust seed", "0:2")}
    with pytest.raises(ConfigError, match="given twice"):
        robust_texts(["payload=0,5", "plant.payload_kg=1"], {})


def test_on_dask_the_same_recommendation_as_in_this_process(tmp_path):
    space = tmp_path / "two.toml"
    space.write_text('name = "two"\n[[family]]\narch = "dual-rate"\nid_pes = [1, 2]\nunit_us = 6.25\n'
                     'algorithm = ["actc/kalman"]\n')
    outs = []
    for workers in ("0", "1"):
        code, out, err = _cli(["recommend", "--space", str(space), "--speeds", "1.25", "--json", "--workers", workers,
                               "--quiet", "--store", str(tmp_path / f"store{workers}")])
        assert code in (0, NOTHING_MEETS), err     # neither meets 0.05 rad (0.053 rad): the same exit both ways
        assert "(2 computed" in err
        outs.append((code, json.loads(out)))
    assert outs[0] == outs[1]
