"""mmac with python-control and xarray: a system's companion form has its transfer function
and its simulated output, results become python-control responses and xarray datasets that
round-trip through netCDF, and the notebook reprs show the key numbers."""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np
import pytest

import mmac
from mmac import sampling
from mmac.display import number
from mmac.experiments import example1, example1_controllers
from mmac.interop import companion_form

try:
    import control
except ImportError:  # python-control 0.10 needs Python 3.10
    control = None
needs_control = pytest.mark.skipif(control is None, reason="python-control is not installed")


def _random_system(seed: int, n: int) -> Any:
    rng = np.random.default_rng(seed)
    return control.ss(rng.normal(size=(n, n)), rng.normal(size=(n, 1)), rng.normal(size=(1, n)), [[0.25]])


def _same_transfer_function(a: Any, b: Any) -> None:
    """The same transfer function: equal frequency responses from 1e-2 to 1e4 rad/s (robust to
    the rounding-level coefficients a realization leaves in a numerator)."""
    s = 1j * np.logspace(-2, 4, 61)
    ra = np.array([complex(control.evalfr(a, x)) for x in s])
    rb = np.array([complex(control.evalfr(b, x)) for x in s])
    np.testing.assert_allclose(rb, ra, rtol=1e-8, atol=1e-12 * np.max(np.abs(ra)))


@needs_control
@pytest.mark.parametrize("seed, n", [(0, 2), (1, 3), (2, 4)])
def test_the_companion_form_has_the_systems_transfer_function(seed: int, n: int) -> None:
    sys = _random_system(seed, n)
    form = companion_form(sys)
    companion = control.ss(
        mmac.model.linalg.companion(form.theta), np.eye(n)[:, -1:], form.output[np.newaxis], [[0.25]]
    )
    _same_transfer_function(sys, companion)
    np.testing.assert_allclose(form.transform @ np.asarray(sys.B).ravel(), np.eye(n)[:, -1], atol=1e-12)
    x = np.random.default_rng(seed).normal(size=(5, n))
    np.testing.assert_allclose(form.from_companion(form.to_companion(x)), x, atol=1e-12)


@needs_control
def test_systems_whose_poles_span_decades_still_have_a_companion_form() -> None:
    """The controllability matrix of such a realization has condition 1e15; the PBH test
    does not mistake it for an uncontrollable one."""
    for poles in ([-1.0, -5.0, -25.0, -125.0], [-1.0, -10.0, -100.0, -1000.0]):
        sys = control.tf([1.0], np.poly(poles))
        form = companion_form(sys)
        np.testing.assert_allclose(form.theta, -np.poly(poles)[1:][::-1], rtol=1e-9)
        _same_transfer_function(
            sys,
            control.ss(
                mmac.model.linalg.companion(form.theta), np.eye(4)[:, -1:], form.output[None], [[0.0]]
            ),
        )


@needs_control
def test_a_transfer_function_gives_the_plant_of_its_denominator() -> None:
    plant = mmac.Plant.from_control(control.tf([2.0, 1.0], [1.0, -3.0, -5.0]))  # s^2 - 3 s - 5
    np.testing.assert_allclose(plant.theta_at(0.0), [5.0, 3.0], atol=1e-12)
    assert plant.x0 == (0.0, 0.0)


@needs_control
def test_the_converted_plant_simulates_the_systems_output() -> None:
    """Under mmac's second level controller, the converted plant's states, mapped back by T,
    and its output are python-control's own simulation of the system driven by the same u."""
    sys, x0 = _random_system(0, 2), [0.5, -0.2]
    form = companion_form(sys)
    base = example1(example1_controllers()["second level, adaptive models"], t_final=5.0)
    result = mmac.simulate(base.replace(plant=mmac.Plant.from_control(sys, x0=x0), record_every=1))
    reference = control.forced_response(sys, T=result.time, U=result.u, X0=x0)
    scale = np.max(np.abs(reference.outputs))
    # python-control interpolates u linearly between the records; RK4 sees the true u.
    assert np.max(np.abs(form.output_of(result.x_p, result.u) - reference.outputs)) < 1e-5 * scale
    assert np.max(np.abs(form.from_companion(result.x_p) - reference.states.T)) < 1e-5 * scale


@needs_control
def test_systems_without_a_companion_form_are_refused_naming_sys() -> None:
    cases = [
        (control.ss([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [0.0]], [[1.0, 1.0]], [[0.0]]), "not controllable"),
        (control.ss(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))), "SISO"),
        (control.ss([[0.5]], [[1.0]], [[1.0]], [[0.0]], 0.1), "continuous-time"),
        ([[1.0, 2.0]], "StateSpace or TransferFunction"),
    ]
    for sys, words in cases:
        with pytest.raises(mmac.ConfigurationError, match=words) as caught:
            mmac.Plant.from_control(sys)
        assert caught.value.field == "sys"
    with pytest.raises(mmac.ConfigurationError) as caught:
        companion_form(_random_system(0, 2)).plant(x0=[1.0])
    assert caught.value.field == "x0"


@needs_control
def test_a_reference_model_from_a_system_has_its_poles() -> None:
    assert mmac.ReferenceModel.from_control(control.tf([3.0], [1.0, 8.0, 24.0])).theta == (-24.0, -8.0)


def test_reference_models_from_poles() -> None:
    assert mmac.ReferenceModel.from_poles([-4.0, -6.0]).theta == (-24.0, -10.0)
    np.testing.assert_allclose(mmac.ReferenceModel.from_poles([-2 + 1j, -2 - 1j]).theta, [-5.0, -4.0])
    with pytest.raises(mmac.ConfigurationError, match="conjugate pairs") as caught:
        mmac.ReferenceModel.from_poles([-2 + 1j, -3.0])
    assert caught.value.field == "poles"
    with pytest.raises(mmac.ConfigurationError) as caught:
        mmac.ReferenceModel.from_poles([1.0, -2.0])  # not Hurwitz
    assert caught.value.field == "reference.theta"


@needs_control
def test_a_result_is_a_python_control_response_that_plots(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("matplotlib")
    result = mmac.simulate(example1(example1_controllers()["second level, adaptive models"], t_final=2.0))
    response = result.to_control()
    assert response.output_labels == ["x_p[0]", "x_p[1]", "x_m[0]", "x_m[1]"]
    assert response.input_labels == ["u"]
    np.testing.assert_array_equal(response.outputs[1], result.x_p[:, 1])
    np.testing.assert_array_equal(np.ravel(response.inputs), result.u)
    plot = response.plot()  # python-control's own time response plot
    plot.figure.savefig(tmp_path / "response.png")
    assert (tmp_path / "response.png").stat().st_size > 0
    assert list(response.to_pandas().columns)[:2] == ["time", "u"]


def _netcdf_round_trip(dataset: Any, path: pathlib.Path) -> Any:
    xarray = pytest.importorskip("xarray")
    pytest.importorskip("scipy")
    dataset.to_netcdf(path, engine="scipy")
    return xarray.load_dataset(path, engine="scipy")


def test_a_result_round_trips_through_netcdf(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("xarray")
    result = mmac.simulate(example1(example1_controllers()["second level, adaptive models"], t_final=2.0))
    dataset = result.to_xarray()
    assert dict(dataset.sizes) == {"time": result.time.size, "state": 2, "parameter": 2, "model": 3}
    np.testing.assert_array_equal(dataset["theta_models"].values, result.theta_models)
    assert dataset["time"].attrs["units"] == "s" and dataset.attrs["metrics.ise"] == result.metrics.ise
    assert _netcdf_round_trip(dataset, tmp_path / "run.nc").identical(dataset)


def test_sweeps_and_comparisons_round_trip_through_netcdf(tmp_path: pathlib.Path) -> None:
    pytest.importorskip("xarray")
    plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=6, seed=2)
    base = example1(example1_controllers()["second level, adaptive models"], t_final=1.0)
    models = np.tile(np.array(base.controller.models), (6, 1, 1)) + 0.1
    noisy = base.replace(measurement_noise=mmac.GaussianNoise(std=0.01, seed=1))
    sweep = mmac.sweep(
        noisy, theta_p=plants, seeds=3, overrides={"controller.models": models}, progress=False
    )
    dataset = sweep.to_xarray()
    assert dataset["plant.theta"].dims == ("run", "parameter")
    assert dataset["controller.models"].dims == ("run", "model", "parameter")
    np.testing.assert_array_equal(dataset["ise"].values, sweep.ise)
    assert _netcdf_round_trip(dataset, tmp_path / "sweep.nc").identical(dataset)

    methods = {name: example1(c, t_final=1.0) for name, c in example1_controllers().items()}
    comparison = mmac.compare(methods, theta_p=plants, progress=False)
    stacked = comparison.to_xarray()
    assert list(stacked["method"].values) == list(methods) and stacked["ise"].dims == ("method", "run")
    for i, name in enumerate(methods):
        np.testing.assert_array_equal(stacked["ise"].values[i], comparison.results[name].ise)
    assert _netcdf_round_trip(stacked, tmp_path / "comparison.nc").identical(stacked)


def test_the_notebook_reprs_show_the_key_numbers() -> None:
    base = example1(example1_controllers()["second level, adaptive models"], t_final=2.0)
    assert (
        repr(base) == "Scenario(n=2, constant plant, SecondLevel(N=3, adaptive), t_final=2 s, dt=0.001, rk4)"
    )
    assert "SecondLevel(N=3, adaptive)" in base._repr_html_() and "2000 steps" in base._repr_html_()
    result = mmac.simulate(base)
    page = result._repr_html_()
    assert "completed" in page and number(result.metrics.ise) in page
    assert number(result.metrics.final_parameter_error) in result.metrics._repr_html_()
    assert repr(result.metrics).startswith("Metrics(ise=")
    sweep = mmac.sweep(
        base, theta_p=sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=8, seed=0), progress=False
    )
    page = sweep._repr_html_()
    median = number(sweep.summary()["final_parameter_error"]["q50"])
    assert "8</td>" in page and median in page and "failed" in page
    methods = {name: example1(c, t_final=1.0) for name, c in example1_controllers().items()}
    page = mmac.compare(methods, theta_p=[[5.0, 3.0], [4.0, 2.0]], progress=False)._repr_html_()
    assert all(name in page for name in methods)
