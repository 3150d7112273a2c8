"""Ctrl-C inside the compiled loop of a long ``archsim run``: one line, exit 130, no numba SystemError.

The kernel of a long run runs in a worker thread and stops at the next sample once the main thread,
woken by the signal, sets its flag (archsim.loop.watch).  The signal is sent once the run's first
progress line is read: the waiting thread writes it while the kernel runs, so no sleep guesses when
the loop has started.  (The in-process halves, the flag and bit-identity: tests/test_refusals.py.)
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_sigint_inside_the_compiled_loop_of_a_long_run_is_one_line_and_exit_130():
    # 1185 samples of 1000 RK4 steps each: about 10 s of kernel, watched.
    cmd = [sys.executable, "-m", "archsim.cli", "run", "--controller", "ct", "--speed", "0.2", "--substep-s", "1.6e-5"]
    # Its own process group, and SIGINT at its default as from a shell (the test process may ignore it).
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
                          start_new_session=True,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL)) as proc:
        try:
            first = proc.stderr.readline()
            assert re.match(r"^run: \d+/1185 samples ", first), first
            os.killpg(proc.pid, signal.SIGINT)
            out, err = proc.communicate(timeout=120)
        except BaseException:
            os.killpg(proc.pid, signal.SIGKILL)
            raise
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith("run: ")]
    assert proc.returncode == 130, first + err
    assert lines == ["archsim: interrupted"], err
    assert out == ""
