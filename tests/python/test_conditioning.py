"""Figure 1's conditioning analysis: E = Phi(t) D against the engine, the placements consistent
with the paper's E^-1, the one-step timing error, and the exactness of a shared integrator."""

from __future__ import annotations

import numpy as np

import mmac
from mmac.experiments import conditioning as cond
from mmac.experiments.design import ALGEBRAIC_MODELS, ALGEBRAIC_THETA_M, ALGEBRAIC_THETA_P
from mmac.experiments.example1 import example1_reference_input

INSTANTS = (0.5, 1.0, 1.5)


def _bank_run(models: np.ndarray) -> mmac.Result:
    """Open loop until 1.5 s (the estimate switches control on only at the end)."""
    return mmac.simulate(
        mmac.Scenario(
            plant=mmac.Plant(theta=list(ALGEBRAIC_THETA_P), x0=[1.0, 0.0]),
            reference=mmac.ReferenceModel(theta=list(ALGEBRAIC_THETA_M)),
            controller=mmac.SecondLevel(models=models.tolist(), estimator=mmac.Algebraic(at=[1.5])),
            reference_input=example1_reference_input(),
            t_final=1.5,
            record_every=1,
        )
    )


def test_e_is_phi_times_the_model_differences() -> None:
    """sigma_min(Phi(t) D) is the engine's recorded sigma_min(E(t)), for two placements."""
    phis, _ = cond.regressor_map(INSTANTS)
    for scale in (1.0, 0.01):
        models = np.asarray(ALGEBRAIC_THETA_P) + scale * (np.asarray(ALGEBRAIC_MODELS) - ALGEBRAIC_THETA_P)
        shape = (models[:-1] - models[-1]).T
        result = _bank_run(models)
        assert result.e_matrix_min_singular is not None
        for k, t in enumerate(INSTANTS[:2]):  # before the estimate at 1.5 s changes nothing yet
            recorded = result.e_matrix_min_singular[int(np.searchsorted(result.time, t - 1e-9))]
            ours = np.linalg.svd(phis[k] @ shape, compute_uv=False).min()
            np.testing.assert_allclose(ours, recorded, rtol=1e-9)


def test_consistent_placements_reproduce_the_papers_entries_and_weights() -> None:
    search = cond.conditioning_search(samples=4000)
    phis, _ = cond.regressor_map(INSTANTS)
    low, high = cond.PAPER_E_INVERSE
    for k, row in enumerate(search["instants"]):
        assert 0.0 < row["share"] < 0.2
        models = np.asarray(row["example"])
        entries = np.abs(np.linalg.inv(phis[k] @ (models[:-1] - models[-1]).T))
        assert entries.max() == np.float64(high) or abs(entries.max() / high - 1.0) < 1e-9
        assert abs(np.log(entries.max() / entries.min() / (high / low))) <= np.log(1.25)
        alpha = mmac.placement.barycentric(models, ALGEBRAIC_THETA_P)
        np.testing.assert_allclose(alpha[0], cond.PAPER_ALPHA1[0], atol=1e-9)
        assert row["spread"][1] < 0.05  # far closer to theta_p than our models (2.5)
    assert search["ours"][0]["e_inverse_entries"][1] < 20.0


def test_the_one_step_timing_error_matches_a_finite_difference() -> None:
    """-h E^-1 de_N/dt against the estimate from E(t) and e_N(t + h), h = 1 ms."""
    h = 1e-3
    models = np.asarray(ALGEBRAIC_MODELS, dtype=float)
    times = (1.0, 1.0 + h)
    phis, states = cond.regressor_map(times)
    shape = (models[:-1] - models[-1]).T
    e_n_later = phis[1] @ (models[-1] - np.asarray(ALGEBRAIC_THETA_P))
    alpha_bar = -np.linalg.solve(phis[0] @ shape, e_n_later)
    alpha_star = mmac.placement.barycentric(models, ALGEBRAIC_THETA_P)[:-1]
    predicted = cond._timing_errors(phis[:1], states[:1], models, h)[0]
    # The prediction is first order in h: the two differ by O(h) relatively.
    np.testing.assert_allclose(alpha_bar - alpha_star, predicted, rtol=5e-3)


def test_a_shared_integrator_gives_the_exact_estimate() -> None:
    search = cond.conditioning_search(samples=2000)
    for models in (None, search["instants"][0]["example"]):
        rows = cond.integration_drift(models)
        assert [r["method"] for r in rows] == ["rk4", "euler", "euler"]
        assert max(r["max_alpha_error"] for r in rows) < 1e-9
