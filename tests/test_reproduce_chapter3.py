"""``archsim reproduce chapter3``: one entry per claim (T14-T18, T17 per ACTC identifier), its files, and
entries that say what their runs gave (docs/chapter3.md)."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pandas as pd
import pytest

from archsim.cli import main
from archsim.experiments import chapter3_claims as c3
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    out = tmp_path_factory.mktemp("chapter3")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["reproduce", "chapter3", "--out", str(out), "--workers", "0", "--quiet", "--json",
                     "--no-tradeoff"]) == 0
    return json.loads(buf.getvalue()), out


def test_one_entry_per_claim_with_its_registered_reading(rep):
    doc, out = rep
    got = [(e["claim"], e["identifier"]) for e in doc["claims"]]
    assert got == [("T14", "pidc, gstc, dapc"), ("T15", "dapc"), ("T16", "pidc, gstc, dapc"),
                   ("T17", "actc/kalman"), ("T17", "actc/thesis"), ("T18", "pid, pid-gravity, ct")]
    for e in doc["claims"]:
        assert e["reading"] == c3.CLAIM_BY_ID[e["claim"]].reading
        assert e["agrees"] or e["explanation"]
    assert json.loads((out / "claims.json").read_text())["claims"] == doc["claims"]
    assert len(pd.read_csv(out / "claims.csv")) == len(doc["claims"])
    report = (out / "report.md").read_text()
    assert all(f"| {e['claim']} | {e['identifier']} |" in report for e in doc["claims"])


def test_t14_names_what_each_run_gave(rep):
    doc, _ = rep
    t14 = next(e for e in doc["claims"] if e["claim"] == "T14")
    for c in c3.SECT_3_10 + c3.BESIDE:
        s = simulate(LoopConfig(controller=c)).summary()
        verdict = "fails" if s["diverged_at_s"] is not None else s["verdict"]
        assert f"{c}: " in t14["archsim"] and verdict in t14["archsim"].split(f"{c}: ", 1)[1].split(";")[0]


def test_every_declared_window_is_in_the_document_and_the_report(rep):
    from archsim.experiments.controller_windows import grids

    doc, out = rep
    assert [(r["controller"], r["setting"]) for r in doc["controller_windows"]] == [(c, s.name) for c, s in grids()]
    assert "## The controllers' declared windows" in (out / "report.md").read_text()


def test_t15_gives_every_joints_zero(rep):
    doc, _ = rep
    assert len(doc["zeros_dapc"]) == 6
    t15 = next(e for e in doc["claims"] if e["claim"] == "T15")
    assert t15["agrees"] == any(z > 1.0 for z in doc["zeros_dapc"])
    assert ", ".join(f"{z:.3f}" for z in doc["zeros_dapc"]) in t15["archsim"]


REFERENCE = Path(__file__).resolve().parents[1] / "results" / "reference" / "chapter3"


@pytest.mark.slow  # the trade-off schedules every candidate of the space `all` afresh: ~2 min on 2 cores
def test_the_committed_reference_with_the_tradeoff_is_regenerated_bit_for_bit(tmp_path):
    # `make reference` writes results/reference/chapter3; on any x86-64 machine with the locked package
    # versions the same files come out (docs/versions.md): the claims, the trade-off table and its plot.
    out = tmp_path / "chapter3"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["reproduce", "chapter3", "--out", str(out), "--workers", "0", "--quiet"]) == 0
    made = sorted(p.name for p in out.iterdir() if p.is_file())
    assert made == sorted(p.name for p in REFERENCE.iterdir() if p.is_file())
    differ = [name for name in made if (out / name).read_bytes() != (REFERENCE / name).read_bytes()]
    assert not differ, f"differ from results/reference/chapter3 (run `make reference`): {differ}"
