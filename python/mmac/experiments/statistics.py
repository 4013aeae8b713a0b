"""Tests over independent runs (noise seeds) without distributional tables.

A claim such as "the weight error noise causes is zero-mean" is a statement about a mean over
noise realisations. Each seed gives one sample (a time average over a window of one run); the
seeds are independent, the samples within a run are not. :func:`zero_mean_test` asks whether
the mean of such samples is zero with a sign-flip test (exact for up to 16 samples,
Monte-Carlo beyond) and gives bootstrap confidence intervals of the mean; both need nothing but
NumPy and are reproducible (a fixed generator seed).
"""

from __future__ import annotations

import itertools
from typing import Any, Dict

import numpy as np

__all__ = ["zero_mean_test"]

#: Above this many samples the sign flips are drawn at random rather than enumerated.
_EXACT_UP_TO = 16


def _flips(count: int, draws: int, rng: np.random.Generator) -> np.ndarray:
    """Sign patterns, shape (F, count): all 2^count, or ``draws`` random ones plus the identity."""
    if count <= _EXACT_UP_TO:
        return np.array(list(itertools.product((1.0, -1.0), repeat=count)))
    random = rng.choice((1.0, -1.0), size=(draws, count))
    return np.vstack([np.ones(count), random])


def zero_mean_test(
    samples: Any, *, confidence: float = 0.95, draws: int = 20000, seed: int = 0
) -> Dict[str, Any]:
    """Whether independent vector ``samples`` (shape (S, p)) have mean zero.

    The statistic is the squared norm of the sample mean; under the null hypothesis (each
    sample's distribution symmetric about zero) flipping the sign of any sample leaves the
    distribution unchanged, so the p-value is the share of sign patterns whose statistic is at
    least the observed one (the observed pattern included, so p > 0).

    Returns
    -------
    dict
        ``samples`` (S), ``mean`` (p,), ``p_value``, ``ci_low`` and ``ci_high`` (p,): the
        percentile bootstrap interval of each component's mean at ``confidence``, from
        ``draws`` resamples of the S samples.
    """
    x = np.atleast_2d(np.asarray(samples, dtype=float))
    if x.ndim != 2 or x.shape[0] < 2 or not np.all(np.isfinite(x)):
        raise ValueError(f"samples: expected at least 2 finite rows, got shape {np.shape(samples)}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence: expected a fraction in (0, 1), got {confidence!r}")
    rng = np.random.default_rng(seed)
    count = x.shape[0]
    observed = float(np.sum(x.mean(axis=0) ** 2))
    flips = _flips(count, draws, rng)
    flipped = np.sum((flips @ x / count) ** 2, axis=1)
    # A relative tolerance: the identity pattern must count itself despite rounding.
    p_value = float(np.mean(flipped >= observed * (1.0 - 1e-12)))
    means = x[rng.integers(0, count, size=(draws, count))].mean(axis=1)
    tail = 0.5 * (1.0 - confidence)
    return {
        "samples": count,
        "mean": x.mean(axis=0).tolist(),
        "p_value": p_value,
        "ci_low": np.quantile(means, tail, axis=0).tolist(),
        "ci_high": np.quantile(means, 1.0 - tail, axis=0).tolist(),
    }
