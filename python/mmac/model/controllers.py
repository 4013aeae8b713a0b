"""Controllers: first level direct and indirect MRAC, and second level adaptation.

Each is a frozen dataclass that converts its input on construction (numbers, shapes, flags);
the core validates the values when it joins a :class:`mmac.Scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._validate import Matrix, fail, integer, number, number_rows, numbers
from .robust import Modification, check_law

__all__ = [
    "DirectMRAC",
    "IndirectMRAC",
    "SecondLevel",
    "SwitchingTuning",
    "Algebraic",
    "Forgetting",
    "Controller",
    "adaptive_flags",
]


def adaptive_flags(adaptive: Any, n_models: int) -> Union[bool, Tuple[bool, ...]]:
    """``adaptive`` as one bool for all models or a tuple of N flags."""
    if isinstance(adaptive, (bool, np.bool_)):
        return bool(adaptive)
    flags = np.asarray(adaptive)
    if flags.shape != (n_models,) or flags.dtype != bool:
        raise fail(
            "controller.adaptive",
            f"expected a bool or a bool mask of shape ({n_models},), got shape "
            f"{flags.shape} of {flags.dtype}",
        )
    return tuple(bool(f) for f in flags)


@dataclass(frozen=True)
class DirectMRAC:
    """First level direct model reference adaptive control.

    ``u = k^T x_p + r`` with ``dk/dt = -gamma (e_c^T P b) x_p``, ``e_c = x_p - x_m``. Its
    ``theta_hat`` is the implied plant estimate ``theta_m - k``.

    Parameters
    ----------
    k0 : array_like, shape (n,), optional
        Initial gains k(0); zeros if omitted.
    gamma : float
        Adaptive gain (>= 0).
    modification : SigmaModification, EModification, Projection or DeadZone, optional
        A robust modification of the law (:mod:`mmac.robust`); None is the plain law.
    normalized : bool
        Divide the law by ``1 + x_p^T x_p``.
    """

    k0: Optional[npt.ArrayLike] = None
    gamma: float = 1.0
    modification: Optional[Modification] = None
    normalized: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "normalized", check_law(self.modification, self.normalized))
        if self.k0 is not None:
            object.__setattr__(self, "k0", numbers(self.k0, "controller.k0"))
        object.__setattr__(self, "gamma", number(self.gamma, "controller.gamma"))

    @property
    def n_models(self) -> int:
        return 0


@dataclass(frozen=True)
class IndirectMRAC:
    """First level indirect MRAC: one adaptive identification model.

    ``dx_1/dt = A_m x_1 + (A_1 - A_m) x_p + b u``, ``dtheta/dt = -gamma (e_1^T P b) x_p``,
    ``u = (theta_m - theta_hat)^T x_p + r`` with ``theta_hat = theta``.

    Parameters
    ----------
    theta0 : array_like, shape (n,)
        Initial parameter estimate.
    gamma : float
        Adaptive gain (>= 0).
    modification : SigmaModification, EModification, Projection or DeadZone, optional
        A robust modification of the law (:mod:`mmac.robust`); None is the plain law.
    normalized : bool
        Divide the law by ``1 + x_p^T x_p``.
    """

    theta0: npt.ArrayLike
    gamma: float = 1.0
    modification: Optional[Modification] = None
    normalized: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "normalized", check_law(self.modification, self.normalized))
        object.__setattr__(self, "theta0", numbers(self.theta0, "controller.theta0"))
        object.__setattr__(self, "gamma", number(self.gamma, "controller.gamma"))

    @property
    def n_models(self) -> int:
        return 1


@dataclass(frozen=True)
class Algebraic:
    """The algebraic second level estimator, for fixed models.

    At the first step time at or after each instant of ``at`` (or at every step with
    ``every_step=True``) it solves ``E(t) alpha_bar = -e_N(t)`` by least squares (minimum norm
    when N - 1 > n) and holds the estimate until the next instant. An instant where the
    smallest singular value of E is below ``min_singular`` is skipped, and ``result.log`` says
    so. Until the first estimate the controller applies ``u = r`` (no feedback), as in the
    paper's simulation where the unstable plant runs open loop until alpha is estimated.

    Parameters
    ----------
    at : sequence of float
        Estimation instants (s), strictly increasing, within [0, t_final].
    every_step : bool
        Estimate at every step where E is well conditioned.
    min_singular : float
        The conditioning guard (> 0).
    pair_spacing : float, optional
        The two-instant form for adaptive models: at ``at[i]`` solve
        ``[Phi(t1) - Phi(t2)] alpha_bar = theta_N(t2) - theta_N(t1)`` with ``t2 = at[i]``,
        ``t1 = at[i] - pair_spacing`` and Phi's columns ``theta_i - theta_N`` (from
        ``sum_i alpha*_i theta_i(t) = theta_p`` at both instants; note the sign of the right-hand
        side, printed the other way round in places). Needs ``at[i] >= pair_spacing``.
    sigma : float
        Input-output banks (:class:`mmac.OutputSecondLevel`) only, where one instant gives one
        scalar relation and E never has full rank: the estimate solves ``M alpha_bar = -v``
        from the memory ``dM/dt = -sigma M + e_tilde e_tilde^T / m^2``, ``dv/dt = -sigma v +
        e_tilde e_N / m^2`` (from zero; ``sigma`` = 0 the plain integral), guarded by M's
        smallest eigenvalue. It holds for fixed and adaptive banks alike, so ``pair_spacing``
        is refused there. State feedback keeps no memory and needs ``sigma`` = 0.
    """

    at: Sequence[float] = ()
    every_step: bool = False
    min_singular: float = 1e-8
    pair_spacing: Optional[float] = None
    sigma: float = 0.0

    def __post_init__(self) -> None:
        if np.ndim(self.at) != 1:
            raise fail("controller.estimator.at", f"expected a sequence of instants, got {self.at!r}")
        at = () if len(self.at) == 0 else numbers(self.at, "controller.estimator.at")
        if not isinstance(self.every_step, (bool, np.bool_)):
            raise fail("controller.estimator.every_step", f"expected a bool, got {self.every_step!r}")
        if self.pair_spacing is not None:
            object.__setattr__(
                self, "pair_spacing", number(self.pair_spacing, "controller.estimator.pair_spacing")
            )
        object.__setattr__(self, "at", at)
        object.__setattr__(self, "every_step", bool(self.every_step))
        object.__setattr__(
            self, "min_singular", number(self.min_singular, "controller.estimator.min_singular")
        )
        object.__setattr__(self, "sigma", number(self.sigma, "controller.estimator.sigma"))


@dataclass(frozen=True)
class Forgetting:
    """The second level estimator with memory (a forgetting factor).

    Instead of the instantaneous ``E^T E`` and ``E^T e_N`` of the differential law, the weights
    follow their exponentially weighted integrals::

        dM/dt = -sigma M + E^T E,    dv/dt = -sigma v + E^T e_N,    M(0) = 0, v(0) = 0,
        d(alpha_bar)/dt = -alpha_gain (M alpha_bar + v).

    The true weights stay an equilibrium (``M alpha* = -v``), and alpha keeps converging after
    the excitation has ended, for as long as M remembers it (about ``1 / sigma`` seconds),
    where the differential law stops with E. M ((N-1) x (N-1), symmetric) and v (N-1) are
    integrated with the loop; they work with fixed, adaptive and hybrid banks, noise and the
    simplex constraint.

    Parameters
    ----------
    sigma : float
        The forgetting rate (1/s, >= 0); 0 remembers everything.
    """

    sigma: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma", number(self.sigma, "controller.estimator.sigma"))


#: What ``SecondLevel(estimator=...)`` takes.
Estimator = Union[str, Algebraic, Forgetting]


class _ModelBank:
    """What every controller with N identification models shares: their number, the adaptive
    mask and the bank's part of the core's spec."""

    models: Any
    adaptive: Any
    gamma: float
    modification: Optional[Modification]
    normalized: bool

    def _convert_bank(self) -> Matrix:
        """Converts and stores the law, the models (a matrix), the flags and gamma; returns the
        models."""
        object.__setattr__(self, "normalized", check_law(self.modification, self.normalized))
        models = number_rows(self.models, "controller.models")
        object.__setattr__(self, "models", models)
        object.__setattr__(self, "adaptive", adaptive_flags(self.adaptive, len(models)))
        object.__setattr__(self, "gamma", number(self.gamma, "controller.gamma"))
        return models

    @property
    def n_models(self) -> int:
        return int(np.shape(self.models)[0])

    @property
    def adaptive_mask(self) -> Tuple[bool, ...]:
        """One flag per model, shape (N,)."""
        if isinstance(self.adaptive, bool):
            return (self.adaptive,) * self.n_models
        return tuple(bool(flag) for flag in self.adaptive)


@dataclass(frozen=True)
class SecondLevel(_ModelBank):
    """Second level adaptation over N >= 2 identification models.

    Model i: ``dx_i/dt = A_m x_i + (A_i - A_m) x_p + b u``; adaptive models follow
    ``dtheta_i/dt = -gamma (e_i^T P b) x_p`` (law 10b), fixed ones keep ``theta_i``. The weights
    follow ``d(alpha_bar)/dt = -alpha_gain (E^T E alpha_bar + E^T e_N)`` (or the law with memory
    of :class:`Forgetting`) with
    ``E = [e_1 - e_N, ..., e_{N-1} - e_N]`` and ``alpha_N = 1 - sum(alpha_bar)``; the control is
    ``u = (theta_m - theta_hat)^T x_p + r`` with ``theta_hat = sum_i alpha_i theta_i``.

    Parameters
    ----------
    models : array_like, shape (N, n)
        Initial model parameters theta_i(0), one row per model.
    adaptive : bool or sequence of bool, shape (N,)
        Whether the models adapt (one flag for all, or one per model).
    gamma : float
        Gain of the model law (>= 0).
    alpha_gain : float
        Gain of the alpha law (>= 0).
    alpha0 : array_like, shape (N,), optional
        Initial weights summing to 1; uniform ``1/N`` if omitted.
    estimator : "differential", Algebraic or Forgetting
        The differential law above (the default), :class:`Algebraic` for fixed models, or
        :class:`Forgetting`, the law with memory.
    alpha_constraint : None or "simplex"
        ``"simplex"`` projects alpha onto ``{alpha >= 0, sum(alpha) = 1}`` (Euclidean) after
        every step, keeping theta_hat in the models' hull; the paper's law is unconstrained
        (None, the default) and may leave the simplex transiently.
    modification : SigmaModification, EModification, Projection or DeadZone, optional
        A robust modification of the adaptive models' law (:mod:`mmac.robust`); None is the plain law.
    normalized : bool
        Divide the law by ``1 + x_p^T x_p``.
    """

    models: npt.ArrayLike
    adaptive: Union[bool, Sequence[bool], npt.NDArray[np.bool_]] = False
    gamma: float = 1.0
    alpha_gain: float = 1.0
    alpha0: Optional[npt.ArrayLike] = None
    estimator: Estimator = "differential"
    alpha_constraint: Optional[str] = None
    modification: Optional[Modification] = None
    normalized: bool = False

    def __post_init__(self) -> None:
        self._convert_bank()
        object.__setattr__(self, "alpha_gain", number(self.alpha_gain, "controller.alpha_gain"))
        if not isinstance(self.estimator, (Algebraic, Forgetting)) and not (
            isinstance(self.estimator, str) and self.estimator == "differential"
        ):
            raise fail(
                "controller.estimator",
                "expected 'differential', mmac.Algebraic(...) or mmac.Forgetting(...), got "
                f"{self.estimator!r}",
            )
        if self.alpha_constraint not in (None, "simplex"):
            raise fail(
                "controller.alpha_constraint",
                f"expected None or 'simplex', got {self.alpha_constraint!r}",
            )
        if self.alpha0 is not None:
            object.__setattr__(self, "alpha0", numbers(self.alpha0, "controller.alpha0"))


@dataclass(frozen=True)
class SwitchingTuning(_ModelBank):
    """Switching and tuning (Narendra & Balakrishnan 1997) over N >= 2 identification models.

    The models are those of :class:`SecondLevel`. Each has the performance index
    ``J_i(t) = c1 |e_i(t)|^2 + c2 int_0^t exp(-forgetting (t - s)) |e_i(s)|^2 ds`` and the
    controller uses the model with the smallest one, ``u = (theta_m - theta_active)^T x_p + r``.
    After every step it switches to the best model j only if ``J_j + hysteresis < J_active``
    and at least ``dwell_time`` has passed since the last switch (ties go to the lower index).
    ``result.active_model`` records the model in use; ``result.alpha`` is its one-hot weight.

    Parameters
    ----------
    models : array_like, shape (N, n)
        Initial model parameters theta_i(0).
    adaptive : bool or sequence of bool, shape (N,)
        Whether the models adapt by law (10b).
    gamma : float
        Gain of the model law (>= 0).
    c1, c2 : float
        Weights (>= 0, not both 0) of the instantaneous and the integrated squared error.
    forgetting : float
        lambda (1/s, >= 0) of the integral's exponential forgetting.
    hysteresis : float
        Margin (>= 0) another model's index must beat the active one's by.
    dwell_time : float
        Least time (s, >= 0) between two switches.
    initial_model : int
        The model in use at t = 0 (every index is 0 then).
    tuning : {"active", "all"}
        With adaptive models: only the model in use adapts (``"active"``, tuning the chosen
        model) or every adaptive model adapts all the time (``"all"``).
    modification, normalized
        A robust form of the models' law, as for :class:`SecondLevel`.
    """

    models: npt.ArrayLike
    adaptive: Union[bool, Sequence[bool], npt.NDArray[np.bool_]] = False
    gamma: float = 1.0
    c1: float = 1.0
    c2: float = 1.0
    forgetting: float = 0.0
    hysteresis: float = 0.0
    dwell_time: float = 0.0
    initial_model: int = 0
    tuning: str = "active"
    modification: Optional[Modification] = None
    normalized: bool = False

    def __post_init__(self) -> None:
        self._convert_bank()
        for name in ("c1", "c2", "forgetting", "hysteresis", "dwell_time"):
            object.__setattr__(self, name, number(getattr(self, name), f"controller.{name}"))
        object.__setattr__(self, "initial_model", integer(self.initial_model, "controller.initial_model", 0))
        if not isinstance(self.tuning, str):
            raise fail("controller.tuning", f"expected 'active' or 'all', got {self.tuning!r}")


Controller = Union[DirectMRAC, IndirectMRAC, SecondLevel, SwitchingTuning]
CONTROLLERS = (DirectMRAC, IndirectMRAC, SecondLevel, SwitchingTuning)
