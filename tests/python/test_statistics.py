"""The sign-flip test and bootstrap intervals of mmac.experiments.statistics: exact values on
tiny samples, the test's size and power, and the intervals' coverage."""

from __future__ import annotations

import numpy as np
import pytest

from mmac.experiments.statistics import zero_mean_test


def test_exact_enumeration_of_a_tiny_sample() -> None:
    # Three equal positive samples: only "no flip" and "all flipped" reach the observed |mean|.
    assert zero_mean_test([[1.0], [1.0], [1.0]])["p_value"] == pytest.approx(2 / 8)
    # A sample whose mean is zero: every sign pattern is at least as extreme, so p = 1.
    assert zero_mean_test([[1.0], [-1.0]])["p_value"] == 1.0


def test_size_and_power() -> None:
    rng = np.random.default_rng(1)
    null = [zero_mean_test(rng.normal(size=(12, 2)), draws=500, seed=k)["p_value"] for k in range(300)]
    rejected = np.mean(np.asarray(null) <= 0.05)
    assert 0.02 <= rejected <= 0.09  # the nominal 5 %, within sampling error of 300 trials
    shifted = zero_mean_test(rng.normal(loc=1.0, size=(20, 3)))
    assert shifted["p_value"] < 1e-3  # random flips beyond 16 samples: at least 1 / 20001


def test_bootstrap_intervals_cover_the_mean() -> None:
    rng = np.random.default_rng(2)
    covered = []
    for k in range(200):
        result = zero_mean_test(rng.normal(loc=0.3, size=(20, 1)), draws=2000, seed=k)
        covered.append(result["ci_low"][0] <= 0.3 <= result["ci_high"][0])
    assert 0.85 <= np.mean(covered) <= 0.99  # percentile intervals undercover a little at n = 20


def test_bad_samples_are_refused() -> None:
    with pytest.raises(ValueError, match="samples"):
        zero_mean_test([[1.0]])
    with pytest.raises(ValueError, match="samples"):
        zero_mean_test([[1.0], [np.nan]])
    with pytest.raises(ValueError, match="confidence"):
        zero_mean_test([[1.0], [2.0]], confidence=1.0)
