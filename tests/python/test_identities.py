"""Identities of the theory that the simulated trajectories must satisfy to round-off.

With alpha* the barycentric coordinates of theta_p in the models (``sum alpha*_i theta_i =
theta_p``, ``sum alpha*_i = 1``) and every model started at x_p(0):

* fixed models: ``eps = sum alpha*_i e_i`` obeys ``d eps/dt = A_m eps`` with ``eps(0) = 0``, so
  eps stays 0; the alpha law ``d alpha_bar/dt = -g E^T (E alpha_bar + e_N) = -g E^T sum alpha_i
  e_i`` then vanishes at alpha = alpha*: alpha stays alpha* and theta_hat stays theta_p;
* adaptive models: ``phi = sum alpha*_i theta_i - theta_p`` and eps obey ``d eps/dt = A_m eps +
  b phi^T x_p``, ``d phi/dt = -gamma (eps^T P b) x_p`` from (0, 0), so ``sum alpha*_i theta_i(t) =
  theta_p`` for all t, whatever alpha does;
* with theta_hat = theta_p the control is the ideal one and x_p follows x_m exactly.

Each identity test is paired with a control run showing the quantity does move when the
premise is removed, so a trivially frozen engine would fail.
"""

from __future__ import annotations

import numpy as np
import pytest

import mmac
from mmac import signals as sig

THETA_P_3 = np.array([1.0, -2.0, 0.5])
OFFSETS_3 = np.array([[4.0, 0.0, 0.0], [0.0, 6.0, 0.0], [0.0, 0.0, 3.0], [-3.0, -2.0, -1.0]])


def _case(helpers, n):
    """(plant theta, reference theta, models, alpha*) for n = 2 (Example 1) or n = 3."""
    if n == 2:
        theta_p = np.array(helpers.EXAMPLE1_PLANT_THETA)
        theta_m = np.array(helpers.EXAMPLE1_REFERENCE_THETA)
        models = np.array(helpers.EXAMPLE1_MODELS)
    else:
        theta_p = THETA_P_3
        theta_m = helpers.hurwitz_theta([-1.0, -2.0, -3.0])
        models = THETA_P_3 + OFFSETS_3
    alpha_star = helpers.barycentric(models, theta_p)
    assert np.all(alpha_star > 0.0), "theta_p must lie inside the hull of the models"
    assert not np.allclose(alpha_star, 1.0 / len(models)), "alpha* must differ from the uniform start"
    return theta_p, theta_m, models, alpha_star


def _scenario(helpers, n, controller, **changes):
    theta_p, theta_m, _, _ = _case(helpers, n)
    x0 = [1.0, 0.0] if n == 2 else [1.0, -0.5, 0.25]
    fields = dict(
        plant=mmac.Plant(theta=list(theta_p), x0=x0),
        reference=mmac.ReferenceModel(theta=theta_m),
        controller=controller,
        reference_input=helpers.example1_reference_input(),
        t_final=10.0,
        dt=1e-3,
        record_every=10,
    )
    fields.update(changes)
    return mmac.Scenario(**fields)


@pytest.mark.parametrize("n", [2, 3])
def test_fixed_models_alpha_stays_at_alpha_star(helpers, n):
    theta_p, _, models, alpha_star = _case(helpers, n)
    controller = mmac.SecondLevel(models=models, adaptive=False, alpha_gain=5.0, alpha0=alpha_star)
    result = mmac.simulate(_scenario(helpers, n, controller))
    assert np.max(np.abs(result.alpha - alpha_star)) <= 1e-10
    np.testing.assert_allclose(
        result.theta_hat,
        np.broadcast_to(theta_p, result.theta_hat.shape),
        rtol=0,
        atol=1e-10 * np.abs(theta_p).max(),
    )
    # Control: from the uniform start, the same law does move alpha.
    uniform = mmac.simulate(
        _scenario(helpers, n, controller.__class__(models=models, adaptive=False, alpha_gain=5.0))
    )
    assert np.max(np.abs(uniform.alpha - uniform.alpha[0])) > 1e-2


@pytest.mark.parametrize("backend", ["rust", "numpy"])
def test_fixed_models_alpha_star_identity_on_both_backends(helpers, backend):
    theta_p, _, models, alpha_star = _case(helpers, 2)
    controller = mmac.SecondLevel(models=models, adaptive=False, alpha_gain=5.0, alpha0=alpha_star)
    result = mmac.simulate(_scenario(helpers, 2, controller, t_final=2.0), backend=backend)
    assert np.max(np.abs(result.alpha - alpha_star)) <= 1e-11
    assert np.max(np.abs(result.theta_hat - theta_p)) <= 1e-11 * np.abs(theta_p).max()


@pytest.mark.parametrize("n", [2, 3])
def test_adaptive_models_keep_theta_p_as_the_alpha_star_combination(helpers, n):
    theta_p, _, models, alpha_star = _case(helpers, n)
    controller = mmac.SecondLevel(models=models, adaptive=True, gamma=10.0, alpha_gain=1.0)
    result = mmac.simulate(_scenario(helpers, n, controller))
    assert result.theta_models.shape == (result.time.size, n + 1, n)
    combination = np.einsum("i,kij->kj", alpha_star, result.theta_models)
    error = np.max(np.abs(combination - theta_p)) / np.abs(theta_p).max()
    assert error <= 1e-9
    # The models themselves moved a lot, so the identity is not satisfied by standing still.
    assert np.max(np.abs(result.theta_models - models)) > 0.5


def test_adaptive_identity_fails_with_a_time_varying_plant(helpers):
    """The identity needs a constant theta_p; with theta_p(t) varying the combination lags it.
    This shows the identity test above can fail."""
    _, _, models, alpha_star = _case(helpers, 2)
    controller = mmac.SecondLevel(models=models, adaptive=True, gamma=2.0)
    scenario = _scenario(helpers, 2, controller)
    scenario = scenario.replace(plant=mmac.Plant(theta=[5.0, 3.0 + sig.sine(1.0, 0.5)], x0=[1.0, 0.0]))
    result = mmac.simulate(scenario)
    combination = np.einsum("i,kij->kj", alpha_star, result.theta_models)
    assert np.max(np.abs(combination - result.theta_p)) > 1e-3


@pytest.mark.parametrize("adaptive", [False, True])
@pytest.mark.parametrize("n", [2, 3])
def test_alpha_fixed_at_alpha_star_gives_perfect_tracking(helpers, n, adaptive):
    _, _, models, alpha_star = _case(helpers, n)
    controller = mmac.SecondLevel(models=models, adaptive=adaptive, alpha_gain=0.0, alpha0=alpha_star)
    result = mmac.simulate(_scenario(helpers, n, controller))
    np.testing.assert_allclose(
        result.alpha, np.broadcast_to(alpha_star, result.alpha.shape), rtol=0, atol=1e-15
    )
    scale = np.abs(result.x_m).max()
    assert scale > 0.1
    assert np.max(np.abs(result.tracking_error)) <= 1e-9 * scale
    assert result.metrics.max_tracking_error <= 1e-9 * scale
    assert result.metrics.tracking_convergence_time == 0.0
    # Control: the uniform weights (theta_hat != theta_p) do not track perfectly.
    uniform = mmac.simulate(
        _scenario(helpers, n, mmac.SecondLevel(models=models, adaptive=adaptive, alpha_gain=0.0))
    )
    assert np.max(np.abs(uniform.tracking_error)) > 1e-3


def test_ideal_direct_gains_give_perfect_tracking(helpers):
    """Direct MRAC with k = theta_m - theta_p and gamma = 0 is the ideal control as well."""
    theta_p, theta_m, _, _ = _case(helpers, 2)
    result = mmac.simulate(_scenario(helpers, 2, mmac.DirectMRAC(k0=theta_m - theta_p, gamma=0.0)))
    assert np.max(np.abs(result.tracking_error)) <= 1e-9 * np.abs(result.x_m).max()
    np.testing.assert_allclose(result.theta_hat, np.broadcast_to(theta_p, result.theta_hat.shape), rtol=1e-15)


@pytest.mark.parametrize("controller", ["direct", "indirect", "fixed", "adaptive", "hybrid"])
def test_result_fields_are_consistent(helpers, controller):
    scenario = helpers.random_scenario(3, controller, seed=21, t_final=3.0)
    result = mmac.simulate(scenario)
    np.testing.assert_array_equal(result.tracking_error, result.x_p - result.x_m)
    np.testing.assert_array_equal(result.parameter_error, result.theta_hat - result.theta_p)
    np.testing.assert_array_equal(
        result.theta_p, np.broadcast_to(scenario.plant.theta_at(0.0), result.theta_p.shape)
    )
    theta_m = np.array(scenario.reference.theta)
    r = scenario.reference_input(result.time)
    if controller == "direct":
        assert result.alpha is None and result.theta_models is None
        np.testing.assert_allclose(
            result.theta_hat, theta_m - result.k, rtol=0, atol=1e-14 * np.abs(theta_m).max()
        )
        np.testing.assert_allclose(
            result.u, np.einsum("kj,kj->k", result.k, result.x_p) + r, rtol=1e-12, atol=1e-12
        )
        return
    assert result.k is None
    n_models = 1 if controller == "indirect" else 4
    assert result.alpha.shape == (result.time.size, n_models)
    np.testing.assert_allclose(result.alpha.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    if controller == "indirect":
        np.testing.assert_array_equal(result.alpha, 1.0)
    np.testing.assert_allclose(
        result.theta_hat, np.einsum("ki,kij->kj", result.alpha, result.theta_models), rtol=1e-12, atol=1e-12
    )
    expected_u = np.einsum("kj,kj->k", theta_m - result.theta_hat, result.x_p) + r
    np.testing.assert_allclose(result.u, expected_u, rtol=1e-10, atol=1e-10 * np.abs(result.u).max())
    # Fixed models never move; adaptive ones do (hybrid: exactly the adaptive ones).
    moved = np.max(np.abs(result.theta_models - result.theta_models[0]), axis=(0, 2)) > 0.0
    expected_moved = {
        "indirect": [True],
        "fixed": [False] * 4,
        "adaptive": [True] * 4,
        "hybrid": helpers.hybrid_mask(4),
    }[controller]
    np.testing.assert_array_equal(moved, expected_moved)
