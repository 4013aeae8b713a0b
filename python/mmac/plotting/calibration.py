"""The calibration figure of an experiment: each quantitative claim's measured quantity over
its two most influential continuous open choices, the paper's number as a contour, our default marked.

One panel per map of :class:`~mmac.experiments.calibration.Calibration` (the other choices at
their defaults); white where the quantity was not reached within the run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict

import numpy as np

from ..experiments.calibration import Calibration
from .style import require_matplotlib

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["plot_calibration"]


def _panel(ax: Axes, fig: Figure, entry: Dict[str, Any], calibration: Calibration) -> None:
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    experiment = calibration.experiment
    xs, ys, z = entry["x_values"], entry["y_values"], np.ma.masked_invalid(entry["z"])
    mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=entry["quantity"])
    paper, tolerance = entry["paper_value"], entry["tolerance"]
    drawn = False
    if z.count() > 0 and len(xs) > 1 and len(ys) > 1:
        levels = sorted({(1.0 - tolerance) * paper, paper, (1.0 + tolerance) * paper})
        inside = [v for v in levels if float(z.min()) < v < float(z.max())]
        if inside:
            lines = ax.contour(
                xs,
                ys,
                z,
                levels=inside,
                colors="white",
                linestyles=["--" if v != paper else "-" for v in inside],
                linewidths=1.5,
            )
            ax.clabel(lines, fmt="%.3g", fontsize=8)
            drawn = True
    ax.plot(
        *entry["default"],
        marker="*",
        markersize=14,
        color="#D55E00",
        markeredgecolor="black",
        linestyle="none",
        label="our default",
    )
    for axis, name, log in (("x", entry["x"], entry["log"][0]), ("y", entry["y"], entry["log"][1])):
        getattr(ax, f"set_{axis}label")(experiment.choice(name).description)
        if log:
            getattr(ax, f"set_{axis}scale")("log")
            getattr(ax, f"{axis}axis").set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            getattr(ax, f"{axis}axis").set_major_formatter(ScalarFormatter())
            getattr(ax, f"{axis}axis").set_minor_formatter(NullFormatter())
    what = (
        f"paper: {paper:g} (solid), ±{100 * tolerance:.0f} % (dashed)"
        if tolerance
        else f"boundary: {paper:g}"
    )
    if not drawn:
        what += " — not crossed on this map"
    ax.set_title(f"{_wrapped(entry['statement'])}\n{what}", fontsize=9)

    ax.legend(loc="upper right", fontsize=8, framealpha=0.9)


def _wrapped(text: str, width: int = 60) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


def plot_calibration(calibration: Calibration) -> Figure:
    """One panel per quantitative claim of ``calibration`` (at least one panel; an empty one
    says so when no claim had a map)."""
    figure_class = require_matplotlib()
    panels = max(1, len(calibration.maps))
    fig: Figure = figure_class(figsize=(6.0 * panels, 5.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, panels))
    for ax, entry in zip(axes, calibration.maps):
        _panel(ax, fig, entry, calibration)
    if not calibration.maps:
        axes[0].text(0.5, 0.5, "no quantitative claim to map", ha="center", va="center")
        axes[0].set_axis_off()
    fig.suptitle(f"Calibration — {calibration.experiment.title}")
    return fig
