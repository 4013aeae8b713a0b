"""The reproduction report: ``report.md`` for people, ``report.json`` for machines.

Both are written from the same :class:`~mmac.experiments.reporting.FigureReport` objects and
sensitivity table, so they always hold the same numbers: JSON at full precision, Markdown
rounded to four significant figures. Values that were not reached (a convergence time of a
method that never converged) are ``null`` in JSON and "not reached" in Markdown; the JSON has
no NaN.
"""

from __future__ import annotations

import json
from typing import Any, Dict, List, Optional, Sequence

from ..experiments._common import markdown_table
from ..experiments.calibration import VERDICTS, Calibration
from ..experiments.paper import FIRST, INPUT_FORMULAS, SECOND, PaperSettings
from ..experiments.reporting import ABOUT_RULE, FigureReport
from .report_robustness import robustness_markdown

__all__ = ["render_json", "render_markdown", "report_data"]

PAPER = 'K. S. Narendra, Y. Wang and W. Chen, "The Rationale for Second Level Adaptation"'


def _number(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def cell(value: Any, unit: str = "") -> str:
    """A measured value for a Markdown table: 4 significant figures, lists in brackets, None
    as "not reached"."""
    if value is None:
        return "not reached"
    if isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_number(v) for v in value) + "]"
    else:
        text = _number(value)
    return f"{text} {unit}".strip() if unit != "%" else f"{text} %"


def report_data(
    figures: Sequence[FigureReport],
    files: Dict[str, str],
    sensitivity: Optional[Dict[str, Any]],
    settings: PaperSettings,
    meta: Dict[str, Any],
    robustness: Optional[Dict[str, Any]] = None,
    calibrations: Sequence[Calibration] = (),
) -> Dict[str, Any]:
    """The report as plain data (what ``report.json`` holds).

    Parameters
    ----------
    figures : sequence of FigureReport
    files : dict
        Figure name -> file name of its image in the output folder.
    sensitivity : dict or None
        :func:`~mmac.experiments.sensitivity.sensitivity`'s result, if it ran.
    settings : PaperSettings
    meta : dict
        Version, date, wall time and the like.
    robustness : dict, optional
        :func:`~mmac.report_robustness.robustness_data`'s result, if the experiments ran (its
        figure's file is ``files["robustness"]``).
    calibrations : sequence of Calibration
        The calibrations that ran (each one's figure is ``files["calibration_<experiment>"]``);
        ``calibration.<experiment>`` in the report.
    """
    claims = [claim for figure in figures for claim in figure.claims]
    paper = [c for c in claims if c.kind == "paper"]
    ours = [c for c in claims if c.kind != "paper"]
    data: Dict[str, Any] = {
        "paper": PAPER,
        **meta,
        "settings": settings.to_dict(),
        "figures": {figure.name: {**figure.to_dict(), "file": files.get(figure.name)} for figure in figures},
        "summary": {
            "claims": len(paper),
            "holding": sum(c.holds for c in paper),
            "checks": len(ours),
            "checks_holding": sum(c.holds for c in ours),
        },
    }
    # The tally of verdicts counts the paper's claims the robustness section judges too.
    elsewhere = [o for o in (robustness or {}).get("observations", []) if "verdict" in o]
    verdicts = [c.verdict for c in paper] + [o["verdict"] for o in elsewhere]
    data["summary"]["verdicts"] = {v: verdicts.count(v) for v in VERDICTS}
    data["summary"]["claims_elsewhere"] = len(elsewhere)
    if calibrations:
        data["calibration"] = {
            cal.experiment.name: {**cal.to_dict(), "file": files.get(f"calibration_{cal.experiment.name}")}
            for cal in calibrations
        }
    if sensitivity is not None:
        data["sensitivity"] = dict(sensitivity)
    if robustness is not None:
        data["robustness"] = {**robustness, "file": files.get("robustness")}
    return data


def render_json(data: Dict[str, Any]) -> str:
    """``report.json``: the report data, indented; refuses NaN (a bug upstream, not data)."""
    return json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"


def _choices(settings: PaperSettings) -> List[str]:
    others = ", ".join(
        f"r = {formula}" for key, formula in INPUT_FORMULAS.items() if key != settings.reference_input
    )
    return [
        "## Choices the paper leaves open",
        "",
        "* **Reference input**: the paper gives none. This run: r(t) = "
        f"{settings.input_formula} for both methods (two sinusoids excite the two unknown "
        f"parameters of Example 1 and the three of Experiments 1 and 2); the sensitivity table also "
        f"uses {others}.",
        f"* **Gains**: the paper gives none. Example 1: gamma = alpha_gain = {settings.example1_gain:g} "
        "(the same first level gain for first level and for the adaptive models of second level). "
        f"Experiments 1 and 2: gamma = alpha_gain = {settings.varying_gain:g}. Both methods start "
        "from the same estimate, the centroid of the models.",
        "* **Models**: the paper gives neither Figure 1's three models nor Figures 4-7's four; ours "
        "are in each figure's paragraph below.",
        '* **Square wave of Experiment 2**: the paper says both "a period of 40 units" and "vary '
        f'discontinuously over intervals of 10 units". This run uses period {settings.square_period:g} s '
        "(default 40; `mmac reproduce --square-period 20` gives the other reading).",
        f"* **Integration**: RK4, dt = 1e-3 s, the {settings.backend} backend; bands: parameter 2 % of "
        f"|theta_p|, tracking 0.01. Timing claims: {ABOUT_RULE}.",
        "",
    ]


def _figure_section(figure: FigureReport, file: Optional[str]) -> List[str]:
    lines = [f"## {figure.title}", "", figure.scenario, ""]
    if file is not None:
        lines += [f"![{figure.title}]({file})", ""]
    rows = [
        {"quantity": q.name, "paper": q.paper, "measured": cell(q.measured, q.unit)}
        for q in figure.quantities
    ]
    lines += [markdown_table(rows), ""]
    for claim in figure.claims:
        verdict = "**Holds here.**" if claim.holds else "**Does not hold here.**"
        who = "*The paper*" if claim.kind == "paper" else "*Our check*"
        lines += [f"{who}: {claim.statement} {verdict} Measured: {claim.evidence}{_over_space(claim)}", ""]
    return lines


def _over_space(claim: Any) -> str:
    """The verdict over the open choices, for a figure's claim sentence."""
    if claim.verdict is None or claim.share is None:
        return ""
    return (
        f" Over the open choices: **{claim.verdict}** (in {100 * claim.share:.1f} % of "
        f"{claim.space_size} settings; see the calibration section)."
    )


def _setting_text(setting: Optional[Dict[str, float]]) -> str:
    if setting is None:
        return "none in the space"
    return ", ".join(f"{name} = {value:.3g}" for name, value in setting.items())


def calibration_markdown(entry: Dict[str, Any]) -> List[str]:
    """The calibration section of one experiment (``report.json``'s ``calibration.<name>``)."""
    space = [
        {
            "choice": c["name"],
            "what": c["description"],
            "default": _number(c["default"]),
            "space": "{" + ", ".join(_number(v) for v in c["values"]) + "}"
            if "values" in c
            else f"[{_number(c['low'])}, {_number(c['high'])}]" + (" (log)" if c["scale"] == "log" else ""),
            "why": c["why"],
        }
        for c in entry["space"]
    ]
    claims = [
        {
            "claim": c["statement"],
            "verdict": c["verdict"],
            "share of the space (of the runs that completed)": f"{100 * c['share']:.1f} % "
            f"({100 * c['share_of_completed']:.1f} %)",
            "what matters (eta^2)": ", ".join(
                f"{r['choice']} {r['eta_squared']:.2f}" for r in c["ranking"][:3]
            ),
            "where it holds (10-90 %)": "; ".join(
                f"{name} in [{_number(b['low'])}, {_number(b['high'])}]"
                for name, b in c["region"].items()
                if b is not None
            )
            or "nowhere",
        }
        for c in entry["claims"]
    ]
    together = entry["all_claims"]
    lines = [
        f"## Calibration — {entry['title']}",
        "",
        f"The paper does not give these settings. {entry['space_size']} settings drawn over the space "
        "below (row 0: our defaults) were each run with both methods; a claim's share is the fraction "
        "of them where it holds, its verdict *holds* needs our defaults and more than half of the "
        "space, *does not hold under any* means no setting searched. eta^2 is the share of the "
        "variance of the claim's measured quantity explained by one choice (8 quantile bins).",
        "",
        markdown_table(space),
        "",
        markdown_table(claims),
        "",
        f"A run diverged in {100 * entry['failed_share']:.1f} % of the settings (there no claim holds). "
        f"All {len(entry['claims'])} claims hold at once in {together['count']} of {together['space_size']} "
        f"settings ({100 * together['share']:.1f} %); the nearest to our defaults: "
        f"{_setting_text(together['reproducing'])}.",
        "",
    ]
    for c in entry["claims"]:
        if not c["holds_at_default"]:
            lines += [
                f"*{c['statement']}* Nearest setting where it holds: {_setting_text(c['reproducing'])}.",
                "",
            ]
    if entry.get("file"):
        lines += [f"![calibration of {entry['title']}]({entry['file']})", ""]
    return lines


def _method_cell(values: Dict[str, Any]) -> str:
    if values.get("failure"):
        return f"failed: {values['failure']}"
    if "convergence_time" in values:
        time = values["convergence_time"]
        return f"{cell(time, 's')} (final error {cell(values['final_parameter_error'])})"
    return cell(values["rms_tracking_error"])


def sensitivity_rows(sensitivity: Dict[str, Any]) -> List[Dict[str, str]]:
    """The sensitivity table's rows as Markdown cells."""
    return [
        {
            "experiment": row["experiment"],
            "changed": row["changed"],
            "measure": row["measure"],
            "first level / single model": _method_cell(row[FIRST]),
            "second level / multiple models": _method_cell(row[SECOND]),
            "conclusion holds": "yes" if row["conclusion_holds"] else "no",
        }
        for row in sensitivity["rows"]
    ]


def _summary_lines(data: Dict[str, Any]) -> List[str]:
    summary = data["summary"]
    lines = []
    if summary["claims"]:
        lines.append(
            f"**{summary['holding']} of the {summary['claims']} claims of the paper checked hold here**"
        )
    verdicts = summary.get("verdicts", {})
    if summary["claims"] and verdicts.get(VERDICTS[1], 0) + verdicts.get(VERDICTS[2], 0) > 0:
        tally = "; ".join(f"{verdicts.get(v, 0)} {v}" for v in VERDICTS)
        also = summary.get("claims_elsewhere", 0)
        counted = f" (with the robustness section's {also})" if also else ""
        lines.append(f"Over the space of choices the paper leaves open{counted}: {tally}.")
    if summary["checks"]:
        lines.append(
            f"{summary['checks_holding']} of our {summary['checks']} own checks and observations hold."
        )
    if "sensitivity" in data:
        s = data["sensitivity"]
        lines.append(f"The comparisons' conclusions hold in {s['holds']} of {s['cases']} sensitivity cases.")
    if "robustness" in data:
        judged = [o for o in data["robustness"]["observations"] if o["holds"] is not None]
        lines.append(
            f"Robustness: {sum(o['holds'] for o in judged)} of {len(judged)} checked statements hold."
        )
    return [" ".join(lines), ""] if lines else []


def render_markdown(data: Dict[str, Any], figures: Sequence[FigureReport], settings: PaperSettings) -> str:
    """``report.md``: a summary of the claims, the choices made, one section per figure (its
    scenario, image, quantity/paper/measured table and verdicts) and the sensitivity table."""
    lines = [
        f"# Reproduction of {PAPER}",
        "",
        f"Written by `mmac reproduce` (mmac {data['mmac_version']}) on {data['generated']}, in "
        f"{data['wall_time_s']:.1f} s. Every number below is measured in this run; `report.json` "
        "holds the same numbers at full precision.",
        "",
        *_summary_lines(data),
    ]
    claim_rows = [
        {
            "figure": figure.title.split(" — ")[0],
            "claim": claim.statement,
            "whose": "paper" if claim.kind == "paper" else "ours",
            "holds": "yes" if claim.holds else "no",
            "over the open choices": claim.verdict or "",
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
    for entry in data.get("calibration", {}).values():
        lines += calibration_markdown(entry)
    if "sensitivity" in data:
        sensitivity = data["sensitivity"]
        lines += [
            "## Sensitivity: other gains and inputs",
            "",
            "Each row changes one thing from the defaults above. Example 1: the conclusion holds when "
            "second level enters the 2 % band sooner, or, if neither does within the run, ends with "
            "less than half of first level's parameter error. Experiments 1 and 2: the conclusion holds "
            "when multiple models have the smaller RMS tracking error over the run.",
            "",
            markdown_table(sensitivity_rows(sensitivity)),
            "",
            f"The conclusion holds in **{sensitivity['holds']} of {sensitivity['cases']}** cases.",
            "",
        ]
    if "robustness" in data:
        lines += robustness_markdown(data["robustness"], data["robustness"].get("file"))
    return "\n".join(lines)
