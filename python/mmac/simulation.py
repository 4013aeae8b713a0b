"""The single entry point that runs a scenario on a backend."""

from __future__ import annotations

from .errors import ConfigurationError, IntegrationError
from .result import Result
from .scenario import Scenario

__all__ = ["simulate", "BACKENDS"]

BACKENDS = ("rust", "numpy")


def simulate(scenario: Scenario, *, backend: str = "rust", raise_on_failure: bool = True) -> Result:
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
    Result
    """
    if not isinstance(scenario, Scenario):
        raise ConfigurationError(
            f"scenario: expected mmac.Scenario, got {type(scenario).__name__}", field="scenario"
        )
    if backend == "rust":
        from . import _core, _spec

        data = _core.simulate(_spec.encode(scenario))
    elif backend == "numpy":
        from . import reference

        data = reference.simulate(scenario)
    else:
        raise ConfigurationError(f"backend: expected one of {BACKENDS}, got {backend!r}", field="backend")
    result = Result(scenario, data, backend)
    if not result.success and raise_on_failure:
        failure = result.failure
        raise IntegrationError(
            result.message,
            time=None if failure is None else failure["time"],
            part=None if failure is None else failure["part"],
            result=result,
        )
    return result
