"""The shipped identifiers and controllers, declared: name, summary, parameters, and where their code is.

One declaration per plug-in (:mod:`archsim.loop.plugins`), listed by
:mod:`archsim.loop.registry`.  Each plug-in's code (its set-up, compiled step,
Theta) stays in its own module (:mod:`archsim.algorithms.kalman` and so on)
and is named here by a :class:`~archsim.loop.plugins.Lazy`, imported when a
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

from archsim.algorithms import ct_graph
from archsim.algorithms.control_graph import ACTC_MODEL_STEPS, actc_graph
from archsim.algorithms.kalman_graph import kalman_graph
from archsim.algorithms.pid_graph import LOOP_MODEL_STEPS, pid_gravity_graph, pid_loop_graph
from archsim.algorithms.rls_graph import rls_graph
from archsim.loop.params import Param
from archsim.loop.plugins import Controller, Identifier, Lazy


def _code(module: str, name: str) -> Lazy:
    return Lazy(f"archsim.algorithms.{module}:{name}")


KALMAN_PARAMS = (
    Param("identifier.kalman.q_factor", "float", 100.0, "", "Q = factor x the rule's random-walk variance; 100 is the "
          "geometric middle of the plateau (x1 to x1e4) over which the errors are flat, chosen before archsim's "
          "runs, not fitted to the thesis's claims (docs/parameters.md).", "--q-factor", low=0, allowed_text="a factor >= 0"),
    Param("identifier.kalman.r_factor", "float", 1.0, "", "R times this factor (the gain sweep's noise ratio); "
          "1 = the rule's R.", "--r-factor", low=0, low_open=True, allowed_text="a factor > 0"),
    Param("identifier.kalman.rated_payload_kg", "float", 5.0, "kg", "The payload P(0) must cover: the PUMA 600's "
          "rated load (App. II).", "--rated-payload-kg", low=0, allowed_text="a mass >= 0 kg"),
)

THESIS_PARAMS = (
    Param("identifier.thesis.alpha", "float", 1000.0, "", "P(0) = alpha I. Rule: the thesis's only stated "
          "setting, 1000 I with lambda = 1 (Sect. 2.7); it gives none for Chapters 4-5, and any other value would "
          "be archsim's choice. Fixed before any run, never fitted; the reproduction reports the alpha windows "
          "in which each lag claim holds (docs/reproduction.md).",
          "--alpha", low=0, low_open=True, allowed_text="P(0) scale > 0"),
    Param("identifier.thesis.lambda", "float", 1.0, "", "Forgetting factor; 1 = none, as Sect. 2.7.",
          "--lambda", low=0, low_open=True, high=1.0, allowed_text="a forgetting factor in (0, 1]"),
)

KALMAN = Identifier(
    name="kalman",
    summary="archsim's default: one scaled random-walk Kalman filter per joint, settings from a fixed rule",
    params=KALMAN_PARAMS,
    failure="Kalman covariance lost positive definiteness",
    setup=_code("kalman", "_setup"),
    step=_code("kalman", "kalman_step"),
    theta=_code("kalman", "kalman_theta"),
    lag_modes=("compensated", "literal"),  # compensated first: the default identifier takes a lag
    graph=kalman_graph,
)

THESIS = Identifier(
    name="thesis",
    summary="the thesis's multivariable RLS, Sect. 5.1 steps 1-7 exactly as written",
    params=THESIS_PARAMS,
    failure="RLS covariance lost positive definiteness (TEMP <= 0)",
    setup=_code("rls", "_setup"),
    step=_code("rls", "thesis_step"),
    theta=_code("rls", "thesis_theta"),
    lag_modes=("literal", "compensated"),  # literal first: the thesis's RLS as written
    graph=rls_graph,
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
)

FROZEN = Identifier(
    name="frozen",
    summary="no adaptation: Theta stays at its value at q_0",
    params=(),
    failure="",
    setup=_code("frozen", "_setup"),
    step=_code("frozen", "frozen_step"),
    theta=_code("frozen", "frozen_theta"),
    lag_modes=("literal", "compensated"),  # no lag to handle: both are the same
    adapts=False,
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
)

CT = Controller(name="ct", summary="computed torque with the fixed nominal model (the exact model: the yardstick)",
                params=(), uses_identifier=False, setup=_code("baselines", "_ct_setup"),
                step=_code("baselines", "ct_step"), graph=ct_graph.ct_graph, model_steps=ct_graph.MODEL_STEPS)
PID = Controller(name="pid", summary="independent-joint PID, Craig (10.27)", params=(), uses_identifier=False,
                 setup=_code("baselines", "_pid_setup"), step=_code("baselines", "pid_step"), graph=pid_loop_graph,
                 model_steps=LOOP_MODEL_STEPS, refreshes_model=False)
PID_GRAVITY = Controller(name="pid-gravity", summary="PID with nominal gravity compensation, Craig (10.28)",
                         params=(), uses_identifier=False, setup=_code("baselines", "_pid_gravity_setup"),
                         step=_code("baselines", "pid_gravity_step"), graph=pid_gravity_graph,
                         model_steps=LOOP_MODEL_STEPS, refreshes_model=False)
