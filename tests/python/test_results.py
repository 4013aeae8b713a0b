"""Result objects: named arrays, pandas export, statistics, record grid, determinism; scenarios
are frozen and pickle."""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

import mmac
from mmac import signals as sig

BACKENDS = ["rust", "numpy"]


@pytest.fixture(scope="module")
def second_level_result(helpers):
    controller = mmac.SecondLevel(models=helpers.EXAMPLE1_MODELS, adaptive=True)
    return mmac.simulate(helpers.example1(controller, t_final=1.0, record_every=10))


def test_to_pandas_second_level(second_level_result):
    result = second_level_result
    frame = result.to_pandas()
    assert frame.index.name == "time"
    assert len(frame) == result.time.size == 101
    np.testing.assert_array_equal(frame.index.to_numpy(), result.time)
    expected_columns = (
        [
            f"{name}[{j}]"
            for name in ("x_p", "x_m", "tracking_error", "theta_hat", "theta_p")
            for j in range(2)
        ]
        + ["u"]
        + [f"alpha[{i}]" for i in range(3)]
        + [f"theta_models[{i}][{j}]" for i in range(3) for j in range(2)]
        + ["e_matrix_min_singular"]
    )
    assert list(frame.columns) == expected_columns
    np.testing.assert_array_equal(frame["x_p[0]"], result.x_p[:, 0])
    np.testing.assert_array_equal(frame["tracking_error[1]"], result.tracking_error[:, 1])
    np.testing.assert_array_equal(frame["alpha[2]"], result.alpha[:, 2])
    np.testing.assert_array_equal(frame["theta_models[1][0]"], result.theta_models[:, 1, 0])
    np.testing.assert_array_equal(frame["u"], result.u)


def test_to_pandas_direct(helpers):
    result = mmac.simulate(helpers.example1(mmac.DirectMRAC(), t_final=0.5, record_every=50))
    frame = result.to_pandas()
    assert len(frame) == 11
    assert {"k[0]", "k[1]", "u", "x_m[1]"} <= set(frame.columns)
    assert not any(c.startswith(("alpha", "theta_models")) for c in frame.columns)
    np.testing.assert_array_equal(frame["k[1]"], result.k[:, 1])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_stats(helpers, backend, method):
    scenario = helpers.random_scenario(2, "hybrid", seed=1, t_final=0.5, method=method)
    result = mmac.simulate(scenario, backend=backend)
    assert result.stats.steps == scenario.n_steps == 500
    assert result.stats.rhs_evaluations == (4 if method == "rk4" else 1) * result.stats.steps
    assert result.stats.backend == backend
    assert isinstance(result.stats.wall_time, float) and math.isfinite(result.stats.wall_time)
    assert result.success is True
    assert result.message == "completed"
    assert result.failure is None
    assert result.scenario is scenario
    assert "completed" in repr(result)


@pytest.mark.parametrize(
    ("t_final", "dt", "record_every"),
    [
        (1.0, 1e-3, 1),
        (1.0, 1e-3, 10),
        (1.0, 1e-3, 7),
        (1.0, 1e-3, 1000),
        (1.0, 1e-3, 5000),
        (0.999, 1e-3, 10),
        (1.0, 0.1, 3),
        (1.0, 1.0 / 3.0, 2),
    ],
)
def test_record_grid(helpers, t_final, dt, record_every):
    scenario = helpers.example1(
        mmac.IndirectMRAC(theta0=[0.0, 0.0]), t_final=t_final, dt=dt, record_every=record_every
    )
    result = mmac.simulate(scenario)
    n_steps = scenario.n_steps
    assert n_steps == round(t_final / dt)
    steps = list(range(0, n_steps + 1, record_every))
    if steps[-1] != n_steps:
        steps.append(n_steps)
    assert len(steps) == n_steps // record_every + 1 + (1 if n_steps % record_every else 0)
    assert result.time.shape == (len(steps),)
    np.testing.assert_allclose(result.time, np.array(steps) * dt, rtol=1e-12, atol=0)
    assert result.time[0] == 0.0
    assert result.time[-1] == pytest.approx(t_final, rel=1e-12)
    k = len(steps)
    assert result.x_p.shape == result.x_m.shape == result.theta_hat.shape == result.theta_p.shape == (k, 2)
    assert result.u.shape == (k,)
    assert result.alpha.shape == (k, 1) and result.theta_models.shape == (k, 1, 2)
    np.testing.assert_array_equal(result.x_p[0], [1.0, 0.0])


def test_decimated_record_is_a_subsample_of_the_full_record(helpers):
    scenario = helpers.random_scenario(3, "adaptive", seed=2, t_final=1.0, record_every=1)
    full = mmac.simulate(scenario)
    decimated = mmac.simulate(scenario.replace(record_every=7))
    index = [*range(0, 1001, 7), 1000]
    for name in ("time", "x_p", "x_m", "theta_hat", "theta_p", "u", "alpha", "theta_models"):
        np.testing.assert_array_equal(getattr(decimated, name), getattr(full, name)[index], err_msg=name)
    # Metrics come from every step, not from the record.
    assert decimated.metrics.to_dict() == pytest.approx(full.metrics.to_dict(), rel=0, abs=0, nan_ok=True)


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_scenario_twice_gives_identical_results(helpers, backend):
    scenario = helpers.random_scenario(2, "adaptive", seed=9, t_final=0.5, time_varying=True)
    first, second = mmac.simulate(scenario, backend=backend), mmac.simulate(scenario, backend=backend)
    for name in helpers.ARRAY_FIELDS:
        a, b = getattr(first, name), getattr(second, name)
        assert (a is None) == (b is None)
        if a is not None:
            np.testing.assert_array_equal(a, b, err_msg=name)
    assert first.metrics.to_dict() == pytest.approx(second.metrics.to_dict(), rel=0, abs=0, nan_ok=True)


def test_metrics_to_dict(second_level_result):
    d = second_level_result.metrics.to_dict()
    # The dict's keys, the public dataclass's fields and the core's metric names are one list.
    assert list(d) == [field.name for field in dataclasses.fields(mmac.Metrics)]
    assert list(d) == list(mmac._core.METRIC_NAMES)
    assert all(isinstance(v, float) for v in d.values())
    assert d["final_tracking_error"] == pytest.approx(
        np.linalg.norm(second_level_result.tracking_error[-1]), rel=1e-12
    )
    assert d["final_parameter_error"] == pytest.approx(
        np.linalg.norm(second_level_result.parameter_error[-1]), rel=1e-12
    )
    assert d["max_tracking_error"] >= np.linalg.norm(second_level_result.tracking_error, axis=1).max() * (
        1 - 1e-12
    )


def test_ise_is_the_trapezoidal_integral_of_the_squared_tracking_error(helpers):
    scenario = helpers.random_scenario(2, "direct", seed=4, t_final=1.0, record_every=1)
    result = mmac.simulate(scenario)
    squared = np.sum(result.tracking_error**2, axis=1)
    expected = float(np.sum(0.5 * np.diff(result.time) * (squared[1:] + squared[:-1])))
    assert result.metrics.ise == pytest.approx(expected, rel=1e-10)


def test_result_plot_returns_a_figure(second_level_result):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure = second_level_result.plot()
    try:
        assert isinstance(figure, matplotlib.figure.Figure)
        assert len(figure.axes) >= 4  # states, tracking error, parameters, weights
    finally:
        plt.close(figure)


# --------------------------------------------------------------------------- scenarios


def test_scenario_and_parts_are_frozen(helpers):
    scenario = helpers.example1(mmac.SecondLevel(models=helpers.EXAMPLE1_MODELS))
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.dt = 0.1
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.plant.x0 = (0.0, 0.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.reference.theta = (-1.0, -1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.controller.gamma = 3.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        scenario.reference_input.offset = 1.0
    # Inputs are copied into immutable values: mutating the caller's array changes nothing.
    x0 = np.array([1.0, 0.0])
    plant = mmac.Plant(theta=[5.0, 3.0], x0=x0)
    x0[0] = 99.0
    assert plant.x0 == (1.0, 0.0)
    assert isinstance(scenario.controller.models, tuple)


def test_replace_returns_a_validated_copy(helpers):
    scenario = helpers.example1(mmac.DirectMRAC())
    changed = scenario.replace(t_final=1.0, record_every=5)
    assert (changed.t_final, changed.record_every, changed.n_steps) == (1.0, 5, 1000)
    assert (scenario.t_final, scenario.record_every) == (2.0, 10)


def _scenarios(helpers):
    return [
        helpers.example1(
            mmac.SecondLevel(
                models=helpers.EXAMPLE1_MODELS, adaptive=[True, False, True], alpha0=[0.2, 0.3, 0.5]
            )
        ),
        helpers.example1(
            mmac.DirectMRAC(k0=[1.0, 2.0]),
            plant_theta=[5.0 + sig.square(1.0, 0.5), 3.0 + sig.table([0, 1], [0, 1])],
        ),
        helpers.random_scenario(
            3, "indirect", seed=3, q=np.diag([1.0, 2.0, 3.0]), reference_x0=[0.1, 0.2, 0.3], method="euler"
        ),
    ]


def test_scenarios_pickle_and_round_trip(helpers):
    for scenario in _scenarios(helpers):
        restored = pickle.loads(pickle.dumps(scenario))
        assert restored == scenario
        assert restored is not scenario
        assert copy.deepcopy(scenario) == scenario
        assert mmac._spec.encode(restored) == mmac._spec.encode(scenario)
        a, b = mmac.simulate(scenario.replace(t_final=0.2)), mmac.simulate(restored.replace(t_final=0.2))
        np.testing.assert_array_equal(a.x_p, b.x_p)
        np.testing.assert_array_equal(a.theta_hat, b.theta_hat)


def test_scenario_equality_sees_every_field(helpers):
    scenario = helpers.example1(mmac.DirectMRAC())
    assert scenario == helpers.example1(mmac.DirectMRAC())
    assert scenario != scenario.replace(dt=2e-3)
    assert scenario != helpers.example1(mmac.DirectMRAC(gamma=2.0))


@pytest.mark.parametrize("backend", BACKENDS)
def test_convergence_times_are_the_last_exits_from_the_bands(helpers, backend):
    """With every step recorded, the metrics can be recomputed from the trace."""
    controller = mmac.SecondLevel(models=helpers.EXAMPLE1_MODELS, adaptive=True, alpha_gain=100.0, gamma=5.0)
    scenario = helpers.example1(
        controller, t_final=2.0, record_every=1, parameter_tolerance=0.05, tracking_tolerance=0.01
    )
    result = mmac.simulate(scenario, backend=backend)
    tracking = np.linalg.norm(result.tracking_error, axis=1)
    parameter = np.linalg.norm(result.parameter_error, axis=1)
    band = 0.05 * np.maximum(np.linalg.norm(result.theta_p, axis=1), 1.0)
    for value, outside in (
        (result.metrics.tracking_convergence_time, tracking > 0.01),
        (result.metrics.parameter_convergence_time, parameter > band),
    ):
        assert outside.any() and not outside[-1], "the scenario must enter its bands during the run"
        assert value == result.time[np.flatnonzero(outside)[-1]]
    assert result.metrics.max_tracking_error == pytest.approx(tracking.max(), rel=1e-14)
    # A band that is never left gives 0; one that is never entered gives NaN.
    loose = mmac.simulate(scenario.replace(tracking_tolerance=1e3, parameter_tolerance=1e3), backend=backend)
    assert loose.metrics.tracking_convergence_time == 0.0
    assert loose.metrics.parameter_convergence_time == 0.0
    tight = mmac.simulate(
        scenario.replace(tracking_tolerance=1e-12, parameter_tolerance=1e-12), backend=backend
    )
    assert math.isnan(tight.metrics.tracking_convergence_time)
    assert math.isnan(tight.metrics.parameter_convergence_time)
