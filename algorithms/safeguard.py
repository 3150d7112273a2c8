"""Safeguards of a Kalman identifier against a rare noise sequence (docs/algorithms.md, "Safeguards").

Two small compiled helpers, written for one scalar measurement update (an output j of the per-joint bank
:func:`archsim.algorithms.kalman.kf_step`, or one of the n innovations of a shared-covariance filter):

* :func:`gated_variance`, an innovation gate: an update whose normalised innovation ``e^2 / s`` exceeds a
  chi-square bound is down-weighted, not skipped: it is made with the innovation variance that puts it at the
  bound, ``s' = e^2 / chi2`` (as if its measurement noise were that much larger), so its gain is smaller and the
  covariance shrinks less.  ``chi2 <= 0`` turns it off (returns ``s`` with no arithmetic done).
* :func:`walk`, a bound on the covariance: the random walk ``Q`` is added to a parameter's variance
  only while that variance is below its cap (``P_aa < cap_a``).  With the posterior update only ever
  shrinking P, every diagonal, and so (P positive semi-definite) every entry and the trace, stays bounded
  by the cap plus one step of walk; no arithmetic is added (a comparison), and P stays positive
  semi-definite (a non-negative diagonal, Q or 0, is added to a posterior).  ``cap = inf`` turns it off.

A call, for innovation ``e = dy - theta^T x``, prior ``P`` (with its walk), ``PHI = P x``, ``s = R + x^T PHI``::

    q_a = walk(q[a], p_lag[a, a], cap[a])              # the walk this update adds to parameter a
    s = gated_variance(e, s, chi2)                      # then K = PHI / s, theta += K e, P -= K PHI^T
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def gated_variance(e, s, chi2):
    """The innovation variance to update with: ``s``, or ``e^2 / chi2`` where ``e^2 > chi2 s`` (``chi2 > 0``).

    Cost when on: 2 multiplications (``e e``, ``chi2 s``), and 1 division where the gate acts.
    """
    if chi2 > 0.0:
        ee = e * e
        if ee > chi2 * s:
            return ee / chi2
    return s


@njit(cache=True)
def walk(q_aa, p_aa, cap_a):
    """The random walk to add to a parameter of variance ``p_aa``: ``q_aa`` while below its cap ``cap_a``, else 0.

    No arithmetic (a comparison): a graph's counts do not change.
    """
    return q_aa if p_aa < cap_a else 0.0


def gated_variance_ref(e: float, s: float, chi2: float) -> float:
    """Plain-Python reference of :func:`gated_variance`."""
    return e * e / chi2 if chi2 > 0 and e * e > chi2 * s else s


@njit(cache=True)
def clamp_rows(rows, low, high):
    """Parameter projection: every entry of ``rows`` into ``[low, high]`` (same shapes; +-inf: no bound).

    No arithmetic (comparisons): a graph's counts do not change.
    """
    nout, m = rows.shape
    for j in range(nout):
        for a in range(m):
            if rows[j, a] < low[j, a]:
                rows[j, a] = low[j, a]
            elif rows[j, a] > high[j, a]:
                rows[j, a] = high[j, a]


def safeguards(cfg, p0_diag) -> tuple[float, np.ndarray | None, np.ndarray | None]:
    """The kalman identifier's safeguards in a run (docs/algorithms.md, "Safeguards"), from its P(0) diagonal
    ``(n, m)``: the gate's chi-square bound (0: off), the walk's caps and the box's half-widths (None: none).

    All act only under encoder noise (``plant.noise_rad > 0``): the gate tests an innovation against the
    Gaussian noise R assumes, and a noise-free R is the model's deterministic residual, for which no chi-square
    bound holds; the cap and the box guard against what a noise sequence drives the filter to.  So a noise-free
    run is the filter unguarded, bit for bit.
    """
    if cfg.noise_rad == 0:
        return 0.0, None, None
    p0 = np.asarray(p0_diag, dtype=float)
    factor = cfg.get("identifier.kalman.cap_factor")
    cap = None if factor == 0 else factor * p0
    width = cfg.get("identifier.kalman.box_sigmas")
    box = None if width == 0 else width * np.sqrt(p0)
    return float(cfg.get("identifier.kalman.gate_chi2")), cap, box
