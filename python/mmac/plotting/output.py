"""The figure of an input-output run (:meth:`mmac.OutputResult.plot`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Optional, Tuple

import numpy as np

from .style import COMPONENT_COLORS, new_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..output_result import OutputResult

__all__ = ["plot_output_result"]


def plot_output_result(result: OutputResult, figsize: Optional[Tuple[float, float]] = None) -> Figure:
    """y against y_m (or the prediction error ``theta_hat^T omega - y`` without control), the
    estimate's coefficient errors on a log scale, and alpha; one column sharing t (s)."""
    fig, (top, middle, bottom) = new_figure(3, figsize)
    t = result.time
    if result.y_m is not None:
        top.plot(t, result.y, color=COMPONENT_COLORS[0], label="y")
        top.plot(t, result.y_m, "--", color="k", lw=1.0, label="y_m")
        top.set_ylabel("output")
    else:
        top.plot(t, result.prediction_error, color=COMPONENT_COLORS[0], label="θ̂ᵀω − y")
        top.set_ylabel("prediction error")
    top.legend(fontsize=8, loc="upper right")
    errors = np.abs(result.coefficient_error)
    n_numerator = result.identified_numerator.shape[1]
    for j in range(errors.shape[1]):
        name = f"b[{j}]" if j < n_numerator else f"a[{j - n_numerator + 1}]"
        color: Any = COMPONENT_COLORS[j % len(COMPONENT_COLORS)]
        middle.semilogy(t, np.where(errors[:, j] > 0, errors[:, j], np.nan), color=color, label=name)
    middle.set_ylabel("|coefficient error|")
    middle.legend(fontsize=7, ncol=min(errors.shape[1], 4), loc="upper right")
    bottom.plot(t, result.alpha, lw=1.2)
    bottom.set_ylabel("α")
    bottom.set_xlabel("t (s)")
    return fig
