"""Sweeps: a grid of values per dimension, expanded into one :class:`~archsim.experiments.jobs.Job` per point.

A dimension's values are written ``a:b`` (integers a..b, both ends included),
``a:b:step`` (a, a + step, ... up to b included) or a comma list of values and
ranges (``0:3,6``).  Ranges are expanded in decimal arithmetic, so
``0.5:4.5:0.5`` gives exactly 0.5, 1.0, ..., 4.5 (no 0.30000000000000004).

The grid is the Cartesian product in the fixed order of :data:`DIMENSIONS`
(not the order of the command line), so the same arguments always give the
same jobs in the same order.  ``processors`` and ``unit_us`` change the
architecture (``--arch``) the DES schedules; the architecture then fixes the
lag, so ``lag`` and ``id_every`` cannot be swept with it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from decimal import Decimal, InvalidOperation

from archsim.errors import ConfigError
from archsim.experiments.jobs import ArchSpec, Job, make_job
from archsim.loop.run import CONTROLLERS, LoopConfig
from archsim.schema import MAX_PROCESSORS
from archsim.loop.identifiers import IDENTIFIERS
from archsim.loop.timing import ID_MODES

#: Most points a sweep may have (a typo such as 0:1e6 should not start a month of work).
MAX_POINTS = 100_000


@dataclass(frozen=True)
class Dimension:
    """One sweepable quantity: its CLI flag, value kind and allowed range."""

    name: str
    flag: str
    kind: str                  # "int", "float" or "choice"
    allowed: str
    low: float | None = None   # smallest allowed value
    low_open: bool = False     # low itself not allowed
    high: float | None = None  # largest allowed value
    choices: tuple[str, ...] = ()
    column: str = ""           # the result column that shows it


DIMENSIONS: dict[str, Dimension] = {d.name: d for d in (
    Dimension("controller", "--controller", "choice", "one of " + ", ".join(CONTROLLERS), choices=CONTROLLERS,
              column="controller"),
    Dimension("identifier", "--identifier", "choice", "one of " + ", ".join(IDENTIFIERS), choices=IDENTIFIERS,
              column="identifier"),
    Dimension("id_mode", "--id-mode", "choice", "one of " + ", ".join(ID_MODES), choices=ID_MODES, column="id_mode"),
    Dimension("processors", "--processors", "int", f"integers in 1..{MAX_PROCESSORS}", low=1, high=MAX_PROCESSORS,
              column="arch_width"),
    Dimension("unit_us", "--unit-us", "float", "times > 0 us", low=0, low_open=True, column="unit_us"),
    Dimension("lag", "--lag", "int", "integers >= 0", low=0, column="lag_samples"),
    Dimension("id_every", "--id-every", "int", "integers >= 1", low=1, column="id_every"),
    Dimension("payload", "--payload", "float", "masses >= 0 kg", low=0, column="payload_kg"),
    Dimension("noise", "--noise", "float", "standard deviations >= 0 rad", low=0, column="noise_rad"),
    Dimension("seed", "--seed", "int", "integers >= 0", low=0, column="seed"),
    Dimension("speed", "--speed", "float", "peak tool speeds > 0 m/s", low=0, low_open=True, column="speed_m_s"),
)}

ARCH_DIMENSIONS = ("processors", "unit_us")
TIMING_DIMENSIONS = ("lag", "id_every", "id_mode")


def parse_values(text: str, dim: Dimension) -> list:
    """Values of one dimension from ``a:b``, ``a:b:step`` and comma lists (module docstring)."""
    fmt = f"{dim.allowed} as a:b[:step] or a comma list"
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(dim.flag, text, fmt)
    values: list = []
    for item in text.split(","):
        item = item.strip()
        if dim.kind == "choice":
            if item not in dim.choices:
                raise ConfigError(dim.flag, text, dim.allowed)
            values.append(item)
            continue
        parts = item.split(":")
        if len(parts) > 3 or not all(p.strip() for p in parts):
            raise ConfigError(dim.flag, text, fmt)
        nums = [_decimal(p, dim, text) for p in parts]
        if len(parts) == 1:
            points = nums
        else:
            start, stop = nums[0], nums[1]
            if len(parts) == 2 and dim.kind == "float":
                raise ConfigError(dim.flag, text, f"a step for a range of {dim.allowed} (a:b:step)")
            step = nums[2] if len(parts) == 3 else Decimal(1)
            if not step > 0:
                raise ConfigError(dim.flag, text, "a range with a step > 0")
            if stop < start:
                raise ConfigError(dim.flag, text, "a range a:b with a <= b")
            count = int((stop - start) / step) + 1
            if len(values) + count > MAX_POINTS:
                raise ConfigError(dim.flag, text, f"at most {MAX_POINTS} values")
            points = [start + i * step for i in range(count)]
        for p in points:
            _check_low(p, dim, text)
            values.append(int(p) if dim.kind == "int" else float(p))
    return list(dict.fromkeys(values))


def _decimal(part: str, dim: Dimension, text: str) -> Decimal:
    try:
        value = Decimal(part.strip())
    except InvalidOperation:
        raise ConfigError(dim.flag, text, f"{dim.allowed} as a:b[:step] or a comma list") from None
    if not value.is_finite():
        raise ConfigError(dim.flag, text, dim.allowed)
    if dim.kind == "int" and value != value.to_integral_value():
        raise ConfigError(dim.flag, text, dim.allowed)
    return value


def _check_low(value: Decimal, dim: Dimension, text: str) -> None:
    if dim.high is not None and value > Decimal(str(dim.high)):
        raise ConfigError(dim.flag, text, dim.allowed)
    if dim.low is None:
        return
    low = Decimal(str(dim.low))
    if value < low or (dim.low_open and value == low):
        raise ConfigError(dim.flag, text, dim.allowed)


def parse_grid(texts: dict[str, str | None]) -> dict[str, list]:
    """``{dimension: "spec"}`` (None = not swept) -> ``{dimension: values}``; unknown names rejected."""
    grid = {}
    for name, text in texts.items():
        if name not in DIMENSIONS:
            raise ConfigError(name, text, "a sweep dimension: " + ", ".join(DIMENSIONS))
        if text is not None:
            grid[name] = parse_values(text, DIMENSIONS[name])
    return grid


def points(grid: dict[str, list]) -> list[dict]:
    """The grid's points, the product taken in :data:`DIMENSIONS` order."""
    names = [n for n in DIMENSIONS if n in grid]
    total = 1
    for n in names:
        total *= len(grid[n])
    if total > MAX_POINTS:
        raise ConfigError("sweep", f"{total} points", f"at most {MAX_POINTS} points")
    return [dict(zip(names, combo)) for combo in itertools.product(*(grid[n] for n in names))]


def sweep_jobs(grid: dict[str, list], base: LoopConfig = LoopConfig(), arch: str | None = None,
               samples: int = 100) -> list[Job]:
    """One job per grid point: ``base`` with the point's values, its Timing from ``arch`` if given.

    Raises :class:`ConfigError` for a dimension that does not fit (``processors``
    without ``arch``, ``lag`` with it) or a value :func:`archsim.loop.run.simulate` would reject.
    """
    for name in ARCH_DIMENSIONS:
        if name in grid and arch is None:
            raise ConfigError(DIMENSIONS[name].flag, ",".join(map(str, grid[name])), "a sweep with --arch CONFIG.toml")
    if arch is not None:
        for name in TIMING_DIMENSIONS:
            if name in grid:
                raise ConfigError(DIMENSIONS[name].flag, ",".join(map(str, grid[name])),
                                  "no value with --arch (the architecture's schedule fixes the timing)")
    jobs = []
    for point in points(grid):
        cfg = base
        timing = cfg.timing
        if "lag" in point:
            timing = replace(timing, lag_samples=point["lag"], lag_per_sample=())
        if "id_every" in point:
            timing = replace(timing, id_every=point["id_every"])
        if "id_mode" in point:
            timing = replace(timing, id_mode=point["id_mode"])
        changes = {"timing": timing}
        for name, field_name in (("controller", "controller"), ("identifier", "identifier"), ("payload", "payload_kg"),
                                 ("noise", "noise_rad"), ("seed", "seed"), ("speed", "speed_m_s")):
            if name in point:
                changes[field_name] = point[name]
        cfg = replace(cfg, **changes)
        spec = None
        if arch is not None:
            spec = ArchSpec(arch, point.get("processors"), point.get("unit_us"), samples)
        jobs.append(make_job(cfg, spec))
    return jobs


def varied(grid: dict[str, list]) -> list[str]:
    """The dimensions with more than one value."""
    return [n for n in DIMENSIONS if len(grid.get(n, ())) > 1]
