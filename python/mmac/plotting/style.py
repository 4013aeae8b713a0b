"""The project's figure style: palette, the method colours, figure construction.

matplotlib is imported only when a figure is made (``require_matplotlib``), so importing
``mmac.plotting`` works without it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Dict, List, Tuple

import numpy as np

from ..errors import ConfigurationError
from ..model.controllers import DirectMRAC, IndirectMRAC, SecondLevel, SwitchingTuning

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "BANK_COLORS",
    "COMPONENT_COLORS",
    "EXTRA_RUN_COLORS",
    "FIRST_LEVEL_COLOR",
    "SECOND_LEVEL_COLOR",
    "SWITCHING_COLOR",
    "method_color",
    "new_figure",
    "require_matplotlib",
    "shade",
]

#: Colour of first level adaptation (direct and indirect MRAC): Okabe-Ito vermillion.
FIRST_LEVEL_COLOR = "#D55E00"
#: Colour of second level adaptation (model banks): Okabe-Ito blue.
SECOND_LEVEL_COLOR = "#0072B2"
#: Switching and tuning (Okabe-Ito bluish green).
SWITCHING_COLOR = "#009E73"
#: Colours of the components of one run (states, parameters, model weights), in order.
COMPONENT_COLORS: Tuple[str, ...] = (
    "#1B9E77",
    "#7570B3",
    "#E7298A",
    "#66A61E",
    "#E6AB02",
    "#A6761D",
    "#666666",
    "#56B4E9",
)
#: Colours of further runs overlaid on one figure once their method colour is taken.
EXTRA_RUN_COLORS: Tuple[str, ...] = ("#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#999933")

#: Colours of the three kinds of bank in the fixed/adaptive/hybrid comparison.
BANK_COLORS: Dict[str, str] = {"fixed": "#0072B2", "adaptive": "#009E73", "hybrid": "#CC79A7"}


def require_matplotlib() -> Any:
    try:
        import matplotlib  # noqa: F401
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "mmac plotting needs matplotlib, an optional dependency: pip install mmac[plot]"
        ) from exc
    return Figure


def _controller_of(obj: Any) -> Any:
    """The controller (instance or class) behind a Result, a Scenario or a controller."""
    scenario = getattr(obj, "scenario", None)
    if scenario is not None:
        obj = scenario
    controller = getattr(obj, "controller", None)
    return obj if controller is None else controller


def method_color(controller: Any) -> str:
    """The project colour of an adaptation method.

    Parameters
    ----------
    controller : DirectMRAC, IndirectMRAC, SecondLevel, their class, Scenario or Result
        The controller, or an object carrying one (``scenario.controller``).

    Returns
    -------
    str
        :data:`FIRST_LEVEL_COLOR` for direct and indirect MRAC, :data:`SECOND_LEVEL_COLOR` for
        second level adaptation (a hex colour string).

    Raises
    ------
    ConfigurationError
        ``field="controller"`` if it is none of the three controllers.

    Examples
    --------
    >>> import mmac
    >>> method_color(mmac.DirectMRAC()) == FIRST_LEVEL_COLOR
    True
    >>> method_color(mmac.SecondLevel) == SECOND_LEVEL_COLOR
    True
    """
    controller = _controller_of(controller)
    kind = controller if isinstance(controller, type) else type(controller)
    if issubclass(kind, SecondLevel):
        return SECOND_LEVEL_COLOR
    if issubclass(kind, SwitchingTuning):
        return SWITCHING_COLOR
    if issubclass(kind, (DirectMRAC, IndirectMRAC)):
        return FIRST_LEVEL_COLOR
    raise ConfigurationError(
        "controller: expected mmac.DirectMRAC, IndirectMRAC, SecondLevel or SwitchingTuning, "
        f"got {kind.__name__}",
        field="controller",
    )


def new_figure(n_rows: int, figsize: Any) -> Tuple[Figure, List[Axes]]:
    """A constrained-layout figure with ``n_rows`` axes in one column sharing x."""
    figure_class = require_matplotlib()
    if figsize is None:
        figsize = (9.0, 0.5 + 1.9 * n_rows)
    fig: Figure = figure_class(figsize=figsize, layout="constrained")
    axes = fig.subplots(n_rows, 1, sharex=True, squeeze=False)
    return fig, list(axes[:, 0])


def shade(
    color: str, j: int, n: int, towards: Tuple[float, float, float] = (1.0, 1.0, 1.0), amount: float = 0.5
) -> Tuple[float, float, float]:
    """Shade j of n of a colour: the colour itself, then mixed up to ``amount`` towards
    ``towards`` (white by default) for the last."""
    from matplotlib.colors import to_rgb

    rgb = np.array(to_rgb(color))
    mix = 0.0 if n <= 1 else amount * j / (n - 1)
    return tuple(float(c) for c in rgb + (np.array(towards) - rgb) * mix)  # type: ignore[return-value]
