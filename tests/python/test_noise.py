"""Measurement noise: seeded and reproducible, exactly absent at std 0, the same stream on both
backends, and per-run seeds in sweeps."""

from __future__ import annotations

import concurrent.futures
from typing import Any

import numpy as np
import pytest

import mmac
from mmac.experiments import EXAMPLE1_MODELS, example1
from mmac.noise import NoiseStream, derive_seed
from mmac.sweep_result import METRIC_NAMES

ARRAYS = ("x_p", "x_m", "theta_hat", "u", "alpha", "theta_models", "k")

CONTROLLERS = {
    "direct": mmac.DirectMRAC(gamma=2.0),
    "indirect": mmac.IndirectMRAC(theta0=[3.0, -1.0], gamma=1.5),
    "adaptive": mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, alpha_gain=2.0),
}


def noisy(kind: str, std: Any = 0.02, seed: int = 7, t_final: float = 2.0) -> mmac.Scenario:
    base = example1(CONTROLLERS[kind], t_final=t_final)
    return base.replace(measurement_noise=mmac.GaussianNoise(std=std, seed=seed))


def same_metrics(a: mmac.Metrics, b: mmac.Metrics) -> bool:
    return all(np.array_equal(getattr(a, m), getattr(b, m), equal_nan=True) for m in METRIC_NAMES)


@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_the_same_seed_repeats_and_another_differs(kind: str) -> None:
    a, b = mmac.simulate(noisy(kind)), mmac.simulate(noisy(kind))
    c = mmac.simulate(noisy(kind, seed=8))
    for name in ARRAYS:
        if getattr(a, name) is not None:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert same_metrics(a.metrics, b.metrics)
    assert not np.array_equal(a.x_p, c.x_p)


@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_zero_noise_is_the_noise_free_run_exactly(kind: str) -> None:
    quiet = mmac.simulate(noisy(kind, std=0.0))
    plain = mmac.simulate(example1(CONTROLLERS[kind], t_final=2.0))
    for name in ARRAYS:
        if getattr(plain, name) is not None:
            np.testing.assert_array_equal(getattr(quiet, name), getattr(plain, name))
    assert same_metrics(quiet.metrics, plain.metrics)


@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_rust_and_the_numpy_reference_draw_the_same_noise(kind: str) -> None:
    scenario = noisy(kind, std=[0.05, 0.2], t_final=0.5)
    rust, reference = mmac.simulate(scenario), mmac.simulate(scenario, backend="numpy")
    for name in ("x_p", "x_m", "theta_hat", "u"):
        scale = max(np.abs(getattr(rust, name)).max(), 1.0)
        np.testing.assert_allclose(getattr(rust, name), getattr(reference, name), rtol=0, atol=1e-9 * scale)


def test_noise_enters_what_the_controller_sees_not_the_plant() -> None:
    # The noise acts through what the controller measures: u and so the plant change, while the
    # reference model, driven by r alone, does not.
    quiet = mmac.simulate(noisy("direct", std=0.0))
    loud = mmac.simulate(noisy("direct", std=0.5))
    np.testing.assert_array_equal(quiet.x_m, loud.x_m)
    assert not np.array_equal(quiet.x_p, loud.x_p)
    assert not np.array_equal(quiet.u, loud.u)


def test_the_python_stream_is_xoshiro256plusplus_seeded_by_splitmix64() -> None:
    # The values the Rust unit test (rust/noise.rs) checks for rand_xoshiro with seed 42.
    stream = NoiseStream([1.0], 42)
    assert [stream.next_u64(), stream.next_u64()] == [15021278609987233951, 5881210131331364753]
    assert NoiseStream([1.0, 1.0], 1).sample().shape == (2,)


def test_samples_have_the_requested_statistics() -> None:
    stream = NoiseStream([0.5, 2.0], 9)
    samples = np.array([stream.sample() for _ in range(20000)])
    np.testing.assert_allclose(samples.mean(axis=0), 0.0, atol=0.05)
    np.testing.assert_allclose(samples.std(axis=0), [0.5, 2.0], rtol=0.03)


def test_a_sweep_seeds_each_run_and_matches_simulate() -> None:
    base = noisy("adaptive")
    plants = [[5.0, 3.0], [4.0, 2.0], [6.0, 1.0], [5.0, 3.0]]
    result = mmac.sweep(base, theta_p=plants, seeds=11, progress=False)
    seeds = result.inputs["measurement_noise.seed"]
    assert seeds.tolist() == [derive_seed(11, i) for i in range(4)]
    assert len(set(seeds.tolist())) == 4
    for run in range(4):
        alone = mmac.simulate(result.scenario_of(run))
        assert alone.scenario.measurement_noise.seed == seeds[run]
        for name in METRIC_NAMES:
            assert np.array_equal(result.metrics[name][run], getattr(alone.metrics, name), equal_nan=True)
    # Runs 0 and 3 share their plant but not their noise.
    assert result.ise[0] != result.ise[3]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        chunked = mmac.sweep(base, theta_p=plants, seeds=11, executor=pool, chunk_size=1, progress=False)
    np.testing.assert_array_equal(chunked.ise, result.ise)


def test_a_sweep_over_seeds_alone() -> None:
    result = mmac.sweep(noisy("indirect"), seeds=[1, 2, 3, 2**64 - 1], progress=False)
    assert len(result) == 4 and result.ise[1] != result.ise[2]
    again = mmac.sweep(noisy("indirect"), seeds=[1, 2, 3, 2**64 - 1], progress=False)
    np.testing.assert_array_equal(result.ise, again.ise)


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: mmac.GaussianNoise(std=-0.1), "measurement_noise.std[0]"),
        (lambda: mmac.GaussianNoise(std=[0.1, -1.0]), "measurement_noise.std[1]"),
        (lambda: mmac.GaussianNoise(std=0.1, seed=-1), "measurement_noise.seed"),
        (lambda: mmac.GaussianNoise(std=0.1, seed=2**64), "measurement_noise.seed"),
        (lambda: mmac.GaussianNoise(std=0.1, seed=True), "measurement_noise.seed"),
        (lambda: mmac.GaussianNoise(std="loud"), "measurement_noise.std"),
        (lambda: noisy("direct", std=[0.1, 0.1, 0.1]), "measurement_noise.std"),
        (
            lambda: example1(
                mmac.SecondLevel(models=EXAMPLE1_MODELS, estimator=mmac.Algebraic(at=[0.5]))
            ).replace(measurement_noise=mmac.GaussianNoise(std=0.1)),
            "measurement_noise",
        ),
        (lambda: mmac.sweep(example1(CONTROLLERS["direct"]), seeds=3, progress=False), "seeds"),
        (lambda: mmac.sweep(noisy("direct"), theta_p=[[5.0, 3.0]], seeds=[1, 2], progress=False), "seeds"),
    ],
)
def test_bad_noise_names_the_field(make: Any, field: str, in_scenario_of: Any) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        in_scenario_of(make())
    assert info.value.field == field, str(info.value)
