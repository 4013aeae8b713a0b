"""Fuzzing the boundary (issue 14): random bad values in random fields of the Python API, of a
sweep's arguments and of TOML documents. Every outcome is a result or an ``MmacError`` /
``TypeError`` naming what was wrong; never another exception, a panic, an abort or a hang.

Deterministic (``derandomize``): CI runs the same bounded examples every time. Each test counts
its outcomes by class in ``OUTCOMES`` (printed at the end of the session with ``-s``).
"""

from __future__ import annotations

import collections
import copy
import pathlib
from typing import Any, Callable, Dict, List

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import mmac
from mmac.sweep import SWEEP_FIELDS
from mmac.sweep.config import SweepConfig, loads

try:
    import tomllib
except ImportError:  # pragma: no cover - Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

EXAMPLE = pathlib.Path(__file__).parents[2] / "examples" / "sweeps" / "example1_box.toml"
FUZZ = settings(
    max_examples=300,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
OUTCOMES: Dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
MESSAGES: Dict[str, set] = collections.defaultdict(set)

#: Values no field should take silently (or take in a way that crashes).
BAD_VALUES: List[Any] = [
    None,
    "1.5",
    "abc",
    b"1",
    1 + 1j,
    np.complex128(1.0),
    np.array([1 + 1j, 2.0]),
    float("nan"),
    float("inf"),
    -float("inf"),
    1e308,
    -1e308,
    5e-324,
    -1,
    0,
    2**64,
    -(2**64),
    True,
    [],
    [[]],
    [1.0] * 7,
    [[1.0, 2.0], [3.0]],
    {1.0, 2.0},
    {"a": 1},
    "<a generator>",
    object(),
    np.array(5.0),
    np.zeros((2, 2, 2)),
    [float("nan"), 1.0],
    ["1", "2"],
]


def _fresh(k: int) -> Any:
    """A fresh copy of bad value k (a generator is made anew: it cannot be copied)."""
    if isinstance(BAD_VALUES[k], str) and BAD_VALUES[k] == "<a generator>":
        return (v for v in [1.0, 2.0])
    return copy.copy(BAD_VALUES[k])


def _bad() -> st.SearchStrategy[Any]:
    return st.sampled_from(range(len(BAD_VALUES))).map(_fresh)


def _judge(test: str, run: Callable[[], Any], type_errors: bool = True) -> None:
    """Runs ``run`` and files its outcome; anything but a result, an MmacError naming a field
    or (for Python calls, ``type_errors``) a TypeError fails the test. A TOML document has no
    Python arguments to get wrong: every refusal there is a ConfigurationError."""
    try:
        run()
    except mmac.ConfigurationError as error:
        assert error.field is not None and str(error).startswith(error.field), str(error)
        OUTCOMES[test]["ConfigurationError"] += 1
    except mmac.MmacError as error:
        OUTCOMES[test][type(error).__name__] += 1
    except TypeError as error:
        # Python's own argument errors (a keyword that does not exist) name the argument.
        assert type_errors and str(error), f"{test}: TypeError {error}"
        OUTCOMES[test]["TypeError"] += 1
        MESSAGES[test].add(str(error)[:120])
    else:
        OUTCOMES[test]["result"] += 1


SCENARIO_FIELDS = {
    "plant.theta": lambda v: dict(plant=mmac.Plant(theta=v, x0=[1.0, 0.0])),
    "plant.x0": lambda v: dict(plant=mmac.Plant(theta=[5.0, 3.0], x0=v)),
    "reference.theta": lambda v: dict(reference=mmac.ReferenceModel(theta=v)),
    "reference.q": lambda v: dict(reference=mmac.ReferenceModel(theta=[-24.0, -8.0], q=v)),
    "controller.gamma": lambda v: dict(controller=mmac.IndirectMRAC(theta0=[3.0, -1.0], gamma=v)),
    "controller.theta0": lambda v: dict(controller=mmac.IndirectMRAC(theta0=v)),
    "controller.models": lambda v: dict(controller=mmac.SecondLevel(models=v)),
    "controller.alpha_gain": lambda v: dict(
        controller=mmac.SecondLevel(models=[[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]], alpha_gain=v)
    ),
    "controller.alpha0": lambda v: dict(
        controller=mmac.SecondLevel(models=[[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]], alpha0=v)
    ),
    "reference_input": lambda v: dict(reference_input=v),
    "t_final": lambda v: dict(t_final=v),
    "dt": lambda v: dict(dt=v),
    "record_every": lambda v: dict(record_every=v),
    "method": lambda v: dict(method=v),
    "divergence_bound": lambda v: dict(divergence_bound=v),
    "measurement_noise.std": lambda v: dict(measurement_noise=mmac.GaussianNoise(v, seed=1)),
    "measurement_noise.seed": lambda v: dict(measurement_noise=mmac.GaussianNoise(0.01, seed=v)),
}


def _base(**changes: Any) -> Dict[str, Any]:
    fields: Dict[str, Any] = dict(
        plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=mmac.IndirectMRAC(theta0=[3.0, -1.0]),
        t_final=0.02,
    )
    fields.update(changes)
    return fields


@FUZZ
@given(field=st.sampled_from(sorted(SCENARIO_FIELDS)), value=_bad())
def test_a_bad_value_in_any_scenario_field(field: str, value: Any) -> None:
    def run() -> None:
        scenario = mmac.Scenario(**_base(**SCENARIO_FIELDS[field](value)))
        # Only short runs: a huge but valid t_final is refused by the step limit or runs briefly.
        if scenario.t_final <= 1.0 and scenario.dt >= 1e-4:
            mmac.simulate(scenario, raise_on_failure=False)

    _judge("scenario fields", run)


SWEEP_ARGUMENTS = (
    "theta_p",
    "seeds",
    "threads",
    "chunk_size",
    "traces",
    "label",
    "engine",
    "executor",
    "store",
)


@FUZZ
@given(argument=st.sampled_from(SWEEP_ARGUMENTS), value=_bad())
def test_a_bad_sweep_argument(argument: str, value: Any) -> None:
    noisy = argument == "seeds"
    scenario = mmac.Scenario(**_base(measurement_noise=mmac.GaussianNoise(0.01, seed=1) if noisy else None))
    # Any text is a valid folder name: a store given as text would be written, not refused.
    assume(argument != "store" or not isinstance(value, str))
    options: Dict[str, Any] = {"progress": False}
    if argument != "theta_p" and not noisy:
        options["theta_p"] = [[5.0, 3.0], [4.0, 2.0]]
    options[argument] = value
    _judge("sweep arguments", lambda: mmac.sweep(scenario, **options))


@FUZZ
@given(field=st.sampled_from(sorted(SWEEP_FIELDS)), value=_bad())
def test_a_bad_override(field: str, value: Any) -> None:
    scenario = mmac.Scenario(
        **_base(controller=mmac.SecondLevel(models=[[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]))
    )
    _judge("sweep overrides", lambda: mmac.sweep(scenario, overrides={field: value}, progress=False))


def _paths(table: Any, prefix: tuple = ()) -> List[tuple]:
    """Every key path of a parsed TOML document (tables and their keys)."""
    found = []
    if isinstance(table, dict):
        for key, value in table.items():
            found.append((*prefix, key))
            found += _paths(value, (*prefix, key))
    return found


BASE_CONFIG = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
CONFIG_PATHS = _paths(BASE_CONFIG)


@FUZZ
@given(path=st.sampled_from(CONFIG_PATHS), value=_bad(), drop=st.booleans())
def test_a_bad_value_anywhere_in_a_toml_document(path: tuple, value: Any, drop: bool) -> None:
    data = copy.deepcopy(BASE_CONFIG)
    data["sweep"]["runs"] = 4  # keep the validation's own runs small
    table = data
    for key in path[:-1]:
        table = table[key]
    if drop:
        del table[path[-1]]
    else:
        table[path[-1]] = value
    _judge("toml documents", lambda: SweepConfig.from_dict(data), type_errors=False)


@FUZZ
@given(text=st.text(max_size=200))
def test_random_text_as_toml(text: str) -> None:
    _judge("toml text", lambda: loads(text), type_errors=False)


@pytest.fixture(scope="module", autouse=True)
def _report_outcomes() -> Any:
    yield
    for test, counts in sorted(OUTCOMES.items()):
        print(
            f"fuzz {test}: {sum(counts.values())} cases, "
            + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        )
        for message in sorted(MESSAGES[test]):
            print(f"  TypeError: {message}")
