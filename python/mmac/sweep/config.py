"""Sweeps described in TOML: the base scenario, the methods to compare, what varies and how it
is sampled (the file ``mmac sweep CONFIG.toml`` reads).

.. code-block:: toml

    [sweep]
    runs = 1000          # number of runs
    seed = 0             # base seed of the samplers

    [scenario]           # shared by every method
    t_final = 30.0
    dt = 0.001
    plant = { theta = [5.0, 3.0], x0 = [1.0, 0.0] }
    reference = { theta = [-24.0, -8.0] }
    reference_input = [{ kind = "sine", amplitude = 10.0, omega = 1.0 },
                       { kind = "sine", amplitude = 5.0, omega = 3.0 }]

    [methods."first level"]
    kind = "indirect"    # "direct", "indirect", "second_level" or "switching"
    theta0 = [3.33, -1.67]
    gamma = 1.0

    [methods."second level"]
    kind = "second_level"
    models = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
    adaptive = true

    [vary."plant.theta"]
    sampler = "uniform_box"          # or "latin_hypercube", "values", "random_hull"
    lower = [0.0, 0.0]
    upper = [10.0, 6.0]

Robustness (issue 5): ``scenario.plant`` also takes ``input_disturbance`` (a number or a list
of terms like ``reference_input``), ``state_disturbance`` (n such entries) and ``actuator``
(``{ kind = "first_order", time_constant = 0.05 }`` or ``{ kind = "second_order",
natural_frequency = 20.0, damping = 0.7 }``); ``scenario.measurement_noise = { std = 0.01,
seed = 1 }`` with ``sweep.noise_seed`` giving run i the seed ``derive_seed(noise_seed, i)``;
every method takes ``modification = { kind = "sigma", sigma = 0.1 }`` (or ``"e"``,
``"projection"`` with ``lower``/``upper``, ``"dead_zone"`` with ``width``) and ``normalized``.
A ``second_level`` method takes ``estimator = "differential"`` (the default),
``{ kind = "forgetting", sigma = 0.1 }`` or ``{ kind = "algebraic", at = [0.5] }`` (with
``every_step``, ``min_singular``, ``pair_spacing`` as :class:`mmac.Algebraic` has them).
``scenario.arithmetic = "fast"`` runs with fused multiply-add (``mmac.Scenario.arithmetic``).

Input-output scenarios (issue 13): ``scenario.plant = { numerator = [2.0, 6.0], denominator =
[1.0, -1.0, 2.0] }`` (a :class:`mmac.TransferFunctionPlant`, with ``x0`` and
``input_disturbance``), ``scenario.reference = { numerator = [...], denominator = [...] }``
(omitted for identification only) and the methods ``kind = "output_second_level"`` (``models``
a list of ``{ numerator, denominator }`` tables, ``adaptive``, ``gamma``, ``alpha_gain``,
``alpha0``, ``estimator``, ``filter``, ``control``, ``min_gain``, ``control_filter``,
``modification = { kind = "sigma", sigma = ... }``) and ``kind = "output_indirect"`` (``initial``
one such table, and the same options but the bank's). ``vary."plant.theta"`` then draws
coefficient vectors ``[numerator; denominator[1:]]``, and ``random_hull`` draws
``controller.models`` as such vectors around them.

Samplers: ``uniform_box`` and ``latin_hypercube`` (``lower``, ``upper``: numbers or vectors),
``values`` (``values``: one entry per run), ``random_hull`` (for ``controller.models``:
``n_models`` models drawn around each run's ``plant.theta`` with ``spread``). The field
``k``-th in the file draws from ``numpy.random.default_rng([seed, k])``, so a config gives the
same runs everywhere. Every key is checked: an unknown key, a wrong type or a wrong length is a
:class:`~mmac.ConfigurationError` naming it (``vary."plant.theta".lower``). The drawn values
are checked by the core against every method when the config is loaded, with the words a
sweep gives (``vary."plant.theta": expected shape (runs, 2), ...``,
``methods."m".runs[3].controller.gamma: ...``).
"""

from __future__ import annotations

import pathlib
import sys
import warnings
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping

import numpy as np

from .. import _core, _spec, placement, sampling, signals
from ..errors import ConfigurationError, HullWarning
from ..model import robust
from ..model._validate import renamed
from ..model.controllers import (
    Algebraic,
    DirectMRAC,
    Forgetting,
    IndirectMRAC,
    SecondLevel,
    SwitchingTuning,
)
from ..model.noise import GaussianNoise
from ..model.scenario import Plant, ReferenceModel, Scenario
from ..model.transfer import (
    OutputIndirectMRAC,
    OutputReferenceModel,
    OutputSecondLevel,
    TransferFunctionPlant,
)
from .budget import BYTES_PER_RUN, require_within_budget

__all__ = ["SweepConfig", "load", "loads"]

_TOP = {"sweep", "scenario", "methods", "vary"}
#: Most runs one configuration may ask for (the sampled inputs are held in memory).
MAX_RUNS = 10_000_000
_SWEEP_KEYS = {"runs", "seed", "traces", "noise_seed"}
_SCENARIO_KEYS = {
    "plant",
    "reference",
    "reference_input",
    "t_final",
    "dt",
    "record_every",
    "method",
    "parameter_tolerance",
    "tracking_tolerance",
    "divergence_bound",
    "measurement_noise",
    "arithmetic",
}
_LAW_KEYS = {"modification", "normalized"}
_METHOD_KEYS = {
    "direct": {"kind", "k0", "gamma", *_LAW_KEYS},
    "indirect": {"kind", "theta0", "gamma", *_LAW_KEYS},
    "second_level": {
        "kind",
        "models",
        "adaptive",
        "gamma",
        "alpha_gain",
        "alpha0",
        "alpha_constraint",
        "estimator",
        *_LAW_KEYS,
    },
    "switching": {
        "kind",
        "models",
        "adaptive",
        "gamma",
        "c1",
        "c2",
        "forgetting",
        "hysteresis",
        "dwell_time",
        "initial_model",
        "tuning",
        *_LAW_KEYS,
    },
}
_OUTPUT_OPTIONS = {"gamma", "filter", "control", "min_gain", "control_filter", "modification"}
_METHOD_KEYS.update(
    {
        "output_indirect": {"kind", "initial", *_OUTPUT_OPTIONS},
        "output_second_level": {
            "kind",
            "models",
            "adaptive",
            "alpha_gain",
            "alpha0",
            "estimator",
            *_OUTPUT_OPTIONS,
        },
    }
)
_OUTPUT_PLANT_KEYS = {"numerator", "denominator", "x0", "input_disturbance"}
_MODIFICATION_KEYS = {
    "sigma": {"kind", "sigma"},
    "e": {"kind", "sigma"},
    "projection": {"kind", "lower", "upper"},
    "dead_zone": {"kind", "width"},
}
_ESTIMATOR_KEYS = {
    "differential": {"kind"},
    "forgetting": {"kind", "sigma"},
    "algebraic": {"kind", "at", "every_step", "min_singular", "pair_spacing", "sigma"},
}
_ACTUATOR_KEYS = {
    "first_order": {"kind", "time_constant"},
    "second_order": {"kind", "natural_frequency", "damping"},
}
_PLANT_KEYS = {"theta", "x0", "input_disturbance", "state_disturbance", "actuator"}
_SAMPLER_KEYS = {
    "uniform_box": {"sampler", "lower", "upper"},
    "latin_hypercube": {"sampler", "lower", "upper"},
    "values": {"sampler", "values"},
    "random_hull": {"sampler", "n_models", "spread"},
}
_SIGNAL_KEYS = {
    "constant": {"kind", "value"},
    "sine": {"kind", "amplitude", "omega", "phase"},
    "cosine": {"kind", "amplitude", "omega", "phase"},
    "square": {"kind", "amplitude", "period", "phase"},
    "step": {"kind", "amplitude", "t0"},
}


def _key(path: str, key: str) -> str:
    return f"{path}.{key}" if key.replace("_", "").isalnum() else f'{path}."{key}"'


def _table(value: Any, path: str) -> Dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigurationError(f"{path}: expected a table, got {type(value).__name__}", field=path)
    return dict(value)


def _only(table: Mapping[str, Any], allowed: Any, path: str) -> None:
    for key in table:
        if key not in allowed:
            field = _key(path, key)
            raise ConfigurationError(
                f"{field}: unknown field; expected any of {', '.join(sorted(allowed))}", field=field
            )


def _require(table: Mapping[str, Any], key: str, path: str) -> Any:
    if key not in table:
        field = _key(path, key)
        raise ConfigurationError(f"{field}: missing", field=field)
    return table[key]


def _number(value: Any, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigurationError(f"{path}: expected a number, got {value!r}", field=path)
    return float(value)


def _integer(value: Any, path: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigurationError(f"{path}: expected an integer >= {minimum}, got {value!r}", field=path)
    return value


def _string(value: Any, path: str, choices: Any) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ConfigurationError(
            f"{path}: expected one of {', '.join(sorted(choices))}, got {value!r}", field=path
        )
    return value


def _prefixed(error: ConfigurationError, prefix: str, replacing: str = "") -> ConfigurationError:
    """A validation error of a built object restated at its place in the config: the field
    ``replacing.rest`` (or any field, if ``replacing`` is empty) becomes ``prefix.rest``."""
    field = error.field or ""
    message = str(error)
    if field and message.startswith(f"{field}:"):
        message = message[len(field) + 1 :].lstrip()
    if replacing and (field == replacing or field.startswith(replacing + ".")):
        field = field[len(replacing) :].lstrip(".")
    new = f"{prefix}.{field}" if field else prefix
    return ConfigurationError(f"{new}: {message}", field=new)


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep configuration (the parsed TOML as plain data in ``data``)."""

    data: Dict[str, Any]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SweepConfig:
        """Validates a configuration given as nested dicts (what a TOML parser returns)."""
        config = cls(_table(data, "config"))
        _only(config.data, _TOP, "config")
        config.runs  # noqa: B018 - validates [sweep]
        config.noise_seed  # noqa: B018
        config._check_runs(config.scenarios(), config.overrides())
        return config

    def _check_runs(self, scenarios: Mapping[str, Scenario], overrides: Mapping[str, np.ndarray]) -> None:
        """The core checks every method's runs now, as the sweep will, with the sweep's words:
        ``vary."plant.theta"`` for the drawn array, ``methods."m".runs[3].controller.gamma``
        for a value one method's run refuses."""
        arrays = {name: np.ascontiguousarray(values, dtype=float) for name, values in overrides.items()}
        for name, scenario in scenarios.items():
            spec = _spec.encode_any(scenario)
            try:
                # validate_batch checks the arrays (check_arrays) before every run.
                _core.validate_batch(spec, arrays, self.runs)
            except ConfigurationError as error:
                field = error.field or ""
                if field.startswith("overrides["):
                    varied = field[len('overrides["') : field.index('"]')]
                    raise renamed(error, f'overrides["{varied}"]', _key("vary", varied)) from None
                raise renamed(error, "runs[", f"{_key('methods', name)}.runs[") from None

    # -- the parts ----------------------------------------------------------------------
    @property
    def _sweep(self) -> Dict[str, Any]:
        table = _table(_require(self.data, "sweep", "config"), "sweep")
        _only(table, _SWEEP_KEYS, "sweep")
        return table

    @property
    def runs(self) -> int:
        runs = _integer(_require(self._sweep, "runs", "sweep"), "sweep.runs", 1)
        if runs > MAX_RUNS:
            raise ConfigurationError(
                f"sweep.runs: expected at most {MAX_RUNS:.0e} runs in one configuration, got {runs}",
                field="sweep.runs",
            )
        tables = self.data.get("methods")
        methods = max(len(tables), 1) if isinstance(tables, dict) else 1
        require_within_budget(
            float(runs) * methods * BYTES_PER_RUN, f"{methods} methods x {runs} runs", "sweep.runs"
        )
        return runs

    @property
    def seed(self) -> int:
        return _integer(self._sweep.get("seed", 0), "sweep.seed", 0)

    @property
    def traces(self) -> int:
        return _integer(self._sweep.get("traces", 0), "sweep.traces", 0)

    @property
    def noise_seed(self) -> Any:
        """Base seed of the runs' measurement noise seeds, or None (every run the scenario's)."""
        if "noise_seed" not in self._sweep:
            return None
        seed = _integer(self._sweep["noise_seed"], "sweep.noise_seed", 0)
        if "measurement_noise" not in self._scenario_table():
            raise ConfigurationError(
                "sweep.noise_seed: the scenario has no measurement_noise to seed", field="sweep.noise_seed"
            )
        return seed

    def _scenario_table(self) -> Dict[str, Any]:
        table = _table(_require(self.data, "scenario", "config"), "scenario")
        _only(table, _SCENARIO_KEYS, "scenario")
        return table

    def _methods(self) -> Dict[str, Dict[str, Any]]:
        methods = _table(_require(self.data, "methods", "config"), "methods")
        if not methods:
            raise ConfigurationError("methods: expected at least one method", field="methods")
        return {name: _table(table, _key("methods", name)) for name, table in methods.items()}

    def _vary(self) -> Dict[str, Dict[str, Any]]:
        vary = _table(_require(self.data, "vary", "config"), "vary")
        if not vary:
            raise ConfigurationError("vary: expected at least one varied field", field="vary")
        out = {}
        for name, table in vary.items():
            path = _key("vary", name)
            _core.sweep_field(name, path)
            out[name] = _table(table, path)
        return out

    # -- building -----------------------------------------------------------------------
    def scenarios(self) -> Dict[str, Scenario]:
        """The base scenario of each method, by name."""
        table = self._scenario_table()
        plant_table = _table(_require(table, "plant", "scenario"), "scenario.plant")
        plant: Any
        reference: Any
        if _is_output(plant_table):
            plant, reference = _output_plant_and_reference(table, plant_table)
        else:
            plant, reference = _plant_and_reference(table, plant_table)
        r = _reference_input(table.get("reference_input", []), "scenario.reference_input")
        special = {"plant", "reference", "reference_input", "measurement_noise"}
        timing: Dict[str, Any] = {k: table[k] for k in _SCENARIO_KEYS - special if k in table}
        if "measurement_noise" in table:
            timing["measurement_noise"] = _noise(table["measurement_noise"], "scenario.measurement_noise")
        out = {}
        first_models = self._first_models(plant)
        # The base plant and models stand for every run's; whether the base plant lies in the
        # base models' hull says nothing when either varies.
        quiet = bool({"plant.theta", "controller.models"} & set(self._vary()))
        for name, method in self._methods().items():
            path = _key("methods", name)
            controller = _controller(method, path, first_models)
            try:
                with warnings.catch_warnings():
                    if quiet:
                        warnings.simplefilter("ignore", HullWarning)
                    out[name] = Scenario(
                        plant=plant, reference=reference, controller=controller, reference_input=r, **timing
                    )
            except ConfigurationError as error:
                if (error.field or "").startswith("controller"):
                    raise _prefixed(error, path, replacing="controller") from None
                raise _prefixed(error, "scenario") from None
            except TypeError as error:
                raise ConfigurationError(f"scenario: {error}", field="scenario") from None
        return out

    def _first_models(self, plant: Any) -> Any:
        """Run 0's models when ``controller.models`` varies (the base needs some): parameter
        vectors, or for an input-output plant the transfer functions of its coefficient
        vectors."""
        vary = self._vary()
        if "controller.models" not in vary:
            return None
        models = self.overrides()["controller.models"][0]
        if isinstance(plant, TransferFunctionPlant):
            return [placement.transfer_function(c, plant.m) for c in models]
        return models

    def overrides(self) -> Dict[str, np.ndarray]:
        """The varied fields as arrays (runs, ...), drawn by their samplers."""
        runs, seed = self.runs, self.seed
        table = self._scenario_table()
        plant = _table(table.get("plant", {}), "scenario.plant")
        out: Dict[str, np.ndarray] = {}
        vary = self._vary()
        # random_hull draws around plant.theta, so that field is sampled first.
        order = sorted(vary, key=lambda name: name != "plant.theta")
        index = {name: k for k, name in enumerate(vary)}
        for name in order:
            spec = vary[name]
            path = _key("vary", name)
            kind = _string(_require(spec, "sampler", path), f"{path}.sampler", _SAMPLER_KEYS)
            _only(spec, _SAMPLER_KEYS[kind], path)
            rng_seed = [seed, index[name]]
            if kind in ("uniform_box", "latin_hypercube"):
                lower = _vector(_require(spec, "lower", path), f"{path}.lower")
                upper = _vector(_require(spec, "upper", path), f"{path}.upper", len(lower))
                draw = sampling.uniform_box if kind == "uniform_box" else sampling.latin_hypercube
                try:
                    values = _draw(draw, lower, upper, runs, rng_seed)
                except ConfigurationError as error:
                    raise _prefixed(error, path) from None
                scalar = not isinstance(spec["lower"], list)
                out[name] = values[:, 0] if scalar else values
            elif kind == "values":
                try:
                    values = np.array(_require(spec, "values", path), dtype=float)
                except (TypeError, ValueError):
                    raise ConfigurationError(
                        f"{path}.values: expected numbers, one entry of the same shape per run",
                        field=f"{path}.values",
                    ) from None
                if values.shape[:1] != (runs,):
                    raise ConfigurationError(
                        f"{path}.values: expected {runs} entries (one per run), got shape {values.shape}",
                        field=f"{path}.values",
                    )
                out[name] = values
            else:
                if name != "controller.models":
                    raise ConfigurationError(
                        f"{path}.sampler: random_hull draws controller.models only", field=f"{path}.sampler"
                    )
                n_models = _integer(_require(spec, "n_models", path), f"{path}.n_models", 2)
                # Drawn here, before any run: the hulls alone must fit (and the runs' results).
                require_within_budget(
                    16.0 * runs * n_models * max(len(plant.get("theta", [])), 1),
                    f"random hulls of {n_models} models for {runs} runs",
                    f"{path}.n_models",
                )
                spread = _number(spec.get("spread", 1.0), f"{path}.spread")
                if not spread >= 0.0:
                    raise ConfigurationError(
                        f"{path}.spread: expected a number >= 0, got {spread}", field=f"{path}.spread"
                    )
                centres = out.get("plant.theta")
                if centres is None:
                    centres = np.tile(_base_point(plant), (runs, 1))
                rng = np.random.default_rng(rng_seed)
                out[name] = np.stack(
                    [placement.random_hull(c, n_models, rng, spread=spread) for c in centres]
                )
        return {name: out[name] for name in vary}

    # -- TOML ---------------------------------------------------------------------------
    def to_toml(self) -> str:
        """The configuration as TOML text (:func:`loads` of it gives an equal config), written
        by tomli-w."""
        import tomli_w

        return tomli_w.dumps(_plain(self.data))


def _is_output(plant_table: Mapping[str, Any]) -> bool:
    """Whether ``scenario.plant`` is a transfer function (numerator and denominator)."""
    return bool({"numerator", "denominator"} & set(plant_table))


def _base_point(plant_table: Mapping[str, Any]) -> np.ndarray:
    """The base plant's point in parameter space: theta, or an input-output plant's
    coefficient vector ``[numerator; denominator[1:]]`` (where random hulls centre)."""
    if _is_output(plant_table):
        numerator = plant_table.get("numerator", [])
        denominator = plant_table.get("denominator", [1.0])
        return np.array([*numerator, *denominator[1:]], dtype=float)
    return np.array(plant_table.get("theta", []), dtype=float)


def _plant_and_reference(table: Dict[str, Any], plant_table: Dict[str, Any]) -> Any:
    """``scenario.plant`` and ``scenario.reference`` of a state-feedback sweep."""
    _only(plant_table, _PLANT_KEYS, "scenario.plant")
    reference_table = _table(_require(table, "reference", "scenario"), "scenario.reference")
    _only(reference_table, {"theta", "q", "x0"}, "scenario.reference")
    # Missing keys are named with their full path already: looked up outside the try.
    theta, x0 = (_require(plant_table, key, "scenario.plant") for key in ("theta", "x0"))
    reference_theta = _require(reference_table, "theta", "scenario.reference")
    try:
        plant = Plant(theta=theta, x0=x0, **_plant_extras(plant_table))
        reference = ReferenceModel(
            theta=reference_theta, **{k: v for k, v in reference_table.items() if k != "theta"}
        )
    except ConfigurationError as error:
        raise _prefixed(error, "scenario") from None
    return plant, reference


def _output_plant_and_reference(table: Dict[str, Any], plant_table: Dict[str, Any]) -> Any:
    """``scenario.plant`` (a transfer function) and ``scenario.reference`` (one too, or absent
    for identification only) of an input-output sweep."""
    _only(plant_table, _OUTPUT_PLANT_KEYS, "scenario.plant")
    numerator, denominator = (
        _require(plant_table, key, "scenario.plant") for key in ("numerator", "denominator")
    )
    extras: Dict[str, Any] = {}
    if "input_disturbance" in plant_table:
        extras["input_disturbance"] = _signal(
            plant_table["input_disturbance"], "scenario.plant.input_disturbance"
        )
    reference = None
    if "reference" in table:
        reference_table = _table(table["reference"], "scenario.reference")
        _only(reference_table, {"numerator", "denominator"}, "scenario.reference")
        reference_pair = [
            _require(reference_table, key, "scenario.reference") for key in ("numerator", "denominator")
        ]
    try:
        plant = TransferFunctionPlant(numerator, denominator, x0=plant_table.get("x0"), **extras)
        if "reference" in table:
            reference = OutputReferenceModel(*reference_pair)
    except ConfigurationError as error:
        raise _prefixed(error, "scenario") from None
    return plant, reference


def _transfer_function_table(value: Any, path: str) -> Any:
    """A ``{ numerator = [...], denominator = [...] }`` table as a (numerator, denominator) pair."""
    table = _table(value, path)
    _only(table, {"numerator", "denominator"}, path)
    return tuple(_require(table, key, path) for key in ("numerator", "denominator"))


def _draw(draw: Any, lower: List[float], upper: List[float], runs: int, rng_seed: List[int]) -> np.ndarray:
    # The samplers take an integer seed; a [seed, k] pair becomes one through SeedSequence.
    seed = int(np.random.SeedSequence(rng_seed).generate_state(1)[0])
    return np.asarray(draw(lower, upper, runs, seed=seed))


def _vector(value: Any, path: str, length: Any = None) -> List[float]:
    values = value if isinstance(value, list) else [value]
    numbers = [_number(v, f"{path}[{i}]") for i, v in enumerate(values)]
    if length is not None and len(numbers) != length:
        raise ConfigurationError(
            f"{path}: expected {length} entries like lower, got {len(numbers)}", field=path
        )
    return numbers


def _reference_input(terms: Any, path: str) -> signals.Signal:
    if isinstance(terms, (int, float)) and not isinstance(terms, bool):
        return signals.constant(float(terms))
    if not isinstance(terms, list):
        raise ConfigurationError(f"{path}: expected a number or a list of terms, got {terms!r}", field=path)
    total = signals.constant(0.0)
    for i, term in enumerate(terms):
        where = f"{path}[{i}]"
        table = _table(term, where)
        kind = _string(_require(table, "kind", where), f"{where}.kind", _SIGNAL_KEYS)
        _only(table, _SIGNAL_KEYS[kind], where)
        get = {k: _number(v, f"{where}.{k}") for k, v in table.items() if k != "kind"}
        try:
            if kind == "constant":
                total = total + get.get("value", 0.0)
            elif kind in ("sine", "cosine"):
                make = signals.sine if kind == "sine" else signals.cosine
                total = total + make(
                    get.get("amplitude", 1.0), _require(get, "omega", where), get.get("phase", 0.0)
                )
            elif kind == "square":
                total = total + signals.square(
                    get.get("amplitude", 1.0), _require(get, "period", where), get.get("phase", 0.0)
                )
            else:
                total = total + signals.step(_require(get, "t0", where), get.get("amplitude", 1.0))
        except ConfigurationError as error:
            if (error.field or "").startswith(where):
                raise
            # The primitive names its field by its kind (``square.period``): here it is the
            # term's key, ``reference_input[0].period``.
            raise _prefixed(error, where, replacing=kind) from None
    return total


def _signal(value: Any, path: str) -> signals.Signal:
    """A signal: a number or a list of terms (as ``reference_input``)."""
    return _reference_input(value, path)


def _plant_extras(table: Dict[str, Any]) -> Dict[str, Any]:
    """The plant's disturbances and actuator from ``scenario.plant``."""
    path = "scenario.plant"
    extras: Dict[str, Any] = {}
    if "input_disturbance" in table:
        extras["input_disturbance"] = _signal(table["input_disturbance"], f"{path}.input_disturbance")
    if "state_disturbance" in table:
        entries = table["state_disturbance"]
        if not isinstance(entries, list):
            raise ConfigurationError(
                f"{path}.state_disturbance: expected a list of n entries, got {entries!r}",
                field=f"{path}.state_disturbance",
            )
        extras["state_disturbance"] = [
            _signal(entry, f"{path}.state_disturbance[{j}]") for j, entry in enumerate(entries)
        ]
    if "actuator" in table:
        where = f"{path}.actuator"
        actuator = _table(table["actuator"], where)
        kind = _string(_require(actuator, "kind", where), f"{where}.kind", _ACTUATOR_KEYS)
        _only(actuator, _ACTUATOR_KEYS[kind], where)
        numbers = {k: _number(v, f"{where}.{k}") for k, v in actuator.items() if k != "kind"}
        try:
            extras["actuator"] = (
                robust.FirstOrderLag(**numbers) if kind == "first_order" else robust.SecondOrderLag(**numbers)
            )
        except TypeError as error:
            raise ConfigurationError(f"{where}: {error}", field=where) from None
    return extras


def _noise(value: Any, path: str) -> GaussianNoise:
    table = _table(value, path)
    _only(table, {"std", "seed"}, path)
    std, seed = (_require(table, key, path) for key in ("std", "seed"))
    try:
        return GaussianNoise(std, seed=seed)
    except ConfigurationError as error:
        raise _prefixed(error, path, replacing="measurement_noise") from None


def _modification(value: Any, path: str) -> Any:
    table = _table(value, path)
    kind = _string(_require(table, "kind", path), f"{path}.kind", _MODIFICATION_KEYS)
    _only(table, _MODIFICATION_KEYS[kind], path)
    options = {k: v for k, v in table.items() if k != "kind"}
    make = {
        "sigma": robust.SigmaModification,
        "e": robust.EModification,
        "projection": robust.Projection,
        "dead_zone": robust.DeadZone,
    }
    try:
        return make[kind](**options)
    except TypeError as error:
        raise ConfigurationError(f"{path}: {error}", field=path) from None


def _estimator(value: Any, path: str) -> Any:
    """``"differential"`` or a table ``{ kind = "forgetting", sigma = 0.1 }`` /
    ``{ kind = "algebraic", at = [0.5], ... }``."""
    if isinstance(value, str):
        _string(value, path, {"differential"})
        return value
    table = _table(value, path)
    kind = _string(_require(table, "kind", path), f"{path}.kind", _ESTIMATOR_KEYS)
    _only(table, _ESTIMATOR_KEYS[kind], path)
    options = {k: v for k, v in table.items() if k != "kind"}
    if kind == "differential":
        return kind
    make: Dict[str, Any] = {"forgetting": Forgetting, "algebraic": Algebraic}
    try:
        return make[kind](**options)
    except ConfigurationError as error:
        raise _prefixed(error, path, replacing="controller.estimator") from None
    except TypeError as error:
        raise ConfigurationError(f"{path}: {error}", field=path) from None


def _controller(table: Dict[str, Any], path: str, first_models: Any) -> Any:
    kind = _string(_require(table, "kind", path), f"{path}.kind", _METHOD_KEYS)
    _only(table, _METHOD_KEYS[kind], path)
    options = {k: v for k, v in table.items() if k != "kind"}
    if "modification" in options:
        options["modification"] = _modification(options["modification"], f"{path}.modification")
    if "estimator" in options:
        options["estimator"] = _estimator(options["estimator"], f"{path}.estimator")
    if kind == "output_indirect" and "initial" in options:
        options["initial"] = _transfer_function_table(options["initial"], f"{path}.initial")
    if kind == "output_second_level" and "models" in options:
        models = options["models"]
        if not isinstance(models, list):
            raise ConfigurationError(
                f"{path}.models: expected a list of {{ numerator, denominator }} tables",
                field=f"{path}.models",
            )
        options["models"] = [_transfer_function_table(m, f"{path}.models[{i}]") for i, m in enumerate(models)]
    if kind.startswith("output") and "modification" in options:
        if not isinstance(options["modification"], robust.SigmaModification):
            raise ConfigurationError(
                f'{path}.modification: input-output banks take {{ kind = "sigma", sigma = ... }} only',
                field=f"{path}.modification",
            )
    try:
        if kind == "direct":
            return DirectMRAC(**options)
        if kind == "output_indirect":
            return OutputIndirectMRAC(**options)
        if kind == "indirect":
            return IndirectMRAC(**options)
        if "models" not in options:
            if first_models is None:
                raise ConfigurationError(
                    f"{path}.models: missing (and controller.models is not varied)", field=f"{path}.models"
                )
            options["models"] = first_models
        if kind == "switching":
            return SwitchingTuning(**options)
        if kind == "output_second_level":
            return OutputSecondLevel(**options)
        return SecondLevel(**options)
    except ConfigurationError as error:
        if error.field and error.field.startswith(path):
            raise
        raise _prefixed(error, path, replacing="controller") from None
    except TypeError as error:
        raise ConfigurationError(f"{path}: {error}", field=path) from None


def loads(text: str) -> SweepConfig:
    """Parses and validates TOML text."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - Python < 3.11
        import tomli as tomllib
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigurationError(f"config: not valid TOML: {error}", field="config") from None
    return SweepConfig.from_dict(data)


def load(path: Any) -> SweepConfig:
    """Reads and validates a TOML file."""
    file = pathlib.Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigurationError(
            f"config: cannot read {str(file)!r}: {error.strerror or error}", field="config"
        ) from None
    return loads(text)


# ----------------------------------------------------------------------------- TOML writer


def _plain(value: Any) -> Any:
    """``value`` in the types tomli-w writes: NumPy scalars and tuples as Python numbers and
    lists (a NumPy float's repr is not TOML)."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return value
