"""Batch ingest, process and validate on a local dask cluster give the in-process results,
also when a worker is killed in the middle; the commands refuse a bad cluster request."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal

import h5py
import pytest
from batch_support import (
    POINTS,
    cli,
    make_recordings,
    same_stores,
    started_at,
    worker_environment,
)

pytest.importorskip("distributed")

N_RECORDINGS = 4


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Four small simulated recordings, and the store they give in this process (ingested and
    processed): (inputs, store)."""
    from aetool.io import ingest
    from aetool.signal.pipeline import process_store

    root = tmp_path_factory.mktemp("batch")
    inputs = make_recordings(root, N_RECORDINGS)
    store = root / "serial.h5"
    maps = [p.with_suffix(".channels.toml") for p in inputs]
    ingest(inputs, store, channel_map=maps)
    process_store(store, progress=False)
    return inputs, store


def _maps(inputs):
    return [p.with_suffix(".channels.toml") for p in inputs]


def test_two_workers_ingest_and_process_what_this_process_does(recordings, client, tmp_path):
    from aetool.campaign.batch import ingest_batch
    from aetool.signal.pipeline import process_store

    inputs, serial = recordings
    store = tmp_path / "batch.h5"
    res = ingest_batch(inputs, store, channel_map=_maps(inputs), client=client, show_progress=False)
    assert [r["id"] for r in res["recordings"]] == [p.stem for p in inputs]
    assert res["failed"] == {} and res["unchanged"] == [] and res["commits"] >= 1
    # the sha256 recorded is the file's own (hashlib over the bytes, independently)
    for rec, path in zip(res["recordings"], inputs, strict=True):
        assert rec["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    with h5py.File(store, "r") as f:
        assert {rid: int(f["recordings"][rid].attrs["generation"]) for rid in f["recordings"]} == {
            f"rec{i}": i + 1 for i in range(N_RECORDINGS)
        }
    results = process_store(store, progress=False, client=client)
    assert [r.recording_id for r in results] == [p.stem for p in inputs]
    # same datasets, chunks, bytes, attributes and generations (write times aside)
    assert same_stores(serial, store) is None
    # and the crank angle found agrees with the simulator's ground truth speed
    for r, path in zip(results, inputs, strict=True):
        truth = json.loads(path.with_suffix(".truth.json").read_text())
        assert r.crank.rpm_mean == pytest.approx(truth["rpm_mean"], rel=0.01)
    assert not list(tmp_path.glob(".batch.h5.staging*"))  # staged files removed


def test_linked_store_from_workers_matches(recordings, client, tmp_path):
    from aetool.campaign.batch import ingest_batch
    from aetool.signal.pipeline import process_store

    inputs, serial = recordings
    store = tmp_path / "linked.h5"
    ingest_batch(
        inputs,
        store,
        channel_map=_maps(inputs),
        client=client,
        layout="linked",
        show_progress=False,
    )
    process_store(store, progress=False, client=client)
    assert same_stores(serial, store) is None
    # one part per recording and per product, nothing else left
    assert len(list((tmp_path / "linked.h5.d").iterdir())) == 2 * N_RECORDINGS
    # the workers' files became the recordings' parts: the part attributes an in-process
    # linked ingest gives them
    from aetool.io import ingest

    ref = tmp_path / "ref.h5"
    ingest(inputs, ref, channel_map=_maps(inputs), layout="linked")

    def parts(folder):
        out = {}
        for p in folder.glob("*.rec.*.h5"):
            with h5py.File(p, "r") as f:
                attrs = {k: str(f.attrs[k]) for k in f.attrs if k != "aetool_version"}
                attrs["recording.generation"] = str(f["recording"].attrs["generation"])
                out[attrs["recording_id"]] = attrs
        return out

    assert parts(tmp_path / "linked.h5.d") == parts(tmp_path / "ref.h5.d")
    assert len(parts(tmp_path / "ref.h5.d")) == N_RECORDINGS


def test_a_killed_worker_loses_and_duplicates_nothing(recordings, client, tmp_path):
    from aetool.campaign.batch import ingest_batch
    from aetool.signal.pipeline import process_store

    inputs, serial = recordings
    store = tmp_path / "killed.h5"
    killed: list[int] = []

    def kill_one(done, c):
        if done == 1 and not killed:  # the other tasks are running or waiting now
            pid = next(iter(c.run(os.getpid).values()))
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    res = ingest_batch(
        inputs,
        store,
        channel_map=_maps(inputs),
        client=client,
        show_progress=False,
        on_task=kill_one,
    )
    assert killed and res["failed"] == {}
    assert sorted(r["id"] for r in res["recordings"]) == sorted(p.stem for p in inputs)
    killed.clear()
    process_store(store, progress=False, client=client)
    assert same_stores(serial, store) is None
    with h5py.File(store, "r") as f:
        assert sorted(f["recordings"]) == sorted(p.stem for p in inputs)


def test_workers_keep_the_allocator_tuning_and_one_core_of_helper_threads(client):
    # dask's nanny would set MALLOC_TRIM_THRESHOLD_, which turns off glibc's adaptive mmap
    # threshold: every large array then costs fresh page faults (35-40 % more CPU time)
    names = ("MALLOC_TRIM_THRESHOLD_", "AETOOL_THREADS", "NUMBA_NUM_THREADS")
    envs = client.run(worker_environment, names)
    assert len(envs) == 2
    for env in envs.values():
        assert env == {
            "MALLOC_TRIM_THRESHOLD_": None,
            "AETOOL_THREADS": "1",
            "NUMBA_NUM_THREADS": "1",
        }
    # and this process's environment is left as it was (the nanny writes its variables here)
    assert os.environ.get("MALLOC_TRIM_THRESHOLD_") is None


def test_the_costliest_tasks_start_first(client):
    from aetool.campaign.batch import largest_first, run_tasks

    assert largest_first([1.0, 4.0, 2.0, 4.0]) == [1, 4, 2, 3]  # ties keep the input order
    costs = [1.0, 5.0, 2.0, 4.0, 3.0]
    arguments = [(0.3,)] * len(costs)
    starts = dict(run_tasks(client, started_at, arguments, "order", costs=costs))
    order = sorted(starts, key=starts.get)
    # two workers take the two costliest at once; the cheapest waits for a free worker
    assert set(order[:2]) == {1, 3}
    assert order[-1] == 0
    assert starts[0] - min(starts.values()) > 0.25


def test_validate_on_workers_gives_the_same_scores(recordings, client, tmp_path):
    from aetool.campaign.batch import validate_batch
    from aetool.validate.pairing import validate_pairs

    _, serial = recordings
    runs = []
    for rpm, torque in POINTS[:2]:
        case = shutil.copy(
            os.path.join(
                os.path.dirname(__file__),
                "..",
                "..",
                "simulations",
                f"qch1125_{rpm}rpm_{torque}Nm.toml",
            ),
            tmp_path / f"case{rpm}_{torque}.toml",
        )
        run = tmp_path / f"run{rpm}_{torque}.h5"
        code, _, err = cli("simulate", case, "-o", run, "--step-deg", "2", "--nodes", "41")
        assert code == 0, err
        runs.append(run)
    ref = validate_pairs(serial, runs)
    got = validate_batch(serial, runs, client=client)
    assert len(got.pairs) == 2
    assert json.dumps(got.to_json(), sort_keys=True) == json.dumps(ref.to_json(), sort_keys=True)


@pytest.mark.parametrize("command", ["ingest", "process", "validate"])
def test_without_distributed_the_cluster_options_say_what_to_install(
    command, monkeypatch, recordings, tmp_path
):
    import aetool.campaign.cluster as cluster

    monkeypatch.setattr(cluster, "have_distributed", lambda: False)
    inputs, serial = recordings
    store = tmp_path / "copy.h5"
    shutil.copy(serial, store)
    before = store.read_bytes()
    argv = {
        "ingest": ["ingest", *inputs, "-o", tmp_path / "new.h5"],
        "process": ["process", store],
        "validate": ["validate", store, tmp_path / "run.h5"],
    }[command]
    if command == "validate":
        code, _, err = cli(
            "simulate",
            os.path.join(
                os.path.dirname(__file__), "..", "..", "simulations", "qch1125_1800rpm_40Nm.toml"
            ),
            "-o",
            tmp_path / "run.h5",
            "--step-deg",
            "4",
            "--nodes",
            "21",
        )
        assert code == 0, err
    code, out, err = cli(*argv, "--workers", "2")
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "install aetool[scale]" in lines[0], err
    assert store.read_bytes() == before and not (tmp_path / "new.h5").exists()


def test_bad_worker_count_and_both_options_are_refused(recordings, tmp_path):
    inputs, _ = recordings
    code, _, err = cli("ingest", *inputs, "-o", tmp_path / "s.h5", "--workers", "0")
    assert code == 2 and "worker count" in err
    code, _, err = cli(
        "ingest",
        *inputs,
        "-o",
        tmp_path / "s.h5",
        "--workers",
        "2",
        "--scheduler",
        "tcp://127.0.0.1:1",
    )
    assert code == 2 and "exclude each other" in err
    assert not (tmp_path / "s.h5").exists()


def test_an_input_that_fails_in_its_task_is_left_out_whole(recordings, client, tmp_path):
    from aetool.campaign.batch import ingest_batch

    inputs, serial = recordings
    # a value that is no number half-way through: the header reads, the task fails (retried)
    data = inputs[1].read_bytes()
    cut = data.index(b"\n", len(data) // 2) + 1
    bad = tmp_path / "bad.csv"
    bad.write_bytes(data[:cut] + b"0.5,abc,1,2,3\n" + data[cut:])
    shutil.copy(inputs[1].with_suffix(".channels.toml"), tmp_path / "bad.channels.toml")
    batch = [inputs[0], bad, inputs[2]]
    store = tmp_path / "partial.h5"
    res = ingest_batch(batch, store, channel_map=_maps(batch), client=client, show_progress=False)
    assert list(res["failed"]) == [str(bad)]
    assert "bad.csv" in res["failed"][str(bad)] and "abc" in res["failed"][str(bad)]
    assert [r["id"] for r in res["recordings"]] == [inputs[0].stem, inputs[2].stem]
    with h5py.File(store, "r") as f, h5py.File(serial, "r") as ref:
        assert sorted(f["recordings"]) == [inputs[0].stem, inputs[2].stem]  # nothing of bad
        for rid in f["recordings"]:
            a, b = f["recordings"][rid], ref["recordings"][rid]
            assert a.attrs["source_sha256"] == b.attrs["source_sha256"]
            for name in a["channels"]:
                assert a["channels"][name][()].tobytes() == b["channels"][name][()].tobytes()
    assert not list(tmp_path.glob(".partial.h5.staging*"))
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_cli_batch_ingest_exits_2_naming_the_failed_input(recordings, tmp_path):
    inputs, _ = recordings
    bad = tmp_path / "bad.csv"
    data = inputs[0].read_bytes()
    cut = data.index(b"\n", len(data) // 2) + 1
    bad.write_bytes(data[:cut] + b"0.5,abc,1,2,3\n" + data[cut:])
    store = tmp_path / "s.h5"
    # --resume alone runs the batch in this process (tasks one after the other)
    code, out, err = cli("ingest", inputs[1], bad, "-o", store, "--resume", "--json")
    assert code == 2
    res = json.loads(out)
    assert [r["id"] for r in res["recordings"]] == [inputs[1].stem]
    assert f"aetool: {bad}:" in err and "--resume" in err
