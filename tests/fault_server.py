"""Fork server for tests/test_store_faults.py: runs ``archsim sweep`` in forked children and SIGKILLs them.

Started once per test module (``python tests/fault_server.py``); it imports
archsim and runs one tiny sweep to warm numba and the caches, then reads one
JSON request per line on stdin and answers one JSON line on stdout:

    {"args": [...sweep args...], "log": "PATH", "kill": KILL}  ->  {"rc": ..., "killed": ..., "elapsed_s": ...}

Each request forks a child that runs ``archsim.cli.main(["sweep", *args])``
with its stdout and stderr in ``log``.  ``KILL`` says when it dies by SIGKILL:

- ``null``: never (an uninterrupted run);
- ``{"at_s": t}``: the server kills it t seconds after the fork;
- ``{"in": "write", "part": n, "frac": f}``: the child kills itself while
  writing its n-th part's tmp file, after a fraction f of the bytes;
- ``{"in": "replace", "part": n}``: after the n-th tmp file is written and
  fsynced, before it is renamed;
- ``{"in": "renamed", "part": n}``: right after the n-th rename;
- ``{"in": "unlinked", "part": n}``: right after the n-th part deleted (a compaction's sources).

``{"compact": "STORE", "log": ..., "kill": ...}`` compacts the store at STORE
instead (:func:`archsim.runner.compaction.compact`; every part counts as small; merged parts of at most 5 rows, so one
compaction writes several), under the same kills.

Forking a warm process makes a kill cost a fraction of a second instead of
the interpreter's start-up, so a test can afford dozens.
"""

from __future__ import annotations

import io
import json
import os
import signal
import sys
import tempfile
import time


def _die():
    os.kill(os.getpid(), signal.SIGKILL)


def _inject(kill: dict) -> None:
    """Patch the store's file operations in this (child) process to SIGKILL it at the requested point."""
    import archsim.runner.store as store

    where, nth = kill["in"], int(kill["part"])
    count = {"n": 0}
    if where == "write":
        real_write = store.pq.write_table
        frac = float(kill.get("frac", 0.5))

        def write_table(table, fh, *a, **kw):
            count["n"] += 1
            if count["n"] != nth:
                return real_write(table, fh, *a, **kw)
            buf = io.BytesIO()
            real_write(table, buf, *a, **kw)
            data = buf.getvalue()
            fh.write(data[: int(len(data) * frac)])
            fh.flush()
            os.fsync(fh.fileno())
            _die()

        store.pq.write_table = write_table
    elif where == "unlinked":
        real_unlink = os.unlink

        def unlink(path, *a, **kw):
            out = real_unlink(path, *a, **kw)
            if os.path.basename(str(path)).startswith("part-"):
                count["n"] += 1
                if count["n"] == nth:
                    _die()
            return out

        store.os.unlink = unlink  # the os module itself: only this child is patched
    else:
        real_replace = os.replace

        def replace(src, dst, *a, **kw):
            count["n"] += 1
            if count["n"] == nth and where == "replace":
                _die()
            out = real_replace(src, dst, *a, **kw)
            if count["n"] == nth and where == "renamed":
                _die()
            return out

        store.os.replace = replace  # the os module itself: only this child is patched


def _child(args: list[str], log: str, kill: dict | None, compact: str | None = None) -> None:
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    rc = 99
    try:
        if kill and "in" in kill:
            _inject(kill)
        if compact is not None:  # a compaction of the store at that path, every part small
            from archsim.runner.compaction import compact as compact_store
            from archsim.runner.store import ResultStore

            for line in compact_store(ResultStore(compact), min_parts=2, max_rows=5):
                print(line)
            rc = 0
        else:
            from archsim.cli import main

            rc = main(["sweep", *args])
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else 98
    except BaseException:
        import traceback

        traceback.print_exc()
        rc = 97
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)


def serve() -> None:
    from archsim.cli import main

    scratch = tempfile.mkdtemp(prefix="archsim-fault-warm-")
    devnull = open(os.devnull, "w")
    old = sys.stdout, sys.stderr
    sys.stdout = sys.stderr = devnull
    try:  # warm numba, the trajectory and the store code; the children inherit it
        main(["sweep", "--lag", "0", "--speed", "1.25", "--workers", "0", "--quiet", "--format", "none",
              "--no-plots", "--store", os.path.join(scratch, "store"), "--out", os.path.join(scratch, "out")])
    finally:
        sys.stdout, sys.stderr = old
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        req = json.loads(line)
        kill = req.get("kill")
        t0 = time.monotonic()
        pid = os.fork()
        if pid == 0:
            _child(req.get("args", []), req["log"], kill, req.get("compact"))
        killed_by_server = False
        if kill and "at_s" in kill:
            deadline = t0 + float(kill["at_s"])
            while True:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    break
                if time.monotonic() >= deadline:
                    os.kill(pid, signal.SIGKILL)
                    killed_by_server = True
                    _, status = os.waitpid(pid, 0)
                    break
                time.sleep(0.001)
        else:
            _, status = os.waitpid(pid, 0)
        elapsed = time.monotonic() - t0
        sig = os.WTERMSIG(status) if os.WIFSIGNALED(status) else None
        rc = os.WEXITSTATUS(status) if os.WIFEXITED(status) else None
        print(json.dumps({"rc": rc, "killed": sig == signal.SIGKILL, "by_server": killed_by_server,
                          "elapsed_s": elapsed}), flush=True)


if __name__ == "__main__":
    serve()
