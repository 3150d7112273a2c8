"""The shipped identifiers and controllers, declared: name, summary, parameters, and where their code is.

One declaration per plug-in (:mod:`archsim.contract`), listed by
:mod:`archsim.loop.registry`.  Each plug-in's code (its set-up, compiled step,
Theta) stays in its own module (:mod:`archsim.algorithms.kalman` and so on)
and is named here by a :class:`~archsim.contract.Lazy`, imported when a
loop is built or a set-up runs.  So this module, the parameter table and every
command's parser import neither numba nor Pinocchio: ``archsim --help`` and a
bad argument answer in a fraction of a second (docs/layout.md).  The task
graphs (what an architecture schedules) are light and imported as they are,
except ``actc-predict``'s, which lives with its compiled step.

A plug-in's own parameters are declared here once (keys
``identifier.<name>.*``, ``controller.<name>.*``); their values reach the
plug-in's set-up through ``cfg.get(key)``.
"""

from __future__ import annotations

from archsim.algorithms import alc_graph, capc_graph, ct_graph
from archsim.algorithms.control_graph import ACTC_MODEL_STEPS, actc_graph
from archsim.algorithms.gstc_graph import gstc_graph, gstc_joint_graph
from archsim.algorithms.dapc_graph import dapc_graph, dapc_joint_graph
from archsim.algorithms.kalman_graph import kalman_graph
from archsim.algorithms.kalman_shared_graph import kalman_shared_graph
from archsim.algorithms.kalman_split_graph import actc_split_graph, kalman_split_graph
from archsim.algorithms.pid_graph import LOOP_MODEL_STEPS, pid_gravity_graph, pid_loop_graph
from archsim.algorithms.pidc_graph import pidc_graph, pidc_joint_graph
from archsim.algorithms.ppst_graph import ppst_graph, ppst_joint_graph
from archsim.algorithms.rls_graph import rls_graph
from archsim.contract import Param
from archsim.contract import Controller, Identifier, Lazy, Setting


def _code(module: str, name: str) -> Lazy:
    return Lazy(f"archsim.algorithms.{module}:{name}")


KALMAN_PARAMS = (
    Param("identifier.kalman.q_factor", "float", 100.0, "", "Q = factor x the rule's random-walk variance; 100 is the "
          "geometric middle of the plateau (x1 to x1e4) over which the errors are flat, chosen before archsim's "
          "runs, not fitted to the thesis's claims (docs/parameters.md).", "--q-factor", low=0, allowed_text="a factor >= 0"),
    Param("identifier.kalman.r_factor", "float", 1.0, "", "R times this factor (the gain sweep's noise ratio); "
          "1 = the rule's R.", "--r-factor", low=0, low_open=True, allowed_text="a factor > 0"),
    Param("identifier.kalman.gate_chi2", "float", 23.93, "", "Innovation gate (under noise only): an update with "
          "e^2 / s above this bound is made with s = e^2 / bound. Rule: the chi-square (1 degree of freedom) bound "
          "a Gaussian innovation passes with probability 1e-6, one false gate in 10^6 updates (a 1000-seed study "
          "makes ~1e6 per joint); 0 = off (docs/algorithms.md, Safeguards).", "--gate-chi2", low=0,
          allowed_text="a bound >= 0 (0: off)"),
    Param("identifier.kalman.box_sigmas", "float", 0.0, "", "Parameter projection (under noise only): each "
          "identified parameter is kept within this many sqrt(P(0)) of its start Theta(q_0); rule when on: 1, "
          "sqrt(P(0)) being by the settings rule the parameter's largest deviation on the path plus a rated "
          "payload's. 0 = off, the default: at 1 it halves the seeds that diverge at sigma = 1e-4 rad but 5 of 100 "
          "seeds track at 1.25 m/s under sigma = 0.001 rad against 29 without (docs/algorithms.md, Safeguards).",
          "--box-sigmas", low=0, allowed_text="a width >= 0 (0: off)"),
    Param("identifier.kalman.cap_factor", "float", 0.0, "", "Covariance bound (under noise only): the random walk "
          "stops adding to a parameter's variance at this times its P(0); 0 = off, the default: at 1 it stalls "
          "the filter where the run's walk outgrows P(0) (4.25 m/s: 42 of 300 seeds diverge at lag 8 against 2 "
          "without; docs/algorithms.md, Safeguards).", "--cap-factor", low=0,
          allowed_text="a factor >= 0 (0: off)"),
    Param("identifier.kalman.rated_payload_kg", "float", 5.0, "kg", "The payload P(0) must cover: the PUMA 600's "
          "rated load (App. II).", "--rated-payload-kg", low=0, allowed_text="a mass >= 0 kg"),
)

KALMAN_SHARED_PARAMS = (
    Param("identifier.kalman-shared.q_factor", "float", 100.0, "", "Q = factor x the rule's random-walk variance, "
          "before the merge: the bank's factor and reason (the geometric middle of its flat plateau), kept so that "
          "the two identifiers differ only in sharing P (docs/algorithms.md, The shared covariance).",
          "--shared-q-factor", low=0, allowed_text="a factor >= 0"),
    Param("identifier.kalman-shared.r_factor", "float", 1.0, "", "R times this factor before the normalisation "
          "(the gain sweep's noise ratio); 1 = the rule's R.", "--shared-r-factor", low=0, low_open=True,
          allowed_text="a factor > 0"),
    Param("identifier.kalman-shared.rated_payload_kg", "float", 5.0, "kg", "The payload P(0) must cover: the "
          "PUMA 600's rated load (App. II), as the bank.", "--shared-payload-kg", low=0,
          allowed_text="a mass >= 0 kg"),
    Param("identifier.kalman-shared.merge", "choice", "geometric", "", "How the joints' normalised P0_j / R_j and "
          "Q_j / R_j become one diagonal: the geometric mean (a filter's behaviour follows P / R on a log scale; "
          "the mean mistunes every joint by at most a factor and its reciprocal); max, min and arithmetic are "
          "sensitivity cases, fixed before any run (docs/algorithms.md).", "--shared-merge",
          choices=("geometric", "max", "min", "arithmetic")),
)

THESIS_PARAMS = (
    Param("identifier.thesis.alpha", "float", None, "", "P(0) = alpha I. The thesis gives none for Chapters 4 "
          "and 5 (Sect. 2.7's 1000 I is that of its single input examples); the default is a rule fixed in "
          "advance: the mean over "
          "A', B', C' of (prior deviation of the nominal Theta from Theta(q_0) along the path + payload change)^2 over "
          "the exact model's one-step residual (algorithms/rls_rule.py, docs/reproduction.md). Sect. 2.7's 1000 I is "
          "its sensitivity case; the reproduction reports the windows over alpha x lambda.",
          "--alpha", low=0, low_open=True, allowed_text="P(0) scale > 0", default_text="the rule's"),
    Param("identifier.thesis.lambda", "float", None, "", "Forgetting factor; the default is the rule's: 1 - 1/N_eff, "
          "N_eff the samples over which the nominal Theta changes by its own prior uncertainty along the path (1 = "
          "none, as Sect. 2.7, for a path on which it does not change).",
          "--lambda", low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]",
          default_text="the rule's"),
    Param("identifier.thesis.rated_payload_kg", "float", 5.0, "kg", "The payload the rule's P(0) covers: the PUMA "
          "600's rated load (App. II), as the default identifier's rule.", "--thesis-payload-kg", low=0,
          allowed_text="a mass >= 0 kg"),
    Param("identifier.thesis.startup_samples", "int", 0, "samples", "Identify-only start-up (Sect. 2.7): for the "
          "first this many samples the law keeps Theta(0) while the identifier updates. 0 = none; Sect. 2.7's "
          "sensitivity case uses p = 2n + 1 + n(n+1)/2 (34 for n = 6) (docs/reproduction.md).", "--startup-samples",
          low=0, allowed_text="an integer >= 0"),
)

KALMAN = Identifier(
    name="kalman",
    summary="archsim's default: one scaled random-walk Kalman filter per joint, settings from a fixed rule",
    params=KALMAN_PARAMS,
    failure="Kalman covariance lost positive definiteness",
    setup=_code("kalman_setup", "_setup"),
    step=_code("kalman", "kalman_step"),
    theta=_code("kalman", "kalman_theta"),
    lag_modes=("compensated", "literal", "controller"),  # compensated first: the default identifier takes a lag
    graph=kalman_graph,
    reference=_code("kalman_reference", "KalmanIdentifier"),
    rule=_code("kalman_rule", "rule"),
    # Its gain is the measurement-noise ratio: R times a factor, from the rule's R up (docs/reproduction.md).
    gain=Setting("identifier.kalman.r_factor", "r_factor", (1.0, 1e2, 1e4, 1e6, 1e8)),
    windows=(Setting("identifier.kalman.r_factor", "R factor", (1.0, 1e2, 1e4, 1e6, 1e8)),),
)

KALMAN_SHARED = Identifier(
    name="kalman-shared",
    summary="one scaled random-walk Kalman filter for all joints: one covariance P (m x m), the RLS's structure",
    params=KALMAN_SHARED_PARAMS,
    failure="Kalman covariance lost positive definiteness",
    setup=_code("kalman_shared", "_setup"),
    step=_code("kalman_shared", "kalman_shared_step"),
    theta=_code("kalman_shared", "kalman_theta"),
    lag_modes=("compensated", "literal", "controller"),
    graph=kalman_shared_graph,
    reference=_code("kalman_shared", "SharedKalmanIdentifier"),
    rule=_code("kalman_shared", "rule"),
)

KALMAN_SPLIT = Identifier(
    name="kalman-split",
    summary="the arm/wrist decomposition of Sect. 4.1.4: kalman's filter bank on two three-joint models, "
            "arm-wrist coupling neglected",
    params=(),  # the default identifier's rule and factors (algorithms/kalman_split.py)
    failure="Kalman covariance lost positive definiteness",
    setup=_code("kalman_split", "_setup"),
    step=_code("kalman_split", "split_step"),
    theta=_code("kalman_split", "split_theta_step"),
    lag_modes=("compensated", "literal"),  # as kalman
    graph=kalman_split_graph,
    reference=_code("kalman_split", "SplitIdentifier"),
)

THESIS = Identifier(
    name="thesis",
    summary="the thesis's multivariable RLS, Sect. 5.1 steps 1-7 exactly as written",
    params=THESIS_PARAMS,
    failure="RLS covariance lost positive definiteness (TEMP <= 0)",
    setup=_code("rls", "_setup"),
    step=_code("rls", "thesis_step"),
    theta=_code("rls", "thesis_theta"),
    lag_modes=("literal", "compensated", "controller"),  # literal first: the thesis's RLS as written
    graph=rls_graph,
    reference=_code("rls", "ThesisRLS"),
    rule=_code("rls_rule", "rule"),
    # The gain sweep varies alpha alone, at Sect. 2.7's lambda; the windows take the rule's setting (None) and
    # Sect. 2.7's beside a grid fixed in advance (docs/reproduction.md).
    gain=Setting("identifier.thesis.alpha", "alpha", (1e-8, 2e-8, 4e-8, 8e-8, 1.6e-7, 3.2e-7),
                 fixed=(("identifier.thesis.lambda", 1.0),)),
    windows=(Setting("identifier.thesis.alpha", "alpha", (None, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 1.0, 1e2, 1e3)),
             Setting("identifier.thesis.lambda", "lambda", (None, 0.99, 1.0))),
)

MODEL_REFERENCE_PARAMS = (
    Param("identifier.model-reference.alpha", "float", 1000.0, "", "F(0) = alpha I, the adaptation gain's start: "
          "the same rule as the thesis's RLS (Sect. 2.7's 1000 I), so the two differ only in the model the "
          "regressor comes from.", "--mr-alpha", low=0, low_open=True, allowed_text="a gain scale > 0"),
    Param("identifier.model-reference.lambda", "float", 1.0, "", "Forgetting factor of the adaptation gain; 1 = "
          "a decreasing gain, the condition of Landau's asymptotic unbiasedness.", "--mr-lambda", low=0,
          low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
)

MODEL_REFERENCE = Identifier(
    name="model-reference",
    summary="model-reference (output-error) identification, Sect. 4.3.1 (Landau 1976): a parallel model's outputs in "
            "the regressor",
    params=MODEL_REFERENCE_PARAMS,
    failure="model-reference adaptation gain lost positive definiteness",
    setup=_code("model_reference", "_setup"),
    step=_code("model_reference", "model_reference_step"),
    theta=_code("model_reference", "model_reference_theta"),
    lag_modes=("literal",),
    reference=_code("model_reference", "ModelReferenceIdentifier"),
)

FROZEN = Identifier(
    name="frozen",
    summary="no adaptation: Theta stays at its value at q_0",
    params=(),
    failure="",
    setup=_code("frozen", "_setup"),
    step=_code("frozen", "frozen_step"),
    theta=_code("frozen", "frozen_theta"),
    lag_modes=("literal", "compensated", "controller"),  # no lag to handle: all are the same
    adapts=False,
    reference=_code("frozen", "FrozenIdentifier"),
)

ACTC = Controller(
    name="actc",
    summary="adaptive computed torque (Sect. 5.2) on the identified model Theta(k-N)",
    params=(),
    uses_identifier=True,
    setup=_code("actc", "_setup"),
    step=_code("actc", "actc_step"),
    graph=actc_graph,              # what actc_step computes (elimination, not the thesis's inverse)
    model_steps=ACTC_MODEL_STEPS,
    guards_law=True,
    reference=_code("actc", "ActcReference"),
)

ACTC_PREDICT = Controller(
    name="actc-predict",
    summary="ACTC on the state predicted, with the identified model, at the instant its torque will act",
    params=(),
    uses_identifier=True,
    setup=_code("predict", "_setup"),
    step=_code("predict", "predict_step"),
    graph=_code("predict", "predict_graph"),
    model_steps=ACTC_MODEL_STEPS,
    guards_law=True,
    reference=_code("predict", "PredictReference"),
)

ACTC_SPLIT = Controller(
    name="actc-split",
    summary="the ACTC law on the arm/wrist decomposition (Sect. 4.1.4): one three-joint law per group, for "
            "--identifier kalman-split",
    params=(),
    uses_identifier=True,
    setup=_code("actc_split", "_setup"),
    step=_code("actc_split", "actc_split_step"),
    graph=actc_split_graph,
    model_steps=ACTC_MODEL_STEPS,
    reference=_code("actc_split", "ActcSplitReference"),
)

CT = Controller(name="ct", summary="computed torque with the fixed nominal model (the exact model: the yardstick)",
                params=(), uses_identifier=False, setup=_code("baselines", "_ct_setup"),
                step=_code("baselines", "ct_step"), graph=ct_graph.ct_graph, model_steps=ct_graph.MODEL_STEPS,
                reference=_code("baselines", "CtReference"))
PID = Controller(name="pid", summary="independent-joint PID, Craig (10.27)", params=(), uses_identifier=False,
                 setup=_code("baselines", "_pid_setup"), step=_code("baselines", "pid_step"), graph=pid_loop_graph,
                 model_steps=LOOP_MODEL_STEPS, refreshes_model=False, reference=_code("baselines", "PidReference"))
PID_GRAVITY = Controller(name="pid-gravity", summary="PID with nominal gravity compensation, Craig (10.28)",
                         params=(), uses_identifier=False, setup=_code("baselines", "_pid_gravity_setup"),
                         step=_code("baselines", "pid_gravity_step"), graph=pid_gravity_graph,
                         model_steps=LOOP_MODEL_STEPS, refreshes_model=False,
                         reference=_code("baselines", "PidReference"))

CAPC_PARAMS = (
    Param("controller.capc.q_factor", "float", 1.0, "", "Q = diag(rho I, I) of (3.18) with the position weight "
          "rho times this factor; 1 = the rule's rho, which with the rule's R gives a unit-inertia double "
          "integrator the double closed-loop pole exp(-w T) of the other controllers' critically damped servo "
          "(w = servo.omega_rad_s; docs/algorithms.md, CAPC). Lee and Chung found the law sensitive to Q and R "
          "(Sect. 3.12): its windows vary both factors.", "--capc-q-factor", low=0, low_open=True,
          allowed_text="a factor > 0"),
    Param("controller.capc.r_factor", "float", 1.0, "", "R = diag(r / D_jj(q_0)^2) of (3.18) times this factor; 1 = "
          "the rule's r (with the rule's Q: a double pole at exp(-w T) per joint of nominal inertia D_jj).",
          "--capc-r-factor", low=0, low_open=True, allowed_text="a factor > 0"),
    Param("controller.capc.alpha", "float", 1.0, "", "P(0) = alpha diag(1 / s_i^2) of the RLS of A, B, s the "
          "regressor's scales (e, w e, D_jj w^2 e; e = 0.05 rad, the tracking bound): 1 = one regressor entry at its "
          "scale gives the first update the gain alpha / (1 + alpha) = 1/2; A(0), B(0) from the nominal model "
          "at q_0 (Sect. 3.11).", "--capc-alpha", low=0, low_open=True, allowed_text="a P(0) scale > 0"),
    Param("controller.capc.lambda", "float", 1.0, "", "Forgetting factor of the RLS of A, B; 1 = none (Sect. 2.7's): "
          "a closed loop that tracks barely excites the perturbation model, and forgetting would wind P up.",
          "--capc-lambda", low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
)

CAPC = Controller(
    name="capc",
    summary="centralized adaptive perturbation control, Sect. 3.5 (Lee and Chung 1984): nominal torque plus a "
            "one-step LQ feedback on an RLS-identified perturbation model",
    params=CAPC_PARAMS,
    uses_identifier=False,  # a self-tuner: its RLS of A, B is in its own state (docs/algorithms.md, CAPC)
    setup=_code("capc", "_setup"),
    step=_code("capc", "capc_step"),
    graph=capc_graph.capc_graph,
    model_steps=capc_graph.MODEL_STEPS,
    refreshes_model=False,  # its RLS and gain run every sample: model_every, model_age change nothing
    self_tuning=True,
    reference=_code("capc", "CapcReference"),
    failure="CAPC solve failed (R + B^T Q B singular, or the RLS of A, B lost positive definiteness)",
    windows=(Setting("controller.capc.r_factor", "R factor", (1e-2, 1e-1, 1.0, 1e1, 1e2)),
             Setting("controller.capc.q_factor", "Q factor", (1e-2, 1e-1, 1.0, 1e1, 1e2))),
)

PIDC_PARAMS = (
    Param("controller.pidc.lambda", "float", 1.0, "", "Forgetting factor of each joint's RLS: Sect. 2.7's "
          "lambda = 1.0, the thesis's value for its self-tuners (Sect. 3.10 gives none for PIDC).", "--pidc-lambda",
          low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
    Param("controller.pidc.p0", "float", 1000.0, "", "P(0) = p0 I of each joint's RLS: Sect. 2.7's 1000 I, the "
          "thesis's value for its self-tuners (Sect. 3.10 gives none for PIDC).", "--pidc-p0", low=0,
          low_open=True, allowed_text="a P(0) scale > 0"),
    Param("controller.pidc.guess_factor", "float", 1.0, "", "The initial guess theta_j(0) = [-2, 1, b, b], "
          "b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold model of the joint as its nominal inertia's "
          "double integrator (factor 1), a rule fixed in advance where the thesis (Sect. 3.11) finds only "
          "trial and error; the windows vary the factor (the thesis's sensitivity to the initial guess).",
          "--pidc-guess-factor", low=0, low_open=True, allowed_text="a factor > 0"),
)

PIDC = Controller(
    name="pidc",
    summary="adaptive PID, one per joint (thesis Sect. 3.7): per-joint RLS on a SISO model (3.22), poles placed "
            "at A_m (3.24), PID (3.23) plus nominal gravity",
    params=PIDC_PARAMS,
    uses_identifier=False,
    setup=_code("pidc", "_setup"),
    step=_code("pidc", "pidc_step"),
    graph=pidc_graph,
    refreshes_model=False,
    self_tuning=True,
    reference=_code("pidc", "PidcReference"),
    joint_graph=pidc_joint_graph,
    windows=(Setting("controller.pidc.guess_factor", "guess factor", (0.01, 0.1, 1.0, 10.0, 100.0)),),
    parameters=_code("pidc", "parameters"),
)

GSTC_PARAMS = (
    Param("controller.gstc.lambda", "float", 1.0, "", "Forgetting factor of each joint's RLS of A, B, h: Sect. "
          "2.7's lambda = 1.0, the thesis's value for its self-tuners (Sect. 3.10 gives none for GSTC).",
          "--gstc-lambda", low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
    Param("controller.gstc.p0", "float", 1000.0, "", "P(0) = p0 I of each joint's RLS: Sect. 2.7's 1000 I, the "
          "thesis's value for its self-tuners (Sect. 3.10 gives none for GSTC).", "--gstc-p0", low=0,
          low_open=True, allowed_text="a P(0) scale > 0"),
    Param("controller.gstc.guess_factor", "float", 1.0, "", "The initial guess theta_j(0) = [-2, 1, b, b, -2 b "
          "G_j(q_0)], b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold model of the joint as its nominal "
          "inertia's double integrator (factor 1), h the forcing term that holds the arm at rest under the "
          "nominal gravity; a rule fixed in advance where the thesis (Sect. 3.11) finds only trial and error, "
          "PIDC's; the windows vary the factor (the thesis's sensitivity to the initial guess).",
          "--gstc-guess-factor", low=0, low_open=True, allowed_text="a factor > 0"),
)

GSTC = Controller(
    name="gstc",
    summary="generalized self-tuning control with pole placement, one per joint (thesis Sect. 3.8, Clarke and "
            "Gawthrop 1975): per-joint RLS of A, B, h (3.25), P, Q from B P + A Q = A_m (3.35), law (3.31)",
    params=GSTC_PARAMS,
    uses_identifier=False,  # a self-tuner: its RLS of A, B, h is in its own state (docs/algorithms.md, GSTC)
    setup=_code("gstc", "_setup"),
    step=_code("gstc", "gstc_step"),
    graph=gstc_graph,
    refreshes_model=False,
    self_tuning=True,
    reference=_code("gstc", "GstcReference"),
    failure="GSTC law has no solution: H(0) = b0 p0 + q0 = 0 in (3.31)",
    joint_graph=gstc_joint_graph,
    windows=(Setting("controller.gstc.guess_factor", "guess factor", (0.01, 0.1, 1.0, 10.0, 100.0)),),
    parameters=_code("gstc", "parameters"),
)

PPST_PARAMS = (
    Param("controller.ppst.lambda", "float", 1.0, "", "Forgetting factor of each joint's RLS of A, B, h (3.2): "
          "Sect. 2.7's lambda = 1.0, the thesis's value for its self-tuners (Sect. 3.3 gives none).",
          "--ppst-lambda", low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
    Param("controller.ppst.p0", "float", 1000.0, "", "P(0) = p0 I of each joint's RLS: Sect. 2.7's 1000 I, the "
          "thesis's value for its self-tuners (Sect. 3.3 gives none).", "--ppst-p0", low=0, low_open=True,
          allowed_text="a P(0) scale > 0"),
    Param("controller.ppst.guess_factor", "float", 1.0, "", "The initial guess theta_j(0) = [-2, 1, b, b, "
          "-2 b G_j(q_0)], b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold model of the joint as its nominal "
          "inertia's double integrator (factor 1), h holding it at rest under its nominal gravity; a rule fixed "
          "in advance, as PIDC's; the windows vary the factor (the sensitivity to the initial guess).",
          "--ppst-guess-factor", low=0, low_open=True, allowed_text="a factor > 0"),
)

PPST = Controller(
    name="ppst",
    summary="pole-placement self-tuning control, one per joint (thesis Sect. 3.3, Leininger and Wang 1982): "
            "per-joint RLS of A, B, h (3.2), F, G from A G + z^-d B F = A_m (3.5), control (3.3), h cancelled",
    params=PPST_PARAMS,
    uses_identifier=False,  # a self-tuner: its RLS is in its own state (docs/algorithms.md, PPST)
    setup=_code("ppst", "_setup"),
    step=_code("ppst", "ppst_step"),
    graph=ppst_graph,
    refreshes_model=False,
    self_tuning=True,
    reference=_code("ppst", "PpstReference"),
    joint_graph=ppst_joint_graph,
    windows=(Setting("controller.ppst.guess_factor", "guess factor", (0.01, 0.1, 1.0, 10.0, 100.0)),),
    parameters=_code("ppst", "parameters"),
)

ALC_PARAMS = (
    Param("controller.alc.r_factor", "float", 1.0, "", "R = factor rho B_1(0)^T B_1(0) of (3.11), rho = p^2 / (1 - "
          "p^2), p = exp(-w T) (w = servo.omega_rad_s): 1 = the rule's R, with which the one-step law on the "
          "nominal model at q_0 gives every joint closed-loop poles of modulus p, the decay of the other "
          "controllers' critically damped servo (no R puts them all at p: docs/algorithms.md, ALC). The thesis "
          "finds R by trial and error (Sect. 3.12): the windows vary the factor.", "--alc-r-factor", low=0,
          low_open=True, allowed_text="a factor > 0"),
    Param("controller.alc.p0", "float", 1000.0, "", "P(0) = p0 I of the RLS of (3.7): Sect. 2.7's 1000 I, the "
          "thesis's value for its self-tuners (Sect. 3.4 gives none); Theta(0) from the nominal model at q_0 "
          "(Sect. 3.11 (3)).", "--alc-p0", low=0, low_open=True, allowed_text="a P(0) scale > 0"),
    Param("controller.alc.lambda", "float", 1.0, "", "Forgetting factor of the RLS of (3.7): Sect. 2.7's "
          "lambda = 1.0, the thesis's value for its self-tuners (Sect. 3.4 gives none).", "--alc-lambda", low=0,
          low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
)

ALC = Controller(
    name="alc",
    summary="adaptive linear control, Sect. 3.4 (Koivo and Guo 1983): RLS of the multivariable model (3.7), "
            "one-step-ahead control with torque weight R (3.11)",
    params=ALC_PARAMS,
    uses_identifier=False,  # a self-tuner: its RLS of (3.7) is in its own state (docs/algorithms.md, ALC)
    setup=_code("alc", "_setup"),
    step=_code("alc", "alc_step"),
    graph=alc_graph.alc_graph,
    model_steps=alc_graph.MODEL_STEPS,
    refreshes_model=False,  # its RLS and control run every sample
    self_tuning=True,
    reference=_code("alc", "AlcReference"),
    failure="ALC solve failed (B_1^T B_1 + R singular, or the RLS of (3.7) lost positive definiteness)",
    windows=(Setting("controller.alc.r_factor", "R factor", (1e-2, 1e-1, 1.0, 1e1, 1e2)),
             Setting("controller.alc.p0", "P(0)", (1e-3, 1.0, 1e3, 1e6))),
)

DAPC_PARAMS = (
    Param("controller.dapc.lambda", "float", 1.0, "", "Forgetting factor of each joint's RLS: Sect. 2.7's "
          "lambda = 1.0, the thesis's value for its self-tuners (Sect. 3.9-3.10 give none for DAPC).",
          "--dapc-lambda", low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
    Param("controller.dapc.p0", "float", 1000.0, "", "P(0) = p0 I of each joint's RLS: Sect. 2.7's 1000 I, the "
          "thesis's value for its self-tuners (Sect. 3.9-3.10 give none for DAPC).", "--dapc-p0", low=0,
          low_open=True, allowed_text="a P(0) scale > 0"),
    Param("controller.dapc.guess_factor", "float", 1.0, "", "The initial guess theta_j(0) = [-2, 1, b, b], "
          "b = factor T^2 / (2 D_jj(q_0)): the zero-order-hold model of the joint's perturbation as its nominal "
          "inertia's double integrator (factor 1; PIDC's rule), fixed in advance where the thesis (Sect. 3.11) "
          "finds only trial and error; the windows vary the factor.", "--dapc-guess-factor", low=0,
          low_open=True, allowed_text="a factor > 0"),
    Param("controller.dapc.poles", "choice", "bandwidth", "", "Where the M.V. law's C(z^-1) puts each joint's "
          "closed-loop output poles: bandwidth = both at z = e^(-w T), the critically damped servo of the other "
          "controllers (w = servo.omega_rad_s); origin = C = 1, Sect. 2.3's Algorithm 2 as written (deadbeat, "
          "'erratic', Sect. 3.12) (docs/algorithms.md, DAPC).", "--dapc-poles", choices=("bandwidth", "origin")),
)

DAPC = Controller(
    name="dapc",
    summary="decentralized adaptive perturbation control (thesis Sect. 3.9): nominal torque plus, per joint, an "
            "RLS-identified SISO perturbation model and the M.V. law of Sect. 2.3",
    params=DAPC_PARAMS,
    uses_identifier=False,  # a self-tuner per joint: its RLS is in its own state (docs/algorithms.md, DAPC)
    setup=_code("dapc", "_setup"),
    step=_code("dapc", "dapc_step"),
    graph=dapc_graph,
    refreshes_model=False,
    self_tuning=True,
    reference=_code("dapc", "DapcReference"),
    failure="DAPC failed (a joint's b0 identified as 0: no M.V. law; or its RLS lost positive definiteness)",
    joint_graph=dapc_joint_graph,
    windows=(Setting("controller.dapc.guess_factor", "guess factor", (0.01, 0.1, 1.0, 10.0, 100.0)),),
    parameters=_code("dapc", "parameters"),
)

#: Every shipped plug-in, in the order the compiled loop numbers them (identifiers, then controllers; the
#: first of each is the default).  Registered through the ``archsim.plugins`` entry-point group like a
#: third-party package's (pyproject.toml; :func:`archsim.loop.registry.load_entry_points`).
PLUGINS = (
    KALMAN,           # the default: scaled random-walk Kalman filter per joint
    THESIS,           # the thesis's RLS, Sect. 5.1 as written
    FROZEN,           # no adaptation
    MODEL_REFERENCE,  # output error, Sect. 4.3.1 (Landau 1976)
    KALMAN_SHARED,    # one shared covariance for all joints: the RLS's cost
    KALMAN_SPLIT,     # the arm/wrist decomposition of Sect. 4.1.4
    ACTC,             # adaptive computed torque (Sect. 5.2), the default controller
    ACTC_PREDICT,     # ACTC on the state predicted at the instant its torque acts
    CT,               # computed torque with the fixed nominal model
    PID,
    PID_GRAVITY,
    ACTC_SPLIT,       # the ACTC law per joint group, on the arm/wrist decomposition (Sect. 4.1.4)
    CAPC,             # centralized adaptive perturbation control (Sect. 3.5, Lee and Chung 1984)
    PIDC,             # adaptive PID, one per joint (Sect. 3.7): decentralized
    GSTC,             # generalized self-tuning control with pole placement, one per joint (Sect. 3.8)
    PPST,             # pole-placement self-tuning, one per joint (Sect. 3.3, Leininger and Wang 1982)
    ALC,              # adaptive linear control (Sect. 3.4, Koivo and Guo 1983): centralized
    DAPC,             # decentralized adaptive perturbation control (Sect. 3.9), M.V. per joint
)
