"""``archsim reproduce thesis``: one entry per claim and identifier, its files, and the gain sweep against its bound.

The gain sweep's expectations are those docs/reproduction.md ("The gain sweep")
states: the lag limit predicted from the measured gain g and the bound
g < 2 sin(pi / (2 (2N - 1))), the limit the closed loop shows, and how the two
differ where they do.
"""

import contextlib
import io
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba

from archsim.cli import main
from archsim.experiments import claims, gainsweep, readings, split_claim
from archsim.loop.metrics import lag_gain_bound
from archsim.loop import registry
from archsim.loop.run import LoopConfig, simulate
from archsim.report.plots import VERDICT_COLOURS

CLAIM_IDS = {f"T{i}" for i in range(1, 14)}


@dataclass
class Reproduction:
    doc: dict           # the JSON printed
    out: Path           # --out
    figures: object     # the figures saved while it ran (conftest.SavedFigures)


@pytest.fixture(scope="module")
def rep(tmp_path_factory, figure_recorder):
    out = tmp_path_factory.mktemp("thesis")
    buf = io.StringIO()
    with figure_recorder() as figures, contextlib.redirect_stdout(buf):
        assert main(["reproduce", "thesis", "--out", str(out), "--workers", "0", "--quiet", "--json"]) == 0
    return Reproduction(json.loads(buf.getvalue()), out, figures)


def test_t13_is_one_entry_for_the_decomposition(rep):
    """Sect. 4.1.4's verdict, judged once: the split against the full model at each speed, with the coupling of D."""
    t13 = [e for e in rep.doc["claims"] if e["claim"] == "T13"]
    assert [(e["identifier"], e["robot"], e["lag_mode"]) for e in t13] == [("kalman-split", "puma600", "literal")]
    text = t13[0]["archsim"]
    for v in split_claim.SPEEDS:
        assert f"{v:.2f} m/s: full " in text
    assert text.count("joints 1-3") == text.count("joints 4-6") == 2 * len(split_claim.SPEEDS)
    assert text.count("coupling") == len(split_claim.SPEEDS)


@pytest.fixture(scope="module")
def sweep(rep):
    return pd.read_csv(rep.out / "gain_sweep.csv")


def _runs(sweep: pd.DataFrame, r: dict) -> pd.DataFrame:
    """The gain sweep's runs of one setting (identifier, gain value, speed), by lag."""
    sel = (sweep["identifier"] == r["identifier"]) & np.isclose(sweep["value"], r["value"], rtol=1e-9, atol=0.0) & (sweep["speed_m_s"] == r["speed_m_s"])
    return sweep[sel].sort_values("lag")


def test_one_entry_per_claim_and_identifier(rep):
    d, out = rep.doc, rep.out
    # The file is what was printed but for what no re-run reproduces (the wall time, how much was computed).
    assert json.loads((out / "claims.json").read_text()) == {k: v for k, v in d.items() if k not in ("computed", "wall_s")}
    assert d["wall_s"] > 0 and 0 <= d["computed"] <= d["distinct_simulations"]
    entries = d["claims"]
    for ident in claims.IDENTIFIERS:
        ids = [e["claim"] for e in entries if e["identifier"] == ident and e["robot"] == "puma600"
               and e["setting"] == "rule"]
        lagged = [c for mode in ("compensated", "controller lag")
                  for c in (f"T3 ({mode})", f"T4 ({mode})", f"T9 (thesis timing, {mode})", f"T9 (DES timing, {mode})")]
        assert ids == ["T1", "T2", "T3", "T4", "T5 (skip)", "T5 (period)", "T9 (thesis timing)", "T9 (DES timing)",
                       *lagged, "T6 (explicit inverse)", "T6 (elimination)",
                       "T7 (throughput, explicit inverse)", "T7 (latency, explicit inverse)",
                       "T7 (throughput, elimination)", "T7 (latency, elimination)"]
    # Sect. 2.7 in full, the labelled sensitivity case: every closed-loop claim once more
    s27 = [e["claim"] for e in entries if e["setting"] == "Sect. 2.7"]
    assert s27 == [e["claim"] for e in entries if e["identifier"] == "thesis" and e["setting"] == "rule"
                   and not e["claim"].startswith(("T6", "T7"))]
    # arm and wrist apart in every closed-loop entry that ran a loop (docs/reproduction.md)
    t1 = next(e for e in entries if e["claim"] == "T1" and e["identifier"] == "kalman")
    assert "arm " in t1["archsim"] and "wrist " in t1["archsim"]
    assert "(arm " in (out / "report.md").read_text()
    # Chapter 4 (Sect. 4.2-4.4): the three-joint PUMA 560 under a stabilising servo, the RLS and the model reference
    ch4 = [(e["claim"], e["identifier"]) for e in entries if e["robot"] == "puma560"]
    assert ch4 == [("T10", "thesis"), ("T8", "thesis"), ("T11", "thesis"), ("T12", "model-reference")]
    # the lag claims are judged in three lag readings, and every entry says which
    assert {e["lag_mode"] for e in entries if "compensated" in e["claim"]} == {"compensated"}
    assert {e["lag_mode"] for e in entries if "controller lag" in e["claim"]} == {"controller"}
    assert {e["lag_mode"] for e in entries if "compensated" not in e["claim"] and "controller lag" not in e["claim"]
            and e["robot"] == "puma600"} == {"literal"}
    assert {e["lag_mode"] for e in entries if e["robot"] == "puma560"} == {"none (servo-stabilised identification)"}
    # T11's power check on the settled excitation: inconclusive, and said so in the entry
    t11 = next(e for e in entries if e["claim"] == "T11")
    assert t11.get("verdict") == "inconclusive" and not t11["agrees"] and t11["explanation"].startswith("inconclusive")
    c4 = d["chapter4"]
    assert set(c4["torque_rms_nm"]) == {"feedforward", "perturbation", "servo", "total"} and set(c4["move"]) >= {"runs", "power"}
    assert [r["label"] for r in c4["move"]["runs"]] == [r["label"] for r in c4["runs"]]
    ref = claims.thesis_numbers()
    for e in entries:
        c = claims.CLAIM_BY_ID[e["claim"].split()[0]]
        written = readings.reading(e["claim"], e["lag_mode"], ref) if e["robot"] == "puma600" else None
        assert (e["section"], e["thesis"], e["reading"]) == (c.section, c.thesis, written or c.reading)
        assert e["archsim"] and isinstance(e["agrees"], bool)
        assert ("explanation" in e) == (not e["agrees"]), e["claim"]  # every disagreement is explained
        if not e["agrees"]:
            assert e["explanation"], e["claim"]

    # claims.csv and report.md hold the same entries.
    table = pd.read_csv(out / "claims.csv", keep_default_na=False)
    assert list(table["claim"]) == [e["claim"] for e in entries]
    assert list(table["agrees"]) == [e["agrees"] for e in entries]
    assert list(table["archsim"]) == [e["archsim"] for e in entries]
    assert list(table["explanation"]) == [e.get("explanation", "") for e in entries]
    report = (out / "report.md").read_text()
    esc = lambda t: str(t).replace("|", "\\|")  # noqa: E731 - a Markdown cell's pipes are escaped
    for e in entries:
        assert (f"| {esc(e['claim'])} | {esc(e['identifier'])} | {e['setting']} | {e['robot']} | {esc(e['thesis'])} | "
                f"{esc(e['archsim'])} | {e.get('verdict') or ('yes' if e['agrees'] else '**no**')} |") in report
        if not e["agrees"]:
            at = f" ({e['setting']})" if e["setting"] != "rule" else ""
            tag = " (inconclusive)" if e.get("verdict") else ""
            assert f"- **{e['claim']}, {e['identifier']}{at}**{tag}: {e['explanation']}" in report
    # every row of the claims table has its 7 cells (an unescaped |e| used to split one)
    rows = [line for line in report.splitlines() if line.startswith("| T") and " | puma" in line]
    assert rows and all(len(line.replace("\\|", "").split("|")) == 9 for line in rows)


def test_figures_are_the_runs_they_name(rep):
    """Fig. 4.1, 4.2, 5.4 for each identifier: the per-joint error of the claim's run, drawn."""
    names = [f"{fig}_{ident}.png" for ident in claims.IDENTIFIERS for fig in ("fig4_1", "fig4_2", "fig5_4")]
    assert rep.doc["figures"] == names + ["fig4_3.png", "fig4_4.png", "fig4_6.png", "parameter_errors.png",
                                          "gain_vs_lag.png"]
    for ident in claims.IDENTIFIERS:
        loops = claims.loop_runs(ident, LoopConfig(lag_mode="literal"))  # the thesis as written (Sect. 5.3.2)
        for fig_name, label in (("fig4_1", "T1"), ("fig4_2", "T2"), ("fig5_4", "T3.N3")):
            result = simulate(loops[label])
            fig = rep.figures.png(rep.out / f"{fig_name}_{ident}.png")
            lines = [line for ax in fig.axes for line in ax.get_lines() if not line.get_label().startswith("stopped")]
            assert len(lines) == 6, fig_name
            stops = [line for ax in fig.axes for line in ax.get_lines() if line.get_label().startswith("stopped")]
            # a run that stopped says where, on every panel
            assert len(stops) == (len(fig.axes) if result.diverged_at_s is not None else 0), fig_name
            for line in stops:
                assert list(line.get_xdata()) == [result.diverged_at_s] * 2
            for j, line in enumerate(lines):
                np.testing.assert_array_equal(line.get_ydata(), result.error_rad[:, j], err_msg=f"{fig_name}_{ident}")


def test_gain_vs_lag_plot_draws_the_sweep(rep, sweep):
    fig = rep.figures.png(rep.out / "gain_vs_lag.png")
    panels = sorted({(r.identifier, r.speed_m_s) for r in sweep.itertuples()})
    assert [ax.get_title() for ax in fig.axes] == [f"{i}, {s:g} m/s" for i, s in panels]
    for ax, (ident, speed) in zip(fig.axes, panels):
        drawn = sorted((float(x), float(y), tuple(np.round(c.get_facecolor()[0], 6)))
                       for c in ax.collections for (x, y) in c.get_offsets())
        runs = sweep[(sweep["identifier"] == ident) & (sweep["speed_m_s"] == speed)]
        g = runs[runs["lag"] == 1].set_index("value")["gain_max"]  # every run at the gain of its unlagged run
        want = sorted((float(r.lag), float(g[r.value]), tuple(np.round(to_rgba(VERDICT_COLOURS[r.verdict]), 6)))
                      for r in runs.itertuples())
        assert len(drawn) == len(want) == len(runs)
        np.testing.assert_allclose([p[:2] for p in drawn], [p[:2] for p in want])
        assert [p[2] for p in drawn] == [p[2] for p in want]


def test_claims_archsim_reproduces_and_those_it_does_not(rep):
    by = {(e["claim"], e["identifier"]): e for e in rep.doc["claims"] if e["setting"] != "Sect. 2.7"}
    # T6: Table 5.1's rows come out of the task graph (checked exactly in tests/test_taskgraph.py); the
    # explicit inverse's control count is within 20 % of 500 + 500, the elimination's is not.
    assert by[("T6 (explicit inverse)", "thesis")]["agrees"] and "every row equal" in by[("T6 (explicit inverse)", "thesis")]["archsim"]
    assert not by[("T6 (elimination)", "thesis")]["agrees"]
    # T7 (Sect. 5.3.1): 6 PEs + 1 control processor fit 16 ms at 25-30 us a unit; 5-8 PEs needed.  Both
    # readings need 5 PEs at 25 us and 6 at 30 us (inside 5-8), but their break-even units, 35.8 us
    # (throughput) and 31.1 us (latency), lie outside 25-30 us, and no tolerance widens that range.
    for reading, unit in (("throughput", "35.8"), ("latency", "31.1")):
        e = by[(f"T7 ({reading}, elimination)", "thesis")]
        assert not e["agrees"] and "5 at 25 us, 6 at 30 us" in e["archsim"] and f"up to a unit of {unit} us" in e["archsim"]
    # docs/reproduction.md, "Known disagreements": with the default identifier T1 and T2 agree ...
    for claim in ("T1", "T2"):
        assert by[(claim, "kalman")]["agrees"], claim
    # ... the thesis's RLS at its rule's setting refits each sample and diverges (T1, T2), so no lag can
    # track (T3); the default identifier cannot take a lag (T3); its reduced-rate identifier does not fail for every
    # M in either reading (T5); under the array's delay the thesis's RLS fails on the array too (T9).
    for claim in ("T1", "T2"):
        assert "diverged at" in by[(claim, "thesis")]["explanation"], claim
    for claim, ident in [("T1", "thesis"), ("T2", "thesis"), ("T3", "thesis"), ("T3", "kalman"), ("T9 (DES timing)", "thesis"),
                         ("T5 (skip)", "kalman"), ("T5 (period)", "kalman")]:
        assert not by[(claim, ident)]["agrees"], (claim, ident)


def test_lag_limits_follow_from_the_gain_sweep(rep, sweep):
    """Each setting's predicted and measured limit, recomputed from gain_sweep.csv (not by gainsweep.lag_limits)."""
    limits = rep.doc["lag_limits"]
    assert len(limits) == 2 * (len(registry.identifier('thesis').gain.values) + len(registry.identifier('kalman').gain.values))
    assert len(sweep) == len(limits) * len(gainsweep.LAGS)
    on_disk = pd.read_csv(rep.out / "lag_limits.csv", keep_default_na=False)
    pd.testing.assert_frame_equal(on_disk, pd.DataFrame(limits), rtol=1e-9)  # the JSON keeps 10 digits
    for r in limits:
        runs = _runs(sweep, r)
        assert list(runs["lag"]) == list(gainsweep.LAGS)
        g = float(runs["gain_max"].iloc[0])  # measured on the unlagged (N = 1) run
        assert r["gain_max"] == pytest.approx(g)
        diverged = list(runs.loc[runs["diverged_at_s"].notna(), "lag"])
        measured = min(diverged) - 1 if diverged else max(gainsweep.LAGS)  # largest N with no lag 1..N diverging
        predicted = 0
        while predicted < max(gainsweep.LAGS) and g < lag_gain_bound(predicted + 1):
            predicted += 1
        assert (r["measured_lag_limit"], r["predicted_lag_limit"]) == (measured, predicted), r
        assert r["agree_within_one"] == (abs(measured - predicted) <= 1)
        assert bool(r["first_failure"]) == bool(diverged)


def test_each_measured_lag_limit_against_its_bound_from_the_measured_gain(rep, sweep):
    """docs/reproduction.md: the bound from the maximum g is a rough guide, not a prediction to one sample.

    Where the loop diverges earlier than predicted, the first divergence is mostly a lagged
    covariance update losing positive definiteness (outside the scalar analysis), otherwise the
    late slow divergence of the thesis's RLS; where it diverges later, g's maximum is an early
    transient the loop outlives: its typical (median) gain is inside the bound at the lag it takes.
    And the limit falls as g grows, as the bound does.
    """
    limits = rep.doc["lag_limits"]
    earlier, covariance = 0, 0
    for r in limits:
        measured, predicted = r["measured_lag_limit"], r["predicted_lag_limit"]
        runs = _runs(sweep, r).set_index("lag")
        if measured < predicted - 1:
            earlier += 1
            n = measured + 1
            assert r["gain_max"] < lag_gain_bound(n) and r["first_failure"].startswith(f"N={n}: "), r
            failure, at_s = runs.loc[n, "failure"], runs.loc[n, "diverged_at_s"]
            if "positive definiteness" in failure:
                covariance += 1
            else:
                assert r["identifier"] == "thesis" and failure.startswith("tracking error beyond") and at_s >= 1.0, r
        elif measured > predicted + 1:
            assert runs.loc[1, "gain_median"] < lag_gain_bound(measured), r
    assert earlier > 0 and covariance > earlier / 2  # "mostly"
    agree = sum(r["agree_within_one"] for r in limits)
    assert len(limits) / 4 <= agree <= 3 * len(limits) / 4  # "about half the settings agree within one"

    for (ident, speed), grp in pd.DataFrame(limits).groupby(["identifier", "speed_m_s"]):
        by_gain = grp.sort_values("gain_max")["measured_lag_limit"].tolist()
        assert by_gain == sorted(by_gain, reverse=True), (ident, speed, by_gain)


def test_gain_sweep_findings_of_the_docs(rep, sweep):
    """The numbers docs/reproduction.md ("What it shows") and the README quote."""
    limits = rep.doc["lag_limits"]
    by = {(r["identifier"], r["value"], r["speed_m_s"]): r for r in limits}

    # The fast default identifier (g ~ 1) diverges at N = 2: a lagged covariance update loses
    # positive definiteness within 0.1 s; prediction (2: g < bound(2) = 1) and measurement agree.
    fast = [r for r in limits if r["identifier"] == "kalman" and r["gain_max"] > 0.9]
    assert {(r["value"], r["speed_m_s"]) for r in fast} >= {(1.0, 1.25), (1.0, 3.5)}
    for r in fast:
        assert (r["measured_lag_limit"], r["predicted_lag_limit"]) == (1, 2) and r["agree_within_one"], r
        n2 = _runs(sweep, r).set_index("lag").loc[2]
        assert "positive definiteness" in n2["failure"] and n2["diverged_at_s"] < 0.1, r
    # Slowing it (R x 1e6 and more) buys lag tolerance at the cost of accuracy.
    slow = [r for r in limits if r["identifier"] == "kalman" and r["value"] >= 1e6]
    assert max(r["measured_lag_limit"] for r in slow) > 1
    for r in slow:
        assert r["error_no_lag_rad"] > by[("kalman", 1.0, r["speed_m_s"])]["error_no_lag_rad"], r

    # The thesis's RLS at P(0) = 4e-8 I, lambda = 1 (a value of the sweep, not the default: that is the
    # rule's, docs/reproduction.md) and 1.25 m/s: no divergence for N <= 5, divergence at N = 6 and 7 (the
    # thesis's pattern, Sect. 5.3.2, Fig. 5.4, in terms of stability).
    alpha = 4e-8
    assert LoopConfig().get("identifier.thesis.alpha") is None  # the rule's
    base = by[("thesis", alpha, 1.25)]
    assert base["measured_lag_limit"] == 5 and base["first_failure"].startswith("N=6: ")
    assert _runs(sweep, base).set_index("lag").loc[7, "diverged_at_s"] > 0
    # Doubling alpha moves the limit to N = 2, halving it removes it (the largest lag swept).
    assert by[("thesis", 2 * alpha, 1.25)]["measured_lag_limit"] == 2
    assert by[("thesis", alpha / 2, 1.25)]["measured_lag_limit"] == max(gainsweep.LAGS)
    # At 3.5 m/s the same alpha diverges at N = 2 (T4's mechanism: g grows with the torques, hence with speed).
    assert by[("thesis", alpha, 3.5)]["measured_lag_limit"] == 1
    for value in registry.identifier('thesis').gain.values:
        assert by[("thesis", value, 3.5)]["gain_max"] > by[("thesis", value, 1.25)]["gain_max"], value


def test_chapter4_figures_and_numbers_are_the_open_loop_runs(rep):
    """Fig. 4.3, 4.4, 4.6 draw the actual and identified elements of the runs whose errors the report gives."""
    from archsim.experiments import openloop, reproduce

    ch4 = openloop.run_chapter4()
    assert [r["median_rel_error"] for r in rep.doc["chapter4"]["runs"]] == [r.summary() for r in ch4.values()]
    for name, labels, elements in (("fig4_3.png", ["position.clean"], reproduce.FIG4_ELEMENTS),
                                   ("fig4_4.png", ["position.noisy", "known.noisy", "mr.noisy"], reproduce.FIG4_ELEMENTS),
                                   ("fig4_6.png", ["koivo-guo.clean"], reproduce.FIG4_6_ELEMENTS)):
        fig = rep.figures.png(rep.out / name)
        axes = [ax for ax in fig.axes if ax.get_visible()]
        assert [ax.get_title() for ax in axes] == [f"{k}({', '.join(str(i + 1) for i in idx)})" for k, idx in elements]
        assert "PUMA 560" in fig._suptitle.get_text() and "P(0) = 1000 I" in fig._suptitle.get_text()
        for ax, (key, idx) in zip(axes, elements):
            lines = ax.get_lines()
            assert len(lines) == 1 + len(labels)
            np.testing.assert_array_equal(lines[0].get_ydata(), ch4[labels[0]].actual[key][(slice(None),) + idx])
            for line, label in zip(lines[1:], labels):
                np.testing.assert_array_equal(line.get_ydata(), ch4[label].identified[key][(slice(None),) + idx])


REFERENCE = Path(__file__).resolve().parent.parent / "results" / "reference" / "thesis"


def test_the_committed_reference_is_regenerated_bit_for_bit(rep):
    # `make reference` must give the committed files exactly, on any machine with the locked package
    # versions (docs/plant.md, "The same bits on every machine"; docs/versions.md): every sum that
    # feeds the loop runs in a fixed order, and the files hold no wall time.
    made = sorted(p.name for p in rep.out.iterdir() if p.is_file())
    assert made == sorted(p.name for p in REFERENCE.iterdir() if p.is_file())
    differ = [name for name in made if (rep.out / name).read_bytes() != (REFERENCE / name).read_bytes()]
    assert not differ, f"differ from results/reference/thesis (run `make reference`): {differ}"
