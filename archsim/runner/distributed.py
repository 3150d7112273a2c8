"""Running many independent simulations: serially here, or on Dask (dask.distributed).

:func:`run_jobs` is the one entry point (sweeps, ``archsim compare``, the
thesis reproduction): it skips the jobs whose key the store already holds,
runs the rest in batches, writes each finished batch as one store part at once
(so an interrupted run loses at most the batches in flight), and returns the
table of all requested jobs in the order given.

Results do not depend on the number of workers: a job is a pure function of
its config (seed included), the batch it lands in does not enter its row, and
the table is put in job order at the end.  Only ``wall_s`` differs.

Executors (:class:`Executor`):

- ``workers=0``: in this process, no Dask (tests, tiny runs);
- ``workers=None``/``N``: a ``LocalCluster`` of one single-threaded worker
  process per core (or N);
- ``scheduler="tcp://HOST:PORT"``: an existing cluster (``dask scheduler`` +
  ``dask worker tcp://HOST:PORT``; docs/sweeps.md).  The workers need the same
  archsim installed; the store is written by this process only.
"""

from __future__ import annotations

import itertools
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import CancelledError
from dataclasses import dataclass

import pandas as pd
import pyarrow as pa

from archsim.runner.codehash import code_sha256
from archsim.runner.compaction import compact, tidy
from archsim.errors import ConfigError
from archsim.runner.jobs import ArchSpec, Job, check_lags, make_job, run_batch
from archsim.loop.run import LoopConfig
from archsim.runner.store import ResultStore
from archsim.runner.rows import frame, table_of_rows

#: Largest batch (one Parquet part): at ~6-9 ms a simulation, 2-3 s of work, against the ~20-30 ms a
#: batch costs Dask and the part's write, so scheduling stays ~1 % of the run (docs/sweeps.md, Throughput).
MAX_BATCH = 256


@dataclass(frozen=True)
class Executor:
    """Where the simulations run (module docstring).

    Attributes
    ----------
    workers : int, optional
        0 = in this process; N = a local cluster of N worker processes;
        None = one per core (``os.cpu_count()``).  Ignored with ``scheduler``.
    scheduler : str, optional
        Address of an existing Dask scheduler, ``tcp://HOST:PORT``.
    batch_size : int, optional
        Simulations per batch (= per part); None chooses about four batches per
        worker, at most :data:`MAX_BATCH`.
    progress : bool
        Show done / total and the rate on stderr.
    """

    workers: int | None = None
    scheduler: str | None = None
    batch_size: int | None = None
    progress: bool = True

    def __post_init__(self):
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 0):
            raise ConfigError("--workers", self.workers, "an integer >= 0 (0 = no Dask, in this process)")
        if self.batch_size is not None and (isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int)
                                            or self.batch_size < 1):
            raise ConfigError("--batch", self.batch_size, "an integer >= 1")
        if self.scheduler is not None and not (isinstance(self.scheduler, str) and "://" in self.scheduler):
            raise ConfigError("--scheduler", self.scheduler, "an address like tcp://HOST:PORT")

    @property
    def serial(self) -> bool:
        return self.scheduler is None and self.workers == 0

    def n_workers(self) -> int:
        return self.workers if self.workers else (os.cpu_count() or 1)


class Progress:
    """``sweep: 12/40 done (30%), 3.1 sim/s, eta 9 s`` on one line of stderr.

    On a terminal the line is redrawn in place; otherwise a line is printed at
    most every 10 s and at the end, so logs stay short.
    """

    def __init__(self, total: int, label: str = "simulations", stream=None, enabled: bool = True):
        self.total = total
        self.done = 0
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled and total > 0
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self._last = -math.inf

    def line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.nan
        pct = 100.0 * self.done / self.total if self.total else 100.0
        eta_s = f", eta {eta:.0f} s" if self.done < self.total and math.isfinite(eta) else f", {elapsed:.1f} s"
        return f"{self.label}: {self.done}/{self.total} done ({pct:.0f}%), {rate:.2f} sim/s{eta_s}"

    def stop(self) -> None:
        """End a redrawn line early (Ctrl-C), so what follows starts on a line of its own."""
        if self.enabled and self.tty and 0 < self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()

    def update(self, n: int) -> None:
        self.done += n
        if not self.enabled:
            return
        now = time.perf_counter()
        final = self.done >= self.total
        if self.tty:
            self.stream.write("\r" + self.line() + ("\n" if final else ""))
            self.stream.flush()
        elif final or now - self._last >= 10.0:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last = now


def batches(jobs: Sequence[Job], size: int) -> list[list[Job]]:
    return [list(jobs[i:i + size]) for i in range(0, len(jobs), size)]


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`run_jobs`: its one line says what is saved and how to resume."""


class ClusterLost(ConfigError):
    """The Dask scheduler went away mid-run: one line, what is saved and how to resume."""

    def __init__(self, address: str, saved: str):
        Exception.__init__(self, f"lost the Dask scheduler {address} mid-run ({saved}); start it again (or drop "
                                 f"--scheduler) and re-run the same command to resume")
        self.key, self.value, self.allowed, self.where = "--scheduler", address, "a scheduler that stays up", None


def run_jobs(jobs: Sequence[Job], store: ResultStore | str | os.PathLike, executor: Executor = Executor(),
             label: str = "simulations") -> pd.DataFrame:
    """Run what the store lacks of ``jobs`` and return the rows of all of them, in job order.

    Parameters
    ----------
    jobs : sequence of Job
        From :func:`archsim.runner.jobs.make_job` (or :func:`jobs_for`).
    store : ResultStore or path
        Where finished rows go (one part per batch) and are looked up by key.
    executor : Executor
        Serial, local cluster or an existing scheduler.
    label : str
        Name on the progress line.

    Returns
    -------
    pandas.DataFrame
        One row per job (a job listed twice appears twice), the job's labels
        first, then the stored columns (archsim.runner.store.COLUMNS).  ``attrs``
        holds ``computed`` and ``reused`` (distinct simulations run now / found
        in the store), ``recomputed`` (of the computed, those the store listed
        but could not give back) and ``store_report`` (one line per file of
        the store skipped or removed, and what was recomputed).

    Raises
    ------
    Interrupted
        On Ctrl-C: every finished batch is stored; the message says how many runs.
    ClusterLost
        When the scheduler of ``executor.scheduler`` goes away mid-run.
    """
    # With the current fingerprint the store reports (and leaves out) rows of other simulation code.
    path = store.path if isinstance(store, ResultStore) else store
    store = ResultStore(path, code=code_sha256())
    jobs = list(jobs)
    check_lags(jobs)
    report = tidy(store)  # .tmp- files of killed writers on this host, parts a killed compaction replaced
    index = store.index()  # every key of the store, read once
    have = index.key_set()
    wanted = {j.key for j in jobs}
    todo: dict[str, Job] = {}
    for job in jobs:
        if job.key not in have and job.key not in todo:
            todo[job.key] = job
    missing = list(todo.values())
    done: list[pa.Table] = []  # the rows computed now, as written: the table is built from them, not re-read
    try:
        _run(missing, store, executor, label, done)
        stored = store.read(wanted & have, index=index)
        # A part can list a key yet fail to give its row (a column that does not
        # read back): run those again rather than fail at the end.
        got = set(stored["key"])
        lost = list({j.key: j for j in jobs if j.key in have and j.key not in got}.values())
        report += store.last_report.lines()
        _run(lost, store, executor, label, done)
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted: {_saved(store, wanted)} of {len(wanted)} runs saved in {store.path}; "
                          "re-run the same command to resume") from None
    except _Lost as exc:
        raise ClusterLost(exc.args[0], f"{_saved(store, wanted)} of {len(wanted)} runs saved in {store.path}") from None
    if not done:
        rows = stored
    else:
        rows = frame(done) if stored.empty else pd.concat([stored, frame(done)], ignore_index=True)
    rows = rows.drop_duplicates(subset="key", keep="first")
    table = _in_job_order(jobs, rows, store)
    if lost:
        report.append(f"recomputed {len(lost)} simulations whose stored rows could not be read back")
    if missing or lost:
        report += compact(store)  # many small parts (small batches, many sweeps): merge them
    table.attrs.update(computed=len(missing) + len(lost), reused=len(wanted) - len(missing) - len(lost),
                       recomputed=len(lost), store_report=report)
    return table


def _saved(store: ResultStore, wanted: set[str]) -> int:
    """How many of ``wanted`` the store holds now (what a run stopped early leaves): the store, not our count,
    so a part renamed just before the interrupt counts."""
    return len(wanted & store.index().key_set())


def batch_size(n: int, executor: Executor) -> int:
    """Simulations per batch: ``--batch``, else about four batches per worker, at most :data:`MAX_BATCH`."""
    n_workers = 1 if executor.serial else executor.n_workers()
    return executor.batch_size or max(1, min(MAX_BATCH, math.ceil(n / (4 * n_workers))))


def _run(missing: list[Job], store: ResultStore, executor: Executor, label: str, done: list) -> None:
    """Run ``missing`` in batches, one store part per finished batch; each batch's table appended to ``done``."""
    if not missing:
        return
    size = batch_size(len(missing), executor)
    progress = Progress(len(missing), label, enabled=executor.progress)
    try:
        if executor.serial:
            for batch in batches(missing, size):
                table = _checked(table_of_batch(batch))
                store.write_part(table)
                done.append(table)
                progress.update(len(batch))
        else:
            _run_dask(batches(missing, size), store, executor, progress, done)
    except KeyboardInterrupt:
        progress.stop()
        raise


def table_of(jobs: Sequence[Job], store: ResultStore) -> pd.DataFrame:
    """The stored rows of ``jobs``, in job order, with each job's labels prepended."""
    return _in_job_order(jobs, store.read({j.key for j in jobs}), store)


def _in_job_order(jobs: Sequence[Job], rows: pd.DataFrame, store: ResultStore) -> pd.DataFrame:
    keys = [j.key for j in jobs]
    at = pd.Index(rows["key"]).get_indexer(keys)  # rows holds each key once
    if (at < 0).any():
        absent = [k for k, i in zip(keys, at) if i < 0]
        raise RuntimeError(f"{len(absent)} rows missing from {store.path} after the run (first key {absent[0][:12]})")
    out = rows.iloc[at].reset_index(drop=True)
    label_names = list(dict.fromkeys(name for j in jobs for name in j.labels))
    for pos, name in enumerate(label_names):
        out.insert(pos, name, [j.labels.get(name) for j in jobs])
    return out


def table_of_batch(jobs: list[Job]) -> pa.Table:
    """What a worker runs: the rows of a batch, in order, as the Arrow table of one store part.

    Built in the worker, so the submitting process only writes it (and an
    Arrow table travels faster than the rows as dicts).
    """
    return table_of_rows(run_batch(jobs))


def _checked(table: pa.Table) -> pa.Table:
    """Refuse rows computed by other simulation code than this process's (a stale remote worker)."""
    mine = code_sha256()
    for code in set(table.column("code_sha256").to_pylist()):
        if code != mine:
            raise OtherCode(str(code), mine)
    return table


class OtherCode(ConfigError):
    """A worker computed rows with other simulation code than this process's: one line, no row kept."""

    def __init__(self, theirs: str, mine: str):
        Exception.__init__(self, f"a worker runs other archsim code (fingerprint {theirs[:12]}, here {mine[:12]}): "
                                 "install the same archsim on the workers (docs/sweeps.md)")
        self.key, self.value, self.allowed, self.where = "--scheduler", theirs, "workers running this archsim", None


class _Lost(Exception):
    """The scheduler is gone (args: its address)."""


#: Batches in flight per worker: enough that none idles while the submitting process writes a part.
IN_FLIGHT = 3


def connect(executor: Executor, warm: Job | None = None):
    """``(client, cluster)``: a client of ``executor.scheduler``, or of a local cluster this starts
    (``cluster``, else None); close both with :func:`disconnect`.

    The local worker processes start with SIGINT ignored (and keep it so: Python and asyncio install their
    handlers only over the default one), so Ctrl-C reaches this process alone, which stops them quietly.
    They are forked from this process, warmed first by running ``warm`` (imports, compiled kernels, its
    trajectory): a spawned worker re-imports everything and loads the kernels itself, which took 3-20 s
    per worker here (docs/sweeps.md, Throughput).
    """
    import dask
    from dask.distributed import Client, LocalCluster

    if executor.scheduler:
        try:
            return Client(executor.scheduler, timeout="10s"), None
        except OSError as exc:
            raise ConfigError("--scheduler", executor.scheduler, f"a reachable Dask scheduler ({exc})") from None
    if warm is not None:
        _warm(warm)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
    try:
        with dask.config.set({"distributed.worker.multiprocessing-method": START_METHOD}):
            cluster = LocalCluster(n_workers=executor.n_workers(), threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def _run_dask(work: list[list[Job]], store: ResultStore, executor: Executor, progress: Progress, done: list) -> None:
    from dask.distributed import as_completed
    from distributed.comm.core import CommClosedError

    client, cluster = connect(executor, warm=work[0][0])
    futures: list = []
    # The client's own log lines (a reconnect that fails when the scheduler is gone, with its traceback)
    # say nothing the one line of ClusterLost does not, nor a callback that fails when Ctrl-C interrupts a
    # call into the client (tornado.application); task errors still reach us through fut.result().
    quiet = _Quiet("distributed.client", "distributed.comm", "distributed.batched", "tornado.application")
    try:
        slots = IN_FLIGHT * max(1, sum(client.nthreads().values()) if executor.scheduler else executor.n_workers())
        queue = iter(work)
        batch_of: dict = {}
        retries: dict = {}

        def submit(batch):
            fut = client.submit(table_of_batch, batch, pure=False)
            batch_of[fut.key] = batch
            futures.append(fut)
            return fut

        pending = as_completed([submit(b) for b in itertools.islice(queue, slots)])
        for fut in pending:
            try:
                table = fut.result()
            except (CommClosedError, OSError, CancelledError, TimeoutError) as exc:
                if fut.status == "error":
                    raise  # the task itself raised (a file missing on that worker...): not a connection to retry
                if executor.scheduler and not _reachable(executor.scheduler):
                    raise _Lost(executor.scheduler) from exc
                # The connection to one worker broke while its result came back: run the batch again, at most
                # three times (counted per batch: each resubmission is a new future with a new key).
                batch = batch_of.pop(fut.key)
                n = retries[id(batch)] = retries.get(id(batch), 0) + 1
                if n > 3:
                    raise
                pending.add(submit(batch))
                continue
            batch_of.pop(fut.key, None)
            table = _checked(table)
            store.write_part(table)
            done.append(table)
            progress.update(table.num_rows)
            fut.release()
            nxt = next(queue, None)
            if nxt is not None:
                pending.add(submit(nxt))
    except BaseException:
        _quiet_dask()
        try:
            client.cancel(futures)
        except Exception:  # noqa: BLE001 - the scheduler may be gone already
            pass
        raise
    finally:
        disconnect(client, cluster)
        quiet.restore()


class _Quiet:
    """Loggers silenced until :meth:`restore`."""

    def __init__(self, *names: str):
        self.levels = {name: logging.getLogger(name).level for name in names}
        for name in names:
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)

    def restore(self) -> None:
        for name, level in self.levels.items():
            logging.getLogger(name).setLevel(level)


#: How local worker processes start: forked from the warm submitting process where the OS can fork.
START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"


def _warm(job: Job) -> None:
    """Load what a simulation needs (imports, compiled kernels, trajectory) into this process: one run, discarded."""
    run_batch([job])


def _reachable(address: str) -> bool:
    """Whether a TCP connection to the scheduler at ``tcp://HOST:PORT`` opens (within 2 s)."""
    import socket  # noqa: PLC0415

    host, _, port = address.split("://", 1)[-1].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=2):
            return True
    except (OSError, ValueError):
        return False


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _quiet_dask() -> None:
    """No Dask log lines or tracebacks while a run stops early (Ctrl-C, a lost scheduler): the caller says why."""
    for name in ("distributed", "tornado", "asyncio"):
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def disconnect(client, cluster) -> None:
    try:
        client.close(timeout=5)
    except Exception:  # noqa: BLE001 - closing a client whose scheduler died
        pass
    if cluster is not None:
        try:
            cluster.close(timeout=10)
        except Exception:  # noqa: BLE001
            pass


def jobs_for(configs: Sequence[LoopConfig], arch: ArchSpec | Sequence[ArchSpec | None] | None = None,
             labels: Sequence[dict] | None = None) -> list[Job]:
    """Jobs for a list of configs: one architecture for all, one per config, or none.

    Each config is explicit: its algorithm and arm are mapped onto the architecture
    (:meth:`ArchSpec.with_overrides`), not replaced by the file's.
    """
    n = len(configs)
    archs = list(arch) if isinstance(arch, (list, tuple)) else [arch] * n
    labs = list(labels) if labels is not None else [{}] * n
    if len(archs) != n or len(labs) != n:
        raise ValueError("arch and labels need one entry per config")
    return [make_job(c, None if a is None else a.with_overrides(explicit_values(c)), lab)
            for c, a, lab in zip(configs, archs, labs)]


def explicit_values(cfg: LoopConfig) -> dict:
    """A config's algorithm and arm as the loop parameters :meth:`ArchSpec.with_overrides` takes."""
    values = {"controller": cfg.controller, "robot": cfg.robot, "trajectory": cfg.trajectory}
    if cfg.resolved_lag_mode() is not None:
        values.update({"identifier": cfg.identifier, "identifier.lag_mode": cfg.resolved_lag_mode()})
    if cfg.velocity_estimator != "difference":
        values["sensor.velocity_estimator"] = cfg.velocity_estimator
    return values


def run_configs(configs: Sequence[LoopConfig], store: ResultStore | str | os.PathLike, executor: Executor = Executor(),
                arch: ArchSpec | Sequence[ArchSpec | None] | None = None, labels: Sequence[dict] | None = None,
                label: str = "simulations") -> pd.DataFrame:
    """``run_jobs(jobs_for(configs, arch, labels), store, executor)``: the call for ``archsim reproduce``."""
    return run_jobs(jobs_for(configs, arch, labels), store, executor, label)
