"""Exception classes of mmac.

Every error raised by mmac derives from :class:`MmacError`. Bad input raises
:class:`ConfigurationError` (also a :class:`ValueError`) whose ``field`` names the offending
input by its dotted path; a simulation that diverges raises :class:`IntegrationError` (also a
:class:`RuntimeError`) carrying the time, the state component and the partial result.
"""

from __future__ import annotations

from typing import Any, Optional

__all__ = ["MmacError", "ConfigurationError", "IntegrationError", "HullWarning"]


class MmacError(Exception):
    """Base class of all mmac errors."""


class ConfigurationError(MmacError, ValueError):
    """A scenario, controller or signal is malformed.

    Attributes
    ----------
    field : str or None
        Dotted path of the offending input, e.g. ``"controller.models[2]"``.
    """

    def __init__(self, message: str, *, field: Optional[str] = None) -> None:
        super().__init__(message)
        self.field = field


class IntegrationError(MmacError, RuntimeError):
    """The state became non-finite or exceeded the divergence bound.

    Attributes
    ----------
    time : float or None
        Time (s) of the first step whose state failed the check.
    part : str or None
        The failing state component, e.g. ``"x_models[1][0]"``.
    result : mmac.Result or None
        The partial result up to the last finite state.
    """

    def __init__(
        self,
        message: str,
        *,
        time: Optional[float] = None,
        part: Optional[str] = None,
        result: Any = None,
    ) -> None:
        super().__init__(message)
        self.time = time
        self.part = part
        self.result = result


class HullWarning(UserWarning):
    """A constant theta_p lies outside the convex hull of a bank of fixed models: no convex
    weights reproduce it, so second level adaptation cannot converge to it (the alpha law
    then settles on the least-squares weights, which may leave the simplex)."""
