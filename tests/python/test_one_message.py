"""One message per bad input, whichever way it comes in: the constructor (``mmac.Scenario``), a
sweep override (``mmac.sweep(..., overrides=...)``) or a TOML sweep configuration
(``mmac.sweep_config``, what ``mmac sweep`` reads).

The core is the one validator, so the three paths must give the same text after the field:
the constructor names the field (``controller.gamma``), a sweep names the run in front of it
(``runs[0].controller.gamma``) and a configuration names the key it came from
(``methods.m.gamma``, ``scenario.reference.theta``).
"""

from __future__ import annotations

import copy
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import pytest

import mmac
from mmac import signals as sig
from mmac import sweep_config

MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
COLLINEAR = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]

SCENARIO: Dict[str, Any] = {
    "t_final": 2.0,
    "dt": 1e-3,
    "plant": {"theta": [5.0, 3.0], "x0": [1.0, 0.0]},
    "reference": {"theta": [-24.0, -8.0]},
    "reference_input": [{"kind": "sine", "amplitude": 10.0, "omega": 1.0}],
}

DIRECT = {"kind": "direct"}
INDIRECT = {"kind": "indirect", "theta0": [0.0, 0.0]}
FIXED = {"kind": "second_level", "models": MODELS}
ADAPTIVE = {"kind": "second_level", "models": MODELS, "adaptive": True}
SWITCHING = {"kind": "switching", "models": MODELS, "adaptive": True}


def _box(method: Dict[str, Any], lower: float, upper: float, **start: Any) -> Dict[str, Any]:
    return {**method, **start, "modification": {"kind": "projection", "lower": lower, "upper": upper}}


class Case:
    """A bad input: ``edits`` (dotted key in the scenario table, or ``method.key``, -> value)
    applied to a valid scenario and method; ``override`` (sweep field, one run's value) gives
    the same bad value to a sweep of the valid scenario, where a sweep can vary it."""

    def __init__(
        self,
        name: str,
        field: str,
        edits: Dict[str, Any],
        method: Dict[str, Any],
        override: Optional[Tuple[str, Any]] = None,
    ) -> None:
        self.name, self.field, self.edits, self.method, self.override = name, field, edits, method, override

    def tables(self, bad: bool) -> Tuple[Dict[str, Any], Dict[str, Any]]:
        scenario, method = copy.deepcopy(SCENARIO), copy.deepcopy(self.method)
        for path, value in (self.edits if bad else {}).items():
            *parents, last = path.split(".")
            node = method if parents[:1] == ["method"] else scenario
            for key in parents[1:] if parents[:1] == ["method"] else parents:
                node = node[key]
            node[last] = value
        return scenario, method


CASES: List[Case] = [
    # reference model
    Case(
        "not_hurwitz",
        "reference.theta",
        {"reference.theta": [1.0, -1.0]},
        INDIRECT,
        ("reference.theta", [1.0, -1.0]),
    ),
    Case(
        "marginally_stable",
        "reference.theta",
        {"reference.theta": [-1.0, 0.0]},
        INDIRECT,
        ("reference.theta", [-1.0, 0.0]),
    ),
    Case("q_not_symmetric", "reference.q", {"reference.q": [[1.0, 0.5], [0.0, 1.0]]}, INDIRECT),
    Case("q_indefinite", "reference.q", {"reference.q": [[1.0, 0.0], [0.0, -1.0]]}, INDIRECT),
    # plant
    Case("plant_x0_length", "plant.x0", {"plant.x0": [1.0, 0.0, 0.0]}, INDIRECT),
    Case("state_disturbance_length", "plant.state_disturbance", {"plant.state_disturbance": [0.1]}, INDIRECT),
    # controllers of every kind
    Case("direct_gamma", "controller.gamma", {"method.gamma": -1.0}, DIRECT, ("controller.gamma", -1.0)),
    Case("indirect_gamma", "controller.gamma", {"method.gamma": -0.5}, INDIRECT, ("controller.gamma", -0.5)),
    Case("second_level_gamma", "controller.gamma", {"method.gamma": -2.0}, FIXED, ("controller.gamma", -2.0)),
    Case(
        "alpha_gain",
        "controller.alpha_gain",
        {"method.alpha_gain": -1.0},
        FIXED,
        ("controller.alpha_gain", -1.0),
    ),
    Case(
        "alpha0_sum",
        "controller.alpha0",
        {"method.alpha0": [0.5, 0.5, 0.5]},
        FIXED,
        ("controller.alpha0", [0.5, 0.5, 0.5]),
    ),
    Case(
        "switching_gamma", "controller.gamma", {"method.gamma": -1.0}, SWITCHING, ("controller.gamma", -1.0)
    ),
    Case("switching_no_index", "controller.c1", {"method.c1": 0.0, "method.c2": 0.0}, SWITCHING),
    Case("switching_initial_model", "controller.initial_model", {"method.initial_model": 5}, SWITCHING),
    Case("switching_dwell_time", "controller.dwell_time", {"method.dwell_time": -1.0}, SWITCHING),
    # model banks
    Case(
        "affinely_dependent_bank",
        "controller.models",
        {"method.models": COLLINEAR},
        FIXED,
        ("controller.models", COLLINEAR),
    ),
    Case("one_model", "controller.models", {"method.models": [[1.0, 2.0]]}, FIXED),
    Case("model_columns", "controller.models", {"method.models": [[1.0, 2.0, 3.0]] * 3}, FIXED),
    # robust laws
    Case(
        "sigma_negative",
        "controller.modification.sigma",
        {"method.modification": {"kind": "sigma", "sigma": -1.0}},
        INDIRECT,
    ),
    Case(
        "dead_zone_negative",
        "controller.modification.width",
        {"method.modification": {"kind": "dead_zone", "width": -0.1}},
        INDIRECT,
    ),
    Case(
        "box_upside_down",
        "controller.modification.lower",
        {"method.modification": {"kind": "projection", "lower": 3.0, "upper": 1.0}},
        DIRECT,
    ),
    Case(
        "k0_outside_box",
        "controller.k0[0]",
        {"method.k0": [0.0, 0.0]},
        _box(DIRECT, 1.0, 2.0, k0=[1.5, 1.5]),
        ("controller.k0", [0.0, 0.0]),
    ),
    Case(
        "theta0_outside_box",
        "controller.theta0[1]",
        {"method.theta0": [0.0, 9.0]},
        _box(INDIRECT, -5.0, 5.0),
        ("controller.theta0", [0.0, 9.0]),
    ),
    Case(
        "models_outside_box",
        "controller.models[1][0]",
        {"method.models": [[0.0, 0.0], [30.0, 0.0], [0.0, 1.0]]},
        _box(ADAPTIVE, -20.0, 20.0),
        ("controller.models", [[0.0, 0.0], [30.0, 0.0], [0.0, 1.0]]),
    ),
    # actuator
    Case(
        "lag_negative",
        "plant.actuator.time_constant",
        {"plant.actuator": {"kind": "first_order", "time_constant": -0.1}},
        INDIRECT,
    ),
    Case(
        "lag_faster_than_the_step",
        "plant.actuator.time_constant",
        {"plant.actuator": {"kind": "first_order", "time_constant": 1e-4}},
        INDIRECT,
    ),
    Case(
        "second_order_damping",
        "plant.actuator.damping",
        {"plant.actuator": {"kind": "second_order", "natural_frequency": 10.0, "damping": 0.0}},
        INDIRECT,
    ),
    # noise
    Case(
        "noise_std_negative",
        "measurement_noise.std[0]",
        {"measurement_noise": {"std": -0.1, "seed": 1}},
        INDIRECT,
    ),
    Case(
        "noise_std_length",
        "measurement_noise.std",
        {"measurement_noise": {"std": [0.1, 0.1, 0.1], "seed": 1}},
        INDIRECT,
    ),
    # timing
    Case("steps_not_whole", "dt", {"t_final": 2.0005}, INDIRECT, ("t_final", 2.0005)),
    Case("dt_above_t_final", "dt", {"t_final": 0.0005}, INDIRECT, ("t_final", 0.0005)),
    Case("t_final_negative", "t_final", {"t_final": -1.0}, INDIRECT, ("t_final", -1.0)),
    Case("too_many_steps", "dt", {"t_final": 1e8}, INDIRECT, ("t_final", 1e8)),
    Case("record_every_zero", "record_every", {"record_every": 0}, INDIRECT),
    Case("method", "method", {"method": "rk45"}, INDIRECT),
    # tolerances
    Case(
        "parameter_tolerance",
        "parameter_tolerance",
        {"parameter_tolerance": 0.0},
        INDIRECT,
        ("parameter_tolerance", 0.0),
    ),
    Case(
        "tracking_tolerance",
        "tracking_tolerance",
        {"tracking_tolerance": -1.0},
        INDIRECT,
        ("tracking_tolerance", -1.0),
    ),
    Case("divergence_bound", "divergence_bound", {"divergence_bound": 0.0}, INDIRECT),
]

_CONTROLLERS = {
    "direct": mmac.DirectMRAC,
    "indirect": mmac.IndirectMRAC,
    "second_level": mmac.SecondLevel,
    "switching": mmac.SwitchingTuning,
}
_MODIFICATIONS = {
    "sigma": mmac.SigmaModification,
    "e": mmac.EModification,
    "projection": mmac.Projection,
    "dead_zone": mmac.DeadZone,
}
_ACTUATORS = {"first_order": mmac.FirstOrderLag, "second_order": mmac.SecondOrderLag}


def _construct(scenario: Dict[str, Any], method: Dict[str, Any]) -> mmac.Scenario:
    """The scenario the tables describe, built with the public constructors."""
    plant = dict(scenario["plant"])
    if "actuator" in plant:
        actuator = dict(plant["actuator"])
        plant["actuator"] = _ACTUATORS[actuator.pop("kind")](**actuator)
    options = dict(method)
    kind = options.pop("kind")
    if "modification" in options:
        modification = dict(options["modification"])
        options["modification"] = _MODIFICATIONS[modification.pop("kind")](**modification)
    rest = {k: v for k, v in scenario.items() if k not in ("plant", "reference", "reference_input")}
    if "measurement_noise" in rest:
        rest["measurement_noise"] = mmac.GaussianNoise(**rest["measurement_noise"])
    return mmac.Scenario(
        plant=mmac.Plant(**plant),
        reference=mmac.ReferenceModel(**scenario["reference"]),
        controller=_CONTROLLERS[kind](**options),
        reference_input=sig.sine(10.0, 1.0),
        **rest,
    )


def _toml(scenario: Dict[str, Any], method: Dict[str, Any]) -> str:
    data = {
        "sweep": {"runs": 1},
        "scenario": scenario,
        "methods": {"m": method},
        "vary": {"tracking_tolerance": {"sampler": "values", "values": [0.01]}},
    }
    return sweep_config.SweepConfig(data).to_toml()


def _error(make: Any) -> mmac.ConfigurationError:
    with pytest.raises(mmac.ConfigurationError) as info:
        make()
    assert isinstance(info.value, ValueError)
    return info.value


def _after_field(error: mmac.ConfigurationError) -> str:
    field, _, text = str(error).partition(": ")
    assert field == error.field, str(error)
    return text


def _config_field(field: str) -> str:
    if field.startswith("controller."):
        return "methods.m." + field[len("controller.") :]
    return "scenario." + field


def test_the_cases_cover_every_part_and_sweep_many() -> None:
    assert len(CASES) >= 20
    assert sum(case.override is not None for case in CASES) >= 15
    assert len({case.name for case in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[case.name for case in CASES])
def test_one_message_per_bad_input_on_every_path(case: Case) -> None:
    good_scenario, good_method = case.tables(bad=False)
    _construct(good_scenario, good_method)  # the valid version is accepted
    bad_scenario, bad_method = case.tables(bad=True)

    constructed = _error(lambda: _construct(bad_scenario, bad_method))
    assert constructed.field == case.field, str(constructed)
    message = _after_field(constructed)

    configured = _error(lambda: sweep_config.loads(_toml(bad_scenario, bad_method)))
    assert configured.field == _config_field(case.field), str(configured)
    assert _after_field(configured) == message

    if case.override is not None:
        name, value = case.override
        base = _construct(good_scenario, good_method)
        overrides = {name: np.array([value], dtype=float)}
        for options in ({}, {"chunk_size": 1}):
            swept = _error(
                lambda options=options: mmac.sweep(base, overrides=overrides, progress=False, **options)
            )
            assert swept.field == f"runs[0].{case.field}", str(swept)
            assert _after_field(swept) == message


def test_an_affinely_dependent_bank_is_refused_as_a_sweep_override() -> None:
    base = _construct(*Case("fixed", "", {}, FIXED).tables(bad=False))
    banks = np.array([MODELS, COLLINEAR, MODELS], dtype=float)
    error = _error(lambda: mmac.sweep(base, overrides={"controller.models": banks}, progress=False))
    assert error.field == "runs[1].controller.models"
    assert "affinely independent" in str(error)
    # The same bank given to the constructor is refused with the same words.
    direct = _error(lambda: base.replace(controller=mmac.SecondLevel(models=COLLINEAR)))
    assert _after_field(direct) == _after_field(error)


def test_compare_checks_every_method_before_any_runs() -> None:
    # A collinear bank is fine for adaptive models and refused for fixed ones: compare fails
    # on the second method before the first has run.
    methods = {
        name: _construct(*Case(name, "", {}, method).tables(bad=False))
        for name, method in (("adaptive", ADAPTIVE), ("fixed", FIXED))
    }
    banks = {"controller.models": np.array([COLLINEAR], dtype=float)}
    error = _error(lambda: mmac.compare(methods, overrides=banks, progress=False))
    assert error.field == "runs[0].controller.models" and "affinely independent" in str(error)


# --------------------------------------------------------------------------- signals

INF = float("inf")

#: A bad signal: how the constructors build it, the field they name, and the same term as a
#: TOML ``reference_input`` entry (``None`` where TOML has no such kind) and as a spec term.
SIGNAL_CASES: List[Tuple[str, Any, str, Optional[Dict[str, Any]], Dict[str, Any]]] = [
    (
        "square_period_zero",
        lambda: sig.square(1.0, 0.0),
        "square.period",
        {"kind": "square", "amplitude": 1.0, "period": 0.0},
        {"kind": "square", "period": 0.0, "phase": 0.0},
    ),
    (
        "square_period_negative",
        lambda: sig.Square(-2.0),
        "square.period",
        {"kind": "square", "period": -2.0},
        {"kind": "square", "period": -2.0, "phase": 0.0},
    ),
    (
        "square_period_infinite",
        lambda: sig.square(1.0, INF),
        "square.period",
        {"kind": "square", "period": INF},
        {"kind": "square", "period": INF, "phase": 0.0},
    ),
    (
        "sine_omega_infinite",
        lambda: sig.sine(1.0, INF),
        "sine.omega",
        {"kind": "sine", "omega": INF},
        {"kind": "sine", "omega": INF, "phase": 0.0},
    ),
    (
        "cosine_phase_infinite",
        lambda: sig.cosine(1.0, 1.0, -INF),
        "cosine.phase",
        {"kind": "cosine", "omega": 1.0, "phase": -INF},
        {"kind": "cosine", "omega": 1.0, "phase": -INF},
    ),
    (
        "step_t0_infinite",
        lambda: sig.step(INF),
        "step.t0",
        {"kind": "step", "t0": INF},
        {"kind": "step", "t0": INF},
    ),
    (
        "table_not_increasing",
        lambda: sig.table([0.0, 1.0, 1.0], [0.0, 1.0, 2.0]),
        "table.times",
        None,
        {"kind": "table", "times": [0.0, 1.0, 1.0], "values": [0.0, 1.0, 2.0]},
    ),
    (
        "piecewise_values_short",
        lambda: sig.Piecewise([0.0, 1.0], [1.0]),
        "piecewise.values",
        None,
        {"kind": "piecewise", "times": [0.0, 1.0], "values": [1.0]},
    ),
    (
        "table_empty",
        lambda: sig.table([], []),
        "table.times",
        None,
        {"kind": "table", "times": [], "values": []},
    ),
    (
        "table_time_infinite",
        lambda: sig.table([0.0, INF], [1.0, 2.0]),
        "table.times[1]",
        None,
        {"kind": "table", "times": [0.0, INF], "values": [1.0, 2.0]},
    ),
]


@pytest.mark.parametrize(
    ("build", "field", "toml_term", "term"), [c[1:] for c in SIGNAL_CASES], ids=[c[0] for c in SIGNAL_CASES]
)
def test_one_message_per_bad_signal(build: Any, field: str, toml_term: Any, term: Dict[str, Any]) -> None:
    constructed = _error(build)
    assert constructed.field == field, str(constructed)
    message = _after_field(constructed)
    rest = field.split(".", 1)[1]

    # The same term inside a scenario's specification, checked by the core's scenario
    # validation: the same words at the term's place.
    spec = mmac._spec.encode(_construct(*Case("good", "", {}, INDIRECT).tables(bad=False)))
    spec["reference_input"] = {"offset": 0.0, "terms": [{"coefficient": 1.0, **term}]}  # type: ignore[typeddict-item]
    in_scenario = _error(lambda: mmac._core.validate(spec))
    assert in_scenario.field == f"reference_input.terms[0].{rest}", str(in_scenario)
    assert _after_field(in_scenario) == message

    if toml_term is not None:
        scenario, method = Case("good", "", {}, INDIRECT).tables(bad=False)
        scenario["reference_input"] = [toml_term]
        configured = _error(lambda: sweep_config.loads(_toml(scenario, method)))
        assert configured.field == f"scenario.reference_input[0].{rest}", str(configured)
        assert _after_field(configured) == message


# --------------------------------------------------------------------------- overrides

NAN = float("nan")

#: A bad sweep input: the method, the overrides of a one-run sweep, and the field the sweep
#: names (``overrides["..."]`` for the array, ``runs[0]....`` for a value a run refuses).
OVERRIDE_CASES: List[Tuple[str, Dict[str, Any], Dict[str, Any], str]] = [
    ("no_such_field", INDIRECT, {"controller.alpha_gain": [1.0]}, 'overrides["controller.alpha_gain"]'),
    (
        "no_alpha0_for_switching",
        SWITCHING,
        {"controller.alpha0": [[0.5, 0.5, 0.0]]},
        'overrides["controller.alpha0"]',
    ),
    ("cannot_vary", INDIRECT, {"plant.mass": [1.0]}, 'overrides["plant.mass"]'),
    ("theta_wrong_shape", INDIRECT, {"plant.theta": [[1.0, 2.0, 3.0]]}, 'overrides["plant.theta"]'),
    ("gamma_as_vector", FIXED, {"controller.gamma": [[1.0, 2.0]]}, 'overrides["controller.gamma"]'),
    ("models_wrong_count", FIXED, {"controller.models": [MODELS[:2]]}, 'overrides["controller.models"]'),
    ("x0_infinite", INDIRECT, {"plant.x0": [[1.0, INF]]}, 'overrides["plant.x0"][0, 1]'),
    ("gamma_nan", FIXED, {"controller.gamma": [NAN]}, 'overrides["controller.gamma"][0]'),
    (
        "models_nan",
        ADAPTIVE,
        {"controller.models": [[[0.0, 0.0], [1.0, NAN], [2.0, 0.0]]]},
        'overrides["controller.models"][0, 1, 1]',
    ),
    ("alpha_gain_refused", FIXED, {"controller.alpha_gain": [-1.0]}, "runs[0].controller.alpha_gain"),
    ("reference_refused", INDIRECT, {"reference.theta": [[1.0, 1.0]]}, "runs[0].reference.theta"),
]


def _config_data(method: Dict[str, Any], overrides: Dict[str, Any]) -> Dict[str, Any]:
    scenario, _ = Case("good", "", {}, method).tables(bad=False)
    vary = {name: {"sampler": "values", "values": values} for name, values in overrides.items()}
    return {"sweep": {"runs": 1}, "scenario": scenario, "methods": {"m": dict(method)}, "vary": vary}


def _configured_field(field: str) -> str:
    if field.startswith("runs["):
        return "methods.m." + field
    name = field[len('overrides["') : field.index('"]')]
    return f'vary."{name}"' + field[field.index('"]') + 2 :]


@pytest.mark.parametrize(
    ("method", "overrides", "field"), [c[1:] for c in OVERRIDE_CASES], ids=[c[0] for c in OVERRIDE_CASES]
)
def test_one_message_per_bad_override_on_every_path(
    method: Dict[str, Any], overrides: Dict[str, Any], field: str
) -> None:
    base = _construct(*Case("good", "", {}, method).tables(bad=False))
    swept = _error(lambda: mmac.sweep(base, overrides=overrides, progress=False))
    assert swept.field == field, str(swept)
    message = _after_field(swept)

    others = [
        lambda: mmac.sweep(base, overrides=overrides, chunk_size=1, progress=False),
        lambda: mmac.compare({"m": base}, overrides=overrides, progress=False),
    ]
    if "plant.theta" in overrides:
        others.append(lambda: mmac.sweep(base, theta_p=overrides["plant.theta"], progress=False))
    for other in others:
        error = _error(other)
        assert error.field in (field, field.replace('overrides["plant.theta"]', "theta_p")), str(error)
        assert _after_field(error) == message

    data = _config_data(method, overrides)
    load = (
        (lambda: sweep_config.SweepConfig.from_dict(data))
        if any(np.isnan(np.asarray(v, dtype=float)).any() for v in overrides.values())
        else (lambda: sweep_config.loads(sweep_config.SweepConfig(data).to_toml()))
    )
    configured = _error(load)
    assert configured.field == _configured_field(field), str(configured)
    assert _after_field(configured) == message
