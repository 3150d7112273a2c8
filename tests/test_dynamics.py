"""The plant's dynamics, checked three ways (docs/plant.md).

1. Pinocchio's model of the DH table (``archsim.dynamics.robot.build_model``) against an
   independent Newton-Euler written here from the DH table with 4x4
   homogeneous transforms (Luh-Walker-Paul recursion in base coordinates;
   no code shared with ``archsim.dynamics.fastdyn``), and against its own URDF export.
2. The numba kernels (``archsim.dynamics.fastdyn``) against Pinocchio: rnea, bias,
   crba, aba, and the RK4 integrator against the same RK4 on ``pin.aba``.
3. Physics: the static gravity torque at q = 0 from a hand computation, and
   energy conservation in free fall.
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from archsim.dynamics import fastdyn, integrate
from archsim.dynamics.robot import RobotSpec, build_model, from_dh, load_robot
from archsim.dynamics.urdf import write_urdf

TOL = 1e-9

# (robot, payload_kg, mass_scale, viscous N m s/rad): nominal, and with every option switched on.
CASES = [
    ("puma600", 0.0, 1.0, 0.0),
    ("puma600", 5.0, 1.2, (8.0, 6.0, 4.0, 1.0, 0.5, 0.2)),
    ("puma560", 0.0, 1.0, 0.0),
    ("puma560", 2.0, 0.9, 1.5),
]


@functools.lru_cache(maxsize=None)
def _robot(name: str) -> RobotSpec:
    return load_robot(name)


@functools.lru_cache(maxsize=None)
def _models(name: str, payload_kg: float, mass_scale: float, viscous):
    spec = _robot(name)
    model = build_model(spec, payload_kg, mass_scale)
    arm = fastdyn.pack(spec, payload_kg, mass_scale, np.asarray(viscous, dtype=float))
    return spec, model, model.createData(), arm


def _close(x, ref, tol=TOL):
    """``x == ref`` to ``tol`` relative to the largest entry of ``ref`` (and absolute below 1)."""
    np.testing.assert_allclose(x, ref, rtol=tol, atol=tol * max(1.0, float(np.abs(ref).max())))


# --- 1. an independent Newton-Euler from the DH table -------------------------------------------


def _dh(alpha: float, a: float, d: float, theta: float) -> np.ndarray:
    """Standard DH ``T(i-1,i) = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as one 4x4 matrix (Paul 1981)."""
    ct, st_, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st_ * ca, st_ * sa, a * ct],
            [st_, ct * ca, -ct * sa, a * st_],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _newton_euler(spec: RobotSpec, q, qd, qdd, payload_kg=0.0, mass_scale=1.0) -> np.ndarray:
    """Inverse dynamics by Newton-Euler in base coordinates (Luh, Walker and Paul 1980; Craig ch. 6).

    Frame i (1-based) is fixed to link i; joint i turns about z_{i-1} through
    o_{i-1}.  Outward: angular velocity/acceleration of link i and the linear
    acceleration of o_i (gravity as a base acceleration -g).  Inward: force and
    moment about o_{i-1} exerted on link i by link i-1; tau_i = n_i . z_{i-1}.
    The payload is a point mass at o_n, a second body on link n.
    """
    n = spec.n
    g = spec.gravity_m_s2
    dh = spec.dh
    frames = [np.eye(4)]
    for i in range(n):
        frames.append(frames[-1] @ _dh(dh.alpha_rad[i], dh.a_m[i], dh.d_m[i], q[i]))
    origin = [t[:3, 3] for t in frames]
    z = [t[:3, 2] for t in frames]
    w, wd, acc = np.zeros(3), np.zeros(3), -np.asarray(g, dtype=float)
    force, moment = [], []  # resultant on link i, moment about o_{i-1}
    for i in range(n):
        wd = wd + qdd[i] * z[i] + np.cross(w, qd[i] * z[i])
        w = w + qd[i] * z[i]
        r = origin[i + 1] - origin[i]
        acc = acc + np.cross(wd, r) + np.cross(w, np.cross(w, r))  # of o_{i+1}, a point of link i+1 (1-based)
        rot = frames[i + 1][:3, :3]
        bodies = [(mass_scale * spec.mass_kg[i], origin[i + 1] + rot @ dh.com_m[i],
                   rot @ (mass_scale * dh.inertia_tensor(i)) @ rot.T)]
        if i == n - 1 and payload_kg > 0:
            bodies.append((payload_kg, origin[n].copy(), np.zeros((3, 3))))
        f_i, n_i = np.zeros(3), np.zeros(3)
        for m, c, inertia in bodies:
            rc = c - origin[i + 1]
            a_c = acc + np.cross(wd, rc) + np.cross(w, np.cross(w, rc))
            f_b = m * a_c
            f_i += f_b
            n_i += inertia @ wd + np.cross(w, inertia @ w) + np.cross(c - origin[i], f_b)
        force.append(f_i)
        moment.append(n_i)
    tau = np.zeros(n)
    f_next, n_next = np.zeros(3), np.zeros(3)
    for i in range(n - 1, -1, -1):
        f_i = force[i] + f_next
        n_i = moment[i] + n_next + np.cross(origin[i + 1] - origin[i], f_next)
        tau[i] = n_i @ z[i]
        f_next, n_next = f_i, n_i
    return tau


@pytest.mark.parametrize("name", ["puma600", "puma560"])
@pytest.mark.parametrize("payload_kg, mass_scale", [(0.0, 1.0), (5.0, 1.0), (0.0, 0.8), (3.0, 1.3)])
def test_pinocchio_model_matches_independent_newton_euler(name, payload_kg, mass_scale):
    spec = _robot(name)
    model = build_model(spec, payload_kg, mass_scale)
    data = model.createData()
    rng = np.random.default_rng(20240601)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, spec.n)
        qd, qdd = rng.uniform(-3.0, 3.0, (2, spec.n))
        ref = _newton_euler(spec, q, qd, qdd, payload_kg, mass_scale)
        _close(pin.rnea(model, data, q, qd, qdd), ref)


@pytest.mark.parametrize("name", ["puma600", "puma560"])
def test_urdf_round_trip_same_dynamics(name):
    spec = _robot(name)
    model = build_model(spec)
    data = model.createData()
    from_urdf = pin.buildModelFromXML(write_urdf(spec))
    from_urdf.gravity = pin.Motion(model.gravity.linear.copy(), np.zeros(3))
    data_urdf = from_urdf.createData()
    assert from_urdf.nq == model.nq == spec.n
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, spec.n)
        qd, qdd = rng.uniform(-3.0, 3.0, (2, spec.n))
        _close(pin.rnea(from_urdf, data_urdf, q, qd, qdd), pin.rnea(model, data, q, qd, qdd))
        m_urdf = pin.crba(from_urdf, data_urdf, q)
        m_ref = pin.crba(model, data, q)
        _close(np.triu(m_urdf) + np.triu(m_urdf, 1).T, np.triu(m_ref) + np.triu(m_ref, 1).T)


# --- 2. the numba kernels against Pinocchio ------------------------------------------------------

_FEW = settings(derandomize=True, max_examples=15, deadline=None)


def _state(data, n, with_tau=False):
    angle = arrays(np.float64, n, elements=st.floats(-np.pi, np.pi))
    rate = arrays(np.float64, n, elements=st.floats(-3.0, 3.0))
    q, qd, qdd = data.draw(angle), data.draw(rate), data.draw(arrays(np.float64, n, elements=st.floats(-10.0, 10.0)))
    if with_tau:
        return q, qd, data.draw(arrays(np.float64, n, elements=st.floats(-300.0, 300.0)))
    return q, qd, qdd


def _sym(m):
    return np.triu(m) + np.triu(m, 1).T


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}kg-x{c[2]}")
@given(data=st.data())
@_FEW
def test_fastdyn_rnea_bias_mass_matrix_match_pinocchio(case, data):
    spec, model, pdata, arm = _models(*case)
    q, qd, qdd = _state(data, spec.n)
    _close(fastdyn.rnea(arm, q, qd, qdd), pin.rnea(model, pdata, q, qd, qdd))
    _close(fastdyn.bias(arm, q, qd), pin.rnea(model, pdata, q, qd, np.zeros(spec.n)))
    mm = fastdyn.mass_matrix(arm, q)
    np.testing.assert_array_equal(mm, mm.T)
    _close(mm, _sym(pin.crba(model, pdata, q)))


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}kg-x{c[2]}")
@given(data=st.data())
@_FEW
def test_fastdyn_forward_dynamics_matches_aba_with_friction(case, data):
    spec, model, pdata, arm = _models(*case)
    q, qd, tau = _state(data, spec.n, with_tau=True)
    viscous = np.broadcast_to(np.asarray(case[3], dtype=float), (spec.n,))
    qdd = fastdyn.forward_dynamics(arm, q, qd, tau)
    _close(qdd, pin.aba(model, pdata, q, qd, tau - viscous * qd))
    # The friction convention: rnea is rigid body only, so tau = rnea(q, qd, qdd) + b qd.
    _close(fastdyn.rnea(arm, q, qd, qdd) + viscous * qd, tau)


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0]}-{c[1]}kg-x{c[2]}")
@given(data=st.data())
@settings(derandomize=True, max_examples=8, deadline=None)
def test_fastdyn_rk4_matches_rk4_on_pin_aba(case, data):
    spec, model, pdata, arm = _models(*case)
    q, qd, tau = _state(data, spec.n, with_tau=True)
    q_in, qd_in = q.copy(), qd.copy()
    for dt_s, n_sub in ((1e-3, 16), (2e-3, 8)):
        q1, qd1 = integrate.rk4_zoh(arm, q, qd, tau, dt_s, n_sub)
        q_ref, qd_ref = integrate.rk4_zoh_pin(model, pdata, q, qd, tau, dt_s, n_sub, viscous=case[3])
        _close(q1, q_ref)
        _close(qd1, qd_ref)
    np.testing.assert_array_equal(q, q_in)
    np.testing.assert_array_equal(qd, qd_in)


def _random_arm(n: int, seed: int) -> RobotSpec:
    """A made-up n-link arm: every DH parameter and CoM entry nonzero, so no term drops out by symmetry."""
    rng = np.random.default_rng(seed)
    return from_dh(
        name=f"random{n}",
        source="test",
        alpha_rad=rng.uniform(-np.pi, np.pi, n),
        a_m=rng.uniform(-0.5, 0.5, n),
        d_m=rng.uniform(-0.5, 0.5, n),
        q_min_rad=np.full(n, -np.pi),
        q_max_rad=np.full(n, np.pi),
        mass_kg=rng.uniform(0.5, 20.0, n),
        com_m=rng.uniform(-0.3, 0.3, (n, 3)),
        inertia_kg_m2=rng.uniform(0.01, 2.0, (n, 3)),
        gravity_m_s2=np.array([0.3, -0.2, -9.81]),
    )


@pytest.mark.parametrize("n", [1, 2, 3, 9])
def test_fastdyn_any_number_of_joints(n):
    spec = _random_arm(n, seed=100 + n)
    payload, scale, b = 1.7, 1.1, np.linspace(0.1, 1.0, n)
    model = build_model(spec, payload, scale)
    pdata = model.createData()
    arm = fastdyn.pack(spec, payload, scale, b)
    rng = np.random.default_rng(n)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, n)
        qd, qdd = rng.uniform(-3.0, 3.0, (2, n))
        tau = rng.uniform(-50.0, 50.0, n)
        _close(fastdyn.rnea(arm, q, qd, qdd), pin.rnea(model, pdata, q, qd, qdd))
        _close(fastdyn.rnea(arm, q, qd, qdd), _newton_euler(spec, q, qd, qdd, payload, scale))
        _close(fastdyn.mass_matrix(arm, q), _sym(pin.crba(model, pdata, q)))
        _close(fastdyn.forward_dynamics(arm, q, qd, tau), pin.aba(model, pdata, q, qd, tau - b * qd))
        q1, qd1 = integrate.rk4_zoh(arm, q, qd, tau, 1e-3, 4)
        q_ref, qd_ref = integrate.rk4_zoh_pin(model, pdata, q, qd, tau, 1e-3, 4, viscous=b)
        _close(q1, q_ref)
        _close(qd1, qd_ref)


# --- 3. physics ----------------------------------------------------------------------------------


def test_gravity_torque_at_zero_matches_hand_computation():
    # PUMA 600 (Appendix II) at q = 0, gravity (0, 0, -9.81).  Chaining the DH
    # frames: frame 1 has z1 = y0 (alpha1 = -90 deg); frames 2 (a2 = 0.86,
    # d2 = 0.25) keeps those axes, origin o2 = (0.86, 0.25, 0); frame 3
    # (alpha3 = +90, a3 = -0.04) has z3 = z0, o3 = (0.82, 0.25, 0); o4 = o5 =
    # (0.82, 0.25, 0.86) with z4 = y0, z5 = z0; o6 = (0.82, 0.25, 1.16).
    # CoMs in the base frame (s_i in frame i):
    #   c1 = (0, 0.15, 0), c2 = (0.43, 0.25, 0), c3 = (0.82, 0.25, 0.43),
    #   c4 = (0.82, 0.25, 0.89), c5 = (0.826, 0.25, 0.86), c6 = (0.82, 0.25, 1.01).
    # Holding torque about an axis y0 through point o: tau = -9.81 sum m_j (x_cj - x_o)
    # (z0-axes carry no gravity torque: tau1 = tau4 = tau6 = 0).
    #   tau2 (o = o1, x = 0):    -9.81 (109*0.43 + 57*0.82 + 13.3*0.82 + 6.5*0.826 + 9.5*0.82)
    #                          = -9.81 * 117.675 = -1154.39175 N m
    #   tau3 (o = o2, x = 0.86): -9.81 (57 + 13.3 + 9.5)(-0.04) - 9.81 * 6.5 * (-0.034)
    #                          = -9.81 * (-3.413) = +33.48153 N m
    #   tau5 (o = o4, x = 0.82): -9.81 * 6.5 * 0.006 = -0.38259 N m
    hand = np.array([0.0, -1154.39175, 33.48153, 0.0, -0.38259, 0.0])
    spec = _robot("puma600")
    model = build_model(spec)
    q0 = np.zeros(6)
    got_pin = pin.rnea(model, model.createData(), q0, np.zeros(6), np.zeros(6))
    got_fast = fastdyn.bias(fastdyn.pack(spec), q0, np.zeros(6))
    np.testing.assert_allclose(got_pin, hand, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got_fast, hand, rtol=1e-9, atol=1e-9)


def test_free_fall_conserves_energy_under_rk4():
    # Free fall of the PUMA 600 from the thesis's start pose (Sect. 3.10), tau = 0, no friction,
    # for 0.5 s.  Classical RK4's energy error after time T at step h is of order
    #     KE_max * (T / t_c) * (h / t_c)^4,   t_c = 1 / max|qd|,
    # (local error (h / t_c)^5 relative, T / h steps).  The run reaches |qd| ~ 7.5 rad/s and
    # KE ~ 7.4e2 J, so the bound at h = 1 ms is ~ 7.4e2 * 3.8 * (7.5e-3)^4 ~ 9e-6 J (total energy
    # ~ -8e2 J; measured drift ~ 1e-9 J).  A second-order integrator would exceed it by orders of
    # magnitude (error ~ (h / t_c)^2 ~ 0.2 J), and doubling the step must grow the drift by ~16
    # (4th order; measured 16.0): checked > 10.
    spec = _robot("puma600")
    model = build_model(spec)
    data = model.createData()
    arm = fastdyn.pack(spec)
    q0 = np.deg2rad([0.0, 45.0, 45.0, 45.0, -45.0, -180.0])
    duration_s, sample_s = 0.5, 0.016

    def energy(q, qd):
        return pin.computeKineticEnergy(model, data, q, qd) + pin.computePotentialEnergy(model, data, q)

    def run(dt_s):
        n_sub = int(round(sample_s / dt_s))
        q, qd = q0.copy(), np.zeros(6)
        e0 = energy(q, qd)
        drift, qd_max, ke_max = 0.0, 0.0, 0.0
        for _ in range(int(round(duration_s / sample_s))):
            q, qd = integrate.rk4_zoh(arm, q, qd, np.zeros(6), dt_s, n_sub)
            drift = max(drift, abs(energy(q, qd) - e0))
            qd_max = max(qd_max, float(np.abs(qd).max()))
            ke_max = max(ke_max, pin.computeKineticEnergy(model, data, q, qd))
        return drift, qd_max, ke_max, e0

    drift_1ms, qd_max, ke_max, e0 = run(1e-3)
    drift_2ms, _, _, _ = run(2e-3)
    t_c = 1.0 / qd_max
    bound = ke_max * (duration_s / t_c) * (1e-3 / t_c) ** 4
    assert ke_max > 10.0, "the arm must actually fall for this test to mean anything"
    assert drift_1ms < bound, (drift_1ms, bound, e0)
    assert drift_2ms / drift_1ms > 10.0, (drift_2ms, drift_1ms)


def test_a_robot_file_is_read_again_when_it_changes_and_its_cached_spec_is_read_only(tmp_path):
    """load_robot keeps what it read (a sweep builds thousands of jobs on one arm), keyed by the file's content."""
    from archsim.dynamics.robot import ROBOT_DIR, load_robot

    path = tmp_path / "arm.toml"
    text = (ROBOT_DIR / "puma560.toml").read_text()
    path.write_text(text)
    first = load_robot(str(path))
    assert load_robot(str(path)) is first
    with pytest.raises(ValueError):
        first.mass_kg[0] = 0.0  # shared by every caller: read-only
    import re

    heavier = re.sub(r"mass_kg\s*=\s*([0-9.]+)", lambda m: f"mass_kg = {float(m.group(1)) + 1.0:.6f}", text, count=1)
    assert heavier != text
    path.write_text(heavier)
    second = load_robot(str(path))
    assert second is not first and second.mass_kg[0] == pytest.approx(first.mass_kg[0] + 1.0)


def test_an_edited_robot_file_is_simulated_as_it_now_is(tmp_path):
    """The run's context and nominal model are cached by the robot file's content, not its name."""
    from dataclasses import replace

    from archsim.dynamics.robot import ROBOT_DIR
    from archsim.loop.config import LoopConfig
    from archsim.loop.run import simulate

    path = tmp_path / "arm.toml"
    text = (ROBOT_DIR / "puma560.toml").read_text()
    path.write_text(text)
    cfg = replace(LoopConfig(robot=str(path), trajectory="puma560"), controller="ct")
    before = simulate(cfg).summary()["max_abs_error_rad"]
    assert simulate(cfg).summary()["max_abs_error_rad"] == before
    import re

    path.write_text(re.sub(r"mass_kg\s*=\s*([0-9.]+)", lambda m: f"mass_kg = {3 * float(m.group(1)):.6f}", text))
    assert simulate(cfg).summary()["max_abs_error_rad"] != before


# --- the RK4 step rule (docs/plant.md, "The step") -------------------------------------------


def test_the_step_rule_takes_the_fewest_steps_meeting_both_bounds():
    assert integrate.substeps(0.016, 0.004) == 4
    assert integrate.substeps(0.016, 0.005) == 4  # 3.2 steps: 4 of 4 ms
    assert integrate.substeps(0.016, 0.004 * (1 + 1e-12)) == 4  # no 5th step for round-off
    assert integrate.substeps(0.001, 0.004) == 1  # T itself when T is shorter than the step
    # h rate <= 2: rate 1000 /s at T = 16 ms needs 8 steps, rate 1001 needs 9; accuracy still binds below.
    assert integrate.substeps(0.016, 0.004, 1000.0) == 8
    assert integrate.substeps(0.016, 0.004, 1001.0) == 9
    assert integrate.substeps(0.016, 0.004, 10.0) == 4


def test_the_friction_rate_is_b_over_the_smallest_inertia_eigenvalue():
    # Scalar b: eig(M^-1 b I) = b / eig(M); checked with Pinocchio's mass matrix at each sample.
    spec = load_robot("puma600")
    arm = fastdyn.pack(spec, 2.0, 1.0, 3.0)  # payload 2 kg, friction 3 N m s/rad
    model = build_model(spec, payload_kg=2.0)
    data = model.createData()
    rng = np.random.default_rng(1)
    path = rng.uniform(-1.5, 1.5, (12, spec.n))
    expected = 0.0
    for q in path:
        m = pin.crba(model, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        expected = max(expected, 3.0 / np.linalg.eigvalsh(m).min())
    assert integrate.friction_rate_per_s(arm, path) == pytest.approx(expected, rel=1e-9)
    assert integrate.friction_rate_per_s(fastdyn.pack(spec), path) == 0.0


@pytest.mark.parametrize("friction", [0.0, 1.0, 10.0])
def test_the_default_step_meets_the_error_budget(friction):
    # 1e-6 rad over a whole run against a step 40x finer (computed torque at 4.25 m/s, the fastest
    # thesis speed); with friction 10 N m s/rad the stability bound sets the step (15 per sample),
    # without it RK4 diverged at 2 ms.
    from archsim.loop.config import LoopConfig
    from archsim.loop.run import setup, simulate

    cfg = LoopConfig(controller="ct", speed_m_s=4.25, friction_nms_rad=friction)
    run, fine = simulate(cfg), simulate(cfg.set("plant.substep_s", 1e-4))
    assert run.failure == "" and fine.failure == ""
    assert np.max(np.abs(run.q_rad - fine.q_rad)) < 1e-6
    assert setup(cfg).n_sub == {0.0: 4, 1.0: 4, 10.0: 15}[friction]
