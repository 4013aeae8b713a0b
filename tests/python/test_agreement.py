"""The Rust core agrees with the NumPy reference step for step (same RK4/Euler, same dt).

Every comparison runs at least 2000 steps and requires ``max|rust - numpy| / max|numpy|`` of
1e-9 or less on every recorded array, metric and status (``assert_agree`` in conftest.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mmac
from mmac import reference
from mmac import signals as sig

CONTROLLERS = ("direct", "indirect", "fixed", "adaptive", "hybrid")
ORDERS = (1, 2, 3, 5)


@pytest.mark.parametrize("theta_kind", ["constant", "time_varying"])
@pytest.mark.parametrize("n", ORDERS)
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_controller_and_order_agrees_with_reference(helpers, assert_agree, controller, n, theta_kind):
    scenario = helpers.random_scenario(n, controller, seed=100 + n, time_varying=theta_kind == "time_varying")
    assert scenario.n_steps >= 2000
    both = helpers.run_both(scenario)
    assert both.rust.success, both.rust.message
    assert_agree(both.rust, both.numpy)
    # A meaningful comparison: the run moved the adaptive parts away from their start.
    if controller == "direct":
        assert np.ptp(both.rust.k, axis=0).max() > 1e-6
    elif controller != "fixed":
        assert np.ptp(both.rust.theta_models, axis=0).max() > 1e-6
    if controller in ("fixed", "adaptive", "hybrid"):
        assert np.ptp(both.rust.alpha, axis=0).max() > 1e-6


@pytest.mark.parametrize(("n", "n_models"), [(1, 3), (2, 2), (2, 4), (3, 5), (4, 3), (2, 7)])
def test_model_banks_of_any_size_agree_with_reference(helpers, assert_agree, n, n_models):
    """N other than n + 1: the core may compile special loops for some (n, N) and use a generic
    one for the rest; every size must give the reference's trajectory."""
    rng = np.random.default_rng(10 * n + n_models)
    base = helpers.random_scenario(n, "adaptive", seed=n_models)
    theta_p = np.array([s.offset for s in base.plant.theta])
    models = theta_p + rng.normal(0.0, 3.0, (n_models, n))
    alpha0 = rng.uniform(0.5, 1.0, n_models)
    controller = mmac.SecondLevel(
        models=models,
        adaptive=helpers.hybrid_mask(n_models),
        gamma=2.0,
        alpha_gain=3.0,
        alpha0=alpha0 / alpha0.sum(),
    )
    both = helpers.run_both(base.replace(controller=controller))
    assert both.rust.alpha.shape == (both.rust.time.size, n_models)
    assert_agree(both.rust, both.numpy)


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_euler_agrees_with_reference(helpers, assert_agree, controller, n):
    scenario = helpers.random_scenario(n, controller, seed=7, method="euler", t_final=3.0)
    both = helpers.run_both(scenario)
    assert both.rust.stats.rhs_evaluations == both.rust.stats.steps == 3000
    assert_agree(both.rust, both.numpy)


@pytest.mark.parametrize("method", ["rk4", "euler"])
def test_euler_and_rk4_are_really_different_methods(helpers, method):
    """Guards the Euler comparison above: a method switch that is ignored would pass it."""
    scenario = helpers.random_scenario(2, "adaptive", seed=3, method=method)
    other = scenario.replace(method="euler" if method == "rk4" else "rk4")
    a, b = mmac.simulate(scenario), mmac.simulate(other)
    assert helpers.relative_error(a.x_p, b.x_p) > 1e-6


TIME_VARYING_PLANTS = {
    "sine": [5.0, 3.0 + sig.sine(1.0, 0.5)],
    # A period of 0.5 s puts a switch every 250 steps, exactly on the step grid.
    "square": [5.0 + sig.square(2.0, 0.5), 3.0],
    "table": [5.0 + sig.table([0.0, 0.5, 1.0, 1.5], [0.0, 2.0, -1.0, 1.0]), 3.0],
    "piecewise": [5.0, 3.0 + sig.piecewise([0.25, 0.75, 1.25], [0.0, 1.5, -1.0])],
    "step_and_cosine": [5.0 - sig.step(0.5, 2.0), 3.0 + sig.cosine(0.5, 2.0, 0.3)],
}


# Each waveform with a different controller (the order matrix above already runs every
# controller with a sinusoidal theta_p); the jumps of square and step with two of them.
TIME_VARYING_CASES = [
    ("sine", "indirect"),
    ("square", "adaptive"),
    ("square", "direct"),
    ("table", "hybrid"),
    ("piecewise", "indirect"),
    ("step_and_cosine", "fixed"),
    ("step_and_cosine", "direct"),
]


@pytest.mark.parametrize(("plant", "controller"), TIME_VARYING_CASES)
def test_time_varying_plant_agrees_with_reference(helpers, assert_agree, plant, controller):
    models = np.array(helpers.EXAMPLE1_MODELS)
    scenario = helpers.example1(
        helpers.make_controller(controller, 2, models, theta0=[0.0, 0.0]),
        plant_theta=TIME_VARYING_PLANTS[plant],
        t_final=2.0,
        record_every=5,
    )
    both = helpers.run_both(scenario)
    assert_agree(both.rust, both.numpy)
    # theta_p really varies in the recorded trace, as the signal says it should.
    expected = np.column_stack([reference.evaluate_signal(s, both.rust.time) for s in scenario.plant.theta])
    np.testing.assert_allclose(both.rust.theta_p, expected, rtol=1e-12, atol=1e-12)
    assert np.ptp(both.rust.theta_p, axis=0).max() > 0.5


@pytest.mark.parametrize(
    ("t_final", "record_every"),
    [
        (2.0, 7),  # 2000 steps, not a multiple of 7: the last step is recorded off the grid
        (2.0, 1),
        (2.0, 2000),
        (2.0, 3000),  # more than the number of steps: only t = 0 and the last step
        (2.001, 10),
    ],
)
def test_record_grid_agrees_with_reference(helpers, assert_agree, t_final, record_every):
    scenario = helpers.random_scenario(2, "hybrid", seed=11, t_final=t_final, record_every=record_every)
    both = helpers.run_both(scenario)
    assert_agree(both.rust, both.numpy)
    n_steps = scenario.n_steps
    expected_records = n_steps // record_every + 1 + (1 if n_steps % record_every else 0)
    assert both.rust.time.shape == (expected_records,)
    assert both.rust.time[-1] == pytest.approx(t_final, rel=1e-12)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_non_identity_q_and_reference_x0_agree(helpers, assert_agree, controller):
    q = np.array([[3.0, 0.5, -0.2], [0.5, 1.0, 0.1], [-0.2, 0.1, 0.5]])
    assert np.min(np.linalg.eigvalsh(q)) > 0.0
    scenario = helpers.random_scenario(
        3, controller, seed=5, q=q, reference_x0=[0.5, -0.3, 0.2], record_every=3
    )
    both = helpers.run_both(scenario)
    assert_agree(both.rust, both.numpy)
    np.testing.assert_array_equal(both.rust.x_m[0], [0.5, -0.3, 0.2])
    # x_m(0) is used: the same run with the default x_m(0) = x_p(0) gives another x_m.
    default = mmac.simulate(scenario.replace(reference=mmac.ReferenceModel(theta=scenario.reference.theta)))
    assert helpers.relative_error(both.rust.x_m, default.x_m) > 1e-6
    if controller != "fixed":
        # P enters only the adaptive laws, so Q changes the parameter trajectories.
        scenario_q_only = scenario.replace(
            reference=mmac.ReferenceModel(theta=scenario.reference.theta, x0=scenario.reference.x0)
        )
        q_only = mmac.simulate(scenario_q_only)
        assert helpers.relative_error(both.rust.theta_hat, q_only.theta_hat) > 1e-8


def test_failed_run_agrees_with_reference(helpers, assert_agree):
    """A diverging run: same failure time and part, same partial trace (relative to its size)."""
    scenario = helpers.example1(mmac.DirectMRAC(gamma=0.0), t_final=5.0, record_every=7)
    both = helpers.run_both(scenario, raise_on_failure=False)
    assert not both.rust.success and not both.numpy.success
    assert_agree(both.rust, both.numpy)
    assert both.rust.failure["time"] == both.numpy.failure["time"]
    assert both.rust.failure["part"] == both.numpy.failure["part"]


@pytest.mark.parametrize("method", ["rk4", "euler"])
@pytest.mark.parametrize(
    ("omega", "t_final", "dt"),
    [(1.0, 1000.0, 1e-3), (50.0, 100.0, 1e-3), (1000.0, 10.0, 1e-3), (3.0, 2000.0, 1e-2)],
)
def test_signals_inside_the_step_loop_match_exact_evaluation(omega, t_final, dt, method):
    """Long runs: the signal values the core uses at the step times (recorded theta_p, and u,
    which equals r here) stay at the conditioning of sin(omega t + phase) however the core
    computes them (it may advance oscillators incrementally).

    With k = 0 and gamma = 0 the control is u = k^T x_p + r = r exactly; the plant stays stable.
    """
    theta = -3.0 + sig.sine(1.0, omega, 0.3) + sig.cosine(0.5, 1.7 * omega, -1.0)
    r = sig.sine(2.0, 0.9 * omega, 1.0) + sig.cosine(1.0, 0.2 * omega) - 0.5
    scenario = mmac.Scenario(
        plant=mmac.Plant(theta=[-2.0, theta], x0=[0.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=mmac.DirectMRAC(gamma=0.0),
        reference_input=r,
        t_final=t_final,
        dt=dt,
        record_every=7,
        method=method,
    )
    result = mmac.simulate(scenario)
    eps = np.finfo(float).eps
    for values, signal, frequency in ((result.theta_p[:, 1], theta, 1.7 * omega), (result.u, r, 0.9 * omega)):
        exact = reference.evaluate_signal(signal, result.time)
        amplitude = sum(abs(k) for k, _ in signal.terms)
        bound = amplitude * (4.0 * eps * (frequency * t_final + 1.0) + 1e-13)
        assert np.max(np.abs(values - exact)) <= bound


# --------------------------------------------------------------------------- signals


def _signal_cases():
    """(name, signal, times) with the boundaries of each primitive among the times."""
    dense = np.linspace(-3.0, 13.0, 1601)
    knots = np.array([0.0, 0.5, 2.0, 3.25, 7.0])
    knot_times = np.concatenate([knots, np.nextafter(knots, -np.inf), np.nextafter(knots, np.inf), dense])
    period = 2.0
    half_periods = np.arange(-6, 30) * (period / 2.0)
    square_times = np.concatenate(
        [half_periods, np.nextafter(half_periods, -np.inf), np.nextafter(half_periods, np.inf), dense]
    )
    odd_period = 0.3
    odd_half_periods = np.arange(-6, 60) * (odd_period / 2.0)
    return [
        ("constant", sig.constant(2.5), dense),
        ("sine", sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0), dense),
        ("sine_phase", sig.sine(2.0, 0.7, 1.1), dense),
        ("cosine", sig.cosine(3.0, 2.0, -0.4), dense),
        ("square", sig.square(1.5, period), square_times),
        ("square_phase", sig.square(1.0, period, math.pi / 3.0), square_times),
        ("square_odd_period", sig.square(1.0, odd_period), np.concatenate([odd_half_periods, dense])),
        (
            "step",
            sig.step(2.0, 3.0),
            np.concatenate([[2.0, np.nextafter(2.0, -np.inf), np.nextafter(2.0, np.inf)], dense]),
        ),
        ("step_at_zero", sig.step(0.0), np.array([-1e-300, -0.0, 0.0, 5e-324, 1.0])),
        ("table", sig.table(knots, [1.0, -2.0, 0.5, 4.0, 3.0]), knot_times),
        ("table_single_point", sig.table([1.0], [7.0]), np.array([-1.0, 1.0, 2.0])),
        ("piecewise", sig.piecewise(knots, [1.0, -2.0, 0.5, 4.0, 3.0]), knot_times),
        (
            "sum_of_everything",
            1.0
            + sig.sine(1.0, 2.0)
            - 0.5 * sig.square(2.0, 1.0)
            + sig.step(1.0)
            + 2.0 * sig.table([0.0, 4.0], [0.0, 1.0])
            - sig.piecewise([1.0, 3.0], [2.0, -2.0]),
            dense,
        ),
    ]


SIGNAL_CASES = _signal_cases()


@pytest.mark.parametrize(("name", "signal", "times"), SIGNAL_CASES, ids=[c[0] for c in SIGNAL_CASES])
def test_signal_evaluation_agrees_with_reference(name, signal, times):
    rust = signal(times)
    numpy = reference.evaluate_signal(signal, times)
    assert rust.shape == times.shape
    discontinuous = any(kind in name for kind in ("square", "step", "piecewise", "constant"))
    if discontinuous:
        # Pure comparisons and sums of exact values: must be bitwise equal, also at the jumps.
        np.testing.assert_array_equal(rust, numpy)
    else:
        scale = abs(signal.offset) + sum(abs(k) for k, _ in signal.terms)
        np.testing.assert_allclose(rust, numpy, rtol=1e-13, atol=1e-14 * scale)


def test_signal_boundary_values_follow_the_documented_semantics():
    # Step: 0 before t0, 1 from t0 on.
    step = sig.step(2.0, 3.0)
    assert step(np.nextafter(2.0, -np.inf)) == 0.0
    assert step(2.0) == 3.0
    # Square: +1 on the first half of each period, -1 on the second.
    square = sig.square(1.0, 2.0)
    np.testing.assert_array_equal(
        square([0.0, 0.5, 0.999, 1.0, 1.5, 2.0, 3.0, 4.0, -0.5]),
        [1.0, 1.0, 1.0, -1.0, -1.0, 1.0, -1.0, 1.0, -1.0],
    )
    # A phase of pi shifts by half a period.
    np.testing.assert_array_equal(sig.square(1.0, 2.0, math.pi)([0.0, 1.0, 1.5]), [-1.0, 1.0, 1.0])
    # Table: exact knot values, linear between, flat outside.
    table = sig.table([0.0, 1.0, 3.0], [2.0, -1.0, 4.0])
    np.testing.assert_array_equal(table([-5.0, 0.0, 1.0, 3.0, 10.0]), [2.0, 2.0, -1.0, 4.0, 4.0])
    np.testing.assert_allclose(table([0.5, 2.0]), [0.5, 1.5], rtol=1e-15)
    # Piecewise: values[k] on [times[k], times[k+1]), values[0] before, last after.
    piecewise = sig.piecewise([0.0, 1.0, 3.0], [2.0, -1.0, 4.0])
    np.testing.assert_array_equal(
        piecewise([-5.0, 0.0, 0.99, 1.0, 2.9, 3.0, 1e9]), [2.0, 2.0, 2.0, -1.0, -1.0, 4.0, 4.0]
    )


def test_signal_call_keeps_the_shape_of_its_argument():
    r = sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0)
    value = r(0.5)
    assert isinstance(value, float)
    assert value == pytest.approx(10.0 * math.sin(0.5) + 5.0 * math.sin(1.5), rel=1e-14)
    grid = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    values = r(grid)
    assert values.shape == (3, 4)
    np.testing.assert_allclose(values, reference.evaluate_signal(r, grid), rtol=1e-13, atol=1e-13)
    assert r([0.0, 0.25]).shape == (2,)
    assert r(np.arange(10.0)[::3]).shape == (4,)  # a non-contiguous view
