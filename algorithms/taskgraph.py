"""Task graphs: what is computed each sample, step by step, and what it costs.

A :class:`TaskGraph` is an ordered list of :class:`Step` s.  Each step's
operation counts are derived from the problem's dimensions (n joints, p
parameters), never typed in; the thesis's printed numbers are compared with
them in ``tests/test_taskgraph.py``, not copied here.

A step is data-parallel over one dimension (``split``): its cost is
``per_item * items + per_part`` on each processor holding ``items`` of the
``extent`` items, plus, for a reduction (a scalar product split over
processors), ``reduce_base + reduce_per_part * (parts - 1)`` on whichever
processor combines the partial results.  On one processor the total is
``per_item * extent + per_part + reduce_base``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

SPLITS = ("n", "p", "tri", "m", "none")
#: An identifier's covariance: one P per output (a filter bank) or one P all outputs share (the RLS).
COVARIANCES = ("per-output", "shared")


class Ops(NamedTuple):
    """Operation counts: multiplications, additions (incl. subtractions), divisions."""

    mult: int = 0
    add: int = 0
    div: int = 0

    def __add__(self, other: "Ops") -> "Ops":  # type: ignore[override]
        return Ops(self.mult + other.mult, self.add + other.add, self.div + other.div)

    def scale(self, factor: int) -> "Ops":
        return Ops(self.mult * factor, self.add * factor, self.div * factor)

    @property
    def total(self) -> int:
        return self.mult + self.add + self.div

    def is_zero(self) -> bool:
        return self.mult == 0 and self.add == 0 and self.div == 0


@dataclass(frozen=True)
class Step:
    """One step of a per-sample algorithm.

    Attributes
    ----------
    name : str
        Short label as in the source (``"7ii"`` for Step 7 ii of Sect. 5.1).
    title : str
        The computation, in the source's notation.
    split : {"n", "p", "tri", "m", "none"}
        Dimension the step can be split over: outputs (n), parameters / rows of
        P (p), elements of a symmetric p x p triangle (tri), velocity products
        (m = n(n+1)/2), or not at all.
    extent : int
        Number of items along ``split`` (1 for ``"none"``).
    per_item, per_part : Ops
        Cost of ``items`` items on one processor: ``per_item * items + per_part``.
    reduce_base, reduce_per_part : Ops
        Cost of combining partial results over ``parts`` processors (zero
        unless the step is a reduction).
    inputs, outputs : tuple of str
        Data read and written (names in :attr:`TaskGraph.sizes`).
    after : tuple of str
        Steps of the same sample whose outputs this step reads.
    prev : tuple of str
        Data from the previous update this step reads (Theta, P).
    note : str
        Where our count differs from the source, and why.
    """

    name: str
    title: str
    split: str
    extent: int
    per_item: Ops
    per_part: Ops = Ops()
    reduce_base: Ops = Ops()
    reduce_per_part: Ops = Ops()
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    after: tuple[str, ...] = ()
    prev: tuple[str, ...] = ()
    note: str = ""

    def __post_init__(self):
        if self.split not in SPLITS:
            raise ValueError(f"split {self.split!r} not in {SPLITS}")

    @property
    def is_reduction(self) -> bool:
        return not (self.reduce_base.is_zero() and self.reduce_per_part.is_zero())

    def part_ops(self, items: int) -> Ops:
        """Ops on one processor holding ``items`` items (zero if it holds none)."""
        if items <= 0:
            return Ops()
        return self.per_item.scale(items) + self.per_part

    def reduce_ops(self, parts: int) -> Ops:
        """Ops to combine the partial results of ``parts`` processors."""
        return self.reduce_base + self.reduce_per_part.scale(max(parts - 1, 0))

    @property
    def ops(self) -> Ops:
        """Total ops on one processor."""
        return self.part_ops(self.extent) + self.reduce_ops(1)


@dataclass(frozen=True)
class TaskGraph:
    """An ordered set of steps with the sizes (in words) of the data they pass.

    ``covariance`` says how an identifier's P is held, which decides how an
    array maps it (:mod:`archsim.arch.array`): ``"shared"``, one P for all
    outputs (the thesis's RLS), split by rows over the PEs; ``"per-output"``,
    one P per output (a filter bank, or a graph that is no identifier).
    """

    name: str
    source: str
    n: int
    steps: tuple[Step, ...]
    sizes: dict[str, int] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    covariance: str = "per-output"

    def __post_init__(self):
        if self.covariance not in COVARIANCES:
            raise ValueError(f"covariance {self.covariance!r} not in {COVARIANCES}")
        names = [s.name for s in self.steps]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate step names in {self.name}")
        for s in self.steps:
            for a in s.after:
                if a not in names[: names.index(s.name)]:
                    raise ValueError(f"step {s.name} depends on {a}, which is not an earlier step")

    def step(self, name: str) -> Step:
        for s in self.steps:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.steps)

    @property
    def total(self) -> Ops:
        out = Ops()
        for s in self.steps:
            out = out + s.ops
        return out

    def rows(self) -> list[dict]:
        """One dict per step: step, mult, add, div, split, inputs, outputs, note."""
        return [
            {
                "graph": self.name,
                "step": s.name,
                "mult": s.ops.mult,
                "add": s.ops.add,
                "div": s.ops.div,
                "split": s.split,
                "extent": s.extent,
                "title": s.title,
                "inputs": " ".join(s.inputs),
                "outputs": " ".join(s.outputs),
                "note": s.note,
            }
            for s in self.steps
        ]
