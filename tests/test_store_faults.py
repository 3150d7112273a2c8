"""The result store under faults: sweeps SIGKILLed at many moments, two sweeps at once, damaged files.

Every scenario ends the same way: re-running the sweep completes it with
exactly the rows of an uninterrupted run (all columns but ``wall_s``), each
key once, and the re-run says what it computed, reused, skipped and removed.

Kills run through tests/fault_server.py, a warm process that forks one child
per sweep (the real ``archsim sweep`` code, serial executor, one part per
simulation) and kills it with SIGKILL: at seeded random delays, and at points
inside ``ResultStore.write_part`` (mid-write of the tmp file, between the
fsync and the rename, right after the rename).  ``pytest -m slow`` runs the
long variant with many more kills.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from archsim.runner.store import HOST_TAG, TMP_PREFIX, VOLATILE_COLUMNS, ResultStore

SERVER = Path(__file__).with_name("fault_server.py")
ROOT = Path(__file__).resolve().parent.parent
GRID = ["--lag", "0,1", "--speed", "1.25,2.5", "--noise", "0.001", "--seed", "0:2"]   # 12 runs, none diverges
N = 12
GRID_B = ["--lag", "1,2", "--speed", "1.25,2.5", "--noise", "0.001", "--seed", "0:2"]  # shares lag 1 with GRID
FLAGS = ["--workers", "0", "--batch", "1", "--quiet", "--format", "none", "--no-plots"]
SUMMARY = re.compile(r"(\d+) runs \((\d+) computed, (\d+) from ")


class Server:
    def __init__(self, workdir: Path):
        self.workdir = workdir
        env = {**os.environ, "PYTHONWARNINGS": "ignore"}
        self.proc = subprocess.Popen([sys.executable, str(SERVER)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=open(workdir / "server.err", "w"), text=True, cwd=ROOT, env=env)
        line = self.proc.stdout.readline()
        assert line and json.loads(line)["ready"], (workdir / "server.err").read_text()
        self.count = 0

    def sweep(self, grid: list[str], store: Path, out: Path, kill: dict | None = None) -> dict:
        self.count += 1
        log = self.workdir / f"run{self.count}.log"
        req = {"args": [*grid, *FLAGS, "--store", str(store), "--out", str(out)], "log": str(log), "kill": kill}
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        res = json.loads(self.proc.stdout.readline())
        res["log"] = log.read_text() if log.exists() else ""  # killed before it opened its log
        if kill is None:
            assert res["rc"] == 0, res["log"]
        return res

    def compact(self, store: Path, kill: dict | None = None) -> dict:
        """Compact ``store`` in a forked child (every part small; merged parts of <= 5 rows), killed as asked."""
        self.count += 1
        log = self.workdir / f"run{self.count}.log"
        self.proc.stdin.write(json.dumps({"compact": str(store), "log": str(log), "kill": kill}) + "\n")
        self.proc.stdin.flush()
        res = json.loads(self.proc.stdout.readline())
        res["log"] = log.read_text() if log.exists() else ""
        if kill is None:
            assert res["rc"] == 0, res["log"]
        return res

    def close(self):
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = Server(tmp_path_factory.mktemp("faults"))
    yield srv
    srv.close()


def _stable(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(VOLATILE_COLUMNS)).reset_index(drop=True)


@pytest.fixture(scope="module")
def reference(server, tmp_path_factory):
    """The uninterrupted sweeps: table of GRID and of GRID_B, rows by key, and the time one run takes."""
    base = tmp_path_factory.mktemp("reference")
    res = server.sweep(GRID, base / "store", base / "out")
    res_b = server.sweep(GRID_B, base / "store_b", base / "out_b")
    table = pd.read_parquet(base / "out" / "table.parquet")
    assert len(table) == N and table["key"].is_unique and (table["verdict"] != "fails").all()
    rows = pd.concat([ResultStore(base / "store").read(), ResultStore(base / "store_b").read()])
    return {"table": table, "table_b": pd.read_parquet(base / "out_b" / "table.parquet"), "store": base / "store",
            "rows": rows.drop_duplicates("key").set_index("key"), "run_s": res["elapsed_s"]}


def check_partial(store: Path, reference) -> tuple[int, int]:
    """What a killed sweep left: every row whole and equal to the uninterrupted one, each key once on disk.

    Returns (rows, tmp files).
    """
    st = ResultStore(store)
    df = st.read()
    assert df["key"].is_unique
    on_disk = sum(len(pq.read_table(p, columns=["key"])) for p in st.live_parts())
    assert on_disk == len(df), "a simulation was stored twice"
    assert all(name.startswith(TMP_PREFIX) for name, _ in st.last_report.skipped), st.last_report.skipped
    want = reference["rows"].loc[list(df["key"])].reset_index()
    want["key"] = want["key"].astype(object)
    pd.testing.assert_frame_equal(_stable(df), _stable(want[df.columns]))
    tmps = [p for p in store.iterdir() if p.name.startswith(TMP_PREFIX)] if store.exists() else []
    return len(df), len(tmps)


def check_resumed(res: dict, store: Path, out: Path, done: int, tmps: int, reference, key="table") -> None:
    """The re-run after a kill: complete, exactly the uninterrupted table, and it says what it did."""
    n = len(reference[key])
    m = SUMMARY.search(res["log"])
    assert m, res["log"]
    assert (int(m[1]), int(m[2]), int(m[3])) == (n, n - done, done), res["log"]
    assert res["log"].count(f"archsim: store: removed {TMP_PREFIX}") == tmps, res["log"]
    assert "skipped" not in res["log"], res["log"]
    table = pd.read_parquet(out / "table.parquet")
    pd.testing.assert_frame_equal(_stable(table), _stable(reference[key]))
    st = ResultStore(store)
    stored = st.read()
    assert stored["key"].is_unique and len(stored) >= n and st.last_report.duplicates == 0
    assert not any(p.name.startswith(TMP_PREFIX) for p in store.iterdir())


# -- kills inside write_part ------------------------------------------------------

INJECTED = [("write", 1, 0.0), ("write", 2, 0.5), ("write", N, 0.9), ("replace", 1, None), ("replace", N // 2, None),
            ("replace", N, None), ("renamed", 1, None), ("renamed", N - 1, None), ("renamed", N, None)]


def run_injected(server, reference, tmp_path, cases) -> None:
    for i, (where, part, frac) in enumerate(cases):
        store, out = tmp_path / f"s{i}", tmp_path / f"o{i}"
        kill = {"in": where, "part": part} | ({"frac": frac} if frac is not None else {})
        res = server.sweep(GRID, store, out, kill)
        assert res["killed"], res
        done, tmps = check_partial(store, reference)
        assert done == (part if where == "renamed" else part - 1)
        assert tmps == (0 if where == "renamed" else 1)
        check_resumed(server.sweep(GRID, store, out), store, out, done, tmps, reference)


def test_kills_inside_write_part_lose_only_the_part_being_written(server, reference, tmp_path):
    run_injected(server, reference, tmp_path, INJECTED)


# -- kills at random moments -------------------------------------------------------

def run_random(server, reference, tmp_path, kills: int, seed: int) -> dict:
    """Kill successive re-runs of the sweep at seeded delays; a store that completes starts a fresh chain."""
    rng = random.Random(seed)
    stats = {"kills": 0, "finished_first": 0, "chains": 0, "no_progress": 0, "tmp_left": 0}
    chain = 0
    store, out = tmp_path / "c0", tmp_path / "o0"
    while stats["kills"] < kills:
        before, _ = check_partial(store, reference) if store.exists() else (0, 0)
        delay = rng.uniform(0.0, 1.1 * reference["run_s"])
        res = server.sweep(GRID, store, out, {"at_s": delay})
        if not res["killed"]:  # the sweep outran the kill: it must be complete
            assert res["rc"] == 0, res["log"]
            stats["finished_first"] += 1
        else:
            stats["kills"] += 1
        done, tmps = check_partial(store, reference)
        stats["no_progress"] += done == before
        stats["tmp_left"] += tmps
        restart = rng.random() < 0.25  # drawn every time, so the seeded sequence does not depend on timing
        if not res["killed"] or done == N or restart:
            res = server.sweep(GRID, store, out)
            check_resumed(res, store, out, done, tmps, reference)
            chain += 1
            stats["chains"] += 1
            store, out = tmp_path / f"c{chain}", tmp_path / f"o{chain}"
    if store.exists():
        done, tmps = check_partial(store, reference)
        check_resumed(server.sweep(GRID, store, out), store, out, done, tmps, reference)
        stats["chains"] += 1
    return stats


def test_kills_at_random_moments_then_resume_to_the_uninterrupted_table(server, reference, tmp_path):
    stats = run_random(server, reference, tmp_path, kills=14, seed=1)
    assert stats["kills"] == 14 and stats["chains"] >= 1
    print(f"\nrandom kills: {stats}")


# -- two sweeps at once --------------------------------------------------------------

def _cli(grid, store, out, log):
    cmd = [sys.executable, "-m", "archsim.cli", "sweep", *grid, *FLAGS, "--store", str(store), "--out", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=open(log, "w"), cwd=ROOT)


def test_two_sweeps_writing_one_store_at_once_both_complete(reference, tmp_path):
    store = tmp_path / "shared"
    procs = [_cli(g, store, tmp_path / f"out{i}", tmp_path / f"log{i}") for i, g in enumerate((GRID, GRID_B))]
    for i, p in enumerate(procs):
        assert p.wait(timeout=240) == 0, (tmp_path / f"log{i}").read_text()
    for i, key in enumerate(("table", "table_b")):
        table = pd.read_parquet(tmp_path / f"out{i}" / "table.parquet")
        pd.testing.assert_frame_equal(_stable(table), _stable(reference[key]))
    st = ResultStore(store)
    union = st.read()
    assert union["key"].is_unique and len(union) == 18 and not st.last_report.skipped
    # A key both computed is on disk twice, identical but for wall_s; read() keeps the first part's, always.
    raw = pd.concat([pq.read_table(p).to_pandas() for p in st.part_files()], ignore_index=True)
    twice = raw[raw.duplicated("key", keep=False)]
    assert len(raw) - len(union) == st.last_report.duplicates == twice["key"].nunique()
    for _, grp in twice.drop(columns=list(VOLATILE_COLUMNS)).groupby("key"):
        assert len(grp.drop_duplicates()) == 1
    pd.testing.assert_frame_equal(ResultStore(store).read(), union)
    print(f"\ntwo sweeps: {len(raw)} rows written, {len(union)} distinct, {st.last_report.duplicates} keys twice")
    # and a third run of either is all reuse
    again = _cli(GRID, store, tmp_path / "out_again", tmp_path / "log_again")
    assert again.wait(timeout=240) == 0
    assert f"{N} runs (0 computed, {N} from" in (tmp_path / "log_again").read_text()


# -- damaged and foreign files ---------------------------------------------------------

def test_damaged_and_foreign_files_are_skipped_reported_and_recomputed(server, reference, tmp_path):
    store, out = tmp_path / "store", tmp_path / "out"
    server.sweep(GRID, store, out)
    parts = ResultStore(store).part_files()
    assert len(parts) == N
    lost = []
    # a part cut short (killed while copied) and a part emptied: their rows are gone
    lost += pq.read_table(parts[0]).column("key").to_pylist()
    data = parts[0].read_bytes()
    parts[0].write_bytes(data[: len(data) // 2])
    lost += pq.read_table(parts[1]).column("key").to_pylist()
    parts[1].write_bytes(b"")
    # a part whose columns carry a key but do not read back as ours (a null in an integer column)
    bad = pq.read_table(parts[2]).to_pandas()
    lost += list(bad["key"])
    bad["seed"] = pd.array([None] * len(bad), dtype="Int64")
    pq.write_table(pa.Table.from_pandas(bad, preserve_index=False), parts[2])
    # foreign files: text under a part's name, other columns, a key without the rest
    planted = {
        "part-00000000000000000001-1-0000text.parquet": "unreadable",
        "part-00000000000000000002-1-00000col.parquet": "foreign part (no key",
        "part-00000000000000000003-1-00000key.parquet": "foreign part (no lag_samples",
        "notes.txt": "not a part",
        f"{TMP_PREFIX}part-x.parquet": "unfinished part",
        f"{TMP_PREFIX}{HOST_TAG}-part-00000000000000000004-{os.getpid()}-00000000.parquet": "being written by process",
    }
    (store / "part-00000000000000000001-1-0000text.parquet").write_text("not parquet\n")
    pd.DataFrame({"a": [1, 2]}).to_parquet(store / "part-00000000000000000002-1-00000col.parquet")
    pd.DataFrame({"key": [lost[0]], "config_json": ["{}"]}).to_parquet(store / "part-00000000000000000003-1-00000key.parquet")
    (store / "notes.txt").write_text("hello")
    (store / f"{TMP_PREFIX}part-x.parquet").write_bytes(data[:100])                     # not removable: no host/pid
    live = store / f"{TMP_PREFIX}{HOST_TAG}-part-00000000000000000004-{os.getpid()}-00000000.parquet"
    live.write_bytes(data[:100])                                                        # a live writer: this one
    # rows of other simulation code (their keys never match)
    other = pq.read_table(parts[3]).to_pandas()
    other["code_sha256"] = "0" * 64
    other["key"] = "f" * 64
    other.to_parquet(store / "part-00000000000000000005-1-0000code.parquet")
    planted["part-00000000000000000005-1-0000code.parquet"] = "other simulation code"
    # a part of a killed writer on this host
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = store / f"{TMP_PREFIX}{HOST_TAG}-part-00000000000000000006-{int(dead.stdout)}-00000000.parquet"
    stale.write_bytes(data[: len(data) // 3])

    res = server.sweep(GRID, store, out)
    log = res["log"]
    assert SUMMARY.search(log).groups() == (str(N), str(len(lost)), str(N - len(lost))), log
    for name in (parts[0].name, parts[1].name):
        assert f"skipped {name}: unreadable" in log, log
    assert f"skipped {parts[2].name}: foreign part (columns do not fit" in log, log
    for name, why in planted.items():
        line = next((x for x in log.splitlines() if name in x), "")
        assert why in line, (name, log)
    assert f"removed {stale.name}" in log and not stale.exists() and live.exists()
    assert "recomputed 1 simulations whose stored rows could not be read back" in log, log
    pd.testing.assert_frame_equal(_stable(pd.read_parquet(out / "table.parquet")), _stable(reference["table"]))
    # the reader agrees with the key listing, and never fails on these files
    st = ResultStore(store)
    assert set(st.read()["key"]) <= st.keys()
    assert reference["table"]["key"].isin(st.read()["key"]).all()


# -- kills during a compaction -------------------------------------------------------------

#: (where, n, frac): in the n-th write of a merged part, before its n-th rename, right after it, after the n-th
#: source deleted.  GRID's 12 one-row parts merge into three parts (5, 5, 2 rows).
COMPACT_INJECTED = [("write", 1, 0.5), ("write", 3, 0.9), ("replace", 1, None), ("replace", 2, None),
                    ("renamed", 1, None), ("renamed", 3, None), ("unlinked", 1, None), ("unlinked", 7, None),
                    ("unlinked", N, None)]


def check_compaction_kill(server, reference, tmp_path, name: str, kill: dict) -> dict:
    """Copy the reference store (one part per run), compact it under ``kill``, check and resume.

    After the kill every row reads back exactly once (a merged part and the
    sources it replaces both on disk count once); a sweep then reuses all of
    it; a compaction that runs to its end leaves no source behind.
    """
    store, out = tmp_path / name, tmp_path / f"{name}_out"
    shutil.copytree(reference["store"], store)
    assert len(ResultStore(store).part_files()) == N
    res = server.compact(store, kill)
    done, tmps = check_partial(store, reference)
    assert done == N, "a compaction lost rows"
    st = ResultStore(store)
    replaced = [p for p in st.part_files() if p not in st.live_parts()]
    check_resumed(server.sweep(GRID, store, out), store, out, N, tmps, reference)
    assert not any(p not in st.live_parts() for p in st.part_files())  # the sweep removed the replaced sources
    server.compact(store)
    done, tmps = check_partial(store, reference)
    assert done == N and tmps == 0
    assert len(st.part_files()) == 3 and st.part_files() == st.live_parts()  # 5 + 5 + 2 rows
    return {"killed": res["killed"], "replaced_left": len(replaced), "tmp_left": tmps}


def test_kills_inside_a_compaction_keep_every_row_exactly_once(server, reference, tmp_path):
    seen = []
    for i, (where, n, frac) in enumerate(COMPACT_INJECTED):
        kill = {"in": where, "part": n} | ({"frac": frac} if frac is not None else {})
        stats = check_compaction_kill(server, reference, tmp_path, f"c{i}", kill)
        assert stats["killed"], (where, n)
        seen.append(stats["replaced_left"])
    assert max(seen) > 0  # some kills came between a merged part's rename and its sources' deletion


def test_kills_at_random_moments_of_a_compaction(server, reference, tmp_path):
    rng = random.Random(3)
    whole = server.compact(shutil.copytree(reference["store"], tmp_path / "timing"))["elapsed_s"]
    killed = 0
    for i in range(8):
        stats = check_compaction_kill(server, reference, tmp_path, f"r{i}", {"at_s": rng.uniform(0.0, 1.2 * whole)})
        killed += stats["killed"]
    assert killed >= 1


# -- the long variant ------------------------------------------------------------------------

@pytest.mark.slow
def test_many_compaction_kills(server, reference, tmp_path):
    cases = [(w, n) for w in ("write", "replace", "renamed") for n in (1, 2, 3)] + [("unlinked", n) for n in range(1, N + 1)]
    for i, (where, n) in enumerate(cases):
        assert check_compaction_kill(server, reference, tmp_path, f"c{i}", {"in": where, "part": n})["killed"]
    rng = random.Random(5)
    for i in range(40):
        check_compaction_kill(server, reference, tmp_path, f"r{i}", {"at_s": rng.uniform(0.0, 0.5)})


@pytest.mark.slow
def test_many_kills(server, reference, tmp_path):
    rng = random.Random(7)
    cases = [(w, n, rng.random() if w == "write" else None) for w in ("write", "replace", "renamed")
             for n in range(1, N + 1)]
    run_injected(server, reference, tmp_path / "injected", cases)
    stats = run_random(server, reference, tmp_path / "random", kills=150, seed=2)
    print(f"\nrandom kills: {stats}")
