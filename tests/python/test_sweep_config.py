"""TOML sweep configurations and ``mmac sweep``: round trip, validation naming the key, a run."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

import mmac
from mmac import cli, sweep_config

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples" / "sweeps"

SMALL = """
[sweep]
runs = 6
seed = 3

[scenario]
t_final = 2.0
plant = { theta = [5.0, 3.0], x0 = [1.0, 0.0] }
reference = { theta = [-24.0, -8.0] }
reference_input = [
    { kind = "sine", amplitude = 10.0, omega = 1.0 },
    { kind = "square", amplitude = 2.0, period = 3.0 },
]

[methods."first level"]
kind = "indirect"
theta0 = [0.0, 0.0]

[methods.second]
kind = "second_level"
models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
adaptive = true

[vary."plant.theta"]
sampler = "latin_hypercube"
lower = [0.0, 0.0]
upper = [10.0, 6.0]

[vary."controller.gamma"]
sampler = "uniform_box"
lower = 0.5
upper = 2.0
"""


@pytest.mark.parametrize("name", ["example1_box.toml", "random_hulls.toml", "output_box.toml"])
def test_the_example_configs_load_and_round_trip(name: str) -> None:
    config = sweep_config.load(EXAMPLES / name)
    again = sweep_config.loads(config.to_toml())
    assert again.data == config.data
    for field, values in config.overrides().items():
        np.testing.assert_array_equal(values, again.overrides()[field])
    assert len(config.scenarios()) == 2


def test_a_config_builds_scenarios_and_reproducible_samples() -> None:
    config = sweep_config.loads(SMALL)
    scenarios = config.scenarios()
    assert list(scenarios) == ["first level", "second"]
    assert isinstance(scenarios["second"].controller, mmac.SecondLevel)
    assert scenarios["first level"].t_final == 2.0
    assert float(scenarios["second"].reference_input(0.5)) == pytest.approx(10 * np.sin(0.5) + 2.0)
    overrides = config.overrides()
    assert overrides["plant.theta"].shape == (6, 2) and overrides["controller.gamma"].shape == (6,)
    assert np.all((overrides["controller.gamma"] >= 0.5) & (overrides["controller.gamma"] <= 2.0))
    np.testing.assert_array_equal(
        overrides["plant.theta"], sweep_config.loads(SMALL).overrides()["plant.theta"]
    )
    other = sweep_config.loads(SMALL.replace("seed = 3", "seed = 4")).overrides()["plant.theta"]
    assert not np.array_equal(other, overrides["plant.theta"])


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (("runs = 6", "runs = 6\nrepeats = 2"), "sweep.repeats"),
        (("runs = 6", 'runs = "six"'), "sweep.runs"),
        (("t_final = 2.0", "t_final = 2.0\nduration = 3"), "scenario.duration"),
        (("theta0 = [0.0, 0.0]", "theta0 = [0.0, 0.0, 1.0]"), 'methods."first level".theta0'),
        (('kind = "indirect"', 'kind = "fuzzy"'), 'methods."first level".kind'),
        (("upper = [10.0, 6.0]", "upper = [10.0]"), 'vary."plant.theta".upper'),
        (("upper = [10.0, 6.0]", 'upper = [10.0, "x"]'), 'vary."plant.theta".upper[1]'),
        (('sampler = "latin_hypercube"', 'sampler = "sobol"'), 'vary."plant.theta".sampler'),
        (('[vary."plant.theta"]', '[vary."plant.mass"]'), 'vary."plant.mass"'),
        (
            ("reference = { theta = [-24.0, -8.0] }", "reference = { theta = [24.0, 8.0] }"),
            "scenario.reference.theta",
        ),
        (
            ('{ kind = "square", amplitude = 2.0, period = 3.0 }', '{ kind = "square", amplitude = 2.0 }'),
            "scenario.reference_input[1].period",
        ),
        (("lower = 0.5", "lower = 0.5\nlow = 1"), 'vary."controller.gamma".low'),
    ],
)
def test_a_bad_config_names_the_key(change: Any, field: str) -> None:
    old, new = change
    assert old in SMALL
    with pytest.raises(mmac.ConfigurationError) as info:
        sweep_config.loads(SMALL.replace(old, new, 1))
    assert info.value.field == field, str(info.value)


def test_not_toml_is_a_configuration_error() -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        sweep_config.loads("[sweep\nruns = ")
    assert info.value.field == "config" and "not valid TOML" in str(info.value)


def test_mmac_sweep_writes_the_table_summary_and_plot(
    tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "small.toml"
    config.write_text(SMALL)
    out = tmp_path / "out"
    assert cli.main(["sweep", str(config), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "distributions.png",
        "runs.csv",
        "summary.json",
        "summary.md",
    ]
    import pandas as pd

    # round_trip: the exact floats the file holds (older pandas parse CSV faster but inexactly).
    table = pd.read_csv(out / "runs.csv", index_col=["method", "run"], float_precision="round_trip")
    assert len(table) == 12 and set(table.index.get_level_values(0)) == {"first level", "second"}
    # The table holds what a direct sweep of the same config gives.
    parsed = sweep_config.loads(SMALL)
    direct = mmac.sweep(parsed.scenarios()["second"], overrides=parsed.overrides(), progress=False)
    np.testing.assert_allclose(table.loc["second"]["ise"].to_numpy(), direct.ise, rtol=1e-15)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"first level", "second"}
    assert "| second |" in (out / "summary.md").read_text()
    assert "6 runs x 2 methods" in capsys.readouterr().out


def test_mmac_sweep_errors_are_one_line_without_a_traceback(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.replace("runs = 6", "runs = 0"))
    for args, text in (
        ([str(bad)], "sweep.runs: expected an integer >= 1"),
        ([str(tmp_path / "missing.toml")], "cannot read"),
    ):
        done = subprocess.run(
            [sys.executable, "-m", "mmac", "sweep", *args, "--out", str(tmp_path / "o")],
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 1 and text in done.stderr and "Traceback" not in done.stderr


def test_bad_samples_are_configuration_errors_naming_the_key() -> None:
    values = SMALL.replace(
        '[vary."controller.gamma"]\nsampler = "uniform_box"\nlower = 0.5\nupper = 2.0',
        '[vary."controller.gamma"]\nsampler = "values"\nvalues = ["a", "b", "c", "d", "e", "f"]',
    )
    with pytest.raises(mmac.ConfigurationError) as info:
        sweep_config.loads(values)
    assert info.value.field == 'vary."controller.gamma".values'
    with pytest.raises(mmac.ConfigurationError) as info:
        sweep_config.loads(SMALL.replace("runs = 6", "runs = 100000000000"))
    assert info.value.field == "sweep.runs"


def test_method_names_of_any_characters_round_trip() -> None:
    text = SMALL.replace("[methods.second]", '[methods."zwéite \\"Stufe\\"\\n"]')
    config = sweep_config.loads(text)
    assert sweep_config.loads(config.to_toml()).data == config.data


# ------------------------------------------------------------------ input-output configs

OUTPUT = """
[sweep]
runs = 4
seed = 5
noise_seed = 3

[scenario]
t_final = 3.0
plant = { numerator = [2.0, 6.0], denominator = [1.0, 1.0, 2.0], x0 = [0.1, 0.0] }
measurement_noise = { std = 0.01, seed = 1 }
reference_input = [
    { kind = "sine", amplitude = 1.0, omega = 1.0 },
    { kind = "sine", amplitude = 1.0, omega = 2.3 },
]

[methods.first]
kind = "output_second_level"
alpha_gain = 5.0
control = false
modification = { kind = "sigma", sigma = 0.01 }

[methods.second]
kind = "output_second_level"
adaptive = true
gamma = 2.0
control = false
estimator = { kind = "algebraic", at = [1.0, 2.0], sigma = 0.1 }

[vary."plant.theta"]
sampler = "uniform_box"
lower = [1.6, 5.2, 0.5, 1.6]
upper = [2.4, 6.8, 1.5, 2.4]

[vary."controller.models"]
sampler = "random_hull"
n_models = 5
spread = 0.2
"""


def test_an_output_config_builds_transfer_function_scenarios_and_runs() -> None:
    """Fixed and adaptive input-output banks drawn around each run's plant (random_hull in
    coefficient space), identification only."""
    config = sweep_config.loads(OUTPUT)
    scenarios = config.scenarios()
    first, second = scenarios["first"], scenarios["second"]
    assert isinstance(first.controller, mmac.OutputSecondLevel) and not any(first.controller.adaptive_mask)
    assert isinstance(second.controller, mmac.OutputSecondLevel)
    assert first.reference is None and isinstance(first.plant, mmac.TransferFunctionPlant)
    overrides = config.overrides()
    assert overrides["plant.theta"].shape == (4, 4) and overrides["controller.models"].shape == (4, 5, 4)
    # random_hull centres each run's bank on its plant's coefficients.
    np.testing.assert_allclose(
        np.array(
            [
                mmac.placement.barycentric(m, c) @ m
                for m, c in zip(overrides["controller.models"], overrides["plant.theta"])
            ]
        ),
        overrides["plant.theta"],
        atol=1e-9,
    )
    assert second.controller.models == tuple(
        mmac.placement.transfer_function(c, 1) for c in overrides["controller.models"][0]
    )
    assert first.measurement_noise == mmac.GaussianNoise(0.01, seed=1) and config.noise_seed == 3
    for scenario in scenarios.values():
        assert mmac.sweep(
            scenario, overrides=overrides, seeds=config.noise_seed, progress=False
        ).success.all()
    again = sweep_config.loads(config.to_toml())
    assert again.data == config.data


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (("alpha_gain = 5.0", "initial = { zeros = [1.0] }"), "methods.first.initial"),
        (('kind = "output_second_level"', 'kind = "output_direct"'), "methods.first.kind"),
        (("sigma = 0.01 }", "sigma = 0.01, kind2 = 1 }"), "methods.first.modification.kind2"),
        (
            (
                'modification = { kind = "sigma", sigma = 0.01 }',
                'modification = { kind = "e", sigma = 0.01 }',
            ),
            "methods.first.modification",
        ),
        (("x0 = [0.1, 0.0] }", "x0 = [0.1, 0.0], theta = [1.0] }"), "scenario.plant.theta"),
        (("denominator = [1.0, 1.0, 2.0]", "denominator = [2.0, 1.0, 2.0]"), "scenario.plant.denominator[0]"),
        (("lower = [1.6, 5.2, 0.5, 1.6]", "lower = [1.6, 5.2, 0.5]"), 'vary."plant.theta".upper'),
    ],
)
def test_a_bad_output_config_names_the_key(change: Any, field: str) -> None:
    old, new = change
    assert old in OUTPUT
    with pytest.raises(mmac.ConfigurationError) as caught:
        sweep_config.loads(OUTPUT.replace(old, new, 1))
    assert caught.value.field == field, caught.value
