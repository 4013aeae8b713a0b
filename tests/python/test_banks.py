"""Model banks beyond N = n + 1 and hybrid banks with the differential law."""

from __future__ import annotations

import numpy as np

import mmac
from mmac import placement
from mmac import signals as sig


def _example1(controller: mmac.SecondLevel, t_final: float = 30.0) -> mmac.Scenario:
    return mmac.Scenario(
        plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=controller,
        reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
        t_final=t_final,
        record_every=100,
    )


def test_a_wide_bank_converges_in_theta_hat_with_bounded_alpha() -> None:
    # N = 2n + 1 = 5 fixed models: E is 2 x 4, alpha is not unique, theta_hat is.
    models = np.vstack([placement.box_vertices([-10.0, -10.0], [15.0, 15.0]), [[5.0, -5.0]]])
    result = mmac.simulate(_example1(mmac.SecondLevel(models=models, alpha_gain=5.0)))
    assert np.isfinite(result.metrics.parameter_convergence_time)
    assert result.metrics.final_parameter_error < 0.05
    # The weights move only in the row space of E: they stay bounded, near their start.
    assert np.abs(result.alpha).max() < 2.0
    np.testing.assert_allclose(result.alpha.sum(axis=1), 1.0, atol=1e-12)


def test_a_hybrid_bank_converges() -> None:
    models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
    hybrid = mmac.SecondLevel(models=models, adaptive=[True, False, True], alpha_gain=5.0)
    result = mmac.simulate(_example1(hybrid))
    assert np.isfinite(result.metrics.parameter_convergence_time)
    assert result.metrics.final_parameter_error < 0.05
    # The fixed model keeps its parameters; the adaptive ones move.
    np.testing.assert_array_equal(result.theta_models[:, 1], np.tile(models[1], (result.time.size, 1)))
    assert np.abs(result.theta_models[-1, 0] - models[0]).max() > 1e-3
