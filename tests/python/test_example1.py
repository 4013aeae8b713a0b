"""The paper's Example 1: second level adaptation converges where first level does not.

Plant theta_p = [5, 3] (unstable), reference theta_m = [-24, -8], r = 10 sin t + 5 sin 3t,
models [-10, -10], [15, -10], [5, 15]; t_final 30 s, dt 1e-3, gamma = 1, alpha_gain = 1.

Measured with this engine (parameter_tolerance 0.02, tracking_tolerance 0.01, |theta_p| = 5.83):

=====================  ===========================  ==========================  ================
controller             parameter_convergence_time   final_parameter_error       tracking conv.
=====================  ===========================  ==========================  ================
second level, fixed    20.44 s                      0.031                       13.74 s
second level, adaptive 20.49 s                      0.031                       13.74 s
indirect, theta0 = 0   NaN (never)                  5.675 (97% of |theta_p|)    NaN
=====================  ===========================  ==========================  ================

The margins below: second level within its band before 25 s (measured 20.5 s) with a final
error under 0.1 (measured 0.031); its tracking error in band before 20 s (measured 13.7 s);
first level never in band and its final error above 50% of |theta_p| (measured 97%).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import mmac

MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
THETA_P_NORM = math.hypot(5.0, 3.0)
ALPHA_STAR = np.array([0.192, 0.288, 0.52])  # barycentric coordinates of [5, 3] in MODELS


@pytest.fixture(scope="module")
def runs(helpers):
    def run(controller):
        result = mmac.simulate(helpers.example1(controller, t_final=30.0, dt=1e-3, record_every=10))
        print(f"{controller}: {result.metrics}")
        return result

    return {
        "fixed": run(mmac.SecondLevel(models=MODELS, adaptive=False, gamma=1.0, alpha_gain=1.0)),
        "adaptive": run(mmac.SecondLevel(models=MODELS, adaptive=True, gamma=1.0, alpha_gain=1.0)),
        "first_level": run(mmac.IndirectMRAC(theta0=[0.0, 0.0], gamma=1.0)),
    }


def test_alpha_star_of_example1(helpers):
    np.testing.assert_allclose(helpers.barycentric(MODELS, [5.0, 3.0]), ALPHA_STAR, rtol=1e-12)


@pytest.mark.parametrize("kind", ["fixed", "adaptive"])
def test_second_level_reaches_the_parameter_band(runs, kind):
    result = runs[kind]
    assert result.success
    assert result.time.shape == (3001,)
    metrics = result.metrics
    assert math.isfinite(metrics.parameter_convergence_time)
    assert 0.0 < metrics.parameter_convergence_time < 25.0
    assert metrics.final_parameter_error < 0.1
    # The weights head for alpha*.
    np.testing.assert_allclose(result.alpha[-1], ALPHA_STAR, atol=0.02)


@pytest.mark.parametrize("kind", ["fixed", "adaptive"])
def test_second_level_tracking_error_converges(runs, kind):
    metrics = runs[kind].metrics
    assert math.isfinite(metrics.tracking_convergence_time)
    assert metrics.tracking_convergence_time < 20.0
    assert metrics.final_tracking_error < runs[kind].scenario.tracking_tolerance


def test_first_level_has_not_converged_by_30_seconds(runs):
    metrics = runs["first_level"].metrics
    assert runs["first_level"].success
    assert math.isnan(metrics.parameter_convergence_time)
    assert metrics.final_parameter_error > 0.5 * THETA_P_NORM


def test_second_level_converges_far_sooner_than_first_level(runs):
    first = runs["first_level"]
    for kind in ("fixed", "adaptive"):
        second = runs[kind]
        # At every recorded time after the first seconds, the second level estimate is closer.
        late = second.time >= 2.0
        second_error = np.linalg.norm(second.parameter_error, axis=1)[late]
        first_error = np.linalg.norm(first.parameter_error, axis=1)[late]
        assert np.all(second_error < first_error)
        assert second.metrics.final_parameter_error < 0.05 * first.metrics.final_parameter_error
        assert second.metrics.ise < first.metrics.ise
