"""The paper's design questions (issue 3): algebraic estimation, number and placement of
models, fixed/adaptive/hybrid banks.

Each experiment returns plain data: a list of table rows (dicts) plus the results a figure
needs. :mod:`mmac.plotting.design` draws them; :func:`run_design_experiments` writes tables and
figures.
"""

from __future__ import annotations

from typing import Any, Dict, List, Sequence

import numpy as np

from .. import placement
from ..model.controllers import Algebraic, SecondLevel
from ..model.scenario import Plant, ReferenceModel, Scenario
from ..result import Result
from ..simulation import simulate_state as simulate
from ._common import markdown_table, rounded
from .example1 import example1, example1_reference_input
from .time_varying import time_varying_scenario, varying_models, varying_plant_theta

__all__ = [
    "bank_measures",
    "ALGEBRAIC_MODELS",
    "ALGEBRAIC_THETA_M",
    "ALGEBRAIC_THETA_P",
    "algebraic_estimation",
    "fixed_adaptive_hybrid",
    "number_and_placement",
    "run_design_experiments",
]

#: The paper's algebraic simulation: reference model and plant (its models are not given).
ALGEBRAIC_THETA_M: Sequence[float] = (-1.0, -3.0)
ALGEBRAIC_THETA_P: Sequence[float] = (2.0, 1.0)
#: Our choice of its three fixed models (the paper does not give them): a triangle around
#: theta_p = (2, 1) whose barycentric coordinates of theta_p are the paper's estimate,
#: alpha* = (0.347, 0.253, 0.400): theta_3 fixes alpha_3 = 1 / 2.5, then theta_2 fixes alpha_2.
ALGEBRAIC_MODELS: List[List[float]] = [[0.0, 0.0], [4.0, 0.0], [2.47, 2.5]]


def algebraic_estimation(
    instants: Sequence[float] = (0.5, 1.0, 1.5), t_final: float = 5.0, backend: str = "rust"
) -> Dict[str, Any]:
    """The paper's simulation of the algebraic estimator: theta_m = [-1, -3], theta_p = [2, 1],
    three fixed models (:data:`ALGEBRAIC_MODELS`), alpha estimated once at each instant (one
    run per instant) with the control switched on at that instant (u = r before).

    Returns
    -------
    dict
        ``rows``: per instant the estimated and true alpha, the peak of the first state's
        tracking error after the switch and its value at ``t_final``; ``results``: the runs.
    """
    alpha_star = placement.barycentric(ALGEBRAIC_MODELS, ALGEBRAIC_THETA_P)
    rows, results = [], {}
    for instant in instants:
        scenario = Scenario(
            plant=Plant(theta=list(ALGEBRAIC_THETA_P), x0=[1.0, 0.0]),
            reference=ReferenceModel(theta=list(ALGEBRAIC_THETA_M)),
            controller=SecondLevel(models=ALGEBRAIC_MODELS, estimator=Algebraic(at=[instant])),
            reference_input=example1_reference_input(),
            t_final=t_final,
            record_every=10,
        )
        result = simulate(scenario, backend=backend)
        after = result.time >= instant
        assert result.alpha is not None  # a bank always records its weights
        error = np.abs(result.tracking_error[:, 0])
        rows.append(
            {
                "instant (s)": instant,
                "alpha estimated": rounded(result.alpha[after][0]),
                "alpha*": rounded(alpha_star),
                "peak abs(e_c1) after the switch": round(float(error[after].max()), 4),
                f"abs(e_c1) at {t_final:g} s": float(f"{error[-1]:.3g}"),
            }
        )
        results[instant] = result
    return {"rows": rows, "results": results}


def number_and_placement(
    n_plants: int = 6, t_final: float = 30.0, seed: int = 0, backend: str = "rust"
) -> Dict[str, Any]:
    """Question (iii): convergence time of theta_hat versus the number and placement of fixed
    models, over ``n_plants`` plants drawn uniformly from the box S = [0, 10] x [0, 6] around
    Example 1's plant (reference model, input and gains of Example 1, alpha_gain = 5).

    Placements: the tight simplex around S (``simplex_around_box``), a loose one (margin 1),
    the box's 2^n corners, and random hulls of n + 1, 2n + 1 and 8 models around each plant.

    Returns
    -------
    dict
        ``rows``: per placement N, the median and worst parameter convergence time and how
        many plants converged; ``times``: the convergence times per placement.
    """
    rng = np.random.default_rng(seed)
    lower, upper = np.array([0.0, 0.0]), np.array([10.0, 6.0])
    plants = rng.uniform(lower, upper, (n_plants, 2))
    fixed_banks = {
        "tight simplex": placement.simplex_around_box(lower, upper),
        "loose simplex (margin 1)": placement.simplex_around_box(lower, upper, margin=1.0),
        "box corners": placement.box_vertices(lower - 1.0, upper + 1.0),
    }
    # Each placement gives the bank for a plant: fixed banks ignore it, random hulls surround it.
    banks: Dict[str, Any] = {name: (lambda theta_p, m=models: m) for name, models in fixed_banks.items()}
    for n_models in (3, 5, 8):
        banks[f"random hulls, N = {n_models}"] = lambda theta_p, n_models=n_models: placement.random_hull(
            theta_p, n_models, rng, spread=5.0
        )
    times: Dict[str, List[float]] = {}
    sizes: Dict[str, int] = {}
    for name, bank_for in banks.items():
        times[name] = []
        for theta_p in plants:
            models = bank_for(theta_p)
            sizes[name] = len(models)
            controller = SecondLevel(models=models, alpha_gain=5.0)
            scenario = example1(controller, t_final=t_final, record_every=1000, theta_p=theta_p)
            times[name].append(simulate(scenario, backend=backend).metrics.parameter_convergence_time)
    rows = []
    for name, values in times.items():
        finite = np.array([v for v in values if np.isfinite(v)])
        rows.append(
            {
                "placement": name,
                "N": sizes[name],
                "converged": f"{finite.size}/{len(values)}",
                "median time (s)": round(float(np.median(finite)), 2) if finite.size else float("nan"),
                "worst time (s)": round(float(finite.max()), 2) if finite.size else float("nan"),
            }
        )
    return {"rows": rows, "times": times, "plants": plants}


def bank_measures(result: Result, since: float) -> Dict[str, float]:
    """What the fixed/adaptive comparison measures of a bank run (NaN for a failed run): the
    parameter convergence time (s), the total variation of theta_hat (the sum of |increments|
    over the record: a roughness measure), the RMS |theta_hat - theta_p| from ``since`` (s) on,
    and the final spread of the models (the largest distance from their mean)."""
    if not result.success or result.theta_models is None:
        return {"time": np.nan, "variation": np.nan, "rms_second_half": np.nan, "spread": np.nan}
    error = np.linalg.norm(result.parameter_error[result.time >= since], axis=1)
    final = result.theta_models[-1]
    return {
        "time": float(result.metrics.parameter_convergence_time),
        "variation": float(np.abs(np.diff(result.theta_hat, axis=0)).sum()),
        "rms_second_half": float(np.sqrt(np.mean(error**2))),
        "spread": float(np.linalg.norm(final - final.mean(axis=0), axis=1).max()),
    }


def fixed_adaptive_hybrid(t_final: float = 60.0, backend: str = "rust") -> Dict[str, Any]:
    """Question (iv): fixed, adaptive and hybrid banks of four models (a simplex around the
    variation of theta_p) on the third-order plant, constant (theta_p = [3, 4, 3]) and
    time-varying (theta_p(t) = [3 + sin 0.5t, 4 + cos 0.5t, 3]), theta_m = [-15, -23, -9].
    Same gains for all (gamma = 5, alpha_gain = 200), r = 10 sin t + 5 sin 3t. (With
    dt = 1e-3 the alpha law is stiff: alpha_gain = 2000 already makes RK4 unstable.)

    Returns
    -------
    dict
        ``rows``: per plant and bank the parameter convergence time, the RMS parameter error
        over the second half, the RMS tracking error over the run and the total variation of
        theta_hat (a roughness measure); ``results``: the runs.
    """
    models = varying_models()
    banks = {
        "fixed": SecondLevel(models=models, adaptive=False, gamma=5.0, alpha_gain=200.0),
        "adaptive": SecondLevel(models=models, adaptive=True, gamma=5.0, alpha_gain=200.0),
        "hybrid": SecondLevel(
            models=models, adaptive=[True, False, True, False], gamma=5.0, alpha_gain=200.0
        ),
    }
    plants: Dict[str, List[Any]] = {"constant": [3.0, 4.0, 3.0], "time-varying": varying_plant_theta()}
    rows, results = [], {}
    for plant_name, theta in plants.items():
        for bank_name, controller in banks.items():
            scenario = time_varying_scenario(theta, controller, t_final=t_final, record_every=20)
            result = simulate(scenario, backend=backend)
            measured = bank_measures(result, 0.5 * t_final)
            tracking_error = np.linalg.norm(result.tracking_error, axis=1)
            rows.append(
                {
                    "plant": plant_name,
                    "bank": bank_name,
                    "parameter convergence (s)": round(measured["time"], 2),
                    "RMS norm(theta_hat - theta_p), 2nd half": float(f"{measured['rms_second_half']:.3g}"),
                    "RMS norm(e_c)": float(f"{np.sqrt(np.mean(tracking_error**2)):.3g}"),
                    "total variation of theta_hat": round(measured["variation"], 2),
                    "final spread of the models": round(measured["spread"], 3),
                }
            )
            results[(plant_name, bank_name)] = result
    return {"rows": rows, "results": results, "models": models}


def run_design_experiments(out: str = "mmac-design", backend: str = "rust") -> Dict[str, Any]:
    """Runs the three experiments of issue 3 and writes ``<name>.md`` tables and ``<name>.png``
    figures into the folder ``out``; returns the data of each experiment by name.

    >>> import mmac.experiments  # doctest: +SKIP
    >>> data = mmac.experiments.run_design_experiments("mmac-design")  # doctest: +SKIP
    """
    import pathlib

    from .. import plotting

    folder = pathlib.Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    experiments: Dict[str, Any] = {
        "algebraic_estimation": (algebraic_estimation, plotting.plot_algebraic_estimation),
        "number_and_placement": (number_and_placement, plotting.plot_number_and_placement),
        "fixed_adaptive_hybrid": (fixed_adaptive_hybrid, plotting.plot_fixed_adaptive_hybrid),
    }
    data = {}
    for name, (run, draw) in experiments.items():
        data[name] = run(backend=backend)
        (folder / f"{name}.md").write_text(markdown_table(data[name]["rows"]) + "\n")
        draw(data[name]).savefig(folder / f"{name}.png", dpi=110)
    return data
