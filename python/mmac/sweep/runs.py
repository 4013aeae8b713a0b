"""One run of a sweep as a :class:`~mmac.Scenario`: the base with that run's row of every varied
field written in, as the core applies it (``Field::apply``). Below both the sweep runner and
:class:`~mmac.SweepResult`, which reconstructs its runs' scenarios through it."""

from __future__ import annotations

import operator
import warnings
from dataclasses import replace
from typing import Any, Dict, Mapping, Optional, Tuple, cast

import numpy as np

from .. import _core, _spec
from ..errors import HullWarning
from ..model._validate import fail
from ..model.scenario import Scenario
from ..model.transfer import TransferFunctionPlant

__all__ = ["SEED_FIELD", "scenario_for_run"]

#: The input name of the per-run noise seeds in ``SweepResult.inputs``.
SEED_FIELD = "measurement_noise.seed"


def scenario_for_run(scenario: Scenario, inputs: Mapping[str, np.ndarray], run: int) -> Scenario:
    """The scenario of run ``run`` of a sweep: ``scenario`` with row ``run`` of every varied
    field written in (what the Rust batch engine runs, as a Python :class:`Scenario`). A sweep
    does not warn about plants outside the models' hull, and neither does this."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HullWarning)
        return _scenario_for_run(scenario, inputs, run)


def _scenario_for_run(scenario: Scenario, inputs: Mapping[str, np.ndarray], run: int) -> Scenario:
    overrides = {k: np.ascontiguousarray(v, dtype=float) for k, v in inputs.items() if k != SEED_FIELD}
    seeds = inputs.get(SEED_FIELD)
    runs = len(next(iter(inputs.values())))
    run = _run_index(run, runs)
    if scenario.is_output:
        seed = None if seeds is None else int(np.asarray(seeds, dtype=np.uint64)[run])
        return _output_run(scenario, {name: values[run] for name, values in overrides.items()}, seed)
    # The core applies the run's overrides (Field::apply) and hands back the run's spec.
    spec = _core.run_spec(
        _spec.encode(scenario),
        overrides,
        runs,
        run,
        None if seeds is None else np.ascontiguousarray(seeds, dtype=np.uint64),
    )
    return _spec.rebuild(spec, scenario)


def _run_index(run: int, runs: int) -> int:
    """``run`` as an index into ``runs`` runs; negative counts from the end, as in NumPy."""
    try:
        index = operator.index(run)
    except TypeError:
        raise fail("run", f"expected an integer, got {type(run).__name__}") from None
    if not -runs <= index < runs:
        raise fail("run", f"expected an index of one of {runs} runs, got {index}")
    return index + runs if index < 0 else index


def _output_run(scenario: Scenario, row: Mapping[str, np.ndarray], seed: Optional[int]) -> Scenario:
    """An input-output run: ``scenario`` with one run's values (and its noise seed) written in
    as the core writes them (``SweepFamily for OutputScenario``): ``plant.theta``,
    ``controller.models`` and ``controller.theta0`` are coefficient vectors ``[numerator;
    denominator[1:]]``. The sweep has checked the names and shapes."""
    plant = cast(TransferFunctionPlant, scenario.plant)
    controller = scenario.controller
    terms = plant.m + 1

    def pair(c: np.ndarray) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
        return tuple(c[:terms].tolist()), (1.0, *c[terms:].tolist())

    plant_changes: Dict[str, Any] = {}
    controller_changes: Dict[str, Any] = {}
    changes: Dict[str, Any] = {}
    for name, values in row.items():
        if name == "plant.theta":
            plant_changes["numerator"], plant_changes["denominator"] = pair(values)
        elif name == "plant.x0":
            plant_changes["x0"] = tuple(values.tolist())
        elif name == "controller.models":
            controller_changes["models"] = tuple(pair(c) for c in values)
        elif name == "controller.theta0":
            controller_changes["initial"] = pair(values)
        elif name == "controller.alpha0":
            controller_changes["alpha0"] = tuple(values.tolist())
        elif name.startswith("controller."):
            controller_changes[name.split(".", 1)[1]] = float(values)
        else:
            changes[name] = float(values)
    if seed is not None and scenario.measurement_noise is not None:
        changes["measurement_noise"] = replace(scenario.measurement_noise, seed=seed)
    if plant_changes:
        changes["plant"] = replace(plant, **plant_changes)
    if controller_changes:
        changes["controller"] = replace(cast(Any, controller), **controller_changes)
    return scenario.replace(**changes) if changes else scenario
