"""The calibration of the paper's open choices: the verdict logic, the sampling and ranking
machinery on constructed experiments, a planted reproducing setting found among real runs,
and the declared spaces holding our defaults."""

from __future__ import annotations

from typing import Mapping

import numpy as np
import pytest

import mmac
from mmac.experiments import calibration as cal
from mmac.experiments import open_choices, paper
from mmac.experiments.example1 import EXAMPLE1_MODELS, example1, example1_reference_input


def test_verdicts_of_constructed_cases() -> None:
    assert cal.verdict(True, 1.0) == cal.HOLDS  # everywhere
    assert cal.verdict(True, 0.51) == cal.HOLDS
    assert cal.verdict(True, 0.5) == cal.HOLDS_SOMEWHERE  # at the defaults, not in most of the space
    assert cal.verdict(False, 0.9) == cal.HOLDS_SOMEWHERE  # most of the space, not the defaults
    assert cal.verdict(False, 1e-4) == cal.HOLDS_SOMEWHERE
    assert cal.verdict(False, 0.0) == cal.HOLDS_NOWHERE
    with pytest.raises(ValueError, match="share"):
        cal.verdict(True, 1.5)


def _synthetic() -> cal.Experiment:
    """y = 10 a (b plays no part): claims that hold where a > 0.5, everywhere, nowhere."""

    def evaluate(s: Mapping[str, np.ndarray]) -> cal.Columns:
        return {"y": 10.0 * np.asarray(s["a"]), "b": np.asarray(s["b"])}

    choices = (
        cal.OpenChoice("a", "the one that matters", 0.25, 0.0, 1.0, "test"),
        cal.OpenChoice("b", "the one that does not", 0.5, 0.0, 1.0, "test"),
        cal.OpenChoice("g", "a group choice", 2.0, 1.0, 4.0, "test", log=True, group=True),
    )
    claims = (
        cal.CalibratedClaim(
            "f", "y is about 8", "y", lambda c: np.abs(c["y"] - 8.0) <= 2.0, lambda c: c["y"], 8.0
        ),
        cal.CalibratedClaim("f", "y >= 0", "y", lambda c: c["y"] >= 0.0, lambda c: c["y"]),
        cal.CalibratedClaim("f", "y < 0", "y", lambda c: c["y"] < 0.0, lambda c: c["y"]),
    )
    return cal.Experiment("synthetic", "synthetic", choices, claims, evaluate)


def test_calibration_machinery_on_a_constructed_experiment() -> None:
    done = cal.calibrate(_synthetic(), groups=4, per_group=500, grid=5, seed=1)
    somewhere, everywhere, nowhere = done.claims
    # Row 0 is the defaults, the group choice takes 4 values in blocks of 500.
    assert done.settings["a"][0] == 0.25 and done.settings["g"][0] == 2.0
    assert len(np.unique(done.settings["g"])) == 4
    assert np.all(done.settings["g"][:500] == 2.0)
    # a uniform in [0, 1]: |10 a - 8| <= 2 for a in [0.6, 1], 40 % of the space.
    assert somewhere["verdict"] == cal.HOLDS_SOMEWHERE and not somewhere["holds_at_default"]
    assert abs(somewhere["share"] - 0.4) < 0.03
    assert somewhere["ranking"][0]["choice"] == "a" and somewhere["ranking"][0]["eta_squared"] > 0.95
    assert all(r["eta_squared"] < 0.02 for r in somewhere["ranking"][1:])
    assert 0.6 <= somewhere["region"]["a"]["low"] < 0.7 and 0.9 < somewhere["region"]["a"]["high"] <= 1.0
    # The holding setting nearest the defaults: a just above 0.6, the others near their defaults.
    assert 0.6 <= somewhere["reproducing"]["a"] < 0.62
    assert everywhere["verdict"] == cal.HOLDS and everywhere["share"] == 1.0
    assert nowhere["verdict"] == cal.HOLDS_NOWHERE and nowhere["share"] == 0.0
    assert nowhere["reproducing"] is None and nowhere["region"]["a"] is None
    assert done.all_claims["count"] == 0 and done.all_claims["reproducing"] is None
    # The map of the quantitative claim: over a and the next continuous choice, on the grid.
    (entry,) = done.maps
    assert entry["x"] == "a" and entry["z"].shape == (5, 5)
    np.testing.assert_allclose(entry["z"][0], 10.0 * np.linspace(0.0, 1.0, 5))
    assert done.to_dict()["space_size"] == 2000


def test_correlation_ratio() -> None:
    x = np.repeat([0.0, 1.0, 2.0], 100)
    assert cal.correlation_ratio(x, x**2) == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    assert cal.correlation_ratio(rng.uniform(size=4000), rng.uniform(size=4000)) < 0.01
    assert cal.correlation_ratio(x, np.ones_like(x)) == 0.0
    assert cal.correlation_ratio(x, np.full_like(x, np.nan)) == 0.0


def test_a_planted_reproducing_setting_is_found_among_real_runs() -> None:
    """The time second level takes at gamma_alpha = 3, measured by mmac.simulate, is claimed;
    the calibration over gamma_alpha in {1, 2, 3} finds gamma_alpha = 3."""
    t_final = 10.0
    planted = mmac.simulate(
        example1(mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, alpha_gain=3.0), t_final=t_final)
    ).metrics.parameter_convergence_time
    assert np.isfinite(planted)
    full = open_choices.example1_experiment(t_final)
    space = (cal.OpenChoice("alpha_gain", "gamma_alpha", 1.0, 1.0, 3.0, "test", values=(1.0, 2.0, 3.0)),)
    claim = cal.CalibratedClaim(
        "figure2",
        "planted",
        "t (s)",
        lambda c: np.abs(c["t_second"] - planted) <= 1e-9,
        lambda c: c["t_second"],
        planted,
        t_final,
    )
    done = cal.calibrate(
        cal.Experiment("planted", "planted", space, (claim,), full.evaluate), groups=1, per_group=24
    )
    found = done.claims[0]
    assert found["verdict"] == cal.HOLDS_SOMEWHERE and 0.0 < found["share"] < 1.0
    assert found["reproducing"] == {"alpha_gain": 3.0}
    assert found["ranking"][0]["choice"] == "alpha_gain"


def test_the_defaults_are_inside_every_declared_space() -> None:
    unusual = paper.PaperSettings(example1_gain=10.0, varying_gain=5000.0, square_period=25.0)
    for settings in (paper.PaperSettings(), unusual):
        for experiment in open_choices.experiments_for(settings):
            assert all(c.contains(c.default) for c in experiment.choices), experiment.name
            assert all(c.why for c in experiment.choices), experiment.name
    (jumps,) = [e for e in open_choices.experiments_for(unusual) if e.name == "jumps"]
    assert jumps.choice("square_period").values == (20.0, 25.0, 40.0)
    assert jumps.choice("gamma").high == 5000.0
    widened = open_choices.example1_experiment(30.0, gain=10.0)
    assert widened.choice("gamma").high == 10.0 and widened.choice("alpha_gain").default == 10.0


def test_the_default_row_measures_what_the_figures_do() -> None:
    """Row 0 of the calibration is the figures' Example 1, bit for bit."""
    experiment = open_choices.example1_experiment()
    columns = experiment.evaluate({c.name: np.array([c.default]) for c in experiment.choices})
    pair = paper.example1_pair(paper.PaperSettings(), example1_reference_input())
    second, first = pair["second level"].metrics, pair["first level"].metrics
    assert columns["t_second"][0] == second.parameter_convergence_time
    assert np.isnan(columns["t_first"][0]) and np.isnan(first.parameter_convergence_time)
    assert columns["rms_second"][0] == np.sqrt(second.ise / 30.0)


def test_open_choice_refuses_a_bad_log_range() -> None:
    with pytest.raises(ValueError, match="x"):
        cal.OpenChoice("x", "x", 1.0, 0.0, 2.0, "test", log=True)


def test_the_time_varying_experiments_calibrate_their_ordering() -> None:
    """Experiment 2 on a small space: the default row measures the figure's ordering (the RMS
    over the run from the ISE, over the last half from a second sweep to T/2), and the square
    wave's period is one of the paper's two readings."""
    experiment = open_choices.varying_experiment(2)
    assert experiment.choice("square_period").values == (20.0, 40.0)
    done = cal.calibrate(experiment, groups=2, per_group=8, grid=3)
    columns = done.columns
    # A large alpha gain on a large initial error diverges at dt = 1e-3: counted, and NaN.
    failed = columns[cal.FAILED]
    assert not failed[0] and np.array_equal(np.isnan(columns["rms_single"]), failed)
    assert done.to_dict()["failed_share"] == failed.mean()
    pair = paper.experiment_pair(2, paper.PaperSettings(), example1_reference_input())
    single, multiple = pair["first level"], pair["second level"]
    assert columns["rms_single"][0] == np.sqrt(single.metrics.ise / 125.0)
    assert columns["rms_multiple"][0] == np.sqrt(multiple.metrics.ise / 125.0)
    assert columns["rms_multiple_last_half"][0] < columns["rms_single_last_half"][0]
    (claim,) = done.claims
    assert claim["statement"] == paper.Statements.MULTIPLE_TRACK_BETTER and claim["holds_at_default"]
    (entry,) = done.maps
    assert entry["z"].shape == (3, 3) and entry["tolerance"] == 0.0
    with pytest.raises(ValueError, match="number"):
        open_choices.varying_experiment(3)


def test_the_fixed_adaptive_claims_over_the_gains() -> None:
    """The collapse of adaptive models depends on their gain: at gamma = 100 the adaptive models
    end far closer together than the fixed ones, at our gamma = 5 they do not."""
    from mmac.experiments import fixed_adaptive

    experiment = fixed_adaptive.fixed_adaptive_experiment(t_final=60.0)
    columns = experiment.evaluate({"gamma": np.array([5.0, 100.0]), "alpha_gain": np.array([200.0, 200.0])})
    ratio = columns["spread_adaptive_varying"] / columns["spread_fixed_varying"]
    assert ratio[0] > fixed_adaptive.COLLAPSED > ratio[1]
    assert not columns[cal.FAILED].any()
    figure = fixed_adaptive.fixed_adaptive_figure()
    smoother, varying = figure.claims
    assert smoother.statement == fixed_adaptive.SMOOTHER and smoother.holds
    assert varying.statement == fixed_adaptive.VARYING_BETTER and not varying.holds
