"""The figures docs/architectures.md quotes are the ones the code gives (issue 19: the text had drifted)."""

import re
from pathlib import Path

import pytest

from archsim.algorithms.control_graph import actc_graph, control_graph
from archsim.arch import schedule
from archsim.experiments import claims

DOC = (Path(__file__).resolve().parents[1] / "docs" / "architectures.md").read_text()
ARRAY = DOC[DOC.index("Measured (K = 20"):DOC.index("**`pipeline`**")]


def test_the_control_graphs_counts():
    for graph, name in ((control_graph(6), "explicit inverse"), (actc_graph(6), "elimination")):
        t = graph.total
        assert f"{t.mult} / {t.add} / {t.div}" in ARRAY, name
    t = control_graph(6).total
    assert f"**{t.mult} mult + {t.div} div, {t.add} add**" in DOC


def test_the_array_schedules_latency_and_lag():
    waiting, newest = schedule("array_thesis", samples=20), schedule("array_newest", samples=20)
    assert f"torque\n{waiting.timing().control_delay_s * 1e3:.2f} ms after the sample (N = {waiting.timing().lag_samples})" \
        in ARRAY.replace("torque ", "torque\n", 1) or f"{waiting.timing().control_delay_s * 1e3:.2f} ms after the sample" in ARRAY
    assert f"N = {newest.timing().lag_samples}, delay {newest.timing().control_delay_s * 1e3:.2f} ms" in ARRAY


def test_the_largest_unit_that_fits_is_claim_t7s():
    quoted = float(re.search(r"The largest unit that fits is \*\*([0-9.]+) us\*\*", ARRAY).group(1))
    for graph in claims.CONTROL_GRAPHS:
        measured = float(re.search(r"up to a unit of ([0-9.]+) us", claims.judge_t7("throughput", graph)[0]).group(1))
        assert measured == pytest.approx(quoted, abs=0.05), graph


def test_the_demo_sentence_is_what_compare_gives(tmp_path):
    """Both array variants diverge at 3.5 m/s with the thesis's RLS at its rule's setting (the demo's runs)."""
    from archsim.experiments.compare import compare
    from archsim.loop.config import LoopConfig

    assert "both diverge at 3.5 m/s" in ARRAY
    df = compare(["array_thesis", "array_newest"], tmp_path / "store", speeds=(3.5,),
                 base=LoopConfig(identifier="thesis"), overrides={"identifier": "thesis"})
    assert df["diverged_at_s"].notna().all() and (df["verdict"] == "fails").all()
