"""Input-output plants and controllers: a plant known only by its transfer function, of which
only u and y are measured (docs/output-feedback.md has the equations).

Coefficients are given highest power first, as numpy, scipy.signal and python-control write
them. The classes convert their input; the core validates the values (monic and Hurwitz
polynomials, degrees, signs) when they join a :class:`mmac.Scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence, Tuple, Union, cast

import numpy as np
import numpy.typing as npt

from ._validate import fail, number, numbers, sequence
from .controllers import Algebraic, Forgetting, adaptive_flags
from .robust import SigmaModification
from .signals import Signal, as_signal

__all__ = [
    "TransferFunctionPlant",
    "OutputReferenceModel",
    "OutputIndirectMRAC",
    "OutputSecondLevel",
    "OutputController",
    "OUTPUT_CONTROLLERS",
    "default_filter",
]

#: A transfer function as (numerator, denominator), coefficients highest power first.
TransferFunction = Tuple[Tuple[float, ...], Tuple[float, ...]]
#: The root of the default filters: Lambda(s) = (s + 2)^n, Lambda_0(s) = (s + 2)^k.
DEFAULT_FILTER_ROOT = -2.0


def default_filter(degree: int) -> Tuple[float, ...]:
    """``(s + 2)^degree``, highest power first: the default Lambda (degree n) and Lambda_0."""
    return tuple(float(c) for c in np.poly([DEFAULT_FILTER_ROOT] * degree)) if degree > 0 else (1.0,)


def _coefficients(value: Any, field: str) -> Tuple[Signal, ...]:
    items = sequence(value, field, "a sequence of coefficients (numbers or signals), highest power first")
    return tuple(as_signal(c, f"{field}[{i}]") for i, c in enumerate(items))


def _transfer_function(value: Any, field: str) -> TransferFunction:
    """A (numerator, denominator) pair of constant coefficient sequences."""
    pair = sequence(value, field, "a (numerator, denominator) pair")
    if len(pair) != 2:
        raise fail(field, f"expected a (numerator, denominator) pair, got {len(pair)} entries")
    return numbers(pair[0], f"{field}.numerator"), numbers(pair[1], f"{field}.denominator")


@dataclass(frozen=True)
class TransferFunctionPlant:
    """A SISO plant ``W_p(s) = k_p Z_p(s) / R_p(s)`` of which only u and y are measured.

    It is simulated in controllable canonical form: ``dx_j/dt = x_{j+1}``,
    ``dx_{n-1}/dt = -a_0 x_0 - ... - a_{n-1} x_{n-1} + u + d_u``, ``y = b_0 x_0 + ... + b_m x_m``
    (``a_j``, ``b_j`` the coefficients of ``s^j`` in R_p and k_p Z_p).

    Parameters
    ----------
    numerator : sequence of float or Signal, shape (m + 1,)
        The coefficients of ``k_p Z_p``, highest power first: the first is k_p, a nonzero
        constant (its sign must be known); the others may vary with time for identification
        (control cancels the zeros, so it takes a constant numerator).
    denominator : sequence of float or Signal, shape (n + 1,)
        The coefficients of ``R_p``, highest power first, monic (the first is the constant 1);
        m < n.
    x0 : array_like, shape (n,), optional
        The initial canonical state; zeros if omitted.
    input_disturbance : Signal or float, optional
        d_u(t), added to the plant's input.
    """

    numerator: Sequence[Union[Signal, float]]
    denominator: Sequence[Union[Signal, float]]
    x0: Optional[npt.ArrayLike] = None
    input_disturbance: Optional[Union[Signal, float]] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "numerator", _coefficients(self.numerator, "plant.numerator"))
        object.__setattr__(self, "denominator", _coefficients(self.denominator, "plant.denominator"))
        if self.x0 is not None:
            object.__setattr__(self, "x0", numbers(self.x0, "plant.x0"))
        if self.input_disturbance is not None:
            disturbance = as_signal(self.input_disturbance, "plant.input_disturbance")
            object.__setattr__(self, "input_disturbance", disturbance)

    @property
    def n(self) -> int:
        """Plant order (the degree of R_p)."""
        return len(self.denominator) - 1

    @property
    def m(self) -> int:
        """The degree of Z_p."""
        return len(self.numerator) - 1

    @property
    def relative_degree(self) -> int:
        return self.n - self.m

    @property
    def numerator_signals(self) -> Tuple[Signal, ...]:
        return cast(Tuple[Signal, ...], self.numerator)

    @property
    def denominator_signals(self) -> Tuple[Signal, ...]:
        return cast(Tuple[Signal, ...], self.denominator)

    @property
    def is_time_varying(self) -> bool:
        return any(not s.is_constant for s in (*self.numerator_signals, *self.denominator_signals))

    def coefficients_at(self, t: float) -> Tuple[np.ndarray, np.ndarray]:
        """(numerator (m + 1,), denominator (n + 1,)) at time t, highest power first."""
        return (
            np.array([s(t) for s in self.numerator_signals]),
            np.array([s(t) for s in self.denominator_signals]),
        )

    @property
    def initial_state(self) -> np.ndarray:
        """x0, zeros if it was omitted, shape (n,)."""
        return np.zeros(self.n) if self.x0 is None else np.array(self.x0, dtype=float)

    @classmethod
    def from_control(cls, sys: Any, **options: Any) -> TransferFunctionPlant:
        """The plant of a SISO python-control ``TransferFunction`` or ``StateSpace`` (its
        transfer function, made monic by dividing by the denominator's leading coefficient).
        ``options`` as for the constructor. Needs python-control."""
        from ..interop.pycontrol import transfer_function_coefficients

        numerator, denominator = transfer_function_coefficients(sys)
        return cls(numerator=numerator.tolist(), denominator=denominator.tolist(), **options)


@dataclass(frozen=True)
class OutputReferenceModel:
    """The reference model ``W_m(s) = k_m Z_m(s) / R_m(s)`` of output-feedback control:
    R_m monic Hurwitz, Z_m Hurwitz, the plant's relative degree, ``deg Z_m <= n - 1``.

    Parameters
    ----------
    numerator : sequence of float
        ``k_m Z_m``, highest power first (k_m > 0 is not required, k_m != 0 is).
    denominator : sequence of float
        ``R_m``, highest power first, monic.
    """

    numerator: npt.ArrayLike
    denominator: npt.ArrayLike

    def __post_init__(self) -> None:
        object.__setattr__(self, "numerator", numbers(self.numerator, "reference.numerator"))
        object.__setattr__(self, "denominator", numbers(self.denominator, "reference.denominator"))

    @property
    def order(self) -> int:
        return np.size(self.denominator) - 1

    @property
    def relative_degree(self) -> int:
        return np.size(self.denominator) - np.size(self.numerator)


def _optional_polynomial(value: Any, field: str) -> Optional[Tuple[float, ...]]:
    return None if value is None else numbers(value, field)


class _OutputBank:
    """What both output-feedback controllers share: the filters, the control flag and the
    bound on the estimated high-frequency gain."""

    filter: Any
    control_filter: Any
    control: bool
    min_gain: Optional[float]
    gamma: float
    modification: Optional[SigmaModification]

    def _convert_common(self) -> None:
        if self.modification is not None and not isinstance(self.modification, SigmaModification):
            raise fail(
                "controller.modification",
                "expected None or mmac.SigmaModification (the robust law available for output "
                f"feedback so far), got {type(self.modification).__name__}",
            )
        object.__setattr__(self, "filter", _optional_polynomial(self.filter, "controller.filter"))
        object.__setattr__(
            self, "control_filter", _optional_polynomial(self.control_filter, "controller.control_filter")
        )
        if not isinstance(self.control, (bool, np.bool_)):
            raise fail("controller.control", f"expected a bool, got {self.control!r}")
        object.__setattr__(self, "control", bool(self.control))
        if self.min_gain is not None:
            object.__setattr__(self, "min_gain", number(self.min_gain, "controller.min_gain"))
        object.__setattr__(self, "gamma", number(self.gamma, "controller.gamma"))


@dataclass(frozen=True)
class OutputIndirectMRAC(_OutputBank):
    """First level output-feedback indirect MRAC: one adaptive identification model
    ``y_hat = theta^T omega`` (normalized gradient law) and, with ``control=True``, the
    certainty-equivalence controller of the current estimate.

    Parameters
    ----------
    initial : (numerator, denominator)
        The initial estimate of the plant's transfer function, highest power first (the
        plant's degrees, denominator monic).
    gamma : float
        Gain of ``d(theta)/dt = -gamma e omega / (1 + omega^T omega)`` (>= 0).
    filter : sequence of float, optional
        Lambda(s), monic Hurwitz of degree n, highest power first; ``(s + 2)^n`` if omitted.
    control : bool
        True: ``u`` from the controller, tracking the reference model; False: identification
        only, ``u = r``.
    min_gain : float, optional
        The bound ``|k_hat_p| >= min_gain`` (sign of the plant's k_p kept) of the projection,
        at most the plant's ``|k_p|``; a tenth of the initial estimate's ``|k_p|`` if omitted.
    control_filter : sequence of float, optional
        Lambda_0(s), monic Hurwitz of degree ``n - 1 - deg Z_m``; ``(s + 2)^k`` if omitted. The
        controller's filters are ``Lambda_c = Lambda_0 Z_m``.
    modification : SigmaModification, optional
        Leakage ``d(theta)/dt = -gamma (e omega / m^2 + sigma (theta - theta(0)))`` of the
        adaptive models: keeps the estimates bounded under bounded disturbances.
    """

    initial: Any
    gamma: float = 1.0
    filter: Optional[Sequence[float]] = None
    control: bool = True
    min_gain: Optional[float] = None
    control_filter: Optional[Sequence[float]] = None
    modification: Optional[SigmaModification] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "initial", _transfer_function(self.initial, "controller.initial"))
        self._convert_common()

    @property
    def n_models(self) -> int:
        return 1

    @property
    def models(self) -> Tuple[TransferFunction, ...]:
        return (cast(TransferFunction, self.initial),)

    @property
    def adaptive_mask(self) -> Tuple[bool, ...]:
        return (True,)


@dataclass(frozen=True)
class OutputSecondLevel(_OutputBank):
    """Second level adaptation from input and output: N identification models
    ``y_hat_i = theta_i^T omega`` given as transfer functions, and weights alpha from the
    one-row relation ``e_tilde^T alpha_bar = -e_N``, ``e_tilde_i = e_i - e_N``.

    The differential law is ``d(alpha_bar)/dt = -alpha_gain e_tilde (e_tilde^T alpha_bar + e_N)
    / m^2``; :class:`mmac.Forgetting` integrates ``dM/dt = -sigma M + e_tilde e_tilde^T / m^2``,
    ``dv/dt = -sigma v + e_tilde e_N / m^2`` and moves ``d(alpha_bar)/dt = -alpha_gain (M
    alpha_bar + v)``; :class:`mmac.Algebraic` integrates the same memory and solves ``M
    alpha_bar = -v`` at its instants (guarded by M's smallest eigenvalue), holding alpha in
    between; ``m^2 = 1 + omega^T omega``. The estimate is ``theta_hat = sum_i alpha_i
    theta_i``, its transfer function ``result.identified_numerator / identified_denominator``.

    Parameters
    ----------
    models : sequence of (numerator, denominator)
        The models' transfer functions, highest power first, of the plant's degrees; unique
        weights need N >= n + m + 2 models whose coefficients are affinely independent.
    adaptive : bool or sequence of bool, shape (N,)
        Whether the models adapt (normalized gradient, gain ``gamma``).
    gamma, alpha_gain : float
        Gains of the models' law and of the alpha law (>= 0).
    alpha0 : array_like, shape (N,), optional
        Initial weights summing to 1; uniform if omitted.
    estimator : "differential", Forgetting or Algebraic
    filter, control, min_gain, control_filter, modification
        As for :class:`OutputIndirectMRAC`; ``min_gain`` defaults to a tenth of the smallest
        ``|k_p|`` of the models.
    """

    models: Any
    adaptive: Union[bool, Sequence[bool], npt.NDArray[np.bool_]] = False
    gamma: float = 1.0
    alpha_gain: float = 1.0
    alpha0: Optional[npt.ArrayLike] = None
    estimator: Union[str, Forgetting, Algebraic] = "differential"
    filter: Optional[Sequence[float]] = None
    control: bool = True
    min_gain: Optional[float] = None
    control_filter: Optional[Sequence[float]] = None
    modification: Optional[SigmaModification] = None

    def __post_init__(self) -> None:
        items = sequence(self.models, "controller.models", "a sequence of (numerator, denominator) pairs")
        models = tuple(_transfer_function(m, f"controller.models[{i}]") for i, m in enumerate(items))
        object.__setattr__(self, "models", models)
        object.__setattr__(self, "adaptive", adaptive_flags(self.adaptive, len(models)))
        self._convert_common()
        object.__setattr__(self, "alpha_gain", number(self.alpha_gain, "controller.alpha_gain"))
        if self.alpha0 is not None:
            object.__setattr__(self, "alpha0", numbers(self.alpha0, "controller.alpha0"))
        if not isinstance(self.estimator, (Forgetting, Algebraic)) and not (
            isinstance(self.estimator, str) and self.estimator == "differential"
        ):
            raise fail(
                "controller.estimator",
                "expected 'differential', mmac.Forgetting(...) or mmac.Algebraic(...), got "
                f"{self.estimator!r}",
            )

    @property
    def n_models(self) -> int:
        return len(self.models)

    @property
    def adaptive_mask(self) -> Tuple[bool, ...]:
        if isinstance(self.adaptive, bool):
            return (self.adaptive,) * self.n_models
        return tuple(bool(flag) for flag in self.adaptive)


OutputController = Union[OutputIndirectMRAC, OutputSecondLevel]
OUTPUT_CONTROLLERS = (OutputIndirectMRAC, OutputSecondLevel)
