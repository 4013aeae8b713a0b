"""Figures of the design experiments of :mod:`mmac.experiments` (issue 3); each takes the
dict the experiment returned."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict

import numpy as np

from .style import BANK_COLORS, COMPONENT_COLORS, SECOND_LEVEL_COLOR, new_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_algebraic_estimation", "plot_fixed_adaptive_hybrid", "plot_number_and_placement"]


def plot_algebraic_estimation(data: Dict[str, Any]) -> Figure:
    """The first state's tracking error for each estimation instant, on one axis (the
    paper's figure of the algebraic simulation); dotted lines mark the instants."""
    fig, (ax,) = new_figure(1, (9.0, 3.6))
    draw_algebraic_estimation(ax, data)
    ax.set_title(r"Algebraic estimation: control switched on at the estimate of $\alpha$ (u = r before)")
    return fig


def draw_algebraic_estimation(ax: Axes, data: Dict[str, Any]) -> None:
    """:func:`plot_algebraic_estimation`'s curves on ``ax``."""
    for k, (instant, result) in enumerate(data["results"].items()):
        color = COMPONENT_COLORS[k % len(COMPONENT_COLORS)]
        ax.plot(
            result.time,
            result.tracking_error[:, 0],
            color=color,
            label=rf"$\alpha$ estimated at {instant:g} s",
        )
        ax.axvline(instant, color=color, linestyle=":", linewidth=1.0)
    # One legend entry explains the dotted lines of every instant.
    ax.plot([], [], color="#555555", linestyle=":", linewidth=1.0, label="estimate and switch-on instant")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("first state error $e_{c,1} = x_{p,1} - x_{m,1}$")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best")


def plot_number_and_placement(data: Dict[str, Any]) -> Figure:
    """Parameter convergence time per placement of the models, one dot per plant, the
    median as a bar."""
    fig, (ax,) = new_figure(1, (9.0, 3.8))
    names = list(data["times"])
    for k, name in enumerate(names):
        values = np.array(data["times"][name], dtype=float)
        finite = values[np.isfinite(values)]
        if finite.size:
            ax.bar(k, np.median(finite), color=SECOND_LEVEL_COLOR, alpha=0.35, width=0.6)
        ax.scatter(np.full(finite.size, k), finite, color=SECOND_LEVEL_COLOR, s=18, zorder=3)
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels([name.replace(", ", ",\n") for name in names], fontsize=8)
    ax.set_ylabel("parameter convergence time (s)")
    ax.set_title("Number and placement of fixed models (dots: plants, bars: median)")
    ax.grid(True, axis="y", alpha=0.3)
    return fig


def plot_fixed_adaptive_hybrid(data: Dict[str, Any]) -> Figure:
    """The parameter error norm of fixed, adaptive and hybrid banks, for the constant plant
    (top) and the time-varying plant (bottom), log scale."""
    fig, axes = new_figure(2, (9.0, 5.6))
    for ax, plant in zip(axes, ("constant", "time-varying")):
        for bank, color in BANK_COLORS.items():
            result = data["results"][(plant, bank)]
            error = np.linalg.norm(result.parameter_error, axis=1)
            ax.semilogy(result.time, np.maximum(error, 1e-8), color=color, label=f"{bank} models")
        ax.set_ylabel(r"$\|\hat\theta - \theta_p\|$")
        ax.set_title(f"{plant} plant", fontsize=10)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time t (s)")
    return fig
