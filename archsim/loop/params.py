"""The closed loop's parameters, declared once: dotted key, type, unit, range, default, reason.

Every parameter a run depends on is a :class:`~archsim.contract.Param` here (the loop's own) or
in the declaration of the identifier or controller that owns it
(``identifier.kalman.q_factor`` lives in :mod:`archsim.algorithms.shipped`, with
the kalman plug-in's declaration).
From this one table come the checks of :meth:`archsim.loop.config.LoopConfig.validate`,
the options of ``archsim run``, ``compare`` and ``sweep`` (same flags
everywhere), ``--set KEY=VALUE`` on every command, the sweepable keys of
``archsim sweep`` and the reference in docs/parameters.md
(``archsim params --format md`` writes it).

Where a value lives in :class:`~archsim.loop.config.LoopConfig`: a key
``timing.X`` is field X of its :class:`~archsim.loop.timing.Timing`; a key with
an ``attr`` is that field of the config; a plug-in's key (no ``attr``) is kept
in the config's ``options``.
"""

from __future__ import annotations

from archsim.contract import LAG_MODES, Param

#: The largest ensemble member index (``--member``; ``--ensemble K`` takes at most :data:`MAX_ENSEMBLE` members).
MAX_MEMBER = 999_999
#: The most members one ``--ensemble K`` may have (docs/spread.md: 16 resolve a spread of a few per cent).
MAX_ENSEMBLE = 256


def _p(key, value_type, default, unit, reason, flag, **kw) -> Param:
    return Param(key, value_type, default, unit, reason, flag, **kw)


#: The loop's own parameters (each shipped identifier's and controller's are declared in algorithms/shipped.py).
CORE: tuple[Param, ...] = (
    _p("robot", "str", "puma600", "", "The thesis's arm (App. II).", "--robot", attr="robot", sweepable=False,
       allowed_text="a shipped name, a .toml or .urdf file, or an example-robot-data arm (ur5, panda, ...: "
                    "docs/robots.md)"),
    _p("trajectory", "str", None, "", "None = the robot's own: the one its file names (puma600: the thesis's move, "
       "Sect. 3.10), else the default rule (docs/trajectory.md).", "--trajectory",
       attr="trajectory", sweepable=False, default_text="the robot's own",
       allowed_text="a shipped name, a .toml file, or default (the rule of docs/trajectory.md)"),
    _p("speed_m_s", "float", None, "m/s", "None = the trajectory file's own speed (about 1.45 m/s for the thesis's).",
       "--speed", low=0, low_open=True, attr="speed_m_s", allowed_text="a peak tool speed > 0 m/s",
       default_text="the trajectory's own"),
    _p("seed", "int", 0, "", "Seeds every random number of a run (encoder noise).", "--seed", low=0, attr="seed", allowed_text="an integer >= 0"),
    _p("plant.payload_kg", "float", 0.0, "kg", "No payload: the thesis's runs (Sect. 3.10).", "--payload-kg",
       aliases=("--payload",), low=0, attr="payload_kg",
       allowed_text="a mass >= 0 kg"),
    _p("plant.friction_nms_rad", "float", 0.0, "N m s/rad", "No friction: the thesis's model (App. II) has none.",
       "--friction", low=0, attr="friction_nms_rad", allowed_text="a coefficient >= 0 N m s/rad"),
    _p("plant.noise_rad", "float", 0.0, "rad", "Noise-free, as Sect. 3.10; Sect. 4.3 uses 0.001 rad.",
       "--noise-rad", aliases=("--noise",), low=0, attr="noise_rad",
       allowed_text="a standard deviation >= 0 rad"),
    _p("plant.substep_s", "float", 0.004, "s", "RK4 step: 4 per 16 ms sample, within the 1e-6 rad error "
       "budget (1e-8 rad frictionless); friction's fast modes may need a smaller step (docs/plant.md, The step).", "--substep-s", low=0, low_open=True, attr="substep_s",
       allowed_text="an RK4 step > 0 s, <= T and >= T / 1024 (docs/validation.md)"),
    _p("model.scale", "float", 1.0, "", "The controller's nominal masses and inertias = the true ones times this.",
       "--model-scale", low=0, low_open=True, attr="model_scale", allowed_text="a factor > 0"),
    _p("servo.omega_rad_s", "float", 10.0, "rad/s", "Servo bandwidth: K1 = 2w, K2 = w^2 (critically damped, "
       "Sect. 4.1); PID gains and PIDC's poles (all four at e^(-wT)) from the same w.", "--omega", low=0,
       low_open=True, attr="omega_rad_s",
       allowed_text="a bandwidth > 0 rad/s"),
    _p("timing.period_s", "float", 0.016, "s", "The thesis's sample period (Sect. 3.10).", "--period-s",
       low=0, low_open=True, attr="timing.period_s", allowed_text="a period > 0 s"),
    _p("timing.lag_samples", "int", 0, "samples", "No lag: the controller waits for Theta(k) (Sect. 5.3.1).",
       "--lag", low=0, attr="timing.lag_samples", allowed_text="an integer >= 0"),
    _p("timing.id_every", "int", 1, "samples", "The identifier updates every sample.", "--id-every", low=1,
       attr="timing.id_every", allowed_text="an integer >= 1"),
    _p("timing.id_mode", "choice", "skip", "", "Reduced-rate reading (end of Sect. 5.3.2): skip updates, model "
       "still at T.", "--id-mode", choices=("skip", "period"), attr="timing.id_mode"),
    _p("timing.control_delay_s", "float", 0.0, "s", "The torque acts at its sample instant.", "--delay-s",
       low=0, attr="timing.control_delay_s", allowed_text="a delay >= 0 s"),
    _p("timing.model_every", "int", 1, "samples", "Model terms refreshed every sample (Craig 10.5: dual rate).",
       "--model-every", low=1, attr="timing.model_every",
       allowed_text="an integer >= 1"),
    _p("timing.model_age", "int", 0, "samples", "Model terms from the current sample's state (a dual-rate "
       "machine's model processor hands the servo terms this many samples old: its schedule gives it).",
       "--model-age", low=0, attr="timing.model_age", allowed_text="an integer >= 0"),
    _p("identifier.lag_mode", "choice", None, "", "Each identifier's own default: compensated for kalman (it "
       "takes a lag), literal for thesis (Sect. 5.3.2 as written). literal = steps 1-2 on the state N samples "
       "old, 6-7 on the newest; compensated = innovation corrected to the newest Theta, P from P(k-N); "
       "controller = only the law is lagged (Theta(k-N)), the identifier runs unlagged (docs/algorithms.md, Lag "
       "modes).", "--lag-mode", choices=LAG_MODES, attr="lag_mode",
       allowed_text="one of " + ", ".join(LAG_MODES), default_text="the identifier's own"),
    _p("ensemble.member", "int", 0, "", "The plain run. Member i > 0 of an ensemble (--ensemble K) starts the arm "
       "1-4 ulps of max(|q_j(0)|, 1 rad) away from q(0) on each joint, drawn from i alone (docs/spread.md).",
       "--member", low=0, high=MAX_MEMBER, allowed_text=f"an integer in 0..{MAX_MEMBER}"),
    _p("sensor.velocity_estimator", "choice", "difference", "", "difference = the differenced position (with noise: "
       "the true velocity plus the noise's difference over T), as the thesis's loop; kalman = the law reads a "
       "per-joint steady-state Kalman filter of the tracking error from the positions alone, gains from a rule "
       "fixed in advance, the identifier keeps the differenced velocity (docs/algorithms.md, Velocity "
       "estimator). Also valid noise-free (the filter designed for the thesis's 0.001 rad).",
       "--velocity-estimator", choices=("difference", "kalman"), attr="velocity_estimator"),
    _p("law.guard_factor", "float", 3.0, "", "The ACTC law's guard (under noise only; actc, actc-predict): the "
       "model terms are refreshed from an identified A' only if its symmetric part has every eigenvalue >= "
       "T / (F max tr D) along the path, D the nominal inertia (an arm at most F times as heavy); else the last "
       "accepted terms stay. 3: the first rule's 10 left 20 of 24000 runs diverging at sigma = 1e-4 rad, "
       "lags 1-8 (seeds 0-999); 3 left none, and none on seeds 1000-1999 either; 0 = off "
       "(docs/algorithms.md, The law's guard).", "--law-guard-factor", low=0,
       allowed_text="a factor >= 0 (0: off)"),
    _p("identifier.input", "choice", "applied", "", "The torque that acted over the interval (its time average "
       "under a delay); computed = the torque computed at k-1.", "--id-input", choices=("applied", "computed"),
       attr="id_input"),
)
