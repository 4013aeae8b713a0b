"""The paper's fixed-versus-adaptive statements, as a reproduced section with its claims.

The paper argues that adaptive identification models give a *smoother* estimate than fixed
ones at a comparable convergence time, and that fixed models do *better when the plant
varies*, because adaptive models collapse towards one point. :func:`fixed_adaptive_figure`
measures both on the third order plant of Experiments 1 and 2 (the runs of
:func:`~mmac.experiments.design.fixed_adaptive_hybrid`: four models around the variation of
theta_p, constant and time-varying theta_p, 60 s); :func:`fixed_adaptive_experiment` judges
the same claims over the two gains the paper does not give (simulate_many: the measures need
the trajectories, which a sweep does not keep).

Measures per run: :func:`~mmac.experiments.design.bank_measures`.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Tuple

import numpy as np

from ..model.controllers import SecondLevel
from ..sweep.runner import simulate_many_state as simulate_many
from .calibration import FAILED, CalibratedClaim, Columns, Experiment, OpenChoice, with_defaults
from .design import bank_measures, fixed_adaptive_hybrid
from .reporting import ABOUT_TOLERANCE, Claim, FigureReport, Quantity, finite_or_none
from .time_varying import time_varying_scenario, varying_models, varying_plant_theta

__all__ = [
    "SMOOTHER",
    "VARYING_BETTER",
    "fixed_adaptive_experiment",
    "fixed_adaptive_figure",
]

SMOOTHER = "Adaptive models give a smoother estimate than fixed models, at a comparable convergence time."
VARYING_BETTER = (
    "When the plant varies, fixed models do better than adaptive ones, because the adaptive models "
    "collapse towards one point."
)
#: "Collapsed": the adaptive models' final spread is at most this fraction of the fixed ones'.
COLLAPSED = 0.5
_PLANTS: Dict[str, Any] = {"constant": [3.0, 4.0, 3.0], "time-varying": varying_plant_theta()}


def _comparable(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Both reached, and within :data:`~mmac.experiments.reporting.ABOUT_TOLERANCE` of each other."""
    same: np.ndarray = np.isfinite(a) & np.isfinite(b) & (np.abs(a - b) <= ABOUT_TOLERANCE * np.maximum(a, b))
    return same


def _smoother(c: Columns) -> np.ndarray:
    holds: np.ndarray = _comparable(c["time_adaptive"], c["time_fixed"]) & (
        c["variation_adaptive"] < c["variation_fixed"]
    )
    return holds


def _varying_better(c: Columns) -> np.ndarray:
    holds: np.ndarray = (c["rms_fixed_varying"] < c["rms_adaptive_varying"]) & (
        c["spread_adaptive_varying"] <= COLLAPSED * c["spread_fixed_varying"]
    )
    return holds


def _columns(measured: Mapping[Tuple[str, str], Dict[str, float]]) -> Dict[str, float]:
    """The calibration's columns of one setting from its four runs' measures."""
    return {
        "time_fixed": measured[("constant", "fixed")]["time"],
        "time_adaptive": measured[("constant", "adaptive")]["time"],
        "variation_fixed": measured[("constant", "fixed")]["variation"],
        "variation_adaptive": measured[("constant", "adaptive")]["variation"],
        "rms_fixed_varying": measured[("time-varying", "fixed")]["rms_second_half"],
        "rms_adaptive_varying": measured[("time-varying", "adaptive")]["rms_second_half"],
        "spread_fixed_varying": measured[("time-varying", "fixed")]["spread"],
        "spread_adaptive_varying": measured[("time-varying", "adaptive")]["spread"],
    }


def fixed_adaptive_figure(t_final: float = 60.0) -> FigureReport:
    """The fixed-versus-adaptive section: the measures of the fixed and adaptive banks on
    both plants, and the paper's two claims judged under our gains (gamma = 5, alpha_gain =
    200)."""
    data = fixed_adaptive_hybrid(t_final=t_final)
    measured = {key: bank_measures(result, 0.5 * t_final) for key, result in data["results"].items()}
    c = {k: np.array([v]) for k, v in _columns(measured).items()}
    quantities: List[Quantity] = []
    for (plant, bank), values in measured.items():
        if bank == "hybrid":
            continue
        for name, label, unit in (
            ("time", "parameter convergence time", "s"),
            ("variation", "total variation of theta_hat", ""),
            ("rms_second_half", "RMS |theta_hat - theta_p| over the second half", ""),
            ("spread", "final spread of the models", ""),
        ):
            quantities.append(
                Quantity(
                    f"{label}, {plant} plant, {bank} models", unit, "not stated", finite_or_none(values[name])
                )
            )
    fixed, adaptive = measured[("time-varying", "fixed")], measured[("time-varying", "adaptive")]
    constant_fixed, constant_adaptive = measured[("constant", "fixed")], measured[("constant", "adaptive")]
    claims = [
        Claim(
            SMOOTHER,
            bool(_smoother(c)[0]),
            f"constant plant: total variation {constant_adaptive['variation']:.4g} (adaptive) vs "
            f"{constant_fixed['variation']:.4g} (fixed), convergence at {constant_adaptive['time']:.3g} s vs "
            f"{constant_fixed['time']:.3g} s ('comparable': within {100 * ABOUT_TOLERANCE:.0f} %).",
        ),
        Claim(
            VARYING_BETTER,
            bool(_varying_better(c)[0]),
            f"time-varying plant: RMS parameter error over the second half {fixed['rms_second_half']:.3g} "
            f"(fixed) vs {adaptive['rms_second_half']:.3g} (adaptive); final spread of the models "
            f"{adaptive['spread']:.3g} (adaptive) vs {fixed['spread']:.3g} (fixed) ('collapsed': at most "
            f"{100 * COLLAPSED:.0f} % of the fixed spread).",
        ),
    ]
    text = (
        "The third order plant of Experiments 1 and 2 (theta_m = [-15, -23, -9], x_p(0) = [1, 0, 0]), "
        "constant theta_p = [3, 4, 3] and time-varying theta_p(t) = [3 + sin 0.5t, 4 + cos 0.5t, 3]; "
        "four models around the variation, all fixed or all adaptive (and a hybrid, drawn only), "
        f"gamma = 5, alpha_gain = 200, r = 10 sin t + 5 sin 3t, RK4, dt = 1e-3 s, {t_final:g} s."
    )
    return FigureReport(
        "fixed_adaptive",
        "Fixed and adaptive models — the paper's question (iv)",
        text,
        {
            "gamma": 5.0,
            "alpha_gain": 200.0,
            "t_final": t_final,
            "models": np.asarray(data["models"]).tolist(),
        },
        quantities,
        claims,
        data,
    )


def fixed_adaptive_experiment(t_final: float = 60.0) -> Experiment:
    """The two claims over the adaptive models' gain gamma (1 to 100) and alpha_gain (20 to
    1000); four runs per setting."""
    choices = (
        OpenChoice(
            "gamma",
            "gamma of the adaptive models",
            5.0,
            1.0,
            100.0,
            "the paper gives no gain; from slow models to ones that collapse within the run",
            log=True,
        ),
        OpenChoice(
            "alpha_gain",
            "gamma_alpha",
            200.0,
            20.0,
            1000.0,
            "ours (200) from a tenth to five times (2000: RK4 at dt = 1e-3 is unstable)",
            log=True,
        ),
    )
    models = varying_models()

    def evaluate(given: Mapping[str, np.ndarray]) -> Columns:
        value = with_defaults(given, choices)
        gamma, alpha_gain = value["gamma"], value["alpha_gain"]
        size = len(gamma)
        keys = [(plant, bank) for plant in _PLANTS for bank in ("fixed", "adaptive")]
        scenarios = [
            time_varying_scenario(
                _PLANTS[plant],
                SecondLevel(models=models, adaptive=bank == "adaptive", gamma=float(g), alpha_gain=float(a)),
                t_final=t_final,
                record_every=20,
            )
            for g, a in zip(gamma, alpha_gain)
            for plant, bank in keys
        ]
        results = simulate_many(scenarios)
        rows = [
            _columns(
                {key: bank_measures(r, 0.5 * t_final) for key, r in zip(keys, results[i * 4 : i * 4 + 4])}
            )
            for i in range(size)
        ]
        out: Columns = {name: np.array([row[name] for row in rows]) for name in rows[0]}
        out[FAILED] = ~np.array([all(r.success for r in results[i * 4 : i * 4 + 4]) for i in range(size)])
        return out

    claims = (
        CalibratedClaim(
            "fixed_adaptive",
            SMOOTHER,
            "total variation of theta_hat, adaptive / fixed",
            _smoother,
            lambda c: c["variation_adaptive"] / c["variation_fixed"],
            1.0,
            tolerance=0.0,
        ),
        CalibratedClaim(
            "fixed_adaptive",
            VARYING_BETTER,
            "final spread of the models, adaptive / fixed",
            _varying_better,
            lambda c: c["spread_adaptive_varying"] / c["spread_fixed_varying"],
            COLLAPSED,
            tolerance=0.0,
        ),
    )
    return Experiment(
        "fixed_adaptive",
        "Fixed and adaptive models",
        choices,
        claims,
        evaluate,
        sizes=(1, 32, 5),
        quick_sizes=(1, 8, 3),
    )
