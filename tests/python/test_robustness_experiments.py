"""The four robustness experiments, at reduced size: they run, their numbers mean what they say,
and the report renders them."""

from __future__ import annotations

import json

import numpy as np
import pytest

import mmac
from mmac.experiments import robustness
from mmac.reproduce.report_robustness import robustness_data, robustness_markdown


@pytest.fixture(scope="module")
def small() -> dict:
    return {
        "noise": robustness.noise_experiment(levels=(0.0, 0.05), seeds=4, t_final=20.0, window=10.0),
        "disturbance": robustness.disturbance_pulse(t_final=40.0),
        "lag": robustness.lag_tolerance(
            {"second level, fixed models": mmac.SecondLevel(models=robustness.EXAMPLE1_MODELS)},
            tau_max=0.4,
            iterations=6,
            grid=5,
            t_final=20.0,
        ),
        "switching": robustness.switching_comparison(t_varying=20.0),
    }


def test_noise_rows_cover_every_method_and_level(small):
    noise = small["noise"]
    assert len(noise["rows"]) == 4 * 2
    for row in noise["rows"]:
        assert row["failed"] == 0
        assert row["runs"] == (1 if row["noise_std"] == 0 else 4)
        assert row["parameter_error_q25"] <= row["parameter_error_median"] <= row["parameter_error_q75"]
        # Noise-induced statistics exist only for noisy levels, the weights only for banks.
        assert ("noise_bias" in row) == (row["noise_std"] > 0)
        assert ("alpha_bias" in row) == (row["noise_std"] > 0 and row["method"].startswith("second"))
        if "noise_bias" in row:
            assert 0.0 <= row["noise_bias"] <= row["noise_rms"]


def test_noise_free_level_is_deterministic_and_noise_adds_error(small):
    second = [r for r in small["noise"]["rows"] if r["method"] == "second level, fixed models"]
    clean, noisy = second
    assert clean["parameter_error_q25"] == clean["parameter_error_q75"]  # one run
    assert noisy["parameter_error_median"] > clean["parameter_error_median"]


def test_the_pulse_changes_nothing_before_it_starts(small):
    disturbance = small["disturbance"]
    for method, result in disturbance["runs"].items():
        free = disturbance["free_runs"][method]
        before = result.time < disturbance["start"]
        np.testing.assert_array_equal(result.theta_hat[before], free.theta_hat[before])
        assert np.any(result.theta_hat[~before] != free.theta_hat[~before])
    rows = {row["method"]: row for row in disturbance["rows"]}
    assert rows["second level, fixed models"]["recovery_time"] is not None
    assert rows["second level, fixed models"]["peak_deviation"] > rows["first level"]["peak_deviation"]


def test_bisection_brackets_a_threshold():
    low, high, runs = robustness._bisect(lambda tau: tau < 0.3, 1.0, 10)
    assert low < 0.3 <= high and high - low == pytest.approx(1.0 / 2**10)
    assert runs == 12
    assert robustness._bisect(lambda tau: True, 1.0, 10) == (1.0, None, 1)
    assert robustness._bisect(lambda tau: False, 1.0, 10) == (None, 0.0, 2)
    assert robustness._bisect(lambda tau: tau < 0.1, 1.0, 10, lower=0.25) == (None, 0.25, 2)
    low, high, _ = robustness._bisect(lambda tau: tau < 0.3, 1.0, 4, lower=0.2)
    assert 0.2 <= low < 0.3 <= high


def test_lag_grid_skips_lags_the_step_cannot_integrate():
    row = robustness.lag_tolerance(
        {"second level": mmac.SecondLevel(models=robustness.EXAMPLE1_MODELS)},
        tau_max=0.005,
        iterations=2,
        grid=26,
        t_final=2.0,
    )["rows"][0]
    assert row["runs"] < 26 + 4  # the grid lost its lags below dt / 2.5


def test_lag_bisection_survives_a_boundary_below_the_step_limit():
    # With a threshold below dt / 2.5 every bisection lag fails, and none is refused.
    row = robustness.lag_tolerance(
        {"never": mmac.DirectMRAC(gamma=0.0)}, tau_max=0.4, iterations=3, grid=2, t_final=2.0
    )["rows"][0]
    assert row["largest_tolerated"] is None and row["smallest_failing"] == pytest.approx(4e-4)


def test_lag_rows_agree_with_their_grid(small):
    (row,) = small["lag"]["rows"]
    assert 0.0 < row["largest_tolerated"] < row["smallest_failing"] <= 0.4
    if row["monotone"] and row["first_grid_failure"] is not None:
        assert row["first_grid_failure"] >= row["smallest_failing"] - 0.4 / 4


def test_switching_rows_count_switches_only_for_switching(small):
    rows = small["switching"]["rows"]
    assert {r["plant"] for r in rows} == {"Example 1", "Experiment 1 (circle)", "Experiment 2 (square wave)"}
    for row in rows:
        assert row["success"]
        assert (row["switches"] is None) == row["method"].startswith("second level")


def test_report_section_renders_and_is_json(small):
    data = robustness_data(small)
    text = json.dumps(data, allow_nan=False)
    assert "runs" not in data["disturbance"] and "free_runs" not in data["disturbance"]
    assert "switching and tuning" in text
    lines = robustness_markdown(data, "robustness.png")
    joined = "\n".join(lines)
    assert joined.count("|---|") >= 4  # four tables
    assert "*The paper*" in joined
