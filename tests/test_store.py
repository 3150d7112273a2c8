"""The result store: keys, atomic parts, dedupe, and what a reader does with damaged or foreign files."""

from dataclasses import replace

import pandas as pd
import pytest

from archsim.runner.jobs import ArchSpec, make_job
from archsim.loop.run import LoopConfig
from archsim.runner.compaction import compact, tidy
from archsim.loop.record import COLUMNS
from archsim.runner.store import ResultStore, canonical_json, key_of
from archsim.loop.timing import Timing


def _row(key, err=0.01, wall=0.1, **extra):
    row = {"key": key, "verdict": "tracks", "max_abs_error_rad": err, "max_error_rad": "[0.01]", "rms_error_rad": "[0.005]",
           "peak_torque_nm": "[10.0]", "rms_worst_rad": 0.005, "lag_samples": 0, "speed_m_s": 1.5, "duration_s": 2.0,
           "diverged_at_s": None, "failure": None, "gain_median": 0.5, "gain_max": 0.9, "gain_bound": 2.0,
           "controller": "actc", "identifier": "kalman", "robot": "puma600", "trajectory": "thesis", "payload_kg": 0.0,
           "noise_rad": 0.0, "period_s": 0.016, "id_every": 1, "id_mode": "skip", "control_delay_s": 0.0,
           "model_every": 1, "timing_source": "by hand", "seed": 0, "archsim_version": "0.1.0", "config_json": "{}",
           "wall_s": wall, "max_error_rad_j1": err}
    row.update(extra)
    return row


def test_canonical_json_and_key_are_order_independent():
    assert canonical_json({"b": 1, "a": [1.5, None]}) == '{"a":[1.5,null],"b":1}'
    assert key_of({"x": 1, "y": 2}) == key_of({"y": 2, "x": 1})
    assert key_of({"x": 1}) != key_of({"x": 1}, {"sha256": "abc"})


def test_key_covers_every_input_that_changes_the_run():
    base = make_job(LoopConfig(speed_m_s=1.5))
    assert make_job(LoopConfig(speed_m_s=1.5)).key == base.key
    for cfg in (LoopConfig(speed_m_s=1.5, seed=1), LoopConfig(speed_m_s=2.5), LoopConfig(speed_m_s=1.5, payload_kg=5.0),
                LoopConfig(speed_m_s=1.5, timing=Timing(lag_samples=2)), LoopConfig(speed_m_s=1.5, identifier="thesis")):
        assert make_job(cfg).key != base.key
    # The labels are not part of the key: the same simulation under two names is stored once.
    assert make_job(LoopConfig(speed_m_s=1.5), labels={"config": "x"}).key == base.key


def test_architecture_key_does_not_depend_on_how_the_file_is_named(tmp_path):
    from archsim.arch.config import ARCH_DIR

    by_name = make_job(LoopConfig(speed_m_s=1.5), ArchSpec("array_thesis"))
    by_path = make_job(LoopConfig(speed_m_s=1.5), ArchSpec(str(ARCH_DIR / "array_thesis.toml")))
    copy = tmp_path / "array_thesis.toml"
    copy.write_bytes((ARCH_DIR / "array_thesis.toml").read_bytes())
    by_copy = make_job(LoopConfig(speed_m_s=1.5), ArchSpec(str(copy)))
    assert by_name.key == by_path.key == by_copy.key
    faster = make_job(LoopConfig(speed_m_s=1.5), ArchSpec("array_thesis", unit_us=10.0))
    assert faster.key != by_name.key and faster.arch_columns["unit_us"] == 10.0
    assert by_name.arch_columns["processors"] >= 1 and by_name.loop.timing.source.startswith("array_thesis.toml")


def test_parts_round_trip_with_fixed_dtypes(tmp_path):
    store = ResultStore(tmp_path)
    store.write_part([_row("a"), _row("b", diverged_at_s=0.5, failure="x")])
    store.write_part([_row("c")])  # a part whose nullable columns are all null
    df = store.read()
    assert list(df["key"]) == ["a", "b", "c"]
    for name, dtype in COLUMNS.items():
        assert str(df[name].dtype) == dtype, name
    assert df["diverged_at_s"].isna().tolist() == [True, False, True]
    assert store.keys() == {"a", "b", "c"}
    assert not any(p.name.startswith(".tmp") for p in tmp_path.iterdir())


def test_duplicate_keys_collapse_to_the_first_part(tmp_path):
    store = ResultStore(tmp_path)
    store.write_part([_row("a", wall=1.0), _row("b")])
    store.write_part([_row("a", wall=2.0)])  # the same simulation again (a redone batch, a racing sweep)
    df = store.read()
    assert sorted(df["key"]) == ["a", "b"] and df["key"].is_unique
    assert store.last_report.duplicates == 1
    assert set(store.read({"a"})["key"]) == {"a"}


def test_truncated_tmp_and_foreign_files_are_skipped_and_reported(tmp_path):
    store = ResultStore(tmp_path)
    good = store.write_part([_row("a")])
    data = good.read_bytes()
    (tmp_path / "part-99999999999999999999-1-deadbeef.parquet").write_bytes(data[: len(data) // 2])  # killed mid-copy
    (tmp_path / ".tmp-part-x.parquet").write_bytes(data[:100])                                # killed mid-write
    (tmp_path / "notes.txt").write_text("hello")
    pd.DataFrame({"a": [1]}).to_parquet(tmp_path / "part-00000000000000000000-1-foreign.parquet")
    df = store.read()
    assert list(df["key"]) == ["a"]
    reasons = dict(store.last_report.skipped)
    assert set(reasons) == {"part-99999999999999999999-1-deadbeef.parquet", ".tmp-part-x.parquet", "notes.txt",
                            "part-00000000000000000000-1-foreign.parquet"}
    assert "unreadable" in reasons["part-99999999999999999999-1-deadbeef.parquet"]
    assert "foreign" in reasons["part-00000000000000000000-1-foreign.parquet"]
    assert store.keys() == {"a"}


def test_an_empty_or_missing_store_reads_as_no_rows(tmp_path):
    df = ResultStore(tmp_path / "nothing").read()
    assert len(df) == 0 and "key" in df.columns
    assert ResultStore(tmp_path / "nothing").keys() == set()
    assert ResultStore(tmp_path).write_part([]) is None


def test_make_job_rejects_bad_configs_before_running():
    from archsim.errors import ConfigError

    with pytest.raises(ConfigError, match="--payload-kg"):
        make_job(replace(LoopConfig(), payload_kg=-1.0))
    with pytest.raises(ConfigError, match="--processors"):
        make_job(LoopConfig(), ArchSpec("pipeline_thesis", processors=3))


def test_code_fingerprint_follows_the_numerics_not_the_edge():
    # The fingerprint's files are the import closure of the row-making code (tests/test_cache.py has more).
    from archsim.runner import codehash

    names = {rel for rel, _ in codehash.code_files()}
    assert {"archsim/loop/run.py", "archsim/loop/kernel.py", "algorithms/kalman.py", "algorithms/rls.py",
            "archsim/runner/jobs.py", "workloads/robots/puma600.toml"} <= names
    assert not {n for n in names if n.startswith(("archsim/commands/", "archsim/report/", "workloads/architectures/"))}
    assert "archsim/cli.py" not in names
    assert key_of({"x": 1}, code="a") != key_of({"x": 1}, code="b")


def _brute_force(store_dir, keys=None):
    """What a read must give, by hand: every readable part of ours in name order, first row of a key wins."""
    import pyarrow.parquet as pq

    from archsim.runner.rows import normalize

    frames = []
    for p in sorted(store_dir.iterdir()):
        if not (p.name.startswith("part-") and p.suffix == ".parquet"):
            continue
        try:
            df = pq.read_table(p).to_pandas()
        except Exception:  # noqa: BLE001 - damaged: the store skips it too
            continue
        if "config_json" not in df.columns:
            continue
        frames.append(df if keys is None else df[df["key"].isin(list(keys))])
    df = pd.concat(frames, ignore_index=True).drop_duplicates("key", keep="first").reset_index(drop=True)
    return normalize(df)


def test_a_store_of_many_parts_reads_as_brute_force_says_before_and_after_compaction(tmp_path):
    import random

    rng = random.Random(11)
    store = ResultStore(tmp_path)
    keys = [f"k{i:04d}" for i in range(300)]
    for n in range(150):  # 150 parts of 1-6 rows, keys drawn with repeats (racing sweeps), some nulls
        rows = [_row(rng.choice(keys), err=rng.random(), wall=rng.random(),
                     diverged_at_s=rng.choice([None, 0.5]), failure=rng.choice([None, "x"]))
                for _ in range(rng.randint(1, 6))]
        store.write_part(rows)
    pd.DataFrame({"a": [1]}).to_parquet(tmp_path / "part-00000000000000000000-1-foreign.parquet")
    (tmp_path / "part-00000000000000000001-1-00000bad.parquet").write_bytes(b"PAR1 not really")
    want = _brute_force(tmp_path)
    pd.testing.assert_frame_equal(store.read(), want)
    some = set(rng.sample(keys, 50)) | {"absent"}
    pd.testing.assert_frame_equal(store.read(some), _brute_force(tmp_path, some))
    listed = sum(int(pd.read_parquet(p, columns=["key"])["key"].isin(list(some)).sum()) for p in store.live_parts())
    assert store.last_report.duplicates == listed - len(store.read(some)) > 0
    assert store.keys() == set(want["key"])

    lines = compact(store, min_parts=10, max_rows=200)
    assert lines and all(line.startswith("compacted ") for line in lines)
    assert len(store.live_parts()) == len(store.part_files()) - 2 < 10  # the foreign and the damaged part stay
    pd.testing.assert_frame_equal(store.read(), want)  # the same rows, the same first row of every key
    pd.testing.assert_frame_equal(store.read(some), _brute_force(tmp_path, some))
    assert compact(store, min_parts=10) == []  # nothing small enough left to merge


def test_a_merged_part_hides_the_sources_it_names_until_they_are_deleted(tmp_path):
    store = ResultStore(tmp_path)
    for k in "abcd":
        store.write_part([_row(k)])
    before = store.read()
    sources = store.part_files()
    copies = {p: p.read_bytes() for p in sources}
    compact(store, min_parts=2)
    merged = store.part_files()
    assert len(merged) == 1
    for p, data in copies.items():  # as if killed after the merged part's rename, before any deletion
        p.write_bytes(data)
    assert store.live_parts() == merged
    pd.testing.assert_frame_equal(store.read(), before)
    assert store.last_report.duplicates == 0 and len(store.last_report.replaced) == 4
    assert len(tidy(store)) == 4 and store.part_files() == merged


def test_a_store_written_before_the_record_reads_in_its_names(tmp_path):
    """A part of the old layout (``architecture`` the plan, ``arch_name`` the config's name, ``arch_width``,
    per-joint ``max_error_j1``), written as the store wrote it then, reads in the run record's names."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    old = {**_row("old"), "architecture": "array.k6", "arch_name": "six_pe_array", "arch_width": 6,
           "max_error_j1": 0.01, "rms_error_j1": 0.005, "peak_torque_j1": 10.0}
    del old["max_error_rad_j1"]
    (tmp_path / "s").mkdir()
    pq.write_table(pa.Table.from_pylist([old]), tmp_path / "s" / "part-00000000000000000001-1-00000000.parquet")
    store = ResultStore(tmp_path / "s")
    store.write_part([_row("new", plan="array.k4", architecture="four_pe_array", pes=4)])
    df = store.read().set_index("key")
    assert store.last_report.skipped == [] and len(df) == 2
    assert df.loc["old", "plan"] == "array.k6" and df.loc["old", "architecture"] == "six_pe_array"
    assert df.loc["old", "pes"] == 6 and df.loc["old", "max_error_rad_j1"] == 0.01
    assert df.loc["old", "rms_error_rad_j1"] == 0.005 and df.loc["old", "peak_torque_nm_j1"] == 10.0
    assert df.loc["new", "plan"] == "array.k4" and df.loc["new", "pes"] == 4
    for gone in ("arch_name", "arch_width", "max_error_j1"):
        assert gone not in df.columns
    compact(store)  # a compaction merges both into one part of the record's names
    assert ResultStore(tmp_path / "s").read().set_index("key").loc["old", "architecture"] == "six_pe_array"
