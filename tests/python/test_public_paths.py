"""Every module path users imported before the package was grouped by domain still imports,
and is the moved module itself (one object, so private helpers and monkeypatching agree)."""

from __future__ import annotations

import importlib

import pytest

import mmac

MOVED = {
    "mmac.signals": "mmac.model.signals",
    "mmac.robust": "mmac.model.robust",
    "mmac.noise": "mmac.model.noise",
    "mmac.placement": "mmac.model.placement",
    "mmac.scenario": "mmac.model.scenario",
    "mmac.controllers": "mmac.model.controllers",
    "mmac.linalg": "mmac.model.linalg",
    "mmac.sampling": "mmac.sweep.sampling",
    "mmac.sweep_result": "mmac.sweep.result",
    "mmac.sweep_config": "mmac.sweep.config",
    "mmac.sweep_job": "mmac.sweep.job",
    "mmac.report": "mmac.reproduce.report",
    "mmac.report_robustness": "mmac.reproduce.report_robustness",
}


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_module_path_is_the_moved_module(old: str) -> None:
    module = importlib.import_module(old)
    assert module is importlib.import_module(MOVED[old])
    for name in module.__all__:
        assert hasattr(module, name), f"{old}.{name}"


def test_the_public_api_is_all_there() -> None:
    for name in mmac.__all__:
        assert hasattr(mmac, name), name
    assert mmac.placement.excitation is mmac.simulation.excitation
    from mmac.reproduce import reproduce  # the function, from the package that replaced the module

    assert callable(reproduce)
