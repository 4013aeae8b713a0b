"""Type stubs of the native module ``mmac._core`` (rust/python/mod.rs).

The functions take and return the plain specification and result dicts described in
docs/architecture.md; the public API in :mod:`mmac` wraps them.
"""

from typing import Any, Callable, Dict, List, Optional, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

from mmac._spec import OutputRunData, OutputScenarioSpec, ReferenceSpec, RunData, ScenarioSpec, SignalSpec

__version__: str
SWEEP_FIELDS: Dict[str, str]
METRIC_NAMES: Tuple[str, ...]
__all__ = [
    "METRIC_NAMES",
    "SWEEP_FIELDS",
    "__version__",
    "check_overrides",
    "divergence",
    "evaluate_signal",
    "is_hurwitz",
    "lyapunov",
    "run_spec",
    "simulate",
    "simulate_batch",
    "sweep_field",
    "validate",
    "validate_batch",
    "validate_primitive",
    "validate_reference",
    "validate_signal",
]

@overload
def simulate(spec: ScenarioSpec, poll: Optional[Callable[[], Any]] = None) -> RunData:
    """Runs one scenario given as ``mmac._spec.encode(scenario)`` (or ``encode_output``);
    returns arrays, metrics, stats, status. ``poll()`` is called about every 0.1 s of a long
    run; an exception from it stops the run and is raised. MemoryError if the system refuses
    the run's record."""

@overload
def simulate(spec: OutputScenarioSpec, poll: Optional[Callable[[], Any]] = None) -> OutputRunData: ...
def validate(spec: Union[ScenarioSpec, OutputScenarioSpec]) -> None:
    """Validates a scenario specification (every field); raises ConfigurationError naming it."""

def validate_reference(spec: ReferenceSpec) -> None:
    """Validates a reference model specification on its own (order = len(theta))."""

def check_overrides(
    spec: Union[ScenarioSpec, OutputScenarioSpec], overrides: Dict[str, npt.NDArray[np.float64]]
) -> int:
    """Checks a sweep's overrides against ``spec`` (field names, the controller has them,
    shapes (runs, ...), one run count, finite values); returns the number of runs."""

def sweep_field(name: str, field: str) -> str:
    """One run's shape of the sweep field ``name`` (as in ``SWEEP_FIELDS``); the core's
    "cannot vary" error naming ``field`` otherwise."""

def validate_batch(
    spec: Union[ScenarioSpec, OutputScenarioSpec], overrides: Dict[str, npt.NDArray[np.float64]], runs: int
) -> None:
    """Validates every run of a sweep before any runs (``runs[i].field`` in the message)."""

def run_spec(
    spec: ScenarioSpec,
    overrides: Dict[str, npt.NDArray[np.float64]],
    runs: int,
    run: int,
    seeds: Optional[npt.NDArray[np.uint64]] = None,
) -> ScenarioSpec:
    """The spec of run ``run`` of a sweep: ``spec`` with that run's overrides (and seed) applied
    (state feedback; an input-output run is written in Python, ``mmac.sweep.runs``)."""

def simulate_batch(
    spec: Union[ScenarioSpec, OutputScenarioSpec],
    overrides: Dict[str, npt.NDArray[np.float64]],
    runs: int,
    first_run: int = 0,
    threads: int = 0,
    traced_runs: int = 0,
    progress: Optional[Callable[[int], Any]] = None,
    engine: str = "auto",
    seeds: Optional[npt.NDArray[np.uint64]] = None,
) -> Dict[str, Any]:
    """Runs ``runs`` runs of ``spec``, run i with row i of every override (dotted field ->
    array (runs, ...)), on ``threads`` threads (0: all cores); ``first_run`` is the sweep-wide
    index of run 0. Returns per-run metric arrays, success, message, failure_time, steps,
    wall_time and the result dicts of runs with a sweep-wide index below ``traced_runs``.
    ``engine``: "auto" (SIMD ensembles where possible, for either family) or "scalar";
    ``seeds``: each run's measurement noise seed. For an input-output spec
    ``plant.theta`` and ``controller.models`` rows are coefficient vectors."""

def evaluate_signal(spec: SignalSpec, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Evaluates a signal specification at the times ``t`` (s), shape (K,)."""

def validate_signal(spec: SignalSpec, field: str) -> None:
    """Validates a signal specification as a scenario's signals are, ``field`` its dotted path."""

def validate_primitive(spec: Dict[str, Any], field: str) -> None:
    """Validates a primitive specification (a term without its coefficient), ``field`` its path."""

def divergence(spec: ScenarioSpec, x: List[float], t: float) -> Tuple[str, str]:
    """The core's divergence message and component name for the state ``x`` at time ``t``."""

def lyapunov(theta: List[float], q: Optional[List[float]] = None) -> List[float]:
    """P of ``A_m^T P + P A_m = -Q`` for the companion matrix of ``theta``, row-major."""

def is_hurwitz(theta: List[float]) -> bool:
    """Whether the companion matrix of ``theta`` is Hurwitz (Routh test)."""
