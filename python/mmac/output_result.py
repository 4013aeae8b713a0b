"""The result of an input-output run (a :class:`mmac.TransferFunctionPlant`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, Optional

import numpy as np

from .result import read_status

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.figure import Figure

    from ._spec import FailureData, OutputRunData
    from .model.scenario import Scenario

__all__ = ["OutputResult"]


class OutputResult:
    """The outcome of :func:`mmac.simulate` for an input-output scenario. Polynomials are
    highest power first; K recorded times, N models, n the plant order, m its numerator's
    degree.

    Attributes
    ----------
    time : ndarray, shape (K,)
    y, u : ndarray, shape (K,)
        The plant's output and input.
    y_m, output_error : ndarray, shape (K,) or None
        The reference model's output and ``y - y_m`` (with control only).
    prediction_error : ndarray, shape (K,)
        ``theta_hat^T omega - y``: how well the current estimate predicts y.
    x_p : ndarray, shape (K, n)
        The plant's canonical state (not measured; for inspection).
    alpha : ndarray, shape (K, N)
        The models' weights.
    identified_numerator : ndarray, shape (K, m + 1)
        The estimate of ``k_p Z_p``.
    identified_denominator : ndarray, shape (K, n + 1)
        The estimate of ``R_p`` (monic).
    plant_numerator, plant_denominator : ndarray, shapes (K, m + 1), (K, n + 1)
        The plant's coefficients at the recorded times.
    theta_hat : ndarray, shape (K, 2n)
        The estimate in the filter's parametrization, ``[b; lambda - a]`` lowest power first.
    theta_models : ndarray, shape (K, N, 2n)
    metrics : Metrics
        The tracking error is ``output_error`` with control and ``prediction_error`` without;
        the parameter error is over the n + m + 1 coefficients ``[numerator; denominator[1:]]``.
    stats, success, message, failure, log, scenario
        As for :class:`mmac.Result`.
    """

    def __init__(self, scenario: Scenario, data: OutputRunData, backend: str) -> None:
        self.scenario = scenario
        self.time: np.ndarray = data["time"]
        self.x_p: np.ndarray = data["x_p"]
        self.y: np.ndarray = data["y"]
        self.y_m: Optional[np.ndarray] = data["y_m"]
        self.output_error: Optional[np.ndarray] = data["output_error"]
        self.u: np.ndarray = data["u"]
        self.prediction_error: np.ndarray = data["prediction_error"]
        self.alpha: np.ndarray = data["alpha"]
        self.theta_hat: np.ndarray = data["theta_hat"]
        self.theta_models: np.ndarray = data["theta_models"]
        self.identified_numerator: np.ndarray = data["identified_numerator"]
        self.identified_denominator: np.ndarray = data["identified_denominator"]
        self.plant_numerator: np.ndarray = data["plant_numerator"]
        self.plant_denominator: np.ndarray = data["plant_denominator"]
        self.metrics, self.stats = read_status(data, backend)
        self.success: bool = bool(data["success"])
        self.message: str = str(data["message"])
        self.failure: Optional[FailureData] = data.get("failure")
        self.log: List[str] = list(data.get("log", []))

    @property
    def coefficient_error(self) -> np.ndarray:
        """The estimate's coefficients minus the plant's, ``[numerator; denominator[1:]]``,
        shape (K, n + m + 1)."""
        estimate = np.hstack([self.identified_numerator, self.identified_denominator[:, 1:]])
        plant = np.hstack([self.plant_numerator, self.plant_denominator[:, 1:]])
        result: np.ndarray = estimate - plant
        return result

    def to_pandas(self) -> pd.DataFrame:
        """One row per recorded time (index ``time``): ``y``, ``u``, ``y_m``,
        ``output_error``, ``prediction_error``, ``alpha[i]``, ``identified_numerator[j]``,
        ``identified_denominator[j]`` and the plant's coefficients."""
        import pandas as pd

        columns: Dict[str, np.ndarray] = {"y": self.y, "u": self.u}
        for name in ("y_m", "output_error"):
            values = getattr(self, name)
            if values is not None:
                columns[name] = values
        columns["prediction_error"] = self.prediction_error
        for name in (
            "alpha",
            "identified_numerator",
            "identified_denominator",
            "plant_numerator",
            "plant_denominator",
        ):
            values = getattr(self, name)
            for j in range(values.shape[1]):
                columns[f"{name}[{j}]"] = values[:, j]
        return pd.DataFrame(columns, index=pd.Index(self.time, name="time"))

    def plot(self, **options: Any) -> Figure:
        """Three panels: y with y_m (or the prediction error without control), the
        coefficients' error, and alpha. Needs matplotlib."""
        from .plotting.output import plot_output_result

        return plot_output_result(self, **options)

    def __repr__(self) -> str:
        status = "completed" if self.success else "failed"
        return (
            f"OutputResult({status}, {self.time.size} records, N={self.alpha.shape[1]}, "
            f"final coefficient error {self.metrics.final_parameter_error:.3g})"
        )
