"""What a result looks like at a glance: compact ``__repr__`` text and the ``_repr_html_``
tables Jupyter shows for :class:`~mmac.Scenario`, :class:`~mmac.Result`,
:class:`~mmac.Metrics`, :class:`~mmac.SweepResult`, :class:`~mmac.sweep.store.StoredSweep` and
:class:`~mmac.Comparison`. Only formatting lives here; every number comes from the object."""

from __future__ import annotations

import html
import math
from typing import TYPE_CHECKING, Any, Iterable, List, Mapping, Sequence, Tuple, cast

import numpy as np

from .model.transfer import OutputReferenceModel, TransferFunctionPlant

if TYPE_CHECKING:  # pragma: no cover
    from .model.scenario import Scenario
    from .result import Metrics, Result
    from .sweep.result import AnySweep, Comparison

__all__ = [
    "comparison_html",
    "controller_summary",
    "incomplete_store_html",
    "metrics_html",
    "number",
    "result_html",
    "scenario_html",
    "scenario_text",
    "sweep_html",
]

#: The metrics a sweep's table shows (median and share reached): the ones a reader compares.
KEY_METRICS = ("parameter_convergence_time", "tracking_convergence_time", "final_parameter_error", "ise")

_STYLE = (
    "<style>.mmac-repr table{border-collapse:collapse;font-size:0.9em}"
    ".mmac-repr th,.mmac-repr td{padding:2px 8px;text-align:left;border-bottom:1px solid #ddd}"
    ".mmac-repr .failed{color:#b00020;font-weight:bold}.mmac-repr .ok{color:#137333}</style>"
)


def number(value: Any) -> str:
    """A number in 4 significant digits; NaN as "—" (not reached)."""
    if isinstance(value, (bool, str)) or value is None:
        return str(value)
    value = float(value)
    return "—" if math.isnan(value) else f"{value:.4g}"


def _table(rows: Iterable[Tuple[str, str]], header: Sequence[str] = ()) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(f"<tr><th>{html.escape(k)}</th><td>{v}</td></tr>" for k, v in rows)
    return f"<table>{'<tr>' + head + '</tr>' if head else ''}{body}</table>"


def _box(title: str, *parts: str) -> str:
    return f'{_STYLE}<div class="mmac-repr"><strong>{html.escape(title)}</strong>{"".join(parts)}</div>'


def _status(success: bool, message: str) -> str:
    css = "ok" if success else "failed"
    return f'<span class="{css}">{html.escape(message)}</span>'


def controller_summary(controller: Any) -> str:
    """One line: the controller's kind and its sizes (``SecondLevel(N=3, adaptive)``)."""
    kind = type(controller).__name__
    models = getattr(controller, "models", None)
    if models is None:
        return kind
    mask = list(getattr(controller, "adaptive_mask", ()) or ())
    nature = "adaptive" if mask and all(mask) else "fixed" if not any(mask) else "hybrid"
    return f"{kind}(N={len(models)}, {nature})"


def scenario_text(scenario: Scenario) -> str:
    """The compact ``repr`` of a scenario."""
    plant = "time-varying" if scenario.plant.is_time_varying else "constant"
    if isinstance(scenario.plant, TransferFunctionPlant):
        plant += f" transfer-function (relative degree {scenario.plant.relative_degree})"
    actuator = getattr(scenario.plant, "actuator", None)
    extras = [
        name
        for name, present in (
            ("noise", scenario.measurement_noise is not None),
            ("actuator", actuator is not None),
            ("input disturbance", scenario.plant.input_disturbance is not None),
        )
        if present
    ]
    return (
        f"Scenario(n={scenario.n}, {plant} plant, {controller_summary(scenario.controller)}, "
        f"t_final={number(scenario.t_final)} s, dt={number(scenario.dt)}, {scenario.method}"
        + "".join(f", {e}" for e in extras)
        + ")"
    )


def _vector(values: Any) -> str:
    return html.escape("[" + ", ".join(number(v) for v in np.ravel(values)) + "]")


def _output_rows(scenario: Scenario) -> List[Tuple[str, str]]:
    """The plant's and the reference model's rows of an input-output scenario."""
    plant = cast(TransferFunctionPlant, scenario.plant)
    numerator, denominator = plant.coefficients_at(0.0)
    rows = [("plant", f"W_p(0): {_vector(numerator)} / {_vector(denominator)}")]
    reference = scenario.reference
    if isinstance(reference, OutputReferenceModel):
        rows.append(
            ("reference model", f"W_m: {_vector(reference.numerator)} / {_vector(reference.denominator)}")
        )
    else:
        rows.append(("reference model", "none (identification only)"))
    return rows


def scenario_html(scenario: Scenario) -> str:
    if scenario.is_output:
        return _output_html(scenario)
    noise = scenario.measurement_noise
    plant = f"n = {scenario.n}, θ_p(0) = {_vector(scenario.companion_plant.theta_at(0.0))}"
    timing = (
        f"t_final = {number(scenario.t_final)} s, dt = {number(scenario.dt)} s, "
        f"{html.escape(str(scenario.method))}, {scenario.n_steps} steps"
    )
    rows = [
        ("plant", plant + (" (time-varying)" if scenario.plant.is_time_varying else "")),
        ("reference model", f"θ_m = {_vector(scenario.state_reference.theta)}"),
        ("controller", html.escape(controller_summary(scenario.controller))),
        ("timing", timing),
        ("noise", "none" if noise is None else f"std {_vector(noise.std)}, seed {noise.seed}"),
    ]
    return _box("mmac.Scenario", _table(rows))


def _output_html(scenario: Scenario) -> str:
    timing = (
        f"t_final = {number(scenario.t_final)} s, dt = {number(scenario.dt)} s, "
        f"{html.escape(str(scenario.method))}, {scenario.n_steps} steps"
    )
    rows = [
        *_output_rows(scenario),
        ("controller", html.escape(controller_summary(scenario.controller))),
        ("timing", timing),
    ]
    return _box("mmac.Scenario", _table(rows))


def _metric_rows(metrics: Metrics) -> List[Tuple[str, str]]:
    return [(name.replace("_", " "), number(value)) for name, value in metrics.to_dict().items()]


def metrics_html(metrics: Metrics) -> str:
    return _box("mmac.Metrics", _table(_metric_rows(metrics)))


def result_html(result: Result) -> str:
    rows = [
        ("status", _status(result.success, result.message)),
        ("controller", html.escape(controller_summary(result.scenario.controller))),
        (
            "records",
            f"{result.time.size} times, {result.stats.steps} steps, {result.stats.backend}, "
            f"{number(result.stats.wall_time)} s",
        ),
        *_metric_rows(result.metrics),
    ]
    return _box("mmac.Result", _table(rows))


def _sweep_rows(sweep: AnySweep, summary: Mapping[str, Mapping[str, float]]) -> List[str]:
    cells = []
    for name in KEY_METRICS:
        row = summary[name]
        cells.append(f"{number(row['q50'])} ({100 * row['reached']:.0f} %)")
    failed = 1.0 - summary["success"]["fraction"] if len(sweep) else 0.0
    css = "failed" if failed > 0 else "ok"
    return [str(len(sweep)), f'<span class="{css}">{100 * failed:.1f} %</span>', *cells]


_SWEEP_HEADER = ["runs", "failed", *(f"{m.replace('_', ' ')}: median (reached)" for m in KEY_METRICS)]


def sweep_html(sweep: AnySweep) -> str:
    summary = sweep.summary()
    cells = _sweep_rows(sweep, summary)
    rows = list(zip(_SWEEP_HEADER, cells))
    quantiles = "".join(
        f"<tr><th>{html.escape(name.replace('_', ' '))}</th>"
        + "".join(f"<td>{number(summary[name][q])}</td>" for q in ("q5", "q25", "q50", "q75", "q95"))
        + "</tr>"
        for name in KEY_METRICS
    )
    quantile_table = (
        "<table><tr><th>quantiles</th><th>5 %</th><th>25 %</th><th>50 %</th><th>75 %</th><th>95 %</th></tr>"
        f"{quantiles}</table>"
    )
    return _box(f"{type(sweep).__name__}: {sweep.label}", _table(rows), quantile_table)


def incomplete_store_html(sweep: Any, missing: int, chunks: int) -> str:
    """A stored sweep that is not finished: what is there and how to finish it."""
    rows = [
        ("runs", str(len(sweep))),
        ("chunks stored", f'<span class="failed">{chunks - missing} of {chunks}</span>'),
        ("folder", html.escape(str(sweep.path))),
        ("to finish", "call the same sweep with this store= again"),
    ]
    return _box(f"StoredSweep (incomplete): {sweep.label}", _table(rows))


def comparison_html(comparison: Comparison) -> str:
    header = "".join(f"<th>{html.escape(h)}</th>" for h in ["method", *_SWEEP_HEADER])
    body = "".join(
        f"<tr><th>{html.escape(name)}</th>"
        + "".join(f"<td>{cell}</td>" for cell in _sweep_rows(result, result.summary()))
        + "</tr>"
        for name, result in comparison.results.items()
    )
    return _box("mmac.Comparison", f"<table><tr>{header}</tr>{body}</table>")
