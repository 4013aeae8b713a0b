"""Many runs at once: :func:`sweep` (one scenario, varied fields), :func:`compare` (several
controllers over the same variations) and :func:`simulate_many` (any list of scenarios).

A sweep sends the base scenario once and the varied fields as arrays to the Rust batch engine
(:func:`mmac._core.simulate_batch`), which runs them on all cores with the interpreter lock
released, keeps the metrics of every run online and records no trajectories (except for the
first ``traces`` runs). Runs are independent, so the results are identical whatever the
thread count, the chunk size or the executor.

>>> import mmac
>>> from mmac import sampling
>>> from mmac.experiments import example1, example1_controllers
>>> base = example1(example1_controllers()["second level, adaptive models"], t_final=5.0)
>>> plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=8, seed=0)
>>> result = mmac.sweep(base, theta_p=plants, progress=False)
>>> len(result), bool(result.success.all())
(8, True)
"""

from __future__ import annotations

import concurrent.futures
import json
import math
import os
import pathlib
import re
import time
from dataclasses import dataclass, replace
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union, cast, overload

import numpy as np

from .. import _core, _spec
from .._spec import AnyScenarioSpec
from ..errors import ConfigurationError
from ..model._validate import fail, float_array, integer, renamed
from ..model.controllers import DirectMRAC, IndirectMRAC, SecondLevel, SwitchingTuning
from ..model.noise import derive_seed
from ..model.scenario import Scenario
from ..model.transfer import OutputIndirectMRAC, OutputSecondLevel, TransferFunctionPlant
from ..output_result import OutputResult
from ..result import Result
from ..simulation import run
from .budget import BYTES_PER_RUN, output_record_bytes, record_bytes, require_within_budget
from .cancel import Cancellation, stop
from .result import METRIC_NAMES, Comparison, SweepResult
from .runs import SEED_FIELD, scenario_for_run
from .store import Manifest, StoredSweep, SweepStore, store_folder, sweep_key

__all__ = ["SWEEP_FIELDS", "compare", "scenario_for_run", "simulate_many", "sweep"]

#: The fields a sweep can vary, with the shape of one run's value (n: plant order, N: models),
#: as the core defines them.
SWEEP_FIELDS: Dict[str, str] = dict(_core.SWEEP_FIELDS)

#: What ``store=`` takes: a folder path.
StorePath = Union[str, "os.PathLike[str]"]

#: How a sweep integrates its runs (see :func:`sweep`).
ENGINES = ("auto", "scalar")

#: A sweep shows a progress bar only once it has run this long (s).
PROGRESS_DELAY = 1.0

#: Runs per chunk of a stored sweep unless ``chunk_size`` says otherwise: about 20 MB of
#: results in memory at a time, and a few seconds of work lost to an interruption.
STORE_CHUNK_RUNS = 16384


def _collect_overrides(
    spec: AnyScenarioSpec, theta_p: Any, overrides: Optional[Mapping[str, Any]]
) -> Tuple[Dict[str, np.ndarray], int]:
    """The varied fields as float arrays of shape (R, ...) and R. Python converts; the core
    checks them against the scenario (field names, shapes, run counts, finite values) with the
    messages every sweep path gives, ``theta_p`` named as given."""
    if not hasattr(overrides or {}, "items"):
        raise fail(
            "overrides", f"expected a mapping of dotted field -> array, got {type(overrides).__name__}"
        )
    given: Dict[str, Any] = {}
    if theta_p is not None:
        if "plant.theta" in (overrides or {}):
            raise fail("theta_p", 'given twice: as theta_p and as overrides["plant.theta"]')
        given["plant.theta"] = theta_p
    given.update(overrides or {})
    if not given:
        raise fail("theta_p", "nothing to sweep: give theta_p, overrides, seeds, or several")
    try:
        arrays = {str(name): _float_array(values, f'overrides["{name}"]') for name, values in given.items()}
        return arrays, _core.check_overrides(spec, arrays)
    except ConfigurationError as error:
        if theta_p is None:
            raise
        raise renamed(error, 'overrides["plant.theta"]', "theta_p") from None


def _float_array(values: Any, field: str) -> np.ndarray:
    return np.ascontiguousarray(float_array(values, field, "an array of numbers"))


def _run_seeds(seeds: Any, runs: int) -> Optional[np.ndarray]:
    """The measurement noise seed of every run, shape (R,) uint64: ``seeds`` itself (one per
    run) or, for one integer, :func:`mmac.noise.derive_seed` of it and the run index (the
    caller has checked that the scenario has noise)."""
    if seeds is None:
        return None
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, (bool, np.bool_)):
        from ..model.noise import _seed

        base = _seed(seeds, "seeds")
        return np.array([derive_seed(base, i) for i in range(runs)], dtype=np.uint64)
    values = list(seeds) if isinstance(seeds, (list, tuple, np.ndarray)) else None
    if values is None or len(values) != runs or runs == 0:
        raise fail("seeds", f"expected one integer or {runs} integers (one per run), got {seeds!r}")
    from ..model.noise import _seed

    return np.array([_seed(v, f"seeds[{i}]") for i, v in enumerate(values)], dtype=np.uint64)


def _check_memory(
    scenario: Scenario, arrays: Mapping[str, np.ndarray], runs: int, traced: int, field: str
) -> None:
    """Refuses, before anything runs, a sweep whose results would exceed the memory budget."""
    longest = float(np.max(arrays["t_final"])) if "t_final" in arrays else scenario.t_final
    models = arrays.get("controller.models")
    n_models = (
        models.shape[1] if models is not None else len(getattr(scenario.controller, "models", ()) or ())
    )
    steps = longest / scenario.dt
    if scenario.is_output:
        plant = cast(TransferFunctionPlant, scenario.plant)
        record = output_record_bytes(plant.n, plant.m, max(n_models, 1), steps, scenario.record_every)
    else:
        record = record_bytes(scenario.n, n_models, steps, scenario.record_every)
    results = runs * BYTES_PER_RUN + sum(a.nbytes for a in arrays.values())
    require_within_budget(
        results + traced * record,
        f"a sweep of {runs} runs" + (f" with {traced} traced" if traced else ""),
        "traces" if traced * record > results else field,
    )


#: Thread counts are capped here (the core caps them again to what it can use): 2**64 would not
#: fit the core's integers.
MAX_THREADS = 4096


def _threads(threads: Optional[int]) -> int:
    if threads is None:
        return 0
    return min(integer(threads, "threads", 1), MAX_THREADS)


@dataclass(frozen=True)
class _Chunk:
    """One call of the Rust batch engine: runs ``first_run .. first_run + runs`` with their
    slices of the varied fields and seeds. Plain data, so an executor can ship it; the one
    place that builds the call, whether it runs here or on a worker."""

    spec: AnyScenarioSpec
    overrides: Dict[str, np.ndarray]
    seeds: Optional[np.ndarray]
    runs: int
    first_run: int
    traced_runs: int
    threads: int
    engine: str
    #: Set when the sweep is interrupted, so that a chunk already running on a worker stops.
    cancellation: Optional[Cancellation] = None

    def run(self, progress: Optional[Callable[[int], None]] = None) -> Dict[str, Any]:
        from .. import _core

        return _core.simulate_batch(
            self.spec,
            self.overrides,
            self.runs,
            self.first_run,
            self.threads,
            self.traced_runs,
            progress,
            self.engine,
            self.seeds,
        )


def _chunks(
    spec: AnyScenarioSpec,
    arrays: Dict[str, np.ndarray],
    seeds: Optional[np.ndarray],
    runs: int,
    size: int,
    traced_runs: int,
    threads: int,
    engine: str,
) -> List[_Chunk]:
    """The sweep cut into chunks of ``size`` consecutive runs."""
    return [
        _Chunk(
            spec=spec,
            overrides={name: values[start : start + size] for name, values in arrays.items()},
            seeds=None if seeds is None else seeds[start : start + size],
            runs=min(start + size, runs) - start,
            first_run=start,
            traced_runs=traced_runs,
            threads=threads,
            engine=engine,
        )
        for start in range(0, runs, size)
    ]


def _run_chunk(chunk: _Chunk) -> Dict[str, Any]:
    """What an executor's worker runs (a module-level function, so that it pickles); the
    chunk's cancellation is its progress callback, so an interrupted sweep stops it."""
    return chunk.run(chunk.cancellation)


class _Progress:
    """A tqdm bar that appears only for sweeps longer than :data:`PROGRESS_DELAY`."""

    def __init__(self, total: int, enabled: bool, label: str) -> None:
        self.bar: Any = None
        #: Runs done so far (shown or not).
        self.count = 0
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, delay=PROGRESS_DELAY, unit="run", desc=label, leave=False)

    def update_to(self, done: int) -> None:
        self.count = done
        if self.bar is not None:
            self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@overload
def sweep(
    scenario: Scenario,
    *,
    theta_p: Any = None,
    seeds: Any = None,
    overrides: Optional[Mapping[str, Any]] = None,
    executor: Optional[concurrent.futures.Executor] = None,
    progress: bool = True,
    threads: Optional[int] = None,
    chunk_size: Optional[int] = None,
    traces: int = 0,
    label: Optional[str] = None,
    engine: str = "auto",
    store: None = None,
) -> SweepResult: ...


@overload
def sweep(
    scenario: Scenario,
    *,
    theta_p: Any = None,
    seeds: Any = None,
    overrides: Optional[Mapping[str, Any]] = None,
    executor: Optional[concurrent.futures.Executor] = None,
    progress: bool = True,
    threads: Optional[int] = None,
    chunk_size: Optional[int] = None,
    traces: int = 0,
    label: Optional[str] = None,
    engine: str = "auto",
    store: StorePath,
) -> StoredSweep: ...


def sweep(
    scenario: Scenario,
    *,
    theta_p: Any = None,
    seeds: Any = None,
    overrides: Optional[Mapping[str, Any]] = None,
    executor: Optional[concurrent.futures.Executor] = None,
    progress: bool = True,
    threads: Optional[int] = None,
    chunk_size: Optional[int] = None,
    traces: int = 0,
    label: Optional[str] = None,
    engine: str = "auto",
    store: Optional[StorePath] = None,
) -> Union[SweepResult, StoredSweep]:
    """Runs ``scenario`` once per row of the varied fields.

    Parameters
    ----------
    scenario : Scenario
        The base scenario; every run is this scenario with its row of the varied fields.
    theta_p : array_like, shape (R, n), optional
        Constant plant parameters per run (replacing the plant's theta, signals included),
        e.g. from :func:`mmac.sampling.uniform_box`. The same as ``overrides["plant.theta"]``.
        For an input-output scenario (a :class:`mmac.TransferFunctionPlant`) each row is the
        plant's coefficient vector ``[numerator (m + 1); denominator[1:] (n)]``, shape (R, n +
        m + 1) (:func:`mmac.placement.coefficient_vector`); ``controller.models`` is then (R,
        N, n + m + 1) and ``controller.theta0`` (first level's ``initial``) (R, n + m + 1), the
        same coefficient vectors. Their untraced runs share the ensemble kernel too, except
        those of the algebraic estimator.
    seeds : int or sequence of int, optional
        Measurement noise seeds (the scenario must have ``measurement_noise``): one per run, or
        one base seed from which run i's seed is :func:`mmac.noise.derive_seed` (base, i), the
        same whatever the chunking or executor. ``result.inputs["measurement_noise.seed"]``
        holds them.
    overrides : mapping of str to array_like, optional
        Dotted field (a key of :data:`SWEEP_FIELDS`) -> values, shape (R, ...) with the field's
        shape per run (``controller.models``: (R, N, n)).
    executor : concurrent.futures.Executor, optional
        Where to run the chunks (e.g. a Dask client's ``get_executor()``); the chunks carry
        the scenario as plain data. Locally (default) one call runs on all cores.
    progress : bool
        Show a tqdm progress bar for sweeps that take longer than a second.
    threads : int, optional
        Threads of each chunk's Rust call (default: all cores locally, 1 under an executor).
    chunk_size : int, optional
        Runs per chunk (default: all runs locally; about 4 chunks per executor worker).
    traces : int
        The first ``traces`` runs keep their recorded trajectories (``result.traces``).
    label : str, optional
        A name for plots and tables (default: the controller's kind).
    engine : {"auto", "scalar"}
        ``"auto"`` advances groups of 8 runs in lockstep in SIMD lanes where the runs allow it
        (bank controllers with the differential alpha law, RK4, one step count, untraced; the
        best of AVX-512, AVX2 and baseline x86-64 for this CPU, chosen at run time) and the
        others one by one; ``"scalar"`` runs every run on its own. Both give the same numbers
        bit for bit.
    store : str or os.PathLike, optional
        A folder to keep the sweep in as it runs (needs pyarrow): every finished chunk
        (``chunk_size`` runs, default :data:`STORE_CHUNK_RUNS`) is written as a Parquet file
        at once, so memory stays bounded whatever the run count and an interruption loses
        only the chunks in flight. The same call again resumes: it computes only the chunks
        not stored. A folder holding a different sweep (another scenario, inputs, seeds or
        mmac version) is refused. Returns a :class:`~mmac.sweep.store.StoredSweep`, read
        lazily; see :mod:`mmac.sweep.store`.

    Returns
    -------
    SweepResult, or StoredSweep with ``store``

    Raises
    ------
    ConfigurationError
        For a bad scenario, field, shape or value, naming it (``overrides["controller.gamma"]``,
        or ``runs[17].controller.gamma`` when the Rust validation of run 17 refuses it).
    KeyboardInterrupt
        On Ctrl-C, within about a second: chunks not started are cancelled, and those
        running on an executor's workers (threads, processes, Dask workers on this machine)
        are stopped through a cancellation flag before it propagates; no thread is left
        running.
    """
    if not isinstance(scenario, Scenario):
        raise fail("scenario", f"expected mmac.Scenario, got {type(scenario).__name__}")
    if not isinstance(engine, str) or engine not in ENGINES:
        raise fail("engine", f"expected one of {', '.join(ENGINES)}, got {engine!r:.60}")
    if label is not None and not isinstance(label, str):
        raise fail("label", f"expected a string or None, got {type(label).__name__}")
    if seeds is not None and scenario.measurement_noise is None:
        raise fail("seeds", "the scenario has no measurement noise, so there is nothing to seed")
    seed_list = seeds is not None and not isinstance(seeds, (int, np.integer))
    one_dimensional = isinstance(seeds, (list, tuple)) or (isinstance(seeds, np.ndarray) and seeds.ndim == 1)
    if seed_list and (not one_dimensional or len(seeds) == 0):
        raise fail("seeds", f"expected one integer or a non-empty sequence of integers, got {seeds!r:.60}")
    if executor is not None and not callable(getattr(executor, "submit", None)):
        raise fail(
            "executor", f"expected a concurrent.futures.Executor (with submit), got {type(executor).__name__}"
        )
    spec = _spec.encode_any(scenario)
    arrays: Dict[str, np.ndarray]
    if theta_p is None and not overrides and seed_list:
        arrays, runs = {}, len(seeds)  # only the noise varies
    else:
        arrays, runs = _collect_overrides(spec, theta_p, overrides)
    run_seeds = _run_seeds(seeds, runs)
    # More traces than runs keeps every run's (the core's integers need not hold the excess).
    traced = min(integer(traces, "traces", 0), runs)
    if store is not None and traced:
        raise fail(
            "traces",
            "a stored sweep keeps no traces; give traces to its load(traces=...), which runs them again",
        )
    thread_count = _threads(threads)
    size = integer(chunk_size, "chunk_size", 1) if chunk_size is not None else None
    workers = _workers_of(executor) if executor is not None else 1
    if size is None and executor is not None:
        size = max(1, math.ceil(runs / (4 * workers)))
    if size is None:
        size = runs
    if store is not None:
        size = size if chunk_size is not None else min(size, STORE_CHUNK_RUNS)
    window = 2 * workers if executor is not None else 1
    # What the call holds at once: every run's results, or with a store the chunks in flight.
    held = runs if store is None else min(runs, size * window)
    _check_memory(
        scenario,
        arrays,
        held,
        traced,
        "theta_p" if theta_p is not None else "overrides" if arrays else "seeds",
    )
    if executor is not None or size < runs:
        # One call validates a whole local sweep before it runs; chunks validate only their
        # own runs, so the core checks every run here first: a bad row fails at once.
        _core.validate_batch(spec, arrays, runs)
    name = label or _default_label(scenario)
    stored: Optional[SweepStore] = None
    if store is not None:
        manifest = Manifest(
            key=sweep_key(spec, arrays, run_seeds),
            version=_core.__version__,
            runs=runs,
            chunk_size=size,
            label=name,
            inputs={field: tuple(values.shape[1:]) for field, values in arrays.items()},
            seeded=run_seeds is not None,
        )
        stored = SweepStore.open_or_create(store, manifest, chunk_given=chunk_size is not None)
        size = stored.manifest.chunk_size
    chunks = _chunks(
        spec, arrays, run_seeds, runs, size, traced, thread_count or (1 if executor else 0), engine
    )
    parts: Dict[int, Dict[str, Any]] = {}
    resumed = 0
    if stored is None:

        def keep(chunk: _Chunk, part: Dict[str, Any]) -> None:
            parts[chunk.first_run] = part

    else:
        missing = set(stored.missing())
        resumed = len(chunks) - len(missing)
        chunks = [chunk for chunk in chunks if chunk.first_run in missing]
        writer = stored

        def keep(chunk: _Chunk, part: Dict[str, Any]) -> None:
            writer.write(chunk.first_run, part, arrays, run_seeds)

    bar = _Progress(runs, progress, name)
    bar.update_to(runs - sum(chunk.runs for chunk in chunks))
    started = time.perf_counter()
    try:
        if executor is None:
            _run_local(chunks, bar, keep)
        else:
            _run_on(executor, chunks, bar, keep, window)
    finally:
        bar.close()
    wall_time = time.perf_counter() - started
    if stored is not None:
        return StoredSweep(stored.root, stored.manifest, scenario, len(chunks), resumed, wall_time, name)
    merged = _merge([parts[first] for first in sorted(parts)])
    inputs: Dict[str, np.ndarray] = dict(arrays)
    if run_seeds is not None:
        inputs[SEED_FIELD] = run_seeds
    family = OutputResult if scenario.is_output else Result
    trace_results: List[Union[Result, OutputResult]] = [
        family(scenario_for_run(scenario, inputs, i), data, "rust")
        for i, data in enumerate(merged.pop("traces"))
    ]
    return SweepResult(
        scenario=scenario,
        inputs=inputs,
        data=merged,
        traces=trace_results,
        wall_time=wall_time,
        label=name,
    )


def _default_label(scenario: Scenario) -> str:
    controller = scenario.controller
    if isinstance(controller, (SecondLevel, OutputSecondLevel)):
        kind = (
            "adaptive"
            if all(controller.adaptive_mask)
            else "fixed"
            if not any(controller.adaptive_mask)
            else "hybrid"
        )
        io = ", input-output" if isinstance(controller, OutputSecondLevel) else ""
        return f"second level{io} ({kind} models)"
    if isinstance(controller, OutputIndirectMRAC):
        return "first level (input-output)"
    if isinstance(controller, SwitchingTuning):
        return "switching and tuning"
    if isinstance(controller, IndirectMRAC):
        return "first level (indirect)"
    if isinstance(controller, DirectMRAC):
        return "first level (direct)"
    return type(controller).__name__


def _run_local(
    chunks: Sequence[_Chunk], bar: _Progress, keep: Callable[[_Chunk, Dict[str, Any]], None]
) -> None:
    """The chunks one after the other in this process, each on all its threads; Ctrl-C
    reaches the core directly (this is the main thread)."""
    for chunk in chunks:

        def report(done: int, start: int = bar.count) -> None:
            bar.update_to(start + done)

        keep(chunk, chunk.run(report))


def _run_on(
    executor: concurrent.futures.Executor,
    chunks: Sequence[_Chunk],
    bar: _Progress,
    keep: Callable[[_Chunk, Dict[str, Any]], None],
    window: int,
) -> None:
    """The chunks on an executor's workers, at most ``window`` submitted at a time (so that
    finished results do not pile up and an interrupt has little to cancel), each kept as it
    completes. On any exception here (Ctrl-C included) the chunks not started are cancelled
    and those running are stopped through their cancellation before it propagates."""
    cancellation = Cancellation()
    queue = [replace(chunk, cancellation=cancellation) for chunk in reversed(chunks)]
    running: Dict[concurrent.futures.Future[Dict[str, Any]], _Chunk] = {}
    done = bar.count
    try:
        while queue or running:
            while queue and len(running) < window:
                chunk = queue.pop()
                running[executor.submit(_run_chunk, chunk)] = chunk
            finished, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
            for future in finished:
                chunk = running.pop(future)
                keep(chunk, future.result())
                done += chunk.runs
                bar.update_to(done)
    except BaseException:
        stop(running, cancellation)
        raise


def _workers_of(executor: concurrent.futures.Executor) -> int:
    """How many chunks an executor runs at once: a Dask client's threads over all its
    workers, a pool's workers, or this machine's cores."""
    client = getattr(executor, "_client", None)
    if client is not None and hasattr(client, "nthreads"):
        try:
            result: int = max(1, sum(client.nthreads().values()))
            return result
        except Exception:  # a client that cannot answer: fall back below
            pass
    return getattr(executor, "_max_workers", None) or os.cpu_count() or 2


def _merge(parts: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    merged: Dict[str, Any] = {}
    for key in (*METRIC_NAMES, "failure_time", "wall_time", "steps", "success", "ensemble"):
        merged[key] = np.concatenate([np.asarray(part[key]) for part in parts])
    merged["message"] = [m for part in parts for m in part["message"]]
    merged["traces"] = [t for part in parts for t in part["traces"]]
    return merged


def compare(
    scenarios: Mapping[str, Scenario],
    *,
    theta_p: Any = None,
    overrides: Optional[Mapping[str, Any]] = None,
    **options: Any,
) -> Comparison:
    """Runs each named scenario (typically the same plant with different controllers) over the
    same variations, with the same :func:`sweep` options.

    >>> import mmac
    >>> from mmac.experiments import example1, example1_controllers
    >>> methods = {name: example1(c, t_final=2.0) for name, c in example1_controllers().items()}
    >>> table = mmac.compare(methods, theta_p=[[5.0, 3.0], [4.0, 2.0]], progress=False)
    >>> sorted(table.results)
    ['first level (indirect)', 'second level, adaptive models', 'second level, fixed models']

    Returns
    -------
    Comparison
        ``results`` (name -> SweepResult), ``to_pandas()`` (one table, a ``method`` column),
        ``summary()``, ``plot()``.
    """
    if not hasattr(scenarios, "items") or not scenarios:
        raise fail("scenarios", "expected a non-empty mapping of name -> mmac.Scenario")
    # Every method's inputs are checked (by the core, run by run) before any runs, so a method
    # that cannot take a varied field or value fails at once, not after the others have run.
    for name, scenario in scenarios.items():
        if not isinstance(scenario, Scenario):
            raise fail(f"scenarios[{name!r}]", f"expected mmac.Scenario, got {type(scenario).__name__}")
        if theta_p is not None or overrides:
            spec = _spec.encode_any(scenario)
            arrays, runs = _collect_overrides(spec, theta_p, overrides)
            _core.validate_batch(spec, arrays, runs)
    folders = _method_stores(options.pop("store", None), [str(name) for name in scenarios])
    results = {
        str(name): sweep(
            scenario, theta_p=theta_p, overrides=overrides, label=str(name), store=folder, **options
        )
        for (name, scenario), folder in zip(scenarios.items(), folders)
    }
    return Comparison(results)


#: The file of a comparison's store folder that lists its methods' stores.
COMPARISON_INDEX = "comparison.json"


def _method_stores(store: Optional[StorePath], names: Sequence[str]) -> List[Optional[pathlib.Path]]:
    """The store folder of each method of a comparison stored at ``store``: one sub-folder per
    method, listed in ``comparison.json``; a folder listing other methods is refused."""
    if store is None:
        return [None] * len(names)
    root = store_folder(store)
    folders = {
        name: f"{i:02d}-{re.sub(r'[^A-Za-z0-9._-]+', '-', name).strip('-')}" for i, name in enumerate(names)
    }
    index = root / COMPARISON_INDEX
    try:
        if index.exists():
            listed = json.loads(index.read_text(encoding="utf-8"))
            if listed != folders:
                raise fail(
                    "store",
                    f"{str(root)!r} holds a comparison of other methods ({', '.join(listed)}); "
                    "give another folder or delete it",
                )
        else:
            if root.exists() and (not root.is_dir() or any(root.iterdir())):
                raise fail("store", f"{str(root)!r} exists and is not an mmac comparison store")
            root.mkdir(parents=True, exist_ok=True)
            index.write_text(json.dumps(folders, indent=2) + "\n", encoding="utf-8")
    except OSError as error:
        raise fail("store", f"cannot write to {str(root)!r}: {error.strerror or error}") from None
    except ValueError as error:
        if isinstance(error, ConfigurationError):
            raise
        raise fail("store", f"{str(index)!r} is not a readable comparison index: {error}") from None
    return [root / folders[name] for name in names]


def simulate_many(
    scenarios: Sequence[Scenario],
    *,
    threads: Optional[int] = None,
    raise_on_failure: bool = False,
    progress: bool = False,
) -> List[Union[Result, OutputResult]]:
    """Runs arbitrary scenarios (any sizes, any controllers, either family) on a thread pool, each with its
    whole record; returns the results in the order given. The Rust core releases the
    interpreter lock, so the threads run in parallel.

    Parameters
    ----------
    scenarios : sequence of Scenario
    threads : int, optional
        Worker threads (default: one per core).
    raise_on_failure : bool
        As in :func:`mmac.simulate`; by default a diverged run is returned with
        ``success=False``.
    progress : bool
        A tqdm bar (after a second).
    """
    items = list(scenarios)
    for i, scenario in enumerate(items):
        if not isinstance(scenario, Scenario):
            raise fail(f"scenarios[{i}]", f"expected mmac.Scenario, got {type(scenario).__name__}")
    workers = integer(threads, "threads", 1) if threads is not None else (os.cpu_count() or 1)
    bar = _Progress(len(items), progress, "simulate_many")
    # The worker threads never see Ctrl-C; the cancellation (their runs' poll) stops them.
    cancellation = Cancellation()

    def one(scenario: Scenario) -> Union[Result, OutputResult]:
        return run(scenario, raise_on_failure=raise_on_failure, poll=cancellation)

    results: List[Optional[Union[Result, OutputResult]]] = [None] * len(items)
    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(one, s): i for i, s in enumerate(items)}
            try:
                for count, future in enumerate(concurrent.futures.as_completed(futures), start=1):
                    results[futures[future]] = future.result()
                    bar.update_to(count)
            except BaseException:
                stop(futures, cancellation)
                raise
    finally:
        bar.close()
    return [r for r in results if r is not None]


def simulate_many_state(scenarios: Sequence[Scenario], **options: Any) -> List[Result]:
    """:func:`simulate_many` of state-feedback scenarios, typed as such (what the experiments
    call); an input-output scenario among them is refused, naming it."""
    for i, scenario in enumerate(scenarios):
        if isinstance(scenario, Scenario) and scenario.is_output:
            raise fail(f"scenarios[{i}]", "expected a state-feedback scenario (an mmac.Plant)")
    return cast(List[Result], simulate_many(scenarios, **options))
