"""The task graphs' operation counts against the arithmetic the kernels really perform.

The harness runs each njit kernel's Python source (``py_func``) on NumPy
object arrays of :class:`Counting` numbers, whose operators count themselves.
Two things make that count complete:

* float constants in the source (``acc = 0.0``, ``2.0 * ph``, the 0 of a joint
  offset) are rewritten into Counting constants before the source is compiled
  again, so an operation between two constants of the code is counted too;
* the kernel's callees (other njit dispatchers) are looked up in a copy of its
  module's globals in which each is replaced by its own rewritten Python
  version, and ``np`` by a shim whose ``empty``/``zeros`` give object arrays
  and whose ``cos``/``sin``/``sqrt`` count themselves; a Counting refuses to
  become a float (a leak into a float array would be uncounted arithmetic).

No module is patched: the rewritten functions live in their own namespaces.
Conventions, those of the graphs: an addition to a sum the code starts at the
constant 0.0 is not counted (a sum of K terms costs K - 1 additions, as Table
5.1 counts); a negation counts as an addition; trig and sqrt apart.
"""

from __future__ import annotations

import ast
import collections
import dataclasses
import inspect
import math
import sys
import textwrap

import numpy as np
import pytest
from numba.core.dispatcher import Dispatcher

from archsim.algorithms import actc, baselines, kalman, kalman_shared, regressor, rls
from archsim.algorithms.control_graph import (ACTC_MODEL_STEPS, ACTC_SERVO_STEPS, GUARD_STEP, MODEL_STEPS,
                                              actc_graph, control_graph, guard_ops, with_guard)
from archsim.algorithms.ct_graph import MODEL_STEPS as CT_MODEL_STEPS
from archsim.algorithms.ct_graph import SERVO_STEPS as CT_SERVO_STEPS
from archsim.algorithms.ct_graph import ct_graph
from archsim.algorithms.dynamics_graph import crba_ops, rnea_ops, trig_evaluations
from archsim.algorithms.kalman_graph import kalman_graph, kalman_theta_ops, n_filter_params
from archsim.algorithms.kalman_shared_graph import kalman_shared_graph
from archsim.algorithms.pid_graph import pid_graph, pid_gravity_graph, pid_loop_graph
from archsim.algorithms.dims import n_params
from archsim.algorithms.rls_graph import regressor_ops, rls_graph
from archsim.algorithms.taskgraph import Ops
from archsim.dynamics import fastdyn
from archsim.contract import Path

NS = (1, 2, 3, 6)
TALLY: collections.Counter = collections.Counter()


class Counting:
    """A float that counts the arithmetic done on it (into :data:`TALLY`)."""

    __slots__ = ("v", "zero")

    def __init__(self, v: float, zero: bool = False):
        self.v = v
        self.zero = zero  # the source's constant 0.0 (a sum's start)

    @staticmethod
    def _val(o):
        if isinstance(o, Counting):
            return o.v
        if isinstance(o, (int, float)) and not isinstance(o, bool):
            return o
        raise TypeError(f"uncountable operand {type(o).__name__}")

    def _zero(self, o) -> bool:
        return self.zero or (isinstance(o, Counting) and o.zero)

    def __add__(self, o):
        TALLY["zero_start" if self._zero(o) else "add"] += 1
        return Counting(self.v + self._val(o))

    __radd__ = __add__

    def __sub__(self, o):
        TALLY["zero_sub" if self._zero(o) else "add"] += 1
        return Counting(self.v - self._val(o))

    def __rsub__(self, o):
        TALLY["zero_sub" if self._zero(o) else "add"] += 1
        return Counting(self._val(o) - self.v)

    def __mul__(self, o):
        TALLY["mult"] += 1
        return Counting(self.v * self._val(o))

    __rmul__ = __mul__

    def __truediv__(self, o):
        TALLY["div"] += 1
        return Counting(self.v / self._val(o))

    def __rtruediv__(self, o):
        TALLY["div"] += 1
        return Counting(self._val(o) / self.v)

    def __neg__(self):
        TALLY["neg"] += 1
        return Counting(-self.v)

    def __abs__(self):  # pivot search: a comparison, not arithmetic
        return Counting(abs(self.v))

    def __lt__(self, o):
        return self.v < self._val(o)

    def __le__(self, o):
        return self.v <= self._val(o)

    def __gt__(self, o):
        return self.v > self._val(o)

    def __ge__(self, o):
        return self.v >= self._val(o)

    def __eq__(self, o):
        return self.v == self._val(o)

    def __ne__(self, o):
        return self.v != self._val(o)

    __hash__ = None

    def __float__(self):
        raise TypeError("a Counting became a float: what follows would not be counted")

    def __bool__(self):
        raise TypeError("a Counting in a boolean context")


class _NumpyShim:
    """``np`` as the rewritten kernels see it: object arrays, counted trig and sqrt."""

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def empty(shape, dtype=None):
        return np.empty(shape, dtype=object)

    @staticmethod
    def zeros(shape, dtype=None):
        return C(np.zeros(shape))

    @staticmethod
    def isfinite(x):
        return math.isfinite(x.v if isinstance(x, Counting) else x)

    @staticmethod
    def cos(x):
        TALLY["trig"] += 1
        return Counting(math.cos(x.v))

    @staticmethod
    def sin(x):
        TALLY["trig"] += 1
        return Counting(math.sin(x.v))

    @staticmethod
    def sqrt(x):
        TALLY["sqrt"] += 1
        return Counting(math.sqrt(x.v))


def _constant(v: float) -> Counting:
    return Counting(v, zero=(v == 0.0))


class _Constants(ast.NodeTransformer):
    """Float constants (and negated ones, a single constant once compiled) become ``_constant_(v)``."""

    def visit_UnaryOp(self, node):
        if isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant) and type(node.operand.value) is float:
            return self._call(-node.operand.value, node)
        return self.generic_visit(node)

    def visit_Constant(self, node):
        return self._call(node.value, node) if type(node.value) is float else node

    @staticmethod
    def _call(v, node):
        return ast.copy_location(ast.Call(ast.Name("_constant_", ast.Load()), [ast.Constant(v)], []), node)


_REWRITTEN: dict = {}


class _Callee:
    def __init__(self, dispatcher):
        self.dispatcher = dispatcher

    def __call__(self, *args):
        return counted(self.dispatcher)(*args)


def counted(kernel):
    """The Python version of an njit kernel, rewritten to count (module docstring)."""
    py = getattr(kernel, "py_func", kernel)
    if py not in _REWRITTEN:
        tree = ast.parse(textwrap.dedent(inspect.getsource(py)))
        tree.body[0].decorator_list = []
        tree = ast.fix_missing_locations(_Constants().visit(tree))
        names = dict(sys.modules[py.__module__].__dict__)
        names.update({k: _Callee(v) for k, v in names.items() if isinstance(v, Dispatcher)})
        # The kernels' own sine and cosine (archsim.dynamics.portable) count as one trig call each, as np's.
        if "sincos1" in names:
            names["sincos1"] = lambda x: (_NumpyShim.sin(x), _NumpyShim.cos(x))
        names.update(np=_NumpyShim(), _constant_=_constant)
        exec(compile(tree, inspect.getsourcefile(py), "exec"), names)
        _REWRITTEN[py] = names[py.__name__]
    return _REWRITTEN[py]


def C(a) -> np.ndarray:
    """An object array of Countings with the values of ``a``."""
    a = np.asarray(a, dtype=float)
    out = np.empty(a.shape, dtype=object)
    for i in np.ndindex(a.shape):
        out[i] = Counting(float(a[i]))
    return out


def E(*shape) -> np.ndarray:
    return np.empty(shape, dtype=object)


def V(a) -> np.ndarray:
    """Values of an object array of Countings (fails on anything else: an uncounted result)."""
    a = np.asarray(a, dtype=object)
    out = np.empty(a.shape)
    for i in np.ndindex(a.shape):
        assert isinstance(a[i], Counting), f"uncounted value at {i}: {a[i]!r}"
        out[i] = a[i].v
    return out


@dataclasses.dataclass
class Count:
    ops: Ops
    trig: int
    result: object


def count(kernel, *args) -> Count:
    """Run the counting version of ``kernel``: (mult, add incl. negations, div), trig, its return value."""
    TALLY.clear()
    result = counted(kernel)(*args)
    t = dict(TALLY)
    assert t.get("sqrt", 0) == 0, "a square root: no kernel here takes one"
    assert t.get("zero_sub", 0) == 0, "a subtraction from a 0.0 start: decide how the graphs count it"
    return Count(Ops(t.get("mult", 0), t.get("add", 0) + t.get("neg", 0), t.get("div", 0)), t.get("trig", 0),
                 result)


def steps_total(graph, names) -> Ops:
    out = Ops()
    for s in graph.steps:
        if s.name in names:
            out = out + s.ops
    return out


# --- inputs (seeded; the counts do not depend on the values, the oracle test does) ------------


def rls_inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    p = n_params(n)
    theta_prev, theta_lag = rng.normal(size=(p, n)), rng.normal(size=(p, n))
    a = rng.normal(size=(p, p))
    p_prev = a @ a.T + p * np.eye(p)
    p_lag = p_prev + np.eye(p)
    return theta_prev, p_prev, theta_lag, p_lag, rng.normal(size=p), rng.normal(size=n)


#: The innovation gate's bound in the counted inputs: small enough to act on every output (the graph's worst case).
GATE_ACTS = 1e-12


def kalman_inputs(n: int, compensated: bool, seed: int = 0, chi2: float = GATE_ACTS):
    rng = np.random.default_rng(seed)
    m = n_filter_params(n)
    rows_prev, rows_lag = rng.normal(size=(n, m)), rng.normal(size=(n, m))
    b = rng.normal(size=(n, m, m))
    cov_prev = np.einsum("jab,jcb->jac", b, b) + m * np.eye(m)
    cov_lag = cov_prev + np.eye(m)
    # ... R, compensated, then the safeguards: the gate's bound, the walk's caps (none), the rows' box (none)
    consts = np.concatenate([rng.uniform(0.5, 2.0, m), rng.uniform(0.0, 1e-2, n * m), rng.uniform(0.1, 1.0, n),
                             [1.0 if compensated else 0.0, chi2], np.full(n * m, np.inf), np.full(n * m, -np.inf),
                             np.full(n * m, np.inf)])
    psi, y = rng.normal(size=n_params(n)), rng.normal(size=n)
    return rows_prev, cov_prev, rows_lag, cov_lag, psi, y, consts


def arm_inputs(n: int, seed: int = 0):
    """An Arm with a random DH-shaped table (py = 0, no joint offset: what the graphs count), q, qd."""
    rng = np.random.default_rng(seed)
    z = np.zeros(n)
    table = rng.normal(size=(n, fastdyn._NCOL))
    table[:, fastdyn._PY] = table[:, fastdyn._OFF] = 0.0
    arm = fastdyn.Arm(z, z, z, z, np.zeros((n, 3)), np.zeros((n, 3, 3)), np.array([0.0, 0.0, -9.81]), z, table)
    return arm, rng.normal(size=n), rng.normal(size=n)


def counting_arm(arm):
    return arm._replace(table=C(arm.table), gravity=C(arm.gravity))


def path_inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return tuple(rng.normal(size=(4, n)) for _ in range(3))


def run_controller(step, n: int, consts, state, refresh: bool, theta=None, seed: int = 0, counting: bool = True,
                   k: int = 1, path_seed: int | None = None):
    """One call of a controller kernel at sample ``k`` (counted, or compiled on floats); returns (Count or code, U).
    The arm and measurement from ``seed``, the path from ``path_seed`` (default ``seed + 1``)."""
    arm, q, qd = arm_inputs(n, seed)
    path = path_inputs(n, seed + 1 if path_seed is None else path_seed)
    if theta is None:
        theta = np.zeros((n_params(n), n))
    if not counting:
        u = np.zeros(n)
        code = step(k, refresh, arm, consts, state, q, qd, Path(*path), theta, 0.016, u)
        return code, u
    u = E(n)
    c = count(step, k, refresh, counting_arm(arm), C(consts), state, C(q), C(qd), Path(*(C(x) for x in path)),
              C(theta), Counting(0.016), u)
    return c, u


def actc_theta(n: int, seed: int = 0):
    """A Theta whose A' block is well conditioned (the elimination must not report it singular)."""
    rng = np.random.default_rng(seed)
    theta = 0.1 * rng.normal(size=(n_params(n), n))
    theta[n:2 * n] += np.eye(n)
    return theta


# --- the harness itself ----------------------------------------------------------------------


def _dot(a, b):
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * b[i]
    return acc


def _dot_scaled(a, b):
    acc = 0.0
    for i in range(a.shape[0]):
        acc += 2.0 * a[i] * b[i]
    return -acc / 3.0


def test_harness_counts_what_the_code_does():
    a, b = C([1.0, 2.0, 3.0]), C([4.0, 5.0, 6.0])
    assert count(_dot, a, b).ops == Ops(mult=3, add=2)  # 3 terms from 0.0: 2 additions
    c = count(_dot_scaled, a, b)
    assert c.ops == Ops(mult=6, add=2 + 1, div=1)  # the constants' products are counted; the negation is an add
    assert c.result.v == pytest.approx(-64.0 / 3.0)


def test_harness_refuses_uncounted_arithmetic():
    with pytest.raises(TypeError, match="became a float"):
        np.zeros(2)[0] = Counting(1.0)
    with pytest.raises(TypeError, match="uncountable"):
        Counting(1.0) * np.zeros(2)


def test_harness_catches_a_wrong_count():
    # kf_step starts each PHI_j entry from Q_aa x_a, not from 0.0: m additions per entry, not the m - 1 of a
    # dot product.  A graph counting m - 1 (n m additions too few) must fail against the kernel.
    n = 3
    g = kalman_graph(n, "literal")
    wrong_step = dataclasses.replace(g.step("2"), per_item=Ops(mult=n * (n_filter_params(n) + 1),
                                                               add=n * (n_filter_params(n) - 1)))
    wrong = dataclasses.replace(g, steps=tuple(wrong_step if s.name == "2" else s for s in g.steps))
    counted_ops = count_kalman(n, compensated=False).ops
    assert counted_ops == g.total
    assert counted_ops != wrong.total
    assert counted_ops.add - wrong.total.add == n * n_filter_params(n)


def test_counting_values_equal_the_compiled_kernels():
    """The counted runs compute what the compiled kernels compute (the rewriting changed no arithmetic)."""
    n = 3
    args = kalman_inputs(n, compensated=True)
    m = n_filter_params(n)
    out_c = (E(n, m), E(n, m, m), E(2 * m + 2 * n + n * m))
    c = count(kalman.kalman_step, *(C(x) for x in args[:6]), 3, C(args[6]), *out_c)
    out = (np.empty((n, m)), np.empty((n, m, m)), np.empty(2 * m + 2 * n + n * m))
    gain, ok = kalman.kalman_step(*args[:6], 3, args[6], *out)
    assert ok and c.result[1]
    np.testing.assert_allclose(V(out_c[0]), out[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(V(out_c[1]), out[1], rtol=1e-12, atol=1e-12)
    assert c.result[0].v == pytest.approx(gain, rel=1e-12)

    args = rls_inputs(n)
    p = n_params(n)
    out_c = (E(p, n), E(p, p), E(p), E(n))
    c = count(rls.rls_step, *(C(x) for x in args), Counting(1.0), *out_c)
    out = (np.empty((p, n)), np.empty((p, p)), np.empty(p), np.empty(n))
    rls.rls_step(*args, 1.0, *out)
    for got, want in zip(out_c, out):
        np.testing.assert_allclose(V(got), want, rtol=1e-12, atol=1e-12)

    consts = np.concatenate([np.full(2 * n, 3.0), [0.0]])  # K1, K2, no guard (ct reads the gains only)
    for step, state_size, theta in ((actc.actc_step, actc.state_size(n), actc_theta(n)),
                                    (baselines.ct_step, n * n + 2 * n, None)):
        c, u_c = run_controller(step, n, consts, C(np.zeros(state_size)), True, theta)
        code, u = run_controller(step, n, consts, np.zeros(state_size), True, theta, counting=False)
        assert code == c.result == 0
        np.testing.assert_allclose(V(u_c), u, rtol=1e-10)
    c, u_c = run_controller(baselines.pid_gravity_step, n, np.full(3 * n, 2.0), C(np.zeros(n)), True)
    code, u = run_controller(baselines.pid_gravity_step, n, np.full(3 * n, 2.0), np.zeros(n), True, counting=False)
    assert code == c.result == 0
    np.testing.assert_allclose(V(u_c), u, rtol=1e-10)


# --- identifiers -----------------------------------------------------------------------------


def count_kalman(n: int, compensated: bool, chi2: float = GATE_ACTS) -> Count:
    args = kalman_inputs(n, compensated, chi2=chi2)
    m = n_filter_params(n)
    c = count(kalman.kalman_step, *(C(x) for x in args[:6]), 3, C(args[6]), E(n, m), E(n, m, m),
              E(2 * m + 2 * n + n * m))
    assert c.result[1], "the update must take the normal path (s_j > 0)"
    return c


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("mode", ["literal", "compensated"])
def test_kalman_graph_is_kalman_step(n, mode):
    g = kalman_graph(n, mode)
    c = count_kalman(n, mode == "compensated")
    assert c.ops == g.total
    assert c.trig == 0
    # The gate off (noise-free runs): its 2 n multiplications and n divisions are not done; the graph counts
    # them (a machine budgets for them: step 3's note).
    assert count_kalman(n, mode == "compensated", chi2=0.0).ops + Ops(mult=2 * n, div=n) == g.total
    assert "gate" in g.step("3").note


@pytest.mark.parametrize("n", NS)
def test_kalman_steps_are_its_kernels(n):
    m = n_filter_params(n)
    for mode in ("literal", "compensated"):
        g = kalman_graph(n, mode)
        args = kalman_inputs(n, mode == "compensated")
        cov_base = args[3] if mode == "compensated" else args[1]
        q = args[6][m:m + n * m].reshape(n, m)
        kf = count(kalman.kf_step, C(args[0]), C(cov_base), C(args[2]), C(args[3]), C(args[4][n:]), C(args[5]),
                   C(q), C(args[6][m + n * m:m + n * m + n]), E(n, m), E(n, m, m), E(m),
                   (Counting(GATE_ACTS), C(np.full((n, m), np.inf)))).ops
        # kf_step is steps 1-7iii less the measurement difference dy = y - y(k-1) (in step 1, or 1c with
        # compensated_dy) and the scaling of step 0 (kalman_step's own loops)
        if mode == "literal":
            assert kf + Ops(add=n) + g.step("0").ops == g.total
        else:
            comp = count(kalman.compensated_dy, C(args[0]), C(args[2]), C(args[4][n:]), C(args[5]), E(n)).ops
            assert comp == g.step("1c").ops  # the correction; the dy subtraction stays in step 1
            assert kf + comp + Ops(add=n) + g.step("0").ops == g.total


def shared_inputs(n: int, compensated: bool, seed: int = 0):
    rng = np.random.default_rng(seed)
    m = n_filter_params(n)
    rows_prev, rows_lag = rng.normal(size=(n, m)), rng.normal(size=(n, m))
    b = rng.normal(size=(m, m))
    cov_prev = (b @ b.T + m * np.eye(m))[None]
    cov_lag = cov_prev + np.eye(m)
    consts = np.concatenate([rng.uniform(0.5, 2.0, m), rng.uniform(0.0, 1e-2, m), [1.0 if compensated else 0.0]])
    return rows_prev, cov_prev, rows_lag, cov_lag, rng.normal(size=n_params(n)), rng.normal(size=n), consts


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("mode", ["literal", "compensated"])
def test_kalman_shared_graph_is_its_step(n, mode):
    """The shared filter's graph counts kalman_shared_step's arithmetic, and its compiled run agrees."""
    m = n_filter_params(n)
    args = shared_inputs(n, mode == "compensated")
    out_c = (E(n, m), E(1, m, m), E(4 * m + 2 * n))
    c = count(kalman_shared.kalman_shared_step, *(C(x) for x in args[:6]), 3, C(args[6]), *out_c)
    assert c.result[1], "the update must take the normal path (s > 0)"
    assert c.ops == kalman_shared_graph(n, mode).total
    assert c.trig == 0
    out = (np.empty((n, m)), np.empty((1, m, m)), np.empty(4 * m + 2 * n))
    gain, ok = kalman_shared.kalman_shared_step(*args[:6], 3, args[6], *out)
    assert ok
    np.testing.assert_allclose(V(out_c[0]), out[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(V(out_c[1]), out[1], rtol=1e-12, atol=1e-12)
    assert c.result[0].v == pytest.approx(gain, rel=1e-12)


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("mode", ["literal", "compensated"])
def test_rls_kernel_against_the_thesis_graph(n, mode):
    """rls_step does the graph's arithmetic plus p + 1 divisions (rls_graph's note): L = PHI / TEMP again in
    its step-7 loop (p) and the gain psi^T PHI / TEMP (1).  Counted through the plug-in's thesis_step."""
    p = n_params(n)
    args = rls_inputs(n)
    consts = C([1.0, 1.0 if mode == "compensated" else 0.0])
    c = count(rls.thesis_step, C(args[0]), C(args[1])[None], C(args[2]), C(args[3])[None], C(args[4]),
              C(args[5]), 3, consts, E(p, n), E(1, p, p), E(p + 2 * n))
    assert c.result[1]
    g = rls_graph(n, mode)
    assert c.ops == g.total + Ops(div=p + 1)
    assert any(f"{p + 1} divisions more" in note for note in g.notes)
    if mode == "compensated":
        target = count(rls.compensated_target, C(args[0]), C(args[2]), C(args[4]), C(args[5]), E(n)).ops
        assert target == g.step("1c").ops == Ops(mult=n * p, add=2 * n * p)  # rls.py: n p mult, 2 n p add


@pytest.mark.parametrize("n", NS)
def test_regressor_and_kalman_theta(n):
    rng = np.random.default_rng(n)
    assert count(regressor.regressor, C(rng.normal(size=n)), C(rng.normal(size=n)), E(n_params(n))).ops \
        == regressor_ops(n)
    m = n_filter_params(n)
    consts = C(np.concatenate([rng.uniform(0.5, 2.0, m), np.zeros(n * m + n + 1)]))
    out = E(n_params(n), n)
    assert count(kalman.kalman_theta, C(rng.normal(size=(n, m))), consts, out).ops == kalman_theta_ops(n)


# --- controllers -----------------------------------------------------------------------------


@pytest.mark.parametrize("n", NS)
def test_actc_graph_is_actc_step(n):
    g = actc_graph(n)
    consts = np.concatenate([np.full(2 * n, 3.0), [0.0]])  # no guard
    state = C(np.zeros(actc.state_size(n)))
    full, _ = run_controller(actc.actc_step, n, consts, state, True, actc_theta(n))
    servo, _ = run_controller(actc.actc_step, n, consts, state, False, actc_theta(n))
    assert full.result == servo.result == 0  # A' not singular: the whole elimination ran
    assert full.ops == g.total
    assert servo.ops == steps_total(g, ACTC_SERVO_STEPS)
    assert set(ACTC_MODEL_STEPS) | set(ACTC_SERVO_STEPS) == set(g.names)
    # With the guard (a bound A' = I + small passes: the whole factorisation ran, the worst case).
    guarded = with_guard(g)
    consts[2 * n] = 0.5
    full, _ = run_controller(actc.actc_step, n, consts, C(np.zeros(actc.state_size(n))), True, actc_theta(n))
    assert full.result == 0 and full.ops == guarded.total == g.total + guard_ops(n)
    assert set(ACTC_MODEL_STEPS) | {GUARD_STEP} | set(ACTC_SERVO_STEPS) == set(guarded.names)


@pytest.mark.parametrize("n", NS)
def test_control_graph_differs_from_the_kernel_in_the_solve(n):
    """control_graph (the thesis's law) and actc_step agree on servo, yc, bias and rhs; the kernel eliminates on
    [A' | rhs] every sample instead of inverting A' at the model rate and multiplying (control_graph's note)."""
    thesis, kernel = control_graph(n), actc_graph(n)
    for name in ("servo", "yc", "bias", "rhs"):
        assert thesis.step(name).ops == kernel.step(name).ops, name
    assert steps_total(thesis, ("invert", "apply")) != steps_total(kernel, ("eliminate", "apply"))
    assert "invert" in MODEL_STEPS and "eliminate" in ACTC_SERVO_STEPS
    assert any("does not invert A'" in note for note in thesis.notes)


@pytest.mark.parametrize("n", NS)
def test_ct_graph_is_ct_step(n):
    g = ct_graph(n)
    consts = np.full(2 * n, 3.0)
    state = C(np.zeros(n * n + 2 * n))
    full, _ = run_controller(baselines.ct_step, n, consts, state, True)
    servo, _ = run_controller(baselines.ct_step, n, consts, state, False)
    assert full.ops == g.total
    assert servo.ops == steps_total(g, CT_SERVO_STEPS)
    assert full.trig == 2 * trig_evaluations(n) and servo.trig == 0
    assert set(CT_MODEL_STEPS) | set(CT_SERVO_STEPS) == set(g.names)
    arm, q, qd = arm_inputs(n)
    mass = count(fastdyn.mass_matrix, counting_arm(arm), C(q))
    bias = count(fastdyn.bias, counting_arm(arm), C(q), C(qd))
    assert mass.ops == g.step("mass").ops == crba_ops(n)
    assert bias.ops == g.step("bias").ops == rnea_ops(n)
    assert mass.trig == bias.trig == trig_evaluations(n)
    assert count(fastdyn.rnea, counting_arm(arm), C(q), C(qd), C(qd)).ops == rnea_ops(n, with_qdd=True)


@pytest.mark.parametrize("n", NS)
def test_pid_graphs_are_the_loops_pid(n):
    consts = np.full(3 * n, 2.0)
    pid, _ = run_controller(baselines.pid_step, n, consts, C(np.zeros(n)), True)
    assert pid.ops == pid_loop_graph(n).total and pid.trig == 0
    grav, _ = run_controller(baselines.pid_gravity_step, n, consts, C(np.zeros(n)), False)  # refresh ignored
    assert grav.ops == pid_gravity_graph(n).total
    assert grav.trig == trig_evaluations(n)
    # The joint processor's cycle (pid_graph) per joint: + interpolation, and a difference quotient for the rate.
    joint = pid_graph()
    assert pid_loop_graph(n).total + (joint.step("interp").ops + Ops(mult=1)).scale(n) == joint.total.scale(n)


@pytest.mark.parametrize("n", NS)
def test_predict_graph_is_predict_step(n):
    """actc-predict's graph against its kernel's arithmetic: the law (actc_graph) plus the prediction and the
    reference.  The delay and the step counts are plain floats here, so the index arithmetic on them (per
    piece: the time of the torque acting, 1 mult 2 add 1 div; d / PIECES, 1 div; the reference's index and
    weight, 1 div 2 add) is not counted by the harness: it is added back by hand."""
    from archsim.algorithms import predict

    g = predict.predict_graph(n)
    m = n * (n + 1) // 2
    delay, period = 0.02, 0.016  # longer than a period: the first piece acts under the hold torque, the second U(0)
    hist_len = 3
    consts = np.concatenate([np.full(2 * n, 3.0), [0.0, delay, float(hist_len)], np.linspace(1.0, 2.0, n)])
    size = actc.state_size(n) + hist_len * n + 4 * n + m + n * n + 3 * n
    state = C(np.zeros(size))
    arm, q, qd = arm_inputs(n, 0)
    path = path_inputs(n, 1)
    u = E(n)
    args = (1, True, counting_arm(arm), consts, state, C(q), C(qd), Path(*(C(x) for x in path)),
            C(actc_theta(n)), period, u)
    c = count(predict.predict_step, *args)
    assert c.result == 0
    index = Ops(mult=1, add=2, div=1).scale(predict.PIECES) + Ops(div=1) + Ops(add=2, div=1)
    assert c.ops + index == g.total
    assert g.total == actc_graph(n).total + g.step("predict").ops + g.step("reference").ops
    # compiled on floats it gives the same torque
    code, u_float = run_controller(predict.predict_step, n, consts, np.zeros(size), True, actc_theta(n),
                                   counting=False)
    assert code == 0
    np.testing.assert_allclose(u_float, V(u), rtol=1e-12)


@pytest.mark.parametrize("n", NS)
def test_estimator_step_is_its_kernel(n):
    from archsim.algorithms import estimator
    from archsim.algorithms.estimator_graph import estimator_step, with_estimator

    rng = np.random.default_rng(n)
    args = [C(rng.normal(size=n)) for _ in range(3)]
    gain, state = C(rng.uniform(0.1, 1.0, (2, n))), C(rng.normal(size=(2, n)))
    c = count(estimator.estimate_step, 1, *args, gain, Counting(0.016), state, E(n), E(n))
    assert c.ops == estimator_step(n).ops == with_estimator(actc_graph(n), "kalman").step("estimate").ops
