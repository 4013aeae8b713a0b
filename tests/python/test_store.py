"""Stored sweeps (``store=``): every chunk on disk as it finishes, the same numbers as a sweep
in memory, resumed after an interruption computing only what is missing, a different sweep
refused, read lazily (a column at a time, pandas, Dask)."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time
from typing import Any

import numpy as np
import pytest

import mmac
from mmac import sampling
from mmac.errors import ConfigurationError
from mmac.experiments import example1, example1_controllers
from mmac.sweep.result import METRIC_NAMES
from mmac.sweep.store import open_store

pytest.importorskip("pyarrow")

RUNS = 11
CHUNK = 3  # 4 chunks, the last one short


@pytest.fixture(scope="module")
def base() -> mmac.Scenario:
    return example1(example1_controllers()["second level, adaptive models"], t_final=2.0)


@pytest.fixture(scope="module")
def plants() -> np.ndarray:
    return sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=RUNS, seed=11)


@pytest.fixture(scope="module")
def in_memory(base: mmac.Scenario, plants: np.ndarray) -> mmac.SweepResult:
    return mmac.sweep(base, theta_p=plants, progress=False)


def same_summary(a: Any, b: Any) -> bool:
    """Equal summaries, NaN ("not reached") equal to NaN."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def assert_same_runs(expected: mmac.SweepResult, stored: Any) -> None:
    """Run by run, bit for bit (NaN equal to NaN), what a sweep in memory gave."""
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(stored.metrics[name], expected.metrics[name], err_msg=name)
    np.testing.assert_array_equal(stored.success, expected.success)
    np.testing.assert_array_equal(stored.column("steps"), expected.steps)
    assert list(stored.column("message")) == expected.message


def test_a_stored_sweep_has_the_numbers_of_a_sweep_in_memory(
    base: mmac.Scenario, plants: np.ndarray, in_memory: mmac.SweepResult, tmp_path: pathlib.Path
) -> None:
    stored = mmac.sweep(base, theta_p=plants, store=tmp_path / "s", chunk_size=CHUNK, progress=False)
    assert isinstance(stored, mmac.StoredSweep) and stored.complete and len(stored) == RUNS
    assert (stored.computed_chunks, stored.resumed_chunks) == (4, 0)
    assert sorted(p.name for p in (tmp_path / "s" / "chunks").iterdir()) == [
        f"chunk-{first:012d}.parquet" for first in (0, 3, 6, 9)
    ]
    assert_same_runs(in_memory, stored)
    np.testing.assert_array_equal(stored.inputs()["plant.theta"], plants)
    assert same_summary(stored.summary(), in_memory.summary())
    # The table is the in-memory one with the store's extra column, row for row.
    table, expected = stored.to_pandas(), in_memory.to_pandas()
    assert list(table.index) == list(range(RUNS))
    common = [c for c in expected.columns if c != "wall_time"]
    assert table[common].equals(expected[common])
    assert stored.to_pandas(["ise"]).columns.tolist() == ["ise"]


def test_loading_a_store_gives_the_sweep_result_and_replays_the_traces(
    base: mmac.Scenario, plants: np.ndarray, tmp_path: pathlib.Path
) -> None:
    traced = mmac.sweep(base, theta_p=plants, traces=2, progress=False)
    mmac.sweep(base, theta_p=plants, store=tmp_path, chunk_size=CHUNK, progress=False)
    loaded = open_store(tmp_path, scenario=base).load(traces=2)
    assert isinstance(loaded, mmac.SweepResult) and len(loaded) == RUNS
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(loaded.metrics[name], traced.metrics[name])
    for kept, replayed in zip(traced.traces, loaded.traces):
        np.testing.assert_array_equal(kept.x_p, replayed.x_p)
        np.testing.assert_array_equal(kept.alpha, replayed.alpha)
    assert loaded.scenario_of(4) == traced.scenario_of(4)
    with pytest.raises(ConfigurationError, match="without its base scenario"):
        open_store(tmp_path).load()


def test_the_same_sweep_again_computes_only_the_missing_chunks(
    base: mmac.Scenario, plants: np.ndarray, in_memory: mmac.SweepResult, tmp_path: pathlib.Path
) -> None:
    mmac.sweep(base, theta_p=plants, store=tmp_path, chunk_size=CHUNK, progress=False)
    (tmp_path / "chunks" / "chunk-000000000003.parquet").unlink()
    (tmp_path / "chunks" / "chunk-000000000009.parquet").unlink()
    incomplete = open_store(tmp_path)
    assert not incomplete.complete
    with pytest.raises(ConfigurationError, match="missing 2 of 4 chunks"):
        incomplete.column("ise")
    written = []
    resumed = mmac.sweep(base, theta_p=plants, store=tmp_path, progress=False)  # its own chunk size
    written = sorted(p.name for p in (tmp_path / "chunks").iterdir())
    assert (resumed.computed_chunks, resumed.resumed_chunks) == (2, 2)
    assert len(written) == 4
    assert_same_runs(in_memory, resumed)
    again = mmac.sweep(base, theta_p=plants, store=tmp_path, progress=False)
    assert (again.computed_chunks, again.resumed_chunks) == (0, 4)


def test_a_different_sweep_on_the_same_store_is_refused(
    base: mmac.Scenario, plants: np.ndarray, tmp_path: pathlib.Path
) -> None:
    mmac.sweep(base, theta_p=plants, store=tmp_path, chunk_size=CHUNK, progress=False)
    changed_plants = plants.copy()
    changed_plants[5, 1] += 1e-12
    for scenario, theta_p in (
        (base, changed_plants),  # one input differs in its last bits
        (example1(example1_controllers()["second level, fixed models"], t_final=2.0), plants),
        (example1(example1_controllers()["second level, adaptive models"], t_final=2.5), plants),
    ):
        with pytest.raises(ConfigurationError, match="holds a different sweep") as caught:
            mmac.sweep(scenario, theta_p=theta_p, store=tmp_path, progress=False)
        assert caught.value.field == "store"
    with pytest.raises(ConfigurationError, match="chunks of 3 runs") as caught:
        mmac.sweep(base, theta_p=plants, store=tmp_path, chunk_size=4, progress=False)
    assert caught.value.field == "chunk_size"


def test_a_store_refuses_what_it_cannot_hold(
    base: mmac.Scenario, plants: np.ndarray, tmp_path: pathlib.Path
) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ConfigurationError, match="not an mmac sweep store") as caught:
        mmac.sweep(base, theta_p=plants, store=tmp_path, progress=False)
    assert caught.value.field == "store"
    with pytest.raises(ConfigurationError, match="keeps no traces") as caught:
        mmac.sweep(base, theta_p=plants, store=tmp_path / "t", traces=1, progress=False)
    assert caught.value.field == "traces"
    with pytest.raises(ConfigurationError, match="expected a folder path") as caught:
        mmac.sweep(base, theta_p=plants, store=3, progress=False)  # type: ignore[call-overload]
    with pytest.raises(ConfigurationError, match="not an mmac sweep store"):
        open_store(tmp_path / "absent")


def test_an_incomplete_store_shows_what_is_missing_and_paths_are_absolute(
    base: mmac.Scenario, plants: np.ndarray, tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    stored = mmac.sweep(base, theta_p=plants, store="relative", chunk_size=CHUNK, progress=False)
    assert stored.path == tmp_path / "relative"
    (tmp_path / "relative" / "chunks" / "chunk-000000000003.parquet").unlink()
    monkeypatch.chdir("/")
    page = open_store(tmp_path / "relative")._repr_html_()
    assert "incomplete" in page and "3 of 4" in page
    relabelled = mmac.sweep(base, theta_p=plants, store=tmp_path / "relative", label="mine", progress=False)
    assert relabelled.label == "mine" and relabelled.computed_chunks == 1
    assert "mine" in relabelled._repr_html_()


def test_a_store_that_cannot_be_written_is_a_named_error(
    base: mmac.Scenario, plants: np.ndarray, tmp_path: pathlib.Path
) -> None:
    mmac.sweep(base, theta_p=plants, store=tmp_path, chunk_size=CHUNK, progress=False)
    for chunk in (tmp_path / "chunks").iterdir():
        chunk.unlink()
    (tmp_path / "chunks").rmdir()  # the folder vanished under its manifest
    with pytest.raises(ConfigurationError, match="cannot write a chunk") as caught:
        mmac.sweep(base, theta_p=plants, store=tmp_path, progress=False)
    assert caught.value.field == "store"


def test_a_stored_sweep_on_an_executor_with_noise_seeds_equals_the_local_one(
    base: mmac.Scenario, plants: np.ndarray, tmp_path: pathlib.Path
) -> None:
    import concurrent.futures

    noisy = base.replace(measurement_noise=mmac.GaussianNoise(std=[0.01, 0.01], seed=1))
    expected = mmac.sweep(noisy, theta_p=plants, seeds=5, progress=False)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        stored = mmac.sweep(
            noisy, theta_p=plants, seeds=5, executor=pool, store=tmp_path, chunk_size=CHUNK, progress=False
        )
    assert_same_runs(expected, stored)
    np.testing.assert_array_equal(
        stored.inputs()["measurement_noise.seed"], expected.inputs["measurement_noise.seed"]
    )


def test_a_stored_comparison_reads_each_method_from_its_folder(
    plants: np.ndarray, tmp_path: pathlib.Path
) -> None:
    methods = {name: example1(c, t_final=1.0) for name, c in example1_controllers().items()}
    expected = mmac.compare(methods, theta_p=plants, progress=False)
    stored = mmac.compare(methods, theta_p=plants, store=tmp_path, chunk_size=4, progress=False)
    assert all(isinstance(r, mmac.StoredSweep) for r in stored.results.values())
    assert same_summary(stored.summary(), expected.summary())
    assert stored.to_pandas()["ise"].equals(expected.to_pandas()["ise"])
    stored.plot()  # reads one metric at a time
    fewer = dict(list(methods.items())[:2])
    with pytest.raises(ConfigurationError, match="comparison of other methods"):
        mmac.compare(fewer, theta_p=plants, store=tmp_path, progress=False)


def test_a_stored_sweep_opens_as_a_dask_dataframe(
    base: mmac.Scenario, plants: np.ndarray, in_memory: mmac.SweepResult, tmp_path: pathlib.Path
) -> None:
    pytest.importorskip("dask.dataframe")
    mmac.sweep(base, theta_p=plants, store=tmp_path, chunk_size=CHUNK, progress=False)
    frame = open_store(tmp_path).to_dask(["ise", "success"])
    assert frame.npartitions == 4
    computed = frame.compute()
    np.testing.assert_array_equal(computed["ise"].to_numpy(), in_memory.ise)
    assert list(computed.index) == list(range(RUNS))


def test_mmac_sweep_with_a_store_resumes(tmp_path: pathlib.Path) -> None:
    from mmac.cli import main

    example = pathlib.Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "example1_box.toml"
    text = example.read_text().replace("runs = 1000", "runs = 6").replace("t_final = 30.0", "t_final = 1.0")
    config = tmp_path / "sweep.toml"
    config.write_text(text)
    out, store = str(tmp_path / "out"), str(tmp_path / "store")
    args = ["sweep", str(config), "--out", out, "--store", store, "--quiet"]
    assert main(args) == 0
    assert (tmp_path / "store" / "comparison.json").exists()
    assert not (tmp_path / "out" / "runs.csv").exists()
    summary = (tmp_path / "out" / "summary.json").read_text()
    assert main(args) == 0  # resumes every chunk, computes nothing, writes the same summary
    assert (tmp_path / "out" / "summary.json").read_text() == summary


INTERRUPTED_STORE = textwrap.dedent(
    """
    import sys, mmac, numpy as np
    from mmac import sampling
    from mmac.experiments import example1, example1_controllers
    base = example1(example1_controllers()["second level, adaptive models"], t_final=30.0)
    plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=int(sys.argv[2]), seed=3)
    print("started", flush=True)
    mmac.sweep(base, theta_p=plants, store=sys.argv[1], chunk_size=int(sys.argv[3]), progress=False)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_a_stored_sweep_interrupted_by_sigint_resumes_to_the_uninterrupted_result(
    tmp_path: pathlib.Path,
) -> None:
    runs, chunk = 400, 40  # 10 chunks of about 0.5-1 s each
    store = tmp_path / "store"
    child = subprocess.Popen(
        [sys.executable, "-c", INTERRUPTED_STORE, str(store), str(runs), str(chunk)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    chunks = store / "chunks"
    deadline = time.monotonic() + 120.0
    while not (chunks.exists() and len(list(chunks.glob("*.parquet"))) >= 2):
        assert child.poll() is None and time.monotonic() < deadline, "no chunk was stored"
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    _, stderr = child.communicate(timeout=60)
    assert child.returncode != 0 and "KeyboardInterrupt" in stderr
    done = len(list(chunks.glob("*.parquet")))
    assert 2 <= done < runs // chunk, "the sweep should have stopped part-way"
    assert not list(chunks.glob(".*")), "no partial file is left behind"

    base = example1(example1_controllers()["second level, adaptive models"], t_final=30.0)
    plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=runs, seed=3)
    resumed = mmac.sweep(base, theta_p=plants, store=store, progress=False)
    assert (resumed.resumed_chunks, resumed.computed_chunks) == (done, runs // chunk - done)
    assert_same_runs(mmac.sweep(base, theta_p=plants, progress=False), resumed)


class _KillsItsFirstWorker:
    """An executor that hands Dask every chunk through a wrapper: the first chunk to start
    kills the worker process running it, as a lost machine would."""

    def __init__(self, executor: Any, marker: pathlib.Path) -> None:
        self._executor, self._marker = executor, str(marker)
        self._client = getattr(executor, "_client", None)

    def submit(self, fn: Any, chunk: Any) -> Any:
        marker = self._marker

        # Defined here so that Dask ships it by value (this test module is not importable on
        # the workers).
        def die_once(chunk: Any) -> Any:
            try:
                descriptor = os.open(marker, os.O_CREAT | os.O_EXCL)
            except FileExistsError:
                return fn(chunk)
            os.close(descriptor)
            os._exit(1)  # the worker dies mid-chunk

        return self._executor.submit(die_once, chunk)


def test_a_dask_worker_that_dies_costs_only_its_chunk(
    base: mmac.Scenario,
    plants: np.ndarray,
    in_memory: mmac.SweepResult,
    tmp_path: pathlib.Path,
    dask_client: Any,
) -> None:
    executor = _KillsItsFirstWorker(dask_client.get_executor(), tmp_path / "killed")
    stored = mmac.sweep(
        base,
        theta_p=plants,
        executor=executor,  # type: ignore[arg-type]
        store=tmp_path / "store",
        chunk_size=CHUNK,
        progress=False,
    )
    assert (tmp_path / "killed").exists(), "a worker should have died"
    assert stored.complete and stored.computed_chunks == 4
    assert_same_runs(in_memory, stored)
