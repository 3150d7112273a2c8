"""What an architecture kind declares, and the validated config its ``build`` receives.

Each kind module (``archsim/arch/array.py``, ...) declares itself once, as
``KIND = ArchKind(...)``: its name (the config's ``arch = "..."``), its own
keys, the rules that relate them, its parallel width and its ``build``.
:mod:`archsim.arch.kinds` collects the declarations; :func:`archsim.arch.config.load_config`
reads a file into an :class:`ArchConfig` by them.  This module imports no
kind module and no registry, so a kind module can import it without a cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from archsim.des.plan import Plan
from archsim.arch.interconnect import Link
from archsim.arch.processor import OpTimes
from archsim.schema import Table


def _as_written(opts: dict) -> dict:
    """Options as the result record lists them (tuples as lists)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in opts.items()}


@dataclass(frozen=True)
class ArchKind:
    """One architecture kind: everything archsim knows about it outside its ``build``.

    Attributes
    ----------
    name : str
        The config's ``arch = "..."``.
    keys : dict of str -> archsim.schema.Key
        Its own keys, checked after the common ones (:data:`archsim.schema.ARCH_COMMON`) in this order.
    build : callable
        ``build(cfg: ArchConfig) -> Plan``: the resources and per-sample tasks.
    period_s : float
        ``period_s`` when the config gives none (the thesis's T = 16 ms).
    width_key : str, optional
        The key that is its parallel width (``--processors`` of a sweep sets it); None: it has none.
    check : callable, optional
        ``check(opts, period_s, where) -> opts``: the rules relating its keys to each
        other or to the common ones, and their normal form for ``build``; ``opts`` are
        its keys present in the file (after defaults), ``where`` the file for errors.
    record : callable
        ``record(opts) -> dict``: the options as keys of the file again, for the result record.
    """

    name: str
    keys: Table
    build: Callable[[ArchConfig], Plan]
    period_s: float = 0.016
    width_key: str | None = None
    check: Callable[[dict, float, str], dict] | None = None
    record: Callable[[dict], dict] = _as_written

    def __post_init__(self):
        if self.width_key is not None and self.width_key not in self.keys:
            raise ValueError(f"architecture kind {self.name}: width key {self.width_key} is not one of its keys")


@dataclass(frozen=True)
class ArchConfig:
    """A validated architecture config (SI units; op times in us); ``opts`` are its kind's keys."""

    kind: ArchKind
    name: str
    source: str
    where: str
    n: int
    robot: str | None
    period_s: float
    samples: int
    overrun: str
    jitter_frac: float
    seed: int
    ops: OpTimes
    link: Link
    count: tuple[str, ...]
    opts: dict = field(default_factory=dict)
    raw: dict = field(default_factory=dict)
    algorithm: object = None      # archsim.loop.algorithm.Algorithm: what it schedules
    trajectory: str | None = None  # the move its loop runs (None: the loop's default)

    @property
    def arch(self) -> str:
        """The kind's name (``"array"``)."""
        return self.kind.name

    def with_algorithm(self, algorithm) -> "ArchConfig":
        """The same architecture scheduling another algorithm (``--algorithm``, ``--set``)."""
        return replace(self, algorithm=algorithm)

    def with_unit(self, unit_us: float) -> "ArchConfig":
        """The same config with every processor's op times from one unit (``--unit-us``)."""
        return replace(self, ops=OpTimes.from_unit(unit_us))

    def resolved(self) -> dict:
        """Every setting as used (defaults filled in), for the result record."""
        d = {k: v for k, v in self.raw.items()}
        d.update(arch=self.arch, name=self.name, n=self.n, period_s=self.period_s, samples=self.samples,
                 overrun=self.overrun, jitter_frac=self.jitter_frac, seed=self.seed,
                 t_mul_us=self.ops.t_mul_us, t_add_us=self.ops.t_add_us, t_div_us=self.ops.t_div_us,
                 bus_word_us=self.link.bus_word_us, broadcast_word_us=self.link.broadcast_word_us,
                 file=self.where)
        if self.algorithm is not None:
            d.update(algorithm=self.algorithm.name, controller=self.algorithm.controller,
                     identifier=self.algorithm.identifier, lag_mode=self.algorithm.lag_mode)
        if self.trajectory is not None:
            d.update(trajectory=self.trajectory)
        d.update(self.kind.record(self.opts))
        return d
