"""Samplers of plant parameters (or any vector) for sweeps.

Each returns an array of shape (runs, n) drawn from ``numpy.random.default_rng(seed)`` (PCG64),
so the same seed gives the same draws on every machine and numpy version that keeps PCG64's
stream.

>>> from mmac import sampling
>>> theta = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=4, seed=1)
>>> theta.shape
(4, 2)
>>> bool(((theta >= [0, 0]) & (theta <= [10, 6])).all())
True
"""

from __future__ import annotations

from typing import Tuple

import numpy as np
import numpy.typing as npt

from ..model._validate import fail, integer, vector

__all__ = ["latin_hypercube", "uniform_box"]


def _box(lower: npt.ArrayLike, upper: npt.ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
    low = np.asarray(vector(lower, "lower"), dtype=float)
    high = np.asarray(vector(upper, "upper", len(low)), dtype=float)
    if np.any(low > high):
        i = int(np.argmax(low > high))
        raise fail(f"upper[{i}]", f"expected upper >= lower, got {high[i]} < {low[i]}")
    with np.errstate(over="ignore"):
        wide = ~np.isfinite(high - low)
    if np.any(wide):
        i = int(np.argmax(wide))
        raise fail(
            f"upper[{i}]",
            f"expected a box whose width upper - lower is a finite number, got [{low[i]}, {high[i]}]",
        )
    return low, high


def _runs(runs: int) -> int:
    return integer(runs, "runs", 1)


def uniform_box(lower: npt.ArrayLike, upper: npt.ArrayLike, runs: int, seed: int = 0) -> np.ndarray:
    """``runs`` points drawn independently and uniformly from the box [lower, upper].

    Parameters
    ----------
    lower, upper : array_like, shape (n,)
        Corners of the box (upper >= lower componentwise; equal components are constant).
    runs : int
    seed : int

    Returns
    -------
    numpy.ndarray, shape (runs, n)
    """
    low, high = _box(lower, upper)
    rng = np.random.default_rng(integer(seed, "seed", 0))
    return rng.uniform(low, high, size=(_runs(runs), len(low)))


def latin_hypercube(lower: npt.ArrayLike, upper: npt.ArrayLike, runs: int, seed: int = 0) -> np.ndarray:
    """A Latin hypercube sample of the box: each coordinate's range is cut into ``runs`` equal
    strata and every stratum holds exactly one point (at a uniform position within it), with
    the strata of different coordinates paired by independent random permutations. Covers
    each axis evenly with far fewer points than a grid.

    Returns
    -------
    numpy.ndarray, shape (runs, n)
    """
    low, high = _box(lower, upper)
    count = _runs(runs)
    rng = np.random.default_rng(integer(seed, "seed", 0))
    n = len(low)
    strata = np.stack([rng.permutation(count) for _ in range(n)], axis=1)
    unit = (strata + rng.uniform(size=(count, n))) / count
    result: np.ndarray = low + unit * (high - low)
    return result
