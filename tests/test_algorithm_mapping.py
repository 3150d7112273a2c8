"""Algorithm and architecture, one job: the DES schedules exactly what the closed loop then runs.

Every architecture file names the algorithm it was built for; ``--algorithm``
(or ``--controller``/``--identifier``/``--lag-mode``) maps another one onto it,
and one it cannot host is a clear error naming both.
"""

import json
import numpy as np
import pytest

from archsim.arch import load_config
from archsim.cli import main
from archsim.errors import ConfigError
from archsim.runner.jobs import ArchSpec, make_job, resolve_arch
from archsim.loop.algorithm import Algorithm
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from archsim.workloads import ROOT as WORKLOADS

SHIPPED = sorted(p.stem for p in (WORKLOADS / "architectures").glob("*.toml"))
BUILT_FOR = {  # what each file says it was built for (docs/architectures.md)
    "array_newest": "actc/thesis", "array_thesis": "actc/thesis", "dual_rate_craig": "ct",
    "dual_rate_identifier": "actc/thesis", "hierarchy_puma560": "pid", "pipeline_compensated": "actc/thesis",
    "pipeline_thesis": "actc/thesis", "uniprocessor": "actc/thesis", "uniprocessor_separate": "actc/thesis",
    "array_shared": "actc/kalman-shared", "array_shared_law_on_pes": "actc/kalman-shared",
    "per_joint_pidc": "pidc", "per_joint_gstc": "gstc", "per_joint_ppst": "ppst", "per_joint_dapc": "dapc",
    "array_capc": "capc", "array_alc": "alc",
}


def test_every_shipped_file_names_its_algorithm():
    assert set(SHIPPED) == set(BUILT_FOR)
    for name in SHIPPED:
        assert load_config(name).algorithm.name == BUILT_FOR[name], name
    assert load_config("pipeline_thesis").algorithm.lag_mode == "literal"
    assert load_config("pipeline_compensated").algorithm.lag_mode == "compensated"


@pytest.mark.parametrize("name", SHIPPED)
def test_the_graphs_the_des_scheduled_are_the_graphs_the_loop_ran(name):
    job = make_job(LoopConfig(speed_m_s=1.5), ArchSpec(name, samples=20))
    sched = json.loads(job.arch_columns["schedule_json"])
    alg = Algorithm.of(job.loop)
    assert alg.name == BUILT_FOR[name] == job.arch_columns["algorithm"]
    n = load_config(name).n
    # The DES side: every step of each of the algorithm's graphs is a task of the plan, nothing else is.
    expected = {"control": list(alg.control_graph(n).names)}
    if alg.identifier_graph(n) is not None:
        expected["identifier"] = list(alg.identifier_graph(n).names)
    got = sched["scheduled_steps"]
    assert set(got) == set(expected) and sched["scheduled"] == alg.graph_names()
    for role, steps in expected.items():
        assert got[role] == steps, (role, got[role])
    # The loop side: the run's controller and identifier are those plug-ins; the identifier updated
    # (finite gains) exactly when its graph was scheduled.
    run = simulate(job.loop)
    assert job.loop.controller == alg.controller
    identified = bool(np.isfinite(run.gain).any())
    assert identified == ("identifier" in got)
    if "identifier" in got:
        assert job.loop.identifier == alg.identifier and job.loop.resolved_lag_mode() == alg.lag_mode
    # The arm is the file's: the hierarchy is the PUMA 560's controller and runs the PUMA 560.
    cfg = load_config(name)
    assert job.loop.robot == (cfg.robot or "puma600")
    assert job.loop.resolved_trajectory() == (cfg.trajectory or "thesis")


@pytest.mark.parametrize("arch, algorithm, why", [
    ("hierarchy_puma560", "actc/kalman", "pid"),
    ("dual_rate_craig", "actc/kalman", "no processor for actc/kalman (compensated)'s identifier"),
    ("hierarchy_puma560", "ct", "pid"),
    ("dual_rate_craig", "pid", "model terms"),
    ("array_thesis", "ct", "computes no identifier update"),
    ("pipeline_thesis", "actc/frozen", "computes no identifier update"),
    ("per_joint_pidc", "actc/kalman", "decentralized"),
    ("per_joint_pidc", "pid", "decentralized"),
])
def test_an_algorithm_an_architecture_cannot_host_exits_2_naming_both(arch, algorithm, why, capsys, tmp_path):
    with pytest.raises(ConfigError) as err:
        resolve_arch(ArchSpec(arch).with_overrides(Algorithm.parse(algorithm).loop_values()))
    assert arch in str(err.value) and algorithm.split(" ")[0] in str(err.value) and why in str(err.value)
    store = tmp_path / "store"
    assert main(["compare", arch, "--algorithm", algorithm, "--speeds", "1.5", "--workers", "0",
                 "--store", str(store)]) == 2
    line = capsys.readouterr().err.strip().splitlines()
    assert len(line) == 1 and arch in line[0] and algorithm in line[0] and "--algorithm" in line[0]
    assert not store.exists()


def test_another_algorithm_mapped_onto_an_architecture_is_scheduled_and_run():
    own = resolve_arch(ArchSpec("uniprocessor_separate"))
    ct = resolve_arch(ArchSpec("uniprocessor_separate", controller="ct"))
    assert json.loads(own.columns["scheduled"]) == ["identifier", "control"]
    assert json.loads(ct.columns["scheduled"]) == ["control"]
    assert ct.loop_values["controller"] == "ct" and "identifier" not in ct.loop_values
    # computed torque's model every sample (RNEA + CRBA, 1458 mult + 1158 add for n = 6) takes ~33 ms of a
    # 25 us-a-unit CPU: it does not fit the 16 ms sample, so the torque falls further behind and the machine
    # cannot keep up: no Timing, no delay made up (Craig's dual rate is the answer: dual_rate_craig)
    assert ct.columns["deadline_met"] is False and ct.columns["keeps_up"] is False
    assert ct.columns["drift_s"] > 0.016 and ct.columns["latency_s"] is None
    assert ct.timing.control_delay_s == 0 and ct.timing.source.endswith("cannot keep up, not simulated")
    assert resolve_arch(ArchSpec("dual_rate_craig")).columns["deadline_met"] is True
    kalman = resolve_arch(ArchSpec("array_thesis", identifier="kalman"))
    assert kalman.loop_values["identifier"] == "kalman" and kalman.loop_values["identifier.lag_mode"] == "compensated"
    assert kalman.columns["algorithm"] == "actc/kalman"
    # the default identifier costs 3.7x the thesis's RLS per update: the array at 25 us misses its deadline
    assert not kalman.columns["deadline_met"] and resolve_arch(ArchSpec("array_thesis")).columns["deadline_met"]
    # an identifier asked of a controller that has none is an error, not a silent drop
    with pytest.raises(ConfigError, match="--identifier"):
        resolve_arch(ArchSpec("dual_rate_craig", identifier="thesis"))


def test_run_arch_runs_the_files_algorithm_and_arm(capsys):
    assert main(["run", "--arch", "hierarchy_puma560", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["controller"], s["robot"], s["config"]["trajectory"]) == ("pid", "puma560", "puma560")
    assert s["config"]["timing"]["period_s"] == 0.000875
    assert main(["run", "--arch", "array_newest", "--algorithm", "actc/kalman", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["controller"], s["identifier"], s["config"]["lag_mode"]) == ("actc", "kalman", "compensated")
    # the filter bank does not keep up: that is the result, with no lag or Timing made up from the schedule
    assert s["verdict"] == "cannot keep up" and s["config"]["timing"] is None and s["drift_s"] > 0


MAPPED = [(name, None) for name in SHIPPED if name != "hierarchy_puma560"] + [
    ("array_thesis", "actc/kalman"), ("array_thesis", "actc/kalman:literal"), ("array_thesis", "actc/thesis:compensated"),
    ("pipeline_thesis", "actc/kalman"), ("uniprocessor", "ct"), ("uniprocessor", "actc/frozen"),
    ("uniprocessor_separate", "pid-gravity"), ("dual_rate_identifier", "actc/kalman"), ("dual_rate_craig", "actc/frozen"),
]


@pytest.mark.parametrize("name, algorithm", MAPPED)
def test_the_processors_do_all_of_the_algorithms_work_and_no_more(name, algorithm):
    """Summed over processors, one sample's compute tasks cost exactly the graphs' totals (no step dropped,
    no share rounded away): the identifier's stages, and the control law's (servo + model for the dual rate)."""
    from archsim.arch import build_plan

    cfg = load_config(name)
    if algorithm is not None:
        text, _, mode = algorithm.partition(":")
        cfg = cfg.with_algorithm(Algorithm.parse(text, mode or None))
    plan = build_plan(cfg)
    alg = cfg.algorithm
    control_stages = {"control", "servo", "model"}
    work = {"identifier": 0.0, "control": 0.0}
    for st in plan.stages:
        for t in st.tasks:
            if t.activity == "compute":
                work["control" if st.name in control_stages else "identifier"] += t.duration_us
    g_id = alg.identifier_graph(cfg.n)
    assert work["identifier"] == pytest.approx(cfg.ops.cost_us(g_id.total) if g_id is not None else 0.0, rel=1e-12)
    assert work["control"] == pytest.approx(cfg.ops.cost_us(alg.control_graph(cfg.n).total), rel=1e-12)
