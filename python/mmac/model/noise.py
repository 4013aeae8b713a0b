"""Measurement noise: the controller and every identifier see ``x_p + nu`` instead of ``x_p``.

``nu`` is Gaussian, drawn once per integration step and held over that step's RK4 stages (so
an RK4 step sees one measurement, as a sampled sensor would), from a seeded generator: the
same seed gives bit-identical runs, on either backend.

The generator is xoshiro256++ seeded by SplitMix64 (the Rust crate ``rand_xoshiro``, with the
same algorithm re-implemented here for :mod:`mmac.reference`), and normals come from the
Box-Muller transform: for two successive 64-bit outputs a, b, with u = 1 - (a >> 11) 2^-53
and v = (b >> 11) 2^-53, the pair sqrt(-2 ln u) (cos 2 pi v, sin 2 pi v); components take
the values in order.

>>> import mmac
>>> noise = mmac.GaussianNoise(std=0.01, seed=3)
>>> noise.std_for(2)
[0.01, 0.01]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, List, Sequence, Tuple, Union

import numpy as np

from ._validate import fail, float_array

__all__ = ["GaussianNoise", "NoiseStream", "derive_seed"]

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15


def _splitmix64(state: int) -> Tuple[int, int]:
    """One SplitMix64 step: the new state and the output."""
    state = (state + _GOLDEN) & _MASK
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return state, z ^ (z >> 31)


def derive_seed(base: int, run: int) -> int:
    """The seed of run ``run`` of a sweep with base seed ``base``: the (run + 1)-th output of
    SplitMix64 started at ``base`` (so neighbouring runs get unrelated streams)."""
    state = (base + run * _GOLDEN) & _MASK
    return _splitmix64(state)[1]


def _seed(value: Any, field: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise fail(field, f"expected an integer seed in [0, 2^64), got {value!r}")
    if not 0 <= int(value) <= _MASK:
        raise fail(field, f"expected an integer seed in [0, 2^64), got {value}")
    return int(value)


@dataclass(frozen=True)
class GaussianNoise:
    """Gaussian measurement noise on the plant state.

    Parameters
    ----------
    std : float or sequence of float, shape () or (n,)
        Standard deviation (state units), one for every component or one per component; >= 0.
    seed : int
        Seed of the generator, in [0, 2^64).
    """

    std: Union[float, Sequence[float]]
    seed: int = 0

    def __post_init__(self) -> None:
        expected = "a number or a vector of numbers"
        if isinstance(self.std, (bool, np.bool_)):
            raise fail("measurement_noise.std", f"expected {expected}, got {self.std!r}")
        values = np.atleast_1d(float_array(self.std, "measurement_noise.std", expected))
        if values.ndim != 1 or values.size == 0:
            raise fail("measurement_noise.std", f"expected {expected}, got shape {np.shape(self.std)}")
        scalar = np.ndim(self.std) == 0
        object.__setattr__(self, "std", float(values[0]) if scalar else tuple(float(v) for v in values))
        object.__setattr__(self, "seed", _seed(self.seed, "measurement_noise.seed"))

    def std_for(self, n: int) -> List[float]:
        """The standard deviation of each of n components."""
        if isinstance(self.std, float):
            return [self.std] * n
        return list(self.std)


class NoiseStream:
    """The generator of :class:`GaussianNoise`, in Python (what :mod:`mmac.reference` uses):
    the same numbers as the Rust core, bit for bit."""

    def __init__(self, std: Sequence[float], seed: int) -> None:
        self.std = [float(s) for s in std]
        state = seed & _MASK
        self.s = []
        for _ in range(4):
            state, value = _splitmix64(state)
            self.s.append(value)
        self.spare: Any = None

    def next_u64(self) -> int:
        s = self.s
        result = (_rotl((s[0] + s[3]) & _MASK, 23) + s[0]) & _MASK
        t = (s[1] << 17) & _MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result

    def standard_normal(self) -> float:
        if self.spare is not None:
            value, self.spare = self.spare, None
            return float(value)
        u = 1.0 - (self.next_u64() >> 11) * (1.0 / (1 << 53))
        v = (self.next_u64() >> 11) * (1.0 / (1 << 53))
        radius = math.sqrt(-2.0 * math.log(u))
        angle = 2.0 * math.pi * v
        self.spare = radius * math.sin(angle)
        return radius * math.cos(angle)

    def sample(self) -> np.ndarray:
        """The next nu, shape (n,)."""
        return np.array([std * self.standard_normal() for std in self.std])


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _MASK
