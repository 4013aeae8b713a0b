"""Sweeps: many runs of one scenario on the Rust batch engine (:mod:`.runner`), their
results (:mod:`.result`), sampling of the varied fields (:mod:`.sampling`), TOML sweep
configurations (:mod:`.config`) and the ``mmac sweep`` job (:mod:`.job`)."""

from .runner import SWEEP_FIELDS, compare, scenario_for_run, simulate_many, sweep

__all__ = ["SWEEP_FIELDS", "compare", "scenario_for_run", "simulate_many", "sweep"]
