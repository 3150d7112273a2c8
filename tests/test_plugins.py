"""Plug-ins: an identifier registered from this test module alone runs in the compiled loop.

The toy is the normalised-gradient (projection) identifier of Goodwin and Sin,
``Theta(k) = Theta(k-1) + mu psi e^T / (1 + psi^T psi)`` on the rows below the
identity block, with the innovation
``e = y - Theta(k-N')^T psi``: no covariance, one parameter ``mu``.  Nothing in
the product names it; registering it is all it takes (docs/algorithms.md,
"Adding an identifier").
"""

from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

from archsim.algorithms import shipped
from archsim.cli import main
from archsim.errors import ConfigError
from archsim.loop import build, registry
from archsim.loop.config import LoopConfig
from archsim.contract import Param
from archsim.contract import Controller, Identifier, IdentifierSetup
from archsim.loop.run import simulate
from archsim.loop.timing import Timing
from oracle_loop import run_oracle

P3 = {"robot": "puma560", "trajectory": "puma560"}


@njit(cache=True)
def toy_step(rows_prev, cov_prev, rows_lag, cov_lag, psi, y, n_lag, consts, rows_out, cov_out, work):
    npar, nout = rows_prev.shape  # rows 0..n-1 are the known identity block (4.18): kept
    norm = 1.0
    for i in range(nout, npar):
        norm += psi[i] * psi[i]
    for j in range(nout):
        e = y[j]
        for i in range(npar):
            e -= rows_lag[i, j] * psi[i]
        for i in range(npar):
            step = consts[0] * psi[i] * e / norm if i >= nout else 0.0
            rows_out[i, j] = rows_prev[i, j] + step
    return consts[0] * (norm - 1.0) / norm, True


@njit(cache=True)
def toy_theta(rows, consts, out):
    out[:] = rows


@dataclass(frozen=True)
class ToyReference:
    """The same law in NumPy, for the oracle loop."""

    mu: float

    def initial_state(self, theta0):
        return (theta0.copy(), np.zeros((1, 1, 1)))

    def update(self, prev, lag, psi, y, n_lag=1):
        rows = np.empty_like(prev[0])
        g, ok = toy_step(prev[0], prev[1], lag[0], lag[1], psi, y, n_lag, np.array([self.mu]), rows, prev[1], np.zeros(1))
        return (rows, prev[1]), g, ok, ""

    @staticmethod
    def theta(state):
        return state[0]


def toy_setup(cfg, ctx, theta0, samples_per_step):
    mu = cfg.get("identifier.toy.mu")
    return IdentifierSetup(rows0=theta0.copy(), cov0=np.zeros((1, 1, 1)), consts=np.array([mu]), work_size=1,
                           q_trace=None, reference=ToyReference(mu))


TOY = Identifier(
    name="toy", summary="normalised gradient (test plug-in)",
    params=(Param("identifier.toy.mu", "float", 1e-3, "", "step size", "--toy-mu", low=0, low_open=True, high=2),),
    failure="", setup=toy_setup, step=toy_step, theta=toy_theta, reference=ToyReference,
)


@pytest.fixture
def toy():
    registry.register_identifier(TOY)
    yield TOY
    registry.unregister("toy")


def test_a_toy_identifier_registered_here_runs_in_the_compiled_loop(toy):
    assert "toy" in build.source()  # the generated dispatch names it: the compiled loop calls its step
    cfg = LoopConfig(**P3, identifier="toy")
    fast = simulate(cfg, record_theta=True)
    ref = run_oracle(cfg, record_theta=True)
    assert fast.failure == ref.failure == ""
    for name in ("q_rad", "tau_nm", "gain", "theta"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    # It adapts: Theta moves away from Theta(0), and (a poor identifier: unscaled regressors) it
    # tracks a little better than no adaptation at all (0.54 against 0.61 rad).
    assert np.max(np.abs(fast.theta[-1] - fast.theta[0])) > 1e-6
    frozen = simulate(LoopConfig(**P3, identifier="frozen"))
    assert fast.summary()["max_abs_error_rad"] < frozen.summary()["max_abs_error_rad"]
    # Its parameter is one of the loop's: the key, the range, the lag all reach it.
    faster = simulate(cfg.set("identifier.toy.mu", 0.5).set("timing.lag_samples", 2))
    assert not np.array_equal(faster.q_rad, fast.q_rad)
    with pytest.raises(ConfigError, match="--toy-mu"):
        simulate(cfg.set("identifier.toy.mu", 5.0))


def test_the_toy_is_known_to_the_cli_and_gone_when_removed(toy, capsys):
    assert main(["run", *sum((["--" + k, v] for k, v in P3.items()), []), "--identifier", "toy",
                 "--set", "identifier.toy.mu=0.2", "--json"]) == 0
    out = capsys.readouterr().out
    assert '"identifier": "toy"' in out and '"identifier.toy.mu": 0.2' in out
    registry.unregister("toy")
    shipped_names = ", ".join(p.name for p in registry.identifiers())  # the shipped ones, in their order
    assert shipped_names.startswith("kalman, thesis, frozen, model-reference")
    with pytest.raises(ConfigError, match=f"one of {shipped_names}$"):
        simulate(LoopConfig(**P3, identifier="toy"))
    registry.register_identifier(TOY)  # the fixture removes it again


def test_shipped_plug_ins_cannot_be_removed_and_plug_in_keys_are_checked():
    with pytest.raises(ValueError, match="shipped"):
        registry.unregister("kalman")
    bad = Identifier(name="bad", summary="", params=(Param("plant.mass", "float", 1.0, "", "", "--mass"),),
                     failure="", setup=toy_setup, step=toy_step, theta=toy_theta)
    with pytest.raises(ValueError, match="identifier.bad"):
        registry.register_identifier(bad)


def test_lagged_toy_matches_the_oracle(toy):
    cfg = LoopConfig(**P3, identifier="toy", timing=Timing(lag_samples=3, id_every=2, control_delay_s=0.005))
    fast, ref = simulate(cfg), run_oracle(cfg)
    np.testing.assert_array_equal(fast.q_rad, ref.q_rad)


def test_no_shipped_plugin_can_be_unregistered():
    """The compiled loop numbers the shipped plug-ins: removing one would shift them.  The shipped ones are
    every declaration in archsim.algorithms.shipped, so a new one is covered as it is declared."""
    declared = [v for v in vars(shipped).values() if isinstance(v, (Identifier, Controller))]
    assert len(declared) >= 9
    registered = {p.name: p for p in registry.identifiers() + registry.controllers()}
    for plugin in declared:
        assert registered.get(plugin.name) is plugin, f"{plugin.name} is declared in shipped.py but not registered"
        with pytest.raises(ValueError, match="shipped"):
            registry.unregister(plugin.name)


def test_shipped_plug_ins_come_through_the_entry_point_group_in_their_declared_order():
    """archsim's own entry point names shipped.PLUGINS; the registry numbers them in that order, the first of
    each kind the default, and loads them as it loads a package's (registry.load_entry_points)."""
    from importlib.metadata import entry_points

    own = [ep for ep in entry_points(group=registry.ENTRY_POINTS) if ep.name == registry.SHIPPED_ENTRY]
    assert own and own[0].load() is shipped.PLUGINS
    idents = [p for p in shipped.PLUGINS if isinstance(p, Identifier)]
    ctrls = [p for p in shipped.PLUGINS if isinstance(p, Controller)]
    assert registry.identifiers()[:len(idents)] == idents and registry.controllers()[:len(ctrls)] == ctrls
    assert (registry.DEFAULT_IDENTIFIER, registry.DEFAULT_CONTROLLER) == (idents[0].name, ctrls[0].name)
    declared = {v.name for v in vars(shipped).values() if isinstance(v, (Identifier, Controller))}
    assert declared == {p.name for p in shipped.PLUGINS}, "a declaration of shipped.py is missing from PLUGINS"


def test_every_shipped_plug_in_declares_its_reference_and_its_set_up_gives_one():
    from archsim.contract import resolve
    from archsim.loop.run import setup

    for plugin in shipped.PLUGINS:
        assert plugin.reference is not None, f"{plugin.name} declares no NumPy reference"
        cls = resolve(plugin.reference)
        assert isinstance(cls, type), f"{plugin.name}: reference {plugin.reference} is not a class"
    for ident in (p for p in shipped.PLUGINS if isinstance(p, Identifier)):
        run = setup(LoopConfig(**P3, identifier=ident.name))
        assert isinstance(run.ident.reference, resolve(ident.reference)), ident.name
    for ctrl in (p for p in shipped.PLUGINS if isinstance(p, Controller)):
        pair = {"identifier": "kalman-split"} if ctrl.name == "actc-split" else {}  # its own identifier's groups
        run = setup(LoopConfig(**P3, controller=ctrl.name, **pair))
        assert isinstance(run.ctrl.reference, resolve(ctrl.reference)), ctrl.name


def test_choices_are_derived_from_the_registry(toy):
    """A lag mode only a plug-in declares becomes a choice of --lag-mode; the gain sweep and the windows read
    an identifier's declaration."""
    from dataclasses import replace

    from archsim.experiments import gainsweep, windows

    assert registry.lag_modes() == ("literal", "compensated", "controller")
    registry.register_identifier(replace(TOY, lag_modes=("literal", "toy-mode")))
    assert registry.lag_modes()[-1] == "toy-mode"
    assert "toy-mode" in registry.params()["identifier.lag_mode"].choices
    with pytest.raises(ValueError, match="no gain sweep"):
        gainsweep.sweep_configs("toy")
    with pytest.raises(ValueError, match="no windows"):
        windows.grid("toy")
    gain = registry.identifier("thesis").gain
    pairs = gainsweep.sweep_configs("thesis", lags=(1,), speeds=(1.25,))
    assert [m["value"] for m, _ in pairs] == list(gain.values)
    assert all(cfg.get("identifier.thesis.lambda") == 1.0 for _, cfg in pairs)  # what the declaration fixes
    assert len(windows.grid("thesis")) == 9 * 3


def _toy_step_v2():
    """A second ``toy_step``: the same name and file, one constant changed (the ``1.0`` of the norm)."""
    import inspect

    text = inspect.getsource(toy_step).replace("norm = 1.0", "norm = 2.0")
    assert "norm = 2.0" in text
    namespace = {"__name__": __name__, "njit": njit}
    exec(compile(text, __file__, "exec"), namespace)
    return namespace["toy_step"]


def test_the_kernel_key_follows_a_plug_in_s_code_wherever_it_is_defined():
    """numba caches by file: a plug-in's changed code must be a new kernel file, whatever module defined it."""
    from dataclasses import replace

    def key_with(plugin):
        registry.register_identifier(plugin)
        try:
            return build.fingerprint(build.source())
        finally:
            registry.unregister(plugin.name)

    first = key_with(TOY)
    assert key_with(TOY) == first  # the same code: the same kernel
    changed = replace(TOY, step=_toy_step_v2())
    assert changed.step.__name__ == TOY.step.__name__
    assert key_with(changed) != first
    assert key_with(replace(TOY, step=_toy_step_v2())) == key_with(changed)  # defined again, the same code
    # a plug-in defined outside any file (a notebook, ``python -c``): its code alone keys it
    namespace: dict = {}
    exec(compile("def toy_setup(cfg, ctx, theta0, unit):\n    return None\n", "<notebook>", "exec"), namespace)
    assert key_with(replace(TOY, setup=namespace["toy_setup"])) != first
