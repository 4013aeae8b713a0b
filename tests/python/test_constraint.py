"""The simplex constraint of the weights: SecondLevel(alpha_constraint="simplex")."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mmac
from mmac import reference
from mmac import signals as sig

MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]


def _scenario(theta_p, **controller_options) -> mmac.Scenario:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mmac.HullWarning)
        return mmac.Scenario(
            plant=mmac.Plant(theta=list(theta_p), x0=[1.0, 0.0]),
            reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
            controller=mmac.SecondLevel(models=MODELS, **controller_options),
            reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
            t_final=6.0,
            record_every=20,
        )


def _in_simplex(alpha: np.ndarray) -> bool:
    return bool(np.all(alpha >= 0.0) and np.allclose(alpha.sum(axis=1), 1.0, atol=1e-12))


def test_the_constraint_keeps_every_recorded_alpha_in_the_simplex() -> None:
    # theta_p outside the hull: the unconstrained law leaves the simplex, the constrained one
    # cannot, and its estimate ends on the hull's boundary.
    outside = (20.0, 3.0)
    free = mmac.simulate(_scenario(outside, alpha_gain=5.0))
    constrained = mmac.simulate(_scenario(outside, alpha_gain=5.0, alpha_constraint="simplex"))
    assert not _in_simplex(free.alpha)
    assert _in_simplex(constrained.alpha)
    assert np.min(constrained.alpha[-1]) == 0.0


def test_an_initial_alpha_outside_the_simplex_is_projected_at_once() -> None:
    result = mmac.simulate(_scenario((5.0, 3.0), alpha0=[1.5, -0.25, -0.25], alpha_constraint="simplex"))
    np.testing.assert_allclose(result.alpha[0], [1.0, 0.0, 0.0], atol=1e-15)
    assert _in_simplex(result.alpha)


def test_inside_the_hull_the_constraint_converges_to_the_same_weights() -> None:
    free = mmac.simulate(_scenario((5.0, 3.0), alpha_gain=5.0))
    constrained = mmac.simulate(_scenario((5.0, 3.0), alpha_gain=5.0, alpha_constraint="simplex"))
    np.testing.assert_allclose(constrained.alpha[-1], free.alpha[-1], atol=1e-3)


@pytest.mark.filterwarnings("ignore::mmac.HullWarning")
@pytest.mark.parametrize("theta_p", [(5.0, 3.0), (20.0, 3.0)])
def test_rust_agrees_with_the_reference(theta_p, assert_agree) -> None:
    scenario = _scenario(theta_p, alpha_gain=5.0, alpha_constraint="simplex").replace(t_final=2.0)
    assert_agree(mmac.simulate(scenario), mmac.simulate(scenario, backend="numpy"))


def test_unknown_constraint_names_the_field() -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac.SecondLevel(models=MODELS, alpha_constraint="box")
    assert info.value.field == "controller.alpha_constraint"


@given(st.lists(st.floats(-5.0, 5.0), min_size=2, max_size=8))
@settings(max_examples=60, deadline=None)
def test_the_reference_projection_is_optimal(values) -> None:
    v = np.array(values)
    p = reference.project_onto_simplex(v)
    assert np.all(p >= 0.0) and p.sum() == pytest.approx(1.0, abs=1e-12)
    # Optimality: v - p lies in the normal cone of the simplex at p.
    for vertex in np.eye(v.size):
        assert (v - p) @ (vertex - p) <= 1e-9
