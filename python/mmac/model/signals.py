"""Time functions: reference inputs and time-varying plant parameters.

A :class:`Signal` is an offset plus a linear combination of primitive waveforms,
``s(t) = offset + sum_k coefficient_k * primitive_k(t)``. The algebra (``+``, ``-``, scalar
``*``, float ± signal) stays inside that form, so every signal is plain data that the Rust core
evaluates at the integrator's stage times; Python is never called inside the step loop.

Examples
--------
>>> from mmac import signals as sig
>>> r = sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0)
>>> round(float(r(0.5)), 6)
9.78173
>>> theta_2 = 3.0 + sig.sine(1.0, 0.5)
>>> float(theta_2(0.0))
3.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence, Tuple, Union

import numpy as np

from .. import _core
from ._validate import fail, float_array, number, numbers, scalar, sequence

__all__ = [
    "Signal",
    "Primitive",
    "Sine",
    "Cosine",
    "Square",
    "Step",
    "Piecewise",
    "Table",
    "constant",
    "sine",
    "cosine",
    "square",
    "step",
    "piecewise",
    "table",
    "as_signal",
]


class Primitive:
    """A waveform of unit amplitude; the amplitude is the coefficient of its term.

    The subclasses convert their fields to floats and have the core check them (the limits
    and messages of a signal inside a scenario), naming the field by the kind:
    ``square.period``, ``table.times``.
    """

    kind: str = ""

    def _check(self) -> None:
        from .._spec import encode_primitive

        _core.validate_primitive(encode_primitive(self), self.kind)


@dataclass(frozen=True)
class _Oscillation(Primitive):
    omega: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", number(self.omega, f"{self.kind}.omega"))
        object.__setattr__(self, "phase", number(self.phase, f"{self.kind}.phase"))
        self._check()


@dataclass(frozen=True)
class Sine(_Oscillation):
    """``sin(omega t + phase)``; omega in rad/s, phase in rad."""

    kind = "sine"


@dataclass(frozen=True)
class Cosine(_Oscillation):
    """``cos(omega t + phase)``; omega in rad/s, phase in rad."""

    kind = "cosine"


@dataclass(frozen=True)
class Square(Primitive):
    """+1 on ``[kT - s, kT - s + T/2)`` and -1 on ``[kT - s + T/2, (k+1)T - s)`` for every
    integer k, with period T and shift ``s = phase T / (2 pi)``: a zero-mean square wave that a
    phase moves like a sine's (``phase = pi`` starts it at -1)."""

    period: float
    phase: float = 0.0
    kind = "square"

    def __post_init__(self) -> None:
        object.__setattr__(self, "period", number(self.period, "square.period"))
        object.__setattr__(self, "phase", number(self.phase, "square.phase"))
        self._check()


@dataclass(frozen=True)
class Step(Primitive):
    """0 before ``t0``, 1 from ``t0`` on (inclusive)."""

    t0: float
    kind = "step"

    def __post_init__(self) -> None:
        object.__setattr__(self, "t0", number(self.t0, "step.t0"))
        self._check()


@dataclass(frozen=True)
class _Points(Primitive):
    times: Sequence[float]
    values: Sequence[float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "times", numbers(self.times, f"{self.kind}.times"))
        object.__setattr__(self, "values", numbers(self.values, f"{self.kind}.values"))
        self._check()


@dataclass(frozen=True)
class Piecewise(_Points):
    """Zero-order hold: ``values[k]`` on ``[times[k], times[k+1])``; ``values[0]`` before the
    first time, the last value after the last time. Times strictly increasing."""

    kind = "piecewise"


@dataclass(frozen=True)
class Table(_Points):
    """Linear interpolation between ``(times[k], values[k])``, flat outside (like
    ``numpy.interp``). Times strictly increasing."""

    kind = "table"


Term = Tuple[float, Primitive]


@dataclass(frozen=True)
class Signal:
    """``offset + sum(coefficient * primitive(t) for coefficient, primitive in terms)``.

    Build signals with the functions of this module and combine them with ``+``, ``-`` and
    scalar ``*``. Calling a signal evaluates it (in the Rust core) at a time or an array of
    times (s) and returns a float or an array of the same shape.
    """

    offset: float = 0.0
    terms: Tuple[Term, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", number(self.offset, "signal.offset"))
        terms = []
        given = sequence(self.terms, "signal.terms", "a sequence of (coefficient, primitive) pairs")
        for k, term in enumerate(given):
            try:
                coefficient, primitive = term
            except (TypeError, ValueError):
                raise fail(f"signal.terms[{k}]", "expected a (coefficient, primitive) pair") from None
            if not isinstance(primitive, Primitive):
                raise fail(
                    f"signal.terms[{k}]",
                    f"expected an mmac.signals.Primitive, got {type(primitive).__name__}",
                )
            terms.append((number(coefficient, f"signal.terms[{k}].coefficient"), primitive))
        object.__setattr__(self, "terms", tuple(terms))
        from .._spec import encode_signal

        _core.validate_signal(encode_signal(self), "signal")

    @property
    def is_constant(self) -> bool:
        """Whether the signal does not depend on time."""
        return not self.terms

    def __add__(self, other: Union[Signal, float]) -> Signal:
        other = as_signal(other, "signal")
        # Both parts are valid signals: only the new offset can leave the core's range, so
        # only it is checked (re-validating every term made k additions cost O(k^2) checks).
        offset = self.offset + other.offset
        _core.validate_signal({"offset": offset, "terms": []}, "signal")
        combined = object.__new__(Signal)
        object.__setattr__(combined, "offset", offset)
        object.__setattr__(combined, "terms", self.terms + other.terms)
        return combined

    def __radd__(self, other: float) -> Signal:
        return as_signal(other, "signal") + self

    def __neg__(self) -> Signal:
        return self * -1.0

    def __sub__(self, other: Union[Signal, float]) -> Signal:
        return self + (-as_signal(other, "signal"))

    def __rsub__(self, other: float) -> Signal:
        return as_signal(other, "signal") - self

    def __mul__(self, factor: float) -> Signal:
        if isinstance(factor, Signal):
            raise TypeError("signals multiply by scalars only (products of signals are not linear)")
        c = scalar(factor, "factor")
        return Signal(self.offset * c, tuple((c * k, p) for k, p in self.terms))

    __rmul__ = __mul__

    def __call__(self, t: Union[float, Sequence[float], np.ndarray]) -> Any:
        times = float_array(t, "t", "a time or an array of times (s)")
        from .._spec import encode_signal

        values = _core.evaluate_signal(encode_signal(self), np.ascontiguousarray(times.ravel()))
        if times.ndim == 0:
            return float(values[0])
        return values.reshape(times.shape)

    def __repr__(self) -> str:
        parts = [repr(self.offset)] if self.offset or not self.terms else []
        parts += [f"{k!r}*{p!r}" for k, p in self.terms]
        return "Signal(" + " + ".join(parts) + ")"


def as_signal(value: Union[Signal, float], field: str) -> Signal:
    """A :class:`Signal` from a signal or a number (a constant signal)."""
    if isinstance(value, Signal):
        return value
    return Signal(scalar(value, field))


def constant(c: float) -> Signal:
    """The constant signal ``c``."""
    return Signal(scalar(c, "constant.c"))


def sine(amplitude: float, omega: float, phase: float = 0.0) -> Signal:
    """``amplitude * sin(omega t + phase)``; omega in rad/s, phase in rad."""
    return Signal(0.0, ((scalar(amplitude, "sine.amplitude"), Sine(omega, phase)),))


def cosine(amplitude: float, omega: float, phase: float = 0.0) -> Signal:
    """``amplitude * cos(omega t + phase)``; omega in rad/s, phase in rad."""
    return Signal(0.0, ((scalar(amplitude, "cosine.amplitude"), Cosine(omega, phase)),))


def square(amplitude: float, period: float, phase: float = 0.0) -> Signal:
    """A zero-mean square wave: ``+amplitude`` on the first half of each ``period`` (s),
    ``-amplitude`` on the second (half-open intervals, see :class:`Square`); ``phase`` (rad)
    shifts it like a sine's phase."""
    return Signal(0.0, ((scalar(amplitude, "square.amplitude"), Square(period, phase)),))


def step(t0: float, amplitude: float = 1.0) -> Signal:
    """``amplitude`` from time ``t0`` (s) on, 0 before."""
    return Signal(0.0, ((scalar(amplitude, "step.amplitude"), Step(t0)),))


def piecewise(times: Sequence[float], values: Sequence[float]) -> Signal:
    """Zero-order hold through the points: ``values[k]`` on ``[times[k], times[k+1])``,
    ``values[0]`` before ``times[0]``, ``values[-1]`` after the last time.

    ``times`` must be strictly increasing, shape (K,); ``values`` shape (K,).
    """
    return Signal(0.0, ((1.0, Piecewise(times, values)),))


def table(times: Sequence[float], values: Sequence[float]) -> Signal:
    """Linear interpolation through the points, flat outside ``[times[0], times[-1]]``.

    ``times`` must be strictly increasing, shape (K,); ``values`` shape (K,).
    """
    return Signal(0.0, ((1.0, Table(times, values)),))
