"""The same bits on every x86-64 machine (docs/plant.md, "The same bits on every machine").

NumPy's products, norms and solves go to OpenBLAS, which picks a kernel for the
CPU; the adaptive loop amplifies a last-bit change to ~1 % of max |e|.  Every
sum that feeds the loop runs in a fixed order (:mod:`archsim.dynamics.portable`).
The sine and cosine are our own and Pinocchio is off that path (glibc's libm
switches code by CPU too).  The check: the same runs in fresh processes under
the OpenBLAS kernels of an old CPU (Prescott: SSE3, no fused multiply-add) and
of a new one (Haswell: AVX2 and FMA), with NumPy's own SIMD loops turned off on
the old side, with glibc's FMA code paths off, each with a fresh settings
cache, must give identical bits.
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
    full.update(env, XDG_CACHE_HOME=str(cache))
    full.pop("ARCHSIM_CACHE", None)  # the caches under XDG_CACHE_HOME: cache/archsim/{kernels,settings,...}
    done = subprocess.run([sys.executable, "-c", PROBE], env=full, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.splitlines()[-1])


def _fresh_like(first: Path, second: Path) -> None:
    """Give ``second`` the compiled loop of ``first`` (code, not results) but none of its settings."""
    kernels = first / "archsim" / "kernels"
    shutil.copytree(kernels, second / "archsim" / "kernels")  # the settings are archsim/settings/: not copied


@pytest.fixture(scope="module")
def old_cpu(tmp_path_factory):
    """The probe as on an old CPU: OpenBLAS's Prescott kernels, NumPy's dispatched SIMD loops off; fresh caches."""
    cache = tmp_path_factory.mktemp("old")
    return cache, _probe(cache, OPENBLAS_CORETYPE="Prescott",
                         NPY_DISABLE_CPU_FEATURES=" ".join(_numpy_dispatched_features()))


def test_old_and_new_cpu_kernels_give_the_same_bits(old_cpu, tmp_path):
    cache, old = old_cpu
    _fresh_like(cache, tmp_path)
    assert (cache / "archsim" / "settings").exists() and not (tmp_path / "archsim" / "settings").exists()
    new = _probe(tmp_path, OPENBLAS_CORETYPE="Haswell")
    assert old == new
    # Not vacuous: the three runs differ from one another.
    assert len({v[0] for v in new.values()}) == 3


def test_a_cpu_without_fma_gives_the_same_bits(old_cpu, tmp_path):
    # glibc's libm runs FMA-compiled sin, cos, exp, pow on CPUs with FMA and other code without: nothing on
    # the path may call it (the dynamics' sine and cosine are portable.sin1 / cos1, Pinocchio is off the path).
    cache, old = old_cpu
    _fresh_like(cache, tmp_path)
    assert _probe(tmp_path, GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA,-AVX,-AVX512F") == old


@pytest.mark.slow
def test_a_generic_numba_target_gives_the_same_bits(old_cpu, tmp_path):
    # numba compiles for the host CPU; without fastmath it neither reassociates nor fuses, so code built
    # for a generic x86-64 must give the same bits (every numba function compiled again: ~1 min).
    assert _probe(tmp_path, NUMBA_CPU_NAME="generic") == old_cpu[1]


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
    np.testing.assert_allclose(portable.geomspace(0.3, 4.0, 9), np.geomspace(0.3, 4.0, 9), rtol=1e-14)
    assert portable.norm(np.array([3.0, 4.0])) == 5.0


def test_sine_and_cosine_within_one_ulp_of_the_c_library():
    import math

    rng = np.random.default_rng(11)
    x = np.concatenate([rng.uniform(-20.0, 20.0, 20000), np.arange(-40, 41) * (math.pi / 4), [1e-300, -1e-9, 0.5]])
    for mine, libm in ((portable.sin1, math.sin), (portable.cos1, math.cos)):
        got = np.array([mine(float(v)) for v in x])
        want = np.array([libm(float(v)) for v in x])
        assert np.all(np.abs(got - want) <= np.spacing(np.abs(want)))
        assert np.mean(got == want) > 0.9
    assert math.copysign(1.0, portable.sin1(-0.0)) == -1.0 and portable.cos1(0.0) == 1.0
    assert math.isnan(portable.sin1(math.inf)) and math.isnan(portable.cos1(math.nan))


@pytest.mark.parametrize("robot", ["puma600", "puma560"])
def test_the_compiled_terms_equal_pinocchio(robot):
    # Theta(q), the hold torque and the tool speed left Pinocchio for the compiled dynamics: checked against it.
    import pinocchio as pin

    from archsim.algorithms.actc import nominal_theta
    from archsim.dynamics import fastdyn, kinematics
    from archsim.dynamics.robot import build_model, load_robot

    spec = load_robot(robot)
    arm, tool = fastdyn.pack(spec, 0.0, 1.3), kinematics.tool_point(spec)
    model = build_model(spec, mass_scale=1.3)
    data = model.createData()
    fid = model.getFrameId("tool")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, qd = rng.uniform(-2.0, 2.0, spec.n), rng.uniform(-2.0, 2.0, spec.n)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        g = pin.computeGeneralizedGravity(model, data, q)
        theta = nominal_theta(arm, q, 0.016)
        n = spec.n
        np.testing.assert_allclose(theta[n:2 * n].T @ mass, 0.016 * np.eye(n), atol=1e-12)  # A' = T D^-1
        np.testing.assert_allclose(mass @ theta[2 * n], 0.016 * g, rtol=1e-10, atol=1e-10)  # B' = T D^-1 G
        h = pin.nonLinearEffects(model, data, q, qd) - g
        iu = np.triu_indices(n)
        np.testing.assert_allclose(mass @ (theta[2 * n + 1:].T @ np.outer(qd, qd)[iu]), 0.016 * h,
                                   rtol=1e-9, atol=1e-9)  # C' y_c = T D^-1 H
        pin.forwardKinematics(model, data, q, qd)
        v = pin.getFrameVelocity(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
        assert kinematics.tool_speed(arm, tool, q, qd) == pytest.approx(np.linalg.norm(v), rel=1e-12, abs=1e-14)


# NumPy's transcendental and power loops are chosen by CPU: on AVX-512 parts they are SVML's, whose
# last bits differ from the C library's (h**3 of the trajectory's ramp moved the default run by ~1 %
# on an AVX-512 EPYC before it became h * h * h).  A host without AVX-512 cannot see that difference
# run by run, so the source is checked: no such call on the path that feeds a result.
_CPU_DEPENDENT_UFUNCS = {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
                         "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p",
                         "power", "float_power", "cbrt", "hypot", "logaddexp", "logaddexp2", "geomspace", "logspace"}


def _cpu_dependent_calls(path: Path) -> list[str]:
    import ast

    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Attribute) and node.attr in _CPU_DEPENDENT_UFUNCS
                and isinstance(node.value, ast.Name) and node.value.id == "np"):
            found.append(f"{path}:{node.lineno}: np.{node.attr}")
        if (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow) and not isinstance(node.left, ast.Constant)
                and not (isinstance(node.right, ast.Constant) and node.right.value == 2)):
            found.append(f"{path}:{node.lineno}: ** {ast.unparse(node.right)}")
    return found


def test_no_cpu_dependent_numpy_math_on_the_result_path():
    root = Path(__file__).resolve().parents[1]
    # Plots only place labels with such calls; portable.py calls np.sin / np.cos only beyond any joint
    # angle (non-finite or |x| >= 2^20 pi/2), where its own kernels stop.
    skip = {root / "archsim" / "dynamics" / "portable.py"}
    files = [p for d in ("archsim", "algorithms") for p in sorted((root / d).rglob("*.py"))
             if p not in skip and "report" not in p.relative_to(root).parts]
    assert len(files) > 50
    found = [hit for p in files for hit in _cpu_dependent_calls(p)]
    assert found == []
    # Not vacuous: the check sees such calls where they are.
    assert _cpu_dependent_calls(root / "archsim" / "dynamics" / "portable.py")
