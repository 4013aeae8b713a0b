"""mmac.placement: hulls, barycentric coordinates, simplices around boxes, random hulls; the
hull warning and the degenerate-simplex check of SecondLevel."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mmac
from mmac import placement

SETTINGS = settings(max_examples=40, deadline=None)


@st.composite
def boxes(draw):
    n = draw(st.integers(1, 4))
    lower = np.array(draw(st.lists(st.floats(-50, 50), min_size=n, max_size=n)))
    width = np.array(draw(st.lists(st.floats(0.01, 30), min_size=n, max_size=n)))
    return lower, lower + width


@given(boxes(), st.integers(0, 2**32 - 1))
@SETTINGS
def test_simplex_around_box_contains_the_whole_box(box, seed) -> None:
    lower, upper = box
    rng = np.random.default_rng(seed)
    vertices = placement.simplex_around_box(lower, upper)
    assert vertices.shape == (lower.size + 1, lower.size)
    points = np.vstack([placement.box_vertices(lower, upper), rng.uniform(lower, upper, (5, lower.size))])
    for point in points:
        assert placement.contains(vertices, point)
    # With a margin the box is strictly inside: every barycentric coordinate is positive.
    loose = placement.simplex_around_box(lower, upper, margin=0.1)
    for point in points:
        assert np.all(placement.barycentric(loose, point) > 1e-9)


@given(st.integers(1, 4), st.integers(0, 2**32 - 1), st.floats(0.1, 10.0))
@SETTINGS
def test_barycentric_coordinates_reproduce_theta(n, seed, spread) -> None:
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-20, 20, n)
    for n_models in (n + 1, n + 3):
        models = placement.random_hull(theta, n_models, rng, spread=spread)
        alpha = placement.barycentric(models, theta)
        assert alpha.shape == (n_models,)
        assert alpha.sum() == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(alpha @ models, theta, atol=1e-8 * (1 + np.abs(theta).max()))
        assert placement.contains(models, theta)


@given(st.integers(1, 4), st.integers(0, 2**32 - 1))
@SETTINGS
def test_contains_agrees_with_the_sign_of_barycentric_coordinates(n, seed) -> None:
    rng = np.random.default_rng(seed)
    simplex = rng.normal(0, 5, (n + 1, n))
    if not placement.affinely_independent(simplex):
        return
    for point in rng.normal(0, 5, (10, n)):
        alpha = placement.barycentric(simplex, point)
        if np.min(alpha) > 1e-6:
            assert placement.contains(simplex, point)
        elif np.min(alpha) < -1e-6:
            assert not placement.contains(simplex, point)


def test_points_outside_a_wide_bank_are_detected() -> None:
    square = placement.box_vertices([0.0, 0.0], [1.0, 1.0])
    assert placement.contains(square, [0.5, 0.5]) and placement.contains(square, [1.0, 1.0])
    assert not placement.contains(square, [1.0 + 1e-6, 0.5])
    assert not placement.contains(square, [-0.2, 0.5])
    # A small bank far from the origin is judged on its own scale.
    far = 1e6 + placement.box_vertices([0.0, 0.0], [1e-3, 1e-3])
    assert placement.contains(far, [1e6 + 5e-4, 1e6 + 5e-4])
    assert not placement.contains(far, [1e6 + 2e-3, 1e6 + 5e-4])


def test_minimum_norm_weights_for_wide_banks() -> None:
    square = placement.box_vertices([-1.0, -1.0], [1.0, 1.0])
    alpha = placement.barycentric(square, [0.0, 0.0])
    np.testing.assert_allclose(alpha, np.full(4, 0.25), atol=1e-12)


def test_box_vertices_are_the_corners() -> None:
    corners = placement.box_vertices([0.0, -1.0, 2.0], [1.0, 1.0, 3.0])
    assert corners.shape == (8, 3)
    assert {tuple(c) for c in corners} == {
        (a, b, c) for a in (0.0, 1.0) for b in (-1.0, 1.0) for c in (2.0, 3.0)
    }


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: placement.box_vertices([0.0, 0.0], [1.0, -1.0]), "upper[1]"),
        (lambda: placement.simplex_around_box([0.0], [1.0, 2.0]), "upper"),
        (lambda: placement.simplex_around_box([0.0], [1.0], margin=-1.0), "margin"),
        (lambda: placement.random_hull([0.0, 0.0], 1), "n_models"),
        (lambda: placement.barycentric([[0.0, 0.0], [1.0, 0.0]], [0.0]), "theta"),
        (lambda: placement.transfer_function([1.0, 2.0, 3.0], m=1), "m"),
        (lambda: placement.coefficient_vector([1.0], [2.0, 1.0]), "transfer_function.denominator"),
        (lambda: placement.coefficient_vector([1.0, 2.0], [1.0, 1.0]), "transfer_function.numerator"),
        (
            lambda: placement.coefficient_alpha_star(
                [([1.0], [1.0, 2.0, 3.0])], ([1.0, 1.0], [1.0, 2.0, 3.0])
            ),
            "models[0]",
        ),
        (
            lambda: placement.coefficient_alpha_star(
                [([1.0], [1.0, 2.0])],
                mmac.TransferFunctionPlant([1.0 + mmac.signals.sine(1.0, 1.0)], [1.0, 2.0]),
            ),
            "plant",
        ),
    ],
)
def test_bad_placement_input_names_the_field(call, field) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        call()
    assert info.value.field == field


def _scenario(theta_p, controller) -> mmac.Scenario:
    return mmac.Scenario(
        plant=mmac.Plant(theta=theta_p, x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=controller,
        t_final=0.1,
    )


MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]


def test_hull_warning_fires_for_a_constant_plant_outside_fixed_models() -> None:
    with pytest.warns(mmac.HullWarning, match="outside the convex hull"):
        _scenario([20.0, 20.0], mmac.SecondLevel(models=MODELS))
    with warnings.catch_warnings():
        warnings.simplefilter("error", mmac.HullWarning)
        _scenario([5.0, 3.0], mmac.SecondLevel(models=MODELS))  # inside
        _scenario([20.0, 20.0], mmac.SecondLevel(models=MODELS, adaptive=True))  # models move
        _scenario([20.0 + mmac.signals.sine(1.0, 1.0), 20.0], mmac.SecondLevel(models=MODELS))


def test_degenerate_fixed_simplex_is_refused(in_scenario_of) -> None:
    collinear = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]
    with pytest.raises(mmac.ConfigurationError) as info:
        in_scenario_of(mmac.SecondLevel(models=collinear))
    assert info.value.field == "controller.models"
    assert "affinely independent" in str(info.value)
    # Adaptive models move, and wide banks (N > n + 1) have non-unique weights by design.
    in_scenario_of(mmac.SecondLevel(models=collinear, adaptive=True))
    in_scenario_of(mmac.SecondLevel(models=[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 1.0]]))


def _example1_with(models, **options) -> mmac.Scenario:
    return mmac.Scenario(
        plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=mmac.SecondLevel(models=models, **options),
        reference_input=mmac.signals.sine(10.0, 1.0) + mmac.signals.sine(5.0, 3.0),
        t_final=2.0,
    )


def test_excitation_scales_with_the_square_of_the_models_distance() -> None:
    # With alpha held at alpha* (theta_hat = theta_p), the plant's trajectory does not depend on
    # where the models are, and e_i is linear in theta_i - theta_p: doubling every distance to
    # theta_p doubles E and multiplies the Gram integral by four.
    theta_p = np.array([5.0, 3.0])
    models = np.array(MODELS)
    alpha_star = placement.barycentric(models, theta_p)
    near = _example1_with(models, alpha0=alpha_star, alpha_gain=0.0)
    far = _example1_with(theta_p + 2.0 * (models - theta_p), alpha0=alpha_star, alpha_gain=0.0)
    assert placement.excitation(far, 2.0) == pytest.approx(4.0 * placement.excitation(near, 2.0), rel=1e-9)


def test_excitation_agrees_between_backends_and_is_zero_for_wide_banks() -> None:
    scenario = _example1_with(MODELS)
    rust = placement.excitation(scenario, 1.0)
    assert rust > 0.0
    assert rust == pytest.approx(placement.excitation(scenario, 1.0, backend="numpy"), rel=1e-9)
    wide = _example1_with(placement.box_vertices([-10.0, -10.0], [15.0, 15.0]))
    # For fixed models e_i(t) = M(t)(theta_i - theta_p), so E(t) = M(t) D with the constant
    # D = [theta_i - theta_N] (2 x 3): the integral D^T (int M^T M) D keeps D's null space.
    assert abs(placement.excitation(wide, 1.0)) < 1e-9


def test_excitation_needs_a_second_level_controller() -> None:
    scenario = _example1_with(MODELS).replace(controller=mmac.IndirectMRAC(theta0=[0.0, 0.0]))
    with pytest.raises(mmac.ConfigurationError) as info:
        placement.excitation(scenario, 1.0)
    assert info.value.field == "scenario.controller"


def test_the_gram_integral_is_returned_only_when_asked() -> None:
    assert mmac.simulate(_example1_with(MODELS)).excitation_gram is None
    gram = mmac.simulate(_example1_with(MODELS).replace(accumulate_excitation=True)).excitation_gram
    assert gram is not None and gram.shape == (2, 2)
    np.testing.assert_allclose(gram, gram.T, rtol=0, atol=0)
    assert np.all(np.linalg.eigvalsh(gram) >= 0.0)


# ------------------------------------------------------------------ coefficient space


@given(boxes(), st.integers(0, 2**32 - 1))
@SETTINGS
def test_the_coefficient_simplex_holds_every_plant_of_its_box(box, seed) -> None:
    """Every transfer function of the box (n + m + 1 coefficients) has convex weights over the
    bank, and they reproduce its coefficients."""
    lower, upper = np.append(box[0], 1.0), np.append(box[1], 2.0)
    size = lower.size  # n + m + 1: m = 1 (n = size - 2) when n >= 2 fits, else m = 0
    m = 1 if size >= 4 else 0
    bank = placement.coefficient_simplex(lower, upper, m=m)
    assert len(bank) == size + 1
    rng = np.random.default_rng(seed)
    c = lower + rng.uniform(0.0, 1.0, size) * (upper - lower)
    plant = placement.transfer_function(c, m)
    np.testing.assert_allclose(placement.coefficient_vector(*plant), c, rtol=0, atol=0)
    weights = placement.coefficient_alpha_star(bank, plant)
    assert weights.min() >= -1e-9
    vectors = np.array([placement.coefficient_vector(*model) for model in bank])
    np.testing.assert_allclose(weights @ vectors, c, atol=1e-9 * (1.0 + np.abs(c).max()))
    np.testing.assert_allclose(weights.sum(), 1.0, atol=1e-12)


def test_alpha_converges_to_the_coefficient_alpha_star() -> None:
    """Identification with a coefficient simplex around a box holding the plant: the
    algebraic estimate is placement.coefficient_alpha_star (the weights of the plant's
    coefficients)."""
    plant = mmac.TransferFunctionPlant([2.0, 6.0], [1.0, 1.0, 2.0])
    bank = placement.coefficient_simplex([1.5, 5.0, 0.5, 1.5], [2.5, 7.0, 1.5, 2.5], m=1)
    scenario = mmac.Scenario(
        plant=plant,
        reference=None,
        controller=mmac.OutputSecondLevel(bank, estimator=mmac.Algebraic(at=[10.0]), control=False),
        reference_input=mmac.signals.sine(1.0, 1.0) + mmac.signals.sine(1.0, 2.3),
        t_final=10.0,
        record_every=1000,
    )
    result = mmac.simulate(scenario)
    np.testing.assert_allclose(result.alpha[-1], placement.coefficient_alpha_star(bank, plant), atol=1e-9)
