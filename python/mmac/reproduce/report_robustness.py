"""The robustness section of the reproduction report (issue 5's four experiments).

:func:`robustness_data` turns :func:`~mmac.experiments.robustness.run_robustness_experiments`'s
result into plain JSON-ready data (the runs are dropped) with measured observations;
:func:`robustness_markdown` renders that data as the report's section.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional

from ..experiments._common import markdown_table
from ..experiments.calibration import verdict

__all__ = ["ZERO_MEAN_LEVEL", "robustness_data", "robustness_markdown"]

#: The weight error noise causes counts as zero-mean when no noise level rejects a zero mean at
#: this significance (Bonferroni-corrected over the levels); one sample per seed.
ZERO_MEAN_LEVEL = 0.05


def _g(value: Optional[float], unit: str = "") -> str:
    if value is None:
        return "not reached"
    return f"{value:.3g}{(' ' + unit) if unit else ''}"


def _row(rows: List[Dict[str, Any]], **match: Any) -> Dict[str, Any]:
    return next(r for r in rows if all(r.get(k) == v for k, v in match.items()))


def _without_runs(part: Dict[str, Any]) -> Dict[str, Any]:
    return {key: value for key, value in part.items() if key not in ("runs", "free_runs")}


def _interval(test: Dict[str, Any], level: float) -> str:
    """The bootstrap 95 % intervals of the mean weight error, for the evidence."""
    bounds = ", ".join(f"[{lo:.2g}, {hi:.2g}]" for lo, hi in zip(test["ci_low"], test["ci_high"]))
    return f"the 95 % intervals of the mean of each weight at std {level:g}: {bounds}."


def _weak_evidence(tests: Dict[float, Dict[str, Any]]) -> str:
    """A remark on levels that reject a zero mean before the correction for several levels."""
    weak = [level for level, t in tests.items() if t["p_value"] <= ZERO_MEAN_LEVEL]
    if not weak:
        return ""
    return (
        f" Uncorrected, std {', '.join(f'{level:g}' for level in weak)} has p <= {ZERO_MEAN_LEVEL:g}: "
        "weak evidence of a small bias at the strongest noise."
    )


def _noise_observations(noise: Dict[str, Any]) -> List[Dict[str, Any]]:
    rows = noise["rows"]
    noisy = [level for level in noise["levels"] if level > 0]
    top = max(noisy)
    second = "second level, fixed models"
    tests = {}
    for level in noisy:
        row = _row(rows, method=second, noise_std=level)
        if "alpha_test" in row:  # absent when too few runs finished
            tests[level] = row["alpha_test"]
    fast = next(
        r["method"] for r in rows if r["method"].startswith("first level") and "(gamma 1)" not in r["method"]
    )
    first_top, second_top = _row(rows, method=fast, noise_std=top), _row(rows, method=second, noise_std=top)
    if not (tests and first_top.get("noise_rms") and second_top.get("noise_rms")):
        return [
            {
                "kind": "ours",
                "statement": "Measurement noise: too many runs failed to judge.",
                "holds": None,
                "evidence": "see the table.",
            }
        ]
    return [
        {
            "kind": "paper",
            "statement": "Noise enters only e_N, so the weight error it causes is zero-mean.",
            "holds": all(t["p_value"] > ZERO_MEAN_LEVEL / len(tests) for t in tests.values()),
            "evidence": "second level with fixed models; one sample per seed, the mean of alpha - "
            f"alpha_clean over the last {noise['window']:g} s; a sign-flip test of a zero mean over the "
            f"{noise['seeds']} seeds gives p = "
            + ", ".join(f"{t['p_value']:.2g} at std {level:g}" for level, t in tests.items())
            + f" (zero-mean unless p <= {ZERO_MEAN_LEVEL:g} / {len(tests)} at some level); "
            + _interval(tests[top] if top in tests else next(iter(tests.values())), top)
            + _weak_evidence(tests)
            + " First level's estimate error, by the same test: p = "
            + _g(first_top.get("theta_hat_test", {}).get("p_value"))
            + " at the same level.",
        },
        {
            "kind": "ours",
            "statement": "Noise biases the first level estimate more than second level's, relative to the "
            "fluctuation it causes.",
            "holds": first_top["noise_bias"] / first_top["noise_rms"]
            > second_top["noise_bias"] / second_top["noise_rms"],
            "evidence": f"at std {top:g}, bias / RMS of theta_hat - theta_hat_clean: {fast} "
            f"{_g(first_top['noise_bias'])} / {_g(first_top['noise_rms'])}, second level (fixed) "
            f"{_g(second_top['noise_bias'])} / {_g(second_top['noise_rms'])}; second level's RMS "
            "parameter error "
            f"grows to {_g(second_top['parameter_error_median'])}, about in proportion to the noise.",
        },
    ]


def _disturbance_observations(disturbance: Dict[str, Any]) -> List[Dict[str, Any]]:
    rows = disturbance["rows"]
    lines = []
    for plain, leaky in (
        ("first level", "first level + sigma"),
        ("second level, adaptive models", "second level, adaptive + sigma"),
    ):
        a, b = _row(rows, method=plain), _row(rows, method=leaky)
        if not (a["success"] and b["success"]):
            continue
        lines.append(
            {
                "kind": "ours",
                "statement": f"sigma-modification on {plain}: how far the pulse moves the estimate and "
                f"how fast it comes back.",
                "holds": None,
                "evidence": f"peak deviation {_g(a['peak_deviation'])} without, {_g(b['peak_deviation'])} "
                "with; "
                f"recovery {_g(a['recovery_time'], 's')} without, {_g(b['recovery_time'], 's')} with; "
                "parameter error "
                f"before the pulse {_g(a['error_before'])} without, {_g(b['error_before'])} with (leakage "
                "pulls "
                "towards the initial estimate).",
            }
        )
    return lines


def _lag_observations(lag: Dict[str, Any]) -> List[Dict[str, Any]]:
    ordered = sorted(lag["rows"], key=lambda r: -(r["largest_tolerated"] or 0.0))
    odd = [r["method"] for r in lag["rows"] if not r["monotone"]]
    return [
        {
            "kind": "ours",
            "statement": "Largest first-order actuator lag each method tolerates on Example 1.",
            "holds": None,
            "evidence": "; ".join(f"{r['method']} {_g(r['largest_tolerated'], 's')}" for r in ordered)
            + (
                f". Not monotone on the grid (a smaller lag fails): {', '.join(odd)}; its first grid "
                "failure is "
                + ", ".join(_g(r["first_grid_failure"], "s") for r in lag["rows"] if not r["monotone"])
                if odd
                else ". Every method's grid agrees with its bisection."
            ),
        }
    ]


def _switching_observations(switching: Dict[str, Any]) -> List[Dict[str, Any]]:
    out = []
    for plant in dict.fromkeys(r["plant"] for r in switching["rows"]):
        rows = [r for r in switching["rows"] if r["plant"] == plant and r["success"]]
        methods = {r["method"] for r in rows}
        if not {"second level, fixed models", "switching and tuning"} <= methods:
            continue  # a run failed: the table says which
        second = _row(rows, method="second level, fixed models")
        tuning = _row(rows, method="switching and tuning")
        out.append(
            {
                "kind": "ours",
                "statement": f"{plant}: second level (fixed models) estimates the plant better than "
                f"switching and tuning.",
                "holds": second["parameter_rms_last_half"] < tuning["parameter_rms_last_half"],
                "evidence": "RMS parameter error over the last half "
                f"{_g(second['parameter_rms_last_half'])} vs "
                f"{_g(tuning['parameter_rms_last_half'])}; RMS tracking error "
                f"{_g(second['tracking_rms_last_half'])} vs "
                f"{_g(tuning['tracking_rms_last_half'])}; switches {tuning['switches']}.",
            }
        )
    return out


def robustness_data(data: Dict[str, Any]) -> Dict[str, Any]:
    """The four experiments without their runs, and the observations with their numbers."""
    out: Dict[str, Any] = {name: _without_runs(part) for name, part in data.items()}
    out["observations"] = [
        *_noise_observations(data["noise"]),
        *_disturbance_observations(data["disturbance"]),
        *_lag_observations(data["lag"]),
        *_switching_observations(data["switching"]),
    ]
    for item in out["observations"]:
        # The paper's claims here are judged under our set-up alone (no space of open choices).
        if item["kind"] == "paper" and item["holds"] is not None:
            item.update(verdict=verdict(item["holds"], float(item["holds"])), space_size=1)
    return out


def _cells(row: Dict[str, Any], columns: Dict[str, str]) -> Dict[str, str]:
    cells = {}
    for key, title in columns.items():
        value = row.get(key)
        cells[title] = (
            value
            if isinstance(value, str)
            else ("n/a" if value is None else _g(value) if isinstance(value, float) else str(value))
        )
    return cells


def robustness_markdown(data: Dict[str, Any], file: Optional[str]) -> List[str]:
    """The report's robustness section from :func:`robustness_data`'s result."""
    noise, disturbance, lag, switching = (data[k] for k in ("noise", "disturbance", "lag", "switching"))
    lines = ["## Robustness: noise, disturbances, unmodeled dynamics, switching and tuning", ""]
    if file is not None:
        lines += [f"![Robustness experiments]({file})", ""]
    lines += [
        "Example 1 throughout (r = 10 sin t + 5 sin 3t, RK4, dt = 1e-3 s; initial estimates at the models' "
        "centroid); panel (d) and the last rows of the switching table use the time-varying third order "
        "plant. "
        "`mmac.experiments.robustness` holds every setting.",
        "",
        f"**1. Measurement noise** on both states, {noise['seeds']} seeds per level, {noise['t_final']:g} "
        "s runs, "
        f"statistics over the last {noise['window']:g} s: median and quartiles over the seeds; noise bias "
        "and RMS = "
        "|mean| and RMS of theta_hat - theta_hat of the noise-free run, over the window and all seeds "
        "(the same "
        "for the weights alpha, largest component).",
        "",
        markdown_table(
            [
                _cells(
                    r,
                    {
                        "method": "method",
                        "noise_std": "noise std",
                        "parameter_error_median": "RMS |theta error|, median",
                        "parameter_error_q25": "q25",
                        "parameter_error_q75": "q75",
                        "tracking_error_median": "RMS |e_c|, median",
                        "noise_bias": "noise bias",
                        "noise_rms": "noise RMS",
                        "alpha_bias": "alpha: noise bias",
                        "alpha_rms": "alpha: noise RMS",
                    },
                )
                for r in noise["rows"]
            ]
        ),
        "",
        f"**2. Input disturbance** {disturbance['amplitude']:g} on [{disturbance['start']:g}, "
        f"{disturbance['end']:g}) s; "
        f"gamma = {disturbance['gamma']:g}, sigma = {disturbance['sigma']:g}. Deviation = |theta_hat - "
        "theta_hat of the "
        "same run without the pulse|; recovery = time after the pulse until the deviation stays below 10 "
        "% of its peak.",
        "",
        markdown_table(
            [
                _cells(
                    r,
                    {
                        "method": "method",
                        "peak_deviation": "peak deviation",
                        "deviation_at_pulse_end": "at pulse end",
                        "final_deviation": "at the end",
                        "recovery_time": "recovery (s)",
                        "error_before": "|theta error| before",
                        "final_error": "|theta error| at the end",
                    },
                )
                for r in disturbance["rows"]
            ]
        ),
        "",
        f"**3. Unmodeled actuator** tau du_a/dt = u - u_a: bisection over tau in [0, {lag['tau_max']:g}] s "
        f"({lag['iterations']} halvings) and a {lag['grid']}-point grid check; tolerated = the "
        f"{lag['t_final']:g} s run "
        f"completes and max |e_c| <= max |x_m| over its last {lag['window']:g} s.",
        "",
        markdown_table(
            [
                _cells(
                    r,
                    {
                        "method": "method",
                        "largest_tolerated": "largest tolerated tau (s)",
                        "smallest_failing": "smallest failing (s)",
                        "first_grid_failure": "first grid failure (s)",
                        "monotone": "monotone on the grid",
                    },
                )
                for r in lag["rows"]
            ]
        ),
        "",
        "**4. Switching and tuning** (J_i = c1 |e_i|^2 + c2 int exp(-lambda (t - s)) |e_i|^2 ds with "
        + ", ".join(f"{k} = {v:g}" for k, v in switching["switching_options"].items())
        + "; tuning the active model) vs second level; time-varying plants with gain "
        f"{switching['varying_gain']:g}.",
        "",
        markdown_table(
            [
                _cells(
                    r,
                    {
                        "plant": "plant",
                        "method": "method",
                        "parameter_rms": "RMS |theta error|",
                        "parameter_rms_last_half": "RMS |theta error|, last half",
                        "tracking_rms": "RMS |e_c|",
                        "tracking_rms_last_half": "RMS |e_c|, last half",
                        "parameter_convergence_time": "2 % band from (s)",
                        "switches": "switches",
                    },
                )
                for r in switching["rows"]
            ]
        ),
        "",
    ]
    for item in data["observations"]:
        who = (
            "*The paper*"
            if item["kind"] == "paper"
            else "*Our check*"
            if item["holds"] is not None
            else "*Measured*"
        )
        verdict = (
            ""
            if item["holds"] is None
            else (" **Holds here.**" if item["holds"] else " **Does not hold here.**")
        )
        lines += [f"{who}: {item['statement']}{verdict} {item['evidence']}", ""]
    return lines
