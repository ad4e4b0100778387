"""aetool sizes its own helper threads by the cores the process may use: AETOOL_THREADS when
set (a local cluster's workers get 1), else the CPU affinity mask. With one core the signal
path and the text parser run inline, and give the threaded run's results."""

from __future__ import annotations

import os

import numpy as np
import pytest
from aesig_helpers import make_recording

from aetool._cores import THREADS_ENV, usable_cores
from aetool.errors import InputError
from aetool.signal.pipeline import PipelineConfig, run


def test_the_environment_caps_the_cores(monkeypatch):
    monkeypatch.setenv(THREADS_ENV, "1")
    assert usable_cores() == 1
    monkeypatch.setenv(THREADS_ENV, " 3 ")
    assert usable_cores() == 3
    monkeypatch.delenv(THREADS_ENV)
    assert usable_cores() == len(os.sched_getaffinity(0))


def test_the_affinity_mask_counts_not_the_machine(monkeypatch):
    # taskset / a container's CPU set: the cores this process may run on
    monkeypatch.delenv(THREADS_ENV, raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert usable_cores() == 1


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5"])
def test_a_bad_value_is_one_line_naming_the_variable(monkeypatch, value):
    monkeypatch.setenv(THREADS_ENV, value)
    with pytest.raises(InputError, match=rf"^AETOOL_THREADS='{value}': expected a whole number"):
        usable_cores()


@pytest.mark.filterwarnings("ignore:AE channel")
def test_one_core_runs_the_stages_inline_with_the_same_results(monkeypatch):
    import aetool.signal.pipeline as pipeline

    rec, _ = make_recording(rpm=1800.0, cycles=4.3, fs=1e6, ae_int16=True)
    cfg = PipelineConfig(chunk_samples=50000, threads=True)
    monkeypatch.setenv(THREADS_ENV, "2")
    threaded = run(rec, cfg, progress=False)

    def no_thread(*args, **kwargs):
        raise AssertionError("a helper thread was started with one core")

    monkeypatch.setenv(THREADS_ENV, "1")
    monkeypatch.setattr(pipeline, "threaded", no_thread)
    monkeypatch.setattr(pipeline, "ThreadPoolExecutor", no_thread)
    inline = run(rec, cfg, progress=False)
    np.testing.assert_array_equal(inline.ae.values, threaded.ae.values)
    np.testing.assert_array_equal(inline.crank.knot_angles_deg, threaded.crank.knot_angles_deg)
    assert inline.events.to_json() == threaded.events.to_json()
    assert inline.config == threaded.config  # what was asked for is what is recorded


def test_one_core_reports_a_crank_failure_as_the_threaded_run_does(monkeypatch):
    rec, _ = make_recording(rpm=1800.0, cycles=4.3, fs=1e6, encoder=False)
    cfg = PipelineConfig(chunk_samples=50000, threads=True)
    errors = []
    for cores in ("2", "1"):
        monkeypatch.setenv(THREADS_ENV, cores)
        with pytest.raises(InputError) as exc:
            run(rec, cfg, progress=False)
        errors.append(str(exc.value))
    assert errors[0] == errors[1]


def test_the_text_parser_uses_no_more_threads_than_cores(monkeypatch, tmp_path):
    from aetool.formats import textstream

    rows = np.column_stack([np.arange(200_000) * 1e-6, np.sin(np.arange(200_000) * 0.01)])
    path = tmp_path / "two.csv"
    np.savetxt(path, rows, delimiter=",", fmt="%.9g")
    dialect = textstream.Dialect(",", ".", 2, 16.0)
    pools: list[int] = []
    real_pool = textstream.ThreadPoolExecutor

    def counting_pool(n):
        pools.append(n)
        return real_pool(n)

    monkeypatch.setattr(textstream, "ThreadPoolExecutor", counting_pool)

    def parse() -> np.ndarray:
        blocks = textstream.iter_blocks(
            path, dialect, [0, 1], len(rows), 0, None, 1, block_bytes=1 << 16
        )
        return np.concatenate([values for _, values in blocks], axis=1)

    monkeypatch.setenv(THREADS_ENV, "1")
    one = parse()
    assert pools == [1]
    monkeypatch.setenv(THREADS_ENV, "4")
    two = parse()
    assert pools == [1, 2]  # never more than two parsing threads
    np.testing.assert_array_equal(one, two)
    np.testing.assert_allclose(one, rows.T, rtol=1e-8)
