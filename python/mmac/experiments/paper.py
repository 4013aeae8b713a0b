"""The paper's figures as experiments: the runs, the measured quantities, the paper's claims.

Each ``figureN(runs)`` returns a :class:`FigureReport`: the scenario in words and as
parameters, a table of quantities (the paper's value next to ours) and the paper's claims with
whether our measurements support them. :class:`PaperRuns` holds the settings and runs each
simulation once, so figures that share runs (2 and 3; 5, 6 and 7) do not repeat them.
:func:`sensitivity` checks that the conclusions survive other gains and inputs.

Choices the paper leaves open (documented in the report): the reference input (two sinusoids,
:func:`~mmac.experiments.example1.example1_reference_input`), the gains (first level gain
equal to the alpha law's gain, :class:`PaperSettings`), the models of Figure 1
(:data:`~mmac.experiments.design.ALGEBRAIC_MODELS`) and of Figures 4-7
(:func:`~mmac.experiments.time_varying.varying_models`), and the period of Experiment 2's
square wave (:data:`~mmac.experiments.time_varying.SQUARE_PERIOD`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..controllers import Controller, IndirectMRAC, SecondLevel
from ..result import Result
from ..signals import Signal, sine, square
from ..simulation import simulate
from ._common import rms, rounded, significant
from .design import ALGEBRAIC_MODELS, ALGEBRAIC_THETA_M, ALGEBRAIC_THETA_P, algebraic_estimation
from .example1 import (
    EXAMPLE1_MODELS,
    EXAMPLE1_THETA_M,
    EXAMPLE1_THETA_P,
    example1,
    example1_models_centroid,
    example1_reference_input,
)
from .time_varying import (
    VARYING_THETA_M,
    square_wave_theta,
    time_varying_scenario,
    varying_models,
    varying_plant_theta,
)

__all__ = [
    "FIGURES",
    "Claim",
    "FigureReport",
    "PaperRuns",
    "PaperSettings",
    "Quantity",
    "REFERENCE_INPUTS",
    "settle_time",
    "sensitivity",
]

#: Single model (first level) and multiple models (second level), the keys of every run pair.
FIRST, SECOND = "first level", "second level"

#: The reference inputs of the sensitivity table, by name; "two sines" is the default.
REFERENCE_INPUTS: Dict[str, Signal] = {
    "two sines": example1_reference_input(),
    "three sines": sine(5.0, 0.5) + sine(5.0, 2.0) + sine(5.0, 5.0),
    "square wave": square(10.0, 5.0),
}
_INPUT_FORMULAS = {
    "two sines": "10 sin t + 5 sin 3t",
    "three sines": "5 sin 0.5t + 5 sin 2t + 5 sin 5t",
    "square wave": "a square wave of amplitude 10 and period 5 s",
}


@dataclass(frozen=True)
class PaperSettings:
    """What the paper leaves open, with our defaults.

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
        statement, "intervals of 10 units").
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

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Quantity:
    """One row of a figure's table: what is measured, the paper's value, ours.

    ``measured`` is a float, a list of floats, or None for "not reached"; ``paper`` is the
    paper's statement as text ("about 16", or "not stated")."""

    name: str
    unit: str
    paper: str
    measured: Any

    def to_dict(self) -> Dict[str, Any]:
        return {"quantity": self.name, "unit": self.unit, "paper": self.paper, "measured": self.measured}


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and whether our measurement supports it, with the evidence."""

    statement: str
    holds: bool
    evidence: str

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


@dataclass
class FigureReport:
    """One figure of the paper, reproduced.

    Attributes
    ----------
    name : str
        ``"figure1"`` ... ``"figure7"``.
    title : str
    scenario : str
        The scenario in one paragraph, every parameter named.
    parameters : dict
        The same parameters as plain data (for report.json).
    quantities : list of Quantity
    claims : list of Claim
    data : dict
        What the figure draws (results, signals); not written to the report.
    """

    name: str
    title: str
    scenario: str
    parameters: Dict[str, Any]
    quantities: List[Quantity]
    claims: List[Claim]
    data: Dict[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> Dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "scenario": self.scenario,
            "parameters": self.parameters,
            "quantities": [q.to_dict() for q in self.quantities],
            "claims": [c.to_dict() for c in self.claims],
        }


# --------------------------------------------------------------------------- measurements


def settle_time(time: np.ndarray, values: np.ndarray, threshold: float) -> Optional[float]:
    """The first recorded time from which ``values`` (shape (K,)) stays at or below
    ``threshold``: 0 if it never exceeds it, None if it ends above it."""
    values = np.asarray(values, dtype=float)
    above = np.flatnonzero(~(values <= threshold))
    if above.size == 0:
        return 0.0
    if above[-1] == values.size - 1:
        return None
    return significant(float(time[above[-1] + 1]), 4)


def _finite_or_none(value: float, digits: int = 3) -> Optional[float]:
    return significant(value, digits) if math.isfinite(value) else None


def _seconds(value: Optional[float]) -> str:
    return "not reached" if value is None else f"{value:.3g} s"


def _norms(values: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(values, dtype=float), axis=1)


class PaperRuns:
    """The simulations behind the figures, each run once on first use.

    Parameters
    ----------
    settings : PaperSettings, optional
    """

    def __init__(self, settings: Optional[PaperSettings] = None) -> None:
        self.settings = settings if settings is not None else PaperSettings()
        if self.settings.reference_input not in REFERENCE_INPUTS:
            from ..errors import ConfigurationError

            raise ConfigurationError(
                f"settings.reference_input: expected one of {sorted(REFERENCE_INPUTS)}, "
                f"got {self.settings.reference_input!r}",
                field="settings.reference_input",
            )
        self._cache: Dict[str, Any] = {}

    @property
    def reference_input(self) -> Signal:
        return REFERENCE_INPUTS[self.settings.reference_input]

    def _once(self, key: str, make: Callable[[], Any]) -> Any:
        if key not in self._cache:
            self._cache[key] = make()
        return self._cache[key]

    def algebraic(self) -> Dict[str, Any]:
        """Figure 1's runs (:func:`~mmac.experiments.design.algebraic_estimation`)."""
        s = self.settings
        return self._once(
            "algebraic",
            lambda: algebraic_estimation(t_final=s.algebraic_t_final, backend=s.backend),
        )

    def example1(self) -> Dict[str, Result]:
        """Example 1, first level indirect MRAC and second level with adaptive models, the
        same gamma, the same initial estimate (the models' centroid), the same input."""
        return self._once("example1", lambda: example1_pair(self.settings, self.reference_input))

    def experiment(self, number: int) -> Dict[str, Result]:
        """Experiment 1 (sinusoidal theta_p) or 2 (square wave): a single adaptive model
        (first level indirect MRAC) and four fixed models (second level)."""
        return self._once(
            f"experiment{number}",
            lambda: experiment_pair(number, self.settings, self.reference_input),
        )


def example1_pair(settings: PaperSettings, reference_input: Signal) -> Dict[str, Result]:
    """Example 1 under ``settings``: {"first level": ..., "second level": ...}."""
    gain = settings.example1_gain
    controllers: Dict[str, Controller] = {
        FIRST: IndirectMRAC(theta0=example1_models_centroid(), gamma=gain),
        SECOND: SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=gain, alpha_gain=gain),
    }
    return {
        name: simulate(
            example1(controller, t_final=settings.example1_t_final).replace(reference_input=reference_input),
            backend=settings.backend,
            raise_on_failure=False,
        )
        for name, controller in controllers.items()
    }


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
    return {
        name: simulate(
            time_varying_scenario(
                theta, controller, t_final=settings.varying_t_final, reference_input=reference_input
            ),
            backend=settings.backend,
            raise_on_failure=False,
        )
        for name, controller in controllers.items()
    }


def _tracking_summary(pair: Dict[str, Result]) -> Dict[str, Dict[str, Optional[float]]]:
    """RMS of |e_c| over the run and over its last half, and the peak, per method."""
    summary = {}
    for name, result in pair.items():
        half = 0.5 * float(result.time[-1])
        summary[name] = {
            "rms": _finite_or_none(rms(result.time, result.tracking_error)),
            "rms_last_half": _finite_or_none(rms(result.time, result.tracking_error, since=half)),
            "peak": _finite_or_none(result.metrics.max_tracking_error),
        }
    return summary


def _parameter_summary(pair: Dict[str, Result]) -> Dict[str, Dict[str, Optional[float]]]:
    """RMS of |theta_hat - theta_p| over the run and over its last half, per method."""
    summary = {}
    for name, result in pair.items():
        half = 0.5 * float(result.time[-1])
        summary[name] = {
            "rms": _finite_or_none(rms(result.time, result.parameter_error)),
            "rms_last_half": _finite_or_none(rms(result.time, result.parameter_error, since=half)),
        }
    return summary


def _ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
    if a is None or b is None or b == 0.0:
        return None
    return significant(a / b)


# --------------------------------------------------------------------------- the figures


def _format_models(models: Any) -> str:
    return ", ".join(f"[{', '.join(f'{v:g}' for v in row)}]" for row in np.asarray(models, dtype=float))


def figure1(runs: PaperRuns) -> FigureReport:
    """Figure 1: algebraic estimation of alpha at t = 0.5, 1, 1.5 s, control switched on then."""
    data = runs.algebraic()
    s = runs.settings
    rows = data["rows"]
    alpha_star = np.array(rows[0]["alpha*"])
    quantities = [
        Quantity(
            f"alpha estimated at {row['instant (s)']:g} s",
            "",
            "≈ [0.347, 0.253, 0.400]",
            row["alpha estimated"],
        )
        for row in rows
    ]
    quantities.append(
        Quantity("alpha* (barycentric coordinates of theta_p)", "", "not stated", rounded(alpha_star))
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
    # From the runs, not the rounded table: the estimate is alpha at the first record after t_e.
    worst = max(
        float(np.abs(result.alpha[result.time >= instant][0] - alpha_star).max())
        for instant, result in data["results"].items()
    )
    peaks = [row["peak abs(e_c1) after the switch"] for row in rows]
    claims = [
        Claim(
            "One algebraic estimate gives the exact weights alpha* (noise-free, fixed models).",
            worst < 1e-4,
            f"the three estimates differ from alpha* by at most {worst:.1e}.",
        ),
        Claim(
            "The later the estimate, the larger the error: the unstable plant drifts open loop "
            "until control starts.",
            bool(np.all(np.diff(peaks) > 0)),
            "peak |e_c1| after the switch: " + ", ".join(f"{p:g}" for p in peaks) + ".",
        ),
    ]
    scenario = (
        f"Plant theta_p = {list(ALGEBRAIC_THETA_P)} (open-loop unstable), x_p(0) = [1, 0]; "
        f"reference model theta_m = {list(ALGEBRAIC_THETA_M)}, Q = I; three fixed models "
        f"{_format_models(ALGEBRAIC_MODELS)} (our choice: the paper gives none; their barycentric "
        f"coordinates of theta_p are the paper's estimate, so the paper's alpha-hat is alpha*). "
        f"u = r until alpha is estimated once, algebraically from E(t) alpha-bar = -e_N(t) at "
        f"t_e = 0.5, 1 or 1.5 s (one run each), then u = (theta_m - theta-hat)^T x_p + r. "
        f"r(t) = {_INPUT_FORMULAS[s.reference_input]}; RK4, dt = 1e-3 s, {s.algebraic_t_final:g} s."
    )
    return FigureReport(
        "figure1",
        "Figure 1 — algebraic estimation of alpha, control switched on at the estimate",
        scenario,
        {
            "theta_p": list(ALGEBRAIC_THETA_P),
            "theta_m": list(ALGEBRAIC_THETA_M),
            "models": np.asarray(ALGEBRAIC_MODELS).tolist(),
            "instants": [row["instant (s)"] for row in rows],
            "reference_input": _INPUT_FORMULAS[s.reference_input],
            "t_final": s.algebraic_t_final,
            "dt": 1e-3,
        },
        quantities,
        claims,
        data,
    )


def _example1_parameters(s: PaperSettings) -> Tuple[str, Dict[str, Any]]:
    centroid = example1_models_centroid()
    text = (
        f"Example 1: plant theta_p = {list(EXAMPLE1_THETA_P)} (unstable), x_p(0) = [1, 0]; reference "
        f"model theta_m = {list(EXAMPLE1_THETA_M)}, Q = I; r(t) = {_INPUT_FORMULAS[s.reference_input]} "
        f"(the paper gives no input). First level: indirect MRAC, gamma = {s.example1_gain:g}, "
        f"theta-hat(0) = [{centroid[0]:.3g}, {centroid[1]:.3g}]. Second level: three adaptive models "
        f"{_format_models(EXAMPLE1_MODELS)} with the same gamma = {s.example1_gain:g}, the alpha law "
        f"with alpha_gain = {s.example1_gain:g}, alpha(0) = [1/3, 1/3, 1/3] (so the same "
        f"theta-hat(0)). RK4, dt = 1e-3 s, {s.example1_t_final:g} s. Parameter band: "
        "|theta-hat - theta_p| <= 2 % of |theta_p|."
    )
    parameters = {
        "theta_p": list(EXAMPLE1_THETA_P),
        "theta_m": list(EXAMPLE1_THETA_M),
        "models": EXAMPLE1_MODELS,
        "gamma": s.example1_gain,
        "alpha_gain": s.example1_gain,
        "theta_hat0": centroid,
        "reference_input": _INPUT_FORMULAS[s.reference_input],
        "t_final": s.example1_t_final,
        "dt": 1e-3,
    }
    return text, parameters


def figure2(runs: PaperRuns) -> FigureReport:
    """Figure 2: Example 1's parameter estimates, first level vs second level."""
    pair = runs.example1()
    s = runs.settings
    first, second = pair[FIRST], pair[SECOND]
    initial = float(np.linalg.norm(first.parameter_error[0]))
    removed = 1.0 - first.metrics.final_parameter_error / initial
    t_second = _finite_or_none(second.metrics.parameter_convergence_time)
    t_first = _finite_or_none(first.metrics.parameter_convergence_time)
    quantities = [
        Quantity("parameter convergence time, second level", "s", "about 16", t_second),
        Quantity("parameter convergence time, first level", "s", 'not reached ("barely commenced")', t_first),
        Quantity(
            f"share of the initial parameter error removed at {s.example1_t_final:g} s, first level",
            "",
            "small",
            significant(removed),
        ),
        Quantity(
            "final |theta-hat - theta_p|, second level",
            "",
            "≈ 0",
            _finite_or_none(second.metrics.final_parameter_error),
        ),
        Quantity(
            "final |theta-hat - theta_p|, first level",
            "",
            "not stated",
            _finite_or_none(first.metrics.final_parameter_error),
        ),
    ]
    holds_fast = t_second is not None and (t_first is None or t_first > t_second)
    claims = [
        Claim(
            "Second level adaptation converges while first level has barely commenced.",
            holds_fast and removed < 0.5,
            f"second level enters the 2 % band for good at {_seconds(t_second)}, first level "
            f"{'never' if t_first is None else 'at ' + _seconds(t_first)} within "
            f"{s.example1_t_final:g} s and removes only {100 * removed:.0f} % of its initial error.",
        ),
        Claim(
            "Second level adaptation converges in about 16 s.",
            _about(t_second, 16.0),
            f"{_seconds(t_second)} ({_ABOUT_RULE}). Our input and gains are not the paper's (it gives "
            "neither); the sensitivity table shows how the time moves with them.",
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
    tracking = _tracking_summary(pair)
    settle: Dict[str, Dict[str, Optional[float]]] = {}
    for name, result in pair.items():
        norm = _norms(result.tracking_error)
        settle[name] = {
            "absolute": _finite_or_none(result.metrics.tracking_convergence_time),
            "relative": settle_time(result.time, norm, 0.1 * float(norm.max())),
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
    t_rel = settle[SECOND]["relative"]
    claims = [
        Claim(
            "The tracking error of second level adaptation converges in about 3 s.",
            _about(t_rel, 3.0),
            f"second level's |e_c| stays below 10 % of its peak from {_seconds(t_rel)} ({_ABOUT_RULE}) "
            f"and below 0.01 from {_seconds(settle[SECOND]['absolute'])}; how soon depends on the "
            "band, which the paper does not state.",
        ),
        Claim(
            "Second level adaptation tracks better than first level.",
            _less(tracking[SECOND]["rms"], tracking[FIRST]["rms"]),
            f"RMS |e_c| {tracking[SECOND]['rms']} (second level) vs {tracking[FIRST]['rms']} (first "
            f"level); over the last half {tracking[SECOND]['rms_last_half']} vs "
            f"{tracking[FIRST]['rms_last_half']}.",
        ),
    ]
    text, parameters = _example1_parameters(s)
    return FigureReport(
        "figure3",
        "Figure 3 — Example 1: tracking error",
        text,
        parameters,
        quantities,
        claims,
        {"pair": pair},
    )


#: How a measured time is held to the paper's "about T".
_ABOUT_RULE = "we count 'about T' as between T / 1.5 and 1.5 T"


def _about(measured: Optional[float], paper: float) -> bool:
    return measured is not None and paper / 1.5 <= measured <= 1.5 * paper


def _less(a: Optional[float], b: Optional[float]) -> bool:
    return a is not None and (b is None or a < b)


def _varying_parameters(number: int, s: PaperSettings) -> Tuple[str, Dict[str, Any]]:
    models = varying_models()
    if number == 1:
        variation = "theta_p(t) = [3 + sin 0.5t, 4 + cos 0.5t, 3]"
    else:
        variation = (
            f"theta_p(t) = [3 + f(t), 4 + f(t), 3], f a zero-mean square wave of amplitude 1 and "
            f"period {s.square_period:g} s (+1 first; the paper says both 'a period of 40 units' and "
            "'intervals of 10 units': the default is 40, `--square-period 20` is the other reading)"
        )
    text = (
        f"Experiment {number}: third order plant, {variation}, x_p(0) = [1, 0, 0]; reference model "
        f"theta_m = {list(VARYING_THETA_M)} (poles -1, -3, -5), Q = I; r(t) = "
        f"{_INPUT_FORMULAS[s.reference_input]}. Single model: first level indirect MRAC with gamma = "
        f"{s.varying_gain:g} from the models' centroid. Multiple models: four fixed models "
        f"{_format_models(models)} (our choice, the paper gives none: the corner simplex around the "
        f"box [2, 4] x [3, 5] x {{3}} that theta_p(t) stays in, widened by 0.5), alpha_gain = "
        f"{s.varying_gain:g} (the same value as gamma), alpha(0) = 1/4. RK4, dt = 1e-3 s, "
        f"{s.varying_t_final:g} s."
    )
    parameters = {
        "experiment": number,
        "theta_p": variation,
        "theta_m": list(VARYING_THETA_M),
        "models": models.tolist(),
        "gamma": s.varying_gain,
        "alpha_gain": s.varying_gain,
        "reference_input": _INPUT_FORMULAS[s.reference_input],
        "t_final": s.varying_t_final,
        "dt": 1e-3,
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
            [np.asarray(sig(t), dtype=float) for sig in experiment_theta(number, s.square_period)], axis=1
        )
        for number in (1, 2)
    }
    f = paths[2][:, 0] - 3.0
    models = varying_models()
    inside = all(_in_simplex(models, path) for path in paths.values())
    claims = [
        Claim(
            "The parameters of both experiments stay in the hull of the models.",
            inside,
            f"every sampled theta_p(t) of both experiments (4001 times each over {s.varying_t_final:g} s) "
            "lies in the hull of the four models.",
        )
    ]
    quantities = [
        Quantity(
            "range of theta_p,1 and theta_p,2 about [3, 4]",
            "",
            "±1",
            rounded(
                [paths[1][:, 0].min(), paths[1][:, 0].max(), paths[1][:, 1].min(), paths[1][:, 1].max()], 3
            ),
        ),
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
        {"time": t, "paths": paths, "f": f, "models": models},
    )


def _in_simplex(models: np.ndarray, points: np.ndarray) -> bool:
    """Whether every point (rows of ``points``, shape (K, n)) is in the hull of the n + 1
    affinely independent ``models``: all barycentric coordinates nonnegative (to 1e-12)."""
    augmented = np.vstack([models.T, np.ones(len(models))])
    weights = np.linalg.solve(augmented, np.vstack([points.T, np.ones(len(points))]))
    return bool(np.all(weights >= -1e-12))


def _tracking_figure(runs: PaperRuns, number: int, name: str) -> FigureReport:
    pair = runs.experiment(number)
    s = runs.settings
    tracking = _tracking_summary(pair)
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
    ratio = _ratio(tracking[FIRST]["rms"], tracking[SECOND]["rms"])
    quantities.append(Quantity("RMS ratio single / multiple", "", "> 1 (figure)", ratio))
    claims = [
        Claim(
            "Multiple models (second level) track the time-varying plant with a smaller output "
            "error than a single adaptive model.",
            _less(tracking[SECOND]["rms"], tracking[FIRST]["rms"])
            and _less(tracking[SECOND]["rms_last_half"], tracking[FIRST]["rms_last_half"]),
            f"RMS |e_c| {tracking[SECOND]['rms']} vs {tracking[FIRST]['rms']} over the run "
            f"({ratio}x smaller), {tracking[SECOND]['rms_last_half']} vs "
            f"{tracking[FIRST]['rms_last_half']} over the last half." + _peak_note(tracking),
        )
    ]
    text, parameters = _varying_parameters(number, s)
    title = f"Figure {name[-1]} — Experiment {number}: output tracking error, single vs multiple models"
    return FigureReport(
        name, title, text, parameters, quantities, claims, {"pair": pair, "experiment": number}
    )


_METHOD_NAMES = {FIRST: "single model", SECOND: "multiple models"}


def _peak_note(tracking: Dict[str, Dict[str, Optional[float]]]) -> str:
    """A remark when the peak error disagrees with the RMS ordering."""
    first, second = tracking[FIRST]["peak"], tracking[SECOND]["peak"]
    if first is not None and second is not None and second > first:
        return (
            f" The peak error, though, is larger with multiple models ({second} vs {first}): the "
            "transient right after a jump, before alpha has moved."
        )
    return ""


def figure5(runs: PaperRuns) -> FigureReport:
    """Figure 5: Experiment 1's output tracking error, single vs multiple models."""
    return _tracking_figure(runs, 1, "figure5")


def figure6(runs: PaperRuns) -> FigureReport:
    """Figure 6: Experiment 2's output tracking error, single vs multiple models."""
    return _tracking_figure(runs, 2, "figure6")


def figure7(runs: PaperRuns) -> FigureReport:
    """Figure 7: Experiment 2's parameter tracking error, single vs multiple models."""
    pair = runs.experiment(2)
    s = runs.settings
    parameters_error = _parameter_summary(pair)
    recovery = {method: _recovery_times(result, s.square_period) for method, result in pair.items()}
    quantities = []
    for label, key in (
        ("RMS |theta-hat - theta_p| over the run", "rms"),
        ("RMS |theta-hat - theta_p| over the last half", "rms_last_half"),
    ):
        for method in (FIRST, SECOND):
            quantities.append(
                Quantity(f"{label}, {_METHOD_NAMES[method]}", "", "not stated", parameters_error[method][key])
            )
    for method in (FIRST, SECOND):
        quantities.append(
            Quantity(
                f"median |theta-hat - theta_p| just before each jump, {_METHOD_NAMES[method]}",
                "",
                "not stated",
                recovery[method]["settled"],
            )
        )
    for method in (FIRST, SECOND):
        quantities.append(
            Quantity(
                f"median time to within 10 % of the jump after a jump, {_METHOD_NAMES[method]}",
                "s",
                "not stated",
                recovery[method]["median"],
            )
        )
        quantities.append(
            Quantity(
                f"jumps recovered from before the next, {_METHOD_NAMES[method]}",
                "",
                "not stated",
                recovery[method]["recovered"],
            )
        )
    claims = [
        Claim(
            "Multiple models follow the jumps of the parameters; a single model does not.",
            _less(parameters_error[SECOND]["rms"], parameters_error[FIRST]["rms"])
            and _recovered_more(recovery),
            f"RMS parameter error {parameters_error[SECOND]['rms']} (multiple) vs "
            f"{parameters_error[FIRST]['rms']} (single); within 10 % of the jump before the next "
            f"jump: {recovery[SECOND]['recovered']} vs {recovery[FIRST]['recovered']}.",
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


#: Jump of Experiment 2's theta_p at each switch of f: from [2, 3, 3] to [4, 5, 3] and back.
_JUMP = 2.0 * math.sqrt(2.0)


def _recovery_times(result: Result, period: float) -> Dict[str, Any]:
    """After each jump of f (every period/2 s from period/2 on), the time until
    |theta-hat - theta_p| stays within 10 % of the jump size until the next jump; and the error
    at the end of each interval over which theta_p holds (just before the next jump)."""
    error = _norms(result.parameter_error)
    t = result.time
    half = 0.5 * period
    times, settled = [], []
    # Whole intervals only: the last one may be cut short by the end of the run.
    for start in np.arange(0.0, float(t[-1]) - half + 1e-9, half):
        window = (t >= start) & (t < start + half)
        settled.append(float(error[window][-1]))
        if start > 0.0:
            times.append(settle_time(t[window] - start, error[window], 0.1 * _JUMP))
    reached = [x for x in times if x is not None]
    return {
        "times": times,
        "median": significant(float(np.median(reached))) if reached else None,
        "recovered": f"{len(reached)}/{len(times)}",
        "settled": significant(float(np.median(settled))),
    }


def _recovered_more(recovery: Dict[str, Dict[str, Any]]) -> bool:
    def count(method: str) -> int:
        return int(recovery[method]["recovered"].split("/")[0])

    return count(SECOND) > count(FIRST)


#: The figures in order: name -> function of the runs.
FIGURES: Dict[str, Callable[[PaperRuns], FigureReport]] = {
    "figure1": figure1,
    "figure2": figure2,
    "figure3": figure3,
    "figure4": figure4,
    "figure5": figure5,
    "figure6": figure6,
    "figure7": figure7,
}


# --------------------------------------------------------------------------- sensitivity


def sensitivity(
    settings: Optional[PaperSettings] = None,
    example1_gains: Sequence[float] = (0.5, 1.0, 2.0, 5.0),
    varying_gains: Sequence[float] = (20.0, 50.0, 200.0, 1000.0),
    inputs: Sequence[str] = ("three sines", "square wave"),
) -> Dict[str, Any]:
    """The conclusions under other gains and inputs.

    Example 1: parameter convergence time (and final parameter error) of each method for each
    gain in ``example1_gains`` (gamma = alpha_gain) with the default input, and at the default
    gain for each of ``inputs``; the conclusion holds when second level enters the 2 % band
    sooner, or, if neither does by the end, ends with less than half of first level's error.
    Experiments 1 and 2: RMS tracking error of each method for ``varying_gains`` and ``inputs``
    the same way; the conclusion holds when multiple models have the smaller RMS error.

    Returns
    -------
    dict
        ``rows``: one dict per case (experiment, input, gain, the two measurements, whether the
        paper's conclusion holds); ``holds``/``cases``: how many cases support it.
    """
    base = settings if settings is not None else PaperSettings()
    gain_text = "gamma = alpha_gain = {:g}"
    cases: List[Tuple[str, str, PaperSettings]] = []
    for gain in example1_gains:
        cases.append(("Example 1", gain_text.format(gain), replace(base, example1_gain=gain)))
    for name in inputs:
        cases.append(("Example 1", f"r(t) = {_INPUT_FORMULAS[name]}", replace(base, reference_input=name)))
    for number in (1, 2):
        experiment = f"Experiment {number}"
        for gain in varying_gains:
            cases.append((experiment, gain_text.format(gain), replace(base, varying_gain=gain)))
        for name in inputs:
            cases.append((experiment, f"r(t) = {_INPUT_FORMULAS[name]}", replace(base, reference_input=name)))
    other_period = 20.0 if base.square_period != 20.0 else 40.0
    cases.append(
        ("Experiment 2", f"square period {other_period:g} s", replace(base, square_period=other_period))
    )
    rows = [_sensitivity_row(experiment, change, case, base) for experiment, change, case in cases]
    return {"rows": rows, "holds": sum(row["conclusion holds"] == "yes" for row in rows), "cases": len(rows)}


def _sensitivity_row(experiment: str, change: str, s: PaperSettings, base: PaperSettings) -> Dict[str, Any]:
    runs = PaperRuns(s)
    row: Dict[str, Any] = {
        "experiment": experiment,
        "changed": change if s != base else f"nothing ({change})",
    }
    if experiment == "Example 1":
        pair = runs.example1()
        times = {m: _finite_or_none(r.metrics.parameter_convergence_time) for m, r in pair.items()}
        finals = {m: _finite_or_none(r.metrics.final_parameter_error) for m, r in pair.items()}

        def cell(method: str) -> Any:
            time = "not reached" if times[method] is None else f"{times[method]:g} s"
            return _failure_or(pair[method], f"{time} (final error {finals[method]})")

        first, second = times[FIRST], times[SECOND]
        if second is not None:
            holds = first is None or second < first
        else:  # neither in the band by the end: compare how far each got
            first_final = finals[FIRST]
            holds = first is None and _less(
                finals[SECOND], None if first_final is None else 0.5 * first_final
            )
        row.update(
            {
                "measure": "parameter convergence time",
                "first level / single model": cell(FIRST),
                "second level / multiple models": cell(SECOND),
                "conclusion holds": "yes" if holds and pair[SECOND].success else "no",
            }
        )
        return row
    pair = runs.experiment(int(experiment[-1]))
    tracking = _tracking_summary(pair)
    holds = pair[SECOND].success and (
        not pair[FIRST].success or _less(tracking[SECOND]["rms"], tracking[FIRST]["rms"])
    )
    row.update(
        {
            "measure": "RMS tracking error",
            "first level / single model": _failure_or(pair[FIRST], tracking[FIRST]["rms"]),
            "second level / multiple models": _failure_or(pair[SECOND], tracking[SECOND]["rms"]),
            "conclusion holds": "yes" if holds else "no",
        }
    )
    return row


def _failure_or(result: Result, value: Any) -> Any:
    if result.success:
        return value
    when = (result.failure or {}).get("time")
    return f"diverged at {when:.3g} s" if when is not None else "failed"
