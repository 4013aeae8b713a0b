"""Robustness features: disturbances, actuator lags, robust adaptive laws, switching and tuning.

Each is checked three ways: Rust agrees with the NumPy reference step for step, the
derivative follows its formula at a known state, and the behaviour the theory predicts shows.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import mmac
from mmac import reference
from mmac import signals as sig

MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
R = sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0)


def plant(**extras):
    return mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0], **extras)


def scenario(controller, plant_=None, **changes):
    options = dict(
        plant=plant_ or plant(),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=controller,
        reference_input=R,
        t_final=1.0,
        dt=1e-3,
        record_every=10,
    )
    options.update(changes)
    return mmac.Scenario(**options)


MODIFICATIONS = {
    "sigma": mmac.SigmaModification(0.3),
    "e": mmac.EModification(0.3),
    "projection": mmac.Projection(lower=[-12.0, -11.0], upper=[16.0, 16.0]),
    "dead_zone": mmac.DeadZone(0.02),
}

CONTROLLERS = {
    "direct": lambda **law: mmac.DirectMRAC(gamma=2.0, **law),
    "indirect": lambda **law: mmac.IndirectMRAC(theta0=[0.0, 0.0], gamma=2.0, **law),
    "second_level": lambda **law: mmac.SecondLevel(models=MODELS, adaptive=True, **law),
    "switching": lambda **law: mmac.SwitchingTuning(models=MODELS, adaptive=True, forgetting=0.5, **law),
}

PLANTS = {
    "input_disturbance": plant(input_disturbance=sig.square(1.0, 0.4) * 0.5 + 0.2),
    "state_disturbance": plant(state_disturbance=[0.1, sig.sine(0.3, 2.0)]),
    "first_order_lag": plant(actuator=mmac.FirstOrderLag(0.02)),
    "second_order_lag": plant(actuator=mmac.SecondOrderLag(40.0, 0.6)),
    "everything": plant(
        input_disturbance=-0.3,
        state_disturbance=[0.0, 0.2],
        actuator=mmac.SecondOrderLag(60.0, 1.5),
    ),
}


def assert_backends_agree(s, rtol=1e-9, succeed=True):
    rust, numpy = (
        mmac.simulate(s, raise_on_failure=False),
        mmac.simulate(s, backend="numpy", raise_on_failure=False),
    )
    assert rust.success == numpy.success == succeed, (rust.message, numpy.message)
    for name in (
        "time",
        "x_p",
        "x_m",
        "theta_hat",
        "u",
        "alpha",
        "k",
        "theta_models",
        "e_matrix_min_singular",
    ):
        a, b = getattr(rust, name), getattr(numpy, name)
        if a is None:
            assert b is None, name
            continue
        scale = 1.0 + np.abs(b).max()
        np.testing.assert_allclose(a, b, rtol=0, atol=rtol * scale, err_msg=name)
    if rust.active_model is not None:
        np.testing.assert_array_equal(rust.active_model, numpy.active_model)
    assert rust.switches == numpy.switches
    for name, value in rust.metrics.to_dict().items():
        other = getattr(numpy.metrics, name)
        assert (np.isnan(value) and np.isnan(other)) or abs(value - other) <= rtol * (1.0 + abs(other)), name
    # Log lines print full-precision numbers (the algebraic estimates); switching's are exact.
    assert len(rust.log) == len(numpy.log)
    assert [line for line in rust.log if line.startswith("switching")] == [
        line for line in numpy.log if line.startswith("switching")
    ]
    assert rust.message.split(" = ")[:2] == numpy.message.split(" = ")[:2]  # time and part
    if not succeed:
        assert rust.failure["part"] == numpy.failure["part"]
        assert rust.failure["time"] == numpy.failure["time"]
    return rust


# --------------------------------------------------------------------------- agreement


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
@pytest.mark.parametrize("modification", [None, *sorted(MODIFICATIONS)])
def test_robust_laws_agree_with_the_reference(controller, modification):
    law = {} if modification is None else {"modification": MODIFICATIONS[modification]}
    assert_backends_agree(scenario(CONTROLLERS[controller](**law)))


@pytest.mark.parametrize("controller", sorted(CONTROLLERS))
def test_normalized_laws_agree_with_the_reference(controller):
    law = {"normalized": True, "modification": mmac.SigmaModification(0.1)}
    assert_backends_agree(scenario(CONTROLLERS[controller](**law)))


@pytest.mark.parametrize("perturbation", sorted(PLANTS))
@pytest.mark.parametrize("controller", ["direct", "second_level", "switching"])
def test_perturbed_plants_agree_with_the_reference(perturbation, controller):
    assert_backends_agree(scenario(CONTROLLERS[controller](), PLANTS[perturbation]))


@pytest.mark.parametrize("controller", ["direct", "switching"])
def test_euler_runs_agree_with_the_reference(controller):
    law = {"modification": mmac.EModification(0.2)}
    assert_backends_agree(scenario(CONTROLLERS[controller](**law), PLANTS["everything"], method="euler"))


@pytest.mark.parametrize("controller", ["direct", "second_level", "switching"])
def test_diverging_runs_fail_alike_on_both_backends(controller):
    # A lag this slow destabilises every loop; the bound stops it early.
    s = scenario(
        CONTROLLERS[controller](),
        plant(actuator=mmac.SecondOrderLag(3.0, 0.2)),
        t_final=10.0,
        divergence_bound=50.0,
    )
    rust = assert_backends_agree(s, succeed=False)
    numpy = mmac.simulate(s, backend="numpy", raise_on_failure=False)
    # The same message but for the last digits of the value.
    value = re.compile(r"= [-+0-9.e]+ \(")
    assert value.sub("= V (", rust.message) == value.sub("= V (", numpy.message)
    assert rust.failure["value"] == pytest.approx(numpy.failure["value"], rel=1e-9)


def test_messages_format_numbers_like_the_core():
    # The reference has the core word its failures (_core.divergence), so the two messages are
    # one text: times and values as Rust's {} and the bound as its {:e} write them.
    s = scenario(mmac.DirectMRAC(gamma=0.0), t_final=10.0, dt=1e-2, divergence_bound=258977.5215)
    rust = mmac.simulate(s, raise_on_failure=False)
    numpy = mmac.simulate(s, backend="numpy", raise_on_failure=False)
    assert rust.message.split(":")[0] == numpy.message.split(":")[0]
    assert rust.message == numpy.message and "divergence bound 2.589775215e5" in rust.message


def test_everything_at_once_with_noise_agrees_with_the_reference():
    s = scenario(
        CONTROLLERS["switching"](modification=mmac.EModification(0.2), normalized=True),
        PLANTS["everything"],
        measurement_noise=mmac.GaussianNoise([0.01, 0.05], seed=11),
    )
    assert_backends_agree(s)


# --------------------------------------------------------------------------- the formulas


def loop_at(controller, x_values, plant_=None):
    """The reference's closed loop of ``controller`` with state ``x_values`` written in."""
    system = reference._ClosedLoop(scenario(controller, plant_))
    x = system.initial_state()
    x[: len(x_values)] = x_values
    return system, x


def test_sigma_and_e_modification_derivatives_follow_their_formulas():
    # Direct MRAC, state [x_p | x_m | k]: eps = (x_p - x_m)^T P b, phi = x_p, k0 = (0.5, -1).
    k0 = np.array([0.5, -1.0])
    x_values = [1.0, -2.0, 0.25, 0.5, 2.0, 3.0]
    p_b = mmac.ReferenceModel(theta=[-24.0, -8.0]).p[:, -1]
    x_p, x_m, k = np.array(x_values[:2]), np.array(x_values[2:4]), np.array(x_values[4:])
    eps = (x_p - x_m) @ p_b
    inputs = (np.array([5.0, 3.0]), 0.0, 0.0, np.zeros(2))
    gamma, sigma = 2.0, 0.3
    expected = {
        None: -gamma * eps * x_p,
        "sigma": -gamma * (eps * x_p + sigma * (k - k0)),
        "e": -gamma * (eps * x_p + sigma * abs(eps) * (k - k0)),
    }
    for name, law in [
        (None, None),
        ("sigma", mmac.SigmaModification(sigma)),
        ("e", mmac.EModification(sigma)),
    ]:
        system, x = loop_at(mmac.DirectMRAC(k0=k0, gamma=gamma, modification=law), x_values)
        np.testing.assert_allclose(system.derivative(inputs, x)[4:6], expected[name], rtol=1e-14)
        normalized, x = loop_at(
            mmac.DirectMRAC(k0=k0, gamma=gamma, modification=law, normalized=True), x_values
        )
        np.testing.assert_allclose(
            normalized.derivative(inputs, x)[4:6], expected[name] / (1.0 + x_p @ x_p), rtol=1e-14
        )


def test_dead_zone_and_projection_derivatives_gate_the_law():
    inputs = (np.array([5.0, 3.0]), 0.0, 0.0, np.zeros(2))
    # Indirect MRAC, state [x_p | x_m | x_1 | theta]: e_1 = x_1 - x_p.
    base = [1.0, -2.0, 0.0, 0.0, 1.0, -1.99]
    dead, x = loop_at(mmac.IndirectMRAC(theta0=[0.0, 0.0], modification=mmac.DeadZone(0.02)), base)
    assert np.all(dead.derivative(inputs, x)[6:8] == 0.0)  # |e_1| = 0.01 <= 0.02
    moving, x = loop_at(mmac.IndirectMRAC(theta0=[0.0, 0.0], modification=mmac.DeadZone(0.005)), base)
    assert np.all(moving.derivative(inputs, x)[6:8] != 0.0)
    # theta at the upper face of component 0 and inside for component 1.
    plain, x = loop_at(mmac.IndirectMRAC(theta0=[1.0, 0.0]), [*base, 1.0, 0.0])
    rate = plain.derivative(inputs, x)[6:8]
    upper = 1.0 if rate[0] > 0 else 10.0
    lower = -10.0 if rate[0] > 0 else 1.0
    boxed, x = loop_at(
        mmac.IndirectMRAC(theta0=[1.0, 0.0], modification=mmac.Projection([lower, -5.0], [upper, 5.0])),
        [*base, 1.0, 0.0],
    )
    gated = boxed.derivative(inputs, x)[6:8]
    assert gated[0] == 0.0 and gated[1] == rate[1]


def test_actuator_and_disturbances_enter_the_plant_equation():
    lag = plant(actuator=mmac.FirstOrderLag(0.5), input_disturbance=0.25, state_disturbance=[0.1, -0.2])
    system, x = loop_at(mmac.DirectMRAC(k0=[1.0, 1.0], gamma=0.0), [1.0, 2.0, 1.0, 2.0], lag)
    x[system.layout.actuator] = [0.75]
    inputs = system.inputs(0.0)
    dx = system.derivative(inputs, x)
    u = 1.0 + 2.0 + float(R(0.0))
    # dx_p = A_p x_p + b (u_a + d_u) + d_x with the actuator's output u_a = 0.75, not u.
    np.testing.assert_allclose(dx[:2], [2.0 + 0.1, 5.0 + 6.0 + 0.75 + 0.25 - 0.2])
    np.testing.assert_allclose(dx[system.layout.actuator], [(u - 0.75) / 0.5])


# --------------------------------------------------------------------------- behaviour


def long_disturbed_run(modification):
    """A stable plant, r = 0, a constant input disturbance: no excitation, so the plain law's
    gains drift (the classic bursting precursor)."""
    s = mmac.Scenario(
        plant=mmac.Plant(theta=[-2.0, -3.0], x0=[0.0, 0.0], input_disturbance=0.5),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=mmac.DirectMRAC(gamma=10.0, modification=modification),
        reference_input=0.0,
        t_final=800.0,
        dt=1e-2,
        record_every=100,
    )
    result = mmac.simulate(s)
    assert result.success
    gains = np.linalg.norm(result.k, axis=1)
    return result.time, gains


def test_constant_disturbance_makes_the_plain_law_drift_and_sigma_keeps_it_bounded():
    time, plain = long_disturbed_run(None)
    at = lambda t: np.searchsorted(time, t)  # noqa: E731
    # The plain law keeps growing (like sqrt(t)): doubling and more from 200 s to 800 s.
    assert plain[-1] > 2.0 * plain[at(200.0)] > 1.0
    assert np.all(np.diff(plain[at(100.0) :]) > 0.0)
    _, sigma = long_disturbed_run(mmac.SigmaModification(0.5))
    # sigma-modification settles: nothing after 200 s exceeds what it reached by then.
    assert sigma.max() < 0.01
    assert sigma[at(200.0) :].max() <= sigma[: at(200.0)].max() + 1e-12


def test_projection_keeps_every_adapted_parameter_in_the_box():
    lower, upper = [-4.0, -2.0], [4.0, 2.0]
    free = mmac.simulate(scenario(mmac.DirectMRAC(gamma=50.0), t_final=3.0))
    assert np.any(free.k < np.array(lower)) or np.any(free.k > np.array(upper))  # the box binds
    boxed = mmac.simulate(
        scenario(
            mmac.DirectMRAC(gamma=50.0, modification=mmac.Projection(lower, upper)),
            t_final=3.0,
            record_every=1,
        )
    )
    assert np.all(boxed.k >= np.array(lower)) and np.all(boxed.k <= np.array(upper))
    bank = mmac.simulate(
        scenario(
            mmac.SecondLevel(
                models=MODELS,
                adaptive=[True, False, True],
                gamma=20.0,
                modification=mmac.Projection(-11.0, 16.0),
            ),
            t_final=3.0,
            record_every=1,
        )
    )
    adapted = bank.theta_models[:, [0, 2], :]
    assert adapted.min() >= -11.0 and adapted.max() <= 16.0
    np.testing.assert_array_equal(bank.theta_models[:, 1, :], np.broadcast_to(MODELS[1], (bank.time.size, 2)))


@pytest.mark.parametrize("controller", ["direct", "second_level"])
def test_zero_lag_equals_no_actuator_and_small_lags_converge(controller):
    make = CONTROLLERS[controller]
    bare = mmac.simulate(scenario(make()))
    zero = mmac.simulate(scenario(make(), plant(actuator=mmac.FirstOrderLag(0.0))))
    for name in ("x_p", "theta_hat", "u"):
        np.testing.assert_array_equal(getattr(bare, name), getattr(zero, name))
    # A first-order lag perturbs the loop by O(tau): halving tau halves the deviation.
    deviation = []
    for tau in (0.004, 0.002, 0.001):
        lagged = mmac.simulate(scenario(make(), plant(actuator=mmac.FirstOrderLag(tau))))
        deviation.append(np.abs(lagged.x_p - bare.x_p).max())
    ratios = np.array(deviation[:-1]) / np.array(deviation[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.3)), ratios


@pytest.mark.parametrize("coinciding", [0, 1, 2])
def test_switching_picks_the_model_that_coincides_with_the_plant(coinciding):
    models = np.array(MODELS)
    models[coinciding] = [5.0, 3.0]
    initial = (coinciding + 1) % 3
    s = scenario(
        mmac.SwitchingTuning(models=models, adaptive=False, c1=1.0, c2=1.0, initial_model=initial),
        t_final=5.0,
    )
    result = assert_backends_agree(s)
    assert result.active_model[0] == initial
    settled = result.active_model[result.time >= 1.0]
    assert np.all(settled == coinciding)
    # alpha is the one-hot weight of the model in use, theta_hat its parameters.
    np.testing.assert_array_equal(result.alpha[-1], np.eye(3)[coinciding])
    np.testing.assert_allclose(result.theta_hat[-1], [5.0, 3.0])
    assert result.metrics.final_parameter_error == 0.0


def test_hysteresis_and_dwell_time_reduce_switching():
    def switches(**options):
        s = scenario(
            mmac.SwitchingTuning(models=MODELS, adaptive=True, c1=1.0, c2=0.0, **options), t_final=5.0
        )
        result = mmac.simulate(s)
        return int(np.count_nonzero(np.diff(result.active_model))), result.log[-1]

    eager, _ = switches()
    assert eager > 3
    assert switches(hysteresis=0.5)[0] < eager
    held, log = switches(dwell_time=1.0)
    assert held <= 5 and "switches" in log


def test_tuning_active_adapts_only_the_model_in_use():
    s = scenario(
        mmac.SwitchingTuning(models=MODELS, adaptive=True, tuning="active", dwell_time=10.0), t_final=2.0
    )
    result = assert_backends_agree(s)
    assert np.all(result.active_model == 0)
    assert np.any(result.theta_models[-1, 0] != MODELS[0])
    np.testing.assert_array_equal(result.theta_models[-1, 1:], MODELS[1:])
    everyone = mmac.simulate(
        s.replace(
            controller=mmac.SwitchingTuning(models=MODELS, adaptive=True, tuning="all", dwell_time=10.0)
        )
    )
    assert np.all(everyone.theta_models[-1] != np.array(MODELS))


def test_sweeps_run_robust_scenarios_on_the_scalar_path():
    s = scenario(CONTROLLERS["second_level"](modification=mmac.SigmaModification(0.1)), PLANTS["everything"])
    theta_p = [[5.0, 3.0], [4.0, 2.0], [3.0, 3.5]]
    swept = mmac.sweep(s, theta_p=theta_p, progress=False)
    for i, theta in enumerate(theta_p):
        single = mmac.simulate(
            s.replace(
                plant=mmac.Plant(
                    theta=theta,
                    x0=[1.0, 0.0],
                    **{
                        "input_disturbance": -0.3,
                        "state_disturbance": [0.0, 0.2],
                        "actuator": mmac.SecondOrderLag(60.0, 1.5),
                    },
                )
            )
        )
        assert swept.metrics["ise"][i] == single.metrics.ise


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "build, field",
    [
        (lambda: mmac.FirstOrderLag(-0.1), "plant.actuator.time_constant"),
        (lambda: mmac.SecondOrderLag(10.0, 0.0), "plant.actuator.damping"),
        (lambda: mmac.SecondOrderLag(10.0, -1.0), "plant.actuator.damping"),
        (lambda: mmac.SecondOrderLag(0.0, 0.5), "plant.actuator.natural_frequency"),
        (lambda: mmac.SigmaModification(-1.0), "controller.modification.sigma"),
        (lambda: mmac.EModification(-0.1), "controller.modification.sigma"),
        (lambda: mmac.DeadZone(-0.1), "controller.modification.width"),
        (lambda: mmac.Projection(lower=[0.0, 2.0], upper=[1.0, 1.0]), "controller.modification.lower"),
        (lambda: mmac.Projection(lower=3.0, upper=1.0), "controller.modification.lower"),
        (lambda: mmac.SwitchingTuning(models=MODELS, dwell_time=-1.0), "controller.dwell_time"),
        (lambda: mmac.SwitchingTuning(models=MODELS, hysteresis=-1.0), "controller.hysteresis"),
        (lambda: mmac.SwitchingTuning(models=MODELS, c1=0.0, c2=0.0), "controller.c1"),
        (lambda: mmac.SwitchingTuning(models=MODELS, initial_model=3), "controller.initial_model"),
        (lambda: mmac.SwitchingTuning(models=MODELS, tuning="some"), "controller.tuning"),
        (lambda: mmac.SwitchingTuning(models=MODELS[:1]), "controller.models"),
        (lambda: mmac.GaussianNoise(-0.1, seed=1), "measurement_noise.std[0]"),
        (lambda: plant(actuator="lag"), "plant.actuator"),
        (lambda: plant(state_disturbance=[0.1]), "plant.state_disturbance"),
        (lambda: mmac.DirectMRAC(modification="sigma"), "controller.modification"),
        (lambda: mmac.DirectMRAC(normalized=1), "controller.normalized"),
        # The initial gains k0 = 0 lie outside the box.
        (lambda: scenario(mmac.DirectMRAC(modification=mmac.Projection(1.0, 2.0))), "controller.k0[0]"),
        (
            lambda: scenario(
                mmac.SecondLevel(models=MODELS, adaptive=True, modification=mmac.Projection(-5.0, 20.0))
            ),
            "controller.models[0][0]",
        ),
        # Faster than the step can integrate.
        (
            lambda: scenario(mmac.DirectMRAC(), plant(actuator=mmac.FirstOrderLag(1e-4))),
            "plant.actuator.time_constant",
        ),
    ],
)
def test_bad_input_names_the_field(build, field, in_scenario_of):
    with pytest.raises(mmac.ConfigurationError) as raised:
        in_scenario_of(build())
    assert raised.value.field == field, str(raised.value)


def test_lightly_damped_lags_run_with_rk4_and_the_two_instant_form_takes_sigma():
    s = scenario(mmac.DirectMRAC(), plant(actuator=mmac.SecondOrderLag(1000.0, 0.1)), t_final=0.2)
    assert mmac.simulate(s).success
    algebraic = mmac.SecondLevel(
        models=MODELS,
        adaptive=True,
        estimator=mmac.Algebraic(at=[0.5], pair_spacing=0.2),
        modification=mmac.SigmaModification(0.1),
        normalized=True,
    )
    assert_backends_agree(scenario(algebraic))


def test_switching_sweeps_vary_the_models():
    s = scenario(CONTROLLERS["switching"]())
    models = np.array([MODELS, np.array(MODELS) + 1.0])
    swept = mmac.sweep(s, overrides={"controller.models": models}, progress=False)
    for i in range(2):
        single = mmac.simulate(
            s.replace(controller=mmac.SwitchingTuning(models=models[i], adaptive=True, forgetting=0.5))
        )
        assert swept.metrics["ise"][i] == single.metrics.ise


def test_the_core_refuses_what_python_refuses():
    """The core validates on its own (Rust users, hand-built specifications)."""
    from mmac import _core

    spec = mmac._spec.encode(scenario(mmac.DirectMRAC(modification=mmac.SigmaModification(0.1))))
    spec["controller"]["adaptive_law"]["modification"]["sigma"] = -1.0
    with pytest.raises(mmac.ConfigurationError, match=r"controller\.modification\.sigma"):
        _core.simulate(spec)
    spec = mmac._spec.encode(scenario(mmac.DirectMRAC(), plant(actuator=mmac.SecondOrderLag(10.0, 0.5))))
    spec["plant"]["actuator"]["damping"] = 0.0
    with pytest.raises(mmac.ConfigurationError, match=r"plant\.actuator\.damping"):
        _core.simulate(spec)
    spec = mmac._spec.encode(scenario(mmac.SwitchingTuning(models=MODELS)))
    spec["controller"]["dwell_time"] = -2.0
    with pytest.raises(mmac.ConfigurationError, match=r"controller\.dwell_time"):
        _core.simulate(spec)
    spec = mmac._spec.encode(
        scenario(mmac.DirectMRAC(), plant(actuator=mmac.SecondOrderLag(100.0, 0.5)), method="euler")
    )
    spec["plant"]["actuator"]["natural_frequency"] = 1500.0
    with pytest.raises(mmac.ConfigurationError, match=r"plant\.actuator: "):
        _core.simulate(spec)
    spec = mmac._spec.encode(
        scenario(
            mmac.SecondLevel(
                models=MODELS, adaptive=True, estimator=mmac.Algebraic(at=[0.5], pair_spacing=0.2)
            )
        )
    )
    spec["controller"]["adaptive_law"]["modification"] = {"kind": "dead_zone", "width": 0.1}
    with pytest.raises(mmac.ConfigurationError, match=r"controller\.modification"):
        _core.simulate(spec)


def test_sweep_traces_keep_the_plant_extras():
    s = scenario(CONTROLLERS["second_level"](), PLANTS["everything"])
    swept = mmac.sweep(s, theta_p=[[4.0, 2.0], [3.0, 3.0]], traces=2, progress=False)
    for trace in swept.traces:
        assert trace.scenario.plant.actuator == PLANTS["everything"].actuator
        assert trace.scenario.plant.input_disturbance == PLANTS["everything"].input_disturbance
        np.testing.assert_array_equal(mmac.simulate(trace.scenario).x_p, trace.x_p)


def test_sweep_configs_describe_every_robustness_feature():
    from mmac import sweep_config

    text = """
[sweep]
runs = 3
noise_seed = 5
[scenario]
t_final = 1.0
reference = { theta = [-24.0, -8.0] }
measurement_noise = { std = 0.01, seed = 0 }
[scenario.plant]
theta = [5.0, 3.0]
x0 = [1.0, 0.0]
input_disturbance = [{ kind = "step", t0 = 0.5, amplitude = -1.0 }]
state_disturbance = [0.0, 0.1]
actuator = { kind = "second_order", natural_frequency = 30.0, damping = 0.8 }
[methods.a]
kind = "direct"
modification = { kind = "projection", lower = -50.0, upper = 50.0 }
normalized = true
[methods.b]
kind = "switching"
models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
adaptive = true
dwell_time = 0.1
modification = { kind = "dead_zone", width = 0.01 }
[vary."plant.theta"]
sampler = "uniform_box"
lower = [4.0, 2.0]
upper = [6.0, 4.0]
"""
    config = sweep_config.loads(text)
    scenarios = config.scenarios()
    a, b = scenarios["a"], scenarios["b"]
    assert a.plant.actuator == mmac.SecondOrderLag(30.0, 0.8)
    assert a.controller.modification == mmac.Projection(-50.0, 50.0) and a.controller.normalized
    assert isinstance(b.controller, mmac.SwitchingTuning) and b.controller.dwell_time == 0.1
    assert b.controller.modification == mmac.DeadZone(0.01)
    assert config.noise_seed == 5
    comparison = mmac.compare(
        scenarios, overrides=config.overrides(), seeds=config.noise_seed, progress=False
    )
    assert all(result.metrics["ise"].size == 3 for result in comparison.results.values())

    bad = [
        (text.replace('kind = "dead_zone", width', 'kind = "leak", width'), "methods.b.modification.kind"),
        (
            text.replace("time_constant", "x").replace(
                "natural_frequency = 30.0", "natural_frequency = -1.0"
            ),
            "scenario.plant.actuator.natural_frequency",
        ),
        (text.replace("measurement_noise = { std = 0.01, seed = 0 }\n", ""), "sweep.noise_seed"),
        (text.replace("dwell_time = 0.1", "dwell_time = -0.1"), "methods.b.dwell_time"),
    ]
    for changed, field in bad:
        with pytest.raises(mmac.ConfigurationError) as raised:
            sweep_config.loads(changed)
        assert raised.value.field == field, str(raised.value)


def test_sweep_configs_with_infinite_box_sides_round_trip():
    from mmac import sweep_config

    text = """
[sweep]
runs = 2
[scenario]
t_final = 1.0
plant = { theta = [5.0, 3.0], x0 = [1.0, 0.0] }
reference = { theta = [-24.0, -8.0] }
[methods.a]
kind = "direct"
modification = { kind = "projection", lower = [-inf, -50.0], upper = [inf, 50.0] }
[vary."plant.theta"]
sampler = "values"
values = [[5.0, 3.0], [4.0, 2.0]]
"""
    config = sweep_config.loads(text)
    again = sweep_config.loads(config.to_toml())
    assert again.scenarios()["a"].controller.modification == config.scenarios()["a"].controller.modification
