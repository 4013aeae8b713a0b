"""The algebraic second level estimator (fixed models): E(t) alpha_bar = -e_N(t)."""

from __future__ import annotations

import numpy as np
import pytest

import mmac
from mmac import placement
from mmac import signals as sig

EXAMPLE1_MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]


def _scenario(
    estimator,
    *,
    models=EXAMPLE1_MODELS,
    theta_p=(5.0, 3.0),
    theta_m=(-24.0, -8.0),
    controller=None,
    **changes,
):
    n = len(theta_p)
    x0 = np.zeros(n)
    x0[0] = 1.0
    fields = dict(
        plant=mmac.Plant(theta=list(theta_p), x0=x0),
        reference=mmac.ReferenceModel(theta=list(theta_m)),
        controller=controller or mmac.SecondLevel(models=models, estimator=estimator),
        reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
        t_final=2.0,
        dt=1e-3,
        record_every=50,
    )
    fields.update(changes)
    return mmac.Scenario(**fields)


def test_one_estimate_recovers_the_true_weights() -> None:
    result = mmac.simulate(_scenario(mmac.Algebraic(at=[0.5])))
    alpha_star = placement.barycentric(EXAMPLE1_MODELS, [5.0, 3.0])
    after = result.time >= 0.5
    np.testing.assert_allclose(result.alpha[after], np.tile(alpha_star, (after.sum(), 1)), atol=1e-6)
    np.testing.assert_allclose(result.theta_hat[after], [[5.0, 3.0]] * after.sum(), atol=1e-5)
    assert any("t = 0.5: alpha estimated" in line for line in result.log)


def test_third_order_plant_and_wide_banks() -> None:
    theta_m = (-6.0, -11.0, -6.0)
    theta_p = (1.0, -2.0, 0.5)
    rng = np.random.default_rng(3)
    for n_models in (4, 7):  # n + 1 and 2n + 1 (then alpha is not unique, theta_hat is)
        models = placement.random_hull(theta_p, n_models, rng, spread=2.0)
        scenario = _scenario(
            mmac.Algebraic(at=[1.0]), models=models, theta_p=theta_p, theta_m=theta_m, t_final=1.5
        )
        result = mmac.simulate(scenario)
        after = result.time >= 1.0
        np.testing.assert_allclose(result.theta_hat[after], [theta_p] * after.sum(), atol=1e-6)
        np.testing.assert_allclose(result.alpha[after].sum(axis=1), 1.0, atol=1e-12)


def test_no_feedback_before_the_first_estimate() -> None:
    scenario = _scenario(mmac.Algebraic(at=[1.0]))
    result = mmac.simulate(scenario)
    before = result.time < 1.0
    r = scenario.reference_input(result.time[before])
    np.testing.assert_allclose(result.u[before], r, rtol=0, atol=1e-12)
    # The unstable plant drifts open loop, then the estimate-based control takes over.
    assert np.abs(result.u[~before] - scenario.reference_input(result.time[~before])).max() > 1.0


def test_the_guard_skips_ill_conditioned_instants_and_says_so() -> None:
    result = mmac.simulate(_scenario(mmac.Algebraic(at=[0.0, 1.0], min_singular=1e6)))
    assert len(result.log) == 2
    assert all("skipped" in line for line in result.log)
    assert "t = 0" in result.log[0]  # E(0) = 0: all models start at x_p(0)
    np.testing.assert_allclose(result.alpha, 1.0 / 3.0)  # alpha0 held, never replaced
    np.testing.assert_allclose(
        result.u, _scenario(mmac.Algebraic(at=[1.0])).reference_input(result.time), atol=1e-12
    )


@pytest.mark.parametrize(
    "estimator",
    [
        mmac.Algebraic(at=[0.0, 0.25, 0.7, 1.5]),
        mmac.Algebraic(every_step=True),
        mmac.Algebraic(at=[0.3], every_step=True),
    ],
)
def test_rust_agrees_with_the_reference(estimator, assert_agree) -> None:
    scenario = _scenario(estimator, t_final=2.0, record_every=7)
    rust = mmac.simulate(scenario)
    numpy = mmac.simulate(scenario, backend="numpy")
    assert_agree(rust, numpy)
    assert len(rust.log) == len(numpy.log)


def test_the_papers_simulation_with_documented_models() -> None:
    # theta_m = [-1, -3], theta_p = [2, 1]; the paper does not give its three models, so take a
    # triangle around theta_p; estimates at t = 0.5, 1 and 1.5 in three separate runs.
    models = [[0.0, 0.0], [4.0, 0.0], [2.0, 3.0]]
    alpha_star = placement.barycentric(models, [2.0, 1.0])
    for instant in (0.5, 1.0, 1.5):
        scenario = _scenario(
            mmac.Algebraic(at=[instant]),
            models=models,
            theta_p=(2.0, 1.0),
            theta_m=(-1.0, -3.0),
            t_final=4.0,
            record_every=10,
        )
        result = mmac.simulate(scenario)
        after = result.time >= instant
        np.testing.assert_allclose(result.alpha[after][0], alpha_star, atol=1e-6)
        # After the switch the plant follows the reference model: e_c decays like A_m's modes.
        assert np.linalg.norm(result.tracking_error[-1]) < np.linalg.norm(result.tracking_error[after][0])


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: mmac.Algebraic(at=[1.0, 0.5]), "controller.estimator.at"),
        (lambda: mmac.Algebraic(at=[]), "controller.estimator.at"),
        (lambda: mmac.Algebraic(at=[float("nan")]), "controller.estimator.at[0]"),
        (lambda: mmac.Algebraic(at=[1.0], min_singular=0.0), "controller.estimator.min_singular"),
        (
            lambda: mmac.SecondLevel(
                models=EXAMPLE1_MODELS, adaptive=True, estimator=mmac.Algebraic(at=[1.0])
            ),
            "controller.estimator",
        ),
        (lambda: mmac.SecondLevel(models=EXAMPLE1_MODELS, estimator="quadratic"), "controller.estimator"),
        (lambda: _scenario(mmac.Algebraic(at=[3.0])), "controller.estimator.at"),
        (lambda: _scenario(mmac.Algebraic(at=[-0.1])), "controller.estimator.at"),
        # The memory's forgetting factor is the input-output form's; state feedback keeps none.
        (lambda: _scenario(mmac.Algebraic(at=[1.0], sigma=0.1)), "controller.estimator.sigma"),
    ],
)
def test_bad_estimator_input_names_the_field(build, field, in_scenario_of) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        in_scenario_of(build())
    assert info.value.field == field


def test_the_core_validates_the_estimator_too() -> None:
    spec = mmac._spec.encode(_scenario(mmac.Algebraic(at=[0.5])))
    spec["controller"]["estimator"]["at"] = [1.0, 0.5]
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac._core.simulate(spec)
    assert info.value.field == "controller.estimator.at"
    spec["controller"]["estimator"] = {"kind": "newton"}
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac._core.simulate(spec)
    assert info.value.field == "controller.estimator.kind"


def _adaptive(estimator, **changes):
    # A high model gain moves the models enough by t = 1 s for a well-conditioned pair; later
    # instants would let the open-loop plant (u = r until the estimate) grow too far.
    controller = mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=20.0, estimator=estimator)
    return _scenario(estimator, controller=controller, **changes)


def test_the_two_instant_form_recovers_the_true_weights_of_adaptive_models() -> None:
    # Sum alpha*_i theta_i(t) = theta_p for adaptive models from identical initial states, so
    # [Phi(t1) - Phi(t2)] alpha_bar = theta_N(t2) - theta_N(t1) (this sign, not the other).
    result = mmac.simulate(_adaptive(mmac.Algebraic(at=[1.0], pair_spacing=0.8), t_final=3.0))
    alpha_star = placement.barycentric(EXAMPLE1_MODELS, [5.0, 3.0])
    after = result.time >= 1.0
    np.testing.assert_allclose(result.alpha[after], np.tile(alpha_star, (after.sum(), 1)), atol=1e-6)
    np.testing.assert_allclose(result.theta_hat[-1], [5.0, 3.0], atol=1e-5)
    assert "Phi(t1) - Phi(t2)" in result.log[0]


def test_the_two_instant_form_agrees_with_the_reference(assert_agree) -> None:
    estimator = mmac.Algebraic(at=[1.0, 1.5], pair_spacing=0.8)
    scenario = _adaptive(estimator, t_final=2.0, record_every=9)
    rust, numpy = mmac.simulate(scenario), mmac.simulate(scenario, backend="numpy")
    assert_agree(rust, numpy)
    assert len(rust.log) == len(numpy.log) == 2


def test_the_guard_skips_a_pair_whose_models_have_barely_moved() -> None:
    estimator = mmac.Algebraic(at=[0.9], pair_spacing=0.01, min_singular=1e-2)
    result = mmac.simulate(_adaptive(estimator, t_final=1.0))
    assert len(result.log) == 1 and "skipped" in result.log[0]


def test_the_two_instant_form_needs_every_model_adaptive(in_scenario_of) -> None:
    # Sum alpha*_i theta_i(t) = theta_p holds only when all models adapt: fixed models make
    # Phi(t1) - Phi(t2) vanish, a hybrid bank gives wrong weights without any warning.
    for adaptive in (False, [True, False, True]):
        with pytest.raises(mmac.ConfigurationError) as info:
            in_scenario_of(
                mmac.SecondLevel(
                    models=EXAMPLE1_MODELS,
                    adaptive=adaptive,
                    estimator=mmac.Algebraic(at=[1.0], pair_spacing=0.5),
                )
            )
        assert info.value.field == "controller.estimator"
    spec = mmac._spec.encode(_adaptive(mmac.Algebraic(at=[1.0], pair_spacing=0.5)))
    spec["controller"]["adaptive"] = [True, False, True]
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac._core.simulate(spec)
    assert info.value.field == "controller.estimator"


def test_an_ill_conditioned_e_is_solved_as_accurately_as_numpy() -> None:
    # The paper's open-loop unstable plant, estimated late: E grows ill-conditioned (nalgebra's
    # SVD lost up to 1e-4 here; the core's Jacobi SVD stays at NumPy's accuracy).
    models = [[0.0, 0.0], [4.0, 0.0], [2.0, 3.0]]
    for instant in (4.0, 6.0, 8.0):
        scenario = _scenario(
            mmac.Algebraic(at=[instant]),
            models=models,
            theta_p=(2.0, 1.0),
            theta_m=(-1.0, -3.0),
            t_final=instant,
            record_every=10,
        )
        estimates = [mmac.simulate(scenario, backend=b).alpha[-1] for b in ("rust", "numpy")]
        for estimate in estimates:
            np.testing.assert_allclose(estimate, [1 / 3, 1 / 3, 1 / 3], atol=1e-7)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: mmac.Algebraic(at=[1.0], pair_spacing=0.0), "controller.estimator.pair_spacing"),
        (lambda: mmac.Algebraic(at=[0.2], pair_spacing=0.5), "controller.estimator.pair_spacing"),
        (
            lambda: mmac.Algebraic(at=[1.0], every_step=True, pair_spacing=0.5),
            "controller.estimator.every_step",
        ),
    ],
)
def test_bad_pair_spacing_names_the_field(build, field, in_scenario_of) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        in_scenario_of(build())
    assert info.value.field == field
