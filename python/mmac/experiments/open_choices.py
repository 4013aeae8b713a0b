"""What the paper leaves open, per experiment: the space of settings, and the claims judged in it.

Each experiment here is a :class:`~mmac.experiments.calibration.Experiment` for
:func:`~mmac.experiments.calibration.calibrate`: its open choices (each range with its reason;
our default inside), an ``evaluate`` that runs both methods for many settings with
:func:`mmac.sweep`, and the paper's claims of its figures as functions of what was measured.

* :func:`example1_experiment`: Figures 2 and 3 (the convergence times, "barely commenced",
  tracking better), twelve choices.
* :func:`varying_experiment`: Figures 5 and 6 (multiple models track the time-varying plant
  better), Experiment 1 or 2, eleven or twelve choices.
* :func:`jumps_experiment`: Figure 7 (multiple models follow the jumps), three choices.
* :func:`~mmac.experiments.fixed_adaptive.fixed_adaptive_experiment`: the fixed-versus-adaptive
  statements, two choices.

Measured from the core's every-step metrics: convergence times into a band for good, the ISE
(an RMS over the run is sqrt(ISE / T); over the last half from a second sweep to T/2, the
same trajectory up to there), final errors.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..model.controllers import Controller, IndirectMRAC, SecondLevel
from ..model.scenario import ReferenceModel, Scenario
from ..model.signals import Signal, sine
from ..sweep import sweep
from ..sweep.result import SweepResult
from ..sweep.runner import simulate_many_state as simulate_many
from .calibration import FAILED, CalibratedClaim, Columns, Experiment, OpenChoice, with_defaults
from .example1 import EXAMPLE1_MODELS, EXAMPLE1_THETA_M, EXAMPLE1_THETA_P, example1, example1_models_centroid
from .fixed_adaptive import fixed_adaptive_experiment
from .paper import (
    DT,
    FIRST,
    ORDERS,
    SECOND,
    PaperSettings,
    Statements,
    experiment_theta,
    rate_ratios,
    recovery,
)
from .reporting import ABOUT_TOLERANCE, parameter_summary
from .time_varying import VARYING_X0, time_varying_scenario, varying_models

__all__ = ["example1_experiment", "experiments_for", "jumps_experiment", "varying_experiment"]

#: The run that failed (diverged) in any pass of a setting: every column NaN.
_OK = "ok"


# --------------------------------------------------------------------------- shared choices


def _initial_state(x0: Sequence[float]) -> List[OpenChoice]:
    """x_p(0) component by component in [-2, 2], and whether x_m(0) = x_p(0) or 0."""
    choices = [
        OpenChoice(
            f"x{i + 1}_0",
            f"x_p{i + 1}(0), the plant's initial state",
            float(value),
            -2.0,
            2.0,
            "the paper gives no initial state; ours is unit-sized: any state up to twice that",
        )
        for i, value in enumerate(x0)
    ]
    choices.append(
        OpenChoice(
            "xm_from_plant",
            "x_m(0) = x_p(0) (1) or x_m(0) = 0 (0)",
            1.0,
            0.0,
            1.0,
            "the two usual starts of a reference model",
            values=(0.0, 1.0),
        )
    )
    return choices


def _input(a1: float, w1: float, a2: float, w2: float, fastest: float) -> List[OpenChoice]:
    """r = a_1 sin(w_1 t) + a_2 sin(w_2 t) around our (a1, w1, a2, w2); ``fastest`` bounds w_2
    (the reference model's bandwidth)."""
    why = "the paper gives no input; ours (10 sin t + 5 sin 3t), each amplitude within +-50 % or more"
    return [
        OpenChoice(
            "amplitude1",
            "a_1 of r = a_1 sin(w_1 t) + a_2 sin(w_2 t)",
            a1,
            0.5 * a1,
            1.5 * a1,
            why,
            group=True,
        ),
        OpenChoice(
            "omega1",
            "w_1, rad/s",
            w1,
            0.5 * w1,
            2.0 * w1,
            "a slow sinusoid: ours from half to twice",
            group=True,
        ),
        OpenChoice(
            "amplitude2",
            "a_2",
            a2,
            0.0,
            a1,
            "a second sinusoid from none (a single sinusoid) to the size of ours' first",
            group=True,
        ),
        OpenChoice(
            "omega2",
            "w_2, rad/s",
            w2,
            2.0 * w1,
            fastest,
            "a faster second sinusoid, within the reference model's bandwidth",
            group=True,
        ),
    ]


def _gain(name: str, description: str, default: float, low: float, high: float, why: str) -> OpenChoice:
    """A gain on a log scale, its range widened to hold a non-default ``default``."""
    return OpenChoice(name, description, default, min(low, default), max(high, default), why, log=True)


def _reference_input(key: Mapping[str, float]) -> Signal:
    return sine(key["amplitude1"], key["omega1"]) + sine(key["amplitude2"], key["omega2"])


def _groups(
    s: Mapping[str, np.ndarray], choices: Sequence[OpenChoice]
) -> Iterator[Tuple[Dict[str, float], np.ndarray]]:
    """(the group choices' values, the rows with them) for each distinct scenario."""
    names = [c.name for c in choices if c.group]
    keys = np.stack([s[name] for name in names], axis=1)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    for g, key in enumerate(unique):
        yield dict(zip(names, map(float, key))), np.flatnonzero(inverse.ravel() == g)


def _start(s: Mapping[str, np.ndarray], rows: np.ndarray, n: int) -> Dict[str, np.ndarray]:
    """The overrides of x_p(0) and x_m(0) for ``rows``."""
    x0 = np.stack([s[f"x{i + 1}_0"][rows] for i in range(n)], axis=1)
    return {"plant.x0": x0, "reference.x0": x0 * s["xm_from_plant"][rows, None]}


def _run(scenario: Scenario, overrides: Mapping[str, np.ndarray]) -> SweepResult:
    return sweep(scenario, overrides=dict(overrides), progress=False)


def _finish(out: Dict[str, np.ndarray]) -> Columns:
    """NaN in every column of a setting where some run failed (diverged), and the column
    ``failed`` (bool) saying where."""
    failed = out.pop(_OK) != 1.0
    for values in out.values():
        values[failed] = np.nan
    out[FAILED] = failed
    return out


def _about(value: np.ndarray, paper: float) -> np.ndarray:
    near: np.ndarray = np.isfinite(value) & (np.abs(value - paper) <= ABOUT_TOLERANCE * paper)
    return near


# --------------------------------------------------------------------------- Example 1

_INITIAL_ERROR = float(np.linalg.norm(np.subtract(example1_models_centroid(), EXAMPLE1_THETA_P)))


def _example1_choices(gain: float) -> Tuple[OpenChoice, ...]:
    return (
        *_initial_state((1.0, 0.0)),
        _gain(
            "gamma",
            "gamma, the first level gain (both methods)",
            gain,
            0.5,
            2.0,
            "the paper gives no gains; ours (1) within a factor of 2, where first level stays slow",
        ),
        _gain(
            "alpha_gain",
            "gamma_alpha, the gain of the alpha law",
            gain,
            0.5,
            5.0,
            "the alpha law is linear and takes larger gains than the first level law: half to 5x ours",
        ),
        *_input(10.0, 1.0, 5.0, 3.0, 5.0),
        OpenChoice(
            "q22",
            "Q = diag(1, q_22) of A_m^T P + P A_m = -Q",
            1.0,
            0.2,
            5.0,
            "Q = I is the textbook choice; its scale is the gain's, so only the ratio is open",
            log=True,
            group=True,
        ),
        OpenChoice(
            "parameter_band",
            "the parameter band, fraction of |theta_p|",
            0.02,
            0.01,
            0.05,
            "'converged' is read off a plot: 1 % to 5 % of |theta_p|",
        ),
        OpenChoice(
            "tracking_band",
            "the tracking band, fraction of the peak |e_c|",
            0.1,
            0.05,
            0.2,
            "likewise for the tracking error, relative to its peak as one reads a plot",
        ),
    )


def _example1_scenario(controller: Controller, key: Mapping[str, float], t_final: float) -> Scenario:
    """Example 1 with the group choices ``key``: the input and Q."""
    reference = ReferenceModel(theta=list(EXAMPLE1_THETA_M), q=[[1.0, 0.0], [0.0, key["q22"]]])
    return example1(controller, t_final=t_final).replace(
        reference=reference, reference_input=_reference_input(key)
    )


def _example1_evaluate(
    choices: Sequence[OpenChoice], t_final: float
) -> Callable[[Mapping[str, np.ndarray]], Columns]:
    def evaluate(given: Mapping[str, np.ndarray]) -> Columns:
        s = with_defaults(given, choices)
        size = len(s["gamma"])
        names = (
            "t_second",
            "t_first",
            "removed_first",
            "rate_ratio",
            "t_track_second",
            "rms_second",
            "rms_first",
            _OK,
        )
        out = {name: np.full(size, np.nan) for name in names}
        for key, rows in _groups(s, choices):
            common = {
                **_start(s, rows, 2),
                "controller.gamma": s["gamma"][rows],
                "parameter_tolerance": s["parameter_band"][rows],
            }
            second_overrides = {**common, "controller.alpha_gain": s["alpha_gain"][rows]}
            second = _example1_scenario(SecondLevel(models=EXAMPLE1_MODELS, adaptive=True), key, t_final)
            one = _run(
                _example1_scenario(IndirectMRAC(theta0=example1_models_centroid()), key, t_final), common
            )
            two = _run(second, second_overrides)
            ok = one.success & two.success
            # The tracking band is relative to each run's own peak: a second pass with it.
            band = s["tracking_band"][rows] * np.where(ok, two.max_tracking_error, 1.0)
            tracked = _run(second, {**second_overrides, "tracking_tolerance": band})
            out[_OK][rows] = ok & tracked.success
            out["t_second"][rows] = two.parameter_convergence_time
            out["t_first"][rows] = one.parameter_convergence_time
            out["removed_first"][rows] = 1.0 - one.final_parameter_error / _INITIAL_ERROR
            out["rate_ratio"][rows] = rate_ratios(
                _INITIAL_ERROR, two.final_parameter_error, one.final_parameter_error
            )
            out["t_track_second"][rows] = tracked.tracking_convergence_time
            out["rms_second"][rows] = np.sqrt(two.ise / t_final)
            out["rms_first"][rows] = np.sqrt(one.ise / t_final)
        return _finish(out)

    return evaluate


def _about_claim(
    figure: str, statement: str, band: str, column: str, paper: float, t_final: float
) -> CalibratedClaim:
    """'Second level converges (into the ``band``) in about ``paper`` s', judged on ``column``;
    a time not reached counts as the run length in the ranking."""
    return CalibratedClaim(
        figure,
        statement,
        f"second level's {band} convergence time (s)",
        lambda c: _about(c[column], paper),
        lambda c: c[column],
        paper,
        t_final,
    )


def _first_barely_commenced(c: Columns) -> np.ndarray:
    reached = np.isfinite(c["t_second"])
    sooner = ~np.isfinite(c["t_first"]) | (c["t_second"] < c["t_first"])
    holds: np.ndarray = reached & sooner & (c["removed_first"] < 0.5)
    return holds


def example1_experiment(t_final: float = 30.0, gain: float = 1.0) -> Experiment:
    """Example 1 (Figures 2 and 3) with its twelve open choices and five claims; ``gain`` is
    the default of gamma and gamma_alpha (:class:`~mmac.experiments.paper.PaperSettings`'
    ``example1_gain``), their ranges widened to hold it.

    The claims are those of :func:`mmac.experiments.paper.figure2` and ``figure3``, judged
    per setting: convergence into the parameter band for good, into the tracking band (a
    fraction of the run's peak |e_c|) for good, the share of the initial parameter error
    first level removes, the ratio of the average convergence rates, and the RMS tracking
    error over the run. (The three adaptive models' progress needs their trajectories, which
    a sweep does not keep: that claim is judged at the defaults.)"""
    claims = (
        CalibratedClaim(
            "figure2",
            Statements.SECOND_CONVERGES_FIRST_BARELY,
            "share of first level's initial parameter error removed",
            _first_barely_commenced,
            lambda c: c["removed_first"],
        ),
        _about_claim("figure2", Statements.CONVERGES_IN_16_S, "parameter", "t_second", 16.0, t_final),
        CalibratedClaim(
            "figure2",
            Statements.ORDERS_OF_MAGNITUDE,
            "ratio of the average convergence rates, second / first level",
            lambda c: c["rate_ratio"] >= ORDERS,
            lambda c: c["rate_ratio"],
            ORDERS,
            tolerance=0.0,
        ),
        _about_claim(
            "figure3", Statements.TRACKING_CONVERGES_IN_3_S, "tracking", "t_track_second", 3.0, t_final
        ),
        CalibratedClaim(
            "figure3",
            Statements.SECOND_TRACKS_BETTER,
            "RMS |e_c|, second level / first level",
            lambda c: np.isfinite(c["rms_second"]) & (c["rms_second"] < c["rms_first"]),
            lambda c: c["rms_second"] / c["rms_first"],
        ),
    )
    choices = _example1_choices(gain)
    return Experiment(
        "example1", "Example 1 (Figures 2 and 3)", choices, claims, _example1_evaluate(choices, t_final)
    )


# --------------------------------------------------------------------------- Experiments 1 and 2


def _varying_choices(number: int, gain: float, square_period: float) -> Tuple[OpenChoice, ...]:
    why = (
        "the paper gives no gains; ours (200) from a tenth to five times (2000: RK4 at dt = 1e-3 is unstable)"
    )
    choices = [
        *_initial_state(VARYING_X0),
        _gain("gamma", "gamma of the single adaptive model", gain, 20.0, 1000.0, why),
        _gain("alpha_gain", "gamma_alpha of the multiple models", gain, 20.0, 1000.0, why),
        # The reference model's poles are -1, -3, -5: the second sinusoid up to 5 rad/s.
        *_input(10.0, 1.0, 5.0, 3.0, 5.0),
    ]
    if number == 2:
        periods = tuple(sorted({20.0, 40.0, square_period}))
        choices.append(
            OpenChoice(
                "square_period",
                "the square wave's period, s",
                square_period,
                periods[0],
                periods[-1],
                "the paper says both 'a period of 40 units' and 'intervals of 10 units'",
                values=periods,
                group=True,
            )
        )
    return tuple(choices)


def _varying_evaluate(
    number: int, choices: Sequence[OpenChoice], t_final: float
) -> Callable[[Mapping[str, np.ndarray]], Columns]:
    models = varying_models()

    def evaluate(given: Mapping[str, np.ndarray]) -> Columns:
        s = with_defaults(given, choices)
        size = len(s["gamma"])
        names = ("rms_single", "rms_multiple", "rms_single_last_half", "rms_multiple_last_half", _OK)
        out = {name: np.full(size, np.nan) for name in names}
        for key, rows in _groups(s, choices):
            theta = experiment_theta(number, key.get("square_period", 40.0))
            start = _start(s, rows, 3)
            half = {"t_final": np.full(rows.size, 0.5 * t_final)}
            ok = np.ones(rows.size, dtype=bool)
            methods: Dict[str, Tuple[Controller, str]] = {
                "single": (IndirectMRAC(theta0=[float(v) for v in models.mean(axis=0)]), "gamma"),
                "multiple": (SecondLevel(models=models, adaptive=False), "alpha_gain"),
            }
            for method, (controller, gain) in methods.items():
                scenario = time_varying_scenario(
                    theta, controller, t_final=t_final, dt=DT, reference_input=_reference_input(key)
                )
                overrides = {**start, f"controller.{gain}": s[gain][rows]}
                whole, first_half = _run(scenario, overrides), _run(scenario, {**overrides, **half})
                ok &= whole.success & first_half.success
                out[f"rms_{method}"][rows] = np.sqrt(whole.ise / t_final)
                last_half = np.maximum(whole.ise - first_half.ise, 0.0)
                out[f"rms_{method}_last_half"][rows] = np.sqrt(last_half / (0.5 * t_final))
            out[_OK][rows] = ok
        return _finish(out)

    return evaluate


def _ordering_claim(
    figure: str, statement: str, error: str, holds: Callable[[Columns], np.ndarray]
) -> CalibratedClaim:
    """'Multiple models do better than a single one', mapped as the ratio of the ``error``
    (columns rms_single / rms_multiple) with its boundary at 1."""
    return CalibratedClaim(
        figure,
        statement,
        f"{error}, single model / multiple models",
        holds,
        lambda c: c["rms_single"] / c["rms_multiple"],
        1.0,
        tolerance=0.0,
    )


def _tracks_better(c: Columns) -> np.ndarray:
    holds: np.ndarray = (
        np.isfinite(c["rms_multiple"])
        & (c["rms_multiple"] < c["rms_single"])
        & (c["rms_multiple_last_half"] < c["rms_single_last_half"])
    )
    return holds


def varying_experiment(number: int, settings: Optional[PaperSettings] = None) -> Experiment:
    """Experiment 1 (Figure 5, sinusoidal theta_p) or 2 (Figure 6, the square wave): the
    claim that multiple models track with the smaller RMS output error, over the run and over
    its last half, under the open choices (x_p(0), x_m(0), the two gains, the input, and for
    Experiment 2 the square wave's period). The models stay ours (the paper gives none)."""
    if number not in (1, 2):
        raise ValueError(f"number: expected 1 or 2, got {number!r}")
    settings = settings if settings is not None else PaperSettings()
    choices = _varying_choices(number, settings.varying_gain, settings.square_period)
    figure = "figure5" if number == 1 else "figure6"
    claim = _ordering_claim(figure, Statements.MULTIPLE_TRACK_BETTER, "RMS |e_c|", _tracks_better)
    return Experiment(
        f"experiment{number}",
        f"Experiment {number} ({'Figure 5' if number == 1 else 'Figure 6'})",
        choices,
        (claim,),
        _varying_evaluate(number, choices, settings.varying_t_final),
        sizes=(16, 32, 10),
        quick_sizes=(4, 16, 6),
    )


def experiments_for(settings: PaperSettings) -> List[Experiment]:
    """The calibrated experiments under ``settings``' defaults: Example 1, Experiments 1 and 2,
    Experiment 2's jumps, and the fixed-versus-adaptive comparison."""
    return [
        example1_experiment(settings.example1_t_final, settings.example1_gain),
        varying_experiment(1, settings),
        varying_experiment(2, settings),
        jumps_experiment(settings),
        fixed_adaptive_experiment(),
    ]


# --------------------------------------------------------------------------- Figure 7: the jumps


def _jumps_evaluate(
    choices: Sequence[OpenChoice], settings: PaperSettings
) -> Callable[[Mapping[str, np.ndarray]], Columns]:
    models = varying_models()

    def evaluate(given: Mapping[str, np.ndarray]) -> Columns:
        value = with_defaults(given, choices)
        size = len(value["gamma"])
        scenarios = []
        for k in range(size):
            theta = experiment_theta(2, float(value["square_period"][k]))
            for controller in (
                IndirectMRAC(theta0=[float(v) for v in models.mean(axis=0)], gamma=float(value["gamma"][k])),
                SecondLevel(models=models, adaptive=False, alpha_gain=float(value["alpha_gain"][k])),
            ):
                scenarios.append(
                    time_varying_scenario(
                        theta, controller, t_final=settings.varying_t_final, record_every=20
                    )
                )
        results = simulate_many(scenarios)
        out: Columns = {name: np.full(size, np.nan) for name in _JUMP_COLUMNS}
        out[FAILED] = np.zeros(size, dtype=bool)
        for k in range(size):
            pair = {FIRST: results[2 * k], SECOND: results[2 * k + 1]}
            if not all(r.success for r in pair.values()):
                out[FAILED][k] = True
                continue
            summary = parameter_summary(pair)
            coping = {m: recovery(r, float(value["square_period"][k])) for m, r in pair.items()}
            out["rms_single"][k] = summary[FIRST]["rms"]
            out["rms_multiple"][k] = summary[SECOND]["rms"]
            out["recovered_single"][k] = coping[FIRST]["recovered"]
            out["recovered_multiple"][k] = coping[SECOND]["recovered"]
        return out

    return evaluate


_JUMP_COLUMNS = ("rms_single", "rms_multiple", "recovered_single", "recovered_multiple")


def _follows_jumps(c: Columns) -> np.ndarray:
    holds: np.ndarray = (c["rms_multiple"] < c["rms_single"]) & (
        c["recovered_multiple"] > c["recovered_single"]
    )
    return holds


def jumps_experiment(settings: Optional[PaperSettings] = None) -> Experiment:
    """Figure 7's claim (multiple models follow the jumps of theta_p, a single model does not)
    over the two gains and the square wave's period: the RMS parameter error over the run and
    the jumps recovered from (within 10 % of the jump before the next), from whole runs
    (simulate_many: a sweep keeps no trajectories)."""
    settings = settings if settings is not None else PaperSettings()
    # Whole runs one by one: no choice needs a scenario group of its own here.
    choices = tuple(
        replace(c, group=False)
        for c in _varying_choices(2, settings.varying_gain, settings.square_period)
        if c.name in ("gamma", "alpha_gain", "square_period")
    )
    claim = _ordering_claim("figure7", Statements.FOLLOWS_JUMPS, "RMS parameter error", _follows_jumps)
    return Experiment(
        "jumps",
        "Experiment 2's jumps (Figure 7)",
        choices,
        (claim,),
        _jumps_evaluate(choices, settings),
        sizes=(1, 32, 5),
        quick_sizes=(1, 8, 3),
    )
