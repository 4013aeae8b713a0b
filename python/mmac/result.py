"""Result objects: named, time-first arrays with the scenario that made them."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure

    from ._spec import FailureData, RunData
    from .model.scenario import Scenario

__all__ = ["Metrics", "Stats", "Result"]


@dataclass(frozen=True)
class Metrics:
    """Summaries computed at every integration step (not from the decimated record).

    Attributes
    ----------
    ise : float
        Integral of ``|e_c|^2`` over the run (trapezoidal rule over the steps), units^2 * s.
    max_tracking_error, final_tracking_error : float
        Largest and last ``|e_c|`` (Euclidean norm).
    final_parameter_error : float
        Last ``|theta_hat - theta_p|``.
    parameter_convergence_time : float
        The last step time (s) at which ``|theta_hat - theta_p(t)| > parameter_tolerance *
        max(|theta_p(t)|, 1)``: the estimate stays in its band afterwards. 0 if it never left,
        NaN if it ends outside (or the run failed).
    tracking_convergence_time : float
        The same for ``|e_c| > tracking_tolerance``.
    """

    ise: float
    max_tracking_error: float
    final_tracking_error: float
    final_parameter_error: float
    parameter_convergence_time: float
    tracking_convergence_time: float

    def to_dict(self) -> Dict[str, float]:
        return asdict(self)

    def __repr__(self) -> str:
        return "Metrics(" + ", ".join(f"{k}={v:.4g}" for k, v in self.to_dict().items()) + ")"

    def _repr_html_(self) -> str:
        from .display import metrics_html

        return metrics_html(self)


@dataclass(frozen=True)
class Stats:
    """Solver statistics: steps taken, vector-field evaluations, wall time (s), backend."""

    steps: int
    rhs_evaluations: int
    wall_time: float
    backend: str


def read_status(data: Any, backend: str) -> Tuple[Metrics, Stats]:
    """The metrics and statistics of a run's data dict (either family's)."""
    stats = data["stats"]
    return (
        Metrics(**{k: float(v) for k, v in data["metrics"].items()}),
        Stats(
            steps=int(stats["steps"]),
            rhs_evaluations=int(stats["rhs_evaluations"]),
            wall_time=float(stats["wall_time"]),
            backend=backend,
        ),
    )


class Result:
    """The outcome of :func:`mmac.simulate`.

    Attributes
    ----------
    time : ndarray, shape (K,)
        Recorded times (s).
    x_p, x_m : ndarray, shape (K, n)
        Plant and reference model states.
    theta_hat, theta_p : ndarray, shape (K, n)
        The controller's plant estimate and the true plant parameters.
    u : ndarray, shape (K,)
        Control input.
    alpha : ndarray, shape (K, N) or None
        Model weights (all N, ``alpha_N = 1 - sum(alpha_bar)``) for model banks.
    theta_models : ndarray, shape (K, N, n) or None
        Model parameters for model banks.
    k : ndarray, shape (K, n) or None
        Gains of direct MRAC.
    e_matrix_min_singular : ndarray, shape (K,) or None
        For banks of N >= 2 models, the smallest singular value of
        ``E = [e_1 - e_N, ..., e_{N-1} - e_N]``, which governs how fast alpha converges
        (``d(alpha_err)/dt = -alpha_gain E^T E alpha_err``).
    metrics : Metrics
    stats : Stats
    success : bool
    message : str
        ``"completed"`` or where and when the run diverged.
    log : list of str
        Events of the run worth reading: algebraic estimates made or skipped, with times.
    active_model : ndarray of int, shape (K,) or None
        The model in use at the recorded times (:class:`~mmac.SwitchingTuning` only).
    switches : int or None
        Switches made over the run, every one (the record may miss some between its times).
    excitation_gram : ndarray, shape (N-1, N-1) or None
        The integral of ``E^T E`` dt over the run (trapezoidal rule over the steps), when the
        scenario set ``accumulate_excitation``.
    scenario : Scenario
    """

    def __init__(self, scenario: Scenario, data: RunData, backend: str) -> None:
        self.scenario = scenario
        self.time: np.ndarray = data["time"]
        self.x_p: np.ndarray = data["x_p"]
        self.x_m: np.ndarray = data["x_m"]
        self.theta_hat: np.ndarray = data["theta_hat"]
        self.theta_p: np.ndarray = data["theta_p"]
        self.u: np.ndarray = data["u"]
        self.alpha: Optional[np.ndarray] = data["alpha"]
        self.theta_models: Optional[np.ndarray] = data["theta_models"]
        self.k: Optional[np.ndarray] = data["k"]
        self.e_matrix_min_singular: Optional[np.ndarray] = data["e_matrix_min_singular"]
        self.metrics, self.stats = read_status(data, backend)
        self.success: bool = bool(data["success"])
        self.message: str = str(data["message"])
        self.failure: Optional[FailureData] = data.get("failure")
        self.log: List[str] = list(data.get("log", []))
        self.excitation_gram: Optional[np.ndarray] = data.get("excitation_gram")
        active = data.get("active_model")
        self.active_model: Optional[np.ndarray] = (
            None if active is None else np.asarray(active, dtype=np.int64)
        )
        switches = data.get("switches")
        self.switches: Optional[int] = None if switches is None else int(switches)

    @property
    def tracking_error(self) -> np.ndarray:
        """``e_c = x_p - x_m``, shape (K, n)."""
        result: np.ndarray = self.x_p - self.x_m
        return result

    @property
    def parameter_error(self) -> np.ndarray:
        """``theta_hat - theta_p``, shape (K, n)."""
        result: np.ndarray = self.theta_hat - self.theta_p
        return result

    def to_pandas(self) -> pd.DataFrame:
        """One row per recorded time (index ``time``), one named column per component:
        ``x_p[0]``, ``x_m[0]``, ``tracking_error[0]``, ``theta_hat[0]``, ``theta_p[0]``, ``u``,
        ``alpha[i]``, ``theta_models[i][j]``, ``k[j]``, ``active_model`` as present."""
        import pandas as pd

        columns: Dict[str, np.ndarray] = {}
        for name in ("x_p", "x_m", "tracking_error", "theta_hat", "theta_p"):
            values = getattr(self, name)
            for j in range(values.shape[1]):
                columns[f"{name}[{j}]"] = values[:, j]
        columns["u"] = self.u
        if self.alpha is not None:
            for i in range(self.alpha.shape[1]):
                columns[f"alpha[{i}]"] = self.alpha[:, i]
        if self.theta_models is not None:
            for i in range(self.theta_models.shape[1]):
                for j in range(self.theta_models.shape[2]):
                    columns[f"theta_models[{i}][{j}]"] = self.theta_models[:, i, j]
        if self.k is not None:
            for j in range(self.k.shape[1]):
                columns[f"k[{j}]"] = self.k[:, j]
        if self.e_matrix_min_singular is not None:
            columns["e_matrix_min_singular"] = self.e_matrix_min_singular
        if self.active_model is not None:
            columns["active_model"] = self.active_model
        return pd.DataFrame(columns, index=pd.Index(self.time, name="time"))

    def to_xarray(self) -> Any:
        """This run as an xarray ``Dataset``: dimensions time, state, parameter, model; the
        metrics, status and backend as attributes; units as variable attributes. It
        round-trips through netCDF. Needs xarray."""
        from .interop.labelled import result_dataset

        return result_dataset(self)

    def to_control(self) -> Any:
        """This run as a python-control ``TimeResponseData`` (outputs ``x_p[i]``, ``x_m[i]``,
        input ``u``), for python-control's plots and analysis; see
        :func:`mmac.interop.to_control`."""
        from .interop.pycontrol import to_control

        return to_control(self)

    def plot(self, axes: Any = None, figsize: Any = None, label: Optional[str] = None) -> Figure:
        """States, tracking error, parameter estimates and (for banks) weights over time.

        Parameters
        ----------
        axes : sequence of matplotlib Axes, optional
            Three axes (four for model banks) to draw into; a new figure if omitted.
        figsize : (float, float), optional
            Size of a new figure (inches).
        label : str, optional
            Legend label of this run (to overlay several results on the same axes).

        Returns
        -------
        matplotlib.figure.Figure
            The figure; :func:`matplotlib.pyplot.show` is never called.
        """
        from .plotting import plot_result

        return plot_result(self, axes=axes, figsize=figsize, label=label)

    def _repr_html_(self) -> str:
        from .display import result_html

        return result_html(self)

    def __repr__(self) -> str:
        return (
            f"Result(success={self.success}, n_records={self.time.size}, "
            f"backend={self.stats.backend!r}, message={self.message!r})"
        )
