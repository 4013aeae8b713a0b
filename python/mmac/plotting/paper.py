"""The paper's figures, drawn from the :class:`~mmac.experiments.paper.FigureReport` that
:mod:`mmac.experiments.paper` returns (``report.data`` holds the runs).

First level adaptation (the single model) is always :data:`FIRST_LEVEL_COLOR`, second level
(multiple models) :data:`SECOND_LEVEL_COLOR`; true parameters are dashed dark grey. Panels
(a) and (b) of one figure share their y-axis so the two methods compare at a glance.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Dict, List, Tuple

import numpy as np

from ..experiments.conditioning import PAPER_E_INVERSE
from .design import draw_algebraic_estimation
from .style import COMPONENT_COLORS, FIRST_LEVEL_COLOR, SECOND_LEVEL_COLOR, require_matplotlib

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..experiments.reporting import FigureReport
    from ..result import Result

__all__ = ["PAPER_FIGURES", "draw_paper_figure"]

#: Dark grey of true values (theta_p) and of the hull of the models.
_TRUE_COLOR = "#333333"
#: The adaptive models of second level in Figure 2: a light tint of the second level colour.
_MODEL_COLOR = "#8FB8DE"
#: Size of a one-panel and a two-panel figure (inches); at 110 dpi about 1000 px wide.
_WIDE = (9.0, 4.2)
_TALL = (9.0, 6.0)

_LABELS = {"first level": "first level (single model)", "second level": "second level (multiple models)"}
_COLORS = {"first level": FIRST_LEVEL_COLOR, "second level": SECOND_LEVEL_COLOR}


def _figure(rows: int, figsize: Any, sharey: bool = False) -> Tuple[Figure, List[Axes]]:
    figure_class = require_matplotlib()
    fig: Figure = figure_class(figsize=figsize, layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, sharey=sharey, squeeze=False)
    return fig, list(axes[:, 0])


def _finish(ax: Axes, ylabel: str, legend: bool = True) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(loc="best", fontsize=9, framealpha=0.9)


def _panel_title(ax: Axes, letter: str, text: str) -> None:
    ax.set_title(f"({letter}) {text}", loc="left", fontsize=10)


def _norm(values: np.ndarray) -> np.ndarray:
    result: np.ndarray = np.linalg.norm(np.asarray(values, dtype=float), axis=1)
    return result


def figure1(report: FigureReport) -> Figure:
    """(a) The first state's error for the three estimation instants; (b) sigma_min(E(t)) of
    the run with the latest estimate (the longest open loop), against what the paper's E^-1
    implies."""
    fig, (errors, conditioning) = _figure(2, _TALL)
    draw_algebraic_estimation(errors, report.data)
    errors.set_xlabel("")
    _panel_title(
        errors, "a", r"Figure 1 — algebraic estimation: $\alpha$ estimated once, control switched on then"
    )
    results = report.data["results"]
    latest = results[max(results)]
    if latest.e_matrix_min_singular is not None:
        conditioning.semilogy(
            latest.time[1:],
            latest.e_matrix_min_singular[1:],
            color=SECOND_LEVEL_COLOR,
            label=r"$\sigma_{min}(E(t))$, our models",
        )
    # sigma_min(E) = 1 / ||E^-1||_2 <= 1 / (largest entry of E^-1).
    bound = 1.0 / PAPER_E_INVERSE[1]
    conditioning.axhline(
        bound,
        color=_TRUE_COLOR,
        ls="--",
        lw=1.2,
        label=rf"the paper's $E^{{-1}}$ (entries up to {PAPER_E_INVERSE[1]:g}): "
        rf"$\sigma_{{min}} \leq$ {bound:.1e}",
    )
    for instant in results:
        conditioning.axvline(instant, color="#555555", ls=":", lw=1.0)
    _panel_title(conditioning, "b", "conditioning of the algebraic estimate")
    _finish(conditioning, r"$\sigma_{min}(E)$")
    conditioning.set_xlabel("time t (s)")
    return fig


def figure2(report: FigureReport) -> Figure:
    """Example 1: each component of theta-hat over time, both methods, theta_p dashed."""
    pair: Dict[str, Result] = report.data["pair"]
    n = pair["second level"].theta_hat.shape[1]
    fig, axes = _figure(n, _TALL)
    for j, ax in enumerate(axes):
        for method, result in pair.items():
            ax.plot(result.time, result.theta_hat[:, j], color=_COLORS[method], lw=1.6, label=_LABELS[method])
        some = pair["second level"]
        # The paper's figure also shows the adaptive models: they have barely moved by then.
        models = some.theta_models if some.theta_models is not None else np.empty((0, 0, 0))
        for i in range(models.shape[1]):
            label = "second level's adaptive models" if i == 0 else None
            ax.plot(some.time, models[:, i, j], color=_MODEL_COLOR, lw=0.9, alpha=0.8, label=label)
        ax.plot(some.time, some.theta_p[:, j], "--", color=_TRUE_COLOR, lw=1.2, label=r"true $\theta_p$")
        _mark_convergence(ax, pair)
        _finish(ax, rf"$\hat\theta_{{{j + 1}}}$", legend=(j == 0))
    axes[0].set_title("Figure 2 — Example 1: parameter estimates, first level vs second level")
    axes[-1].set_xlabel("time t (s)")
    return fig


def _mark_convergence(ax: Axes, pair: Dict[str, Result]) -> None:
    """A dotted vertical line where each method enters the 2 % parameter band for good."""
    for method, result in pair.items():
        t = result.metrics.parameter_convergence_time
        if np.isfinite(t):
            ax.axvline(
                t, color=_COLORS[method], ls=":", lw=1.2, label=f"{method} in the 2 % band ({t:.3g} s)"
            )


def figure3(report: FigureReport) -> Figure:
    """Example 1: |e_c| over time, linear (a) and logarithmic (b)."""
    pair: Dict[str, Result] = report.data["pair"]
    fig, (linear, log) = _figure(2, _TALL)
    for method, result in pair.items():
        norm = _norm(result.tracking_error)
        linear.plot(result.time, norm, color=_COLORS[method], lw=1.5, label=_LABELS[method])
        log.semilogy(result.time, np.where(norm > 0, norm, np.nan), color=_COLORS[method], lw=1.5)
    log.axhline(
        pair["second level"].scenario.tracking_tolerance, color=_TRUE_COLOR, ls=":", lw=1, label="band 0.01"
    )
    settled = report.data.get("settle", {}).get("second level", {}).get("relative")
    if settled is not None:
        for ax in (linear, log):
            ax.axvline(settled, color=SECOND_LEVEL_COLOR, ls="--", lw=1.0)
        linear.plot(
            [],
            [],
            color=SECOND_LEVEL_COLOR,
            ls="--",
            lw=1.0,
            label=f"second level within 10 % of its peak ({settled:.3g} s)",
        )
    _panel_title(linear, "a", "linear scale")
    _panel_title(log, "b", "logarithmic scale")
    _finish(linear, r"$\|e_c\| = \|x_p - x_m\|$")
    _finish(log, r"$\|e_c\|$")
    log.set_xlabel("time t (s)")
    fig.suptitle("Figure 3 — Example 1: tracking error, first level vs second level")
    return fig


def figure4(report: FigureReport) -> Figure:
    """(a) the path of (theta_p1, theta_p2) in both experiments inside the models' hull cut at
    theta_3 = 3; (b) the square wave f(t) of Experiment 2."""
    figure_class = require_matplotlib()
    data = report.data
    fig: Figure = figure_class(figsize=(10.0, 4.8), layout="constrained")
    plane, wave = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.5]})
    one, two = data["paths"][1], data["paths"][2]
    section = _hull_section(np.asarray(data["models"]), 2, 3.0)
    # The whole hull cut at theta_3 = 3 on the main axes, the two paths magnified in an inset.
    zoom = plane.inset_axes((0.5, 0.5, 0.48, 0.48))
    for ax, small in ((plane, False), (zoom, True)):
        if section is not None:
            ax.fill(section[:, 0], section[:, 1], color="#999999", alpha=0.18, label="hull of the models")
            ax.plot(section[:, 0], section[:, 1], color="#777777", lw=1.0)
        ax.plot(one[:, 0], one[:, 1], color=COMPONENT_COLORS[0], lw=2, label="Experiment 1 (circle)")
        ax.plot(
            two[:, 0], two[:, 1], "o-", color=COMPONENT_COLORS[1], lw=2, ms=5, label="Experiment 2 (jumps)"
        )
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        if small:
            both = np.vstack([one[:, :2], two[:, :2]])
            centre, reach = both.mean(axis=0), 0.5 * float(np.ptp(both, axis=0).max()) + 0.4
            ax.set_xlim(centre[0] - reach, centre[0] + reach)
            ax.set_ylim(centre[1] - reach, centre[1] + reach)
            ax.tick_params(labelsize=8)
    plane.indicate_inset_zoom(zoom, edgecolor="#555555")
    plane.set_xlabel(r"$\theta_{p,1}$")
    plane.set_ylabel(r"$\theta_{p,2}$")
    fig.legend(*plane.get_legend_handles_labels(), loc="outside lower center", ncols=3, fontsize=9)
    _panel_title(plane, "a", r"path of $(\theta_{p,1}, \theta_{p,2})$, $\theta_{p,3} = 3$")
    wave.plot(data["time"], data["f"], color=COMPONENT_COLORS[1], lw=1.6, label="f(t), Experiment 2")
    wave.plot(
        data["time"],
        one[:, 0] - 3.0,
        color=COMPONENT_COLORS[0],
        lw=1.0,
        alpha=0.8,
        label=r"$\sin 0.5t$, Experiment 1",
    )
    wave.set_ylim(-1.4, 1.4)
    wave.set_xlabel("time t (s)")
    _finish(wave, r"$\theta_{p,1}(t) - 3$")
    _panel_title(wave, "b", r"the variation $f(t)$")
    fig.suptitle("Figure 4 — the time-varying parameters")
    return fig


def _hull_section(models: np.ndarray, axis: int, value: float) -> Any:
    """The polygon where the hull of the models (a simplex in 3-D) meets the plane
    ``theta[axis] = value``, as its vertices in the other two coordinates in angular order;
    None if it does not meet it in a polygon."""
    keep = [k for k in range(models.shape[1]) if k != axis]
    offsets = models[:, axis] - value
    # Vertices on the plane belong to the section; edges crossing it add one point each.
    points = [models[i][keep] for i in range(len(models)) if offsets[i] == 0.0]
    for i in range(len(models)):
        for j in range(i + 1, len(models)):
            if offsets[i] * offsets[j] < 0.0:
                a, b = models[i], models[j]
                points.append((a + (b - a) * offsets[i] / (offsets[i] - offsets[j]))[keep])
    if len(points) < 3:
        return None
    points_array = np.unique(np.round(np.array(points), 12), axis=0)
    if len(points_array) < 3:
        return None
    centre = points_array.mean(axis=0)
    order = np.argsort(np.arctan2(points_array[:, 1] - centre[1], points_array[:, 0] - centre[0]))
    closed = points_array[order]
    return np.vstack([closed, closed[:1]])


def _two_methods(
    report: FigureReport, title: str, ylabel: str, values: Callable[[Result], np.ndarray], symmetric: bool
) -> Figure:
    """Panels (a) single model and (b) multiple models of one quantity over time, same y-axis;
    dotted grey lines at the jumps of Experiment 2."""
    pair: Dict[str, Result] = report.data["pair"]
    fig, axes = _figure(2, _TALL, sharey=True)
    for ax, letter, method in zip(axes, "ab", ("first level", "second level")):
        result = pair[method]
        ax.plot(result.time, values(result), color=_COLORS[method], lw=1.2, label=_LABELS[method])
        _panel_title(ax, letter, _LABELS[method])
        if report.data.get("experiment") == 2:
            _mark_jumps(ax, result, float(report.parameters["square_period"]))
        _finish(ax, ylabel, legend=False)
        ax.legend(loc="upper right", fontsize=9, framealpha=0.9)
    if symmetric:
        top = max(float(np.nanmax(np.abs(values(r)))) for r in pair.values())
        axes[0].set_ylim(-1.05 * top, 1.05 * top)
    axes[-1].set_xlabel("time t (s)")
    fig.suptitle(title)
    return fig


def _mark_jumps(ax: Axes, result: Result, period: float) -> None:
    """Dotted grey lines at the jumps of theta_p (one legend entry for all)."""
    jumps = np.arange(0.5 * period, float(result.time[-1]) + 1e-9, 0.5 * period)
    for k, t in enumerate(jumps):
        ax.axvline(t, color="#999999", ls=":", lw=1.0, label=r"jump of $\theta_p$" if k == 0 else None)


def _output_error(result: Result) -> np.ndarray:
    return np.asarray(result.tracking_error[:, 0], dtype=float)


def _output_errors(report: FigureReport, title: str) -> Figure:
    """The output error y_p - y_m of both methods."""
    return _two_methods(report, title, r"$e_{c,1} = y_p - y_m$", _output_error, symmetric=True)


def figure5(report: FigureReport) -> Figure:
    """Experiment 1: output error y_p - y_m, (a) single model, (b) multiple models."""
    return _output_errors(report, "Figure 5 — Experiment 1 (sinusoidal parameters): output tracking error")


def figure6(report: FigureReport) -> Figure:
    """Experiment 2: output error y_p - y_m, (a) single model, (b) multiple models."""
    return _output_errors(report, "Figure 6 — Experiment 2 (parameters jumping): output tracking error")


def figure7(report: FigureReport) -> Figure:
    """Experiment 2: |theta-hat - theta_p|, (a) single model, (b) multiple models."""
    fig = _two_methods(
        report,
        "Figure 7 — Experiment 2 (parameters jumping): parameter tracking error",
        r"$\|\hat\theta - \theta_p\|$",
        lambda result: _norm(result.parameter_error),
        symmetric=False,
    )
    fig.axes[0].set_ylim(bottom=0.0)
    return fig


#: The figure drawer of each paper figure, by name.
PAPER_FIGURES: Dict[str, Callable[[FigureReport], Figure]] = {
    figure.__name__: figure for figure in (figure1, figure2, figure3, figure4, figure5, figure6, figure7)
}


def draw_paper_figure(report: FigureReport) -> Figure:
    """The matplotlib figure of one reproduced paper figure (``report.name`` in
    :data:`PAPER_FIGURES`)."""
    return PAPER_FIGURES[report.name](report)
