"""The vocabulary of a reproduced figure: quantities, claims, the rules that judge them, and the
measurements they share (settling times, RMS summaries).

Measured values are kept at full precision (report.json holds them as computed); only the
Markdown report rounds them for reading.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np

from ..result import Result
from ._common import rms

__all__ = [
    "ABOUT_RULE",
    "ABOUT_TOLERANCE",
    "Claim",
    "FigureReport",
    "Quantity",
    "about",
    "finite_or_none",
    "less",
    "norms",
    "parameter_summary",
    "ratio",
    "seconds",
    "settle_time",
    "tracking_summary",
]

#: "About T" in the paper is held to |measured - T| <= ABOUT_TOLERANCE * T.
ABOUT_TOLERANCE = 0.25
ABOUT_RULE = f"we count 'about T' as within {100 * ABOUT_TOLERANCE:.0f} % of T"


@dataclass(frozen=True)
class Quantity:
    """One row of a figure's table: what is measured, the paper's value, ours.

    ``measured`` is a float, an int, a list of floats, or None for "not reached"; ``paper`` is
    the paper's statement as text ("about 16", or "not stated"); ``unit`` is "s" for times and
    "" for quantities in the plant's state units or without units."""

    name: str
    unit: str
    paper: str
    measured: Any

    def to_dict(self) -> Dict[str, Any]:
        return {"quantity": self.name, "unit": self.unit, "paper": self.paper, "measured": self.measured}


@dataclass(frozen=True)
class Claim:
    """A statement and whether our measurement supports it, with the evidence in words.

    ``kind`` is ``"paper"`` for a claim the paper makes and ``"ours"`` for an observation or a
    check of our own set-up (reported, but not counted among the paper's claims)."""

    statement: str
    holds: bool
    evidence: str
    kind: str = "paper"
    #: The three-way verdict over the space of open choices searched
    #: (:mod:`mmac.experiments.calibration`); for a claim no calibration covers, the space is
    #: the defaults alone (``space_size`` 1, ``share`` None).
    verdict: Optional[str] = None
    share: Optional[float] = None
    space_size: Optional[int] = None
    reproducing: Optional[Dict[str, float]] = None

    def to_dict(self) -> Dict[str, Any]:
        return asdict(self)


@dataclass
class FigureReport:
    """One figure of the paper, reproduced.

    Attributes
    ----------
    name : str
        ``"figure1"`` ... ``"figure7"``.
    title : str
    scenario : str
        The scenario in one paragraph, every parameter named.
    parameters : dict
        The same parameters as plain data (for report.json).
    quantities : list of Quantity
    claims : list of Claim
    data : dict
        What the figure draws (results, signals); not written to the report.
    """

    name: str
    title: str
    scenario: str
    parameters: Dict[str, Any]
    quantities: List[Quantity]
    claims: List[Claim]
    data: Dict[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> Dict[str, Any]:
        return {
            "name": self.name,
            "title": self.title,
            "scenario": self.scenario,
            "parameters": self.parameters,
            "quantities": [q.to_dict() for q in self.quantities],
            "claims": [c.to_dict() for c in self.claims],
        }


def about(measured: Optional[float], paper: float) -> bool:
    """Whether ``measured`` is "about" the paper's ``paper`` (see :data:`ABOUT_RULE`)."""
    return measured is not None and abs(measured - paper) <= ABOUT_TOLERANCE * paper


def less(a: Optional[float], b: Optional[float]) -> bool:
    """``a < b`` where None is "not reached" (infinitely large): a must be reached."""
    return a is not None and (b is None or a < b)


def ratio(a: Optional[float], b: Optional[float]) -> Optional[float]:
    """``a / b``, or None if either is missing or b is 0."""
    if a is None or b is None or b == 0.0:
        return None
    return a / b


def finite_or_none(value: float) -> Optional[float]:
    """``value`` as a float, None if it is NaN or infinite ("not reached", "failed")."""
    value = float(value)
    return value if math.isfinite(value) else None


def seconds(value: Optional[float]) -> str:
    """A time for a sentence: "4.35 s" or "not reached"."""
    return "not reached" if value is None else f"{value:.3g} s"


def norms(values: np.ndarray) -> np.ndarray:
    """Row norms of ``values``, shape (K, m) -> (K,)."""
    result: np.ndarray = np.linalg.norm(np.asarray(values, dtype=float), axis=1)
    return result


def settle_time(
    time: np.ndarray, values: np.ndarray, threshold: float, min_hold: float = 0.0
) -> Optional[float]:
    """The first recorded time from which ``values`` (shape (K,)) stays at or below
    ``threshold`` to the end: 0 if it never exceeds it; None if it ends above it, or if it
    gets below only in the last ``min_hold`` seconds (a dip at the end is not settling)."""
    values = np.asarray(values, dtype=float)
    time = np.asarray(time, dtype=float)
    above = np.flatnonzero(~(values <= threshold))
    if above.size == 0:
        return float(time[0]) if time.size else None
    if above[-1] == values.size - 1:
        return None
    settled = float(time[above[-1] + 1])
    return settled if float(time[-1]) - settled >= min_hold else None


def tracking_summary(pair: Dict[str, Result]) -> Dict[str, Dict[str, Optional[float]]]:
    """Per method: RMS of |e_c| over the run and over its last half, and the peak."""
    summary = {}
    for name, result in pair.items():
        half = 0.5 * float(result.time[-1])
        summary[name] = {
            "rms": finite_or_none(rms(result.time, result.tracking_error)),
            "rms_last_half": finite_or_none(rms(result.time, result.tracking_error, since=half)),
            "peak": finite_or_none(result.metrics.max_tracking_error),
        }
    return summary


def parameter_summary(pair: Dict[str, Result]) -> Dict[str, Dict[str, Optional[float]]]:
    """Per method: RMS of |theta_hat - theta_p| over the run and over its last half, and the
    peak over the recorded times."""
    summary = {}
    for name, result in pair.items():
        half = 0.5 * float(result.time[-1])
        error = norms(result.parameter_error)
        summary[name] = {
            "rms": finite_or_none(rms(result.time, result.parameter_error)),
            "rms_last_half": finite_or_none(rms(result.time, result.parameter_error, since=half)),
            "peak": finite_or_none(float(np.nanmax(error))) if error.size else None,
        }
    return summary
