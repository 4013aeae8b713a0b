"""Figures of one or several simulation results: :func:`plot_result`, :func:`compare_results`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Tuple, cast

import numpy as np

from ..errors import ConfigurationError
from .style import COMPONENT_COLORS, EXTRA_RUN_COLORS, method_color, new_figure, require_matplotlib, shade

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..result import Result

__all__ = ["compare_results", "plot_result"]

#: Colour (and shades) of the reference model states and true parameters in overlays.
_REFERENCE_COLOR = "#333333"
#: Smallest positive value drawn on the logarithmic error axes, relative to the largest.
_LOG_DYNAMIC_RANGE = 1e-6
#: Fraction of the run treated as the initial transient when choosing y-limits.
_TRANSIENT_FRACTION = 0.1
#: The y-range ignores the transient when the whole range is this many times wider.
_TRANSIENT_CLIP_RATIO = 4.0
#: The state panel shows the reference model's range widened by this many times its span on
#: either side ...
_STATE_WINDOW_PAD = 1.0
#: ... when the plant leaves that window for at most this fraction of the run (a transient).
_STATE_TRANSIENT_FRACTION = 0.3

#: Entries per legend column (a panel's height holds about this many).
_LEGEND_ROWS = 9

# Line identifiers (matplotlib ``gid``) that let overlays find earlier runs on the same axes.
_GID_RUN = "mmac:run"
_GID_REFERENCE = "mmac:reference"


def _kind(result: Result) -> str:
    return type(result.scenario.controller).__name__


def _has_weights(result: Result) -> bool:
    return result.alpha is not None and result.alpha.ndim == 2 and result.alpha.shape[1] > 1


def _n_panels(result: Result) -> int:
    return 4 if _has_weights(result) else 3


def _component_color(j: int) -> str:
    return COMPONENT_COLORS[j % len(COMPONENT_COLORS)]


def _run_colors_on(ax: Axes) -> List[str]:
    from matplotlib.colors import to_hex

    return [to_hex(line.get_color()) for line in ax.get_lines() if line.get_gid() == _GID_RUN]


def _pick_run_color(preferred: str, taken: Sequence[str]) -> str:
    from matplotlib.colors import to_hex

    taken_hex = {to_hex(c) for c in taken}
    for color in (preferred, *EXTRA_RUN_COLORS, *COMPONENT_COLORS):
        if to_hex(color) not in taken_hex:
            return color
    return preferred


def _has_same_line(ax: Axes, x: np.ndarray, y: np.ndarray, gid: str) -> bool:
    """Whether the axes already show this exact curve (e.g. the same reference model)."""
    for line in ax.get_lines():
        if line.get_gid() != gid:
            continue
        lx, ly = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        if lx.shape == x.shape and np.array_equal(lx, x) and np.array_equal(ly, y, equal_nan=True):
            return True
    return False


def _data_lines(ax: Axes) -> List[Any]:
    """The curves this module drew on the axes (not guide lines or the user's own)."""
    return [line for line in ax.get_lines() if line.get_gid() in (_GID_RUN, _GID_REFERENCE)]


def _finite(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    result: np.ndarray = values[np.isfinite(values)]
    return result


def _fit_linear_ylim(ax: Axes, allow_clip: bool = True) -> Optional[str]:
    """Sets y-limits that show every curve after the initial transient in full.

    When the transient reaches far beyond the rest of the run, the limits cover the run after
    the first ``_TRANSIENT_FRACTION`` of its time (plus the start values) and the clipped peak
    is reported; otherwise they cover everything.

    Returns
    -------
    str or None
        A note on the clipped peak, or None if nothing is clipped.
    """
    everything: List[np.ndarray] = []
    settled: List[np.ndarray] = []
    peak = (0.0, 0.0)  # (value, time)
    for line in _data_lines(ax):
        x = np.asarray(line.get_xdata(), dtype=float)
        y = np.asarray(line.get_ydata(), dtype=float)
        if x.size == 0:
            continue
        ok = np.isfinite(y)
        if not ok.any():
            continue
        everything.append(y[ok])
        t0, t1 = x[0], x[-1]
        late = x >= t0 + _TRANSIENT_FRACTION * (t1 - t0)
        settled.append(_finite(y[late]))
        settled.append(_finite(y[:1]))
        i = int(np.argmax(np.abs(np.where(ok, y, 0.0))))
        if abs(y[i]) > abs(peak[0]):
            peak = (float(y[i]), float(x[i]))
    if not everything:
        return None
    full = np.concatenate(everything)
    calm = np.concatenate(settled) if settled else full
    if calm.size == 0:
        calm = full
    lo_full, hi_full = float(full.min()), float(full.max())
    lo, hi = float(calm.min()), float(calm.max())
    note = None
    span = hi - lo
    if allow_clip and span > 0 and (hi_full - lo_full) > _TRANSIENT_CLIP_RATIO * span:
        note = f"transient clipped: peak {peak[0]:.3g} at t = {peak[1]:.3g} s"
    else:
        lo, hi = lo_full, hi_full
        span = hi - lo
    if span == 0:
        span = max(abs(hi), 1.0)
    margin = 0.08 * span
    ax.set_ylim(lo - margin, hi + margin)
    return note


def _fit_state_ylim(ax: Axes, allow_clip: bool) -> Optional[str]:
    """Sets y-limits of the state panel around the reference model states.

    The window is the range of the reference curves widened by ``_STATE_WINDOW_PAD`` times its
    span on either side. If the plant curves leave it only during a transient (at most
    ``_STATE_TRANSIENT_FRACTION`` of the samples), the panel shows the window and the returned
    note gives the clipped peak (the error panel shows it in full); otherwise, or without
    ``allow_clip`` (a failed run), everything is shown.
    """
    reference = [_finite(line.get_ydata()) for line in _data_lines(ax) if line.get_gid() == _GID_REFERENCE]
    reference = [r for r in reference if r.size]
    plants = [line for line in _data_lines(ax) if line.get_gid() == _GID_RUN]
    if not allow_clip or not reference or not plants:
        return _fit_linear_ylim(ax, allow_clip=allow_clip)
    values = np.concatenate(reference)
    lo_m, hi_m = float(values.min()), float(values.max())
    pad = _STATE_WINDOW_PAD * max(hi_m - lo_m, 0.1 * max(abs(lo_m), abs(hi_m)), 1e-12)
    lo, hi = lo_m - pad, hi_m + pad
    outside_fraction = 0.0
    peak = (0.0, 0.0)  # (value, time)
    for line in plants:
        x = np.asarray(line.get_xdata(), dtype=float)
        y = np.asarray(line.get_ydata(), dtype=float)
        ok = np.isfinite(y)
        if not ok.any():
            continue
        outside_fraction = max(outside_fraction, float(np.mean((y[ok] < lo) | (y[ok] > hi))))
        i = int(np.argmax(np.abs(np.where(ok, y, 0.0))))
        if abs(y[i]) > abs(peak[0]):
            peak = (float(y[i]), float(x[i]))
    if outside_fraction == 0.0 or outside_fraction > _STATE_TRANSIENT_FRACTION:
        return _fit_linear_ylim(ax, allow_clip=False)
    ax.set_ylim(lo, hi)
    return f"transient clipped: peak {peak[0]:.3g} at t = {peak[1]:.3g} s"


def _fit_log_ylim(ax: Axes) -> Optional[str]:
    """Logarithmic y-axis in whole decades over the positive values of all curves, at most
    ``1/_LOG_DYNAMIC_RANGE`` below the largest.

    Returns
    -------
    str or None
        A note if no curve has a positive value (the axis stays linear then).
    """
    values = [_finite(line.get_ydata()) for line in _data_lines(ax)]
    values = [v[v > 0] for v in values]
    positive = np.concatenate(values) if values else np.empty(0)
    if positive.size == 0:
        ax.set_yscale("linear")
        ax.set_ylim(-0.05, 1.0)
        return "zero throughout"
    top = float(positive.max())
    bottom = max(float(positive.min()), top * _LOG_DYNAMIC_RANGE)
    # Whole decades, so at least two labelled major ticks and no cluttered minor labels.
    low = np.floor(np.log10(bottom / 1.05))
    high = np.ceil(np.log10(top * 1.05))
    ax.set_yscale("log")
    ax.set_ylim(10.0**low, 10.0**high)
    return None


def _positive_or_nan(values: np.ndarray) -> np.ndarray:
    """Zeros (e.g. ``e_c(0) = 0``) cannot be drawn on a log axis: leave gaps there."""
    values = np.asarray(values, dtype=float)
    return np.where(values > 0, values, np.nan)


def _note(ax: Axes, text: Optional[str]) -> None:
    # One note per axes: overlays replace the earlier note with one covering all curves.
    for artist in list(ax.texts):
        if artist.get_gid() == "mmac:note":
            artist.remove()
    if text:
        ax.text(
            0.99,
            0.97,
            text,
            transform=ax.transAxes,
            ha="right",
            va="top",
            fontsize="small",
            color="#444444",
            bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "edgecolor": "#bbbbbb", "alpha": 0.85},
            zorder=10,
            gid="mmac:note",
        )


def _legend(ax: Axes) -> None:
    """Legend to the right of the axes (never over the curves), in columns of at most
    ``_LEGEND_ROWS`` entries."""
    handles, labels = ax.get_legend_handles_labels()
    ncol = -(-len(handles) // _LEGEND_ROWS)
    if handles:
        ax.legend(
            handles,
            labels,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize="small",
            ncol=ncol,
            frameon=False,
            borderaxespad=0.0,
        )


def _fit_time_axis(axes: Sequence[Axes]) -> None:
    """x-limits exactly over the recorded times of every curve (no margins)."""
    starts, ends = [], []
    for ax in axes:
        for line in _data_lines(ax):
            x = _finite(line.get_xdata())
            if x.size:
                starts.append(x.min())
                ends.append(x.max())
    if starts and max(ends) > min(starts):
        for ax in axes:
            ax.set_xlim(min(starts), max(ends))


def _set_title(ax: Axes, result: Result) -> None:
    """Controller kind as the title; overlays append theirs (``"SecondLevel vs DirectMRAC"``)."""
    kind = _kind(result)
    if not result.success:
        when = None if result.failure is None else result.failure["time"]
        kind = f"{kind} (diverged at t = {when:.4g} s)" if when is not None else f"{kind} (failed)"
    current = ax.get_title()
    if not current:
        ax.set_title(kind, fontsize="large")
    elif kind not in current.split(" vs "):
        ax.set_title(f"{current} vs {kind}", fontsize="large")


def _check_axes(result: Result, axes: Any) -> List[Any]:
    needed = _n_panels(result)
    try:
        axes = list(np.asarray(axes, dtype=object).ravel())
    except TypeError as exc:  # pragma: no cover - np.asarray accepts nearly anything
        raise ConfigurationError(
            f"axes: expected a sequence of {needed} matplotlib Axes", field="axes"
        ) from exc
    accepted = (3, 4) if needed == 3 else (4,)
    if len(axes) not in accepted:
        hint = (
            " (a model bank needs a fourth axes for its weights alpha_i; draw the bank first and "
            "overlay first level runs into its axes)"
            if needed == 4
            else ""
        )
        raise ConfigurationError(
            f"axes: expected {' or '.join(map(str, accepted))} matplotlib Axes to draw a result of "
            f"{_kind(result)}, got {len(axes)}{hint}",
            field="axes",
        )
    for i, ax in enumerate(axes):
        if not hasattr(ax, "plot") or not hasattr(ax, "figure"):
            raise ConfigurationError(
                f"axes: expected matplotlib Axes, got {type(ax).__name__} at position {i}", field="axes"
            )
    checked: List[Any] = axes
    return checked


def plot_result(
    result: Result,
    axes: Optional[Sequence[Axes]] = None,
    figsize: Optional[Tuple[float, float]] = None,
    label: Optional[str] = None,
) -> Figure:
    """States, tracking error, parameter estimates and (for model banks) weights over time.

    One column of panels sharing the time axis:

    1. plant states ``x_p`` (solid) and reference model states ``x_m`` (dashed);
    2. the tracking error norm ``|e_c| = |x_p - x_m|`` on a logarithmic axis (zeros left out);
    3. the parameter estimate ``theta_hat`` (solid) and the true, possibly time-varying,
       plant parameters ``theta_p`` (dashed);
    4. for model banks (``result.alpha`` with more than one column) the weights ``alpha_i``.

    Without ``label`` each component has its own colour (:data:`COMPONENT_COLORS`) and the
    error is drawn in the :func:`method_color`. With ``label`` the run is drawn in its method
    colour (another one if an earlier run on the same axes has it), components in lighter
    shades, the reference and true values in grey (once if several runs share them), so
    several results overlay on the same ``axes``.

    The y-limits follow all curves on each panel. When the plant leaves a window around the
    reference model states only during an initial transient (at most 30 % of the run), the
    state panel shows that window (the reference range widened by its span on either side) and
    a note gives the clipped peak, which the error panel shows in full; likewise the parameter
    panel when a transient dwarfs the rest of the run. A failed run is never clipped.

    Parameters
    ----------
    result : Result
        The run to draw; ``time`` shape (K,), ``x_p``/``x_m``/``theta_hat``/``theta_p`` shape
        (K, n), ``alpha`` shape (K, N) or None.
    axes : sequence of matplotlib Axes, optional
        Three axes (four for a model bank; a first level run also accepts the four axes of a
        bank's figure and leaves the weight panel alone) to draw into; a new figure if omitted.
    figsize : (float, float), optional
        Size (inches) of a new figure; ignored with ``axes``.
    label : str, optional
        Name of this run in the legends, to overlay several results.

    Returns
    -------
    matplotlib.figure.Figure
        The new figure, or the figure of ``axes``.

    Raises
    ------
    ConfigurationError
        ``field="axes"`` if ``axes`` has the wrong number of axes (or holds something else).
    ImportError
        If matplotlib is not installed.

    Examples
    --------
    >>> import mmac
    >>> scenario = mmac.Scenario(
    ...     plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
    ...     reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
    ...     controller=mmac.SecondLevel(models=[[-10, -10], [15, -10], [5, 15]], adaptive=True),
    ...     reference_input=mmac.signals.sine(10.0, 1.0), t_final=2.0, record_every=10,
    ... )
    >>> bank = mmac.simulate(scenario)
    >>> fig = plot_result(bank, label="second level")
    >>> len(fig.axes)
    4
    >>> first = mmac.simulate(mmac.Scenario(
    ...     plant=scenario.plant, reference=scenario.reference,
    ...     controller=mmac.IndirectMRAC(theta0=[0.0, 0.0]),
    ...     reference_input=scenario.reference_input, t_final=2.0, record_every=10))
    >>> plot_result(first, axes=fig.axes, label="first level") is fig
    True
    """
    require_matplotlib()
    weights = _has_weights(result)
    if axes is None:
        n_rows = _n_panels(result)
        fig, axs = new_figure(n_rows, figsize)
    else:
        axs = _check_axes(result, axes)
        fig = cast("Figure", axs[0].figure)
    ax_x, ax_e, ax_theta = axs[0], axs[1], axs[2]

    t = np.asarray(result.time, dtype=float)
    x_p, x_m = np.asarray(result.x_p, dtype=float), np.asarray(result.x_m, dtype=float)
    theta_hat = np.asarray(result.theta_hat, dtype=float)
    theta_p = np.asarray(result.theta_p, dtype=float)
    n = x_p.shape[1]
    overlay = label is not None
    base = method_color(result)
    if overlay:
        base = _pick_run_color(base, [c for ax in axs for c in _run_colors_on(ax)])
    prefix = f"{label}: " if overlay else ""

    def run_color(j: int, count: int) -> Any:
        return shade(base, j, count) if overlay else _component_color(j)

    def reference_color(j: int, count: int) -> Any:
        return shade(_REFERENCE_COLOR, j, count) if overlay else _component_color(j)

    def draw_reference(ax: Axes, y: np.ndarray, j: int, text: str) -> None:
        if overlay and _has_same_line(ax, t, y, _GID_REFERENCE):
            return
        ax.plot(t, y, "--", color=reference_color(j, n), lw=1.3, label=text, gid=_GID_REFERENCE, zorder=2.5)

    # (1) states
    for j in range(n):
        ax_x.plot(
            t, x_p[:, j], color=run_color(j, n), lw=1.4, label=f"{prefix}$x_{{p,{j + 1}}}$", gid=_GID_RUN
        )
    for j in range(n):
        draw_reference(ax_x, x_m[:, j], j, f"$x_{{m,{j + 1}}}$")
    ax_x.set_ylabel("state")
    _note(ax_x, _fit_state_ylim(ax_x, allow_clip=result.success))

    # (2) tracking error norm
    error = np.linalg.norm(x_p - x_m, axis=1)
    ax_e.plot(
        t,
        _positive_or_nan(error),
        color=base,
        lw=1.4,
        label=f"{prefix}$\\|e_c\\|$" if overlay else "$\\|e_c\\| = \\|x_p - x_m\\|$",
        gid=_GID_RUN,
    )
    ax_e.set_ylabel("tracking error $\\|e_c\\|$")
    _note(ax_e, _fit_log_ylim(ax_e))

    # (3) parameters
    for j in range(n):
        ax_theta.plot(
            t,
            theta_hat[:, j],
            color=run_color(j, n),
            lw=1.4,
            label=f"{prefix}$\\hat\\theta_{{{j + 1}}}$",
            gid=_GID_RUN,
        )
    for j in range(n):
        draw_reference(ax_theta, theta_p[:, j], j, f"$\\theta_{{p,{j + 1}}}$")
    ax_theta.set_ylabel("parameter $\\theta$")
    _note(ax_theta, _fit_linear_ylim(ax_theta, allow_clip=result.success))

    # (4) model weights
    if weights and len(axs) > 3:
        ax_a = axs[3]
        alpha = np.asarray(result.alpha, dtype=float)
        n_models = alpha.shape[1]
        for i in range(n_models):
            color = shade(base, i, n_models) if overlay else _component_color(i)
            ax_a.plot(
                t, alpha[:, i], color=color, lw=1.4, label=f"{prefix}$\\alpha_{{{i + 1}}}$", gid=_GID_RUN
            )
        ax_a.axhline(0.0, color="#999999", lw=0.8, zorder=0, gid="mmac:guide")
        ax_a.set_ylabel("weight $\\alpha_i$")
        _fit_linear_ylim(ax_a)

    for ax in axs:
        ax.grid(True, alpha=0.3)
        _legend(ax)
    axs[-1].set_xlabel("time $t$ (s)")
    _fit_time_axis(axs)
    _set_title(ax_x, result)
    return fig


def compare_results(results: Dict[str, Result], figsize: Optional[Tuple[float, float]] = None) -> Figure:
    """Parameter and tracking error norms of several runs, overlaid.

    Two panels sharing the time axis, both logarithmic (zeros left out):

    1. the parameter error norm ``|theta_hat - theta_p|``;
    2. the tracking error norm ``|e_c| = |x_p - x_m|``.

    Each run is drawn in its :func:`method_color`, so first and second level keep their
    project colours; a further run of a method already drawn (say direct after indirect MRAC)
    takes a darker shade of it and another line style (dashed, dash-dot, dotted). Runs that
    failed have "(diverged at t = ... s)" appended to their label.

    Parameters
    ----------
    results : dict of str to Result
        Legend label -> run, in drawing order, e.g. ``{"first level": r1, "second level": r2}``;
        each run's ``time`` shape (K_i,), ``theta_hat``/``theta_p``/``x_p``/``x_m`` shape
        (K_i, n). Runs may differ in length and timing.
    figsize : (float, float), optional
        Figure size (inches).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ConfigurationError
        ``field="results"`` if ``results`` is empty or not a mapping, ``field="results['key']"``
        if a value is not a result.
    ImportError
        If matplotlib is not installed.
    """
    if not hasattr(results, "items") or len(results) == 0:
        raise ConfigurationError(
            "results: expected a non-empty dict of label -> mmac.Result", field="results"
        )
    for key, value in results.items():
        if not all(hasattr(value, a) for a in ("time", "theta_hat", "theta_p", "x_p", "x_m", "scenario")):
            raise ConfigurationError(
                f"results[{key!r}]: expected mmac.Result, got {type(value).__name__}",
                field=f"results[{key!r}]",
            )
    fig, (ax_p, ax_e) = new_figure(2, figsize if figsize is not None else (9.0, 5.6))
    styles = ("-", "--", "-.", ":")
    seen: Dict[str, int] = {}
    for key, result in results.items():
        # The method colour; further runs of the same method a darker shade, another style.
        preferred = method_color(result)
        k = seen.get(preferred, 0)
        seen[preferred] = k + 1
        color = shade(preferred, 1, 2, towards=(0.0, 0.0, 0.0), amount=min(0.35 * k, 0.7)) if k else preferred
        style = styles[k % len(styles)]
        t = np.asarray(result.time, dtype=float)
        parameter_error = np.linalg.norm(np.asarray(result.theta_hat) - np.asarray(result.theta_p), axis=1)
        tracking_error = np.linalg.norm(np.asarray(result.x_p) - np.asarray(result.x_m), axis=1)
        text = str(key)
        if not result.success:
            when = None if result.failure is None else result.failure["time"]
            text += f" (diverged at t = {when:.4g} s)" if when is not None else " (failed)"
        ax_p.plot(t, _positive_or_nan(parameter_error), style, color=color, lw=1.5, label=text, gid=_GID_RUN)
        ax_e.plot(t, _positive_or_nan(tracking_error), style, color=color, lw=1.5, label=text, gid=_GID_RUN)
    ax_p.set_ylabel("parameter error\n$\\|\\hat\\theta - \\theta_p\\|$")
    ax_e.set_ylabel("tracking error\n$\\|e_c\\| = \\|x_p - x_m\\|$")
    ax_e.set_xlabel("time $t$ (s)")
    ax_p.set_title("Parameter and tracking error", fontsize="large")
    for ax in (ax_p, ax_e):
        _note(ax, _fit_log_ylim(ax))
        ax.grid(True, which="major", alpha=0.3)
        _legend(ax)
    _fit_time_axis([ax_p, ax_e])
    return fig
