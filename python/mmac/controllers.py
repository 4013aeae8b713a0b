"""Controllers: first level direct and indirect MRAC, and second level adaptation.

Each is a frozen dataclass that validates what it can know on its own at construction; the
checks against the plant order happen when it joins a :class:`mmac.Scenario`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from ._validate import fail, floats, matrix, nonnegative_gain, positive, rows, vector

__all__ = ["DirectMRAC", "IndirectMRAC", "SecondLevel", "Algebraic", "Controller"]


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
    """

    k0: Optional[npt.ArrayLike] = None
    gamma: float = 1.0

    def __post_init__(self) -> None:
        if self.k0 is not None:
            object.__setattr__(self, "k0", vector(self.k0, "controller.k0"))
        object.__setattr__(self, "gamma", nonnegative_gain(self.gamma, "controller.gamma"))

    @property
    def n_models(self) -> int:
        return 0

    def _check_order(self, n: int) -> None:
        if self.k0 is not None:
            vector(self.k0, "controller.k0", n)

    def _to_core(self, n: int) -> Dict[str, Any]:
        k0 = floats(self.k0) if self.k0 is not None else [0.0] * n
        return {"kind": "direct", "k0": k0, "gamma": self.gamma}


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
    """

    theta0: npt.ArrayLike
    gamma: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta0", vector(self.theta0, "controller.theta0"))
        object.__setattr__(self, "gamma", nonnegative_gain(self.gamma, "controller.gamma"))

    @property
    def n_models(self) -> int:
        return 1

    def _check_order(self, n: int) -> None:
        vector(self.theta0, "controller.theta0", n)

    def _to_core(self, n: int) -> Dict[str, Any]:
        return {"kind": "indirect", "theta0": floats(self.theta0), "gamma": self.gamma}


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
    """

    at: Sequence[float] = ()
    every_step: bool = False
    min_singular: float = 1e-8
    pair_spacing: Optional[float] = None

    def __post_init__(self) -> None:
        if np.ndim(self.at) != 1:
            raise fail("controller.estimator.at", f"expected a sequence of instants, got {self.at!r}")
        at = () if len(self.at) == 0 else vector(self.at, "controller.estimator.at")
        for k in range(1, len(at)):
            if not at[k] > at[k - 1]:
                raise fail(
                    "controller.estimator.at",
                    f"expected strictly increasing instants, got at[{k}] = {at[k]} after "
                    f"at[{k - 1}] = {at[k - 1]}",
                )
        if not isinstance(self.every_step, (bool, np.bool_)):
            raise fail("controller.estimator.every_step", f"expected a bool, got {self.every_step!r}")
        if not at and not self.every_step:
            raise fail("controller.estimator.at", "expected at least one instant (or every_step=True)")
        if self.pair_spacing is not None:
            spacing = positive(self.pair_spacing, "controller.estimator.pair_spacing")
            if self.every_step:
                raise fail(
                    "controller.estimator.every_step",
                    "the two-instant form estimates at listed instants only",
                )
            for k, instant in enumerate(at):
                if instant - spacing < 0.0:
                    raise fail(
                        "controller.estimator.pair_spacing",
                        f"expected at[k] - pair_spacing >= 0, got at[{k}] = {instant} with "
                        f"pair_spacing = {spacing}",
                    )
            object.__setattr__(self, "pair_spacing", spacing)
        object.__setattr__(self, "at", at)
        object.__setattr__(self, "every_step", bool(self.every_step))
        object.__setattr__(
            self, "min_singular", positive(self.min_singular, "controller.estimator.min_singular")
        )

    def _to_core(self) -> Dict[str, Any]:
        return {
            "kind": "algebraic",
            "at": list(self.at),
            "every_step": self.every_step,
            "min_singular": self.min_singular,
            "pair_spacing": self.pair_spacing,
        }


@dataclass(frozen=True)
class SecondLevel:
    """Second level adaptation over N >= 2 identification models.

    Model i: ``dx_i/dt = A_m x_i + (A_i - A_m) x_p + b u``; adaptive models follow
    ``dtheta_i/dt = -gamma (e_i^T P b) x_p`` (law 10b), fixed ones keep ``theta_i``. The weights
    follow ``d(alpha_bar)/dt = -alpha_gain (E^T E alpha_bar + E^T e_N)`` with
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
    estimator : "differential" or Algebraic
        The differential law above (the default), or :class:`Algebraic` for fixed models.
    alpha_constraint : None or "simplex"
        ``"simplex"`` projects alpha onto ``{alpha >= 0, sum(alpha) = 1}`` (Euclidean) after
        every step, keeping theta_hat in the models' hull; the paper's law is unconstrained
        (None, the default) and may leave the simplex transiently.
    """

    models: npt.ArrayLike
    adaptive: Union[bool, Sequence[bool], npt.NDArray[np.bool_]] = False
    gamma: float = 1.0
    alpha_gain: float = 1.0
    alpha0: Optional[npt.ArrayLike] = None
    estimator: Union[str, Algebraic] = "differential"
    alpha_constraint: Optional[str] = None

    def __post_init__(self) -> None:
        models = matrix(self.models, "controller.models", None, None)
        if len(models) < 2:
            raise fail("controller.models", f"expected shape (N, n) with N >= 2, got N = {len(models)}")
        object.__setattr__(self, "models", models)
        n_models = len(models)
        if isinstance(self.adaptive, (bool, np.bool_)):
            object.__setattr__(self, "adaptive", bool(self.adaptive))
        else:
            flags = np.asarray(self.adaptive)
            if flags.shape != (n_models,) or flags.dtype != bool:
                raise fail(
                    "controller.adaptive",
                    f"expected a bool or a bool mask of shape ({n_models},), got shape "
                    f"{flags.shape} of {flags.dtype}",
                )
            object.__setattr__(self, "adaptive", tuple(bool(f) for f in flags))
        object.__setattr__(self, "gamma", nonnegative_gain(self.gamma, "controller.gamma"))
        object.__setattr__(self, "alpha_gain", nonnegative_gain(self.alpha_gain, "controller.alpha_gain"))
        if isinstance(self.estimator, Algebraic):
            adaptive = [i for i, flag in enumerate(self.adaptive_mask) if flag]
            if adaptive and self.estimator.pair_spacing is None:
                raise fail(
                    "controller.estimator",
                    f"the one-instant algebraic estimator needs fixed models, got adaptive model "
                    f"{adaptive[0]} (give pair_spacing for the two-instant form)",
                )
            fixed = [i for i, flag in enumerate(self.adaptive_mask) if not flag]
            if fixed and self.estimator.pair_spacing is not None:
                raise fail(
                    "controller.estimator",
                    "the two-instant form needs every model adaptive (sum alpha*_i theta_i(t) = "
                    f"theta_p holds only then), got fixed model {fixed[0]}",
                )
        elif self.estimator != "differential":
            raise fail(
                "controller.estimator",
                f"expected 'differential' or mmac.Algebraic(...), got {self.estimator!r}",
            )
        if self.alpha_constraint not in (None, "simplex"):
            raise fail(
                "controller.alpha_constraint",
                f"expected None or 'simplex', got {self.alpha_constraint!r}",
            )
        if self.alpha0 is not None:
            alpha0 = vector(self.alpha0, "controller.alpha0", n_models)
            if abs(sum(alpha0) - 1.0) > 1e-9:
                raise fail("controller.alpha0", f"expected weights summing to 1, got sum {sum(alpha0)}")
            object.__setattr__(self, "alpha0", alpha0)
        if not any(self.adaptive_mask) and n_models == len(models[0]) + 1:
            from .placement import affinely_independent

            if not affinely_independent(models):
                raise fail(
                    "controller.models",
                    f"expected {n_models} affinely independent fixed models (a simplex in "
                    f"R^{len(models[0])}), got a degenerate one: the weights alpha* of theta_p "
                    "would not be unique",
                )

    @property
    def n_models(self) -> int:
        return int(np.shape(self.models)[0])

    @property
    def adaptive_mask(self) -> Tuple[bool, ...]:
        """One flag per model, shape (N,)."""
        if isinstance(self.adaptive, bool):
            return (self.adaptive,) * self.n_models
        return tuple(bool(flag) for flag in self.adaptive)

    def _check_order(self, n: int) -> None:
        matrix(self.models, "controller.models", self.n_models, n)

    def _to_core(self, n: int) -> Dict[str, Any]:
        return {
            "kind": "second_level",
            "models": rows(self.models),
            "adaptive": list(self.adaptive_mask),
            "gamma": self.gamma,
            "alpha_gain": self.alpha_gain,
            "alpha0": floats(self.alpha0) if self.alpha0 is not None else None,
            "simplex_constraint": self.alpha_constraint == "simplex",
            "estimator": (
                self.estimator._to_core()
                if isinstance(self.estimator, Algebraic)
                else {"kind": "differential"}
            ),
        }


Controller = Union[DirectMRAC, IndirectMRAC, SecondLevel]
