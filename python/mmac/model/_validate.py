"""Conversion helpers shared by the configuration dataclasses.

Each helper turns user input into an immutable value (float, tuple) of the shape the core's
specification needs, or raises :class:`~mmac.errors.ConfigurationError` naming the field, the
shape expected and the shape given. Ranges and limits are not checked here: the core is the
one validator (:func:`mmac._core.validate`).
"""

from __future__ import annotations

import math
from typing import Any, Optional, Tuple

import numpy as np

from ..errors import ConfigurationError

Vector = Tuple[float, ...]
Matrix = Tuple[Tuple[float, ...], ...]


def fail(field: str, message: str) -> ConfigurationError:
    """A :class:`ConfigurationError` with the message prefixed by the field."""
    return ConfigurationError(f"{field}: {message}", field=field)


def renamed(error: ConfigurationError, old: str, new: str) -> ConfigurationError:
    """``error`` restated where the input came from: the front ``old`` of its field (and of
    its message) becomes ``new`` (``overrides["plant.theta"][2, 0]`` -> ``theta_p[2, 0]``)."""
    field = error.field or ""
    if not field.startswith(old):
        return error
    new_field = new + field[len(old) :]
    return ConfigurationError(new_field + str(error)[len(field) :], field=new_field)


def _shape(value: Any) -> str:
    try:
        return str(np.shape(value))
    except (ValueError, TypeError):
        return "an irregular shape"


#: Values a number is never read from, though float() or NumPy would: text ("2.5" is not a
#: number in a configuration), complex numbers (their imaginary part would be dropped).
_NOT_NUMBERS = (str, bytes, complex, np.complexfloating, np.str_, np.bytes_)


def _refuse_non_number(value: Any, field: str) -> None:
    if isinstance(value, (bool, np.bool_)) or isinstance(value, _NOT_NUMBERS):
        raise fail(field, f"expected a number, got {type(value).__name__} {value!r}")


def float_array(value: Any, field: str, expected: str) -> np.ndarray:
    """``value`` as a float array, refusing what NumPy would silently convert or reorder:
    text, complex numbers, None (NaN to NumPy), sets, dicts and one-shot iterators (their order
    is not the user's)."""
    if isinstance(value, (str, bytes, set, frozenset, dict)) or (
        hasattr(value, "__next__") and not isinstance(value, np.ndarray)
    ):
        raise fail(field, f"expected {expected}, got {type(value).__name__}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise fail(field, f"expected {expected}, got an irregular shape") from None
    if raw.dtype.kind in "USc":
        raise fail(
            field, f"expected {expected}, got {'complex numbers' if raw.dtype.kind == 'c' else 'text'}"
        )
    if raw.dtype.kind == "O":
        for v in raw.ravel():
            if v is None or isinstance(v, _NOT_NUMBERS):
                raise fail(field, f"expected {expected}, got {type(v).__name__} {v!r:.40}")
    try:
        return raw.astype(float)
    except (TypeError, ValueError):
        raise fail(field, f"expected {expected}, got shape {_shape(value)}") from None


def scalar(value: Any, field: str) -> float:
    """A finite float."""
    _refuse_non_number(value, field)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise fail(field, f"expected a number, got {type(value).__name__}") from None
    if not math.isfinite(number):
        raise fail(field, f"expected a finite number, got {number}")
    return number


def number(value: Any, field: str) -> float:
    """A float, finite or not: the core checks its range (and finiteness) with the field's
    limits, so that every path into it gives the same message."""
    _refuse_non_number(value, field)
    try:
        return float(value)
    except (TypeError, ValueError):
        raise fail(field, f"expected a number, got {type(value).__name__}") from None


def vector(value: Any, field: str, length: Optional[int] = None) -> Vector:
    """A tuple of finite floats of shape (length,) (any length >= 1 if None)."""
    array = float_array(value, field, "a 1-d array of numbers")
    expected = f"({length},)" if length is not None else "(n,) with n >= 1"
    if array.ndim != 1 or array.size == 0 or (length is not None and array.size != length):
        raise fail(field, f"expected shape {expected}, got shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise fail(f"{field}[{bad[0]}]", f"expected a finite number, got {array[bad[0]]}")
    return tuple(float(v) for v in array)


def matrix(value: Any, field: str, rows: Optional[int], columns: Optional[int]) -> Matrix:
    """A tuple of tuples of finite floats of shape (rows, columns); None means any (>= 1)."""
    array = float_array(value, field, "a 2-d array of numbers")
    expected = f"({rows if rows is not None else 'N'}, {columns if columns is not None else 'n'})"
    if (
        array.ndim != 2
        or array.size == 0
        or (rows is not None and array.shape[0] != rows)
        or (columns is not None and array.shape[1] != columns)
    ):
        raise fail(field, f"expected shape {expected}, got shape {array.shape}")
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        i, j = bad[0]
        raise fail(f"{field}[{i}][{j}]", f"expected a finite number, got {array[i, j]}")
    return tuple(tuple(float(v) for v in row) for row in array)


def numbers(value: Any, field: str) -> Vector:
    """A tuple of floats, shape (k,) for any k: the spec's conversion of a vector whose length
    and values the core checks."""
    array = float_array(value, field, "a 1-d array of numbers")
    if array.ndim != 1:
        raise fail(field, f"expected shape (n,), got shape {array.shape}")
    return tuple(float(v) for v in array)


def number_rows(value: Any, field: str) -> Matrix:
    """A tuple of tuples of floats, shape (rows, columns) with both >= 1: the spec's conversion
    of a matrix whose shape against n and values the core checks."""
    array = float_array(value, field, "a 2-d array of numbers")
    if array.ndim != 2 or array.size == 0:
        raise fail(field, f"expected a 2-d array, got shape {array.shape}")
    return tuple(tuple(float(v) for v in row) for row in array)


def integer(value: Any, field: str, minimum: int, maximum: Optional[int] = None) -> int:
    """An int >= minimum (and <= maximum if given); bools and non-integral floats are rejected."""
    bounds = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise fail(field, f"expected an integer {bounds}, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        raise fail(field, f"expected an integer {bounds}, got {value}")
    return int(value)


def sequence(value: Any, field: str, expected: str) -> Tuple[Any, ...]:
    """The items of a list, tuple or 1-d array, in order; refuses text, scalars, 0-d arrays,
    sets, dicts and one-shot iterators (whose order is not the user's)."""
    if isinstance(value, np.ndarray):
        if value.ndim != 1:
            raise fail(field, f"expected {expected}, got an array of shape {value.shape}")
        return tuple(value)
    if isinstance(value, (list, tuple)):
        return tuple(value)
    raise fail(field, f"expected {expected}, got {type(value).__name__} {value!r:.60}")
