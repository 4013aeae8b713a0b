"""Figures of simulation results, drawn with matplotlib's object-oriented API.

matplotlib is an optional dependency (``pip install mmac[plot]``); it is imported only when a
figure is made. The figures are built on :class:`matplotlib.figure.Figure` directly, so no
pyplot state or GUI backend is involved and :func:`matplotlib.pyplot.show` is never called:
save a figure with ``fig.savefig(...)`` or display it by returning it in a notebook.

The palette is shared across the project: :data:`FIRST_LEVEL_COLOR` for first level
adaptation (:class:`~mmac.DirectMRAC`, :class:`~mmac.IndirectMRAC`), :data:`SECOND_LEVEL_COLOR`
for :class:`~mmac.SecondLevel`; :func:`method_color` picks between them.

In figure legends components are numbered from 1 as in the equations (``x_{p,1}`` is
``result.x_p[:, 0]``, ``alpha_1`` is ``result.alpha[:, 0]``).

Modules: :mod:`.style` (palette and figure construction), :mod:`.results` (one or several
results), :mod:`.design` (the design experiments), :mod:`.paper` (the paper's figures, drawn
by ``mmac reproduce``), :mod:`.sweeps` (distributions of sweep metrics).
"""

from .design import plot_algebraic_estimation, plot_fixed_adaptive_hybrid, plot_number_and_placement
from .results import compare_results, plot_result
from .style import (
    BANK_COLORS,
    COMPONENT_COLORS,
    EXTRA_RUN_COLORS,
    FIRST_LEVEL_COLOR,
    SECOND_LEVEL_COLOR,
    SWITCHING_COLOR,
    method_color,
)
from .sweeps import plot_sweeps

__all__ = [
    "BANK_COLORS",
    "COMPONENT_COLORS",
    "EXTRA_RUN_COLORS",
    "FIRST_LEVEL_COLOR",
    "SECOND_LEVEL_COLOR",
    "SWITCHING_COLOR",
    "compare_results",
    "method_color",
    "plot_result",
    "plot_sweeps",
    "plot_algebraic_estimation",
    "plot_number_and_placement",
    "plot_fixed_adaptive_hybrid",
]
