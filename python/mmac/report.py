"""The reproduction report: ``report.md`` for people, ``report.json`` for machines.

Both are written from the same :class:`~mmac.experiments.paper.FigureReport` objects and
sensitivity table, so they always hold the same numbers. Values that were not reached
(a convergence time of a method that never converged) are ``null`` in JSON and "not reached"
in Markdown; the JSON has no NaN.
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional, Sequence

from .experiments._common import markdown_table
from .experiments.paper import REFERENCE_INPUTS, FigureReport, PaperSettings

__all__ = ["render_json", "render_markdown", "report_data"]

PAPER = 'K. S. Narendra, Y. Wang and W. Chen, "The Rationale for Second Level Adaptation"'


def _cell(value: Any, unit: str = "") -> str:
    if value is None:
        return "not reached"
    if isinstance(value, float):
        text = f"{value:.4g}"
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in value) + "]"
    else:
        text = str(value)
    return f"{text} {unit}".strip()


def report_data(
    figures: Sequence[FigureReport],
    files: Dict[str, str],
    sensitivity: Optional[Dict[str, Any]],
    settings: PaperSettings,
    meta: Dict[str, Any],
) -> Dict[str, Any]:
    """The report as plain data (what ``report.json`` holds).

    Parameters
    ----------
    figures : sequence of FigureReport
    files : dict
        Figure name -> file name of its image in the output folder.
    sensitivity : dict or None
        :func:`~mmac.experiments.paper.sensitivity`'s result, if it ran.
    settings : PaperSettings
    meta : dict
        Version, date, wall time and the like.
    """
    claims = [claim for figure in figures for claim in figure.claims]
    data: Dict[str, Any] = {
        "paper": PAPER,
        **meta,
        "settings": settings.to_dict(),
        "figures": {figure.name: {**figure.to_dict(), "file": files.get(figure.name)} for figure in figures},
        "summary": {"claims": len(claims), "holding": sum(claim.holds for claim in claims)},
    }
    if sensitivity is not None:
        data["sensitivity"] = {
            "rows": sensitivity["rows"],
            "holds": sensitivity["holds"],
            "cases": sensitivity["cases"],
        }
    return data


def render_json(data: Dict[str, Any]) -> str:
    """``report.json``: the report data, indented; refuses NaN (a bug upstream, not data)."""
    return json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def _choices(settings: PaperSettings) -> List[str]:
    return [
        "## Choices the paper leaves open",
        "",
        "* **Reference input**: the paper gives none. Default r(t) = 10 sin t + 5 sin 3t, the same "
        "for both methods: two sinusoids excite the two (Example 1) and three (Experiments 1, 2) "
        f"unknown parameters. This run: `{settings.reference_input}`; the sensitivity table "
        f"also uses {', '.join(f'`{k}`' for k in REFERENCE_INPUTS if k != settings.reference_input)}.",
        f"* **Gains**: the paper gives none. Example 1: gamma = alpha_gain = {settings.example1_gain:g} "
        "(the same first level gain for first level and for the adaptive models of second level). "
        f"Experiments 1 and 2: gamma = alpha_gain = {settings.varying_gain:g}. Both methods start "
        "from the same estimate, the centroid of the models.",
        "* **Models**: the paper gives neither Figure 1's three models nor Figures 4-7's four; ours "
        "are in each figure's paragraph below.",
        f'* **Square wave of Experiment 2**: the paper says both "a period of 40 units" and "vary '
        f'discontinuously over intervals of 10 units". This run uses period {settings.square_period:g} s '
        "(default 40; `mmac reproduce --square-period 20` gives the other reading).",
        "* **Integration**: RK4, dt = 1e-3 s, the Rust core; bands: parameter 2 % of |theta_p|, "
        "tracking 0.01.",
        "",
    ]


def _figure_section(figure: FigureReport, file: Optional[str]) -> List[str]:
    lines = [f"## {figure.title}", "", figure.scenario, ""]
    if file is not None:
        lines += [f"![{figure.title}]({file})", ""]
    rows = [
        {"quantity": q.name, "paper": q.paper, "measured": _cell(q.measured, q.unit)}
        for q in figure.quantities
    ]
    lines += [markdown_table(rows), ""]
    for claim in figure.claims:
        verdict = "**Holds here.**" if claim.holds else "**Does not hold here.**"
        lines += [f"*The paper*: {claim.statement} {verdict} Measured: {claim.evidence}", ""]
    return lines


def render_markdown(data: Dict[str, Any], figures: Sequence[FigureReport], settings: PaperSettings) -> str:
    """``report.md``: a summary of the claims, the choices made, one section per figure (its
    scenario, image, quantity/paper/measured table and verdicts) and the sensitivity table."""
    summary = data["summary"]
    lines = [
        f"# Reproduction of {PAPER}",
        "",
        f"Written by `mmac reproduce` (mmac {data['mmac_version']}) on {data['generated']}, in "
        f"{data['wall_time_s']:.1f} s. Every number below is measured in this run; `report.json` "
        "holds the same numbers.",
        "",
        f"**{summary['holding']} of the {summary['claims']} claims checked hold here.**",
        "",
    ]
    claim_rows = [
        {
            "figure": figure.title.split(" — ")[0],
            "claim": claim.statement,
            "holds": "yes" if claim.holds else "no",
        }
        for figure in figures
        for claim in figure.claims
    ]
    if claim_rows:
        lines += [markdown_table(claim_rows), ""]
    lines += _choices(settings)
    files = {name: entry.get("file") for name, entry in data["figures"].items()}
    for figure in figures:
        lines += _figure_section(figure, files.get(figure.name))
    if "sensitivity" in data:
        sensitivity = data["sensitivity"]
        lines += [
            "## Sensitivity: other gains and inputs",
            "",
            "Example 1: the parameter convergence time (final parameter error in brackets); the "
            "conclusion holds when second level enters the 2 % band sooner, or, if neither does "
            "within the run, ends with less than half of first level's error. Experiments 1 and 2: "
            "the RMS tracking error over the run; the conclusion holds when multiple models have "
            "the smaller error. Each row changes one thing from the defaults above.",
            "",
            markdown_table(sensitivity["rows"]),
            "",
            f"The conclusion holds in **{sensitivity['holds']} of {sensitivity['cases']}** cases.",
            "",
        ]
    return "\n".join(lines)
