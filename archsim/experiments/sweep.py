"""Sweeps: a grid of values per parameter, expanded into one :class:`~archsim.experiments.jobs.Job` per point.

Any parameter of the loop (:mod:`archsim.loop.params`, by its flag or
``--set KEY=VALUES``) can be swept, and the architecture's ``processors`` and
``unit_us``.  Values are written ``a:b`` (integers a..b, both ends included),
``a:b:step`` (a, a + step, ... up to b included) or a comma list of values and
ranges (``0:3,6``).  Ranges are expanded in decimal arithmetic, so
``0.5:4.5:0.5`` gives exactly 0.5, 1.0, ..., 4.5 (no 0.30000000000000004).

The grid is the Cartesian product in a fixed order (the architecture's keys,
then the parameter table's), not the order of the command line, so the same
arguments always give the same jobs in the same order.  ``processors`` and
``unit_us`` change the architecture (``--arch``) the DES schedules; the
architecture then fixes the timing, so no ``timing.*`` key can be swept with it.
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from decimal import Decimal, InvalidOperation
from typing import TYPE_CHECKING

from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.loop.params import Param
from archsim.schema import MAX_PROCESSORS

if TYPE_CHECKING:  # the jobs module imports the loop's numerics (numba, Pinocchio): not for --help
    from archsim.experiments.jobs import Job

#: Most points a sweep may have (a typo such as 0:1e6 should not start a month of work).
MAX_POINTS = 100_000

#: The architecture's sweepable keys (they need ``--arch``).
ARCH_PARAMS: dict[str, Param] = {p.key: p for p in (
    Param("processors", "int", None, "", "The file's width.", "--processors", low=1, high=MAX_PROCESSORS,
          allowed_text=f"integers in 1..{MAX_PROCESSORS}"),
    Param("unit_us", "float", None, "us", "The file's op times.", "--unit-us", low=0, low_open=True,
          allowed_text="times > 0 us"),
)}


#: The grid's outer keys, in this order (archsim's first sweeps'); then every other key; speed innermost.
GRID_FIRST = ("controller", "identifier", "timing.id_mode", "processors", "unit_us", "timing.lag_samples",
              "timing.id_every", "plant.payload_kg", "plant.noise_rad", "seed")


def dimensions() -> dict[str, Param]:
    """Every sweepable key, in grid order (:data:`GRID_FIRST`, the rest of the table, ``speed_m_s`` last)."""
    table = {**ARCH_PARAMS, **{k: p for k, p in registry.params().items() if p.sweepable}}
    order = [k for k in GRID_FIRST if k in table] + [k for k in table if k not in GRID_FIRST and k != "speed_m_s"]
    return {k: table[k] for k in order + ["speed_m_s"]}


def column_of(key: str) -> str:
    """The result column that shows a swept key (:func:`archsim.experiments.jobs.flatten`)."""
    from archsim.experiments.jobs import PARAM_COLUMNS  # noqa: PLC0415 - the row's layout is the job's

    return {"processors": "arch_width", "unit_us": "unit_us"}.get(key, PARAM_COLUMNS.get(key, key))


def parse_values(text: str, dim: Param, where: str | None = None) -> list:
    """Values of one dimension from ``a:b``, ``a:b:step`` and comma lists (module docstring)."""
    if where is not None:
        dim = replace(dim, flag=where)
    fmt = f"{dim.allowed} as a:b[:step] or a comma list"
    if not isinstance(text, str) or not text.strip():
        raise ConfigError(dim.flag, text, fmt)
    values: list = []
    for item in text.split(","):
        item = item.strip()
        if dim.kind in ("choice", "str"):
            if dim.kind == "str":
                values.append(dim.check(item))
                continue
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


def _decimal(part: str, dim: Param, text: str) -> Decimal:
    try:
        value = Decimal(part.strip())
    except InvalidOperation:
        raise ConfigError(dim.flag, text, f"{dim.allowed} as a:b[:step] or a comma list") from None
    if not value.is_finite():
        raise ConfigError(dim.flag, text, dim.allowed)
    if dim.kind == "int" and value != value.to_integral_value():
        raise ConfigError(dim.flag, text, dim.allowed)
    return value


def _check_low(value: Decimal, dim: Param, text: str) -> None:
    if dim.high is not None and value > Decimal(str(dim.high)):
        raise ConfigError(dim.flag, text, dim.allowed)
    if dim.low is None:
        return
    low = Decimal(str(dim.low))
    if value < low or (dim.low_open and value == low):
        raise ConfigError(dim.flag, text, dim.allowed)


def parse_grid(texts: dict) -> dict[str, list]:
    """``{key: "spec"}`` or ``{key: (where, "spec")}`` -> ``{key: values}`` in grid order.

    ``where`` is the flag an error names (default: the key's own flag); a key
    that cannot be swept is an error.
    """
    dims = dimensions()
    texts = {key: v if isinstance(v, tuple) else (dims[key].flag if key in dims else f"--set {key}", v)
             for key, v in texts.items()}
    for key, (where, text) in texts.items():
        if key not in dims:
            registry.param(key)  # an unknown key: the error lists the keys
            raise ConfigError(where, text, "a single value (this parameter is not swept)")
    return {key: parse_values(texts[key][1], dims[key], texts[key][0]) for key in dims if key in texts}


def points(grid: dict[str, list]) -> list[dict]:
    """The grid's points, the product taken in grid order."""
    total = 1
    for values in grid.values():
        total *= len(values)
    if total > MAX_POINTS:
        raise ConfigError("sweep", f"{total} points", f"at most {MAX_POINTS} points")
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*(grid[n] for n in names))]


def sweep_jobs(grid: dict[str, list], base: LoopConfig = LoopConfig(), arch: str | None = None,
               samples: int = 100, overrides: dict | None = None) -> list[Job]:
    """One job per grid point: ``base`` with the point's values, its Timing from ``arch`` if given.

    Raises :class:`ConfigError` for a key that does not fit (``processors``
    without ``arch``, a ``timing.*`` key with it) or a value
    :func:`archsim.loop.run.simulate` would reject.  With ``arch``, the algorithm and arm are the
    file's unless ``overrides`` or the point give them (:meth:`ArchSpec.with_overrides`).
    """
    from archsim.experiments.jobs import ArchSpec, make_job  # noqa: PLC0415 - the loop's numerics: not for --help

    dims = dimensions()
    for key in ARCH_PARAMS:
        if key in grid and arch is None:
            raise ConfigError(dims[key].flag, ",".join(map(str, grid[key])), "a sweep with --arch CONFIG.toml")
    if arch is not None:
        for key in grid:
            if key.startswith("timing."):
                raise ConfigError(dims[key].flag, ",".join(map(str, grid[key])),
                                  "no value with --arch (the architecture's schedule fixes the timing)")
    jobs = []
    for point in points(grid):
        cfg = base.with_values({k: v for k, v in point.items() if k not in ARCH_PARAMS})
        spec = None
        if arch is not None:
            spec = ArchSpec(arch, point.get("processors"), point.get("unit_us"), samples).with_overrides(
                {**(overrides or {}), **point})
        jobs.append(make_job(cfg, spec))
    return jobs


def varied(grid: dict[str, list]) -> list[str]:
    """The keys with more than one value."""
    return [n for n in grid if len(grid[n]) > 1]
