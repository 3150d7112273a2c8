"""The plug-in contract: what an identifier's or a controller's module imports, and all it imports.

A leaf of the package (docs/layout.md, "Layers"): the loop (:mod:`archsim.loop`) and the plug-ins
(:mod:`archsim.algorithms`, and a user's) both import it, and it imports neither.  It holds a loop
parameter's declaration (:class:`Param`), the plug-in declarations and what their set-ups return
(below), the codes a compiled step returns (:data:`OK`, ``FAIL_*``) and the lag modes an identifier
may take (:data:`LAG_MODES`).  Where compiled kernels and plug-ins' cached settings are kept is
:mod:`archsim.cache`'s.


An identifier is one module that builds an :class:`Identifier` and hands it to
:func:`archsim.loop.registry.register_identifier`; a controller the same with
:class:`Controller`.  The compiled loop (:mod:`archsim.loop.kernel`) calls
their njit steps through a dispatch on a small integer (the registration
order), generated from the registry, so ``cache=True`` keeps working.

Identifier state, one layout for all: parameter rows ``(a, b)`` and a
covariance stack ``(c, d, d)``, kept by the loop in ring buffers
``(L, a, b)`` and ``(L, c, d, d)``; a 1-D array of constants (``consts``) that
the identifier packs once per run; a 1-D work array.  The compiled step is::

    gain, ok = step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work)

with ``psi`` the regressor (4.17), ``y`` the measured velocity and ``n_lag`` = N'
the samples between the lagged state and now.  The step writes the whole new
state, ``rows_out`` and ``cov_out`` (the loop checks both are finite; a slot of
the rings not yet written holds the initial state).  How the lag enters is the
identifier's ``lag_modes`` (``literal``: Sect. 5.3.2 as written, steps 1-2 on
the lagged state, 6-7 on the newest; ``compensated``: docs/algorithms.md).  ``ok``
False means the covariance lost positive definiteness (the identifier's own
``failure`` text); the loop classifies non-finite and blown-up states itself.
``theta(rows, consts, out)`` writes Theta (p x n) of (4.18) for the controller.

A controller's compiled step computes U(k)::

    code = step(k, refresh, arm, consts, state, qm, qdm, path, theta, period_s, u)

``refresh`` says whether the model terms are due (dual rate, Craig 10.5; a model
older than the sample: :attr:`Controller.refreshes_model`),
``arm`` is the controller's nominal model (:class:`archsim.dynamics.fastdyn.Arm`),
``path`` the commanded :class:`Path`, ``theta`` the identified Theta(k-N) (ACTC).
It returns 0 or a failure code of :mod:`archsim.loop.kernel`.

Any of ``setup``, ``step``, ``theta`` and ``graph`` may be a :class:`Lazy`, the
function named by module and attribute: imported when first called or when a
loop is built.  The shipped plug-ins (:mod:`archsim.algorithms.shipped`) are
declared so, which lets the registry, the parameter table and every command's
parser be built without importing numba or Pinocchio (``archsim --help``).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, NamedTuple

from archsim.errors import ConfigError

if TYPE_CHECKING:  # annotations only: this module is imported by every command's parser
    import numpy as np

#: The lag handlings the loop implements, the vocabulary an identifier's ``lag_modes`` draws from (docs/algorithms.md,
#: "Lag modes").  ``controller``: only the law is lagged, the identifier runs unlagged, so its steps are the literal
#: ones.  The choices offered (``--lag-mode``, a space's ``lag_mode``) are those the registered identifiers declare:
#: :func:`archsim.loop.registry.lag_modes`.
LAG_MODES = ("literal", "compensated", "controller")

# Why a run stopped, as a compiled step returns it (archsim.loop.run maps them to the reasons' text).
OK, FAIL_COVARIANCE, FAIL_SINGULAR, FAIL_TORQUE, FAIL_STATE, FAIL_ERROR = 0, 1, 2, 3, 4, 5
FAIL_ID_NONFINITE, FAIL_BLOWUP = 6, 7
INTERRUPTED = 8  # Sim.flags[0] was set: the caller stops the run (Ctrl-C), nothing of it is a result


@dataclass(frozen=True)
class Param:
    """One parameter of the closed loop.

    Attributes
    ----------
    key : str
        Dotted name (``plant.payload_kg``), used by ``--set`` and ``sweep --set``.
    value_type : {"float", "int", "choice", "str"}
        The value's type; ``choice`` takes one of ``choices``, ``str`` a name or a path.
    default
        Value when not given; None: decided by something else, said by ``default_text``.
    unit : str
        SI unit, or "" for a pure number.
    reason : str
        Why the default is what it is (with its source), for docs/parameters.md.
    flag : str
        The command-line option (``--payload-kg``); ``aliases`` are older spellings kept.
    low, high : float, optional
        Range; ``low_open``/``high_open`` exclude the end itself.
    choices : tuple of str
        The allowed values of a ``choice``.
    attr : str, optional
        The :class:`LoopConfig` field (or ``timing.<field>``) holding the value; None for a plug-in's option.
    sweepable : bool
        Whether ``archsim sweep`` may vary it.
    """

    key: str
    value_type: str
    default: object
    unit: str
    reason: str
    flag: str
    aliases: tuple[str, ...] = ()
    low: float | None = None
    low_open: bool = False
    high: float | None = None
    high_open: bool = False
    choices: tuple[str, ...] = ()
    attr: str | None = None
    sweepable: bool = True
    allowed_text: str = ""
    default_text: str = ""    # what a None default means (help, docs)

    @property
    def default_shown(self) -> str:
        """The default as the help and the docs print it."""
        if self.default is None:
            return self.default_text or "none"
        return f"{self.default:g}" if isinstance(self.default, float) else str(self.default)

    @property
    def allowed(self) -> str:
        """What the parameter allows, in words (the tail of its ConfigError)."""
        if self.allowed_text:
            return self.allowed_text
        if self.value_type == "choice":
            return "one of " + ", ".join(self.choices)
        if self.value_type == "str":
            return "a shipped name or a .toml file"
        what = "an integer" if self.value_type == "int" else "a number"
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"{'<' if self.high_open else '<='} {self.high:g}")
        unit = f" {self.unit}" if self.unit else ""
        return f"{what} {' and '.join(parts)}{unit}".rstrip() if parts else f"{what}{unit}"

    def check(self, value, where: str | None = None):
        """``value`` if it is allowed, else a ConfigError naming ``flag`` (or ``where``)."""
        name = where or self.flag
        if self.value_type == "choice":
            if value is None and self.default is None:
                return None
            if not isinstance(value, str) or value not in self.choices:
                raise ConfigError(name, value, self.allowed)
            return value
        if self.value_type == "str":
            if value is None and self.default is None:
                return None
            if not isinstance(value, str) or not value:
                raise ConfigError(name, value, self.allowed)
            return value
        if value is None and self.default is None:
            return None
        # A bool or a string is a wrong type, not a number to compare (no TypeError from the API).
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (self.value_type == "int" and not isinstance(value, int)):
            raise ConfigError(name, value, self.allowed)
        if not math.isfinite(value):
            raise ConfigError(name, value, self.allowed)
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            raise ConfigError(name, value, self.allowed)
        if self.high is not None and (value > self.high or (self.high_open and value == self.high)):
            raise ConfigError(name, value, self.allowed)
        return value

    def parse(self, text: str, where: str | None = None):
        """A command-line string as this parameter's value (checked)."""
        name = where or self.flag
        if self.value_type in ("choice", "str"):
            return self.check(text, name)
        try:
            value = int(text) if self.value_type == "int" else float(text)
        except (TypeError, ValueError):
            raise ConfigError(name, text, self.allowed) from None
        if self.value_type == "float" and not math.isfinite(value):
            raise ConfigError(name, text, self.allowed)
        try:
            return self.check(value, name)
        except ConfigError:
            raise ConfigError(name, text, self.allowed) from None


class Lazy:
    """A function named ``"package.module:name"``, imported the first time it is called or resolved."""

    __slots__ = ("target", "_obj")

    def __init__(self, target: str):
        module, sep, name = target.partition(":")
        if not sep or not module or not name:
            raise ValueError(f"Lazy({target!r}): expected 'package.module:name'")
        self.target = target
        self._obj = None

    @property
    def module(self) -> str:
        return self.target.partition(":")[0]

    @property
    def name(self) -> str:
        return self.target.partition(":")[2]

    def resolve(self):
        """The function itself (its module imported on first use)."""
        if self._obj is None:
            self._obj = getattr(importlib.import_module(self.module), self.name)
        return self._obj

    def __call__(self, *args, **kwargs):
        return self.resolve()(*args, **kwargs)

    def __eq__(self, other) -> bool:
        return isinstance(other, Lazy) and other.target == self.target

    def __hash__(self) -> int:
        return hash(self.target)

    def __repr__(self) -> str:
        return f"Lazy({self.target!r})"

    def __reduce__(self):  # pickled (to a Dask worker, say) as its name, resolved again there
        return (Lazy, (self.target,))


def resolve(fn):
    """A plug-in's function as it runs: a :class:`Lazy` resolved, anything else as it is."""
    return fn.resolve() if isinstance(fn, Lazy) else fn


class Path(NamedTuple):
    """The commanded path at the sample instants, (K+1, n) each."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass(frozen=True)
class Setting:
    """A grid of one of an identifier's parameters that a study varies (its gain sweep, the claims' windows).

    ``key`` is the parameter (``identifier.thesis.alpha``), ``name`` how the report writes it (``alpha``),
    ``values`` those tried (None: the rule's value for each run) and ``fixed`` other parameters the study
    holds while it varies this one (``(("identifier.thesis.lambda", 1.0),)``).
    """

    key: str
    name: str
    values: tuple
    fixed: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class IdentifierSetup:
    """What an identifier packs for one run (module docstring)."""

    rows0: np.ndarray           # (a, b) parameter state at k = 0
    cov0: np.ndarray            # (c, d, d) covariance stack at k = 0; (1, 1, 1) if it has none
    consts: np.ndarray          # (s,) constants of the compiled step
    work_size: int              # length of its work array
    q_trace: float | None       # trace of the random-walk Q (0 for RLS); None = no covariance to test
    reference: object = None    # NumPy-level identifier (initial_state/update/theta), the oracle's; optional
    startup_samples: int = 0    # identify-only start-up: the law keeps Theta(0) for the first this many samples


@dataclass(frozen=True)
class Identifier:
    """An identifier plug-in.

    Attributes
    ----------
    name : str
        ``--identifier NAME``.
    summary : str
        One line for ``--help`` and docs.
    params : tuple of Param
        Its own parameters, keys ``identifier.<name>.*``.
    failure : str
        Why a run stopped when ``step`` returns ok False.
    setup : callable
        ``setup(cfg, ctx, theta0, samples_per_step) -> IdentifierSetup``: ``theta0``
        (p x n) is Theta(0) from the nominal model, discretised at the identifier's
        model step; ``samples_per_step`` (an int) is the number of samples T in one
        model step (M at the reduced rate "period", else 1).  The loop passes the
        arguments positionally, so a plug-in may name them as it likes.
    step, theta : numba dispatchers
        The compiled update and Theta (module docstring).
    lag_modes : tuple of str
        The lag handlings it implements (``--lag-mode``), its default first.
    graph : callable, optional
        ``graph(n, lag_mode) -> TaskGraph``: what one update computes, op counts from n
        (:mod:`archsim.algorithms.taskgraph`); what an architecture schedules.  None: it
        computes nothing per sample (frozen) or is not modelled; no architecture can schedule it.
    adapts : bool
        False for an identifier whose Theta never moves (frozen): then a lag, its mode, a reduced
        rate and the identifier's input change nothing, and given by hand they are an error.
    reference : class, optional
        Its NumPy-level reference (``initial_state``/``update``/``theta``), of which its set-up's
        :attr:`IdentifierSetup.reference` is an instance: the oracle loop's (tests/oracle_loop.py).
    rule : callable, optional
        ``rule(cfg, ctx) -> dict``: the settings its rule fixed in advance picks for a run, by name (what
        the reports state a table was made at); None: its settings are its parameters alone.
    gain : Setting, optional
        The gain its lag-tolerance sweep varies (:mod:`archsim.experiments.gainsweep`); None: not swept.
    windows : tuple of Setting
        The grid over which the reproduction reports where each closed-loop claim holds
        (:mod:`archsim.experiments.windows`); empty: no windows.
    """

    name: str
    summary: str
    params: tuple[Param, ...]
    failure: str
    setup: Callable
    step: object
    theta: object
    lag_modes: tuple[str, ...] = ("literal",)
    graph: Callable | None = None
    adapts: bool = True
    reference: object = None
    rule: Callable | None = None
    gain: Setting | None = None
    windows: tuple[Setting, ...] = ()


@dataclass(frozen=True)
class ControllerSetup:
    """What a controller packs for one run (module docstring)."""

    consts: np.ndarray          # (s,) constants of the compiled step (gains)
    state_size: int             # length of its state array (model terms, integrators, work)
    # NumPy-level law, the oracle's (tests/oracle_loop.py): ``torque(k, refresh, qm, qdm, theta) -> (u, code)``
    # with the code of the compiled step, and ``bitwise``: whether it equals the compiled step bit for bit
    # (False where it computes the model with Pinocchio and the step with fastdyn).  Optional.
    reference: object = None


@dataclass(frozen=True)
class Controller:
    """A controller plug-in.

    Attributes
    ----------
    name, summary, params
        As for :class:`Identifier` (keys ``controller.<name>.*``).
    uses_identifier : bool
        True for ACTC: the loop runs the identifier and passes Theta(k-N).
    setup : callable
        ``setup(cfg, ctx, nominal) -> ControllerSetup``; ``nominal`` is the
        controller's Pinocchio model (mass scale, no payload, no friction).
    step : numba dispatcher
        The compiled control law (module docstring).
    graph : callable, optional
        ``graph(n) -> TaskGraph`` of its per-sample computation, what an architecture schedules.
    model_steps : tuple of str
        The graph's steps that need the model (Theta for ACTC, D and h for computed torque):
        what a dual-rate architecture refreshes every ``model_every`` samples; the rest is the servo.
    refreshes_model : bool
        Whether its step keeps model terms between samples, refreshed when the loop says so
        (``refresh``, every ``timing.model_every`` samples); False: ``model_every`` changes nothing.
        A model ``timing.model_age`` A > 0 samples old (a dual-rate machine's) is refreshed by a call
        with ``refresh`` True on the measured state of sample k - A, whose torque is dropped, then the
        call at k with ``refresh`` False on the newest state: ``refresh`` must only recompute the model
        terms from the state it is given, and a second call at the same k must give the law's torque.
    guards_law : bool
        Whether its step has the ACTC law's guard (``law.guard_factor``, under noise: the graph's ``guard``
        step, :func:`archsim.algorithms.control_graph.with_guard`).
    reference : class, optional
        Its NumPy-level law (``torque``, ``bitwise``), of which its set-up's :attr:`ControllerSetup.reference`
        is an instance: the oracle loop's.
    self_tuning : bool
        Whether it identifies a model of its own in its state (a self-tuner: pidc, gstc, capc), without an
        identifier plug-in; False for a law with a fixed model (ct, pid).  An adaptive controller is one
        that uses an identifier or tunes itself.
    failure : str
        Why a run stopped when its step returns ``FAIL_SINGULAR``; empty: the ACTC law's text ("singular A'
        in the control solve").
    joint_graph : callable, optional
        ``joint_graph(n) -> TaskGraph``: one joint's per-sample computation, for a decentralized controller
        (PIDC, thesis Sect. 3.7); None: it is not decentralized.  Given, it says the controller computes each
        joint's torque from that joint's own data, and that ``graph(n)`` is n copies of it plus the steps
        not named in it (say the nominal gravity G(q), which reads every joint), which a per-joint
        architecture (:mod:`archsim.arch.per_joint`) runs on its master; the joint graph's last step is the
        one that reads the master's result.
    windows : tuple of Setting
        As :attr:`Identifier.windows`: the grids of its own parameters over which its sensitivity is declared
        (CAPC's Q and R factors, Sect. 3.12; PIDC's initial guess, Sect. 3.11); empty: none.  ``archsim
        reproduce chapter3`` runs every value (:mod:`archsim.experiments.controller_windows`).
    parameters : callable, optional
        ``parameters(state, n) -> (..., n, p)``: a self-tuner's identified model, one row per joint, read from
        its state (``ControllerSetup.state_size`` long) or from a log of states (``RunResult.ctrl_state``),
        for the claims on convergence (Sect. 3.10) and on zeros (Sect. 3.11 (1)); None: not read.
    """

    name: str
    summary: str
    params: tuple[Param, ...]
    uses_identifier: bool
    setup: Callable
    step: object
    graph: Callable | None = None
    model_steps: tuple[str, ...] = ()
    refreshes_model: bool = True
    guards_law: bool = False
    reference: object = None
    self_tuning: bool = False
    failure: str = ""
    joint_graph: Callable | None = None
    windows: tuple[Setting, ...] = ()
    parameters: Callable | None = None
