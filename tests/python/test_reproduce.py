"""``mmac reproduce``: the files it writes, the paper's claims it measures, its error messages.

The claims are asserted as orderings with margins taken from the measured values (defaults:
RK4, dt = 1e-3, r = 10 sin t + 5 sin 3t; Example 1 gamma = alpha_gain = 1, Experiments 1 and
2 gamma = alpha_gain = 200, square period 40 s):

=====================================================  ==========  =====================
quantity                                               measured    asserted
=====================================================  ==========  =====================
Fig. 1: max |alpha-hat - alpha*| over three instants   < 1e-12     < 1e-9
Fig. 2: second level parameter convergence             20.5 s      < 25 s
Fig. 2: first level                                    never       never
Fig. 2: share of the error first level removes         7.5 %       < 20 %
Fig. 2: "about 16 s" (within 25 %)                     20.5 s      does not hold
Fig. 3: "about 3 s" (10 % of peak / 0.01 band)         4.35/13.7   does not hold
Fig. 3: RMS |e_c| second / first level                 0.10        < 0.2
Fig. 3: |e_c| within 10 % of its peak, second level    4.35 s      < 6 s
Fig. 5: RMS |e_c| single / multiple (run, last half)   1.84, 1.69  > 1.5, > 1.4
Fig. 6: the same for Experiment 2                      1.85, 1.87  > 1.5, > 1.5
Fig. 7: jumps recovered within 10 %, multiple/single   5/5, 0/5    all, none
Fig. 7: error just before a jump, multiple / single    1e-8, 0.77  < 1e-4, > 0.3
=====================================================  ==========  =====================
"""

from __future__ import annotations

import json
import pathlib
import re
import subprocess
import sys
from typing import Any, Dict

import numpy as np
import pytest

import mmac
from mmac import cli
from mmac.experiments import calibration, fixed_adaptive, paper, reporting, sensitivity
from mmac.experiments._common import markdown_table
from mmac.plotting import FIRST_LEVEL_COLOR, SECOND_LEVEL_COLOR
from mmac.plotting import paper as paper_plots
from mmac.reproduce import STEPS, reproduce

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def full(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """The whole reproduction, once, into a temporary folder."""
    out = tmp_path_factory.mktemp("reproduce")
    return reproduce(out, progress=None)


@pytest.fixture(scope="module")
def report(full: Any) -> Dict[str, Any]:
    return json.loads((full.out / "report.json").read_text(encoding="utf-8"))


def quantity(report: Dict[str, Any], figure: str, name: str) -> Any:
    """The measured value of the quantity called ``name`` in ``figure`` of report.json."""
    matches = [q["measured"] for q in report["figures"][figure]["quantities"] if q["quantity"] == name]
    assert len(matches) == 1, (figure, name)
    return matches[0]


def test_writes_every_figure_and_both_reports(full: Any) -> None:
    names = sorted(p.name for p in full.out.iterdir())
    calibrations = [
        f"calibration_{name}.png"
        for name in ("example1", "experiment1", "experiment2", "jumps", "fixed_adaptive")
    ]
    extras = ["robustness.png", "fixed_adaptive.png", *calibrations, "report.json", "report.md"]
    expected = [f"figure{k}.png" for k in range(1, 8)] + extras
    assert names == sorted(expected)
    assert (full.out / "robustness.png").read_bytes().startswith(PNG_SIGNATURE)
    for name in calibrations:
        assert (full.out / name).read_bytes().startswith(PNG_SIGNATURE)
    for k in range(1, 8):
        data = (full.out / f"figure{k}.png").read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 20_000
    assert sorted(full.files) == sorted(full.out / n for n in names)


def test_report_json_holds_every_figure_with_its_file_settings_and_sensitivity(
    report: Dict[str, Any],
) -> None:
    assert list(report["figures"]) == [*(f"figure{k}" for k in range(1, 8)), "fixed_adaptive"]
    for name, entry in report["figures"].items():
        assert entry["file"] == f"{name}.png"
        assert entry["scenario"] and entry["quantities"] and entry["claims"]
        for claim in entry["claims"]:
            assert isinstance(claim["holds"], bool) and claim["evidence"]
    assert report["settings"]["square_period"] == 40.0
    assert report["steps"] == list(STEPS)
    assert report["mmac_version"] == mmac.__version__
    claims = [c for e in report["figures"].values() for c in e["claims"]]
    assert report["summary"]["claims"] == sum(c["kind"] == "paper" for c in claims)
    assert report["summary"]["checks"] == sum(c["kind"] == "ours" for c in claims) == 3
    assert report["sensitivity"]["cases"] == len(report["sensitivity"]["rows"]) >= 15
    robustness = report["robustness"]
    assert robustness["file"] == "robustness.png"
    assert set(robustness) >= {"noise", "disturbance", "lag", "switching", "observations"}
    assert robustness["noise"]["seeds"] >= 20
    for item in robustness["observations"]:
        assert item["holds"] in (True, False, None) and item["evidence"]


def test_report_md_has_the_robustness_section(full: Any) -> None:
    text = (full.out / "report.md").read_text(encoding="utf-8")
    section = text[text.index("## Robustness") :]
    assert "![Robustness experiments](robustness.png)" in section
    for heading in ("Measurement noise", "Input disturbance", "Unmodeled actuator", "Switching and tuning"):
        assert heading in section
    assert "Robustness:" in text.split("## ")[0]  # the summary counts its checks


def test_report_json_has_no_nan(full: Any) -> None:
    def refuse(constant: str) -> None:
        raise AssertionError(f"report.json holds {constant}")

    json.loads((full.out / "report.json").read_text(encoding="utf-8"), parse_constant=refuse)


def test_report_md_shows_every_figure_and_the_measured_numbers(full: Any, report: Dict[str, Any]) -> None:
    text = (full.out / "report.md").read_text(encoding="utf-8")
    for name, entry in report["figures"].items():
        assert f"]({name}.png)" in text
        assert entry["title"] in text
        for q in entry["quantities"]:
            if isinstance(q["measured"], float):
                assert f"{q['measured']:.4g}" in text, q
    assert "Sensitivity" in text and "Choices the paper leaves open" in text
    # Tables keep their columns: a pipe inside a cell is escaped.
    assert "RMS \\|e_c\\|" in text


def test_figure1_algebraic_estimate_is_alpha_star(report: Dict[str, Any]) -> None:
    alpha_star = mmac.placement.barycentric(paper.ALGEBRAIC_MODELS, paper.ALGEBRAIC_THETA_P)
    np.testing.assert_allclose(
        quantity(report, "figure1", "alpha* (barycentric coordinates of theta_p)"), alpha_star
    )
    for instant in (0.5, 1, 1.5):
        estimate = quantity(report, "figure1", f"alpha estimated at {instant:g} s")
        np.testing.assert_allclose(estimate, alpha_star, atol=1e-9)


def test_figure2_the_adaptive_models_have_barely_moved_when_second_level_converges(
    report: Dict[str, Any], full: Any
) -> None:
    progress = quantity(
        report,
        "figure2",
        "share of the way to theta_p the three adaptive models have come when second level converges",
    )
    assert len(progress) == 3 and all(0.0 < p < 0.05 for p in progress)
    # The figure draws them: three more lines per component panel than before.
    (figure,) = [f for f in full.figures if f.name == "figure2"]
    second = figure.data["pair"]["second level"]
    assert second.theta_models is not None and second.theta_models.shape[1:] == (3, 2)


def test_figure2_second_level_converges_and_first_level_barely_starts(report: Dict[str, Any]) -> None:
    second = quantity(report, "figure2", "parameter convergence time, second level")
    assert second is not None and second < 25.0
    assert quantity(report, "figure2", "parameter convergence time, first level") is None
    removed = quantity(report, "figure2", "share of the initial parameter error removed by 30 s, first level")
    assert 0.0 < removed < 20.0  # percent


def test_figure3_second_level_tracks_better_and_settles_within_seconds(report: Dict[str, Any]) -> None:
    second = quantity(report, "figure3", "RMS |e_c| over the run, second level")
    first = quantity(report, "figure3", "RMS |e_c| over the run, first level")
    assert second < 0.2 * first
    settle = quantity(report, "figure3", "|e_c| <= 10 % of its peak from, second level")
    assert settle is not None and settle < 6.0


@pytest.mark.parametrize(
    ("figure", "run_margin", "half_margin"), [("figure5", 1.5, 1.4), ("figure6", 1.5, 1.5)]
)
def test_multiple_models_have_the_smaller_rms_tracking_error(
    report: Dict[str, Any], figure: str, run_margin: float, half_margin: float
) -> None:
    def rms(label: str, method: str) -> float:
        return float(quantity(report, figure, f"RMS |e_c| over {label}, {method}"))

    assert rms("the run", "single model") > run_margin * rms("the run", "multiple models")
    assert rms("the last half", "single model") > half_margin * rms("the last half", "multiple models")


def test_figure7_multiple_models_recover_from_every_jump_and_a_single_model_from_none(
    report: Dict[str, Any],
) -> None:
    def get(name: str, method: str) -> Any:
        return quantity(report, "figure7", f"{name}, {method}")

    recovered = "jumps recovered from (within 10 % of the jump) before the next"
    assert quantity(report, "figure7", "jumps followed by a whole interval") == 5
    assert get(recovered, "multiple models") == 5
    assert get(recovered, "single model") == 0
    assert get("median time to within 10 % of the jump", "single model") is None
    assert get("median |theta-hat - theta_p| just before each jump", "multiple models") < 1e-4
    assert get("median |theta-hat - theta_p| just before each jump", "single model") > 0.3


def test_qualitative_claims_hold_and_timing_claims_follow_the_rule(report: Dict[str, Any]) -> None:
    claims = {c["statement"]: c for e in report["figures"].values() for c in e["claims"]}
    timing = {
        "Second level adaptation converges in about 16 s.": 16.0,
        "The tracking error of second level adaptation converges in about 3 s.": 3.0,
    }
    orders = paper.Statements.ORDERS_OF_MAGNITUDE
    for statement, claim in claims.items():
        if statement not in timing and statement not in (orders, fixed_adaptive.VARYING_BETTER):
            assert claim["holds"], statement
    # The rates differ by one order of magnitude and more, not by two.
    ratio = quantity(report, "figure2", "ratio of the average convergence rates, second / first level")
    assert 10.0 < ratio < paper.ORDERS and not claims[orders]["holds"]
    # 20.5 s is 28 % over 16 s; 4.35 s (10 % of peak) and 13.7 s (0.01 band) are far from 3 s.
    assert not claims["Second level adaptation converges in about 16 s."]["holds"]
    assert not claims["The tracking error of second level adaptation converges in about 3 s."]["holds"]
    second = quantity(report, "figure2", "parameter convergence time, second level")
    assert reporting.about(second, 16.0) is False and 16.0 * 1.25 < second < 25.0
    # And the collapse of adaptive models does not happen at our gains (see the calibration).
    assert not claims[fixed_adaptive.VARYING_BETTER]["holds"] and claims[fixed_adaptive.SMOOTHER]["holds"]
    assert report["summary"]["holding"] == report["summary"]["claims"] - len(timing) - 2
    assert report["summary"]["checks_holding"] == report["summary"]["checks"]
    assert all(row["conclusion_holds"] is True for row in report["sensitivity"]["rows"])


def test_the_other_square_period_is_one_flag_away(tmp_path: pathlib.Path) -> None:
    code = cli.main(
        [
            "reproduce",
            "--out",
            str(tmp_path),
            "--only",
            "figure6",
            "figure7",
            "--square-period",
            "20",
            "--quiet",
        ]
    )
    assert code == 0
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["settings"]["square_period"] == 20.0
    assert data["figures"]["figure7"]["parameters"]["square_period"] == 20.0
    # Jumps every 10 s over 125 s: 11 whole intervals after the first, all recovered from.
    assert quantity(data, "figure7", "jumps followed by a whole interval") == 11
    recovered = "jumps recovered from (within 10 % of the jump) before the next"
    assert quantity(data, "figure7", f"{recovered}, multiple models") == 11
    assert quantity(data, "figure7", f"{recovered}, single model") == 0
    assert all(c["holds"] for e in data["figures"].values() for c in e["claims"])


def test_only_runs_a_subset_in_the_chosen_format(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert (
        cli.main(["reproduce", "--out", str(tmp_path), "--only", "figure4", "figure1", "--format", "svg"])
        == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "figure1.svg",
        "figure4.svg",
        "report.json",
        "report.md",
    ]
    assert (tmp_path / "figure1.svg").read_text().lstrip().startswith("<?xml")
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["steps"] == ["figure1", "figure4"] and "sensitivity" not in data
    captured = capsys.readouterr()
    assert "[1/3] Figure 1" in captured.err and "[3/3] writing the figures" in captured.err
    assert "wrote 4 files" in captured.out
    assert "robustness checks" not in captured.out


def test_cli_counts_the_robustness_checks(tmp_path: Any, capsys: Any) -> None:
    assert cli.main(["reproduce", "--only", "robustness", "--out", str(tmp_path), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"in [0-9.]+ s; \d+ of \d+ robustness checks hold \(see ", out), out


def run_cli(*args: str) -> subprocess.CompletedProcess:  # type: ignore[type-arg]
    return subprocess.run(
        [sys.executable, "-m", "mmac", "reproduce", *args], capture_output=True, text=True, check=False
    )


def test_help_lists_the_options() -> None:
    done = run_cli("--help")
    assert done.returncode == 0
    for option in ("--out", "--only", "--format", "--square-period"):
        assert option in done.stdout


def test_a_bad_only_name_is_a_usage_error_without_a_traceback() -> None:
    done = run_cli("--only", "figure9")
    assert done.returncode == 2
    assert "invalid choice: 'figure9'" in done.stderr and "figure7" in done.stderr
    assert "Traceback" not in done.stderr


def test_an_unwritable_out_folder_is_a_clear_error_without_a_traceback(tmp_path: pathlib.Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    done = run_cli("--out", str(blocker / "results"), "--only", "figure4")
    assert done.returncode == 1
    assert "cannot write to" in done.stderr and str(blocker / "results") in done.stderr
    assert "Traceback" not in done.stderr


def test_a_bad_square_period_is_a_usage_error() -> None:
    done = run_cli("--square-period", "-1")
    assert done.returncode == 2 and "positive number of seconds" in done.stderr


@pytest.mark.parametrize("period", ["1e-9", "0.5", "300", "1e9"])
def test_a_square_period_the_run_cannot_hold_is_refused_without_a_traceback(
    tmp_path: pathlib.Path, period: str
) -> None:
    done = run_cli("--out", str(tmp_path), "--only", "figure7", "--square-period", period)
    assert done.returncode == 1, done.stderr
    assert "settings.square_period: expected a period between 1 s and the run length" in done.stderr
    assert "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_python_api_names_the_bad_field(tmp_path: pathlib.Path) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        reproduce(tmp_path, only=["figure0"], progress=None)
    assert info.value.field == "only" and "figure0" in str(info.value)
    with pytest.raises(mmac.ConfigurationError) as info:
        reproduce(tmp_path, format="jpg", progress=None)
    assert info.value.field == "format"
    (tmp_path / "file").write_text("")
    with pytest.raises(mmac.ConfigurationError) as info:
        reproduce(tmp_path / "file" / "out", only=["figure4"], progress=None)
    assert info.value.field == "out"


def test_settle_time_is_the_first_time_from_which_the_values_stay_below() -> None:
    t = np.arange(6.0)
    assert reporting.settle_time(t, np.array([5.0, 3.0, 0.5, 2.0, 0.1, 0.1]), 1.0) == 4.0
    assert reporting.settle_time(t, np.full(6, 0.5), 1.0) == 0.0
    assert reporting.settle_time(t, np.array([0.0, 0, 0, 0, 0, 2.0]), 1.0) is None
    assert reporting.settle_time(t, np.array([0.0, 0, np.nan, 0, 0, 0]), 1.0) == 3.0
    # A dip at the very end is not settling when the band must hold for a while.
    assert reporting.settle_time(t, np.array([5.0, 5, 5, 5, 5, 0.1]), 1.0, min_hold=1.0) is None
    assert reporting.settle_time(t, np.array([5.0, 5, 5, 5, 0.1, 0.1]), 1.0, min_hold=1.0) == 4.0


def test_about_is_within_a_quarter_of_the_papers_value() -> None:
    assert reporting.about(16.0, 16.0) and reporting.about(20.0, 16.0) and reporting.about(12.0, 16.0)
    assert not reporting.about(20.5, 16.0) and not reporting.about(11.9, 16.0)
    assert not reporting.about(None, 16.0)


def test_the_hull_check_finds_points_outside() -> None:
    models = paper.varying_models()
    inside = paper._in_simplex(
        models, np.array([[3.0, 4.0, 3.0], [2.0, 3.0, 3.0], [0.5, 4.0, 3.0], [3, 4, 9.0]])
    )
    assert inside.tolist() == [True, True, False, False]


def test_the_hull_section_of_the_varying_models_is_their_triangle_at_theta3_3() -> None:
    # The corner simplex {x >= (1, 2, 2.5), (x1-1)/12 + (x2-2)/12 + (x3-2.5)/6 <= 1} at x3 = 3.
    section = paper_plots._hull_section(paper.varying_models(), 2, 3.0)
    corners = {tuple(np.round(p, 9)) for p in section[:-1]}
    assert corners == {(1.0, 2.0), (12.0, 2.0), (1.0, 13.0)}
    np.testing.assert_array_equal(section[0], section[-1])
    # A vertex on the cutting plane is one corner of the section, not several.
    on_plane = np.array([[0.0, 0.0, 1.0], [4.0, 0.0, 0.0], [0.0, 4.0, 0.0], [0.0, 0.0, -1.0]])
    assert len(paper_plots._hull_section(on_plane, 2, 0.0)) == 4  # a triangle, closed
    assert paper_plots._hull_section(on_plane, 2, 5.0) is None


def test_example1_sensitivity_rule() -> None:
    def cell(time: Any, final: float, failure: Any = None) -> Dict[str, Any]:
        return {"convergence_time": time, "final_parameter_error": final, "failure": failure}

    rule = sensitivity.example1_conclusion_holds
    assert rule(cell(None, 4.0), cell(20.0, 0.01))
    assert not rule(cell(10.0, 0.0), cell(20.0, 0.01))
    assert rule(cell(None, 4.0), cell(None, 1.9))  # neither converges: less than half the error
    assert not rule(cell(None, 4.0), cell(None, 2.1))
    assert not rule(cell(None, 4.0), cell(None, 0.1, failure="diverged"))


def test_the_methods_keep_their_colours_in_the_figures(full: Any) -> None:
    def line_colours(figure: Any) -> set:
        from matplotlib.colors import to_hex

        return {to_hex(line.get_color()) for ax in figure.axes for line in ax.get_lines()}

    for figure in full.figures:
        if "pair" in figure.data:
            colours = line_colours(paper_plots.draw_paper_figure(figure))
            assert FIRST_LEVEL_COLOR.lower() in colours and SECOND_LEVEL_COLOR.lower() in colours, figure.name


def test_settings_are_validated_with_the_field_named() -> None:
    for changes, field in (
        ({"varying_gain": 0.0}, "settings.varying_gain"),
        ({"square_period": 200.0}, "settings.square_period"),
        ({"reference_input": "white noise"}, "settings.reference_input"),
        ({"backend": "julia"}, "settings.backend"),
    ):
        with pytest.raises(mmac.ConfigurationError) as info:
            paper.PaperSettings(**changes)
        assert info.value.field == field


def test_markdown_table_escapes_pipes() -> None:
    table = markdown_table([{"a|b": "|x|", "c": 1}])
    assert table.splitlines() == ["| a\\|b | c |", "|---|---|", "| \\|x\\| | 1 |"]


def test_report_json_gives_every_paper_claim_a_three_way_verdict(report: Dict[str, Any]) -> None:
    claims = [c for f in report["figures"].values() for c in f["claims"] if c["kind"] == "paper"]
    assert all(c["verdict"] in calibration.VERDICTS for c in claims)
    tally = report["summary"]["verdicts"]
    assert report["summary"]["claims"] == len(claims)
    assert sum(tally.values()) == len(claims) + report["summary"]["claims_elsewhere"]
    calibrated = {
        c["statement"]: c
        for c in report["figures"]["figure2"]["claims"] + report["figures"]["figure3"]["claims"]
    }
    space = report["calibration"]["example1"]
    assert space["space_size"] == 4096 and space["file"] == "calibration_example1.png"
    for entry in space["claims"]:
        claim = calibrated[entry["statement"]]
        assert claim["share"] == entry["share"] and claim["space_size"] == 4096
        assert claim["verdict"] == calibration.verdict(claim["holds"], claim["share"])
    # The collapse of adaptive models holds only with large gains of the adaptive models.
    (smoother, collapse) = report["calibration"]["fixed_adaptive"]["claims"]
    assert smoother["verdict"] == calibration.HOLDS
    assert collapse["verdict"] == calibration.HOLDS_SOMEWHERE and collapse["ranking"][0]["choice"] == "gamma"
    assert collapse["region"]["gamma"]["low"] > 5.0
    # The two convergence times and the two orders of magnitude fail at our defaults but hold

    # somewhere in the space.
    failing = [c for c in calibrated.values() if "about" in c["statement"] or "orders" in c["statement"]]
    assert len(failing) == 3 and all(c["verdict"] == calibration.HOLDS_SOMEWHERE for c in failing)
    assert all(c["reproducing"] is not None and 0.0 < c["share"] < 0.5 for c in failing)
    # The orderings of Figures 5 and 6 hold at our defaults and in most of their spaces.
    for name, experiment in (("figure5", "experiment1"), ("figure6", "experiment2")):
        (claim,) = report["figures"][name]["claims"]
        assert claim["verdict"] == calibration.HOLDS and claim["space_size"] == 512
        assert claim["share"] == report["calibration"][experiment]["claims"][0]["share"] > 0.5
    # Uncalibrated claims are judged at the defaults alone.
    (jumps,) = report["figures"]["figure7"]["claims"]
    assert jumps["verdict"] == calibration.HOLDS and jumps["space_size"] == 32 and jumps["share"] > 0.5
    claim = report["figures"]["figure1"]["claims"][0]
    assert claim["space_size"] == 1 and claim["share"] is None and claim["verdict"] == calibration.HOLDS


def test_report_md_has_the_calibration_section(full: Any) -> None:
    text = (full.out / "report.md").read_text(encoding="utf-8")
    section = text.split("## Calibration — Example 1")[1].split("\n## ")[0]
    assert "4096 settings" in section and "alpha_gain" in section and "calibration_example1.png" in section
    assert "holds under some open choices" in text.split("## ")[0]  # the tally in the summary


def test_quick_calibration_alone(tmp_path: Any) -> None:
    done = reproduce(tmp_path, only=["calibration"], quick=True, progress=None)
    assert [entry["space_size"] for entry in done.report["calibration"].values()] == [256, 64, 64, 8, 8]
    assert done.report["summary"]["claims"] == 0 and done.figures == []
    names = [
        f"calibration_{name}.png"
        for name in ("example1", "experiment1", "experiment2", "jumps", "fixed_adaptive")
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*names, "report.json", "report.md"])


def test_the_noise_claim_is_a_test_over_seeds_and_counts_in_the_tally(report: Dict[str, Any]) -> None:
    (noise,) = [o for o in report["robustness"]["observations"] if o["statement"].startswith("Noise enters")]
    assert "sign-flip test" in noise["evidence"] and noise["verdict"] == calibration.HOLDS
    rows = report["robustness"]["noise"]["rows"]
    second = [r for r in rows if r["method"] == "second level, fixed models" and r["noise_std"] > 0]
    assert all(r["alpha_test"]["samples"] == report["robustness"]["noise"]["seeds"] for r in second)
    assert noise["holds"] == all(r["alpha_test"]["p_value"] > 0.05 / len(second) for r in second)
    # First level's noise-induced error is a bias: the same test rejects a zero mean.
    first = [r for r in rows if r["method"] == "first level (gamma 100)" and r["noise_std"] > 0]
    assert all(r["theta_hat_test"]["p_value"] < 1e-3 for r in first)
    summary = report["summary"]
    assert summary["claims_elsewhere"] == 1
    assert sum(summary["verdicts"].values()) == summary["claims"] + summary["claims_elsewhere"]
