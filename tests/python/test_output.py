"""Second level adaptation from input and output only: transfer-function plants,
identification and output-feedback control, on both backends (docs/output-feedback.md).

The banks here are N = n + m + 2 models whose affine weights reproduce the plant, one of them
negative (the plant lies outside their convex hull; the unconstrained alpha laws do not need
it inside), so their HullWarning is expected and silenced; the experiment's banks
(mmac.experiments.output_feedback) contain their plants."""

from __future__ import annotations

from typing import Any, Dict, Sequence, Tuple

import numpy as np
import pytest

import mmac
from mmac import signals as sig

#: Relative degree 1: 2 (s + 3) / (s^2 - s + 2), unstable (poles 0.5 +- 1.32j), minimum phase.
RD1_NUMERATOR = [2.0, 6.0]
RD1_UNSTABLE = [1.0, -1.0, 2.0]
RD1_STABLE = [1.0, 1.0, 2.0]
RD1_MODELS = [
    ([1.0, 3.0], [1.0, -3.0, 1.0]),
    ([4.0, 10.0], [1.0, 0.0, 4.0]),
    ([1.5, 8.0], [1.0, 1.0, 0.0]),
    ([3.0, 2.0], [1.0, -2.0, 3.0]),
    ([2.5, 7.0], [1.0, -0.5, 1.0]),
]
RD1_REFERENCE = mmac.OutputReferenceModel([1.0, 1.0], [1.0, 3.0, 2.0])
#: Relative degree 2: 1 / (s^2 - 2s + 3), unstable (poles 1 +- 1.41j).
RD2_NUMERATOR = [1.0]
RD2_UNSTABLE = [1.0, -2.0, 3.0]
RD2_MODELS = [
    ([0.5], [1.0, -4.0, 1.0]),
    ([2.0], [1.0, -4.0, 1.0]),
    ([0.5], [1.0, 1.0, 1.0]),
    ([0.5], [1.0, -4.0, 6.0]),
]
RD2_REFERENCE = mmac.OutputReferenceModel([4.0], [1.0, 4.0, 4.0])
EXCITATION = sig.sine(1.0, 1.0) + sig.sine(1.0, 2.3)
pytestmark = pytest.mark.filterwarnings("ignore::mmac.HullWarning")


def coefficients(numerator: Sequence[float], denominator: Sequence[float]) -> np.ndarray:
    return np.array([*numerator, *denominator[1:]], dtype=float)


def alpha_star(models: Sequence[Tuple[Any, Any]], numerator: Sequence[float], denominator: Sequence[float]):
    """The affine weights of the plant's coefficients over the models' (unique here)."""
    matrix = np.vstack([np.array([coefficients(*m) for m in models]).T, np.ones(len(models))])
    target = np.append(coefficients(numerator, denominator), 1.0)
    weights, *_ = np.linalg.lstsq(matrix, target, rcond=None)
    np.testing.assert_allclose(matrix @ weights, target, atol=1e-12)
    return weights


def scenario(
    controller: Any,
    *,
    numerator: Sequence[float] = RD1_NUMERATOR,
    denominator: Sequence[float] = RD1_UNSTABLE,
    reference: Any = RD1_REFERENCE,
    **changes: Any,
) -> mmac.Scenario:
    fields: Dict[str, Any] = dict(
        plant=mmac.TransferFunctionPlant(numerator, denominator),
        reference=reference,
        controller=controller,
        reference_input=EXCITATION,
        t_final=40.0,
        dt=1e-3,
        record_every=100,
    )
    fields.update(changes)
    return mmac.Scenario(**fields)


def second_level(models: Any = RD1_MODELS, **options: Any) -> mmac.OutputSecondLevel:
    options.setdefault("alpha_gain", 10.0)
    options.setdefault("estimator", mmac.Forgetting(0.0))
    return mmac.OutputSecondLevel(models=models, **options)


ARRAYS = (
    "time",
    "x_p",
    "y",
    "u",
    "y_m",
    "output_error",
    "prediction_error",
    "alpha",
    "theta_hat",
    "theta_models",
    "identified_numerator",
    "identified_denominator",
    "plant_numerator",
    "plant_denominator",
)


def assert_backends_agree(s: mmac.Scenario, rtol: float = 1e-9) -> Tuple[Any, Any]:
    rust = mmac.simulate(s, raise_on_failure=False)
    numpy = mmac.simulate(s, backend="numpy", raise_on_failure=False)
    assert isinstance(rust, mmac.OutputResult) and isinstance(numpy, mmac.OutputResult)
    assert rust.success == numpy.success, (rust.message, numpy.message)
    for name in ARRAYS:
        a, b = getattr(rust, name), getattr(numpy, name)
        if b is None:
            assert a is None, name
            continue
        assert a.shape == b.shape, name
        scale = max(float(np.abs(b).max()), 1e-300)
        error = float(np.abs(a - b).max()) / scale
        assert error <= rtol, f"{name}: relative error {error:.3e}"
    for name, value in numpy.metrics.to_dict().items():
        other = getattr(rust.metrics, name)
        if np.isnan(value):
            assert np.isnan(other), name
        else:
            assert abs(other - value) <= rtol * max(abs(value), 1e-12) + 1e-12, (name, other, value)
    assert rust.stats.steps == numpy.stats.steps
    return rust, numpy


# ------------------------------------------------------------------ the two backends agree

CASES: Dict[str, Any] = {
    "identification fixed forgetting": dict(
        controller=second_level(control=False), denominator=RD1_STABLE, reference=None
    ),
    "identification adaptive differential": dict(
        controller=second_level(adaptive=True, gamma=5.0, estimator="differential", control=False),
        denominator=RD1_STABLE,
        reference=None,
    ),
    "identification first level": dict(
        controller=mmac.OutputIndirectMRAC(RD1_MODELS[0], gamma=10.0, control=False),
        denominator=RD1_STABLE,
        reference=None,
    ),
    "control fixed forgetting": dict(controller=second_level()),
    "control hybrid forgetting": dict(
        controller=second_level(
            adaptive=[True, False, True, False, True], gamma=2.0, estimator=mmac.Forgetting(0.1)
        )
    ),
    "control adaptive differential": dict(controller=second_level(adaptive=True, estimator="differential")),
    "control first level": dict(controller=mmac.OutputIndirectMRAC(RD1_MODELS[3], gamma=10.0)),
    "relative degree 2 forgetting": dict(
        controller=second_level(RD2_MODELS),
        numerator=RD2_NUMERATOR,
        denominator=RD2_UNSTABLE,
        reference=RD2_REFERENCE,
    ),
    "relative degree 2 first level": dict(
        controller=mmac.OutputIndirectMRAC(RD2_MODELS[1], gamma=20.0),
        numerator=RD2_NUMERATOR,
        denominator=RD2_UNSTABLE,
        reference=RD2_REFERENCE,
    ),
    "third order, relative degree 2, own filters, x0 and d_u": dict(
        controller=mmac.OutputSecondLevel(
            models=[
                ([1.0, 1.0], [1.0, 1.0, -1.0, 2.0]),
                ([3.0, 4.0], [1.0, 1.0, -1.0, 2.0]),
                ([1.0, 4.0], [1.0, 1.0, -1.0, 2.0]),
                ([1.0, 1.0], [1.0, 4.0, -1.0, 2.0]),
                ([1.0, 1.0], [1.0, 1.0, 2.0, 2.0]),
                ([1.0, 1.0], [1.0, 1.0, -1.0, 5.0]),
            ],
            adaptive=[True, False, False, True, False, False],
            alpha_gain=10.0,
            estimator=mmac.Forgetting(0.1),
            filter=[1.0, 6.0, 11.0, 6.0],
            control_filter=[1.0, 5.0],
        ),
        plant=mmac.TransferFunctionPlant(
            [1.5, 2.0], [1.0, 2.0, 0.5, 3.0], x0=[0.1, 0.0, -0.2], input_disturbance=sig.square(0.2, 3.0)
        ),
        reference=mmac.OutputReferenceModel([2.0, 2.0], [1.0, 4.0, 5.0, 2.0]),
    ),
    "first order": dict(
        controller=mmac.OutputSecondLevel(
            models=[([1.0], [1.0, -2.0]), ([3.0], [1.0, 1.0]), ([2.0], [1.0, -4.0])], alpha_gain=10.0
        ),
        plant=mmac.TransferFunctionPlant([2.0], [1.0, -1.0]),
        reference=mmac.OutputReferenceModel([3.0], [1.0, 3.0]),
    ),
    "the gain projection active": dict(
        controller=mmac.OutputIndirectMRAC(([0.3, 1.0], [1.0, 0.0, 1.0]), gamma=50.0, min_gain=1.5),
    ),
    "identification fixed algebraic at instants": dict(
        controller=second_level(control=False, estimator=mmac.Algebraic(at=[0.0, 1.0, 2.5, 3.5])),
        denominator=RD1_STABLE,
        reference=None,
    ),
    "control adaptive algebraic every step, forgetting memory": dict(
        controller=second_level(
            adaptive=True, gamma=5.0, estimator=mmac.Algebraic(every_step=True, min_singular=1e-6, sigma=0.2)
        )
    ),
    "control hybrid forgetting, noise on y": dict(
        controller=second_level(
            adaptive=[True, False, True, False, True], gamma=2.0, estimator=mmac.Forgetting(0.1)
        ),
        measurement_noise=mmac.GaussianNoise(0.02, seed=5),
    ),
    "identification first level, noise on y": dict(
        controller=mmac.OutputIndirectMRAC(RD1_MODELS[0], gamma=10.0, control=False),
        denominator=RD1_STABLE,
        reference=None,
        measurement_noise=mmac.GaussianNoise(0.05, seed=9),
    ),
    "identification of a time-varying numerator": dict(
        controller=second_level(control=False, adaptive=True, gamma=2.0),
        plant=mmac.TransferFunctionPlant([2.0, 6.0 + sig.sine(1.0, 0.7)], RD1_STABLE),
        reference=None,
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_core_agrees_with_the_reference_step_for_step(case: str) -> None:
    options = dict(CASES[case])
    s = scenario(t_final=4.0, record_every=20, **options)
    rust, _ = assert_backends_agree(s)
    assert rust.success, rust.message
    assert np.ptp(rust.identified_denominator, axis=0).max() > 1e-3  # the estimate moved


def test_euler_and_a_time_varying_plant_agree_too() -> None:
    varying = [1.0, -1.0 + sig.sine(0.3, 0.5), 2.0]
    s = scenario(second_level(adaptive=[True, False, True, False, True]), denominator=varying, t_final=3.0)
    assert_backends_agree(s.replace(method="euler"))
    rust, _ = assert_backends_agree(s)
    assert np.ptp(rust.plant_denominator[:, 1]) > 0.25


# ------------------------------------------------------------------ identification


def test_with_the_true_weights_the_estimate_predicts_y_exactly() -> None:
    """y = theta*^T omega from zero initial states: the identity the second level rests on."""
    weights = alpha_star(RD1_MODELS, RD1_NUMERATOR, RD1_STABLE)
    s = scenario(
        second_level(alpha0=weights, control=False), denominator=RD1_STABLE, reference=None, t_final=10.0
    )
    result = mmac.simulate(s)
    assert np.abs(result.prediction_error).max() <= 1e-9 * np.abs(result.y).max()
    np.testing.assert_allclose(result.alpha, np.tile(weights, (result.time.size, 1)), atol=1e-9)
    np.testing.assert_allclose(result.identified_numerator[-1], RD1_NUMERATOR, rtol=1e-9)


def test_identification_converges_to_the_plant_and_alpha_to_alpha_star() -> None:
    s = scenario(second_level(control=False), denominator=RD1_STABLE, reference=None)
    result = mmac.simulate(s)
    np.testing.assert_allclose(result.identified_numerator[-1], RD1_NUMERATOR, rtol=1e-6)
    np.testing.assert_allclose(result.identified_denominator[-1], RD1_STABLE, rtol=1e-6)
    np.testing.assert_allclose(result.alpha[-1], alpha_star(RD1_MODELS, RD1_NUMERATOR, RD1_STABLE), atol=1e-6)
    assert result.y_m is None and result.output_error is None


def test_second_level_reaches_the_band_several_times_faster_than_one_adaptive_model() -> None:
    """The same plant, input (four sines) and filter; the first level model starts at the
    models' centroid (second level's own starting estimate, alpha = 1/N) and gets the best of
    three gains."""
    rich = EXCITATION + sig.sine(1.0, 0.4) + sig.sine(1.0, 4.0)
    centroid = np.mean([coefficients(*m) for m in RD1_MODELS], axis=0)
    initial = (centroid[:2].tolist(), [1.0, *centroid[2:]])
    common: Dict[str, Any] = dict(denominator=RD1_STABLE, reference=None, t_final=120.0, reference_input=rich)
    first = min(
        mmac.simulate(
            scenario(mmac.OutputIndirectMRAC(initial, gamma=gamma, control=False), **common)
        ).metrics.parameter_convergence_time
        for gamma in (20.0, 50.0, 100.0)
    )
    second = mmac.simulate(
        scenario(second_level(control=False, estimator=mmac.Forgetting(0.1)), **common)
    ).metrics.parameter_convergence_time
    assert np.isfinite(first) and np.isfinite(second)
    assert first > 3.0 * second, (first, second)


def test_the_algebraic_estimator_solves_alpha_star_from_its_memory() -> None:
    """M alpha_bar* = -v holds exactly for fixed models (sum alpha*_i e_i = 0 at every
    instant), so the first well-conditioned instant gives alpha* to rounding; the instant at
    t = 0 (M = 0) is skipped and logged, and alpha holds between instants."""
    weights = alpha_star(RD1_MODELS, RD1_NUMERATOR, RD1_STABLE)
    estimator = mmac.Algebraic(at=[0.0, 5.0], min_singular=1e-9)
    s = scenario(
        second_level(control=False, estimator=estimator), denominator=RD1_STABLE, reference=None, t_final=8.0
    )
    result = mmac.simulate(s)
    assert len(result.log) == 2, result.log
    assert "skipped" in result.log[0] and "estimated algebraically" in result.log[1], result.log
    before, after = result.time < 5.0, result.time >= 5.0
    np.testing.assert_allclose(result.alpha[before], np.full((before.sum(), 5), 0.2), atol=1e-15)
    np.testing.assert_allclose(result.alpha[after], np.tile(weights, (after.sum(), 1)), atol=1e-8)
    np.testing.assert_allclose(result.identified_denominator[-1], RD1_STABLE, rtol=1e-8)
    numpy = mmac.simulate(s, backend="numpy")
    assert len(numpy.log) == 2 and "skipped" in numpy.log[0]


def test_the_algebraic_guard_refuses_a_poorly_excited_memory() -> None:
    """With r = 0 and zero initial states nothing is excited: M stays 0 and every estimate is
    skipped, the weights stay at alpha0."""
    estimator = mmac.Algebraic(every_step=True)
    s = scenario(
        second_level(control=False, estimator=estimator),
        denominator=RD1_STABLE,
        reference=None,
        reference_input=0.0,
        t_final=1.0,
    )
    result = mmac.simulate(s)
    np.testing.assert_allclose(result.alpha, 0.2, rtol=0, atol=1e-15)
    assert result.log == [
        "every_step: alpha estimated algebraically at 0 steps, skipped at 1001 (smallest singular "
        "value of M below min_singular 1e-8)"
    ]


def test_the_algebraic_estimator_controls_the_unstable_plant() -> None:
    s = scenario(second_level(estimator=mmac.Algebraic(at=np.arange(1.0, 40.0, 1.0).tolist())), t_final=40.0)
    result = mmac.simulate(s)
    assert result.output_error is not None
    assert np.abs(result.output_error[result.time >= 30.0]).max() < 1e-6
    np.testing.assert_allclose(
        result.alpha[-1], alpha_star(RD1_MODELS, RD1_NUMERATOR, RD1_UNSTABLE), atol=1e-8
    )


def test_noise_on_y_enters_what_the_loop_sees_not_the_record() -> None:
    """With noise the filters, the errors and u see y + nu: the run changes, and more with more
    noise; y itself stays the plant's output (y = k_p Z_p x_p exactly), and the same seed
    repeats the run bit for bit."""

    def run(std: float, seed: int = 1) -> Any:
        return mmac.simulate(
            scenario(second_level(), t_final=10.0, measurement_noise=mmac.GaussianNoise(std, seed=seed))
        )

    clean = mmac.simulate(scenario(second_level(), t_final=10.0))
    small, large = run(0.001), run(0.05)
    assert np.array_equal(run(0.05).u, large.u) and not np.array_equal(run(0.05, seed=2).u, large.u)
    y_of_state = large.x_p @ np.array(RD1_NUMERATOR[::-1])
    np.testing.assert_allclose(large.y, y_of_state, rtol=1e-12, atol=1e-12)
    deviation = [float(np.abs(r.u - clean.u).max()) for r in (small, large)]
    assert 0.0 < deviation[0] < deviation[1], deviation
    # Still tracking, to about the noise level.
    assert large.output_error is not None
    assert np.abs(large.output_error[large.time >= 8.0]).max() < 0.2


# ------------------------------------------------------------------ control


#: (controller, t_final) per (level, relative degree); first level is slower, and at
#: relative degree 2 much slower (its closed loop excites the estimate weakly).
def _controllers(level: str, relative_degree: int) -> Tuple[Any, float]:
    models = RD1_MODELS if relative_degree == 1 else RD2_MODELS
    if level == "second":
        return second_level(models), 40.0
    if relative_degree == 1:
        return mmac.OutputIndirectMRAC(models[-1], gamma=200.0), 120.0
    return mmac.OutputIndirectMRAC(([1.2], [1.0, -1.5, 2.5]), gamma=1000.0), 300.0


@pytest.mark.parametrize("level", ["second", "first"])
@pytest.mark.parametrize("relative_degree", [1, 2])
def test_the_output_tracks_the_reference_model_with_an_unstable_plant(
    level: str, relative_degree: int
) -> None:
    if relative_degree == 1:
        plant: Dict[str, Any] = dict(
            numerator=RD1_NUMERATOR, denominator=RD1_UNSTABLE, reference=RD1_REFERENCE
        )
    else:
        plant = dict(numerator=RD2_NUMERATOR, denominator=RD2_UNSTABLE, reference=RD2_REFERENCE)
    controller, t_final = _controllers(level, relative_degree)
    result = mmac.simulate(scenario(controller, t_final=t_final, **plant))
    assert result.output_error is not None
    error = np.abs(result.output_error)
    late = error[result.time >= t_final - 10.0].max()
    early = error[result.time <= 10.0].max()
    assert late < 0.05 * early, (late, early)
    if level == "second":
        assert late < 1e-3, late


# ------------------------------------------------------------------ bad input, interop, results

BAD: Dict[str, Tuple[Dict[str, Any], str]] = {
    "non-monic denominator": (dict(denominator=[2.0, -1.0, 2.0]), "plant.denominator[0]"),
    "zero-leading denominator": (dict(denominator=[0.0, 1.0, 2.0]), "plant.denominator[0]"),
    "numerator degree >= n": (dict(numerator=[1.0, 2.0, 3.0]), "plant.numerator"),
    "zero high-frequency gain": (dict(numerator=[0.0, 6.0]), "plant.numerator[0]"),
    "non-minimum-phase plant for control": (dict(numerator=[2.0, -6.0]), "plant.numerator"),
    "relative degree mismatch": (dict(reference=RD2_REFERENCE), "reference"),
    "non-Hurwitz reference": (
        dict(reference=mmac.OutputReferenceModel([1.0, 1.0], [1.0, -3.0, 2.0])),
        "reference.denominator",
    ),
    "non-Hurwitz filter": (dict(controller=second_level(filter=[1.0, -1.0, 1.0])), "controller.filter"),
    "filter of the wrong degree": (dict(controller=second_level(filter=[1.0, 1.0])), "controller.filter"),
    "degenerate hull": (
        dict(controller=second_level([*RD1_MODELS[:4], RD1_MODELS[3]])),
        "controller.models",
    ),
    "model gain of the wrong sign": (
        dict(controller=second_level([*RD1_MODELS[:4], ([-2.5, 7.0], [1.0, -0.5, 1.0])])),
        "controller.models[4].numerator[0]",
    ),
    "model of the wrong degree": (
        dict(controller=second_level([*RD1_MODELS[:4], ([7.0], [1.0, -0.5, 1.0])])),
        "controller.models[4].numerator",
    ),
    "control without a reference model": (dict(reference=None), "reference"),
    "state-feedback reference model": (dict(reference=mmac.ReferenceModel([-2.0, -3.0])), "reference"),
    "state-feedback controller": (dict(controller=mmac.SecondLevel([[1.0, 2.0], [3.0, 4.0]])), "controller"),
    "negative forgetting": (
        dict(controller=second_level(estimator=mmac.Forgetting(-1.0))),
        "controller.estimator.sigma",
    ),
    "the two-instant algebraic form": (
        dict(controller=second_level(estimator=mmac.Algebraic(at=[1.0], pair_spacing=0.5), adaptive=True)),
        "controller.estimator.pair_spacing",
    ),
    "algebraic instants outside the run": (
        dict(controller=second_level(estimator=mmac.Algebraic(at=[100.0]))),
        "controller.estimator.at",
    ),
    "negative algebraic memory": (
        dict(controller=second_level(estimator=mmac.Algebraic(at=[1.0], sigma=-0.1))),
        "controller.estimator.sigma",
    ),
    "non-positive gain bound": (dict(controller=second_level(min_gain=0.0)), "controller.min_gain"),
    "noise of two components": (
        dict(measurement_noise=mmac.GaussianNoise([0.1, 0.2])),
        "measurement_noise.std",
    ),
    "negative noise": (dict(measurement_noise=mmac.GaussianNoise(-0.1)), "measurement_noise.std[0]"),
    "a gain bound above the plant's gain": (
        dict(controller=second_level(min_gain=5.0)),
        "controller.min_gain",
    ),
    "a time-varying high-frequency gain": (
        dict(plant=mmac.TransferFunctionPlant([2.0 + sig.sine(1.0, 0.5), 6.0], RD1_UNSTABLE)),
        "plant.numerator[0]",
    ),
    "time-varying zeros under control": (
        dict(plant=mmac.TransferFunctionPlant([2.0, 6.0 + sig.sine(1.0, 0.5)], RD1_UNSTABLE)),
        "plant.numerator[1]",
    ),
    "a reference model for identification only": (
        dict(controller=second_level(control=False)),
        "reference",
    ),
    "a controller filter for identification only": (
        dict(controller=second_level(control=False, control_filter=[1.0]), reference=None),
        "controller.control_filter",
    ),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_names_the_field(case: str) -> None:
    changes, field = BAD[case]
    with pytest.raises(mmac.ConfigurationError) as caught:
        scenario(**{"controller": second_level(), **changes})
    assert caught.value.field == field, caught.value


def test_a_plant_outside_the_fixed_models_hull_warns() -> None:
    far = mmac.TransferFunctionPlant([20.0, 60.0], [1.0, 10.0, 20.0])
    with pytest.warns(mmac.HullWarning, match="outside the convex hull"):
        scenario(second_level(), plant=far, t_final=1.0)
    with pytest.warns(mmac.HullWarning, match="N >= n \\+ m \\+ 2 = 5"):
        scenario(second_level(RD1_MODELS[:2]), t_final=1.0)


def test_identification_takes_a_non_minimum_phase_plant() -> None:
    s = scenario(
        second_level([([n[0], -n[1]], d) for n, d in RD1_MODELS], control=False),
        numerator=[2.0, -6.0],
        denominator=RD1_STABLE,
        reference=None,
        t_final=2.0,
    )
    result = mmac.simulate(s.replace(t_final=40.0))
    np.testing.assert_allclose(result.identified_numerator[-1], [2.0, -6.0], rtol=1e-6)


def test_a_plant_from_python_control() -> None:
    control = pytest.importorskip("control")
    plant = mmac.TransferFunctionPlant.from_control(control.tf([4.0, 12.0], [2.0, -2.0, 4.0]))
    assert plant.numerator_signals[0].offset == 2.0 and plant.n == 2 and plant.relative_degree == 1
    np.testing.assert_allclose(plant.coefficients_at(0.0)[1], RD1_UNSTABLE)
    state_space = control.ss(control.tf(RD1_NUMERATOR, RD1_UNSTABLE))
    again = mmac.TransferFunctionPlant.from_control(state_space)
    np.testing.assert_allclose(again.coefficients_at(0.0)[0], RD1_NUMERATOR, rtol=1e-12)
    # In other coordinates the numerator's cancelled leading coefficients are round-off.
    transform = np.array([[1.0, 0.3], [0.2, 1.0]])
    rd2 = control.ss(control.tf(RD2_NUMERATOR, RD2_UNSTABLE))
    moved = control.similarity_transform(rd2, transform)
    plant2 = mmac.TransferFunctionPlant.from_control(moved)
    assert plant2.m == 0 and plant2.relative_degree == 2
    np.testing.assert_allclose(plant2.coefficients_at(0.0)[1], RD2_UNSTABLE, atol=1e-12)


def test_results_as_a_table_and_a_figure() -> None:
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    result = mmac.simulate(scenario(second_level(), t_final=2.0))
    table = result.to_pandas()
    assert {"y", "u", "y_m", "output_error", "alpha[4]", "identified_denominator[2]"} <= set(table.columns)
    assert len(table) == result.time.size
    figure = result.plot()
    assert len(figure.axes) == 3
    assert "OutputResult(completed" in repr(result)
    assert "transfer-function" in repr(result.scenario)
    assert "W_m" in result.scenario._repr_html_()


def test_a_diverging_run_says_where() -> None:
    """The unstable plant in open loop (identification only) grows like e^(t/2) until it
    passes the bound: both backends stop at the same step and name the same component."""
    s = scenario(second_level(control=False), reference=None, t_final=30.0, divergence_bound=1e3)
    rust = mmac.simulate(s, raise_on_failure=False)
    numpy = mmac.simulate(s, backend="numpy", raise_on_failure=False)
    assert not rust.success and rust.failure is not None and numpy.failure is not None
    assert rust.failure["part"] == numpy.failure["part"] and rust.failure["part"].startswith("x_p[")
    assert rust.failure["time"] == numpy.failure["time"] < 30.0
    assert rust.message.startswith(f"simulation diverged at t = {rust.failure['time']}")
    with pytest.raises(mmac.IntegrationError):
        mmac.simulate(s)


def test_the_documented_experiment_shows_what_findings_says() -> None:
    """``mmac.experiments.output_feedback`` (findings section 8): second level reaches the band
    first on both plants, in identification and with control, and tracks to 1e-9."""
    from mmac.experiments.output_feedback import identification_comparison, output_comparison, output_table

    for runs in (output_comparison(), identification_comparison()):
        for plant in ("relative degree 1", "relative degree 2"):
            second, first = (r for r in runs if r.plant == plant)
            assert second.level.startswith("second") and first.level.startswith("first")
            t_second = second.result.metrics.parameter_convergence_time
            t_first = first.result.metrics.parameter_convergence_time
            assert t_second < 12.0, (plant, t_second)
            assert np.isnan(t_first) or t_first > 1.5 * t_second, (plant, t_first, t_second)
            if second.result.output_error is not None:
                assert np.abs(second.result.output_error[-100:]).max() < 1e-9
    assert output_table(runs).count("\n") == 5


def test_sigma_modification_keeps_the_estimates_bounded_under_a_bounded_disturbance() -> None:
    """A square-wave input disturbance of amplitude 0.5 on the unstable relative degree 1 plant,
    first level and adaptive second level with sigma-modification: the estimates and the
    output error stay bounded over 200 s, and both backends agree on the robust law."""
    disturbed = mmac.TransferFunctionPlant(
        RD1_NUMERATOR, RD1_UNSTABLE, input_disturbance=sig.square(0.5, 7.0)
    )
    leak = mmac.SigmaModification(0.5)
    controllers = [
        mmac.OutputIndirectMRAC(RD1_MODELS[3], gamma=50.0, modification=leak),
        second_level(adaptive=True, gamma=5.0, estimator=mmac.Forgetting(0.5), modification=leak),
    ]
    for controller in controllers:
        s = scenario(controller, plant=disturbed, t_final=200.0)
        result = mmac.simulate(s)
        assert result.output_error is not None
        late = result.time >= 100.0
        assert np.abs(result.identified_denominator).max() < 20.0
        assert np.abs(result.identified_numerator).max() < 20.0
        # Bounded and not growing (measured: 1.6 and 0.37 over the last 100 s).
        assert np.abs(result.output_error[late]).max() < 1.5 * np.abs(result.output_error[~late]).max() < 5.0
        assert_backends_agree(s.replace(t_final=3.0))
    with pytest.raises(mmac.ConfigurationError) as caught:
        second_level(modification=mmac.DeadZone(0.1))
    assert caught.value.field == "controller.modification"
