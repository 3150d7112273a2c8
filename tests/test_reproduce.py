"""``archsim reproduce thesis``: one entry per claim and identifier, explanations, the gain sweep against its bound."""

import json

import pytest

from archsim.cli import main
from archsim.loop.metrics import lag_gain_bound


@pytest.fixture(scope="module")
def doc(tmp_path_factory):
    out = tmp_path_factory.mktemp("thesis")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["reproduce", "thesis", "--out", str(out), "--workers", "0", "--quiet", "--json"]) == 0
    return json.loads(buf.getvalue()), out


def test_one_entry_per_claim_and_identifier(doc):
    d, out = doc
    entries = d["claims"]
    for e in entries:
        for key in ("claim", "identifier", "thesis", "archsim", "agrees"):
            assert key in e
        assert e["claim"][:2] in {f"T{i}" for i in range(1, 10)}
        assert isinstance(e["agrees"], bool)
        if not e["agrees"]:
            assert e.get("explanation"), e["claim"]
    for ident in ("thesis", "kalman"):
        claims = {e["claim"][:2] for e in entries if e["identifier"] == ident}
        assert claims == {f"T{i}" for i in range(1, 10)}
    for name in ("claims.json", "report.md", "fig4_1_thesis.png", "fig4_2_kalman.png", "fig5_4_thesis.png", "gain_vs_lag.png"):
        assert (out / name).stat().st_size > 0, name


def test_claims_archsim_reproduces(doc):
    d, _ = doc
    by = {(e["claim"], e["identifier"]): e for e in d["claims"]}
    # T6: Table 5.1's rows come out of the task graph (checked exactly in tests/test_taskgraph.py).
    assert by[("T6", "thesis")]["agrees"] and "every row equal" in by[("T6", "thesis")]["archsim"]
    # Claims measured with the default identifier that archsim reproduces (DESIGN.md's prototype found the same).
    assert by[("T1", "kalman")]["agrees"] and by[("T2", "kalman")]["agrees"]


def test_gain_sweep_bound_against_measured_lag_limit(doc):
    """The bound from the measured g, against the lag at which the closed loop first diverges.

    Where they agree (within one sample): the settings whose g is far above every bound (the fast
    Kalman filter, g ~ 1: predicted 2, measured 1) and those far below (predicted and measured = the
    largest lag swept).  Where the loop diverges earlier than predicted, the report names how:
    mostly a lagged covariance update losing positive definiteness, a mechanism the scalar
    innovation analysis does not contain, and late slow divergence of the thesis's RLS.
    Recorded, not asserted: the counts below are what this version measured.
    """
    d, _ = doc
    limits = d["lag_limits"]
    assert limits
    for r in limits:
        predicted = max([n for n in range(1, r["max_lag_swept"] + 1) if r["gain_max"] < lag_gain_bound(n)] or [0])
        if all(r["gain_max"] < lag_gain_bound(n) for n in range(1, predicted + 1)):
            assert r["predicted_lag_limit"] == predicted
        if not r["agree_within_one"] and r["measured_lag_limit"] < r["predicted_lag_limit"]:
            assert r["first_failure"], r  # the loop diverged earlier than the bound says: the report says how
        # measured > predicted: the bound was conservative (g's maximum is an early transient)
    fast = [r for r in limits if r["identifier"] == "kalman" and r["gain_max"] > 0.9]
    assert fast and all(r["agree_within_one"] for r in fast)
    agree = sum(r["agree_within_one"] for r in limits)
    assert 0 < agree <= len(limits)
