"""Sweeps: a grid of values per parameter, expanded into one :class:`~archsim.runner.jobs.Job` per point.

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

import gc
import hashlib
import itertools
from dataclasses import fields, replace
from decimal import Decimal, InvalidOperation
from typing import TYPE_CHECKING

from archsim.errors import ConfigError
from archsim.loop import registry
from archsim.loop.config import LoopConfig
from archsim.contract import Param
from archsim.schema import MAX_PROCESSORS

if TYPE_CHECKING:  # the jobs module imports the loop's numerics (numba, Pinocchio): not for --help
    from archsim.runner.jobs import Job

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
        if dim.value_type in ("choice", "str"):
            if dim.value_type == "str":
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
            if len(parts) == 2 and dim.value_type == "float":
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
            values.append(int(p) if dim.value_type == "int" else float(p))
    return list(dict.fromkeys(values))


def _decimal(part: str, dim: Param, text: str) -> Decimal:
    try:
        value = Decimal(part.strip())
    except InvalidOperation:
        raise ConfigError(dim.flag, text, f"{dim.allowed} as a:b[:step] or a comma list") from None
    if not value.is_finite():
        raise ConfigError(dim.flag, text, dim.allowed)
    if dim.value_type == "int" and value != value.to_integral_value():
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
    _check_size(grid)
    names = list(grid)
    return [dict(zip(names, combo)) for combo in itertools.product(*(grid[n] for n in names))]


def sweep_jobs(grid: dict[str, list], base: LoopConfig = LoopConfig(), arch=None,
               samples: int = 100, overrides: dict | None = None) -> list[Job]:
    """One job per grid point: ``base`` with the point's values, its Timing from ``arch`` if given (a file's
    path or name, or an :class:`~archsim.runner.jobs.ArchSpec`, e.g. of a config given as its table).

    Raises :class:`ConfigError` for a key that does not fit (``processors``
    without ``arch``, a ``timing.*`` key with it) or a value
    :func:`archsim.loop.run.simulate` would reject.  With ``arch``, the algorithm and arm are the
    file's unless ``overrides`` or the point give them (:meth:`ArchSpec.with_overrides`).
    """
    from archsim.runner.jobs import make_job  # noqa: PLC0415 - the loop's numerics: not for --help

    dims = dimensions()
    for key in ARCH_PARAMS:
        if key in grid and arch is None:
            raise ConfigError(dims[key].flag, ",".join(map(str, grid[key])), "a sweep with --arch CONFIG.toml")
    if arch is not None:
        for key in grid:
            if key.startswith("timing."):
                raise ConfigError(dims[key].flag, ",".join(map(str, grid[key])),
                                  "no value with --arch (the architecture's schedule fixes the timing)")
    _check_size(grid)
    jobs = _variant_jobs(grid, base, arch, samples, overrides)
    if jobs is None:  # a value is rejected: made point by point, the first bad point raises, as it always did
        jobs = [make_job(*_point_config(point, base, arch, samples, overrides)) for point in points(grid)]
    return jobs


def _check_size(grid: dict[str, list]) -> None:
    total = 1
    for values in grid.values():
        total *= len(values)
    if total > MAX_POINTS:
        raise ConfigError("sweep", f"{total} points", f"at most {MAX_POINTS} points")


def _point_config(point: dict, base: LoopConfig, arch, samples: int, overrides: dict | None) -> tuple:
    """The loop config and architecture spec of one point, as :func:`archsim.runner.jobs.make_job` takes them."""
    from archsim.runner.jobs import ArchSpec  # noqa: PLC0415 - the loop's numerics: not for --help

    cfg = base.with_values({k: v for k, v in point.items() if k not in ARCH_PARAMS})
    spec = None
    if arch is not None:
        spec = replace(arch if isinstance(arch, ArchSpec) else ArchSpec(arch), processors=point.get("processors"),
                       unit_us=point.get("unit_us"), samples=samples).with_overrides({**(overrides or {}), **point})
    return cfg, spec


def _variant_jobs(grid: dict[str, list], base: LoopConfig, arch, samples: int,
                  overrides: dict | None) -> list[Job] | None:
    """:func:`sweep_jobs`' jobs, one ``make_job`` per distinct algorithm, its options and architecture,
    every other point a :class:`JobVariants` variant of it; None if a value is rejected.

    A key that changes the loop's field as itself (the seed, the speed, the payload, ...) is a *plain*
    dimension: each of its values is checked once and its piece of the key's JSON made once.  The
    ``timing.*`` keys make one Timing (checked as it is built) per distinct combination.  Every other
    key (the algorithm, its options, the architecture's) is *whole*: each distinct combination of them
    is made by :func:`make_job` (validated in full), and each point of it is a variant, checked
    against that job.  The result is the jobs :func:`make_job` gives point by point (~0.15 ms a job),
    in grid order, at ~6-8 us a job.
    """
    names = list(grid)
    whole, timing, plain, attrs = [], [], [], []
    collecting = gc.isenabled()
    try:
        for i, name in enumerate(names):
            p = None if name in ARCH_PARAMS else registry.param(name)
            # With an architecture the noise is whole too: it decides whether the law's guard is scheduled.
            guarding = arch is not None and p is not None and p.attr == "noise_rad"
            if p is None or p.attr is None or p.attr in JobVariants.FIXED or guarding:
                whole.append(i)
            elif p.attr.startswith("timing."):
                timing.append(i)
            else:
                plain.append(i)
                attrs.append(p.attr)
        # Per plain dimension, per value: (value, its piece of the key's text), the value checked once.
        plain_values = [[(registry.param(names[i]).check(v), JobVariants.piece(attr, v)) for v in grid[names[i]]]
                        for i, attr in zip(plain, attrs)]
        open_fields = tuple(attrs) + (("timing",) if timing else ())
        groups: dict[tuple, JobVariants] = {}
        timings: dict[tuple, tuple] = {}
        jobs = []
        gc.disable()  # 10^5 jobs, no cycles among them: the collector's passes over them took ~40 % of the time
        for idx in itertools.product(*(range(len(grid[n])) for n in names)):
            values, pieces = {}, {}
            for i, attr, column in zip(plain, attrs, plain_values):
                values[attr], pieces[attr] = column[idx[i]]
            if timing:
                at = tuple(idx[i] for i in timing)
                if at not in timings:
                    t = base.with_values({names[i]: grid[names[i]][idx[i]] for i in timing}).timing
                    timings[at] = (t, JobVariants.piece("timing", t))
                values["timing"], pieces["timing"] = timings[at]
            group = tuple(idx[i] for i in whole)
            variants = groups.get(group)
            if variants is None:
                point = {n: grid[n][k] for n, k in zip(names, idx)}
                variants = groups[group] = JobVariants(*_point_config(point, base, arch, samples, overrides),
                                                     open_fields)
                if variants.variant(values, pieces) != variants.job:
                    return None  # not a variant after all (cannot happen by JobVariants' contract): point by point
                jobs.append(variants.job)
                continue
            jobs.append(variants.variant(values, pieces))
    except ConfigError:
        return None
    finally:
        if collecting:
            gc.enable()
    return jobs


def varied(grid: dict[str, list]) -> list[str]:
    """The keys with more than one value."""
    return [n for n in grid if len(grid[n]) > 1]


class JobVariants:
    """Jobs that differ from one :func:`~archsim.runner.jobs.make_job` gives only in plain fields of
    the loop (the seed, the speed, the payload, the Timing, ...), made at a few us each.

    ``make_job`` costs ~0.15 ms a job (the deep copies of ``to_dict``, the
    check of every parameter, the robot's file read and hashed for the key's
    digests), almost all of it the same for every point of a sweep.  Here the
    job is made once; its key's canonical JSON
    (:func:`archsim.runner.store.key_of`) is cut into one piece per field
    of the loop, and a variant replaces the pieces of its fields (:meth:`piece`,
    made once per distinct value by the caller) and hashes the joined text:
    the same text, so the same key, as ``make_job`` gives
    (tests/test_jobs_fast.py compares them; :func:`_variant_jobs` checks one
    variant per instance against ``make_job``).

    A variant is not checked: the caller checks each value once (``Param.check``;
    a Timing checks itself when built).  Only fields that enter ``to_dict`` as
    themselves can vary (``timing`` as its own ``to_dict``); the algorithm,
    its options, the arm and the move (which ``to_dict`` resolves, and whose
    files' digests the key holds) cannot.

    This lives in the sweep module, not in jobs.py: jobs.py is in the code's
    fingerprint (:mod:`archsim.runner.codehash`), and editing it would
    change every key of every store.
    """

    #: Fields a variant may not change: to_dict resolves them, or the key's file digests follow them.
    FIXED = frozenset({"robot", "trajectory", "controller", "identifier", "lag_mode", "options"})
    #: LoopConfig's fields.
    FIELDS = frozenset(f.name for f in fields(LoopConfig))

    def __init__(self, loop: LoopConfig, arch, open_fields: tuple[str, ...]):
        from archsim.runner.codehash import code_sha256  # noqa: PLC0415 - the loop's numerics: not for --help
        from archsim.runner.jobs import input_files, make_job, resolve_arch  # noqa: PLC0415
        from archsim.runner.store import canonical_json  # noqa: PLC0415

        if not self.FIELDS.issuperset(open_fields) or self.FIXED.intersection(open_fields):
            raise ValueError(f"not fields a variant can change: {sorted(set(open_fields) - (self.FIELDS - self.FIXED))}")
        self.job = make_job(loop, arch)
        key_arch = None if arch is None else resolve_arch(arch).key_part
        d = {**self.job.loop.to_dict(), **input_files(self.job.loop)}  # make_job's key_of(...) argument
        names = sorted(d)
        self._pieces = [canonical_json(name) + ":" + canonical_json(d[name]) for name in names]
        self._slot = {name: names.index(name) for name in open_fields}
        # canonical_json({"loop": d, "arch": key_arch, "code": code}), its keys sorted: arch, code, loop.
        self._head = '{"arch":' + canonical_json(key_arch) + ',"code":' + canonical_json(code_sha256()) + ',"loop":{'

    @staticmethod
    def piece(name: str, value) -> str:
        """The text of the loop's field ``name`` = ``value`` in the key's canonical JSON."""
        from archsim.runner.store import canonical_json  # noqa: PLC0415

        return canonical_json(name) + ":" + canonical_json(value.to_dict() if name == "timing" else value)

    def variant(self, values: dict, pieces: dict) -> Job:
        """The job with the loop's fields ``values`` (field -> value), ``pieces`` their texts (:meth:`piece`)."""
        texts = self._pieces.copy()
        for name, text in pieces.items():
            texts[self._slot[name]] = text
        key = hashlib.sha256((self._head + ",".join(texts) + "}}").encode()).hexdigest()
        # The config replace(loop, **values) gives, without dataclasses.replace's __init__ (~10 us a job).
        loop = object.__new__(LoopConfig)
        loop.__dict__.update(self.job.loop.__dict__)
        loop.__dict__.update(values)
        return type(self.job)(loop=loop, key=key, arch_columns=dict(self.job.arch_columns))
