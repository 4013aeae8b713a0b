"""The second level estimator with memory, ``mmac.Forgetting(sigma)``:
``dM/dt = -sigma M + E^T E``, ``dv/dt = -sigma v + E^T e_N``, ``d(alpha_bar)/dt = -alpha_gain (M
alpha_bar + v)``."""

from __future__ import annotations

import dataclasses
from typing import Any, Dict

import numpy as np
import pytest

import mmac
from mmac import _core, _spec, placement, sampling
from mmac import signals as sig
from mmac.sweep.config import loads

EXAMPLE1_MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
ALPHA_STAR = placement.barycentric(EXAMPLE1_MODELS, [5.0, 3.0])
#: Two square pulses, then nothing: a finite excitation window of 2 s.
PULSES = sig.piecewise([0.0, 1.0, 2.0], [10.0, -10.0, 0.0])


def example1(estimator: Any = "differential", **changes: Any) -> mmac.Scenario:
    controller = changes.pop("controller", None) or mmac.SecondLevel(
        models=EXAMPLE1_MODELS, estimator=estimator, alpha_gain=changes.pop("alpha_gain", 1.0)
    )
    fields: Dict[str, Any] = dict(
        plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=controller,
        reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
        t_final=30.0,
        dt=1e-3,
        record_every=100,
    )
    fields.update(changes)
    return mmac.Scenario(**fields)


def alpha_error(result: mmac.Result, t: float) -> float:
    """max_i |alpha_i - alpha*_i| at the first record at or after t."""
    return float(np.abs(result.alpha[np.searchsorted(result.time, t)] - ALPHA_STAR).max())


# ------------------------------------------------------------------ agreement with the reference


@pytest.mark.parametrize("controller", ["fixed", "adaptive", "hybrid"])
@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_the_core_agrees_with_the_reference(helpers, assert_agree, controller: str, n: int) -> None:
    base = helpers.random_scenario(n, controller, seed=40 + n)
    bank = base.controller
    scenario = base.replace(
        controller=mmac.SecondLevel(
            models=bank.models,
            adaptive=bank.adaptive,
            gamma=bank.gamma,
            alpha_gain=2.0,
            estimator=mmac.Forgetting(0.3),
        )
    )
    assert scenario.n_steps >= 2000
    both = helpers.run_both(scenario)
    assert both.rust.success, both.rust.message
    assert_agree(both.rust, both.numpy)
    assert np.ptp(both.rust.alpha, axis=0).max() > 1e-3


@pytest.mark.parametrize(("n", "n_models"), [(2, 5), (3, 4), (1, 2)])
def test_banks_of_any_size_with_noise_and_the_simplex_agree(helpers, assert_agree, n, n_models) -> None:
    """Sizes compiled for fixed sizes and generic ones, under measurement noise (M and v see
    the measured state) and the simplex projection, with RK4 and Euler."""
    rng = np.random.default_rng(n_models)
    base = helpers.random_scenario(n, "adaptive", seed=n_models)
    theta_p = np.array([s.offset for s in base.plant.theta])
    controller = mmac.SecondLevel(
        models=theta_p + rng.normal(0.0, 2.0, (n_models, n)),
        adaptive=helpers.hybrid_mask(n_models),
        alpha_gain=3.0,
        estimator=mmac.Forgetting(0.0),
        alpha_constraint="simplex",
    )
    for method in ("rk4", "euler"):
        scenario = base.replace(
            controller=controller,
            method=method,
            measurement_noise=mmac.GaussianNoise([0.01] * n, seed=2),
        )
        both = helpers.run_both(scenario)
        assert_agree(both.rust, both.numpy)


def test_the_memory_changes_the_trajectory() -> None:
    """Guards the agreement tests: the estimator is not ignored."""
    differential = mmac.simulate(example1(t_final=3.0))
    forgetting = mmac.simulate(example1(mmac.Forgetting(0.1), t_final=3.0))
    assert np.abs(differential.alpha - forgetting.alpha).max() > 1e-3


# ------------------------------------------------------------------ the theory


def test_the_true_weights_are_an_equilibrium() -> None:
    """Fixed models with the plant in their hull and alpha(0) = alpha*: sum alpha*_i e_i
    solves de/dt = A_m e from 0, so E alpha_bar* = -e_N, M alpha_bar* = -v and alpha stays."""
    scenario = example1(
        controller=mmac.SecondLevel(
            models=EXAMPLE1_MODELS, alpha0=ALPHA_STAR, alpha_gain=50.0, estimator=mmac.Forgetting(0.2)
        ),
        t_final=10.0,
    )
    result = mmac.simulate(scenario)
    assert np.abs(result.alpha - ALPHA_STAR).max() < 1e-11
    # ... while a start elsewhere moves.
    moved = mmac.simulate(scenario.replace(controller=dataclasses.replace(scenario.controller, alpha0=None)))
    assert np.abs(moved.alpha[1] - moved.alpha[0]).max() > 1e-4


def test_it_converges_where_the_differential_law_does() -> None:
    """Example 1 under its persistent excitation: both reach alpha*, the memory faster."""
    differential = mmac.simulate(example1())
    forgetting = mmac.simulate(example1(mmac.Forgetting(0.1)))
    assert alpha_error(differential, 30.0) < 2e-3
    assert alpha_error(forgetting, 30.0) < 1e-10
    assert forgetting.metrics.parameter_convergence_time < differential.metrics.parameter_convergence_time


def test_it_converges_after_a_short_excitation_window_where_the_differential_law_stops() -> None:
    """Two pulses of r in [0, 2) s, then r = 0: E dies out with the transient. The differential
    law stops where it was at 5 s; the memory keeps pulling alpha to alpha*, the more the
    longer it remembers (sigma = 0.01 against 0.1)."""
    stops = mmac.simulate(example1(reference_input=PULSES, plant=mmac.Plant([5.0, 3.0], x0=[0.0, 0.0])))
    assert alpha_error(stops, 5.0) > 1e-2
    assert abs(alpha_error(stops, 30.0) - alpha_error(stops, 5.0)) < 1e-6
    assert np.isnan(stops.metrics.parameter_convergence_time)
    errors = {}
    for sigma in (0.01, 0.1):
        result = mmac.simulate(
            example1(
                mmac.Forgetting(sigma), reference_input=PULSES, plant=mmac.Plant([5.0, 3.0], x0=[0.0, 0.0])
            )
        )
        assert result.metrics.parameter_convergence_time < 5.0
        errors[sigma] = alpha_error(result, 30.0)
    assert errors[0.01] < 1e-9
    assert errors[0.1] < 1e-4
    assert errors[0.01] < errors[0.1]


# ------------------------------------------------------------------ sweeps, configs, bad input


def test_the_simd_ensemble_equals_the_scalar_path_bit_for_bit() -> None:
    base = example1(
        controller=mmac.SecondLevel(
            models=EXAMPLE1_MODELS, adaptive=[True, False, True], estimator=mmac.Forgetting(0.05)
        ),
        t_final=3.0,
    )
    rng = np.random.default_rng(4)
    overrides = {"controller.alpha_gain": rng.uniform(0.5, 5.0, 11), "plant.x0": rng.uniform(-1, 1, (11, 2))}
    plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], 11, seed=1)
    fast = mmac.sweep(base, theta_p=plants, overrides=overrides, progress=False)
    slow = mmac.sweep(base, theta_p=plants, overrides=overrides, progress=False, engine="scalar")
    assert fast.ensemble.all() and not slow.ensemble.any()
    for name in _core.METRIC_NAMES:
        np.testing.assert_array_equal(fast.metrics[name], slow.metrics[name], err_msg=name)
    alone = mmac.simulate(fast.scenario_of(3))
    assert alone.metrics.final_parameter_error == fast.metrics["final_parameter_error"][3]


def test_the_core_writes_the_estimator_back() -> None:
    scenario = example1(mmac.Forgetting(0.25), t_final=1.0)
    spec = _spec.encode(scenario)
    assert spec["controller"]["estimator"] == {"kind": "forgetting", "sigma": 0.25}
    assert _core.run_spec(spec, {"t_final": np.array([1.0])}, 1, 0) == spec


def test_a_sweep_config_takes_the_estimator() -> None:
    text = """
        [sweep]
        runs = 2
        [scenario]
        t_final = 1.0
        plant = { theta = [5.0, 3.0], x0 = [1.0, 0.0] }
        reference = { theta = [-24.0, -8.0] }
        reference_input = 1.0
        [methods.memory]
        kind = "second_level"
        models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
        estimator = { kind = "forgetting", sigma = 0.2 }
        [methods.instant]
        kind = "second_level"
        models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
        estimator = { kind = "algebraic", at = [0.5] }
        [methods.plain]
        kind = "second_level"
        models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
        estimator = "differential"
        [vary."plant.theta"]
        sampler = "uniform_box"
        lower = [4.0, 2.0]
        upper = [6.0, 4.0]
    """
    scenarios = loads(text).scenarios()
    assert scenarios["memory"].controller.estimator == mmac.Forgetting(0.2)
    assert scenarios["instant"].controller.estimator == mmac.Algebraic(at=[0.5])
    assert scenarios["plain"].controller.estimator == "differential"
    bad = {
        'estimator = { kind = "forgetting", sigma = -1.0 }': "methods.memory.estimator.sigma",
        'estimator = { kind = "forgetting", sigma = 0.2, gain = 1 }': "methods.memory.estimator.gain",
        'estimator = { kind = "memory" }': "methods.memory.estimator.kind",
        'estimator = "instant"': "methods.memory.estimator",
    }
    for line, field in bad.items():
        with pytest.raises(mmac.ConfigurationError) as caught:
            loads(text.replace('estimator = { kind = "forgetting", sigma = 0.2 }', line, 1)).scenarios()
        assert caught.value.field == field, (line, caught.value)


@pytest.mark.parametrize("sigma", [-0.1, float("nan"), float("inf")])
def test_a_bad_forgetting_rate_names_the_field(sigma: float) -> None:
    with pytest.raises(mmac.ConfigurationError) as caught:
        mmac.simulate(example1(mmac.Forgetting(sigma), t_final=0.1))
    assert caught.value.field == "controller.estimator.sigma"


def test_a_bad_estimator_names_the_field() -> None:
    for estimator in ("memory", 3, np.zeros(2)):
        with pytest.raises(mmac.ConfigurationError) as caught:
            mmac.SecondLevel(models=EXAMPLE1_MODELS, estimator=estimator)
        assert caught.value.field == "controller.estimator"
    with pytest.raises(mmac.ConfigurationError) as caught:
        mmac.Forgetting("fast")  # type: ignore[arg-type]
    assert caught.value.field == "controller.estimator.sigma"


def test_a_diverging_run_reports_where_and_the_memory_has_names() -> None:
    """A run that blows up reports the state component and the time; the memory's parts have
    names for such reports (the core's are tested in rust/engine/layout.rs)."""
    result = mmac.simulate(
        example1(mmac.Forgetting(0.0), alpha_gain=1e9, t_final=2.0), raise_on_failure=False
    )
    assert not result.success
    assert result.failure is not None and result.failure["time"] < 0.1
    assert "diverged at t = " in result.message
    from mmac.reference import _Layout

    layout = _Layout(2, 3, memory=True)
    assert layout.dim == 2 * 2 + 2 * 3 * 2 + 2 + 3 + 2
    names = [layout.describe(i) for i in range(layout.memory_m.start, layout.dim)]
    assert names == [
        "forgetting_M[0][0]",
        "forgetting_M[0][1]",
        "forgetting_M[1][1]",
        "forgetting_v[0]",
        "forgetting_v[1]",
    ]


def test_the_documented_experiment_shows_what_findings_says() -> None:
    """``mmac.experiments.forgetting``: the table of findings §7 comes from these runs."""
    from mmac.experiments.forgetting import forgetting_comparison, forgetting_table

    runs = {(run.excitation, run.estimator): run for run in forgetting_comparison()}
    window_differential = runs["window", "differential"]
    assert np.isnan(window_differential.convergence_time)
    assert window_differential.alpha_error[30.0] > 1e-2
    for sigma in ("0.01", "0.1"):
        memory = runs["persistent", f"forgetting, σ = {sigma}"]
        assert memory.convergence_time < runs["persistent", "differential"].convergence_time / 2
        assert runs["window", f"forgetting, σ = {sigma}"].alpha_error[30.0] < 1e-4
    table = forgetting_table(list(runs.values()))
    assert table.count("\n") == len(runs) + 1 and "never" in table
