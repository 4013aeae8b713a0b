"""Robust modifications of the first level adaptive laws, and unmodeled actuator dynamics.

Every first level law has the gradient form ``dtheta/dt = -gamma eps phi`` with the scalar
error ``eps = e^T P b`` and the regressor ``phi`` = the measured plant state (the gains k of
:class:`~mmac.DirectMRAC` with ``e = e_c``; the parameters of adaptive identification models
with ``e = e_i``). With a modification it becomes::

    dtheta/dt = -(gamma / m^2) [eps phi + rho (theta - theta0)]

with ``m^2 = 1 + phi^T phi`` when ``normalized=True`` (else 1) and the leakage
``rho = sigma`` (:class:`SigmaModification`), ``rho = sigma |eps|`` (:class:`EModification`)
or 0; then :class:`DeadZone` stops adaptation while ``|e| <= width`` and :class:`Projection`
stops any component at a face of its box from moving outwards. ``theta0`` is the law's initial
value (``k0``, ``theta0`` or the model's ``theta_i(0)``): leakage pulls towards the prior the
user gave, the textbook ``sigma theta`` when that prior is zero. The projection is *hard*:
the adapted parameters are also clamped into the box after every step.

Actuators (:class:`FirstOrderLag`, :class:`SecondOrderLag`) sit between the commanded input u
and the plant, which receives their output ``u_a``; the controller and the identification
models are designed as if ``u_a = u`` (the Rohrs-type test). They start at rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np

from ._validate import fail, number

__all__ = [
    "SigmaModification",
    "EModification",
    "Projection",
    "DeadZone",
    "Modification",
    "FirstOrderLag",
    "SecondOrderLag",
    "Actuator",
]


@dataclass(frozen=True)
class _Leakage:
    """A leakage modification with gain ``sigma >= 0``."""

    sigma: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma", number(self.sigma, "controller.modification.sigma"))


@dataclass(frozen=True)
class SigmaModification(_Leakage):
    """sigma-modification (fixed leakage): ``rho = sigma``; ``sigma >= 0``."""


@dataclass(frozen=True)
class EModification(_Leakage):
    """e-modification (Narendra & Annaswamy 1987): ``rho = sigma |e^T P b|``; ``sigma >= 0``."""


@dataclass(frozen=True)
class DeadZone:
    """No adaptation while the error norm ``|e|`` is at most ``width`` (>= 0)."""

    width: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "width", number(self.width, "controller.modification.width"))


Bound = Union[float, Sequence[float]]


@dataclass(frozen=True)
class Projection:
    """Hard projection of the adapted parameters onto the box ``[lower, upper]``.

    Parameters
    ----------
    lower, upper : float or sequence of float, shape (n,)
        The box, one number for every component or one per component; ``-inf``/``inf``
        leave a side open. ``lower <= upper``; the initial parameters must lie inside.
    """

    lower: Bound
    upper: Bound

    def __post_init__(self) -> None:
        bounds = []
        for name in ("lower", "upper"):
            field = f"controller.modification.{name}"
            try:
                values = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                raise fail(field, f"expected a number or a 1-d array, got {getattr(self, name)!r}") from None
            if values.ndim > 1 or values.size == 0:
                raise fail(field, f"expected a number or shape (n,), got shape {values.shape}")
            bounds.append(values)
        lower, upper = bounds
        if lower.ndim == 1 and upper.ndim == 1 and lower.size != upper.size:
            raise fail(
                "controller.modification.upper",
                f"expected shape {lower.shape} like lower, got shape {upper.shape}",
            )
        for name, values in (("lower", lower), ("upper", upper)):
            stored: Union[float, Tuple[float, ...]] = (
                float(values) if values.ndim == 0 else tuple(float(v) for v in values)
            )
            object.__setattr__(self, name, stored)

    def bounds(self, n: int) -> Tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)``, each of shape (n,)."""
        out = []
        for name in ("lower", "upper"):
            values = np.asarray(getattr(self, name), dtype=float)
            if values.ndim == 1 and values.size != n:
                raise fail(
                    f"controller.modification.{name}",
                    f"expected a number or shape ({n},), got shape {values.shape}",
                )
            out.append(np.broadcast_to(values, (n,)).astype(float))
        return out[0], out[1]


Modification = Union[SigmaModification, EModification, Projection, DeadZone]
MODIFICATIONS = (SigmaModification, EModification, Projection, DeadZone)


def check_law(modification: Optional[Modification], normalized: Any) -> bool:
    """Checks the types of a controller's ``modification`` and ``normalized``; returns normalized."""
    if modification is not None and not isinstance(modification, MODIFICATIONS):
        raise fail(
            "controller.modification",
            "expected None, mmac.SigmaModification, EModification, Projection or DeadZone, "
            f"got {type(modification).__name__}",
        )
    if not isinstance(normalized, (bool, np.bool_)):
        raise fail("controller.normalized", f"expected a bool, got {normalized!r}")
    return bool(normalized)


# --------------------------------------------------------------------------- actuators


@dataclass(frozen=True)
class FirstOrderLag:
    """``tau du_a/dt = u - u_a``; ``time_constant`` tau (s) >= 0, 0 being no lag at all."""

    time_constant: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_constant", number(self.time_constant, "plant.actuator.time_constant"))

    @property
    def states(self) -> int:
        return 0 if self.time_constant == 0.0 else 1


@dataclass(frozen=True)
class SecondOrderLag:
    """``d^2u_a/dt^2 = omega^2 (u - u_a) - 2 zeta omega du_a/dt``.

    Parameters
    ----------
    natural_frequency : float
        omega (rad/s) > 0.
    damping : float
        zeta > 0.
    """

    natural_frequency: float
    damping: float = 0.7

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "natural_frequency", number(self.natural_frequency, "plant.actuator.natural_frequency")
        )
        object.__setattr__(self, "damping", number(self.damping, "plant.actuator.damping"))

    states = 2


Actuator = Union[FirstOrderLag, SecondOrderLag]
