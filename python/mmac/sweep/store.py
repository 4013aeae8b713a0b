"""Sweeps kept on disk as they run: ``mmac.sweep(..., store=PATH)``.

A store is a folder: ``manifest.json`` (what sweep it holds: a key, the run count, the chunk
size, the shapes of the varied inputs) and ``chunks/chunk-<first run>.parquet``, one Parquet
file per finished chunk (its runs' varied inputs, seeds and metrics, one row per run), written
under a temporary name and renamed into place, so that a file is either whole or absent
whatever stops the process. Calling the same sweep again reads which chunks are there and
computes only the others; a different sweep on the same folder is refused.

Parquet through pyarrow, rather than zarr: a sweep's result is a table (numbers, flags and one
message string per run), which Parquet stores by column with its types; pandas, Dask and
pyarrow read the folder as one table without loading it (``read_parquet`` on the chunk files),
and one metric is read without the others.

The key is a SHA-256 of what decides the numbers: the mmac version, the scenario's
specification (as the core receives it), the varied inputs (names, shapes, bytes) and the
seeds. The engine, the thread count and the executor are not in it: they never change a
number.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import tempfile
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .. import _core
from ..errors import ConfigurationError
from ..model._validate import fail, integer
from .budget import BYTES_PER_RUN, require_within_budget
from .result import METRIC_NAMES, QUANTILES, SweepResult, input_column_names, input_columns, summarize
from .runs import SEED_FIELD, scenario_for_run

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure

    from ..model.scenario import Scenario
    from ..output_result import OutputResult
    from ..result import Result

__all__ = ["FORMAT", "StoredSweep", "SweepStore", "open_store", "store_folder", "sweep_key"]

#: The layout version of a store folder (in its manifest).
FORMAT = 1
MANIFEST = "manifest.json"
CHUNKS = "chunks"

#: The per-run columns every chunk file has besides the varied inputs, in order.
OUTCOME_COLUMNS: Tuple[str, ...] = (
    *METRIC_NAMES,
    "success",
    "message",
    "failure_time",
    "steps",
    "wall_time",
    "ensemble",
)


def _require_pyarrow() -> Any:
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        raise fail("store", "a stored sweep needs pyarrow: pip install pyarrow (or mmac[store])") from None
    return pyarrow


def sweep_key(spec: Mapping[str, Any], inputs: Mapping[str, np.ndarray], seeds: Optional[np.ndarray]) -> str:
    """The SHA-256 (hex) of what decides a sweep's numbers: the mmac version, the scenario's
    specification, every varied input (name, shape, bytes) and the seeds."""
    digest = hashlib.sha256()
    digest.update(f"mmac {_core.__version__}\n".encode())
    digest.update(json.dumps(spec, sort_keys=True, allow_nan=True).encode())
    for name in sorted(inputs):
        values = np.ascontiguousarray(inputs[name], dtype=float)
        digest.update(f"\n{name} {values.shape}\n".encode())
        digest.update(values.tobytes())
    if seeds is not None:
        digest.update(b"\nseeds\n")
        digest.update(np.ascontiguousarray(seeds, dtype=np.uint64).tobytes())
    return digest.hexdigest()


@dataclass(frozen=True)
class Manifest:
    """What a store holds. ``inputs``: each varied field's shape per run; ``seeded``: whether
    the runs carry measurement noise seeds."""

    key: str
    version: str
    runs: int
    chunk_size: int
    label: str
    inputs: Dict[str, Tuple[int, ...]]
    seeded: bool

    def to_json(self) -> str:
        return (
            json.dumps(
                {
                    "format": FORMAT,
                    "key": self.key,
                    "mmac": self.version,
                    "runs": self.runs,
                    "chunk_size": self.chunk_size,
                    "label": self.label,
                    "inputs": {name: list(shape) for name, shape in self.inputs.items()},
                    "seeded": self.seeded,
                },
                indent=2,
            )
            + "\n"
        )

    @classmethod
    def read(cls, path: pathlib.Path) -> Manifest:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            if data.get("format") != FORMAT:
                raise ValueError(f"format {data.get('format')!r}, this mmac reads {FORMAT}")
            return cls(
                key=str(data["key"]),
                version=str(data["mmac"]),
                runs=int(data["runs"]),
                chunk_size=int(data["chunk_size"]),
                label=str(data["label"]),
                inputs={str(k): tuple(int(d) for d in v) for k, v in data["inputs"].items()},
                seeded=bool(data["seeded"]),
            )
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
            raise fail("store", f"{str(path)!r} is not a readable mmac sweep manifest: {error}") from None

    def chunk_starts(self) -> range:
        return range(0, self.runs, self.chunk_size)


def store_folder(path: Any) -> pathlib.Path:
    """A store folder as an absolute path (``~`` expanded), so that a StoredSweep still finds
    it after the working directory changes."""
    if isinstance(path, (bytes, bool)) or not isinstance(path, (str, os.PathLike)):
        raise fail("store", f"expected a folder path, got {type(path).__name__}")
    return pathlib.Path(path).expanduser().absolute()


def _write_atomically(path: pathlib.Path, write: Any) -> None:
    """``write(temporary path)``, flushed to the disk, then a rename onto ``path``: the file is
    whole or absent, even after a power cut (without the flush the rename could reach the disk
    before the data, leaving a truncated file under the final name)."""
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(descriptor)
    try:
        write(temporary)
        with open(temporary, "rb") as written:
            os.fsync(written.fileno())
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


class SweepStore:
    """The folder of one stored sweep, for the runner: which chunks are done, and writing one."""

    def __init__(self, root: pathlib.Path, manifest: Manifest) -> None:
        self.root = root
        self.manifest = manifest

    @classmethod
    def open_or_create(cls, path: Any, manifest: Manifest, chunk_given: bool) -> SweepStore:
        """The store at ``path`` for the sweep ``manifest`` describes: created if the folder is
        absent or empty; reopened (to resume) if it holds this sweep, with its own chunk size
        unless another was asked for; refused if it holds anything else."""
        _require_pyarrow()
        root = store_folder(path)
        manifest_path = root / MANIFEST
        if manifest_path.exists():
            stored = Manifest.read(manifest_path)
            if stored.key != manifest.key or stored.runs != manifest.runs:
                raise fail(
                    "store",
                    f"{str(root)!r} holds a different sweep ({stored.runs} runs of {stored.label!r}, "
                    f"mmac {stored.version}, key {stored.key[:12]}); give another folder or delete it",
                )
            if chunk_given and stored.chunk_size != manifest.chunk_size:
                raise fail(
                    "chunk_size",
                    f"the store {str(root)!r} was written in chunks of {stored.chunk_size} runs, "
                    f"got {manifest.chunk_size}; leave chunk_size out to resume it",
                )
            return cls(root, stored)
        try:
            if root.exists() and (not root.is_dir() or any(root.iterdir())):
                raise fail("store", f"{str(root)!r} exists and is not an mmac sweep store (no {MANIFEST})")
            (root / CHUNKS).mkdir(parents=True, exist_ok=True)
            _write_atomically(manifest_path, lambda p: pathlib.Path(p).write_text(manifest.to_json()))
        except OSError as error:
            raise fail("store", f"cannot write to {str(root)!r}: {error.strerror or error}") from None
        return cls(root, manifest)

    def chunk_path(self, first_run: int) -> pathlib.Path:
        return self.root / CHUNKS / f"chunk-{first_run:012d}.parquet"

    def missing(self) -> List[int]:
        """The first runs of the chunks not yet stored."""
        return [start for start in self.manifest.chunk_starts() if not self.chunk_path(start).exists()]

    def write(
        self, first_run: int, part: Mapping[str, Any], inputs: Mapping[str, np.ndarray], seeds: Any
    ) -> None:
        """Stores one finished chunk: its rows of ``inputs`` (the whole sweep's arrays) and
        ``seeds``, and the core's per-run outcomes ``part``."""
        pyarrow = _require_pyarrow()
        runs = len(part["success"])
        rows = slice(first_run, first_run + runs)
        columns: Dict[str, Any] = {"run": np.arange(first_run, first_run + runs, dtype=np.int64)}
        columns.update(input_columns({name: values[rows] for name, values in inputs.items()}, runs))
        if seeds is not None:
            columns[SEED_FIELD] = np.asarray(seeds[rows], dtype=np.uint64)
        for name in OUTCOME_COLUMNS:
            columns[name] = part[name] if name == "message" else np.asarray(part[name])
        columns["steps"] = columns["steps"].astype(np.int64)  # as SweepResult.steps
        table = pyarrow.table(columns)
        try:
            _write_atomically(self.chunk_path(first_run), lambda p: pyarrow.parquet.write_table(table, p))
        except OSError as error:
            reason = error.strerror or error
            raise fail("store", f"cannot write a chunk to {str(self.root)!r}: {reason}") from None


def open_store(path: Any, scenario: Optional[Scenario] = None) -> StoredSweep:
    """The sweep stored at ``path``, opened lazily (nothing is read until asked for).

    Parameters
    ----------
    path : str or os.PathLike
        A folder written by ``mmac.sweep(..., store=path)``.
    scenario : Scenario, optional
        The sweep's base scenario: needed only for :meth:`StoredSweep.scenario_of`, the traces
        and :meth:`StoredSweep.load`.
    """
    _require_pyarrow()
    root = store_folder(path)
    if not (root / MANIFEST).exists():
        raise fail("store", f"{str(root)!r} is not an mmac sweep store (no {MANIFEST})")
    return StoredSweep(root, Manifest.read(root / MANIFEST), scenario)


class _LazyColumns(Mapping[str, np.ndarray]):
    """Columns of a store by name, each read from disk when asked for (and not kept); with
    ``completed`` (the success flags, shape (R,)), NaN for the runs that failed."""

    def __init__(self, sweep: StoredSweep, names: Sequence[str], completed: Optional[np.ndarray]) -> None:
        self._sweep, self._names, self._completed = sweep, tuple(names), completed

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._names:
            raise KeyError(name)
        values = self._sweep.column(name).astype(float)
        return values if self._completed is None else np.where(self._completed, values, np.nan)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


class StoredSweep:
    """A sweep kept on disk (from ``mmac.sweep(..., store=PATH)`` or :func:`open_store`),
    read lazily: a column at a time, or as a pandas or Dask table.

    It answers the questions of :class:`~mmac.SweepResult` that need one column at a time
    (``summary``, ``plot``, ``success``, ``metrics[name]``) without holding the rest, so a
    Comparison of stored sweeps stays within memory whatever the run count.

    Attributes
    ----------
    path : pathlib.Path
        The store folder.
    runs : int
    label : str
    scenario : Scenario or None
        The base scenario, if known.
    computed_chunks, resumed_chunks : int
        Chunks this call computed and found already stored (0 and 0 for :func:`open_store`).
    wall_time : float
        Seconds the call that returned it took (0 for :func:`open_store`).
    """

    def __init__(
        self,
        root: pathlib.Path,
        manifest: Manifest,
        scenario: Optional[Scenario],
        computed_chunks: int = 0,
        resumed_chunks: int = 0,
        wall_time: float = 0.0,
        label: Optional[str] = None,
    ) -> None:
        self.path = root
        self._manifest = manifest
        self.runs = manifest.runs
        self.label = manifest.label if label is None else label
        self.scenario = scenario
        self.computed_chunks = computed_chunks
        self.resumed_chunks = resumed_chunks
        self.wall_time = wall_time
        self.metrics: Mapping[str, np.ndarray] = _LazyColumns(self, METRIC_NAMES, completed=None)
        self._store = SweepStore(root, manifest)

    def __len__(self) -> int:
        return self.runs

    @property
    def complete(self) -> bool:
        """Whether every chunk is stored."""
        return not self._store.missing()

    def files(self) -> List[pathlib.Path]:
        """The chunk files, in run order; refuses an incomplete store."""
        missing = self._store.missing()
        if missing:
            raise fail(
                "store",
                f"{str(self.path)!r} is missing {len(missing)} of "
                f"{len(self._manifest.chunk_starts())} chunks (first at run {missing[0]}); "
                "run the same sweep with store= again to finish it",
            )
        return [self._store.chunk_path(start) for start in self._manifest.chunk_starts()]

    def column(self, name: str) -> np.ndarray:
        """One per-run column over all runs, shape (R,), read from every chunk file."""
        import pyarrow.parquet as pq

        parts = [pq.read_table(path, columns=[name]).column(0).to_numpy() for path in self.files()]
        return np.concatenate(parts) if parts else np.empty(0)

    @property
    def success(self) -> np.ndarray:
        return self.column("success").astype(bool)

    def completed_metrics(self) -> Mapping[str, np.ndarray]:
        """As :meth:`SweepResult.completed_metrics`, each metric read when asked for (the
        success flags once, here)."""
        return _LazyColumns(self, METRIC_NAMES, completed=self.success)

    def summary(self, quantiles: Sequence[float] = QUANTILES) -> Dict[str, Dict[str, float]]:
        """As :meth:`SweepResult.summary`, reading one metric at a time."""
        success = self.success
        return summarize(_LazyColumns(self, METRIC_NAMES, completed=success), success, quantiles)

    def plot(self, metrics: Optional[Sequence[str]] = None, figsize: Any = None) -> Figure:
        from ..plotting import plot_sweeps

        return plot_sweeps({self.label: self}, metrics=metrics, figsize=figsize)

    def to_pandas(self, columns: Optional[Sequence[str]] = None) -> pd.DataFrame:
        """The runs as one pandas table (index ``run``), as :meth:`SweepResult.to_pandas`
        gives it, with ``ensemble`` and any seeds; ``columns`` reads only those."""
        import pyarrow
        import pyarrow.parquet as pq

        wanted = None if columns is None else ["run", *columns]
        table = pyarrow.concat_tables([pq.read_table(path, columns=wanted) for path in self.files()])
        return table.to_pandas().set_index("run")

    def to_dask(self, columns: Optional[Sequence[str]] = None) -> Any:
        """A lazy Dask dataframe over the chunk files (one partition per chunk, index
        ``run``). Needs ``dask[dataframe]``."""
        try:
            import dask.dataframe as dd
        except ImportError:
            raise ConfigurationError(
                "to_dask needs dask.dataframe: pip install 'dask[dataframe]'", field="store"
            ) from None
        wanted = None if columns is None else list(columns)
        return dd.read_parquet([str(p) for p in self.files()], columns=wanted, index="run")

    def to_xarray(self) -> Any:
        """As :meth:`SweepResult.to_xarray` (reads every column). Needs xarray."""
        from ..interop.labelled import sweep_dataset

        return sweep_dataset(self, self.inputs())

    def inputs(self) -> Dict[str, np.ndarray]:
        """The varied inputs with their shapes (R, ...), read from the store."""
        shapes = self._manifest.inputs
        columns = [column for name, shape in shapes.items() for column in input_column_names(name, shape)]
        frame = self.to_pandas([*columns, *([SEED_FIELD] if self._manifest.seeded else [])])
        arrays: Dict[str, np.ndarray] = {
            name: frame[input_column_names(name, shape)].to_numpy(dtype=float).reshape((self.runs, *shape))
            for name, shape in shapes.items()
        }
        if self._manifest.seeded:
            arrays[SEED_FIELD] = frame[SEED_FIELD].to_numpy(dtype=np.uint64)
        return arrays

    def scenario_of(self, run: int) -> Scenario:
        """The scenario of run ``run`` (needs the base scenario)."""
        return scenario_for_run(self._base(), self.inputs(), run)

    def _base(self) -> Scenario:
        if self.scenario is None:
            raise fail("scenario", "this stored sweep was opened without its base scenario")
        return self.scenario

    def load(self, traces: int = 0) -> SweepResult:
        """The whole sweep in memory as a :class:`~mmac.SweepResult` (refused past the memory
        budget). ``traces``: the first runs to simulate again with their records (a sweep and
        :func:`mmac.simulate` give the same numbers bit for bit)."""
        from ..simulation import simulate

        require_within_budget(
            self.runs * BYTES_PER_RUN, f"loading a stored sweep of {self.runs} runs", "store"
        )
        base = self._base()
        frame = self.to_pandas(list(OUTCOME_COLUMNS))
        data: Dict[str, Any] = {name: frame[name].to_numpy() for name in OUTCOME_COLUMNS}
        data["message"] = list(frame["message"])
        inputs = self.inputs()
        replayed: List[Union[Result, OutputResult]] = [
            simulate(scenario_for_run(base, inputs, run), raise_on_failure=False)
            for run in range(min(integer(traces, "traces", 0), self.runs))
        ]
        return SweepResult(base, inputs, data, replayed, self.wall_time, self.label)

    def _repr_html_(self) -> str:
        from ..display import incomplete_store_html, sweep_html

        missing = len(self._store.missing())
        if missing:  # an interrupted sweep is when one looks
            return incomplete_store_html(self, missing, len(self._manifest.chunk_starts()))
        return sweep_html(self)

    def __repr__(self) -> str:
        state = "complete" if self.complete else "incomplete"
        return f"StoredSweep(label={self.label!r}, runs={self.runs}, {state}, path={str(self.path)!r})"
