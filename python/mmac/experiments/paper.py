"""The paper's figures as experiments: the runs, the measured quantities, the paper's claims.

Each ``figureN(runs)`` returns a :class:`~mmac.experiments.reporting.FigureReport`: the
scenario in words and as parameters, a table of quantities (the paper's value next to ours)
and the claims with whether our measurements support them. :class:`PaperRuns` holds the
settings and runs each simulation once, so figures that share runs (2 and 3; 5, 6 and 7) do
not repeat them. :mod:`mmac.experiments.sensitivity` checks that the conclusions survive
other gains and inputs.

Choices the paper leaves open (documented in the report): the reference input (two sinusoids,
:func:`~mmac.experiments.example1.example1_reference_input`), the gains (first level gain
equal to the alpha law's gain, :class:`PaperSettings`), the models of Figure 1
(:data:`~mmac.experiments.design.ALGEBRAIC_MODELS`) and of Figures 4-7
(:func:`~mmac.experiments.time_varying.varying_models`), and the period of Experiment 2's
square wave (:data:`~mmac.experiments.time_varying.SQUARE_PERIOD`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Callable, Dict, List, Optional, Tuple, TypeVar, cast

import numpy as np

from .. import placement
from ..model._validate import fail
from ..model.controllers import Controller, IndirectMRAC, SecondLevel
from ..model.signals import Signal, sine, square
from ..result import Result
from ..simulation import BACKENDS
from ..simulation import simulate_state as simulate
from .conditioning import PAPER_ALPHA1, PAPER_E_INVERSE, conditioning_search, integration_drift
from .design import ALGEBRAIC_MODELS, ALGEBRAIC_THETA_M, ALGEBRAIC_THETA_P, algebraic_estimation
from .example1 import (
    EXAMPLE1_MODELS,
    EXAMPLE1_THETA_M,
    EXAMPLE1_THETA_P,
    example1,
    example1_models_centroid,
    example1_reference_input,
)
from .reporting import (
    ABOUT_RULE,
    Claim,
    FigureReport,
    Quantity,
    about,
    finite_or_none,
    less,
    norms,
    parameter_summary,
    ratio,
    seconds,
    settle_time,
    tracking_summary,
)
from .time_varying import (
    VARYING_BOX,
    VARYING_THETA_M,
    square_wave_theta,
    time_varying_scenario,
    varying_models,
    varying_plant_theta,
)

__all__ = [
    "DT",
    "FIGURES",
    "FIRST",
    "INPUT_FORMULAS",
    "REFERENCE_INPUTS",
    "SECOND",
    "PaperRuns",
    "PaperSettings",
    "Statements",
    "example1_pair",
    "experiment_pair",
    "experiment_theta",
    "models_progress",
    "rate_ratios",
]

#: Single model (first level) and multiple models (second level), the keys of every run pair.
FIRST, SECOND = "first level", "second level"
#: The integration step of every run (s), RK4.
DT = 1e-3
#: Recording intervals (in steps) of Example 1 and of the time-varying experiments.
_EXAMPLE1_RECORD, _VARYING_RECORD = 10, 20
#: A settling time must hold for at least this long (s) to count (a dip at the end does not).
_MIN_HOLD = 1.0

#: What one cached set of runs is (a dict of results and data).
_Run = TypeVar("_Run")


class Statements:
    """The paper's claims as the report words them, written once: the figures state them and
    :mod:`mmac.experiments.open_choices` calibrates them, matched by these strings."""

    SECOND_CONVERGES_FIRST_BARELY = (
        "Second level adaptation converges while first level has barely commenced."
    )
    CONVERGES_IN_16_S = "Second level adaptation converges in about 16 s."
    TRACKING_CONVERGES_IN_3_S = "The tracking error of second level adaptation converges in about 3 s."
    SECOND_TRACKS_BETTER = "Second level adaptation tracks better than first level."
    MODELS_BARELY_COMMENCED = (
        "When second level has converged, its three adaptive models (each a first level estimator) "
        "have barely commenced."
    )
    ORDERS_OF_MAGNITUDE = "Second level adaptation converges orders of magnitude faster than first level."
    FOLLOWS_JUMPS = "Multiple models follow the jumps of the parameters; a single model does not."
    MULTIPLE_TRACK_BETTER = (
        "Multiple models (second level) track the time-varying plant with a smaller output error "
        "than a single adaptive model."
    )


#: The reference inputs of the sensitivity table, by name; "two sines" is the default.
REFERENCE_INPUTS: Dict[str, Signal] = {
    "two sines": example1_reference_input(),
    "three sines": sine(5.0, 0.5) + sine(5.0, 2.0) + sine(5.0, 5.0),
    "square wave": square(10.0, 5.0),
}
#: Each reference input as a formula, for the report.
INPUT_FORMULAS: Dict[str, str] = {
    "two sines": "10 sin t + 5 sin 3t",
    "three sines": "5 sin 0.5t + 5 sin 2t + 5 sin 5t",
    "square wave": "a square wave of amplitude 10 and period 5 s",
}


@dataclass(frozen=True)
class PaperSettings:
    """What the paper leaves open, with our defaults; validated on construction.

    Attributes
    ----------
    example1_gain : float
        Example 1: the first level gain gamma (first level, and the adaptive models of second
        level) and the alpha law's gain alpha_gain, both this value (default 1).
    varying_gain : float
        Experiments 1 and 2: gamma of the single model and alpha_gain of the multiple models
        (default 200; alpha_gain = 2000 makes RK4 with dt = 1e-3 unstable).
    square_period : float
        Period of Experiment 2's square wave f(t), s (default 40; 20 is the paper's other
        statement, "intervals of 10 units"); between 1 s and ``varying_t_final``, so that the
        run holds at least one whole interval after a jump.
    example1_t_final, varying_t_final, algebraic_t_final : float
        Run lengths, s.
    reference_input : str
        A key of :data:`REFERENCE_INPUTS`.
    backend : {"rust", "numpy"}
    """

    example1_gain: float = 1.0
    varying_gain: float = 200.0
    square_period: float = 40.0
    example1_t_final: float = 30.0
    varying_t_final: float = 125.0
    algebraic_t_final: float = 10.0
    reference_input: str = "two sines"
    backend: str = "rust"

    def __post_init__(self) -> None:
        for name in (
            "example1_gain",
            "varying_gain",
            "example1_t_final",
            "varying_t_final",
            "algebraic_t_final",
            "square_period",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise fail(f"settings.{name}", f"expected a positive number, got {value!r}")
        if not 1.0 <= self.square_period <= self.varying_t_final:
            raise fail(
                "settings.square_period",
                f"expected a period between 1 s and the run length {self.varying_t_final:g} s (so that "
                f"the run holds a whole interval after a jump), got {self.square_period:g} s",
            )
        if self.reference_input not in REFERENCE_INPUTS:
            raise fail(
                "settings.reference_input",
                f"expected one of {', '.join(REFERENCE_INPUTS)}, got {self.reference_input!r}",
            )
        if self.backend not in BACKENDS:
            raise fail("settings.backend", f"expected one of {', '.join(BACKENDS)}, got {self.backend!r}")

    @property
    def input_formula(self) -> str:
        return INPUT_FORMULAS[self.reference_input]

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


class PaperRuns:
    """The simulations behind the figures, each run once on first use.

    Parameters
    ----------
    settings : PaperSettings, optional
    """

    def __init__(self, settings: Optional[PaperSettings] = None) -> None:
        self.settings = settings if settings is not None else PaperSettings()
        self._cache: Dict[str, Any] = {}

    @property
    def reference_input(self) -> Signal:
        return REFERENCE_INPUTS[self.settings.reference_input]

    def _once(self, key: str, make: Callable[[], _Run]) -> _Run:
        if key not in self._cache:
            self._cache[key] = make()
        return cast(_Run, self._cache[key])

    def algebraic(self) -> Dict[str, Any]:
        """Figure 1's runs (:func:`~mmac.experiments.design.algebraic_estimation`)."""
        s = self.settings
        return self._once(
            "algebraic", lambda: algebraic_estimation(t_final=s.algebraic_t_final, backend=s.backend)
        )

    def example1(self) -> Dict[str, Result]:
        """Example 1, first level indirect MRAC and second level with adaptive models, the
        same gamma, the same initial estimate (the models' centroid), the same input."""
        return self._once("example1", lambda: example1_pair(self.settings, self.reference_input))

    def experiment(self, number: int) -> Dict[str, Result]:
        """Experiment 1 (sinusoidal theta_p) or 2 (square wave): a single adaptive model
        (first level indirect MRAC) and four fixed models (second level)."""
        return self._once(
            f"experiment{number}", lambda: experiment_pair(number, self.settings, self.reference_input)
        )


def _run_all(
    controllers: Dict[str, Controller], scenario_of: Callable[[Controller], Any], backend: str
) -> Dict[str, Result]:
    return {
        name: simulate(scenario_of(controller), backend=backend, raise_on_failure=False)
        for name, controller in controllers.items()
    }


def example1_pair(settings: PaperSettings, reference_input: Signal) -> Dict[str, Result]:
    """Example 1 under ``settings``: {"first level": ..., "second level": ...}."""
    gain = settings.example1_gain
    controllers: Dict[str, Controller] = {
        FIRST: IndirectMRAC(theta0=example1_models_centroid(), gamma=gain),
        SECOND: SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=gain, alpha_gain=gain),
    }
    return _run_all(
        controllers,
        lambda c: example1(
            c, t_final=settings.example1_t_final, dt=DT, record_every=_EXAMPLE1_RECORD
        ).replace(reference_input=reference_input),
        settings.backend,
    )


def experiment_theta(number: int, square_period: float) -> List[Signal]:
    """theta_p(t) of Experiment 1 or 2."""
    return varying_plant_theta() if number == 1 else square_wave_theta(square_period)


def experiment_pair(number: int, settings: PaperSettings, reference_input: Signal) -> Dict[str, Result]:
    """Experiment ``number`` under ``settings``: {"first level": ..., "second level": ...}."""
    models = varying_models()
    gain = settings.varying_gain
    controllers: Dict[str, Controller] = {
        FIRST: IndirectMRAC(theta0=[float(v) for v in models.mean(axis=0)], gamma=gain),
        SECOND: SecondLevel(models=models, adaptive=False, alpha_gain=gain),
    }
    theta = experiment_theta(number, settings.square_period)
    return _run_all(
        controllers,
        lambda c: time_varying_scenario(
            theta,
            c,
            t_final=settings.varying_t_final,
            dt=DT,
            record_every=_VARYING_RECORD,
            reference_input=reference_input,
        ),
        settings.backend,
    )


# --------------------------------------------------------------------------- the figures

_METHOD_NAMES = {FIRST: "single model", SECOND: "multiple models"}


def _format_models(models: Any) -> str:
    return ", ".join(f"[{', '.join(f'{v:g}' for v in row)}]" for row in np.asarray(models, dtype=float))


def _integration(s: PaperSettings, record_every: int, t_final: float) -> str:
    return (
        f"RK4, dt = {DT:g} s, {t_final:g} s, recorded every {record_every * DT:g} s "
        "(RMS values and settling times from the record, parameter convergence times from every "
        f"step), {s.backend} backend."
    )


def figure1(runs: PaperRuns) -> FigureReport:
    """Figure 1: algebraic estimation of alpha at t = 0.5, 1, 1.5 s, control switched on then."""
    data = runs.algebraic()
    s = runs.settings
    rows = data["rows"]
    alpha_star = placement.barycentric(ALGEBRAIC_MODELS, ALGEBRAIC_THETA_P)
    estimates = {
        instant: result.alpha[result.time >= instant][0] for instant, result in data["results"].items()
    }
    quantities = [
        Quantity(
            f"alpha estimated at {instant:g} s", "", "≈ [0.347, 0.253, 0.400]", [float(v) for v in estimate]
        )
        for instant, estimate in estimates.items()
    ]
    quantities.append(
        Quantity(
            "alpha* (barycentric coordinates of theta_p)", "", "not stated", [float(v) for v in alpha_star]
        )
    )
    quantities += [
        Quantity(
            f"peak |e_c1| after the switch at {row['instant (s)']:g} s",
            "",
            "not stated",
            row["peak abs(e_c1) after the switch"],
        )
        for row in rows
    ]
    worst = max(float(np.abs(estimate - alpha_star).max()) for estimate in estimates.values())
    peaks = [row["peak abs(e_c1) after the switch"] for row in rows]
    search = conditioning_search()
    consistent = [row for row in search["instants"] if row["timing_drift"] is not None]
    example = consistent[0]["example"] if consistent else None
    shared = integration_drift() + (integration_drift(example) if example is not None else [])
    paper_drift = PAPER_ALPHA1[1] - PAPER_ALPHA1[0]
    quantities += [
        Quantity(
            f"|entries| of E^-1 at {row['t']:g} s",
            "",
            f"{PAPER_E_INVERSE[0]:g} to {PAPER_E_INVERSE[1]:g} (instant not stated)",
            row["e_inverse_entries"],
        )
        for row in search["ours"]
    ]
    quantities += [
        Quantity(
            f"models' largest |theta_i - theta_p| for the paper's E^-1 at {row['t']:g} s (5/50/95 %)",
            "",
            "not stated",
            row["spread"],
        )
        for row in consistent
    ]
    quantities += [
        Quantity(
            "drift of alpha_1 from 0.5 to 1.5 s, e_N one step after E, placements as above "
            f"at {row['t']:g} s (5/50/95 %)",
            "",
            f"{paper_drift:.4f} ({PAPER_ALPHA1[0]} to {PAPER_ALPHA1[1]})",
            row["timing_drift"],
        )
        for row in consistent
    ]
    quantities.append(
        Quantity(
            "largest |alpha-hat - alpha*| with a shared integrator (RK4 and Euler, dt up to 0.01 s)",
            "",
            "not stated",
            max(row["max_alpha_error"] for row in shared),
        )
    )
    claims = [
        Claim(
            "One algebraic estimate gives the weights alpha exactly (noise-free, fixed models).",
            worst < 1e-9,
            f"each estimate differs from alpha* by at most {worst:.1e}. That the numbers equal the "
            "paper's [0.347, 0.253, 0.400] is by our choice of models, not a finding.",
        ),
        Claim(
            "The later the estimate, the larger the error: the unstable plant drifts open loop "
            "until control starts.",
            bool(np.all(np.diff(peaks) > 0)),
            "peak |e_c1| after the switch: " + ", ".join(f"{p:.3g}" for p in peaks) + ".",
            kind="ours",
        ),
        Claim(
            "The paper's E^-1 and drifting alpha fit models close to theta_p and e_N sampled one step "
            "after E; a shared integrator would give no drift.",
            bool(consistent)
            and any(r["timing_drift"][0] <= paper_drift <= r["timing_drift"][2] for r in consistent)
            and max(row["max_alpha_error"] for row in shared) < 1e-9,
            _conditioning_evidence(search, consistent, shared, paper_drift),
            kind="ours",
        ),
    ]
    scenario = (
        f"Plant theta_p = {list(ALGEBRAIC_THETA_P)} (open-loop unstable), x_p(0) = [1, 0]; "
        f"reference model theta_m = {list(ALGEBRAIC_THETA_M)}, Q = I; three fixed identification "
        f"models dx̂_i/dt = A_m x̂_i + (A_i - A_m) x_p + b u, x̂_i(0) = x_p(0), with theta_i = "
        f"{_format_models(ALGEBRAIC_MODELS)} (our choice: the paper gives none; their barycentric "
        "coordinates of theta_p are the paper's estimate). u = r until alpha is estimated once, "
        "algebraically from E(t) alpha-bar = -e_N(t) at t_e = 0.5, 1 or 1.5 s (one run each), then "
        f"u = (theta_m - theta-hat)^T x_p + r. r(t) = {s.input_formula}. "
        + _integration(s, 10, s.algebraic_t_final)
    )
    data = {**data, "conditioning": search}
    return FigureReport(
        "figure1",
        "Figure 1 — algebraic estimation of alpha, control switched on at the estimate",
        scenario,
        {
            "theta_p": list(ALGEBRAIC_THETA_P),
            "theta_m": list(ALGEBRAIC_THETA_M),
            "models": np.asarray(ALGEBRAIC_MODELS).tolist(),
            "instants": list(estimates),
            "reference_input": s.input_formula,
            "t_final": s.algebraic_t_final,
            "dt": DT,
        },
        quantities,
        claims,
        data,
    )


def _conditioning_evidence(
    search: Dict[str, Any], consistent: List[Dict[str, Any]], shared: List[Dict[str, Any]], drift: float
) -> str:
    if not consistent:
        return f"none of {search['samples']} model shapes gives the paper's ratio of E^-1's entries."
    ours = max(row["e_inverse_entries"][1] for row in search["ours"])
    our_spread = float(np.linalg.norm(np.subtract(ALGEBRAIC_MODELS, ALGEBRAIC_THETA_P), axis=1).max())
    share = 100 * consistent[0]["share"]
    spreads = ", ".join(f"{r['spread'][1]:.2g} ({r['t']:g} s)" for r in consistent)
    drifts = ", ".join(f"[{r['timing_drift'][0]:.2g}, {r['timing_drift'][2]:.2g}]" for r in consistent)
    return (
        f"our E^-1 has entries up to {ours:.3g}, the paper's up to {PAPER_E_INVERSE[1]:g}. E = Phi(t) D is "
        "linear in the models' differences D; of "
        f"{search['samples']} random shapes of D, {share:.1f} % give the paper's ratio "
        f"of largest to smallest entry at 0.5 s, and scaled to its largest entry they put the models within "
        f"a median {spreads} of theta_p (ours: {our_spread:.2g}). With e_N sampled one step (1 ms) after "
        "E, such "
        f"placements drift alpha_1 from 0.5 to 1.5 s by {drifts} (5-95 %), the paper's {drift:.4f} "
        "inside; with one integrator for plant and models the estimate is exact to "
        f"{max(r['max_alpha_error'] for r in shared):.1g}, also for a consistent placement."
    )


def _example1_parameters(s: PaperSettings) -> Tuple[str, Dict[str, Any]]:
    centroid = example1_models_centroid()
    text = (
        f"Example 1: plant theta_p = {list(EXAMPLE1_THETA_P)} (unstable), x_p(0) = [1, 0]; reference "
        f"model theta_m = {list(EXAMPLE1_THETA_M)}, Q = I, x_m(0) = x_p(0); r(t) = {s.input_formula} "
        "(the paper gives no input). First level: indirect MRAC, one identification model "
        "dx̂/dt = A_m x̂ + (Â - A_m) x_p + b u with the adaptive law of theta-hat, gamma = "
        f"{s.example1_gain:g}, theta-hat(0) = [{centroid[0]:.3g}, {centroid[1]:.3g}]. Second level: three "
        f"adaptive models started at {_format_models(EXAMPLE1_MODELS)} with the same law and gamma = "
        f"{s.example1_gain:g}, x̂_i(0) = x_p(0), the alpha law with alpha_gain = {s.example1_gain:g}, "
        "alpha(0) = [1/3, 1/3, 1/3] (so the same theta-hat(0)). Both: u = (theta_m - theta-hat)^T x_p "
        "+ r. Parameter band: |theta-hat - theta_p| <= 2 % of |theta_p|. "
        + _integration(s, _EXAMPLE1_RECORD, s.example1_t_final)
    )
    parameters = {
        "theta_p": list(EXAMPLE1_THETA_P),
        "theta_m": list(EXAMPLE1_THETA_M),
        "models": EXAMPLE1_MODELS,
        "gamma": s.example1_gain,
        "alpha_gain": s.example1_gain,
        "theta_hat0": centroid,
        "reference_input": s.input_formula,
        "t_final": s.example1_t_final,
        "dt": DT,
        "record_interval": _EXAMPLE1_RECORD * DT,
    }
    return text, parameters


#: "Barely commenced": less than this share of the initial parameter error removed.
BARELY = 0.5
#: "Orders of magnitude": a ratio of at least 100 (two orders; one order is 10).
ORDERS = 100.0


def rate_ratios(initial: float, final_second: Any, final_first: Any) -> np.ndarray:
    """The ratio of the two methods' average exponential convergence rates over a run,
    ln(e(0) / e_second(T)) / ln(e(0) / e_first(T)) for the parameter error e, elementwise over
    arrays of final errors; NaN (not comparable) where first level's error did not decrease or
    a final error is not finite."""
    second = np.asarray(final_second, dtype=float)
    first = np.asarray(final_first, dtype=float)
    comparable = np.isfinite(second) & np.isfinite(first) & (first < initial)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log(initial / second) / np.log(initial / first)
    result: np.ndarray = np.where(comparable, ratio, np.nan)
    return result


def models_progress(result: Result, at: float) -> List[float]:
    """For each model of a bank run: the share of its initial distance to theta_p that it has
    covered by time ``at`` (the first recorded time at or after it), 1 - |theta_i(at) -
    theta_p(at)| / |theta_i(0) - theta_p(0)|."""
    models = result.theta_models
    if models is None:
        raise ValueError("result: expected a run with a bank of models (theta_models), got none")
    k = min(int(np.searchsorted(result.time, at)), len(result.time) - 1)
    start = np.linalg.norm(models[0] - result.theta_p[0], axis=1)
    then = np.linalg.norm(models[k] - result.theta_p[k], axis=1)
    return [float(v) for v in 1.0 - then / start]


def figure2(runs: PaperRuns) -> FigureReport:
    """Figure 2: Example 1's parameter estimates, first level vs second level, and the three
    adaptive models of second level."""
    pair = runs.example1()
    s = runs.settings
    first, second = pair[FIRST], pair[SECOND]
    initial = float(np.linalg.norm(first.parameter_error[0]))
    removed = 1.0 - first.metrics.final_parameter_error / initial
    t_second = finite_or_none(second.metrics.parameter_convergence_time)
    t_first = finite_or_none(first.metrics.parameter_convergence_time)
    progress = models_progress(second, t_second if t_second is not None else s.example1_t_final)
    rates = finite_or_none(
        float(rate_ratios(initial, second.metrics.final_parameter_error, first.metrics.final_parameter_error))
    )
    quantities = [
        Quantity("parameter convergence time, second level", "s", "about 16", t_second),
        Quantity("parameter convergence time, first level", "s", 'not reached ("barely commenced")', t_first),
        Quantity(
            f"share of the initial parameter error removed by {s.example1_t_final:g} s, first level",
            "%",
            "small",
            100.0 * removed,
        ),
        Quantity(
            "final |theta-hat - theta_p|, second level",
            "",
            "≈ 0",
            finite_or_none(second.metrics.final_parameter_error),
        ),
        Quantity(
            "final |theta-hat - theta_p|, first level",
            "",
            "not stated",
            finite_or_none(first.metrics.final_parameter_error),
        ),
        Quantity(
            "share of the way to theta_p the three adaptive models have come when second level converges",
            "",
            '"barely commenced"',
            progress,
        ),
        Quantity(
            "ratio of the average convergence rates, second / first level",
            "",
            '"orders of magnitude"',
            rates,
        ),
    ]
    claims = [
        Claim(
            Statements.SECOND_CONVERGES_FIRST_BARELY,
            t_second is not None and less(t_second, t_first) and removed < BARELY,
            f"second level enters the 2 % band for good at {seconds(t_second)}; first level "
            f"{'never does' if t_first is None else 'does at ' + seconds(t_first)} within "
            f"{s.example1_t_final:g} s and removes {100 * removed:.1f} % of its initial error.",
        ),
        Claim(
            Statements.CONVERGES_IN_16_S,
            about(t_second, 16.0),
            f"{seconds(t_second)} ({ABOUT_RULE}). The paper gives neither its input nor its gains; "
            "the time moves with the gain (see the sensitivity table).",
        ),
        Claim(
            Statements.MODELS_BARELY_COMMENCED,
            t_second is not None and max(progress) < BARELY,
            f"at {seconds(t_second)} the three models have come "
            + ", ".join(f"{100 * p:.1f} %" for p in progress)
            + f" of the way from their start to theta_p (we count 'barely' as under {100 * BARELY:.0f} %, "
            "as for first level's single model).",
        ),
        Claim(
            Statements.ORDERS_OF_MAGNITUDE,
            rates is not None and rates >= ORDERS,
            "the average exponential rate of the parameter error over the run, ln(e(0) / e(T)) / T, is "
            + (
                "not comparable (first level's error did not decrease)"
                if rates is None
                else f"{rates:.3g} times larger with second level (10^{math.log10(rates):.2f})"
            )
            + f"; 'orders of magnitude' needs at least {ORDERS:g} (one order is 10).",
        ),
    ]
    text, parameters = _example1_parameters(s)
    return FigureReport(
        "figure2",
        "Figure 2 — Example 1: parameter convergence",
        text,
        parameters,
        quantities,
        claims,
        {"pair": pair},
    )


def figure3(runs: PaperRuns) -> FigureReport:
    """Figure 3: Example 1's tracking error, first level vs second level."""
    pair = runs.example1()
    s = runs.settings
    tracking = tracking_summary(pair)
    settle: Dict[str, Dict[str, Optional[float]]] = {}
    for name, result in pair.items():
        norm = norms(result.tracking_error)
        settle[name] = {
            "absolute": settle_time(result.time, norm, result.scenario.tracking_tolerance, _MIN_HOLD),
            "relative": settle_time(result.time, norm, 0.1 * float(norm.max()), _MIN_HOLD),
        }
    quantities = [
        Quantity("|e_c| <= 0.01 from, second level", "s", "about 3", settle[SECOND]["absolute"]),
        Quantity("|e_c| <= 0.01 from, first level", "s", "not stated", settle[FIRST]["absolute"]),
        Quantity("|e_c| <= 10 % of its peak from, second level", "s", "about 3", settle[SECOND]["relative"]),
        Quantity("|e_c| <= 10 % of its peak from, first level", "s", "not stated", settle[FIRST]["relative"]),
    ]
    for label, key in (
        ("RMS |e_c| over the run", "rms"),
        ("RMS |e_c| over the last half", "rms_last_half"),
        ("peak |e_c|", "peak"),
    ):
        for name in (SECOND, FIRST):
            quantities.append(Quantity(f"{label}, {name}", "", "not stated", tracking[name][key]))
    t_rel, t_abs = settle[SECOND]["relative"], settle[SECOND]["absolute"]
    claims = [
        Claim(
            Statements.TRACKING_CONVERGES_IN_3_S,
            about(t_rel, 3.0) or about(t_abs, 3.0),
            f"second level's |e_c| stays below 10 % of its peak from {seconds(t_rel)} and below 0.01 "
            f"from {seconds(t_abs)} ({ABOUT_RULE}; the paper does not state its band). A settling time "
            f"counts only if the error then stays in the band for {_MIN_HOLD:g} s or more.",
        ),
        Claim(
            Statements.SECOND_TRACKS_BETTER,
            less(tracking[SECOND]["rms"], tracking[FIRST]["rms"]),
            f"RMS |e_c| {_g(tracking[SECOND]['rms'])} (second level) vs {_g(tracking[FIRST]['rms'])} "
            f"(first level); over the last half {_g(tracking[SECOND]['rms_last_half'])} vs "
            f"{_g(tracking[FIRST]['rms_last_half'])}.",
        ),
    ]
    text, parameters = _example1_parameters(s)
    data = {"pair": pair, "settle": settle}
    return FigureReport(
        "figure3", "Figure 3 — Example 1: tracking error", text, parameters, quantities, claims, data
    )


def _g(value: Optional[float]) -> str:
    return "not reached" if value is None else f"{value:.3g}"


def _varying_parameters(number: int, s: PaperSettings) -> Tuple[str, Dict[str, Any]]:
    models = varying_models()
    lower, upper = VARYING_BOX
    centroid = [float(v) for v in models.mean(axis=0)]
    if number == 1:
        variation = "theta_p(t) = [3 + sin 0.5t, 4 + cos 0.5t, 3]"
    else:
        variation = (
            f"theta_p(t) = [3 + f(t), 4 + f(t), 3], f a zero-mean square wave of amplitude 1 and period "
            f"{s.square_period:g} s (+1 first; the paper says both 'a period of 40 units' and 'intervals "
            "of 10 units': the default is 40, `--square-period 20` is the other reading)"
        )
    text = (
        f"Experiment {number}: third order plant, {variation}, x_p(0) = [1, 0, 0]; reference model "
        f"theta_m = {list(VARYING_THETA_M)} (poles -1, -3, -5), Q = I; r(t) = {s.input_formula}. Single "
        f"model: first level indirect MRAC, gamma = {s.varying_gain:g}, theta-hat(0) = "
        f"[{', '.join(f'{v:g}' for v in centroid)}] (the models' centroid). Multiple models: four fixed "
        f"models {_format_models(models)}, x̂_i(0) = x_p(0) (our choice, the paper gives none: the "
        f"corner simplex around the box [{lower[0]:g}, {upper[0]:g}] x [{lower[1]:g}, {upper[1]:g}] x "
        f"{{{lower[2]:g}}} that theta_p(t) stays in, after widening the box by half its width on "
        "every side, or by 0.5 where it is flat), alpha_gain = "
        f"{s.varying_gain:g} (the same value as gamma), alpha(0) = 1/4 each. "
        + _integration(s, _VARYING_RECORD, s.varying_t_final)
    )
    parameters: Dict[str, Any] = {
        "experiment": number,
        "theta_p": variation,
        "theta_m": list(VARYING_THETA_M),
        "models": models.tolist(),
        "theta_hat0": centroid,
        "gamma": s.varying_gain,
        "alpha_gain": s.varying_gain,
        "reference_input": s.input_formula,
        "t_final": s.varying_t_final,
        "dt": DT,
        "record_interval": _VARYING_RECORD * DT,
    }
    if number == 2:
        parameters["square_period"] = s.square_period
    return text, parameters


def figure4(runs: PaperRuns) -> FigureReport:
    """Figure 4: the variation of theta_p in both experiments (no simulation)."""
    s = runs.settings
    t = np.linspace(0.0, s.varying_t_final, 4001)
    paths = {
        number: np.stack(
            [np.asarray(signal(t), dtype=float) for signal in experiment_theta(number, s.square_period)],
            axis=1,
        )
        for number in (1, 2)
    }
    models = varying_models()
    outside = {number: int(np.sum(~_in_simplex(models, path))) for number, path in paths.items()}
    claims = [
        Claim(
            "The parameters of both experiments stay in the hull of the models.",
            all(count == 0 for count in outside.values()),
            f"of {len(t)} sampled times over {s.varying_t_final:g} s, theta_p(t) lies outside the hull of "
            f"the four models at {outside[1]} (Experiment 1) and {outside[2]} (Experiment 2).",
            kind="ours",
        )
    ]
    ranges = {j: (float(paths[1][:, j].min()), float(paths[1][:, j].max())) for j in (0, 1)}
    quantities = [
        Quantity("theta_p,1 ranges over", "", "[2, 4]", list(ranges[0])),
        Quantity("theta_p,2 ranges over", "", "[3, 5]", list(ranges[1])),
        Quantity("period of f", "s", "40 (or 20: 'intervals of 10 units')", s.square_period),
    ]
    text = (
        "The variation of the third order plant's parameters: Experiment 1, theta_p(t) = "
        "[3 + sin 0.5t, 4 + cos 0.5t, 3], a circle of radius 1 about [3, 4] traversed every 4 pi s; "
        f"Experiment 2, [3 + f(t), 4 + f(t), 3] with f the square wave of period {s.square_period:g} s, "
        "jumping between [2, 3] and [4, 5] on the diagonal. The models' hull cut at theta_3 = 3 is drawn."
    )
    return FigureReport(
        "figure4",
        "Figure 4 — the time-varying parameters",
        text,
        {"square_period": s.square_period, "models": models.tolist()},
        quantities,
        claims,
        {"time": t, "paths": paths, "f": paths[2][:, 0] - 3.0, "models": models},
    )


def _in_simplex(models: np.ndarray, points: np.ndarray) -> np.ndarray:
    """For each row of ``points`` (shape (K, n)), whether it lies in the hull of the n + 1
    affinely independent ``models``: all barycentric coordinates >= -1e-12. Shape (K,)."""
    augmented = np.vstack([np.asarray(models, dtype=float).T, np.ones(len(models))])
    weights = np.linalg.solve(augmented, np.vstack([np.asarray(points, dtype=float).T, np.ones(len(points))]))
    result: np.ndarray = np.all(weights >= -1e-12, axis=0)
    return result


def _tracking_figure(runs: PaperRuns, number: int, name: str) -> FigureReport:
    pair = runs.experiment(number)
    s = runs.settings
    tracking = tracking_summary(pair)
    quantities = []
    for label, key in (
        ("RMS |e_c| over the run", "rms"),
        ("RMS |e_c| over the last half", "rms_last_half"),
        ("peak |e_c|", "peak"),
    ):
        for method in (FIRST, SECOND):
            quantities.append(
                Quantity(f"{label}, {_METHOD_NAMES[method]}", "", "not stated", tracking[method][key])
            )
    run_ratio = ratio(tracking[FIRST]["rms"], tracking[SECOND]["rms"])
    quantities.append(Quantity("RMS ratio single / multiple", "", "> 1 (figure)", run_ratio))
    claims = [
        Claim(
            Statements.MULTIPLE_TRACK_BETTER,
            less(tracking[SECOND]["rms"], tracking[FIRST]["rms"])
            and less(tracking[SECOND]["rms_last_half"], tracking[FIRST]["rms_last_half"]),
            f"RMS |e_c| {_g(tracking[SECOND]['rms'])} vs {_g(tracking[FIRST]['rms'])} over the run "
            f"({_g(run_ratio)} times smaller), {_g(tracking[SECOND]['rms_last_half'])} vs "
            f"{_g(tracking[FIRST]['rms_last_half'])} over the last half." + _peak_note(tracking, "output"),
        )
    ]
    text, parameters = _varying_parameters(number, s)
    title = f"Figure {name[-1]} — Experiment {number}: output tracking error, single vs multiple models"
    return FigureReport(
        name, title, text, parameters, quantities, claims, {"pair": pair, "experiment": number}
    )


def _peak_note(summary: Dict[str, Dict[str, Optional[float]]], what: str) -> str:
    """A remark when the peak error disagrees with the RMS ordering."""
    first, second = summary[FIRST]["peak"], summary[SECOND]["peak"]
    if first is not None and second is not None and second > first:
        return (
            f" The peak {what} error, though, is larger with multiple models ({second:.3g} vs {first:.3g}): "
            "the transient right after a jump, before alpha has moved."
        )
    return ""


def figure5(runs: PaperRuns) -> FigureReport:
    """Figure 5: Experiment 1's output tracking error, single vs multiple models."""
    return _tracking_figure(runs, 1, "figure5")


def figure6(runs: PaperRuns) -> FigureReport:
    """Figure 6: Experiment 2's output tracking error, single vs multiple models."""
    return _tracking_figure(runs, 2, "figure6")


#: Size of each jump of Experiment 2's theta_p, from [2, 3, 3] to [4, 5, 3] and back.
JUMP_SIZE = 2.0 * math.sqrt(2.0)


def recovery(result: Result, period: float) -> Dict[str, Any]:
    """How a run copes with Experiment 2's jumps (every ``period``/2 s from ``period``/2 on).

    Over each whole interval between jumps: the time after the jump until |theta-hat -
    theta_p| stays within 10 % of the jump size (holding for at least a tenth of the interval),
    and the error at the end of the interval (just before the next jump).

    Returns
    -------
    dict
        ``times`` (per jump, None if not recovered), ``median`` (of the recovered, or None),
        ``recovered`` and ``jumps`` (counts), ``settled`` (median error before a jump, or None).
    """
    error = norms(result.parameter_error)
    t = np.asarray(result.time, dtype=float)
    half = 0.5 * period
    times: List[Optional[float]] = []
    settled = []
    # Whole intervals only: the last one may be cut short by the end of the run.
    for start in np.arange(0.0, float(t[-1]) - half + 1e-9, half):
        window = (t >= start) & (t < start + half)
        if not window.any():
            continue
        settled.append(float(error[window][-1]))
        if start > 0.0:
            times.append(settle_time(t[window] - start, error[window], 0.1 * JUMP_SIZE, 0.1 * half))
    reached = [x for x in times if x is not None]
    return {
        "times": times,
        "median": float(np.median(reached)) if reached else None,
        "recovered": len(reached),
        "jumps": len(times),
        "settled": float(np.median(settled)) if settled else None,
    }


def figure7(runs: PaperRuns) -> FigureReport:
    """Figure 7: Experiment 2's parameter tracking error, single vs multiple models."""
    pair = runs.experiment(2)
    s = runs.settings
    summary = parameter_summary(pair)
    coping = {method: recovery(result, s.square_period) for method, result in pair.items()}
    quantities = []
    for label, key in (
        ("RMS |theta-hat - theta_p| over the run", "rms"),
        ("RMS |theta-hat - theta_p| over the last half", "rms_last_half"),
        ("peak |theta-hat - theta_p|", "peak"),
    ):
        for method in (FIRST, SECOND):
            quantities.append(
                Quantity(f"{label}, {_METHOD_NAMES[method]}", "", "not stated", summary[method][key])
            )
    quantities.append(
        Quantity("jumps followed by a whole interval", "", "not stated", coping[SECOND]["jumps"])
    )
    for label, key, unit in (
        ("median |theta-hat - theta_p| just before each jump", "settled", ""),
        ("jumps recovered from (within 10 % of the jump) before the next", "recovered", ""),
        ("median time to within 10 % of the jump", "median", "s"),
    ):
        for method in (FIRST, SECOND):
            quantities.append(
                Quantity(f"{label}, {_METHOD_NAMES[method]}", unit, "not stated", coping[method][key])
            )
    claims = [
        Claim(
            Statements.FOLLOWS_JUMPS,
            less(summary[SECOND]["rms"], summary[FIRST]["rms"])
            and coping[SECOND]["recovered"] > coping[FIRST]["recovered"],
            f"RMS parameter error {_g(summary[SECOND]['rms'])} (multiple) vs {_g(summary[FIRST]['rms'])} "
            f"(single); back within 10 % of the jump before the next jump: {coping[SECOND]['recovered']} of "
            f"{coping[SECOND]['jumps']} jumps vs {coping[FIRST]['recovered']} of {coping[FIRST]['jumps']}."
            + _peak_note(summary, "parameter"),
        )
    ]
    text, parameters = _varying_parameters(2, s)
    return FigureReport(
        "figure7",
        "Figure 7 — Experiment 2: parameter tracking error, single vs multiple models",
        text,
        parameters,
        quantities,
        claims,
        {"pair": pair, "experiment": 2},
    )


#: The figures in order: name -> function of the runs.
FIGURES: Dict[str, Callable[[PaperRuns], FigureReport]] = {
    figure.__name__: figure for figure in (figure1, figure2, figure3, figure4, figure5, figure6, figure7)
}
