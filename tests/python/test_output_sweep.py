"""Sweeps of input-output scenarios: ``theta_p`` is the plant's coefficient vector
``[numerator; denominator[1:]]`` and ``controller.models`` the models' (mmac.placement's
coefficient space); every run equals the same scenario simulated alone, bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import mmac
from mmac import noise, placement
from mmac import signals as sig
from mmac.sweep import scenario_for_run

#: Coefficient box of relative-degree-1 plants 2(s + 3) / (s^2 + a_1 s + a_0), stable ones for
#: identification and unstable ones (a_1 < 0) for control.
LOWER = np.array([1.5, 5.0, -1.5, 1.5])
UPPER = np.array([2.5, 7.0, 1.5, 2.5])
BANK = placement.coefficient_simplex(LOWER, UPPER, m=1)
REFERENCE = mmac.OutputReferenceModel([1.0, 1.0], [1.0, 3.0, 2.0])
EXCITATION = sig.sine(1.0, 1.0) + sig.sine(1.0, 2.3)


def base(controller: Any, *, control: bool = True, t_final: float = 5.0) -> mmac.Scenario:
    return mmac.Scenario(
        plant=mmac.TransferFunctionPlant([2.0, 6.0], [1.0, -1.0, 2.0]),
        reference=REFERENCE if control else None,
        controller=controller,
        reference_input=EXCITATION,
        t_final=t_final,
        dt=1e-3,
        record_every=50,
    )


def plants(runs: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return LOWER + rng.uniform(0.0, 1.0, (runs, LOWER.size)) * (UPPER - LOWER)


def metric_bits(result: Any, run: int) -> list:
    return [np.float64(result.metrics[name][run]).tobytes() for name in sorted(result.metrics)]


def alone_bits(scenario: mmac.Scenario) -> list:
    metrics = mmac.simulate(scenario, raise_on_failure=False).metrics.to_dict()
    return [np.float64(metrics[name]).tobytes() for name in sorted(metrics)]


def test_a_sweep_of_coefficients_equals_each_run_simulated_alone() -> None:
    scenario = base(mmac.OutputSecondLevel(BANK, estimator=mmac.Algebraic(at=[2.0, 4.0])))
    theta = plants(6)
    result = mmac.sweep(scenario, theta_p=theta, traces=2, progress=False)
    assert len(result) == 6 and result.success.all()
    assert not result.ensemble.any()  # the scalar loop
    for run in range(6):
        alone = scenario_for_run(scenario, result.inputs, run)
        numerator, denominator = alone.plant.coefficients_at(0.0)
        np.testing.assert_array_equal(np.concatenate([numerator, denominator[1:]]), theta[run])
        assert metric_bits(result, run) == alone_bits(alone), run
    assert len(result.traces) == 2
    trace = result.traces[1]
    assert isinstance(trace, mmac.OutputResult)
    np.testing.assert_array_equal(trace.y, mmac.simulate(scenario_for_run(scenario, result.inputs, 1)).y)
    # The algebraic estimate is the plant's alpha* over the bank, run by run.
    np.testing.assert_allclose(
        trace.alpha[-1],
        placement.coefficient_alpha_star(BANK, placement.transfer_function(theta[1], 1)),
        atol=1e-8,
    )


def test_every_output_field_can_vary_and_threads_and_chunks_do_not_change_a_bit() -> None:
    scenario = base(
        mmac.OutputSecondLevel(BANK, adaptive=True, gamma=2.0, alpha_gain=5.0, control=False), control=False
    )
    runs = 5
    rng = np.random.default_rng(1)
    models = np.array([[placement.coefficient_vector(*m) for m in BANK]] * runs)
    models += rng.normal(0.0, 0.05, models.shape) * np.array([1.0, 1.0, 0.0, 0.0])  # gains and zeros
    overrides = {
        "plant.theta": plants(runs, 2) + np.array([0.0, 0.0, 2.0, 0.0]),  # stable plants
        "plant.x0": rng.normal(0.0, 0.1, (runs, 2)),
        "controller.models": models,
        "controller.gamma": np.linspace(1.0, 3.0, runs),
        "controller.alpha_gain": np.linspace(2.0, 8.0, runs),
        "controller.alpha0": np.tile(np.full(5, 0.2), (runs, 1)),
        "t_final": np.linspace(3.0, 5.0, runs),
        "parameter_tolerance": np.full(runs, 0.05),
        "tracking_tolerance": np.full(runs, 0.05),
    }
    one = mmac.sweep(scenario, overrides=overrides, threads=1, progress=False)
    two = mmac.sweep(scenario, overrides=overrides, threads=2, chunk_size=2, progress=False)
    for run in range(runs):
        assert metric_bits(one, run) == metric_bits(two, run)
        assert metric_bits(one, run) == alone_bits(scenario_for_run(scenario, one.inputs, run)), run
    assert list(one.steps) == [round(t / 1e-3) for t in overrides["t_final"]]


def test_first_level_sweeps_its_initial_estimate_as_theta0() -> None:
    scenario = base(mmac.OutputIndirectMRAC(BANK[0], gamma=50.0))
    initial = np.array([placement.coefficient_vector(*BANK[i]) for i in range(3)])
    result = mmac.sweep(scenario, overrides={"controller.theta0": initial}, progress=False)
    for run in range(3):
        alone = scenario_for_run(scenario, result.inputs, run)
        assert alone.controller.initial == BANK[run]
        assert metric_bits(result, run) == alone_bits(alone)


def test_compare_and_a_stored_sweep_take_output_scenarios(tmp_path) -> None:
    pytest.importorskip("pyarrow")
    methods = {
        "second level": base(mmac.OutputSecondLevel(BANK, estimator=mmac.Forgetting(0.1), alpha_gain=3.0)),
        "first level": base(mmac.OutputIndirectMRAC(BANK[0], gamma=50.0)),
    }
    theta = plants(3, 4)
    table = mmac.compare(methods, theta_p=theta, progress=False)
    assert set(table.to_pandas().index.get_level_values("method")) == set(methods)
    assert table.results["second level"].label == "second level"
    stored = mmac.sweep(
        methods["second level"], theta_p=theta, store=tmp_path / "s", chunk_size=2, progress=False
    )
    loaded = stored.load(traces=1)
    direct = table.results["second level"]
    for run in range(3):
        assert metric_bits(loaded, run) == metric_bits(direct, run)
    assert isinstance(loaded.traces[0], mmac.OutputResult)


@pytest.mark.parametrize(
    ("arguments", "field"),
    [
        (dict(theta_p=np.ones((2, 3))), "theta_p"),
        (dict(overrides={"reference.theta": np.ones((2, 2))}), 'overrides["reference.theta"]'),
        (dict(overrides={"controller.k0": np.ones((2, 2))}), 'overrides["controller.k0"]'),
        (dict(overrides={"controller.theta0": np.ones((2, 4))}), 'overrides["controller.theta0"]'),
        (dict(overrides={"controller.models": np.ones((2, 5, 3))}), 'overrides["controller.models"]'),
        # A plant whose gain has the other sign than the bank's: the run is named.
        (
            dict(theta_p=[[2.0, 6.0, -1.0, 2.0], [-2.0, 6.0, -1.0, 2.0]]),
            "runs[1].controller.models[0].numerator[0]",
        ),
        (dict(theta_p=np.ones((2, 4)), seeds=3), "seeds"),  # no measurement noise to seed
    ],
)
def test_bad_output_sweep_input_names_the_field(arguments: dict, field: str) -> None:
    scenario = base(mmac.OutputSecondLevel(BANK))
    with pytest.raises(mmac.ConfigurationError) as caught:
        mmac.sweep(scenario, progress=False, **arguments)
    assert caught.value.field == field, caught.value


@pytest.mark.parametrize(
    "controller",
    [
        mmac.OutputSecondLevel(BANK, alpha_gain=3.0),
        mmac.OutputSecondLevel(
            BANK, adaptive=True, gamma=2.0, alpha_gain=2.0, estimator=mmac.Forgetting(0.1)
        ),
        mmac.OutputIndirectMRAC(BANK[0], gamma=50.0, modification=mmac.SigmaModification(0.01)),
    ],
    ids=["fixed differential", "adaptive forgetting", "first level leakage"],
)
def test_the_ensemble_kernel_takes_untraced_runs_and_equals_the_scalar_loop(controller: Any) -> None:
    """Groups of 8 compatible runs share the SIMD kernel (``result.ensemble``); the numbers are
    the scalar loop's bit for bit, the traced run included."""
    scenario = base(controller, t_final=3.0)
    theta = plants(11, 3)
    gains = {"controller.gamma": np.linspace(1.0, 3.0, 11)}
    auto = mmac.sweep(scenario, theta_p=theta, overrides=gains, traces=1, progress=False)
    scalar = mmac.sweep(scenario, theta_p=theta, overrides=gains, engine="scalar", progress=False)
    assert list(auto.ensemble) == [False] + [True] * 10
    assert not scalar.ensemble.any()
    for run in range(11):
        assert metric_bits(auto, run) == metric_bits(scalar, run), run
    assert list(auto.steps) == list(scalar.steps)


def test_noise_seeds_vary_per_run_and_each_run_equals_it_alone() -> None:
    """``seeds`` gives run i the noise seed derive_seed(base, i) (or the listed one); the
    ensemble draws one stream per lane, and every run equals its scenario simulated alone."""
    scenario = base(mmac.OutputSecondLevel(BANK, alpha_gain=3.0)).replace(
        measurement_noise=mmac.GaussianNoise(0.02, seed=0)
    )
    theta = np.tile(plants(1, 5), (9, 1))  # one plant: only the noise differs
    result = mmac.sweep(scenario, theta_p=theta, seeds=7, progress=False)
    assert result.ensemble[:8].all() and not result.ensemble[8]  # a group of 8, one left alone
    assert len({np.float64(v).tobytes() for v in result.ise}) == 9  # nine different streams
    for run in range(9):
        alone = scenario_for_run(scenario, result.inputs, run)
        assert alone.measurement_noise is not None
        assert alone.measurement_noise.seed == noise.derive_seed(7, run)
        assert metric_bits(result, run) == alone_bits(alone), run
