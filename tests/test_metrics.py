"""Verdict thresholds and the delayed-innovation gain bound."""

import numpy as np
import pytest

from archsim.loop.metrics import THRESHOLDS, lag_gain_bound, verdict


def test_verdict_thresholds():
    assert verdict(0.0, False) == "tracks"
    assert verdict(THRESHOLDS.tracks_rad, False) == "tracks"
    assert verdict(0.1, False) == "degraded"
    assert verdict(THRESHOLDS.fails_rad + 1e-9, False) == "fails"
    assert verdict(0.001, True) == "fails"
    assert verdict(float("nan"), False) == "fails"


@pytest.mark.parametrize("lag", range(1, 9))
def test_gain_bound_is_where_the_lagged_recursion_loses_stability(lag):
    """d(k) = d(k-1) - g d(k-N): roots of z^N - z^(N-1) + g inside the unit circle iff g < bound."""
    bound = lag_gain_bound(lag)

    def radius(g):
        coeffs = np.zeros(lag + 1)
        coeffs[0], coeffs[1] = 1.0, -1.0
        coeffs[-1] += g
        return np.max(np.abs(np.roots(coeffs)))

    assert radius(0.98 * bound) < 1.0
    assert radius(1.02 * bound) > 1.0


def test_gain_bound_values_quoted_in_the_design():
    # 2 sin(pi / (2 (2N - 1))): 1.0, 0.62, 0.45, 0.35, 0.28, 0.24 for N = 2..7
    np.testing.assert_allclose([lag_gain_bound(n) for n in range(2, 8)], [1.0, 0.62, 0.45, 0.35, 0.28, 0.24], atol=0.006)
    assert lag_gain_bound(0) == lag_gain_bound(1) == pytest.approx(2.0)
