"""Distributions of sweep metrics: one empirical CDF per metric, several sweeps overlaid."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from ..errors import ConfigurationError
from .style import COMPONENT_COLORS, EXTRA_RUN_COLORS, method_color, require_matplotlib

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..sweep.result import AnySweep

__all__ = ["plot_sweeps"]

#: Axis label and scale of each metric.
_METRICS: Dict[str, Any] = {
    "parameter_convergence_time": ("parameter convergence time (s)", "linear"),
    "tracking_convergence_time": ("tracking convergence time (s)", "linear"),
    "final_parameter_error": (r"final $\|\hat\theta - \theta_p\|$", "log"),
    "final_tracking_error": (r"final $\|e_c\|$", "log"),
    "max_tracking_error": (r"max $\|e_c\|$", "log"),
    "ise": (r"ISE $= \int \|e_c\|^2 dt$", "log"),
}
_DEFAULT = ("parameter_convergence_time", "tracking_convergence_time", "final_parameter_error", "ise")


def _colours(results: Mapping[str, AnySweep]) -> List[str]:
    """Each sweep's method colour; a second sweep of the same method takes another colour."""
    taken: List[str] = []
    for result in results.values():
        preferred = method_color(result.scenario)
        for colour in (preferred, *EXTRA_RUN_COLORS, *COMPONENT_COLORS):
            if colour not in taken:
                taken.append(colour)
                break
    return taken


def plot_sweeps(
    results: Mapping[str, AnySweep], metrics: Optional[Sequence[str]] = None, figsize: Any = None
) -> Figure:
    """Empirical CDFs of sweep metrics, one panel per metric, every sweep on each panel.

    The y-axis is the fraction of *all* runs with a value at most x, so a curve that stops
    below 1 shows the runs that never reached (converged) or failed; the legend gives that
    share.

    Parameters
    ----------
    results : mapping of str to SweepResult or StoredSweep
        Label -> sweep, in drawing order.
    metrics : sequence of str, optional
        Names from :data:`mmac.sweep_result.METRIC_NAMES` (default: the two convergence times,
        the final parameter error and the ISE).
    figsize : (float, float), optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not hasattr(results, "items") or not results:
        raise ConfigurationError(
            "results: expected a non-empty mapping of label -> SweepResult", field="results"
        )
    chosen = list(metrics) if metrics is not None else list(_DEFAULT)
    for name in chosen:
        if name not in _METRICS:
            raise ConfigurationError(
                f"metrics: unknown metric {name!r}; expected any of {', '.join(_METRICS)}", field="metrics"
            )
    figure_class = require_matplotlib()
    columns = 2 if len(chosen) > 1 else 1
    rows = (len(chosen) + columns - 1) // columns
    fig: Figure = figure_class(figsize=figsize or (5.0 * columns, 3.4 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, columns, squeeze=False)).ravel()
    colours = _colours(results)
    for ax, name in zip(axes, chosen):
        label, scale = _METRICS[name]
        for (key, result), colour in zip(results.items(), colours):
            values = result.completed_metrics()[name]  # failed runs: not reached
            total = max(values.size, 1)
            finite = np.sort(values[np.isfinite(values)])
            if scale == "log":
                finite = finite[finite > 0]
            missing = 1.0 - finite.size / total
            text = f"{key} ({100 * missing:.0f} % not reached)" if missing > 0 else key
            if finite.size:
                fraction = np.arange(1, finite.size + 1) / total
                ax.step(finite, fraction, where="post", color=colour, lw=1.6, label=text)
            else:
                ax.plot([], [], color=colour, lw=1.6, label=text)
        ax.set_xscale(scale)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs")
        ax.set_ylim(0.0, 1.02)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    for ax in axes[len(chosen) :]:
        ax.set_visible(False)
    runs = sorted({len(r) for r in results.values()})
    fig.suptitle(f"Distributions over {', '.join(map(str, runs))} runs")
    return fig
