"""Ensembles over last-bit perturbations (docs/spread.md): members, their spread, the marginal verdict, the CLI."""

import json

import numpy as np
import pandas as pd
import pytest

from archsim.arch.config import ARCH_DIR
from archsim.cli import main
from archsim.experiments.compare import compare
from archsim.report.comparison import verdict_grid
from archsim.runner.distributed import Executor, run_jobs
from archsim.runner.ensemble import collapse, member_jobs
from archsim.runner.jobs import make_job
from archsim.runner.store import ResultStore
from archsim.loop.config import LoopConfig
from archsim.loop.ensemble import figures, member_config, start_offsets, start_state, summaries_figures
from archsim.loop.metrics import ensemble_verdict, verdict
from archsim.loop.params import MAX_ENSEMBLE
from archsim.loop.run import setup, simulate
from tests.oracle_loop import run_oracle
from tests.spread import spread_rtol

SERIAL = Executor(workers=0, progress=False)


def exit_code(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def members_of(cfg, k):
    return [simulate(member_config(cfg, i)).summary() for i in range(k)]


# --- the verdict of an ensemble -----------------------------------------------------------------

def test_a_constructed_ensemble_across_a_threshold_is_marginal_naming_both_verdicts():
    errors = [0.0495, 0.0499, 0.0501, 0.0498]  # straddles tracks <= 0.05 rad
    verdicts = [verdict(e, False) for e in errors]
    f = figures(errors, [0.01] * 4, verdicts, [False] * 4)
    assert (f["verdict"], f["straddles"]) == ("marginal", ["tracks", "degraded"])
    assert (f["max_abs_error_rad"]["min"], f["max_abs_error_rad"]["max"]) == (0.0495, 0.0501)
    assert f["max_abs_error_rad"]["median"] == pytest.approx(0.04985)
    # The same spread inside one verdict is that verdict; a diverged member among tracking ones straddles both ends.
    assert ensemble_verdict([verdict(e - 0.01, False) for e in errors]) == ("tracks", ())
    assert ensemble_verdict(["tracks", "fails", "degraded"]) == ("marginal", ("tracks", "fails"))
    assert ensemble_verdict([verdict(0.19, False), verdict(0.21, False)]) == ("marginal", ("degraded", "fails"))


def test_a_table_of_members_collapses_to_one_marginal_row_and_the_grid_says_so():
    rows = [{"config": "a", "speed_m_s": 1.5, "max_abs_error_rad": e, "rms_worst_rad": 0.01, "verdict": verdict(e, False),
             "diverged_at_s": np.nan, "stopped_by": None, "member": i} for i, e in enumerate([0.0503, 0.0497, 0.0502])]
    one = collapse(pd.DataFrame(rows), 3)
    assert len(one) == 1 and "member" not in one.columns
    row = one.iloc[0]
    assert (row["verdict"], row["straddles"], row["ensemble"]) == ("marginal", "tracks/degraded", 3)
    assert row["max_abs_error_rad"] == 0.0503  # member 0's, the plain run's
    assert (row["max_abs_error_min"], row["max_abs_error_max"]) == (0.0497, 0.0503)
    assert "0.050 (0.050-0.050) marginal tracks/degraded" in verdict_grid(one).iloc[0]["1.5 m/s"]


# --- members --------------------------------------------------------------------------------------

def test_member_0_is_the_plain_run_and_every_member_moves_q0_by_a_few_ulps_drawn_from_its_index_alone():
    cfg = LoopConfig(speed_m_s=1.25)
    assert member_config(cfg, 0) is cfg
    plain = simulate(cfg).summary()
    first = members_of(cfg, 3)
    assert first[0]["max_error_rad"] == plain["max_error_rad"] and first[0]["config"] == plain["config"]
    q0 = setup(cfg).ctx.q_des[0]
    for i in (1, 2, 7):
        k = start_offsets(len(q0), i)
        assert np.all((np.abs(k) >= 1) & (np.abs(k) <= 4))
        assert np.array_equal(k, start_offsets(len(q0), i))  # deterministic
        moved = setup(member_config(cfg, i)).q0
        assert np.all(moved != q0) and np.all(np.abs(moved - q0) <= 4.5 * np.spacing(np.maximum(np.abs(q0), 1.0)))
    assert not np.array_equal(start_offsets(6, 1), start_offsets(6, 2))
    assert np.array_equal(start_state(q0, 0), q0)
    # The oracle loop starts from the same perturbed state: bit for bit equal for a member too.
    member = member_config(LoopConfig(speed_m_s=1.25), 5)
    assert np.array_equal(run_oracle(member).q_rad, simulate(member).q_rad)
    # A member is a function of its index, not of the ensemble's size; they differ from each other.
    again = members_of(cfg, 3)
    assert [s["max_error_rad"] for s in again] == [s["max_error_rad"] for s in first]
    assert len({s["max_abs_error_rad"] for s in first}) == 3


def test_member_jobs_are_keyed_by_their_index_and_a_stored_member_is_reused(tmp_path):
    def jobs_of(cfg):
        return [make_job(cfg.with_values({"speed_m_s": s})) for s in (1.25, 4.25)]

    base = LoopConfig()
    four, eight = member_jobs(jobs_of, base, 4), member_jobs(jobs_of, base, 8)
    assert [j.key for j in four] == [j.key for j in eight[:8]]
    assert len({j.key for j in eight}) == 16
    assert [j.key for j in four[:2]] == [j.key for j in jobs_of(base)]  # member 0: the plain run's key
    store = ResultStore(tmp_path / "store")
    run_jobs(four, store, SERIAL)
    df = run_jobs(eight, store, SERIAL)
    assert (df.attrs["reused"], df.attrs["computed"]) == (8, 8)
    assert df["member"].tolist() == [i for i in range(8) for _ in range(2)]


# --- a real ensemble across 0.05 rad ----------------------------------------------------------------

def straddling_config():
    """A real config whose 16 members straddle 0.05 rad: the default loop at 1.5 m/s with a slow servo, w
    scanned where max |e| crosses 0.05 rad (it spreads by ~3 % there: docs/spread.md)."""
    for omega in np.round(np.arange(3.85, 4.10, 0.025), 3):
        cfg = LoopConfig(speed_m_s=1.5, omega_rad_s=float(omega))
        f = summaries_figures(members_of(cfg, 16))
        if f["verdict"] == "marginal":
            return cfg, f
    raise AssertionError("no w in 3.85..4.075 rad/s gives a marginal ensemble at 1.5 m/s")


def test_a_real_ensemble_that_straddles_005_rad_is_marginal_in_run_and_compare_tables(capsys, tmp_path):
    cfg, f = straddling_config()
    e = f["max_abs_error_rad"]
    assert e["min"] <= 0.05 < e["max"] and f["straddles"] == ["tracks", "degraded"]
    omega = f"{cfg.omega_rad_s:g}"
    assert main(["run", "--speed", "1.5", "--omega", omega, "--ensemble", "16", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["verdict"] == "marginal" and s["ensemble"]["straddles"] == ["tracks", "degraded"]
    assert s["ensemble"]["max_abs_error_rad"] == e
    assert main(["run", "--speed", "1.5", "--omega", omega, "--ensemble", "16"]) == 0
    text = capsys.readouterr().out
    assert "verdict            marginal (tracks / degraded: the members straddle a threshold)" in text
    assert f"range {e['min']:.4f}-{e['max']:.4f} rad" in text


# --- K = 1 unchanged; compare ---------------------------------------------------------------------------

def without_wall(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith("wall") and '"wall_s"' not in line)


@pytest.mark.parametrize("fmt", ["--json", None])
def test_ensemble_1_is_todays_run_output(capsys, fmt):
    flags = [fmt] if fmt else []
    assert main(["run", "--speed", "1.25", *flags]) == 0
    plain = capsys.readouterr().out
    assert main(["run", "--speed", "1.25", "--ensemble", "1", *flags]) == 0
    assert without_wall(capsys.readouterr().out) == without_wall(plain)
    assert "ensemble" not in plain


def test_compare_ensemble_1_is_todays_table_and_k_members_give_the_same_numbers_serial_or_on_dask(capsys, tmp_path):
    # At the thesis's 25 us the array cannot keep up with the Kalman identifier (nothing is simulated); a unit
    # of 6.25 us (recommend's cheapest tracking array) keeps up, so the members are runs.
    arch = tmp_path / "array_fast.toml"
    arch.write_text((ARCH_DIR / "array_newest.toml").read_text().replace("unit_us = 25.0", "unit_us = 6.25")
                    .replace('name = "array_newest"', 'name = "array_fast"'))
    args = ["compare", str(arch), "--speeds", "1.25,4.25", "--algorithm", "actc/kalman", "--quiet"]
    assert main(args + ["--store", str(tmp_path / "a"), "--workers", "0", "--format", "csv"]) == 0
    plain = capsys.readouterr().out
    assert main(args + ["--store", str(tmp_path / "b"), "--workers", "0", "--format", "csv", "--ensemble", "1"]) == 0
    assert capsys.readouterr().out == plain
    serial = compare([str(arch)], tmp_path / "c", [1.25, 4.25], LoopConfig(), SERIAL, overrides={
        "controller": "actc", "identifier": "kalman"}, ensemble=4)
    dask = compare([str(arch)], tmp_path / "d", [1.25, 4.25], LoopConfig(), Executor(workers=2, progress=False),
                   overrides={"controller": "actc", "identifier": "kalman"}, ensemble=4)
    cols = ["max_abs_error_rad", "verdict", "max_abs_error_median", "max_abs_error_min", "max_abs_error_max"]
    assert serial[cols].equals(dask[cols])
    assert serial["max_abs_error_rad"].tolist() == pd.read_csv(pd.io.common.StringIO(plain))["max_abs_error_rad"].tolist()
    assert (serial["ensemble"] == 4).all()
    assert main(args + ["--store", str(tmp_path / "c"), "--workers", "0", "--ensemble", "4"]) == 0
    table = capsys.readouterr().out
    assert f"({serial['max_abs_error_min'][0]:.3f}-{serial['max_abs_error_max'][0]:.3f})" in table


# --- bad values ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("command", [["run"], ["compare", "array_thesis", "--workers", "0"],
                                     ["recommend", "--workers", "0"]])
@pytest.mark.parametrize("value", ["0", "-1", "x", str(MAX_ENSEMBLE + 1), "2.5"])
def test_bad_ensemble_values_exit_2_with_one_line(command, value, capsys, tmp_path):
    code = exit_code([*command, "--ensemble", value, "--store", str(tmp_path / "s")] if command[0] != "run"
                     else [*command, "--ensemble", value])
    got = capsys.readouterr()
    lines = got.err.splitlines()
    assert code == 2 and len(lines) == 1, got.err
    assert lines[0].startswith("archsim: error: --ensemble") and f"1..{MAX_ENSEMBLE}" in lines[0], got.err
    assert got.out == "" and not (tmp_path / "s").exists()


def test_a_member_given_with_an_ensemble_is_an_error(capsys):
    assert exit_code(["run", "--ensemble", "4", "--member", "2"]) == 2
    assert capsys.readouterr().err.startswith("archsim: error: --member = 2")


def test_the_spread_helper_gives_a_tolerance_from_the_measured_table():
    assert spread_rtol("ct", 1.25) == 1e-12  # not chaotic: the floor
    assert 0.01 < spread_rtol("actc/kalman", 1.25) < 0.2  # chaotic at low speed
    assert spread_rtol("actc/kalman", 1.3) >= spread_rtol("actc/kalman", 1.25)  # between: the larger neighbour
    assert spread_rtol("actc/kalman") >= spread_rtol("actc/kalman", 4.25)
    with pytest.raises(KeyError):
        spread_rtol("no/such")


def test_recommend_judges_an_ensemble_by_its_worst_member_so_a_marginal_candidate_does_not_meet():
    from archsim.experiments.recommend import ensemble_columns, meets

    # Two conditions x three members; per member the worst condition counts, then the worst member.
    errors = {(0, 0): 0.030, (0, 1): 0.0495, (1, 0): 0.031, (1, 1): 0.0502, (2, 0): 0.029, (2, 1): 0.0498}
    group = pd.DataFrame([{"member": m, "condition": c, "max_abs_error_rad": e, "verdict": verdict(e, False),
                           "diverged": False, "effective": e} for (m, c), e in errors.items()])
    cols = ensemble_columns(group)
    assert (cols["verdict"], cols["straddles"], cols["ensemble"]) == ("marginal", "tracks/degraded", 3)
    assert (cols["max_abs_error_min"], cols["max_abs_error_max"]) == (0.0495, 0.0502)
    worst = {"diverged": False, "max_abs_error_rad": group["max_abs_error_rad"].max()}
    assert not meets(worst, 0.05)
    assert meets({"diverged": False, "max_abs_error_rad": 0.0495}, 0.05)  # member 0 alone would have met it
