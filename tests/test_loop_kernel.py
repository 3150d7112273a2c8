"""Oracle tests: the compiled closed loop (archsim/loop/kernel.py) against the plain-Python loop (tests/oracle_loop.py).

Every controller, identifier and Timing feature, and every failure reason, run
through both from the same set-up.  ACTC runs must agree bit for bit:
the kernel calls the same numba building blocks in the same order, and the
Kalman-identified loop amplifies a 1e-15 relative perturbation to ~1e-3 rad
(docs/plant.md, "Closed-loop kernel"), so anything short of bitwise would
not meet 1e-9 either.  The baselines use fastdyn's mass matrix and bias where
the reference calls Pinocchio: 1e-9 relative.
"""

import numpy as np
import pytest

from archsim.algorithms.kalman_reference import KalmanIdentifier
from archsim.algorithms.kalman_rule import KalmanSettings
from archsim.algorithms.kalman import kalman_theta
from archsim.loop.config import LoopConfig
from archsim.loop.run import simulate
from oracle_loop import bitwise, run_oracle
from archsim.loop import registry
from archsim.dynamics.robot import ROBOT_DIR
from archsim.loop.timing import Timing

P3 = {"robot": "puma560", "trajectory": "puma560"}


def run_both(cfg: LoopConfig):
    return simulate(cfg, record_theta=True), run_oracle(cfg, record_theta=True)


def assert_same_run(fast, ref, bitwise: bool):
    assert fast.failure == ref.failure
    assert fast.diverged_at_s == ref.diverged_at_s
    assert (fast.theta is None) == (ref.theta is None)
    for name in ("t_s", "q_rad", "qd_rad_s", "tau_nm", "gain") + (("theta",) if ref.theta is not None else ()):
        a, b = getattr(fast, name), getattr(ref, name)
        assert a.shape == b.shape, name
        if bitwise:
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9, err_msg=name)


CASES = {
    # controllers and identifiers
    "actc-kalman": LoopConfig(**P3),
    "actc-thesis": LoopConfig(**P3, identifier="thesis"),
    "actc-frozen": LoopConfig(**P3, identifier="frozen"),
    "ct": LoopConfig(**P3, controller="ct"),
    "ct-scaled-model": LoopConfig(**P3, controller="ct", model_scale=1.2),
    "pid": LoopConfig(**P3, controller="pid"),
    "pid-gravity": LoopConfig(**P3, controller="pid-gravity", model_scale=0.8),
    # lag
    "kalman-lag1": LoopConfig(**P3, timing=Timing(lag_samples=1)),
    "kalman-lag3": LoopConfig(**P3, timing=Timing(lag_samples=3)),
    "thesis-lag1": LoopConfig(**P3, identifier="thesis", timing=Timing(lag_samples=1)),
    "thesis-lag3": LoopConfig(**P3, identifier="thesis", timing=Timing(lag_samples=3)),
    "thesis-lag-pattern": LoopConfig(**P3, identifier="thesis", timing=Timing(lag_samples=3, lag_per_sample=(0, 1, 3, 2))),
    "kalman-lag-pattern": LoopConfig(**P3, timing=Timing(lag_samples=1, lag_per_sample=(0, 1, 1, 0))),
    # lag modes: the default identifier is compensated by default, the thesis's literal
    "kalman-lag3-literal": LoopConfig(**P3, lag_mode="literal", timing=Timing(lag_samples=3)),
    "thesis-lag3-compensated": LoopConfig(**P3, identifier="thesis", lag_mode="compensated", timing=Timing(lag_samples=3)),
    "kalman-lag-pattern-compensated": LoopConfig(**P3, timing=Timing(lag_samples=3, lag_per_sample=(0, 3, 1, 2))),
    "thesis-every3-period-lag2-compensated": LoopConfig(**P3, identifier="thesis", lag_mode="compensated",
                                                         timing=Timing(id_every=3, id_mode="period", lag_samples=2)),
    "puma600-kalman-lag4-delay": LoopConfig(speed_m_s=3.5, timing=Timing(lag_samples=4, control_delay_s=0.0113)),
    "frozen-lag-pattern-beyond-lag-samples": LoopConfig(**P3, identifier="frozen", timing=Timing(lag_per_sample=(0, 4, 2))),
    # reduced-rate identifier, both readings
    "kalman-every3-skip": LoopConfig(**P3, timing=Timing(id_every=3, id_mode="skip")),
    "kalman-every3-period": LoopConfig(**P3, timing=Timing(id_every=3, id_mode="period")),
    "thesis-every3-skip": LoopConfig(**P3, identifier="thesis", timing=Timing(id_every=3, id_mode="skip")),
    "thesis-every3-period": LoopConfig(**P3, identifier="thesis", timing=Timing(id_every=3, id_mode="period", lag_samples=2)),
    "frozen-every3-period": LoopConfig(**P3, identifier="frozen", timing=Timing(id_every=3, id_mode="period")),
    # control delay on the sub-step grid, dual rate
    "kalman-delay": LoopConfig(**P3, timing=Timing(control_delay_s=0.005)),
    "thesis-delay-lag1": LoopConfig(**P3, identifier="thesis", timing=Timing(control_delay_s=0.005, lag_samples=1)),
    "ct-delay-beyond-a-sample": LoopConfig(**P3, controller="ct", timing=Timing(control_delay_s=0.02)),
    "kalman-delay-computed-input": LoopConfig(**P3, id_input="computed", timing=Timing(control_delay_s=0.005)),
    "thesis-delay-beyond-a-sample": LoopConfig(**P3, identifier="thesis", timing=Timing(control_delay_s=0.0186)),
    "kalman-model-every4": LoopConfig(**P3, timing=Timing(model_every=4)),
    "thesis-model-every4-lag1": LoopConfig(**P3, identifier="thesis", timing=Timing(model_every=4, lag_samples=1)),
    "ct-model-every4": LoopConfig(**P3, controller="ct", timing=Timing(model_every=4)),
    # a model older than its sample (dual rate: Timing.model_age), younger and older than model_every
    "ct-model-every4-age3": LoopConfig(**P3, controller="ct", timing=Timing(model_every=4, model_age=3)),
    "ct-model-every2-age5-noise": LoopConfig(**P3, controller="ct", noise_rad=0.001, seed=2,
                                             timing=Timing(model_every=2, model_age=5)),
    "frozen-model-every4-age6": LoopConfig(**P3, identifier="frozen", timing=Timing(model_every=4, model_age=6)),
    # unknown payload, friction, encoder noise
    "kalman-payload-friction-noise": LoopConfig(**P3, payload_kg=2.0, friction_nms_rad=0.5, noise_rad=0.001, seed=3),
    "thesis-payload-friction-noise": LoopConfig(**P3, identifier="thesis", payload_kg=2.0, friction_nms_rad=0.5, noise_rad=0.001, seed=4),
    "ct-payload-friction-noise": LoopConfig(**P3, controller="ct", payload_kg=2.0, friction_nms_rad=0.5, noise_rad=0.001, seed=5),
    "pid-gravity-noise": LoopConfig(**P3, controller="pid-gravity", noise_rad=0.001, seed=6),
    "kalman-1ms-substep": LoopConfig(**P3, substep_s=0.001, timing=Timing(control_delay_s=0.003)),
    # DAPC diverges on the registry's three-joint case within 16 samples (its result, docs/algorithms.md): its
    # closed loop runs long here (the whole 3.3 s move with a 5 kg payload at 1.25 m/s)
    "puma600-dapc-payload5": LoopConfig(controller="dapc", speed_m_s=1.25, payload_kg=5.0),
    # the six-joint arm
    "puma600-kalman": LoopConfig(),
    "puma600-thesis": LoopConfig(identifier="thesis", timing=Timing(lag_samples=3)),
    "puma600-ct": LoopConfig(controller="ct", speed_m_s=3.5),
    "puma600-kalman-period-noise": LoopConfig(noise_rad=0.001, seed=1, timing=Timing(id_every=2, id_mode="period")),
}


def registry_cases() -> dict[str, LoopConfig]:
    """Every registered controller, with every registered identifier in each of its lag modes if it uses one.

    Enumerated from the registry, so a new plug-in is an oracle case as it is registered.  A lag, a
    control delay (what actc-predict predicts over) and a dual-rate model older than its sample, so every
    part of a step runs.
    """
    timing = Timing(lag_samples=1, control_delay_s=0.005, model_every=2, model_age=1)
    cases = {}
    for ctrl in registry.controllers():
        if not ctrl.uses_identifier:
            cases[ctrl.name] = LoopConfig(**P3, controller=ctrl.name, timing=timing)
            continue
        for ident in registry.identifiers():
            for mode in ident.lag_modes:
                cases[f"{ctrl.name}/{ident.name}/{mode}"] = LoopConfig(
                    **P3, controller=ctrl.name, identifier=ident.name, lag_mode=mode, timing=timing)
    return cases


REGISTRY_CASES = registry_cases()
#: Plug-ins whose registry case diverges within 20 samples, and the CASES entry that runs them long.
SHORT = {"dapc": "puma600-dapc-payload5"}


@pytest.mark.parametrize("name", list(REGISTRY_CASES))
def test_every_registered_plug_in_equals_its_reference(name):
    cfg = REGISTRY_CASES[name]
    fast, ref = run_both(cfg)
    assert_same_run(fast, ref, bitwise=bitwise(cfg))
    if name in SHORT:  # it diverges early (a result, not a crash); its long oracle run is SHORT[name]
        assert fast.failure is not None and SHORT[name] in CASES, name
        return
    assert len(fast.tau_nm) > 20, (name, fast.failure)  # it ran long enough to test something


def test_the_registry_cases_cover_every_plug_in():
    names = {part for case in REGISTRY_CASES for part in case.split("/")}
    assert {p.name for p in registry.controllers() + registry.identifiers()} <= names
    assert {"model-reference", "actc-predict"} <= names  # the two the oracle once left out


@pytest.mark.parametrize("name", list(CASES))
def test_compiled_loop_equals_the_reference(name):
    cfg = CASES[name]
    fast, ref = run_both(cfg)
    assert_same_run(fast, ref, bitwise=bitwise(cfg))


# One configuration per failure reason, with the reason it must stop for.
FAILING = {
    "tracking error beyond 1 rad": LoopConfig(identifier="thesis", options=(("identifier.thesis.alpha", 1.0),
                                                                             ("identifier.thesis.lambda", 1.0))),
    "torque beyond 1e5 N m": LoopConfig(controller="pid"),
    "Kalman covariance lost positive definiteness": LoopConfig(lag_mode="literal", timing=Timing(lag_samples=10)),
    "RLS covariance lost positive definiteness (TEMP <= 0)": LoopConfig(identifier="thesis", options=(("identifier.thesis.alpha", 1e-6), ("identifier.thesis.lambda", 1.0)), timing=Timing(lag_samples=2)),
    # lambda = 0.5 doubles P every sample along unexcited directions: trace P passes 1e12 x its start.
    "identifier covariance blew up (trace P beyond 1e12 x trace P(0) + trace Q)":
        LoopConfig(**P3, identifier="thesis", options=(("identifier.thesis.lambda", 0.5), ("identifier.thesis.alpha", 4e-8))),
    # P(0) = 1e305 I: psi^T P psi overflows in the first update, the gain is inf / inf.
    "identifier diverged (non-finite Theta or P)": LoopConfig(identifier="thesis", options=(("identifier.thesis.alpha", 1e305), ("identifier.thesis.lambda", 1.0))),
}


#: Stiff viscous friction under a 2 ms RK4 step (h b / D_ii >> 1) overflows within a sample.
#: The loop's step rule (integrate.substeps) never takes such a step, so the run is set up and its
#: step forced, as a user's cannot be; pid, because the friction would amplify the ~1e-13 difference
#: between fastdyn's and Pinocchio's gravity under ct.
STIFF = LoopConfig(**P3, controller="pid", friction_nms_rad=1e3)
FAILING["non-finite plant state"] = STIFF


def forced_step_runs(cfg: LoopConfig):
    """``cfg`` run by both engines with 8 RK4 steps per sample, whatever its friction asks."""
    from archsim.loop.run import RunResult, _run_compiled, setup
    from oracle_loop import oracle_loop

    run = setup(cfg)
    run.n_sub, run.h_s = 8, cfg.timing.period_s / 8
    results = []
    for out in (_run_compiled(run, True), oracle_loop(run, record_theta=True)):
        ctx = run.ctx
        results.append(RunResult(
            config=cfg, t_s=ctx.t_s[: out.n_states], q_rad=out.q_log[: out.n_states],
            qd_rad_s=out.qd_log[: out.n_states], q_des_rad=ctx.q_des[: out.n_states], tau_nm=out.tau[: out.n_tau],
            gain=out.gain[: out.n_tau], speed_m_s=ctx.speed_m_s,
            diverged_at_s=None if out.stop < 0 else float(ctx.t_s[out.stop]), failure=out.failure, wall_s=0.0,
            theta=out.theta, stopped_by=getattr(out, "stopped_by", None)))
    return results


def test_the_step_rule_integrates_stiff_friction_stably():
    run = simulate(STIFF)
    assert run.failure == "" and run.diverged_at_s is None


@pytest.mark.parametrize("reason", list(FAILING))
def test_each_failure_stops_at_the_same_sample_for_the_same_reason(reason):
    cfg = FAILING[reason]
    fast, ref = forced_step_runs(cfg) if cfg is STIFF else run_both(cfg)
    assert ref.failure == reason
    assert ref.diverged_at_s is not None
    # what stopped it, for the tables and plots: the identifier's update, or the loop diverging
    identifier_reasons = ("covariance", "identifier")
    assert fast.stopped_by == ("identifier" if any(w in reason for w in identifier_reasons) else "loop")
    # pid touches no dynamics model, so it too is bitwise.
    assert_same_run(fast, ref, bitwise=bitwise(cfg))


def test_singular_a_prime_stops_both_engines(tmp_path):
    # Link 1's inertia about joint 1's axis (its DH frame's y) made enormous: A' = T D^-1
    # then has a pivot ~1e-18 of its largest entry, below the 1e-14 threshold.
    shipped = (ROBOT_DIR / "puma560.toml").read_text()
    text = shipped.replace("inertia_kg_m2 = [0.0071, 0.0267, 0.0267]", "inertia_kg_m2 = [0.0071, 1e16, 0.0267]")
    assert text != shipped
    path = tmp_path / "heavy560.toml"
    path.write_text(text)
    for identifier in ("thesis", "frozen"):
        fast, ref = run_both(LoopConfig(robot=str(path), trajectory="puma560", identifier=identifier))
        assert ref.failure == "singular A' in the control solve"
        assert_same_run(fast, ref, bitwise=True)


def test_kalman_theta_helper_equals_the_identifiers_theta():
    rng = np.random.default_rng(0)
    n, m = 3, 3 + 1 + 6
    settings = KalmanSettings(
        u_scale=rng.uniform(1, 100, n), yc_scale=rng.uniform(0.1, 10, 6),
        p0_diag=np.ones((n, m)), q_diag=np.ones((n, m)), r_var=np.ones(n),
    )
    ident = KalmanIdentifier(settings)
    rows = rng.normal(size=(n, m))
    out = np.full((n + m, n), np.nan)
    kalman_theta(rows, ident.phi_scale(), out)
    np.testing.assert_array_equal(out, ident.theta((rows, None)))


def test_the_pinocchio_plant_in_the_oracle_agrees_with_the_compiled_plant():
    # The kernel integrates fastdyn's dynamics; the oracle can integrate pin.aba instead
    # (tests/test_dynamics.py: 1e-9 per call).  Over a whole computed-torque run they stay within 1e-8 rad.
    cfg = LoopConfig(**P3, controller="ct")
    fast, ref = simulate(cfg), run_oracle(cfg, plant_backend="pinocchio")
    assert ref.failure == fast.failure == ""
    np.testing.assert_allclose(fast.q_rad, ref.q_rad, rtol=0, atol=1e-8)
    assert not np.array_equal(fast.q_rad, ref.q_rad)  # two integrators, really


def test_no_engine_in_the_config_or_its_key():
    d = LoopConfig().to_dict()
    assert "engine" not in d and "plant" not in d
    assert d["options"] == {"identifier.kalman.box_sigmas": 0.0, "identifier.kalman.cap_factor": 0.0,
                            "identifier.kalman.gate_chi2": 23.93, "identifier.kalman.q_factor": 100.0,
                            "identifier.kalman.r_factor": 1.0, "identifier.kalman.rated_payload_kg": 5.0}
