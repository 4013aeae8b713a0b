"""The engine front end: :func:`simulate` runs a scenario on a backend; :func:`excitation`
measures how strongly a pilot run excites the second level."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, Optional, Union, cast

import numpy as np

from .errors import ConfigurationError, IntegrationError
from .model._validate import fail
from .model.controllers import SecondLevel
from .model.scenario import Scenario
from .output_result import OutputResult
from .result import Result

if TYPE_CHECKING:  # pragma: no cover
    from ._spec import OutputRunData

__all__ = ["simulate", "simulate_state", "excitation", "BACKENDS"]

BACKENDS = ("rust", "numpy")


def simulate(
    scenario: Scenario, *, backend: str = "rust", raise_on_failure: bool = True
) -> Union[Result, OutputResult]:
    """Integrates one scenario.

    Parameters
    ----------
    scenario : Scenario
    backend : {"rust", "numpy"}
        ``"rust"``, the fast core (one call, interpreter lock released), or ``"numpy"``, the
        readable reference implementation :mod:`mmac.reference` of the same equations.
    raise_on_failure : bool
        If True, a diverging run raises :class:`IntegrationError` (with the partial result as
        ``error.result``); if False it returns the partial result with ``success=False``.

    Returns
    -------
    Result or OutputResult
        :class:`OutputResult` for an input-output scenario (a :class:`mmac.TransferFunctionPlant`),
        :class:`Result` otherwise.

    Raises
    ------
    ConfigurationError
        For a bad scenario or backend, naming the field.
    IntegrationError
        If the run diverges and ``raise_on_failure``.
    KeyboardInterrupt
        On Ctrl-C: the Rust core stops a long run within about 0.1 s.
    MemoryError
        If the system refuses the memory of the run's record (see ``docs/limits.md``).
    """
    return run(scenario, backend=backend, raise_on_failure=raise_on_failure)


def simulate_state(scenario: Scenario, *, backend: str = "rust", raise_on_failure: bool = True) -> Result:
    """:func:`simulate` for a state-feedback scenario, typed as such (what the experiments,
    sweeps and the command line call); an input-output scenario is refused, naming ``plant``."""
    result = run(scenario, backend=backend, raise_on_failure=raise_on_failure)
    if not isinstance(result, Result):
        raise fail("plant", "expected a state-feedback scenario (an mmac.Plant)")
    return result


def run(
    scenario: Scenario,
    *,
    backend: str = "rust",
    raise_on_failure: bool = True,
    poll: Optional[Callable[[], Any]] = None,
) -> Union[Result, OutputResult]:
    """:func:`simulate` with ``poll``: called about every 0.1 s of a long Rust run, from the
    thread that runs it; an exception from it stops the run and propagates (how
    :func:`mmac.simulate_many` stops its worker threads, which never see Ctrl-C)."""
    if not isinstance(scenario, Scenario):
        raise ConfigurationError(
            f"scenario: expected mmac.Scenario, got {type(scenario).__name__}", field="scenario"
        )
    if backend not in BACKENDS:
        raise ConfigurationError(f"backend: expected one of {BACKENDS}, got {backend!r}", field="backend")
    if backend == "numpy" and scenario.arithmetic != "portable":
        raise ConfigurationError(
            "arithmetic: the NumPy reference computes portably only; use backend='rust' or "
            "arithmetic='portable'",
            field="arithmetic",
        )
    result: Union[Result, OutputResult]
    if scenario.is_output:
        result = OutputResult(scenario, _run_output(scenario, backend, poll), backend)
    elif backend == "rust":
        from . import _core, _spec

        result = Result(scenario, _core.simulate(_spec.encode(scenario), poll), backend)
    else:
        from . import reference

        result = Result(scenario, reference.simulate(scenario), backend)
    if not result.success and raise_on_failure:
        failure = result.failure
        raise IntegrationError(
            result.message,
            time=None if failure is None else failure["time"],
            part=None if failure is None else failure["part"],
            result=result,
        )
    return result


def _run_output(scenario: Scenario, backend: str, poll: Optional[Callable[[], Any]]) -> OutputRunData:
    if backend == "rust":
        from . import _core, _spec

        return _core.simulate(_spec.encode_output(scenario), poll)
    from . import reference_output

    return cast("OutputRunData", reference_output.simulate(scenario))


def excitation(scenario: Scenario, t_window: float, *, backend: str = "rust") -> float:
    """How strongly a pilot run excites the second level: the smallest eigenvalue of
    ``integral_0^t_window E^T E dt``.

    The alpha error obeys ``d(alpha_err)/dt = -alpha_gain E^T E alpha_err``, so this number
    bounds how much every direction of it has decayed over the window: a number to rank
    candidate placements of the models by (larger is better), e.g. "where should additional
    models be located for maximal marginal benefit".

    Parameters
    ----------
    scenario : mmac.Scenario
        With a :class:`mmac.SecondLevel` controller of N >= 2 models.
    t_window : float
        Length of the pilot run (s), a whole number of steps.
    backend : {"rust", "numpy"}

    Returns
    -------
    float
        The smallest eigenvalue of the (N-1, N-1) Gram integral (0 for N - 1 > n, where E^T E
        is singular by construction).
    """
    if not isinstance(scenario.controller, SecondLevel):
        raise fail(
            "scenario.controller",
            f"expected mmac.SecondLevel, got {type(scenario.controller).__name__}",
        )
    pilot = scenario.replace(t_final=t_window, record_every=10**9, accumulate_excitation=True)
    gram = simulate_state(pilot, backend=backend).excitation_gram
    if gram is None:  # SecondLevel guarantees N >= 2, for which the core always returns it
        raise RuntimeError("the pilot run returned no excitation Gram matrix")
    return float(np.linalg.eigvalsh(gram).min())
