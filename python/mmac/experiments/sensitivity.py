"""Do the paper's conclusions hang on our choices? The comparisons of
:mod:`mmac.experiments.paper` re-run with one setting changed at a time.

Example 1's conclusion (second level converges, first level does not) holds in a case when
second level enters the 2 % band sooner, or, if neither does by the end, ends with less than
half of first level's parameter error. Experiments 1 and 2's conclusion (multiple models track
better) holds when multiple models have the smaller RMS tracking error over the run.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Dict, List, Optional, Sequence, Tuple

from ..result import Result
from .paper import FIRST, INPUT_FORMULAS, SECOND, PaperRuns, PaperSettings
from .reporting import finite_or_none, less, tracking_summary

__all__ = ["sensitivity"]


def sensitivity(
    settings: Optional[PaperSettings] = None,
    example1_gains: Sequence[float] = (0.5, 1.0, 2.0, 5.0),
    varying_gains: Sequence[float] = (20.0, 50.0, 200.0, 1000.0),
    inputs: Sequence[str] = ("three sines", "square wave"),
) -> Dict[str, Any]:
    """The conclusions under other gains (gamma = alpha_gain), inputs (keys of
    :data:`~mmac.experiments.paper.REFERENCE_INPUTS`) and the other square-wave period, one
    change from ``settings`` at a time.

    Returns
    -------
    dict
        ``rows``: one dict per case with ``experiment``, ``changed`` (what differs from
        ``settings``, or "nothing (...)"), ``measure``, per method (``first level``, ``second
        level``) a dict of measurements (``convergence_time`` and ``final_parameter_error``, or
        ``rms_tracking_error``; None = not reached; ``failure``: a message or None), and
        ``conclusion_holds`` (bool); ``holds`` and ``cases``: how many of how many.
    """
    base = settings if settings is not None else PaperSettings()
    cases: List[Tuple[str, str, PaperSettings]] = []
    for gain in example1_gains:
        cases.append(("Example 1", f"gamma = alpha_gain = {gain:g}", replace(base, example1_gain=gain)))
    for name in inputs:
        cases.append(("Example 1", f"r(t) = {INPUT_FORMULAS[name]}", replace(base, reference_input=name)))
    for number in (1, 2):
        experiment = f"Experiment {number}"
        for gain in varying_gains:
            cases.append((experiment, f"gamma = alpha_gain = {gain:g}", replace(base, varying_gain=gain)))
        for name in inputs:
            cases.append((experiment, f"r(t) = {INPUT_FORMULAS[name]}", replace(base, reference_input=name)))
    other_period = 20.0 if base.square_period != 20.0 else 40.0
    cases.append(
        ("Experiment 2", f"square period {other_period:g} s", replace(base, square_period=other_period))
    )
    rows = [_row(experiment, change, case, base) for experiment, change, case in cases]
    return {"rows": rows, "holds": sum(row["conclusion_holds"] for row in rows), "cases": len(rows)}


def _failure(result: Result) -> Optional[str]:
    return None if result.success else result.message


def example1_conclusion_holds(first: Dict[str, Any], second: Dict[str, Any]) -> bool:
    """Second level enters the band sooner, or, if neither does, ends with less than half of
    first level's error (a failed second level run never supports the conclusion)."""
    if second["failure"] is not None:
        return False
    if second["convergence_time"] is not None:
        return less(second["convergence_time"], first["convergence_time"])
    final_first = first["final_parameter_error"]
    return first["convergence_time"] is None and less(
        second["final_parameter_error"], None if final_first is None else 0.5 * final_first
    )


def _row(experiment: str, change: str, s: PaperSettings, base: PaperSettings) -> Dict[str, Any]:
    runs = PaperRuns(s)
    row: Dict[str, Any] = {
        "experiment": experiment,
        "changed": change if s != base else f"nothing ({change})",
    }
    if experiment == "Example 1":
        pair = runs.example1()
        cells: Dict[str, Dict[str, Any]] = {
            method: {
                "convergence_time": finite_or_none(result.metrics.parameter_convergence_time),
                "final_parameter_error": finite_or_none(result.metrics.final_parameter_error),
                "failure": _failure(result),
            }
            for method, result in pair.items()
        }
        row.update(
            measure="parameter convergence time (s), final parameter error",
            conclusion_holds=example1_conclusion_holds(cells[FIRST], cells[SECOND]),
        )
    else:
        pair = runs.experiment(int(experiment[-1]))
        tracking = tracking_summary(pair)
        cells = {
            method: {"rms_tracking_error": tracking[method]["rms"], "failure": _failure(result)}
            for method, result in pair.items()
        }
        second_ok = cells[SECOND]["failure"] is None
        row.update(
            measure="RMS tracking error",
            conclusion_holds=second_ok
            and (
                cells[FIRST]["failure"] is not None
                or less(cells[SECOND]["rms_tracking_error"], cells[FIRST]["rms_tracking_error"])
            ),
        )
    row[FIRST], row[SECOND] = cells[FIRST], cells[SECOND]
    return row
