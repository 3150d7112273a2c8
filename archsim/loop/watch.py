"""The compiled loop under watch: Ctrl-C stops it within a sample, and a long run reports its progress.

numba's compiled code never sees Python's signals: the interpreter only runs
its SIGINT handler between bytecodes of the main thread, so a run of minutes
(``--substep-s`` near its bound, 20,000 samples) could not be stopped, and an
interrupt that landed while numba's wrapper was calling back into Python came
out as a ``SystemError`` of numba's.  So a long run's kernel (compiled
``nogil``) runs in a worker thread, and the main thread waits for it in short
joins: there Ctrl-C is an ordinary ``KeyboardInterrupt``, which sets
``flags[0]``; the kernel checks that flag at the top of every sample and
returns (code ``INTERRUPTED``), and the interrupt is raised again once it has.
The kernel writes the sample it is at into ``flags[1]``, which the waiting
thread hands to ``progress``.

A short run (fewer than :data:`WATCHED_SUBSTEPS` RK4 steps: the default run has
732) is called directly, since a thread costs about what 10 of its samples do;
an interrupt there waits for the run's end, a few milliseconds.  The
arithmetic is the same either way (the flag is read, never written, by the
numerics): results are bit-identical to an unwatched call.
"""

from __future__ import annotations

import threading
from typing import Callable

import numpy as np

#: Runs of at least this many RK4 sub-steps (samples x sub-steps per sample, about 0.5 s) are watched.
WATCHED_SUBSTEPS = 50_000
#: Seconds between the waiting thread's looks at the run (its progress, a pending Ctrl-C).
POLL_S = 0.5


def new_flags() -> np.ndarray:
    """The kernel's ``Sim.flags``: no stop asked, at sample 0."""
    return np.zeros(2, dtype=np.int64)


def call(kernel: Callable, args: tuple, flags: np.ndarray, substeps: int,
         progress: Callable[[int], None] | None = None):
    """``kernel(*args)``, in a worker thread when the run is long (module docstring).

    Parameters
    ----------
    kernel : the compiled ``run_loop`` (nogil)
    args : its arguments, whose ``Sim`` holds ``flags``
    flags : (2,) int64 array, :func:`new_flags`
    substeps : the run's RK4 sub-steps in all (samples x per sample)
    progress : called with the sample the run is at, every :data:`POLL_S` while a watched run goes on

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C during a watched run, once its kernel has stopped.
    """
    if substeps < WATCHED_SUBSTEPS:
        return kernel(*args)
    out: list = []
    failed: list = []

    def work():
        try:
            out.append(kernel(*args))
        except BaseException as exc:  # re-raised in the caller's thread
            failed.append(exc)

    worker = threading.Thread(target=work, name="archsim-loop", daemon=True)
    worker.start()
    try:
        while True:
            worker.join(POLL_S)
            if not worker.is_alive():
                break
            if progress is not None:
                progress(int(flags[1]))
    except KeyboardInterrupt:
        flags[0] = 1  # the kernel returns at its next sample
        worker.join()
        raise
    if failed:
        raise failed[0]
    return out[0]
