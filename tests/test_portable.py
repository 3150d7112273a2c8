"""The same bits on every x86-64 machine (docs/plant.md, "The same bits on every machine").

NumPy's products, norms and solves go to OpenBLAS, which picks a kernel for the
CPU; the adaptive loop amplifies a last-bit change to ~1 % of max |e|.  Every
sum that feeds the loop runs in a fixed order (:mod:`archsim.dynamics.portable`).
The check: the same runs in fresh processes under the OpenBLAS kernels of an
old CPU (Prescott: SSE3, no fused multiply-add) and of a new one (Haswell:
AVX2 and FMA), with NumPy's own SIMD loops turned off on the old side, each
with a fresh settings cache, must give identical bits.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from archsim.dynamics import portable

PROBE = """
import hashlib, json
import numpy as np
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from archsim.loop.timing import Timing
out = {}
for name, cfg in [("kalman", LoopConfig(speed_m_s=1.25)),
                  ("kalman_lag3", LoopConfig(speed_m_s=3.5, timing=Timing(lag_samples=3))),
                  ("thesis", LoopConfig(identifier="thesis", speed_m_s=1.25))]:
    r = simulate(cfg)
    out[name] = [float(np.max(np.abs(r.q_des_rad - r.q_rad))).hex(),
                 hashlib.sha256(np.ascontiguousarray(r.q_rad).tobytes()).hexdigest(),
                 hashlib.sha256(np.ascontiguousarray(r.tau_nm).tobytes()).hexdigest()]
print(json.dumps(out))
"""


def _numpy_dispatched_features() -> list[str]:
    """The CPU features NumPy dispatches to beyond its baseline (what NPY_DISABLE_CPU_FEATURES may name)."""
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__

    return [f for f in __cpu_dispatch__ if f not in __cpu_baseline__]


def _probe(cache: Path, **env: str) -> dict:
    full = {k: v for k, v in os.environ.items() if not k.startswith(("OPENBLAS_", "NPY_", "GLIBC_TUNABLES"))}
    full.update(env, XDG_CACHE_HOME=str(cache), ARCHSIM_SCHEDULE_CACHE="off")
    full.pop("ARCHSIM_KERNEL_DIR", None)
    done = subprocess.run([sys.executable, "-c", PROBE], env=full, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def _fresh_like(first: Path, second: Path) -> None:
    """Give ``second`` the compiled loop of ``first`` (code, not results) but none of its settings."""
    kernels = first / "archsim" / "kernels"
    shutil.copytree(kernels, second / "archsim" / "kernels", ignore=shutil.ignore_patterns("kalman_settings"))


def test_old_and_new_cpu_kernels_give_the_same_bits(tmp_path):
    old = _probe(tmp_path / "old", OPENBLAS_CORETYPE="Prescott",
                 NPY_DISABLE_CPU_FEATURES=" ".join(_numpy_dispatched_features()))
    _fresh_like(tmp_path / "old", tmp_path / "new")
    assert not (tmp_path / "new" / "archsim" / "kernels" / "kalman_settings").exists()
    new = _probe(tmp_path / "new", OPENBLAS_CORETYPE="Haswell")
    assert old == new
    # Not vacuous: the runs differ from one another, and the thesis RLS run is the divergent one.
    assert len({v[0] for v in new.values()}) == 3


@pytest.mark.slow
def test_a_generic_numba_target_gives_the_same_bits(tmp_path):
    # numba compiles for the host CPU; without fastmath it neither reassociates nor fuses, so code built
    # for a generic x86-64 must give the same bits (every numba function compiled again: ~1 min).
    generic = _probe(tmp_path / "generic", NUMBA_CPU_NAME="generic", OPENBLAS_CORETYPE="Prescott")
    _fresh_like(tmp_path / "generic", tmp_path / "host")
    shutil.rmtree(tmp_path / "host" / "archsim" / "kernels")
    host = _probe(tmp_path / "host")
    assert generic == host


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="glibc's libm runs FMA-compiled sin/cos on CPUs with FMA; Pinocchio and "
                   "the compiled dynamics call it (docs/plant.md: the one known machine dependence)")
def test_a_cpu_without_fma_gives_the_same_bits(tmp_path):
    with_fma = _probe(tmp_path / "fma")
    _fresh_like(tmp_path / "fma", tmp_path / "nofma")
    without = _probe(tmp_path / "nofma", GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA,-AVX")
    assert with_fma == without


def _ordered_matmul(a, b):
    out = np.empty((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for j in range(b.shape[1]):
            acc = 0.0
            for k in range(a.shape[1]):
                acc += float(a[i, k]) * float(b[k, j])
            out[i, j] = acc
    return out


def test_products_sum_in_index_order_bit_for_bit():
    rng = np.random.default_rng(7)
    a, b, x = rng.normal(size=(6, 28)), rng.normal(size=(28, 5)), rng.normal(size=28)
    assert np.array_equal(portable.matmul(a, b), _ordered_matmul(a, b))
    assert np.array_equal(portable.matvec(a, x), _ordered_matmul(a, x[:, None])[:, 0])
    assert portable.dot(x, x) == _ordered_matmul(x[None, :], x[:, None])[0, 0]
    assert np.array_equal(portable.chain(a.T, a, x), portable.matvec(portable.matmul(a.T, a), x))
    np.testing.assert_allclose(portable.matmul(a, b), a @ b, rtol=1e-13, atol=1e-13)
    rows = rng.normal(size=(40, 3, 4))
    want = np.zeros((3, 4))
    for r in rows:
        want = want + r
    assert np.array_equal(portable.mean_axis0(rows), want / 40)
    assert portable.total(rows) == sum(float(v) for v in rows.ravel())


def test_solve_and_inverse_agree_with_lapack():
    rng = np.random.default_rng(3)
    m = rng.normal(size=(6, 6))
    spd = m @ m.T + 6 * np.eye(6)
    rhs = rng.normal(size=(6, 22))
    np.testing.assert_allclose(portable.solve(spd, rhs), np.linalg.solve(spd, rhs), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(portable.inv(m) @ m, np.eye(6), atol=1e-10)
    with pytest.raises(ValueError):
        portable.solve(np.zeros((3, 3)), np.eye(3))


def test_transcendentals_and_geomspace_match_numpy():
    x = np.linspace(-7.0, 7.0, 101).reshape(101, 1)
    np.testing.assert_allclose(portable.sin(x), np.sin(x), rtol=0, atol=2e-16)
    np.testing.assert_allclose(portable.cos(x), np.cos(x), rtol=0, atol=2e-16)
    np.testing.assert_allclose(portable.geomspace(0.3, 4.0, 9), np.geomspace(0.3, 4.0, 9), rtol=1e-15)
    assert portable.norm(np.array([3.0, 4.0])) == 5.0
