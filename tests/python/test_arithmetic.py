"""``Scenario.arithmetic``: "portable" (every product and sum rounded, the same bits everywhere)
or "fast" (fused multiply-add where the CPU has it). Each mode agrees with itself bit for bit
between ``simulate`` and ``sweep`` (both engines); fast agrees with portable to rounding; the
field is checked, refused where it cannot be honoured, and kept out of portable specifications
(so stored sweeps' keys did not change)."""

from __future__ import annotations

import numpy as np
import pytest

import mmac
from mmac import _spec, sampling, sweep_config
from mmac.experiments.example1 import EXAMPLE1_MODELS, example1

BOX = (np.array([4.0, 2.0]), np.array([6.0, 4.0]))


def scenario(arithmetic: str, adaptive: bool = True, t_final: float = 5.0) -> mmac.Scenario:
    controller = mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=adaptive, gamma=1.0, alpha_gain=1.0)
    return example1(controller, t_final=t_final, record_every=25).replace(arithmetic=arithmetic)


def metric_bits(metrics: mmac.Metrics) -> np.ndarray:
    return np.array(list(metrics.to_dict().values()), dtype=float).view(np.uint64)


@pytest.mark.parametrize("arithmetic", ["portable", "fast"])
@pytest.mark.parametrize("engine", ["auto", "scalar"])
def test_simulate_and_sweep_agree_bit_for_bit_in_each_mode(arithmetic: str, engine: str) -> None:
    base = scenario(arithmetic)
    plants = sampling.uniform_box(*BOX, 11, seed=2)
    result = mmac.sweep(base, theta_p=plants, engine=engine, progress=False)
    for run in (0, 5, 10):
        alone = mmac.simulate(base.replace(plant=mmac.Plant(theta=list(plants[run]), x0=[1.0, 0.0])))
        swept = {name: values[run] for name, values in result.metrics.items()}
        expected = alone.metrics.to_dict()
        for name, value in expected.items():
            assert np.float64(swept[name]).view(np.uint64) == np.float64(value).view(np.uint64), (run, name)


@pytest.mark.parametrize("adaptive", [False, True])
def test_fast_agrees_with_portable_to_rounding(adaptive: bool) -> None:
    portable = mmac.simulate(scenario("portable", adaptive, t_final=30.0))
    fast = mmac.simulate(scenario("fast", adaptive, t_final=30.0))
    for name in ("x_p", "theta_hat", "u", "alpha"):
        a, b = getattr(portable, name), getattr(fast, name)
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), name
    np.testing.assert_allclose(fast.metrics.ise, portable.metrics.ise, rtol=1e-9)


def test_the_field_is_checked_and_refused_where_it_cannot_be_honoured() -> None:
    with pytest.raises(mmac.ConfigurationError, match="arithmetic") as error:
        scenario("fused")
    assert error.value.field == "arithmetic"
    with pytest.raises(mmac.ConfigurationError, match="NumPy reference computes portably") as error:
        mmac.simulate(scenario("fast"), backend="numpy")
    assert error.value.field == "arithmetic"
    bank = [
        ([1.0, 3.0], [1.0, -3.0, 1.0]),
        ([4.0, 10.0], [1.0, 0.0, 4.0]),
        ([1.5, 8.0], [1.0, 1.0, 0.0]),
        ([3.0, 2.0], [1.0, -1.0, 5.0]),
        ([1.0, 6.0], [1.0, -2.0, 2.0]),
    ]
    with pytest.raises(mmac.ConfigurationError, match="portable arithmetic only") as error:
        mmac.Scenario(
            plant=mmac.TransferFunctionPlant([2.0, 6.0], [1.0, -1.0, 2.0]),
            reference=mmac.OutputReferenceModel([1.0, 1.0], [1.0, 3.0, 2.0]),
            controller=mmac.OutputSecondLevel(models=bank, alpha_gain=10.0),
            reference_input=mmac.signals.sine(1.0, 1.0),
            arithmetic="fast",
        )
    assert error.value.field == "arithmetic"


def test_portable_specifications_do_not_name_the_field() -> None:
    assert "arithmetic" not in _spec.encode(scenario("portable"))
    assert _spec.encode(scenario("fast"))["arithmetic"] == "fast"
    # A run of a fast sweep is a fast scenario again.
    plants = sampling.uniform_box(*BOX, 3, seed=0)
    result = mmac.sweep(scenario("fast"), theta_p=plants, progress=False)
    assert result.scenario_of(1).arithmetic == "fast"


def test_a_sweep_config_takes_the_field() -> None:
    config = sweep_config.loads(
        """
[sweep]
runs = 2

[scenario]
t_final = 1.0
arithmetic = "fast"
plant = { theta = [5.0, 3.0], x0 = [1.0, 0.0] }
reference = { theta = [-24.0, -8.0] }
reference_input = 1.0

[methods.second]
kind = "second_level"
models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]

[vary."plant.theta"]
sampler = "uniform_box"
lower = [4.0, 2.0]
upper = [6.0, 4.0]
"""
    )
    assert {s.arithmetic for s in config.scenarios().values()} == {"fast"}
