"""Bad input raises the right exception, naming the field; divergence raises IntegrationError.

The Python dataclasses convert their input (types, shapes) on construction; the Rust core
validates every value, once, when a Scenario is built (``mmac._core.validate``) and at its
boundary (``mmac._core.simulate`` given a plain spec dict), so a value error of a component
shows when it joins a scenario. Both entry points are tested.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import mmac
from mmac import _core
from mmac import signals as sig

MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]


def plant(**changes):
    return mmac.Plant(**{"theta": [5.0, 3.0], "x0": [1.0, 0.0], **changes})


def reference_model(**changes):
    return mmac.ReferenceModel(**{"theta": [-24.0, -8.0], **changes})


def second_level(**changes):
    return mmac.SecondLevel(**{"models": MODELS, **changes})


def scenario(**changes):
    fields = {
        "plant": plant(),
        "reference": reference_model(),
        "controller": second_level(),
        "reference_input": sig.sine(10.0, 1.0),
        "t_final": 1.0,
        "dt": 1e-3,
    }
    fields.update(changes)
    return mmac.Scenario(**fields)


def _raise(make):
    with pytest.raises(mmac.ConfigurationError) as info:
        make()
    error = info.value
    assert isinstance(error, ValueError) and isinstance(error, mmac.MmacError)
    return error


# (id, how to make it, expected field, substrings of the message)
PYTHON_CASES = [
    ("plant_x0_vs_theta", lambda: scenario(plant=plant(x0=[1.0, 0.0, 0.0])), "plant.x0", ["(2,)", "(3,)"]),
    ("plant_empty", lambda: scenario(plant=plant(theta=[], x0=[])), "plant.theta", ["(0,)"]),
    ("plant_theta_scalar", lambda: plant(theta=5.0), "plant.theta", ["sequence"]),
    ("plant_theta_text", lambda: plant(theta=[5.0, "three"]), "plant.theta[1]", ["number"]),
    (
        "reference_vs_plant",
        lambda: scenario(reference=reference_model(theta=[-6.0, -11.0, -6.0])),
        "reference.theta",
        ["(2,)", "(3,)"],
    ),
    (
        "models_columns",
        lambda: scenario(controller=second_level(models=[[1.0, 2.0, 3.0]] * 3)),
        "controller.models",
        ["(3, 2)", "(3, 3)"],
    ),
    ("models_ragged", lambda: second_level(models=[[1.0, 2.0], [3.0]]), "controller.models", ["shape"]),
    (
        "k0_length",
        lambda: scenario(controller=mmac.DirectMRAC(k0=[1.0, 2.0, 3.0])),
        "controller.k0",
        ["(2,)", "(3,)"],
    ),
    (
        "theta0_length",
        lambda: scenario(controller=mmac.IndirectMRAC(theta0=[0.0])),
        "controller.theta0",
        ["(2,)", "(1,)"],
    ),
    (
        "alpha0_length",
        lambda: scenario(controller=second_level(alpha0=[0.5, 0.5])),
        "controller.alpha0",
        ["(3,)", "(2,)"],
    ),
    (
        "alpha0_sum",
        lambda: scenario(controller=second_level(alpha0=[0.5, 0.5, 0.5])),
        "controller.alpha0",
        ["sum"],
    ),
    (
        "adaptive_mask_length",
        lambda: second_level(adaptive=[True, False]),
        "controller.adaptive",
        ["(3,)", "(2,)"],
    ),
    ("x0_nan", lambda: scenario(plant=plant(x0=[math.nan, 0.0])), "plant.x0[0]", ["finite"]),
    (
        "models_inf",
        lambda: scenario(controller=second_level(models=[[1.0, 2.0], [math.inf, 3.0], [0.0, 0.0]])),
        "controller.models[1][0]",
        ["finite"],
    ),
    (
        "reference_x0_length",
        lambda: scenario(reference=reference_model(x0=[1.0, 2.0, 3.0])),
        "reference.x0",
        ["(2,)", "(3,)"],
    ),
    (
        "not_hurwitz",
        lambda: scenario(reference=reference_model(theta=[1.0, -1.0])),
        "reference.theta",
        ["Hurwitz"],
    ),
    (
        "marginally_stable",
        lambda: scenario(reference=reference_model(theta=[-1.0, 0.0])),
        "reference.theta",
        ["Hurwitz"],
    ),
    (
        "q_not_symmetric",
        lambda: scenario(reference=reference_model(q=[[1.0, 0.5], [0.0, 1.0]])),
        "reference.q",
        ["symmetric"],
    ),
    (
        "q_indefinite",
        lambda: scenario(reference=reference_model(q=[[1.0, 0.0], [0.0, -1.0]])),
        "reference.q",
        ["positive definite"],
    ),
    (
        "q_singular",
        lambda: scenario(reference=reference_model(q=[[1.0, 1.0], [1.0, 1.0]])),
        "reference.q",
        ["positive definite"],
    ),
    (
        "q_shape",
        lambda: scenario(reference=reference_model(q=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])),
        "reference.q",
        ["(2, 2)", "(2, 3)"],
    ),
    ("dt_zero", lambda: scenario(dt=0.0), "dt", ["positive"]),
    ("dt_negative", lambda: scenario(dt=-1e-3), "dt", ["positive"]),
    ("dt_above_t_final", lambda: scenario(dt=2.0), "dt", ["t_final"]),
    ("steps_not_whole", lambda: scenario(dt=0.3), "dt", ["whole"]),
    ("t_final_nan", lambda: scenario(t_final=math.nan), "t_final", ["finite"]),
    ("record_every_zero", lambda: scenario(record_every=0), "record_every", [">= 1"]),
    ("record_every_fraction", lambda: scenario(record_every=1.5), "record_every", ["integer"]),
    ("record_every_bool", lambda: scenario(record_every=True), "record_every", ["integer"]),
    (
        "direct_gamma_negative",
        lambda: scenario(controller=mmac.DirectMRAC(gamma=-1.0)),
        "controller.gamma",
        ["non-negative"],
    ),
    (
        "indirect_gamma_negative",
        lambda: scenario(controller=mmac.IndirectMRAC(theta0=[0.0, 0.0], gamma=-0.1)),
        "controller.gamma",
        ["non-negative"],
    ),
    (
        "second_level_gamma_negative",
        lambda: scenario(controller=second_level(gamma=-1.0)),
        "controller.gamma",
        ["non-negative"],
    ),
    (
        "alpha_gain_negative",
        lambda: scenario(controller=second_level(alpha_gain=-1.0)),
        "controller.alpha_gain",
        ["non-negative"],
    ),
    (
        "one_model",
        lambda: scenario(controller=second_level(models=[[1.0, 2.0]])),
        "controller.models",
        ["N >= 2"],
    ),
    ("table_unsorted", lambda: sig.table([0.0, 2.0, 1.0], [0.0, 1.0, 2.0]), "table.times", ["increasing"]),
    ("piecewise_repeated", lambda: sig.piecewise([0.0, 0.0], [0.0, 1.0]), "piecewise.times", ["increasing"]),
    ("table_values_length", lambda: sig.table([0.0, 1.0], [0.0]), "table.values", ["(2,)", "(1,)"]),
    ("square_period_zero", lambda: sig.square(1.0, 0.0), "square.period", ["positive"]),
    ("square_period_negative", lambda: sig.square(1.0, -2.0), "square.period", ["positive"]),
    ("sine_inf", lambda: sig.sine(1.0, math.inf), "sine.omega", ["finite"]),
    ("reference_input_nan", lambda: scenario(reference_input=math.nan), "reference_input", ["finite"]),
    ("method", lambda: scenario(method="rk45"), "method", ["rk45"]),
    ("plant_type", lambda: scenario(plant="plant"), "plant", ["mmac.Plant"]),
    ("controller_type", lambda: scenario(controller=None), "controller", ["SecondLevel"]),
    ("divergence_bound", lambda: scenario(divergence_bound=0.0), "divergence_bound", ["positive"]),
    ("replace_revalidates", lambda: scenario().replace(dt=0.3), "dt", ["whole"]),
    ("backend", lambda: mmac.simulate(scenario(), backend="julia"), "backend", ["julia"]),
    ("not_a_scenario", lambda: mmac.simulate({"plant": None}), "scenario", ["mmac.Scenario"]),
]


@pytest.mark.parametrize(
    ("make", "field", "fragments"), [c[1:] for c in PYTHON_CASES], ids=[c[0] for c in PYTHON_CASES]
)
def test_bad_input_raises_configuration_error_naming_the_field(make, field, fragments):
    error = _raise(make)
    assert error.field == field
    message = str(error)
    assert message.startswith(f"{field}:"), message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_valid_edge_values_are_accepted():
    """The validators are not stricter than documented (guards the cases above)."""
    scenario(record_every=np.int64(3), dt=0.5, t_final=1.0)
    scenario(controller=second_level(gamma=0.0, alpha_gain=0.0, adaptive=np.array([True, False, True])))
    scenario(reference=reference_model(q=[[2.0, 0.5], [0.5, 1.0]], x0=[0.0, 0.0]))
    sig.table([1.0], [7.0])
    scenario(t_final=1.0, dt=1.0 / 3.0)  # 3 steps: whole up to round-off


# --------------------------------------------------------------------------- the Rust boundary


def _base_spec():
    return mmac._spec.encode(scenario(reference=reference_model(q=[[2.0, 0.5], [0.5, 1.0]], x0=[0.5, 0.0])))


def _set(path, value):
    def corrupt(spec):
        *parents, last = path
        node = spec
        for key in parents:
            node = node[key]
        node[last] = value

    return corrupt


def _delete(path):
    def corrupt(spec):
        *parents, last = path
        node = spec
        for key in parents:
            node = node[key]
        del node[last]

    return corrupt


BAD_TERM = {"coefficient": 1.0, "kind": "table", "times": [1.0, 0.0], "values": [0.0, 1.0]}

# (id, corruption, accepted fields, substrings of the message)
CORE_CASES = [
    # The core takes n from x0, so a short x0 may be reported on either side of the mismatch.
    ("x0_length", _set(("plant", "x0"), [1.0, 0.0, 0.0]), {"plant.x0", "plant.theta"}, ["(2,)", "(3,)"]),
    ("x0_nan", _set(("plant", "x0"), [math.nan, 0.0]), {"plant.x0[0]"}, ["finite"]),
    ("x0_empty", _set(("plant", "x0"), []), {"plant.x0", "plant.theta"}, ["(0,)"]),
    ("x0_missing", _delete(("plant", "x0")), {"plant.x0"}, ["missing"]),
    ("x0_text", _set(("plant", "x0"), "1, 0"), {"plant.x0"}, ["list"]),
    ("x0_entry_text", _set(("plant", "x0", 1), "zero"), {"plant.x0[1]"}, ["number"]),
    ("plant_theta_number", _set(("plant", "theta", 0), 5.0), {"plant.theta[0]"}, ["mapping"]),
    ("gamma_missing", _delete(("controller", "gamma")), {"controller.gamma"}, ["missing"]),
    ("gamma_text", _set(("controller", "gamma"), "fast"), {"controller.gamma"}, ["number"]),
    ("gamma_negative", _set(("controller", "gamma"), -1.0), {"controller.gamma"}, ["non-negative"]),
    ("gamma_nan", _set(("controller", "gamma"), math.nan), {"controller.gamma"}, []),
    ("alpha_gain_inf", _set(("controller", "alpha_gain"), math.inf), {"controller.alpha_gain"}, []),
    ("not_hurwitz", _set(("reference", "theta"), [1.0, -1.0]), {"reference.theta"}, ["Hurwitz"]),
    (
        "reference_theta_length",
        _set(("reference", "theta"), [-6.0, -11.0, -6.0]),
        {"reference.theta"},
        ["(2,)", "(3,)"],
    ),
    ("q_not_symmetric", _set(("reference", "q"), [[1.0, 0.5], [0.0, 1.0]]), {"reference.q"}, ["symmetric"]),
    (
        "q_indefinite",
        _set(("reference", "q"), [[1.0, 0.0], [0.0, -1.0]]),
        {"reference.q"},
        ["positive definite"],
    ),
    ("q_entries", _set(("reference", "q"), [[1.0, 0.0]]), {"reference.q"}, ["(2, 2)"]),
    ("reference_x0_length", _set(("reference", "x0"), [1.0]), {"reference.x0"}, ["(2,)", "(1,)"]),
    (
        "model_row_length",
        _set(("controller", "models", 1), [1.0, 2.0, 3.0]),
        {"controller.models[1]"},
        ["(2,)", "(3,)"],
    ),
    (
        "model_inf",
        _set(("controller", "models", 2, 1), math.inf),
        {"controller.models[2][1]", "controller.models[2]"},
        ["finite"],
    ),
    ("one_model", _set(("controller", "models"), [[1.0, 2.0]]), {"controller.models"}, ["N = 1"]),
    ("no_models", _set(("controller", "models"), []), {"controller.models"}, ["N = 0"]),
    ("adaptive_length", _set(("controller", "adaptive"), [True]), {"controller.adaptive"}, ["(3,)", "(1,)"]),
    (
        "adaptive_type",
        _set(("controller", "adaptive"), [1.5, 0.0, 1.0]),
        {"controller.adaptive[0]"},
        ["bool"],
    ),
    ("alpha0_length", _set(("controller", "alpha0"), [0.5, 0.5]), {"controller.alpha0"}, ["(3,)", "(2,)"]),
    ("alpha0_sum", _set(("controller", "alpha0"), [0.5, 0.5, 0.5]), {"controller.alpha0"}, ["sum"]),
    ("controller_kind", _set(("controller", "kind"), "third_level"), {"controller.kind"}, ["third_level"]),
    ("method", _set(("method",), "rk45"), {"method"}, ["rk45"]),
    ("dt_text", _set(("dt",), "fast"), {"dt"}, ["number"]),
    ("dt_zero", _set(("dt",), 0.0), {"dt"}, ["positive"]),
    ("dt_above_t_final", _set(("dt",), 2.0), {"dt"}, ["t_final"]),
    ("steps_not_whole", _set(("dt",), 0.3), {"dt"}, ["whole"]),
    ("too_many_steps", _set(("dt",), 1e-300), {"dt"}, []),
    ("t_final_inf", _set(("t_final",), math.inf), {"t_final"}, []),
    ("record_every_zero", _set(("record_every",), 0), {"record_every"}, []),
    ("record_every_negative", _set(("record_every",), -3), {"record_every"}, []),
    ("record_every_fraction", _set(("record_every",), 1.5), {"record_every"}, []),
    ("record_every_huge", _set(("record_every",), 2**80), {"record_every"}, []),
    ("divergence_bound_negative", _set(("divergence_bound",), -1.0), {"divergence_bound"}, []),
    ("tolerance_nan", _set(("parameter_tolerance",), math.nan), {"parameter_tolerance"}, []),
    (
        "signal_kind",
        _set(("reference_input", "terms", 0, "kind"), "triangle"),
        {"reference_input.terms[0].kind"},
        ["triangle"],
    ),
    (
        "signal_unsorted_table",
        _set(("reference_input", "terms"), [BAD_TERM]),
        {"reference_input.terms[0].times"},
        ["increasing"],
    ),
    (
        "signal_empty_table",
        _set(("reference_input", "terms"), [dict(BAD_TERM, times=[], values=[])]),
        {"reference_input.terms[0].times"},
        ["(0,)"],
    ),
    (
        "signal_short_values",
        _set(("reference_input", "terms"), [dict(BAD_TERM, times=[0.0, 1.0], values=[1.0])]),
        {"reference_input.terms[0].values"},
        ["(2,)", "(1,)"],
    ),
    (
        "signal_square_period",
        _set(
            ("reference_input", "terms"),
            [{"coefficient": 1.0, "kind": "square", "period": 0.0, "phase": 0.0}],
        ),
        {"reference_input.terms[0].period"},
        ["positive"],
    ),
    (
        "signal_offset_nan",
        _set(("reference_input", "offset"), math.nan),
        {"reference_input.offset", "reference_input.offset[0]"},
        ["finite"],
    ),
    (
        "plant_signal_unsorted",
        _set(("plant", "theta", 1, "terms"), [dict(BAD_TERM, kind="piecewise")]),
        {"plant.theta[1].terms[0].times"},
        ["increasing"],
    ),
    (
        "signal_missing_omega",
        _set(("reference_input", "terms", 0), {"coefficient": 1.0, "kind": "sine", "phase": 0.0}),
        {"reference_input.terms[0].omega"},
        ["missing"],
    ),
    ("plant_missing", _delete(("plant",)), {"plant"}, ["missing"]),
    ("plant_none", _set(("plant",), None), {"plant"}, ["missing"]),
]


@pytest.mark.parametrize(
    ("corrupt", "fields", "fragments"), [c[1:] for c in CORE_CASES], ids=[c[0] for c in CORE_CASES]
)
def test_core_boundary_validates_the_spec(corrupt, fields, fragments):
    spec = _base_spec()
    corrupt(spec)
    error = _raise(lambda: _core.simulate(spec))
    assert error.field in fields, (error.field, str(error))
    for fragment in fragments:
        assert fragment in str(error), (fragment, str(error))


def test_core_accepts_the_uncorrupted_spec():
    data = _core.simulate(_base_spec())
    assert data["success"] is True
    assert data["x_p"].shape == (1001, 2)


@pytest.mark.parametrize("spec", [None, [1, 2], "plant", 3.0, {}], ids=repr)
def test_core_rejects_specs_that_are_not_mappings(spec):
    _raise(lambda: _core.simulate(spec))


def test_core_signal_evaluation_validates():
    error = _raise(lambda: _core.evaluate_signal({"offset": 0.0, "terms": [BAD_TERM]}, np.zeros(3)))
    assert error.field == "signal.terms[0].times"
    error = _raise(lambda: _core.evaluate_signal({"terms": []}, np.zeros(3)))
    assert error.field == "signal.offset"


def _mutations(value, path=()):
    """Every (path, replacement) that swaps one leaf or container of the spec for junk."""
    junk = [None, "junk", -1.0, math.nan, [], {}, True, 10**30]
    yield from ((path, j) for j in junk)
    if isinstance(value, dict):
        for key, child in value.items():
            yield from _mutations(child, (*path, key))
    elif isinstance(value, list):
        for i, child in enumerate(value):
            yield from _mutations(child, (*path, i))


def test_no_rust_panic_reaches_python():
    """Replaces every node of a full spec by junk values: each run either succeeds or raises an
    mmac error; a pyo3 PanicException (a BaseException) or any other exception fails."""
    base = _base_spec()
    base["controller"]["alpha0"] = [0.2, 0.3, 0.5]
    base["t_final"] = 0.01
    outcomes = {"ok": 0, "configuration": 0, "integration": 0}
    for path, junk in _mutations(base):
        if not path:
            continue
        spec = copy.deepcopy(base)
        _set(path, junk)(spec)
        try:
            data = _core.simulate(spec)
        except mmac.ConfigurationError as error:
            assert error.field is not None
            outcomes["configuration"] += 1
        except BaseException as error:
            pytest.fail(f"{path} = {junk!r}: {type(error).__module__}.{type(error).__name__}: {error}")
        else:
            outcomes["integration" if not data["success"] else "ok"] += 1
    assert outcomes["configuration"] > 100
    assert sum(outcomes.values()) > 300


# --------------------------------------------------------------------------- divergence


def _unstable(**changes):
    """Example 1's unstable plant (poles of s^2 - 3s - 5) without adaptation: diverges near 4.3 s."""
    return scenario(controller=mmac.DirectMRAC(gamma=0.0), t_final=5.0, record_every=7, **changes)


@pytest.mark.parametrize("backend", ["rust", "numpy"])
def test_divergence_raises_integration_error_with_the_partial_result(backend):
    with pytest.raises(mmac.IntegrationError) as info:
        mmac.simulate(_unstable(), backend=backend)
    error = info.value
    assert isinstance(error, RuntimeError) and isinstance(error, mmac.MmacError)
    assert not isinstance(error, ValueError)
    assert 3.0 < error.time < 5.0
    assert error.part == "x_p[1]"
    result = error.result
    assert isinstance(result, mmac.Result)
    assert result.success is False
    assert result.stats.steps == round(error.time / 1e-3) - 1
    # The partial trace ends with the last finite state, which is within the bound.
    assert result.time[-1] == pytest.approx(error.time - 1e-3, abs=1e-12)
    assert np.all(np.isfinite(result.x_p)) and np.abs(result.x_p).max() <= 1e8
    assert math.isnan(result.metrics.parameter_convergence_time)
    assert math.isnan(result.metrics.tracking_convergence_time)
    assert f"t = {error.time}" in str(error)


@pytest.mark.parametrize("backend", ["rust", "numpy"])
def test_divergence_without_raising_returns_the_partial_result(backend):
    result = mmac.simulate(_unstable(), backend=backend, raise_on_failure=False)
    assert result.success is False
    assert "diverged" in result.message
    assert f"t = {result.failure['time']}" in result.message
    assert result.failure["part"] == "x_p[1]"
    assert result.stats.steps < 5000
    # The record grid stops at the failure (every 7 steps, plus the last finite step).
    assert result.time.size == result.stats.steps // 7 + 1 + (1 if result.stats.steps % 7 else 0)


def test_both_backends_fail_at_the_same_time_and_part():
    rust = mmac.simulate(_unstable(), raise_on_failure=False)
    numpy = mmac.simulate(_unstable(), backend="numpy", raise_on_failure=False)
    assert rust.failure["time"] == numpy.failure["time"]
    assert rust.failure["part"] == numpy.failure["part"]
    assert rust.failure["value"] == pytest.approx(numpy.failure["value"], rel=1e-9)
    assert rust.stats.steps == numpy.stats.steps


@pytest.mark.parametrize("backend", ["rust", "numpy"])
def test_small_divergence_bound_names_the_component(backend):
    # State order is x_p, x_m, x_1..x_N, theta_1..theta_N: the states stay far below 12 in one
    # step, theta_0 = (-10, -10) is inside the bound and theta_1 = (15, -10) is the first beyond.
    small = scenario(controller=second_level(adaptive=True), divergence_bound=12.0)
    with pytest.raises(mmac.IntegrationError) as info:
        mmac.simulate(small, backend=backend)
    assert info.value.part == "theta_models[1][0]"
    assert info.value.time == pytest.approx(1e-3)
    assert info.value.result.stats.steps == 0
    assert info.value.result.time.tolist() == [0.0]


@pytest.mark.parametrize("backend", ["rust", "numpy"])
def test_overflow_to_infinity_is_a_failure_not_a_crash(backend):
    # Huge but finite models overflow u in the first step.
    huge = scenario(
        controller=second_level(models=[[1e300, 1e300], [-1e300, 1e300], [0.0, -1e300]]),
        divergence_bound=1e308,
    )
    with np.errstate(all="ignore"):  # the NumPy reference warns about the overflow it detects
        result = mmac.simulate(huge, backend=backend, raise_on_failure=False)
    assert result.success is False
    assert "non-finite" in result.message
    assert result.stats.steps == 0


# --------------------------------------------------------------------------- one contract


def test_scenario_that_constructs_is_one_the_core_accepts_record_every():
    """scenario.py promises "a Scenario that exists is one the core accepts". A record_every
    beyond the core's unsigned 64-bit integers breaks that promise if the Python layer lets it
    through (the NumPy backend then runs it and the Rust backend rejects it)."""
    try:
        huge = scenario(record_every=2**64, t_final=0.01)
    except mmac.ConfigurationError as error:
        assert error.field == "record_every"
        return
    for backend in ("rust", "numpy"):
        result = mmac.simulate(huge, backend=backend)
        assert result.time.tolist() == pytest.approx([0.0, 0.01])


def test_scenario_that_constructs_is_one_the_core_accepts_step_count():
    """The core refuses more than 1e10 steps (``dt`` field); a Scenario that the core would
    refuse must not construct. (Only constructed, never run.)"""
    with pytest.raises(mmac.ConfigurationError) as info:
        scenario(t_final=1e5, dt=1e-6)
    assert info.value.field == "dt"
