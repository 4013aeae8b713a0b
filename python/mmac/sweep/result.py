"""The results of many runs: :class:`SweepResult` (one sweep) and :class:`Comparison` (several
sweeps over the same variations)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .. import _core
from .runs import scenario_for_run

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure

    from ..model.scenario import Scenario
    from ..output_result import OutputResult
    from ..result import Result
    from .store import StoredSweep

__all__ = [
    "METRIC_NAMES",
    "AnySweep",
    "Comparison",
    "SweepResult",
    "input_column_names",
    "input_columns",
    "summarize",
]

#: The per-run metrics of a sweep, computed at every step: the core's list, which the fields
#: of :class:`mmac.Metrics` follow.
METRIC_NAMES: Tuple[str, ...] = tuple(_core.METRIC_NAMES)

#: Quantiles of :meth:`SweepResult.summary`.
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)


def input_column_names(name: str, shape: Tuple[int, ...]) -> List[str]:
    """The table columns of a varied input of per-run shape ``shape``: its name for one
    number per run, else one column per entry (``plant.theta[0]``, ``controller.models[1][0]``)."""
    if not shape:
        return [name]
    return [name + "".join(f"[{i}]" for i in index) for index in np.ndindex(*shape)]


def input_columns(inputs: Mapping[str, np.ndarray], runs: int) -> Dict[str, np.ndarray]:
    """The varied inputs (shape (R, ...) each) as table columns of shape (R,)."""
    columns: Dict[str, np.ndarray] = {}
    for name, values in inputs.items():
        flat = values.reshape(runs, -1)
        for k, column in enumerate(input_column_names(name, values.shape[1:])):
            columns[column] = flat[:, k]
    return columns


def summarize(
    completed: Mapping[str, np.ndarray], success: np.ndarray, quantiles: Sequence[float] = QUANTILES
) -> Dict[str, Dict[str, float]]:
    """The summary of :meth:`SweepResult.summary` from the completed metrics (NaN for failed
    runs; a mapping that may read each metric when asked) and the success flags (R,)."""
    runs = int(success.size)
    out: Dict[str, Dict[str, float]] = {}
    for name in completed:
        values = completed[name]
        finite = values[np.isfinite(values)]
        row = {"reached": finite.size / max(runs, 1)}
        row["mean"] = float(finite.mean()) if finite.size else float("nan")
        for q in quantiles:
            row[f"q{100 * q:g}"] = float(np.quantile(finite, q)) if finite.size else float("nan")
        out[name] = row
    out["success"] = {"fraction": float(success.mean()) if runs else float("nan")}
    return out


class SweepResult:
    """Per-run metrics of a sweep, as arrays of shape (R,).

    Attributes
    ----------
    ise, max_tracking_error, final_tracking_error, final_parameter_error,
    parameter_convergence_time, tracking_convergence_time : ndarray, shape (R,)
        As in :class:`mmac.Metrics` (NaN: not reached, or the run failed).
    metrics : dict of str to ndarray
        The same arrays by name.
    success : ndarray of bool, shape (R,)
    message : list of str
        "completed" or where and when the run diverged.
    failure_time : ndarray, shape (R,)
        When a failed run diverged (s); NaN for runs that completed.
    steps : ndarray of int, shape (R,)
    run_wall_time : ndarray, shape (R,)
        Seconds each run's loop took (for runs of the ensemble kernel: their group's loop).
    ensemble : ndarray of bool, shape (R,)
        Whether the run went through the SIMD ensemble kernel (the numbers are the same).
    inputs : dict of str to ndarray
        The varied fields, shape (R, ...) each.
    traces : list of Result (OutputResult for input-output scenarios)
        The recorded runs (the first ``traces`` of the sweep).
    scenario : Scenario
        The base scenario.
    wall_time : float
        Seconds the whole sweep took.
    label : str
    """

    def __init__(
        self,
        scenario: Scenario,
        inputs: Dict[str, np.ndarray],
        data: Dict[str, Any],
        traces: Sequence[Union[Result, OutputResult]],
        wall_time: float,
        label: str,
    ) -> None:
        self.scenario = scenario
        self.inputs = inputs
        self.metrics: Dict[str, np.ndarray] = {
            name: np.asarray(data[name], dtype=float) for name in METRIC_NAMES
        }
        self.ise = self.metrics["ise"]
        self.max_tracking_error = self.metrics["max_tracking_error"]
        self.final_tracking_error = self.metrics["final_tracking_error"]
        self.final_parameter_error = self.metrics["final_parameter_error"]
        self.parameter_convergence_time = self.metrics["parameter_convergence_time"]
        self.tracking_convergence_time = self.metrics["tracking_convergence_time"]
        self.success = np.asarray(data["success"], dtype=bool)
        self.message: List[str] = list(data["message"])
        self.failure_time = np.asarray(data["failure_time"], dtype=float)
        self.steps = np.asarray(data["steps"], dtype=np.int64)
        self.run_wall_time = np.asarray(data["wall_time"], dtype=float)
        self.ensemble = np.asarray(data.get("ensemble", np.zeros(self.success.size)), dtype=bool)
        self.traces = list(traces)
        self.wall_time = float(wall_time)
        self.label = label

    def __len__(self) -> int:
        return int(self.success.size)

    @property
    def runs(self) -> int:
        return len(self)

    def scenario_of(self, run: int) -> Scenario:
        """The scenario of run ``run`` (the base with its row of the varied fields)."""
        return scenario_for_run(self.scenario, self.inputs, run)

    def to_pandas(self, columns: Optional[Sequence[str]] = None) -> pd.DataFrame:
        """One row per run (index ``run``): the varied inputs (``plant.theta[0]``, ...), the
        metrics, ``success``, ``message``, ``failure_time``, ``steps``, ``wall_time``
        (``columns``: only those)."""
        import pandas as pd

        table: Dict[str, Any] = input_columns(self.inputs, len(self))
        table.update(self.metrics)
        table.update(
            success=self.success,
            message=self.message,
            failure_time=self.failure_time,
            steps=self.steps,
            wall_time=self.run_wall_time,
        )
        frame = pd.DataFrame(table, index=pd.RangeIndex(len(self), name="run"))
        return frame if columns is None else frame[list(columns)]

    def to_xarray(self) -> Any:
        """The runs as an xarray ``Dataset`` on the dimension ``run``: the metrics,
        ``success`` (int8 flag), ``message``, ``failure_time``, ``steps``, ``wall_time``, with
        the varied inputs as coordinates (``plant.theta`` on (run, parameter), ...); it
        round-trips through netCDF. Needs xarray."""
        from ..interop.labelled import sweep_dataset

        return sweep_dataset(self, self.inputs)

    def completed_metrics(self) -> Dict[str, np.ndarray]:
        """The metrics with NaN for every run that failed (a diverged run keeps the finite
        values it had when it stopped, which are not comparable with completed runs')."""
        return {name: np.where(self.success, values, np.nan) for name, values in self.metrics.items()}

    def summary(self, quantiles: Sequence[float] = QUANTILES) -> Dict[str, Dict[str, float]]:
        """Per metric, over the runs that completed (failed runs count as not reached):
        ``reached`` (the fraction of all runs with a finite value: converged, for the
        convergence times), ``mean`` and the ``quantiles`` of the finite values (keys
        ``q5``, ``q25``, ``q50``, ...; NaN if no run has a finite value); plus ``success``:
        ``{"fraction": ...}`` of runs that completed."""
        return summarize(self.completed_metrics(), self.success, quantiles)

    def plot(self, metrics: Optional[Sequence[str]] = None, figsize: Any = None) -> Figure:
        """The distribution (empirical CDF) of each metric; see
        :func:`mmac.plotting.plot_sweeps` to draw several sweeps on one figure."""
        from ..plotting import plot_sweeps

        return plot_sweeps({self.label: self}, metrics=metrics, figsize=figsize)

    def _repr_html_(self) -> str:
        from ..display import sweep_html

        return sweep_html(self)

    def __repr__(self) -> str:
        return (
            f"SweepResult(label={self.label!r}, runs={len(self)}, failed={int((~self.success).sum())}, "
            f"wall_time={self.wall_time:.3g} s)"
        )


#: A sweep's results in memory or on disk (``store=``): both answer ``summary``, ``plot``,
#: ``to_pandas``, ``completed_metrics`` and ``len``.
AnySweep = Union["SweepResult", "StoredSweep"]


class Comparison:
    """Several sweeps over the same variations, by name (from :func:`mmac.compare`); with
    ``store=`` its results are :class:`~mmac.sweep.store.StoredSweep` objects, read lazily."""

    def __init__(self, results: Mapping[str, AnySweep]) -> None:
        self.results: Dict[str, AnySweep] = dict(results)

    def to_pandas(self) -> pd.DataFrame:
        """One table: every run of every method, with a ``method`` column."""
        import pandas as pd

        frames = [
            result.to_pandas().assign(method=name).reset_index() for name, result in self.results.items()
        ]
        return pd.concat(frames, ignore_index=True).set_index(["method", "run"])

    def to_xarray(self) -> Any:
        """Every method's :meth:`SweepResult.to_xarray` stacked on the dimension ``method``
        (the varied inputs, the same for all, as coordinates). Needs xarray."""
        from ..interop.labelled import comparison_dataset

        return comparison_dataset(self)

    def summary(self, quantiles: Sequence[float] = QUANTILES) -> Dict[str, Dict[str, Dict[str, float]]]:
        """:meth:`SweepResult.summary` of each method, by name."""
        return {name: result.summary(quantiles) for name, result in self.results.items()}

    def plot(self, metrics: Optional[Sequence[str]] = None, figsize: Any = None) -> Figure:
        """The distributions of every method on one figure."""
        from ..plotting import plot_sweeps

        return plot_sweeps(self.results, metrics=metrics, figsize=figsize)

    def _repr_html_(self) -> str:
        from ..display import comparison_html

        return comparison_html(self)

    def __repr__(self) -> str:
        return f"Comparison({', '.join(f'{k!r}: {len(v)} runs' for k, v in self.results.items())})"
