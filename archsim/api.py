"""archsim from Python: what the commands do, as functions whose results are objects (docs/python.md).

``import archsim`` gives these names (:data:`__all__`), loaded when first used, so that ``archsim --help``
still imports neither numba nor Pinocchio.  Loop parameters are given as keywords, by their dotted key's
last part, their :class:`~archsim.loop.config.LoopConfig` field or their flag with ``_`` for ``-``
(``noise_rad=1e-4``, ``lag_samples=3``, ``lag=3``, ``law_guard_factor=0``, ``q_factor=10``), or whole as
``values={"plant.noise_rad": 1e-4}``; bad input raises :class:`~archsim.errors.ConfigError` naming the key.

Each result keeps what it was made from and gives a table with ``to_pandas()``, the table the command
line's output holds (the same column names), and ``plot(path)`` where the command draws one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from archsim.errors import ConfigError

if TYPE_CHECKING:  # annotations only: the heavy modules load when a function runs
    import pandas as pd

    from archsim.loop.config import LoopConfig

__all__ = ["config", "simulate", "schedule", "compare", "sweep", "recommend", "reproduce", "register",
           "Run", "Schedule", "Table", "Recommendation"]

#: Where results are stored when no ``store`` is given: the command line's default.
DEFAULT_STORE = "results/store"


def _key(name: str) -> str:
    """The dotted parameter key a keyword names (module docstring); a ConfigError if none or several."""
    from archsim.loop import registry

    table = registry.params()
    if name in table:
        return name
    flag = "--" + name.replace("_", "-")
    # In order: the LoopConfig field, the flag, the key's last part; the first that names one key wins.
    for matches in (lambda k, p: p.attr in (name, "timing." + name),
                    lambda k, p: flag in (p.flag,) + tuple(p.aliases),
                    lambda k, p: k.rsplit(".", 1)[-1] == name):
        found = sorted(k for k, p in table.items() if matches(k, p))
        if len(found) == 1:
            return found[0]
        if found:
            raise ConfigError(name, name, "one of " + ", ".join(found) + " (as values={key: value})")
    raise ConfigError(name, name, "a loop parameter: its key, its LoopConfig field or its flag (archsim params)")


def config(values: dict | None = None, **keywords) -> "LoopConfig":
    """A validated :class:`~archsim.loop.config.LoopConfig`: the table's defaults with ``values`` (dotted keys)
    and the keywords (module docstring) set."""
    from archsim.loop.config import LoopConfig

    given = dict(values or {})
    given.update({_key(k): v for k, v in keywords.items()})
    cfg = LoopConfig().with_values(given)
    cfg.validate()
    return cfg


@dataclass
class Run:
    """One closed loop: ``result`` (:class:`~archsim.loop.run.RunResult`: q, tau, Theta over time), ``summary``
    (what ``archsim run --json`` prints) and the job it ran (its config, key and architecture columns)."""

    job: object
    result: object = None
    summary: dict = field(default_factory=dict)

    @property
    def config(self) -> "LoopConfig":
        return self.job.loop

    def to_pandas(self) -> "pd.DataFrame":
        """The run's row as :func:`sweep` and :func:`compare` return it (one row, the tables' column names;
        ``archsim.report.tables.flat`` of it is what the command line's CSV and Parquet hold)."""
        import pandas as pd

        from archsim.runner.jobs import flatten, unsimulated_row
        from archsim.runner.rows import normalize

        row = flatten(self.summary, self.job) if self.result is not None else unsimulated_row(self.job)
        return normalize(pd.DataFrame([row]))

    def plot(self, path: str | Path) -> Path:
        """The per-joint tracking error over time (``archsim run --plot``, like thesis Fig. 4.1)."""
        from archsim.report.plots import plot_tracking_error

        if self.result is None:
            raise ConfigError("plot", str(path), "a simulated run (this machine cannot keep up: nothing was run)")
        plot_tracking_error(self.result, str(path))
        return Path(path)


def simulate(cfg: "LoopConfig | None" = None, *, arch: str | None = None, samples: int = 100,
             record_theta: bool = False, values: dict | None = None, **keywords) -> Run:
    """Run one closed loop (``archsim run``): ``cfg`` (or the defaults) with the parameters given set; with
    ``arch``, the Timing of that architecture's schedule (``samples`` samples) of the algorithm it names."""
    from archsim.runner.jobs import ArchSpec, make_job
    from archsim.loop.run import simulate as run_loop

    given = dict(values or {})
    given.update({_key(k): v for k, v in keywords.items()})
    base = (cfg if cfg is not None else config()).with_values(given)
    job = make_job(base, None if arch is None else ArchSpec(str(arch), samples=samples).with_overrides(given))
    if not job.keeps_up:
        return Run(job)
    result = run_loop(job.loop, record_theta=record_theta)
    return Run(job, result, result.summary())


@dataclass
class Schedule:
    """An architecture's schedule (``archsim schedule``): ``result`` (:class:`~archsim.des.result.ScheduleResult`)
    and the ``timing`` it hands the loop."""

    result: object

    @property
    def timing(self):
        return self.result.timing()

    def to_pandas(self) -> "pd.DataFrame":
        """Every job of every stage: sample, release, start, finish (the schedule's ``jobs`` table)."""
        return self.result.jobs

    def plot(self, path: str | Path) -> Path:
        """The Gantt chart (``archsim schedule --gantt``)."""
        from archsim.report.gantt import plot_gantt

        return plot_gantt(self.result, path)


def schedule(arch: str, *, samples: int | None = None, unit_us: float | None = None) -> Schedule:
    """Schedule an architecture file (or a shipped name) with the DES."""
    from archsim.arch import schedule as run_schedule

    return Schedule(run_schedule(str(arch), samples, unit_us))


@dataclass
class Table:
    """The rows of several runs (``compare``, ``sweep``), as the command's table holds them."""

    df: "pd.DataFrame"
    series: str = "lag_samples"          # what the command's plots draw one series of
    plotted: "pd.DataFrame | None" = None  # the rows as the command's plots take them (None: ``df``)

    def to_pandas(self) -> "pd.DataFrame":
        return self.df

    def plot(self, out_dir: str | Path) -> list[str]:
        """The command's plots into ``out_dir`` (error against speed, verdicts, and with architectures
        processors and Pareto); returns the files written."""
        from archsim.report.sweep_plots import plot_all

        Path(out_dir).mkdir(parents=True, exist_ok=True)
        return plot_all(self.df if self.plotted is None else self.plotted, str(out_dir), self.series)[0]


def _executor(workers: int | None, scheduler: str | None = None):
    from archsim.runner.distributed import Executor

    return Executor(workers=workers, scheduler=scheduler, progress=False)


def compare(archs, speeds=(1.25, 1.5, 2.5, 3.5, 4.25), *, store: str | Path = DEFAULT_STORE, workers: int | None = 0,
            scheduler: str | None = None, samples: int = 100, values: dict | None = None, **keywords) -> Table:
    """Every architecture at every speed (``archsim compare``); ``workers`` 0 runs in this process, None one
    Dask worker per core."""
    from archsim.report.comparison import with_algorithm_labels
    from archsim.experiments.compare import compare as run_compare

    given = dict(values or {})
    given.update({_key(k): v for k, v in keywords.items()})
    base = config(given)
    names = [str(a) for a in ([archs] if isinstance(archs, (str, Path)) else archs)]
    df = run_compare(names, str(store), tuple(float(s) for s in speeds), base, _executor(workers, scheduler),
                     samples, given)
    return Table(df, "config", with_algorithm_labels(df))


def sweep(grid: dict, *, arch: str | None = None, store: str | Path = DEFAULT_STORE, workers: int | None = 0,
          scheduler: str | None = None, samples: int = 100, values: dict | None = None, **keywords) -> Table:
    """A grid of closed loops (``archsim sweep``): ``grid`` maps parameters (named as keywords are) to lists."""
    from archsim.commands.sweep import series_of
    from archsim.runner.distributed import run_jobs
    from archsim.experiments.sweep import sweep_jobs

    given = dict(values or {})
    given.update({_key(k): v for k, v in keywords.items()})
    base = config(given)
    full = {(k if k in ("processors", "unit_us") else _key(k)): list(v) for k, v in grid.items()}
    jobs = sweep_jobs(full, base, None if arch is None else str(arch), samples, given)
    df = run_jobs(jobs, str(store), _executor(workers, scheduler), label="sweep")
    return Table(df, series_of(full, df, arch is not None))


@dataclass
class Recommendation:
    """What ``archsim recommend`` found: ``choices``, one per speed (``found``: whether a machine meets the
    requirement; ``best``: the cheapest that does, else the best found; ``next_cheaper``, ``pareto``), and
    every candidate's row at every speed (``to_pandas()``)."""

    search: object

    @property
    def choices(self) -> list[dict]:
        return self.search.choices

    def to_pandas(self) -> "pd.DataFrame":
        return self.search.table


def recommend(speeds, *, space: str = "default", store: str | Path = DEFAULT_STORE, workers: int | None = 0,
              scheduler: str | None = None, requirement_rad: float | None = None, values: dict | None = None,
              **keywords) -> Recommendation:
    """The cheapest machine of ``space`` that meets the requirement at each speed (``archsim recommend``)."""
    from archsim.experiments.recommend import search
    from archsim.experiments.space import candidates, load_space
    from archsim.runner.store import ResultStore
    from archsim.loop.metrics import THRESHOLDS

    given = dict(values or {})
    given.update({_key(k): v for k, v in keywords.items()})
    base = config(given)
    cands = candidates(load_space(space), base.robot, given.get("trajectory"))
    req = THRESHOLDS.tracks_rad if requirement_rad is None else float(requirement_rad)
    return Recommendation(search(cands, [float(s) for s in speeds], base, ResultStore(str(store)),
                                 _executor(workers, scheduler), requirement_rad=req))


def reproduce(out_dir: str | Path, *, store: str | Path | None = None, workers: int | None = 0,
              scheduler: str | None = None, robot: str = "puma600", target: str = "thesis") -> dict:
    """``archsim reproduce TARGET``: writes its files into ``out_dir`` and returns its JSON document
    (``claims``: one entry per claim).  ``target`` "thesis": claims T1-T13, per identifier and setting;
    "chapter3": claims T14-T18 and the algorithm x architecture trade-off (``tradeoff``), docs/chapter3.md."""
    from archsim.loop.config import LoopConfig

    if target == "chapter3":
        from archsim.experiments.chapter3 import run_chapter3

        return run_chapter3(out_dir, _executor(workers, scheduler), store, base=LoopConfig(robot=robot))
    if target != "thesis":
        raise ConfigError("target", target, "'thesis' or 'chapter3'")
    from archsim.experiments.reproduce import run_thesis

    return run_thesis(out_dir, _executor(workers, scheduler), store, base=LoopConfig(lag_mode="literal", robot=robot))


def register(plugin) -> None:
    """Register an identifier or a controller (:class:`~archsim.contract.Identifier` / ``Controller``) in
    this process: its name then works wherever a shipped one does (docs/algorithms.md, "Adding ...")."""
    from archsim.loop import registry
    from archsim.contract import Controller, Identifier

    if isinstance(plugin, Identifier):
        registry.register_identifier(plugin)
    elif isinstance(plugin, Controller):
        registry.register_controller(plugin)
    else:
        raise ConfigError("plugin", type(plugin).__name__, "an archsim.contract.Identifier or Controller")
