"""Robustness experiments (issue 5): measurement noise, an input disturbance pulse, unmodeled
actuator dynamics and switching and tuning, each comparing first and second level adaptation.

All run on Example 1 (the unstable second order plant, :mod:`.example1`) and, for switching,
also on the time-varying third order plant (:mod:`.time_varying`). Each function returns plain
data: ``rows`` for a table (one dict per method and setting, JSON-ready, None for "not
reached"), the settings used, and where a figure needs them the results (``runs``).
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..model.controllers import Controller, DirectMRAC, IndirectMRAC, SecondLevel, SwitchingTuning
from ..model.noise import GaussianNoise, derive_seed
from ..model.robust import FirstOrderLag, SigmaModification
from ..model.scenario import Plant, Scenario
from ..model.signals import step
from ..result import Result
from ..simulation import simulate_state as simulate
from ..sweep.runner import simulate_many_state as simulate_many
from .example1 import EXAMPLE1_MODELS, EXAMPLE1_THETA_M, EXAMPLE1_THETA_P, example1, example1_models_centroid
from .reporting import finite_or_none, norms, settle_time
from .statistics import zero_mean_test
from .time_varying import (
    SQUARE_PERIOD,
    square_wave_theta,
    time_varying_scenario,
    varying_models,
    varying_plant_theta,
)

__all__ = [
    "NOISE_LEVELS",
    "disturbance_pulse",
    "lag_tolerance",
    "noise_experiment",
    "run_robustness_experiments",
    "switching_comparison",
]

#: Standard deviations of the measurement noise (the same on both states). Example 1's x_p has
#: RMS (0.33, 0.50), so these are about 0, 3, 10 and 30 % of the signal.
NOISE_LEVELS: Sequence[float] = (0.0, 0.01, 0.03, 0.1)
#: The first level gain that makes indirect MRAC identify Example 1 within the run (gamma = 1,
#: the paper's comparison, leaves it far from theta_p after 60 s).
FAST_FIRST_LEVEL_GAIN = 100.0


def _window_mask(result: Result, since: float) -> np.ndarray:
    return result.time >= since


def noise_methods() -> Dict[str, Controller]:
    """The methods of the noise experiment, all starting from the models' centroid."""
    centroid = example1_models_centroid()
    return {
        "first level (gamma 1)": IndirectMRAC(theta0=centroid, gamma=1.0),
        f"first level (gamma {FAST_FIRST_LEVEL_GAIN:g})": IndirectMRAC(
            theta0=centroid, gamma=FAST_FIRST_LEVEL_GAIN
        ),
        "second level, fixed models": SecondLevel(models=EXAMPLE1_MODELS, adaptive=False),
        "second level, adaptive models": SecondLevel(models=EXAMPLE1_MODELS, adaptive=True),
    }


def noise_experiment(
    levels: Sequence[float] = NOISE_LEVELS,
    seeds: int = 20,
    t_final: float = 60.0,
    window: float = 30.0,
    base_seed: int = 2012,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """Example 1 under measurement noise of standard deviation ``levels`` (both states),
    ``seeds`` noise realisations per level and method.

    Per run, over the last ``window`` seconds: the RMS parameter error ``|theta_hat - theta_p|``
    and the RMS tracking error ``|e_c|``; per method and level their median and quartiles over the
    seeds. What the noise *does* is measured against the same method's noise-free run: the
    noise-induced estimate error ``theta_hat - theta_hat_clean`` has a *bias* (the norm of its
    mean over the window and all seeds) and an RMS; for second level the same for the weights,
    ``alpha - alpha_clean`` (the paper's claim is that noise enters only e_N, so this weight
    error is zero-mean).

    Returns
    -------
    dict
        ``rows`` (one per method and level), ``levels``, ``seeds``, ``t_final``, ``window``.
    """
    methods = noise_methods()
    jobs: List[Tuple[str, float, Scenario]] = []
    for name, controller in methods.items():
        base = example1(controller, t_final=t_final, record_every=50)
        jobs.append((name, 0.0, base))
        for level in (lvl for lvl in levels if lvl > 0):
            for k in range(seeds):
                noise = GaussianNoise(level, seed=derive_seed(base_seed, k))
                jobs.append((name, level, base.replace(measurement_noise=noise)))
    results = simulate_many([job[2] for job in jobs], threads=threads)
    rows = []
    since = t_final - window
    for name in methods:
        clean = next(r for (method, lvl, _), r in zip(jobs, results) if method == name and lvl == 0.0)
        for level in levels:
            runs = [r for (method, lvl, _), r in zip(jobs, results) if method == name and lvl == level]
            rows.append(_noise_row(name, level, runs, clean, since))
    return {"rows": rows, "levels": list(levels), "seeds": seeds, "t_final": t_final, "window": window}


def _noise_row(name: str, level: float, runs: List[Result], clean: Result, since: float) -> Dict[str, Any]:
    finished = [r for r in runs if r.success]
    row: Dict[str, Any] = {
        "method": name,
        "noise_std": level,
        "runs": len(runs),
        "failed": len(runs) - len(finished),
    }
    if not finished:
        return row
    parameter = np.array([_windowed_rms(r, r.parameter_error, since) for r in finished])
    tracking = np.array([_windowed_rms(r, r.tracking_error, since) for r in finished])
    row.update(
        parameter_error_median=float(np.median(parameter)),
        parameter_error_q25=float(np.quantile(parameter, 0.25)),
        parameter_error_q75=float(np.quantile(parameter, 0.75)),
        tracking_error_median=float(np.median(tracking)),
    )
    if level == 0.0 or not clean.success:
        return row
    mask = _window_mask(clean, since)

    def induced(field: str) -> List[np.ndarray]:
        """Per seed, ``field`` minus the noise-free run's over the window."""
        return [getattr(r, field)[mask] - getattr(clean, field)[mask] for r in finished]

    def zero_mean(per_seed: List[np.ndarray]) -> Dict[str, Any]:
        """The test over seeds: one sample per seed, its mean over the window."""
        return zero_mean_test([d.mean(axis=0) for d in per_seed])

    per_seed = induced("theta_hat")
    estimate = np.concatenate(per_seed)
    row.update(
        noise_bias=float(np.linalg.norm(estimate.mean(axis=0))),
        noise_rms=float(np.sqrt(np.mean(np.sum(estimate**2, axis=1)))),
    )
    if len(finished) >= 2:
        row["theta_hat_test"] = zero_mean(per_seed)
    if clean.alpha is not None and clean.alpha.shape[1] > 1:
        per_seed = induced("alpha")
        weights = np.concatenate(per_seed)
        row.update(
            alpha_bias=float(np.abs(weights.mean(axis=0)).max()),
            alpha_rms=float(np.sqrt(np.mean(weights**2))),
        )
        if len(finished) >= 2:
            row["alpha_test"] = zero_mean(per_seed)
    return row


def _windowed_rms(result: Result, values: np.ndarray, since: float) -> float:
    mask = _window_mask(result, since)
    return float(np.sqrt(np.mean(np.sum(values[mask] ** 2, axis=1))))


# --------------------------------------------------------------------------- disturbance pulse


def disturbance_pulse(
    amplitude: float = -1.0,
    start: float = 16.0,
    end: float = 22.0,
    sigma: float = 0.1,
    t_final: float = 60.0,
    gamma: float = 10.0,
) -> Dict[str, Any]:
    """Example 1 with the input disturbance ``amplitude`` on [start, end) s, with and without
    sigma-modification (leakage towards the models' centroid, the initial estimate).

    Each method also runs without the pulse; the *deviation* ``|theta_hat - theta_hat_free|`` is
    what the pulse did to the estimate, whatever the method's own convergence. Per method: its
    peak, its value at the pulse's end and at the end of the run, the *recovery time* (how
    long after the pulse's end the deviation takes to stay below 10 % of its peak), and the
    parameter error ``|theta_hat - theta_p|`` just before the pulse and at the end (the price of
    the leakage). First level and the adaptive models use ``gamma``; alpha_gain is 1.

    Returns
    -------
    dict
        ``rows``, ``runs`` (method -> Result with the pulse), ``free_runs`` (without it), and
        the settings.
    """
    d_u = amplitude * (step(start) - step(end))
    centroid = example1_models_centroid()
    leak = SigmaModification(sigma)
    methods: Dict[str, Controller] = {
        "first level": IndirectMRAC(theta0=centroid, gamma=gamma),
        "first level + sigma": IndirectMRAC(theta0=centroid, gamma=gamma, modification=leak),
        "second level, fixed models": SecondLevel(models=EXAMPLE1_MODELS, adaptive=False),
        "second level, adaptive models": SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=gamma),
        "second level, adaptive + sigma": SecondLevel(
            models=EXAMPLE1_MODELS, adaptive=True, gamma=gamma, modification=leak
        ),
    }
    pulsed = Plant(theta=list(EXAMPLE1_THETA_P), x0=[1.0, 0.0], input_disturbance=d_u)
    free = [example1(c, t_final=t_final, record_every=10) for c in methods.values()]
    results = simulate_many([s.replace(plant=pulsed) for s in free] + free)
    with_pulse = dict(zip(methods, results[: len(methods)]))
    without = dict(zip(methods, results[len(methods) :]))
    rows = []
    for name, result in with_pulse.items():
        row: Dict[str, Any] = {"method": name, "success": result.success}
        if result.success:
            deviation = norms(result.theta_hat - without[name].theta_hat)
            error = norms(result.parameter_error)
            start_index, end_index = np.searchsorted(result.time, [start, end])
            peak = float(deviation.max())
            after = result.time >= end
            settled = settle_time(result.time[after], deviation[after], 0.1 * peak)
            row.update(
                peak_deviation=peak,
                deviation_at_pulse_end=float(deviation[end_index]),
                final_deviation=float(deviation[-1]),
                recovery_time=None if settled is None else settled - end,
                error_before=float(error[start_index]),
                final_error=float(error[-1]),
            )
        rows.append(row)
    return {
        "rows": rows,
        "runs": with_pulse,
        "free_runs": without,
        "amplitude": amplitude,
        "start": start,
        "end": end,
        "sigma": sigma,
        "gamma": gamma,
        "t_final": t_final,
    }


# --------------------------------------------------------------------------- actuator lag


def lag_methods() -> Dict[str, Controller]:
    """The methods of the lag experiment: gains 1 (and 10 for indirect MRAC and the adaptive
    models), initial estimates at the models' centroid (direct MRAC from k = theta_m - centroid)."""
    centroid = np.asarray(example1_models_centroid())
    theta_m = np.array(EXAMPLE1_THETA_M)
    return {
        "first level, direct": DirectMRAC(k0=theta_m - centroid, gamma=1.0),
        "first level, indirect": IndirectMRAC(theta0=centroid, gamma=1.0),
        "first level, indirect (gamma 10)": IndirectMRAC(theta0=centroid, gamma=10.0),
        "second level, fixed models": SecondLevel(models=EXAMPLE1_MODELS, adaptive=False),
        "second level, adaptive models": SecondLevel(models=EXAMPLE1_MODELS, adaptive=True),
        "second level, adaptive (gamma 10)": SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=10.0),
        "switching, fixed models": SwitchingTuning(models=EXAMPLE1_MODELS, adaptive=False),
    }


#: The step of the lag experiment (s).
LAG_DT = 1e-3


def tolerates(result: Result, window: float) -> bool:
    """The loop counts as stable when the run completes (no divergence) and, over the last
    ``window`` seconds, the tracking error stays smaller than the reference output it tracks:
    ``max |e_c| <= max |x_m|``."""
    if not result.success:
        return False
    mask = result.time >= result.time[-1] - window
    return bool(norms(result.tracking_error[mask]).max() <= norms(result.x_m[mask]).max())


def lag_tolerance(
    methods: Optional[Dict[str, Controller]] = None,
    tau_max: float = 0.5,
    iterations: int = 12,
    grid: int = 26,
    t_final: float = 40.0,
    window: float = 10.0,
) -> Dict[str, Any]:
    """The largest first-order actuator time constant each method tolerates on Example 1.

    Bisection over tau in [dt / 2.5, tau_max] (``iterations`` halvings, so the bracket ends
    about ``tau_max / 2**iterations`` wide; RK4 cannot integrate lags much faster than
    dt / 2.5 — it refuses those below dt / 2.785 — and they are no lags that matter here)
    finds *a* boundary between tolerated and not; it assumes that a loop which tolerates a lag
    tolerates every smaller one. A grid of ``grid`` lags over [0, tau_max] (those between 0
    and dt / 2.5 left out) checks that assumption: ``first_grid_failure`` is the smallest grid
    lag that fails and ``monotone`` says whether every grid lag below the boundary passes and
    every one above fails. :func:`tolerates` decides each run; a run is ``t_final`` s with
    the divergence bound lowered to 1e6.

    Returns
    -------
    dict
        ``rows``: per method ``largest_tolerated`` (the bracket's lower end, s; None if even
        the fastest lag fails), ``smallest_failing`` (upper end; None if tau_max is tolerated),
        ``first_grid_failure``, ``monotone`` and the runs taken; and the settings.
    """
    methods = methods if methods is not None else lag_methods()
    fastest = LAG_DT / 2.5
    taus = np.linspace(0.0, tau_max, grid)
    taus = taus[(taus == 0.0) | (taus >= fastest)]  # no lag, or one the step can integrate
    rows = []
    for name, controller in methods.items():

        def lagged(tau: float, controller: Controller = controller) -> Scenario:
            plant = Plant(theta=list(EXAMPLE1_THETA_P), x0=[1.0, 0.0], actuator=FirstOrderLag(tau))
            return example1(controller, t_final=t_final, dt=LAG_DT, record_every=20).replace(
                plant=plant, divergence_bound=1e6
            )

        def stable(tau: float) -> bool:
            return tolerates(simulate(lagged(tau), raise_on_failure=False), window)

        # The fastest lag the step integrates stably (dt / 2.5 for RK4, with margin): below it
        # the actuator would be refused, and it is in any case no lag that matters.
        low, high, runs = _bisect(stable, tau_max, iterations, lower=fastest)
        passed = np.array([tolerates(r, window) for r in simulate_many([lagged(t) for t in taus])])
        failing = taus[~passed]
        boundary = tau_max if high is None else high
        rows.append(
            {
                "method": name,
                "largest_tolerated": low,
                "smallest_failing": high,
                "first_grid_failure": float(failing[0]) if failing.size else None,
                "monotone": bool(np.all(passed[taus < boundary]) and not np.any(passed[taus >= boundary])),
                "runs": runs + taus.size,
            }
        )
    return {
        "rows": rows,
        "tau_max": tau_max,
        "iterations": iterations,
        "grid": grid,
        "t_final": t_final,
        "window": window,
    }


def _bisect(
    stable: Callable[[float], bool], upper: float, iterations: int, lower: float = 0.0
) -> Tuple[Optional[float], Optional[float], int]:
    """(largest stable, smallest unstable, runs) for a predicate that holds below a threshold,
    bisecting [lower, upper]; (upper, None) if upper holds, (None, lower) if lower fails."""
    if stable(upper):
        return upper, None, 1
    if not stable(lower):
        return None, lower, 2
    low, high, runs = lower, upper, 2
    for _ in range(iterations):
        middle = 0.5 * (low + high)
        runs += 1
        if stable(middle):
            low = middle
        else:
            high = middle
    return low, high, runs


# --------------------------------------------------------------------------- switching


#: The switching logic of the comparison: J_i = |e_i|^2 + int exp(-(t - s)) |e_i(s)|^2 ds, and a
#: tiny hysteresis against chattering between equal indices.
SWITCHING_OPTIONS: Dict[str, float] = {"c1": 1.0, "c2": 1.0, "forgetting": 1.0, "hysteresis": 1e-4}


def switching_controllers(
    models: Any, gamma: float, alpha_gain: float, adaptive_second_level: bool
) -> Dict[str, Controller]:
    """Second level (fixed, and adaptive if asked) against switching among the same models
    (fixed) and switching and tuning (adaptive models, the active one tuned)."""
    c1, c2 = SWITCHING_OPTIONS["c1"], SWITCHING_OPTIONS["c2"]
    forgetting, hysteresis = SWITCHING_OPTIONS["forgetting"], SWITCHING_OPTIONS["hysteresis"]
    controllers: Dict[str, Controller] = {
        "second level, fixed models": SecondLevel(models=models, adaptive=False, alpha_gain=alpha_gain),
    }
    if adaptive_second_level:
        controllers["second level, adaptive models"] = SecondLevel(
            models=models, adaptive=True, gamma=gamma, alpha_gain=alpha_gain
        )
    controllers["switching, fixed models"] = SwitchingTuning(
        models=models, adaptive=False, c1=c1, c2=c2, forgetting=forgetting, hysteresis=hysteresis
    )
    controllers["switching and tuning"] = SwitchingTuning(
        models=models, adaptive=True, gamma=gamma, c1=c1, c2=c2, forgetting=forgetting, hysteresis=hysteresis
    )
    return controllers


def switching_comparison(
    varying_gain: float = 200.0, t_varying: float = 120.0, square_period: float = SQUARE_PERIOD
) -> Dict[str, Any]:
    """Switching and tuning vs second level on Example 1 (gains 1, 30 s) and on the
    time-varying plants of Experiments 1 (circle) and 2 (square wave), gains ``varying_gain``.

    Per plant and method: the RMS parameter and tracking errors over the run and over its last
    half, the parameter convergence time (2 % band, constant plant only) and the number of
    switches.

    Returns
    -------
    dict
        ``rows`` and ``runs`` (plant -> method -> Result).
    """
    cases: Dict[str, List[Tuple[str, Scenario]]] = {}
    example = switching_controllers(EXAMPLE1_MODELS, 1.0, 1.0, adaptive_second_level=True)
    cases["Example 1"] = [(name, example1(c, record_every=10)) for name, c in example.items()]
    varying = switching_controllers(varying_models(), varying_gain, varying_gain, adaptive_second_level=False)
    for plant_name, theta in (
        ("Experiment 1 (circle)", varying_plant_theta()),
        ("Experiment 2 (square wave)", square_wave_theta(square_period)),
    ):
        cases[plant_name] = [
            (name, time_varying_scenario(theta, c, t_final=t_varying)) for name, c in varying.items()
        ]
    flat = [(plant, name, s) for plant, items in cases.items() for name, s in items]
    results = simulate_many([s for _, _, s in flat])
    runs: Dict[str, Dict[str, Result]] = {plant: {} for plant in cases}
    rows = []
    for (plant, name, _), result in zip(flat, results):
        runs[plant][name] = result
        half = 0.5 * float(result.time[-1])
        row: Dict[str, Any] = {"plant": plant, "method": name, "success": result.success}
        if result.success:
            row.update(
                parameter_rms=_windowed_rms(result, result.parameter_error, 0.0),
                parameter_rms_last_half=_windowed_rms(result, result.parameter_error, half),
                tracking_rms=_windowed_rms(result, result.tracking_error, 0.0),
                tracking_rms_last_half=_windowed_rms(result, result.tracking_error, half),
                parameter_convergence_time=finite_or_none(result.metrics.parameter_convergence_time),
                switches=result.switches,
            )
        rows.append(row)
    return {"rows": rows, "runs": runs, "varying_gain": varying_gain, "switching_options": SWITCHING_OPTIONS}


def run_robustness_experiments(
    seeds: int = 20,
    varying_gain: float = 200.0,
    t_varying: float = 120.0,
    square_period: float = SQUARE_PERIOD,
) -> Dict[str, Any]:
    """All four experiments (what ``mmac reproduce`` runs); the time-varying plants use the
    paper settings' gain, run length and square-wave period."""
    return {
        "noise": noise_experiment(seeds=seeds),
        "disturbance": disturbance_pulse(),
        "lag": lag_tolerance(),
        "switching": switching_comparison(varying_gain, t_varying, square_period),
    }
