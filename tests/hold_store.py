"""``python tests/hold_store.py N ARGS...``: archsim's CLI whose result store holds still after its N-th part.

The interrupt tests (tests/test_interrupt.py) run a sweep or a comparison
through this: once ``ResultStore.write_part`` has written N parts, the process
sleeps in it until a signal comes, so the test's SIGINT always lands while the
run is under way with exactly N parts saved, however fast or loaded the
machine (never a run that ended before the signal).  Nothing else changes:
the command is ``archsim.cli.main(ARGS)``.
"""

from __future__ import annotations

import sys
import time

from archsim.runner.store import ResultStore

#: The longest the held process waits for its signal before it gives up (exit 3): a test that never sends one.
WAIT_S = 300


def hold_after(n_parts: int) -> None:
    real = ResultStore.write_part
    written = [0]

    def write_part(self, rows):
        path = real(self, rows)
        written[0] += path is not None
        if written[0] >= n_parts:
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline:
                time.sleep(0.05)  # a SIGINT raises KeyboardInterrupt here, as anywhere in the run
            sys.exit(3)
        return path

    ResultStore.write_part = write_part


if __name__ == "__main__":
    hold_after(int(sys.argv[1]))
    from archsim.cli import main

    sys.exit(main(sys.argv[2:]))
