"""The α law with memory (:class:`mmac.Forgetting`) against the differential law, on Example 1.

Two excitations of the same fixed bank (Example 1's three models, γ_α = 1):

* **persistent**: Example 1's ``r = 10 sin t + 5 sin 3t`` for 30 s;
* **window**: two square pulses, ``r = +10`` on [0, 1) s and ``-10`` on [1, 2) s, then
  ``r = 0`` with ``x_p(0) = 0``: the models' errors, and with them E, die out with the
  transient a few seconds later.

The differential law ``d(alpha_bar)/dt = -gamma_alpha E^T (E alpha_bar + e_N)`` can only move
while E is nonzero; the law with memory moves with ``M = int e^(-sigma(t-s)) E^T E ds``, which
outlives E by about ``1/sigma``. ``forgetting_comparison()`` runs both (about 1 s) and
``forgetting_table`` states the weights' error ``max_i |alpha_i - alpha*_i|`` at chosen times
and the parameter convergence time (the 2 % band of ``Scenario.parameter_tolerance``).

``forgetting_time_varying()`` measures the price of memory when theta_p moves: the paper's
Experiment 1 (theta_p on a circle, period 4 pi s) with its four fixed models.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Sequence, Union

import numpy as np

from .. import placement
from ..model.controllers import Forgetting, SecondLevel
from ..model.scenario import Plant, Scenario
from ..model.signals import Signal, piecewise
from ..result import Result
from ..simulation import simulate_state as simulate
from ._common import markdown_table, rms, significant
from .example1 import EXAMPLE1_MODELS, EXAMPLE1_THETA_P, example1
from .time_varying import time_varying_scenario, varying_models, varying_plant_theta

__all__ = [
    "EXCITATIONS",
    "ForgettingRun",
    "excitation_window",
    "forgetting_comparison",
    "forgetting_table",
    "forgetting_time_varying",
]

#: The excitations compared, by name.
EXCITATIONS = ("persistent", "window")
#: Times (s) at which the table states the weights' error.
CHECKPOINTS = (2.0, 5.0, 10.0, 30.0)


def excitation_window() -> Signal:
    """r = +10 on [0, 1) s, -10 on [1, 2) s, 0 afterwards: a finite excitation window."""
    return piecewise([0.0, 1.0, 2.0], [10.0, -10.0, 0.0])


@dataclass(frozen=True)
class ForgettingRun:
    """One estimator under one excitation."""

    estimator: str
    excitation: str
    result: Result
    #: max_i |alpha_i - alpha*_i| at each of :data:`CHECKPOINTS`.
    alpha_error: Dict[float, float]

    @property
    def convergence_time(self) -> float:
        """The parameter convergence time (s; NaN if never reached)."""
        return float(self.result.metrics.parameter_convergence_time)


def _scenario(estimator: Union[str, Forgetting], excitation: str, t_final: float) -> Scenario:
    controller = SecondLevel(models=EXAMPLE1_MODELS, alpha_gain=1.0, estimator=estimator)
    base = example1(controller, t_final=t_final, record_every=100)
    if excitation == "window":
        return base.replace(
            reference_input=excitation_window(), plant=Plant(theta=list(EXAMPLE1_THETA_P), x0=[0.0, 0.0])
        )
    return base


def forgetting_comparison(
    sigmas: Sequence[float] = (0.01, 0.1), *, t_final: float = 30.0, backend: str = "rust"
) -> List[ForgettingRun]:
    """The differential law and ``Forgetting(sigma)`` for each sigma (1/s), under both
    excitations of :data:`EXCITATIONS`, on ``backend``."""
    alpha_star = placement.barycentric(EXAMPLE1_MODELS, EXAMPLE1_THETA_P)
    estimators: List[Any] = ["differential", *(Forgetting(sigma) for sigma in sigmas)]
    runs = []
    for excitation in EXCITATIONS:
        for estimator in estimators:
            result = simulate(_scenario(estimator, excitation, t_final), backend=backend)
            errors = np.abs(result.alpha - alpha_star).max(axis=1)
            at = {t: float(errors[np.searchsorted(result.time, t)]) for t in CHECKPOINTS if t <= t_final}
            name = "differential" if estimator == "differential" else f"forgetting, σ = {estimator.sigma:g}"
            runs.append(ForgettingRun(name, excitation, result, at))
    return runs


def forgetting_table(runs: Sequence[ForgettingRun]) -> str:
    """A Markdown table: excitation, estimator, the weights' error at the checkpoints and the
    convergence time."""
    rows = []
    for run in runs:
        row: Dict[str, Any] = {"excitation": run.excitation, "estimator": run.estimator}
        for t, error in run.alpha_error.items():
            row[f"max ‖α − α*‖ at {t:g} s"] = f"{significant(error, 2):.2g}"
        time = run.convergence_time
        row["2 % band reached"] = "never" if np.isnan(time) else f"{time:.2f} s"
        rows.append(row)
    return markdown_table(rows)


def forgetting_time_varying(
    sigmas: Sequence[float] = (0.1, 1.0, 10.0),
    alpha_gains: Sequence[float] = (1.0, 10.0, 100.0),
    *,
    t_final: float = 60.0,
    backend: str = "rust",
) -> str:
    """A Markdown table of the RMS of ||theta_hat - theta_p|| over the second half of
    ``t_final`` on Experiment 1 (theta_p(t) on a circle, four fixed models), for the
    differential law and ``Forgetting(sigma)`` at each ``alpha_gain``."""
    estimators: List[Any] = ["differential", *(Forgetting(sigma) for sigma in sigmas)]
    rows = []
    for estimator in estimators:
        name = "differential" if estimator == "differential" else f"forgetting, σ = {estimator.sigma:g}"
        row: Dict[str, Any] = {"estimator": name}
        for gain in alpha_gains:
            controller = SecondLevel(models=varying_models(), alpha_gain=gain, estimator=estimator)
            scenario = time_varying_scenario(varying_plant_theta(), controller, t_final=t_final)
            result = simulate(scenario, backend=backend)
            error = rms(result.time, result.theta_hat - result.theta_p, since=t_final / 2)
            row[f"γ_α = {gain:g}"] = f"{significant(error, 3):.3g}"
        rows.append(row)
    return markdown_table(rows)
