"""The robustness figure: the four experiments of :mod:`mmac.experiments.robustness` in four
panels (noise, disturbance pulse, actuator lag, switching and tuning).

Colours follow the project palette: first level vermillion, second level blue, switching
green; variants of one family differ by line style.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, Tuple

import numpy as np

from .style import FIRST_LEVEL_COLOR, SECOND_LEVEL_COLOR, SWITCHING_COLOR, require_matplotlib

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_robustness"]

_STYLES = ("-", "--", ":", "-.")


def _style(method: str, seen: Dict[str, int]) -> Tuple[str, str]:
    """(colour, line style) of a method: its family's colour, the next style of the family."""
    if method.startswith("first level"):
        family, color = "first", FIRST_LEVEL_COLOR
    elif method.startswith("second level"):
        family, color = "second", SECOND_LEVEL_COLOR
    else:
        family, color = "switching", SWITCHING_COLOR
    index = seen.get(family, 0)
    seen[family] = index + 1
    return color, _STYLES[index % len(_STYLES)]


def _noise_panel(ax: Axes, noise: Dict[str, Any]) -> None:
    levels = noise["levels"]
    positions = np.arange(len(levels))
    seen: Dict[str, int] = {}
    methods = list(dict.fromkeys(row["method"] for row in noise["rows"]))
    for method in methods:
        rows = [r for r in noise["rows"] if r["method"] == method and "parameter_error_median" in r]
        median = np.array([r["parameter_error_median"] for r in rows])
        spread = np.array(
            [
                [r["parameter_error_median"] - r["parameter_error_q25"] for r in rows],
                [r["parameter_error_q75"] - r["parameter_error_median"] for r in rows],
            ]
        )
        color, style = _style(method, seen)
        ax.errorbar(
            positions[: len(rows)],
            median,
            yerr=spread,
            color=color,
            linestyle=style,
            marker="o",
            markersize=4,
            capsize=3,
            label=method,
        )
    ax.set_xticks(positions, [f"{level:g}" for level in levels])
    ax.set_yscale("log")
    ax.set_xlabel("noise standard deviation")
    ax.set_ylabel("RMS |theta_hat - theta_p|")
    ax.set_title(
        f"(a) measurement noise: median and quartiles of {noise['seeds']} seeds, last {noise['window']:g} s",
        loc="left",
        fontsize=10,
    )


def _disturbance_panel(ax: Axes, disturbance: Dict[str, Any]) -> None:
    seen: Dict[str, int] = {}
    for method, result in disturbance["runs"].items():
        free = disturbance["free_runs"][method]
        deviation = np.linalg.norm(result.theta_hat - free.theta_hat, axis=1)
        color, style = _style(method, seen)
        ax.plot(result.time, deviation, color=color, linestyle=style, label=method)
    ax.axvspan(disturbance["start"], disturbance["end"], color="#999999", alpha=0.2, lw=0)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|theta_hat - theta_hat without pulse|")
    ax.set_xlim(disturbance["start"] - 4.0, min(disturbance["t_final"], disturbance["end"] + 20.0))
    ax.set_title(
        f"(b) input disturbance {disturbance['amplitude']:g} on [{disturbance['start']:g}, "
        f"{disturbance['end']:g}) s (shaded), sigma = {disturbance['sigma']:g}",
        loc="left",
        fontsize=10,
    )


def _lag_panel(ax: Axes, lag: Dict[str, Any]) -> None:
    rows = lag["rows"]
    seen: Dict[str, int] = {}
    positions = np.arange(len(rows))
    for position, row in zip(positions, rows):
        color, _ = _style(row["method"], seen)
        value = row["largest_tolerated"] or 0.0
        ax.barh(float(position), value, color=color, alpha=0.85)
        ax.text(
            value,
            float(position),
            f" {value:.3f}" + ("" if row["monotone"] else " *"),
            va="center",
            fontsize=8,
        )
    ax.set_yticks(positions, [row["method"] for row in rows], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("largest tolerated lag time constant (s)")
    ax.set_title("(c) unmodeled first-order actuator (* not monotone on the grid)", loc="left", fontsize=10)


def _switching_panel(ax: Axes, switching: Dict[str, Any], plant: str) -> None:
    seen: Dict[str, int] = {}
    for method, result in switching["runs"][plant].items():
        color, style = _style(method, seen)
        ax.plot(
            result.time,
            np.linalg.norm(result.parameter_error, axis=1),
            color=color,
            linestyle=style,
            label=method,
        )
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|theta_hat - theta_p|")
    ax.set_title(f"(d) switching and tuning vs second level: {plant}", loc="left", fontsize=10)


def plot_robustness(data: Dict[str, Any], switching_plant: str = "Experiment 2 (square wave)") -> Figure:
    """The four robustness experiments in one 2 x 2 figure.

    Parameters
    ----------
    data : dict
        :func:`~mmac.experiments.robustness.run_robustness_experiments`'s result (keys
        ``noise``, ``disturbance``, ``lag``, ``switching``).
    switching_plant : str
        Which plant of the switching comparison panel (d) shows.
    """
    figure_class = require_matplotlib()
    fig: Figure = figure_class(figsize=(13.0, 8.5), layout="constrained")
    axes = fig.subplots(2, 2)
    _noise_panel(axes[0, 0], data["noise"])
    _disturbance_panel(axes[0, 1], data["disturbance"])
    _lag_panel(axes[1, 0], data["lag"])
    _switching_panel(axes[1, 1], data["switching"], switching_plant)
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    for ax in (axes[0, 0], axes[0, 1], axes[1, 1]):
        ax.legend(loc="best", fontsize=8, framealpha=0.9)
    return fig
