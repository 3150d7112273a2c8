"""Fuzzed configs (hypothesis): valid ones run to a result, invalid files always give the one-line error.

1. Random valid closed loops (PUMA 560, three joints, for speed: every
   controller, identifier, lag within the run, lag patterns, reduced rates in
   both readings, delays, dual rate, payload, friction, noise, model scale,
   gains, identifier settings, both engines) run to a result whose verdict is
   tracks / degraded / fails and, if it diverged, says why; never an exception.
2. Random invalid files, made by mutating one thing of a shipped file (drop
   a required key, add an unknown key, a wrong type, a non-finite number, a
   value below or above its range, a joint target beyond the robot's limit, a
   TOML syntax error), fed to ``archsim check``, ``run``, and ``schedule``:
   exit 2, exactly one stderr line naming the file and the mutated key, no
   traceback, nothing written in the output directory.

The counts of examples tried are printed (``pytest -s``) and asserted.
"""

from __future__ import annotations

import itertools
import json
import math
import tempfile
import tomllib
from collections import Counter
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from archsim import schema
from archsim.experiments import claims
from archsim.arch.kinds import architecture_table
from archsim.cli import main
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from oracle_loop import run_oracle
from archsim.loop.metrics import VERDICTS
from archsim.loop.timing import Timing
from archsim.workloads import ROOT as WORKLOADS

COUNTS: Counter = Counter()
_DIR = Path(tempfile.mkdtemp(prefix="archsim-fuzz-configs-"))
_SERIAL = itertools.count()


# -- 1. valid closed loops ----------------------------------------------------------------------

@st.composite
def timings(draw) -> Timing:
    period = draw(st.sampled_from([0.004, 0.008, 0.016, 0.02]))
    kw = {"period_s": period}
    if draw(st.booleans()):
        kw["lag_per_sample"] = tuple(draw(st.lists(st.integers(0, 6), min_size=1, max_size=5)))
    else:
        kw["lag_samples"] = draw(st.integers(0, 8))
    kw["id_every"] = draw(st.integers(1, 5))
    kw["id_mode"] = draw(st.sampled_from(["skip", "period"]))
    kw["control_delay_s"] = draw(st.one_of(st.just(0.0), st.floats(0.0, 2.5 * period)))
    kw["model_every"] = draw(st.integers(1, 4))
    return Timing(**kw)


@st.composite
def loop_configs(draw) -> LoopConfig:
    log = lambda lo, hi: st.floats(lo, hi).map(lambda e: 10.0**e)  # noqa: E731 - a log-uniform float
    return LoopConfig(
        robot="puma560", trajectory="puma560",
        speed_m_s=draw(st.one_of(st.none(), st.floats(0.2, 5.0))),
        # every registered plug-in (the default controller drawn twice as often)
        controller=draw(st.sampled_from([registry.DEFAULT_CONTROLLER] + [p.name for p in registry.controllers()])),
        identifier=draw(st.sampled_from([p.name for p in registry.identifiers()])),
        timing=draw(timings()),
        payload_kg=draw(st.one_of(st.just(0.0), st.floats(0.0, 20.0))),
        model_scale=draw(st.floats(0.5, 2.0)),
        friction_nms_rad=draw(st.one_of(st.just(0.0), st.floats(0.0, 10.0))),
        noise_rad=draw(st.one_of(st.just(0.0), st.floats(0.0, 0.005))),
        seed=draw(st.integers(0, 2**32)),
        omega_rad_s=draw(st.floats(2.0, 40.0)),
        id_input=draw(st.sampled_from(["applied", "computed"])),
    ).with_values({
        "identifier.thesis.alpha": draw(log(-10.0, -3.0)),
        "identifier.thesis.lambda": draw(st.floats(0.5, 1.0)),
        "identifier.kalman.q_factor": draw(st.one_of(st.just(100.0), log(-2.0, 6.0))),
        "identifier.kalman.r_factor": draw(st.one_of(st.just(1.0), log(-2.0, 2.0))),
    })


def test_random_valid_configs_run_to_a_result_or_a_classified_failure():
    outcomes: Counter = Counter()

    @settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(cfg=loop_configs())
    def prop(cfg):
        result = simulate(cfg)
        s = result.summary()
        assert s["verdict"] in VERDICTS
        if s["diverged_at_s"] is not None:
            assert s["verdict"] == "fails"
            assert isinstance(s["failure"], str) and s["failure"]
            assert 0.0 <= s["diverged_at_s"] <= result.t_s[-1] + 1e-12
        else:
            assert s["failure"] is None
            assert len(result.t_s) == len(result.q_des_rad)
            assert math.isfinite(s["max_abs_error_rad"])
        json.dumps(s)  # a store row: JSON-ready
        COUNTS["valid configs"] += 1
        outcomes[s["failure"] or s["verdict"]] += 1

    prop()
    print(f"\nvalid configs: {COUNTS['valid configs']} run; outcomes {dict(outcomes)}")
    assert COUNTS["valid configs"] >= 60


def test_random_valid_sweep_point_keeps_its_oracle_agreement():
    """A fuzzed ACTC config gives the same run in the kernel and the oracle loop (bitwise, as tests/test_loop_kernel.py)."""

    @settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(cfg=loop_configs())
    def prop(cfg):
        cfg = replace(cfg, controller="actc")
        fast, ref = simulate(cfg), run_oracle(cfg)
        assert (fast.failure, fast.diverged_at_s) == (ref.failure, ref.diverged_at_s)
        assert (fast.q_rad == ref.q_rad).all()
        COUNTS["oracle pairs"] += 1

    prop()
    print(f"\noracle pairs: {COUNTS['oracle pairs']}")
    assert COUNTS["oracle pairs"] >= 12


# -- 2. invalid files ---------------------------------------------------------------------------

SOURCES = {
    "robot": ["robots/puma560.toml", "robots/puma600.toml"],
    "trajectory": ["trajectories/puma560.toml", "trajectories/thesis.toml"],
    "architecture": sorted(f"architectures/{p.name}" for p in (WORKLOADS / "architectures").glob("*.toml")),
    "experiment": ["experiments/thesis.toml"],
}
ROBOT_FOR = {"trajectories/puma560.toml": "puma560", "trajectories/thesis.toml": "puma600"}


def toml_value(v) -> str:
    """A TOML value: dicts as inline tables (equivalent to [[tables]] for tomllib)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_text(d: dict) -> str:
    return "".join(f"{json.dumps(k)} = {toml_value(v)}\n" for k, v in d.items())


def table_of(file_type: str, data: dict) -> dict:
    if file_type == "experiment":
        return claims.EXPERIMENT
    return architecture_table(data["arch"]) if file_type == "architecture" else schema.SCHEMAS[file_type]


def entries(data: dict, table: dict, path: tuple = ()):
    """(path, Key, value) of every key present, recursing into tables; path entries are names or indices."""
    for name, key in table.items():
        if name not in data:
            continue
        yield path + (name,), key, data[name]
        if key.type == "table":
            yield from entries(data[name], key.table, path + (name,))
        elif key.type == "tables":
            for i, row in enumerate(data[name]):
                yield from entries(row, key.table, path + (name, i))


def tables_in(data: dict, table: dict, path: tuple = ()):
    """(path, table schema, the dict) of the file and every nested table."""
    yield path, table, data
    for name, key in table.items():
        if name in data and key.type == "table":
            yield from tables_in(data[name], key.table, path + (name,))
        elif name in data and key.type == "tables":
            for i, row in enumerate(data[name]):
                yield from tables_in(row, key.table, path + (name, i))


def dotted(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def get_parent(data, path):
    for p in path[:-1]:
        data = data[p]
    return data


def bad_values(key: schema.Key, value, draw) -> list:
    """Values the key must reject (wrong type, non-finite, out of range); empty if none fits."""
    wrong_type = {"number": ["1.5", True, [1.0]], "integer": [1.5, True, "3"], "string": [3, 1.5, ["x"]],
                  "choice": [7, "no-such-choice", True], "auto_or_int": ["never", 1.5, True],
                  "vector": ["x", 3, []], "table": [3, "x"], "tables": [3, []]}[key.type]
    out = list(wrong_type)
    if key.type == "number":
        out += [math.nan, math.inf, -math.inf]
    if key.type in ("number", "integer", "auto_or_int") and key.low is not None:
        below = key.low - draw(st.integers(1, 10**6))
        out.append(below if key.type != "number" else float(below))
        if key.low_open:
            out.append(key.low if key.type != "number" else float(key.low))
    if key.type in ("number", "integer", "auto_or_int") and key.high is not None:
        out.append(int(key.high) + draw(st.integers(1 if not key.high_open else 0, 10**6)))
    return out


@st.composite
def mutated_files(draw):
    """(file_type, source, TOML text, the key the error must name, the line of a syntax error or None)."""
    file_type = draw(st.sampled_from(list(SOURCES)))
    source = draw(st.sampled_from(SOURCES[file_type]))
    data = tomllib.loads((WORKLOADS / source).read_text())
    table = table_of(file_type, data)
    how = draw(st.sampled_from(["drop", "unknown", "bad value", "bad element", "joint limit", "syntax"]))
    present = list(entries(data, table))
    required = [(p, k) for p, k, _ in present if k.required]
    vectors = [(p, k, v) for p, k, v in present if k.type == "vector"]
    if (how == "bad element" and not vectors) or (how == "joint limit" and file_type not in ("robot", "trajectory")):
        how = "syntax"
    if how == "drop":
        path, _ = draw(st.sampled_from(required))
        del get_parent(data, path)[path[-1]]
        return file_type, source, toml_text(data), dotted(path), None
    if how == "unknown":
        path, _, d = draw(st.sampled_from(list(tables_in(data, table))))
        name = draw(st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True).filter(lambda s: s not in d))
        d[name] = draw(st.sampled_from([1, 2.5, "x", True, [1, 2]]))
        return file_type, source, toml_text(data), dotted(path + (name,)), None
    if how == "bad value":
        path, key, value = draw(st.sampled_from([e for e in present if e[0] != ("arch",)]))
        get_parent(data, path)[path[-1]] = draw(st.sampled_from(bad_values(key, value, draw)))
        return file_type, source, toml_text(data), dotted(path), None
    if how == "bad element":
        path, key, value = draw(st.sampled_from(vectors))
        i = draw(st.integers(0, len(value) - 1))
        bad = [{"number": "x", "integer": 1.5, "string": 3}[key.item], True]
        if key.item == "number":
            bad += [math.nan, math.inf]
        if key.low is not None and key.item != "string":
            bad.append(key.low - 1 if key.item == "integer" else float(key.low) - draw(st.floats(1e-3, 1e6)))
        if key.choices:
            bad.append("no-such-step")
        value[i] = draw(st.sampled_from(bad))
        return file_type, source, toml_text(data), f"{dotted(path)}[{i}]", None
    if how == "joint limit":
        if file_type == "robot":  # q_min above q_max
            i = draw(st.integers(0, len(data["link"]) - 1))
            data["link"][i]["q_min_deg"] = data["link"][i]["q_max_deg"] + draw(st.floats(0.0, 360.0))
            return file_type, source, toml_text(data), f"link[{i}].q_min_deg", None
        from archsim.dynamics.robot import load_robot

        arm = load_robot(ROBOT_FOR[source])
        key = draw(st.sampled_from(["q_start_deg", "q_end_deg"]))
        i = draw(st.integers(0, arm.n - 1))
        lo, hi = math.degrees(arm.q_min_rad[i]), math.degrees(arm.q_max_rad[i])
        data[key][i] = draw(st.one_of(st.floats(hi + 0.01, hi + 720.0), st.floats(lo - 720.0, lo - 0.01)))
        return file_type, source, toml_text(data), f"{key}[{i}]", None
    # A TOML syntax error on a chosen line of the shipped text.
    lines = (WORKLOADS / source).read_text().splitlines()
    at = draw(st.integers(0, len(lines)))
    junk = draw(st.sampled_from(["= 1", "key = ", "[table", 'x = "unclosed', "a = 1 b = 2", "[[]]"]))
    lines.insert(at, junk)
    return file_type, source, "\n".join(lines) + "\n", "toml", at + 1


def commands_for(file_type: str, source: str, path: Path, out: Path) -> list[list[str]]:
    """CLI invocations that read the file: check, and the command that would use it."""
    cmds = [["check", "--file-type", file_type, str(path)]]
    if file_type == "robot":
        traj = "puma560" if "560" in source else "thesis"
        cmds.append(["run", "--robot", str(path), "--trajectory", traj, "--plot", str(out / "e.png"), "--json"])
    elif file_type == "trajectory":
        robot = ROBOT_FOR[source]
        cmds[0] += ["--robot", robot]
        cmds.append(["run", "--robot", robot, "--trajectory", str(path), "--plot", str(out / "e.png")])
    elif file_type == "architecture":
        cmds.append(["schedule", str(path), "--gantt", str(out / "g.png"), "--samples", "3"])
    return cmds


def test_random_invalid_files_give_one_line_naming_file_and_key(capsys):
    hows: Counter = Counter()

    @settings(max_examples=300, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
    @given(case=mutated_files())
    def prop(case):
        file_type, source, text, key, line = case
        n = next(_SERIAL)
        path = _DIR / f"bad{n}.toml"  # a new name each time: the loop caches contexts by name
        path.write_text(text)
        out = _DIR / f"out{n}"
        out.mkdir()
        for args in commands_for(file_type, source, path, out):
            capsys.readouterr()
            try:
                code = main(args)
            except SystemExit as exc:  # argparse
                code = exc.code
            got = capsys.readouterr()
            lines = got.err.splitlines()
            assert code == 2, (args, text, got.err, got.out)
            assert len(lines) == 1, (args, got.err)
            assert lines[0].startswith("archsim: error: ") and "Traceback" not in got.err
            where = f"{path}:{line}: " if line else f"{path}: "
            assert where in lines[0], (lines[0], where)
            assert f"{key} = " in lines[0], (lines[0], key, text)
            assert got.out == ""
            assert not any(out.iterdir())
            COUNTS["invalid-file invocations"] += 1
        COUNTS["invalid files"] += 1
        hows[(file_type, "syntax" if line else key.split("[")[0].split(".")[-1])] += 1

    prop()
    file_types = Counter(k for k, _ in hows.elements())
    print(f"\ninvalid files: {COUNTS['invalid files']} ({dict(file_types)}), "
          f"{COUNTS['invalid-file invocations']} CLI invocations, {len(hows)} distinct (file_type, key)")
    assert COUNTS["invalid files"] >= 300 and set(file_types) == set(SOURCES)
