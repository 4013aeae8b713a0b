"""The NumPy reference implementation: the executable specification of mmac.

Same equations, same RK4 staging and same signal semantics as the Rust core, written to be
read rather than to be fast (about 100 microseconds per step). ``mmac.simulate(scenario,
backend="numpy")`` runs it; the tests require the Rust engine to agree with it step for step.

The equations (docs/conventions.md has the notation table), with ``b = e_n`` and
``P`` solving ``A_m^T P + P A_m = -Q``:

* plant ``dx_p/dt = A_p(theta_p(t)) x_p + b u``; reference ``dx_m/dt = A_m x_m + b r``;
* direct MRAC ``u = k^T x_p + r``, ``dk/dt = -gamma (e_c^T P b) x_p``, ``e_c = x_p - x_m``;
* model i ``dx_i/dt = A_m x_i + (A_i - A_m) x_p + b u``; adaptive
  ``dtheta_i/dt = -gamma (e_i^T P b) x_p``, ``e_i = x_i - x_p``; fixed ``dtheta_i/dt = 0``;
* weights ``d(alpha_bar)/dt = -alpha_gain (E^T E alpha_bar + E^T e_N)``,
  ``E = [e_1 - e_N, ..., e_{N-1} - e_N]``, ``alpha_N = 1 - sum(alpha_bar)``; or, with memory
  (:class:`mmac.Forgetting`), ``dM/dt = -sigma M + E^T E``, ``dv/dt = -sigma v + E^T e_N``,
  ``d(alpha_bar)/dt = -alpha_gain (M alpha_bar + v)``;
* control ``u = (theta_m - theta_hat)^T x_p + r``, ``theta_hat = sum_i alpha_i theta_i``;
* robust laws (:mod:`mmac.robust`) ``dtheta/dt = -(gamma/m^2) [eps phi + rho (theta - theta0)]``
  gated by the dead zone and the projection (clamped after every step too);
* an actuator between u and the plant, input and state disturbances at the plant;
* switching and tuning: ``dz_i/dt = -lambda z_i + |e_i|^2``, ``J_i = c1 |e_i|^2 + c2 z_i``,
  one-hot weights of the model in use, decided after every step.

Time stepping: step k goes from ``t_k = k dt`` to ``t_{k+1} = (k+1) dt`` with
``h = t_{k+1} - t_k``; RK4 evaluates the signals at ``t_k``, ``t_k + h/2`` (twice) and
``t_{k+1}``.
"""

from __future__ import annotations

import math
import time as _time
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple, cast

import numpy as np

from . import _core, _spec
from .model.controllers import Algebraic, DirectMRAC, Forgetting, IndirectMRAC, SecondLevel, SwitchingTuning
from .model.linalg import companion
from .model.noise import NoiseStream
from .model.robust import DeadZone, EModification, FirstOrderLag, Projection, SigmaModification
from .model.signals import Cosine, Piecewise, Primitive, Signal, Sine, Square, Step, Table

if TYPE_CHECKING:  # pragma: no cover
    from ._spec import RunData
    from .model.scenario import Scenario

__all__ = ["simulate", "evaluate_signal"]

#: theta_p(t) (n,), r(t), the input disturbance d_u(t) and the state disturbance d_x(t) (n,).
Inputs = Tuple[np.ndarray, float, float, np.ndarray]


# --------------------------------------------------------------------------- signals


def _evaluate_primitive(primitive: Primitive, t: np.ndarray) -> np.ndarray:
    if isinstance(primitive, Sine):
        sine: np.ndarray = np.sin(primitive.omega * t + primitive.phase)
        return sine
    if isinstance(primitive, Cosine):
        cosine: np.ndarray = np.cos(primitive.omega * t + primitive.phase)
        return cosine
    if isinstance(primitive, Square):
        cycles = t / primitive.period + primitive.phase / (2.0 * math.pi)
        return np.where(cycles - np.floor(cycles) < 0.5, 1.0, -1.0)
    if isinstance(primitive, Step):
        return np.where(t >= primitive.t0, 1.0, 0.0)
    if isinstance(primitive, Piecewise):
        index = np.searchsorted(primitive.times, t, side="right") - 1
        return np.asarray(primitive.values)[np.maximum(index, 0)]
    if isinstance(primitive, Table):
        result: np.ndarray = np.interp(t, primitive.times, primitive.values)
        return result
    raise TypeError(f"unknown signal primitive {primitive!r}")


def evaluate_signal(signal: Signal, t: Any) -> np.ndarray:
    """``offset + sum(coefficient * primitive(t))``, summed in term order; t in s, any shape."""
    t = np.asarray(t, dtype=float)
    value = np.full(t.shape, signal.offset)
    for coefficient, primitive in signal.terms:
        value = value + coefficient * _evaluate_primitive(primitive, t)
    return value


# --------------------------------------------------------------------------- state layout


class _Layout:
    """Named slices of the flat state vector, in the order of ``rust/engine/layout.rs``:
    ``[x_p | x_m | k]`` or ``[x_p | x_m | x_1..x_N | theta_1..theta_N | alpha_1..alpha_{N-1}]``,
    then the actuator's states, the performance-index integrals and the forgetting estimator's
    memory (M's upper triangle row by row, then v), if any."""

    def __init__(
        self, n: int, n_models: int, actuator_states: int = 0, index_states: int = 0, memory: bool = False
    ) -> None:
        self.n, self.n_models = n, n_models
        self.x_p = slice(0, n)
        self.x_m = slice(n, 2 * n)
        self.gains = slice(2 * n, 3 * n)
        self.x_models = slice(2 * n, (2 + n_models) * n)
        self.theta_models = slice((2 + n_models) * n, (2 + 2 * n_models) * n)
        self.alpha_bar = slice((2 + 2 * n_models) * n, (2 + 2 * n_models) * n + max(n_models - 1, 0))
        base = 3 * n if n_models == 0 else self.alpha_bar.stop
        self.actuator = slice(base, base + actuator_states)
        self.indices = slice(self.actuator.stop, self.actuator.stop + index_states)
        unknowns = max(n_models - 1, 0) if memory else 0
        packed = unknowns * (unknowns + 1) // 2
        self.memory_m = slice(self.indices.stop, self.indices.stop + packed)
        self.memory_v = slice(self.memory_m.stop, self.memory_m.stop + unknowns)
        self.dim = self.memory_v.stop

    def describe(self, index: int) -> str:
        n = self.n
        parts = [("x_p", self.x_p, False), ("x_m", self.x_m, False)]
        if self.n_models == 0:
            parts.append(("k", self.gains, False))
        else:
            parts += [
                ("x_models", self.x_models, True),
                ("theta_models", self.theta_models, True),
                ("alpha", self.alpha_bar, False),
            ]
        parts += [("actuator", self.actuator, False), ("performance_index", self.indices, False)]
        if self.memory_m.start <= index < self.memory_m.stop:
            unknowns = self.memory_v.stop - self.memory_v.start
            rows, columns = np.triu_indices(unknowns)
            j = index - self.memory_m.start
            return f"forgetting_M[{rows[j]}][{columns[j]}]"
        parts.append(("forgetting_v", self.memory_v, False))
        for name, part, is_matrix in parts:
            if part.start <= index < part.stop:
                j = index - part.start
                return f"{name}[{j // n}][{j % n}]" if is_matrix else f"{name}[{j}]"
        raise IndexError(index)


# --------------------------------------------------------------------------- closed loop


class _ClosedLoop:
    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        controller = scenario.controller
        self.n = n = scenario.n
        self.theta_m = np.array(scenario.state_reference.theta)
        self.a_m = companion(self.theta_m)
        self.p_b = scenario.state_reference.p[:, -1]
        self.b = np.eye(n)[-1]
        self.direct = isinstance(controller, DirectMRAC)
        self.gamma = controller.gamma
        # The algebraic estimator holds alpha between estimates (no alpha law) and applies
        # u = r until its first estimate.
        self.algebraic = getattr(controller, "estimator", None)
        if not isinstance(self.algebraic, Algebraic):
            self.algebraic = None
        self.feedback = self.algebraic is None
        self.simplex_constraint = getattr(controller, "alpha_constraint", None) == "simplex"
        if isinstance(controller, (SecondLevel, SwitchingTuning)):
            self.adaptive = np.array(controller.adaptive_mask, dtype=float)
            alpha_gain = getattr(controller, "alpha_gain", 0.0)
            self.alpha_gain = alpha_gain if self.algebraic is None else 0.0
        else:  # indirect: one adaptive model; direct: no models
            self.adaptive = np.ones(1)
            self.alpha_gain = 0.0
        self.n_models = 0 if self.direct else self.adaptive.size
        # The gain each model adapts with now (switching may tune the active model only).
        self.model_gains = self.gamma * self.adaptive
        self.switching = controller if isinstance(controller, SwitchingTuning) else None
        estimator = getattr(controller, "estimator", None)
        self.forgetting = estimator if isinstance(estimator, Forgetting) else None
        plant = scenario.companion_plant
        self.actuator = plant.actuator if plant.actuator_states > 0 else None
        self.layout = _Layout(
            n,
            self.n_models,
            plant.actuator_states,
            self.n_models if self.switching else 0,
            memory=self.forgetting is not None,
        )
        self.modification = controller.modification
        self.normalized = controller.normalized
        self.theta0 = self._initial_parameters()
        # The projection's (lower, upper), each (n,), or None.
        self.box = self.modification.bounds(n) if isinstance(self.modification, Projection) else None
        # nu of the current step (measurement noise); the controller and the identifiers see
        # x_p + nu, the plant moves on x_p.
        self.noise = np.zeros(n)

    def _initial_parameters(self) -> np.ndarray:
        """The initial value of every adapted vector, shape (1, n) or (N, n): the prior the
        leakage of the robust laws pulls towards."""
        controller = self.scenario.controller
        if isinstance(controller, DirectMRAC):
            k0 = controller.k0 if controller.k0 is not None else np.zeros(self.n)
            return np.atleast_2d(np.asarray(k0, dtype=float))
        if isinstance(controller, IndirectMRAC):
            return np.atleast_2d(np.asarray(controller.theta0, dtype=float))
        return np.asarray(controller.models, dtype=float)

    def measured(self, x: np.ndarray) -> np.ndarray:
        """The plant state as the controller measures it, x_p + nu, shape (n,)."""
        measured: np.ndarray = x[self.layout.x_p] + self.noise
        return measured

    def initial_state(self) -> np.ndarray:
        s, L = self.scenario, self.layout
        controller = s.controller
        x = np.zeros(L.dim)
        plant, reference = s.companion_plant, s.state_reference
        x[L.x_p] = np.asarray(plant.x0)
        x[L.x_m] = np.asarray(reference.x0 if reference.x0 is not None else plant.x0)
        if isinstance(controller, DirectMRAC):
            x[L.gains] = np.asarray(controller.k0) if controller.k0 is not None else np.zeros(self.n)
            return x
        if isinstance(controller, IndirectMRAC):
            models = np.asarray(controller.theta0)
        else:
            models = np.asarray(controller.models)
        if isinstance(controller, SwitchingTuning):
            x[L.alpha_bar] = np.eye(self.n_models)[controller.initial_model][:-1]
        x[L.x_models] = np.tile(np.asarray(plant.x0), self.n_models)
        x[L.theta_models] = models.ravel()
        if isinstance(controller, SecondLevel):
            uniform = np.full(self.n_models, 1.0 / self.n_models)
            alpha0 = uniform if controller.alpha0 is None else np.asarray(controller.alpha0)
            x[L.alpha_bar] = alpha0[:-1]
        return x

    def inputs(self, t: float) -> Inputs:
        """theta_p(t), shape (n,), r(t), d_u(t) and d_x(t), shape (n,) (zeros without
        disturbances)."""
        plant = self.scenario.companion_plant
        theta_p = np.array([float(evaluate_signal(s, t)) for s in plant.signals])
        # The plant stored both disturbances as signals.
        input_disturbance = cast(Optional[Signal], plant.input_disturbance)
        state_disturbance = cast(Optional[Tuple[Signal, ...]], plant.state_disturbance)
        d_u = 0.0 if input_disturbance is None else float(evaluate_signal(input_disturbance, t))
        d_x = np.zeros(self.n)
        if state_disturbance is not None:
            d_x = np.array([float(evaluate_signal(d, t)) for d in state_disturbance])
        return theta_p, float(evaluate_signal(self.scenario.input_signal, t)), d_u, d_x

    def alpha(self, x: np.ndarray) -> np.ndarray:
        """All N weights, alpha_N = 1 - sum(alpha_bar)."""
        alpha_bar = x[self.layout.alpha_bar]
        return np.append(alpha_bar, 1.0 - alpha_bar.sum())

    def observe(self, inputs: Inputs, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray, float]:
        """theta_hat (n,), alpha (N,) and the commanded u at state x."""
        r = inputs[1]
        L = self.layout
        x_p = self.measured(x)
        if self.direct:
            k = x[L.gains]
            return self.theta_m - k, np.zeros(0), float(k @ x_p + r)
        alpha = self.alpha(x)
        theta_hat = alpha @ x[L.theta_models].reshape(self.n_models, self.n)
        u = float((self.theta_m - theta_hat) @ x_p + r) if self.feedback else r
        return theta_hat, alpha, u

    def e_matrix(self, x: np.ndarray) -> np.ndarray:
        """E = [e_1 - e_N, ..., e_{N-1} - e_N] with e_i = x_i - x_p, shape (n, N-1)."""
        errors = x[self.layout.x_models].reshape(self.n_models, self.n) - x[self.layout.x_p]
        result: np.ndarray = (errors[:-1] - errors[-1]).T
        return result

    def rate(
        self, gain: float, error: np.ndarray, phi: np.ndarray, theta: np.ndarray, theta0: np.ndarray
    ) -> np.ndarray:
        """dtheta/dt of one adapted vector: ``-(gain/m^2) [eps phi + rho (theta - theta0)]``
        with ``eps = e^T P b``, gated by the dead zone and the projection (rust/laws/robust.rs)."""
        eps = float(error @ self.p_b)
        m_squared = 1.0 + float(phi @ phi) if self.normalized else 1.0
        modification = self.modification
        rho = 0.0
        if isinstance(modification, SigmaModification):
            rho = modification.sigma
        elif isinstance(modification, EModification):
            rho = modification.sigma * abs(eps)
        elif isinstance(modification, DeadZone) and float(error @ error) <= modification.width**2:
            return np.zeros(self.n)
        rate = -gain / m_squared * (eps * phi + rho * (theta - theta0))
        if self.box is not None:
            lower, upper = self.box
            outwards = ((theta >= upper) & (rate > 0.0)) | ((theta <= lower) & (rate < 0.0))
            rate = np.where(outwards, 0.0, rate)
        result: np.ndarray = rate
        return result

    def derivative(self, inputs: Inputs, x: np.ndarray) -> np.ndarray:
        theta_p, r, d_u, d_x = inputs
        L, b = self.layout, self.b
        x_p, x_m = x[L.x_p], x[L.x_m]
        measured = self.measured(x)
        _, _, u = self.observe(inputs, x)
        # The plant gets the actuator's output (or u itself) plus the input disturbance.
        plant_input = (x[L.actuator][0] if self.actuator is not None else u) + d_u
        dx = np.zeros_like(x)
        dx[L.x_p] = companion(theta_p) @ x_p + b * plant_input + d_x
        dx[L.x_m] = self.a_m @ x_m + b * r
        if self.actuator is not None:
            dx[L.actuator] = self.actuator_derivative(u, x[L.actuator])
        if self.direct:
            e_c = measured - x_m
            dx[L.gains] = self.rate(self.gamma, e_c, measured, x[L.gains], self.theta0[0])
            return dx
        N, n = self.n_models, self.n
        x_models = x[L.x_models].reshape(N, n)
        thetas = x[L.theta_models].reshape(N, n)
        errors = x_models - measured  # e_i = x_i - (x_p + nu), shape (N, n)
        dx_models = np.array(
            [self.a_m @ x_models[i] + (companion(thetas[i]) - self.a_m) @ measured + b * u for i in range(N)]
        )
        dthetas = np.array(
            [self.rate(self.model_gains[i], errors[i], measured, thetas[i], self.theta0[i]) for i in range(N)]
        )
        dx[L.x_models] = dx_models.ravel()
        dx[L.theta_models] = dthetas.ravel()
        if N > 1 and self.forgetting is not None:
            dx[L.alpha_bar], dx[L.memory_m], dx[L.memory_v] = self.forgetting_derivative(x, errors[-1])
        elif N > 1:
            e_matrix = self.e_matrix(x)
            alpha_bar = x[L.alpha_bar]
            dx[L.alpha_bar] = -self.alpha_gain * (e_matrix.T @ (e_matrix @ alpha_bar + errors[-1]))
        if self.switching is not None:
            z = x[L.indices]
            dx[L.indices] = -self.switching.forgetting * z + np.sum(errors**2, axis=1)
        return dx

    def forgetting_derivative(
        self, x: np.ndarray, last_error: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d(alpha_bar)/dt = -alpha_gain (M alpha_bar + v), dM/dt = -sigma M + E^T E (packed
        upper triangle) and dv/dt = -sigma v + E^T e_N, from the memory in x."""
        assert self.forgetting is not None
        L, sigma = self.layout, self.forgetting.sigma
        e_matrix = self.e_matrix(x)  # columns x_i - x_N: the noise cancels
        rows, columns = np.triu_indices(e_matrix.shape[1])
        m = np.zeros((e_matrix.shape[1],) * 2)
        m[rows, columns] = x[L.memory_m]
        m[columns, rows] = x[L.memory_m]
        v = x[L.memory_v]
        dalpha_bar = -self.alpha_gain * (m @ x[L.alpha_bar] + v)
        dm = -sigma * x[L.memory_m] + (e_matrix.T @ e_matrix)[rows, columns]
        dv = -sigma * v + e_matrix.T @ last_error
        return dalpha_bar, dm, dv

    def actuator_derivative(self, u: float, state: np.ndarray) -> np.ndarray:
        """``tau du_a/dt = u - u_a`` or ``d^2u_a/dt^2 = omega^2 (u - u_a) - 2 zeta omega du_a/dt``."""
        actuator = self.actuator
        if isinstance(actuator, FirstOrderLag):
            return np.array([(u - state[0]) / actuator.time_constant])
        assert actuator is not None
        omega, zeta = actuator.natural_frequency, actuator.damping
        return np.array([state[1], omega**2 * (u - state[0]) - 2.0 * zeta * omega * state[1]])


class _Switcher:
    """Mirror of ``rust/laws/switching.rs``: the model in use, decided after every step."""

    def __init__(self, controller: SwitchingTuning) -> None:
        self.controller = controller
        self.active = controller.initial_model
        self.last_switch = 0.0
        self.switches = 0

    def update(self, system: _ClosedLoop, t: float, x: np.ndarray) -> Optional[int]:
        c = self.controller
        L = system.layout
        errors = x[L.x_models].reshape(system.n_models, system.n) - system.measured(x)
        indices = c.c1 * np.sum(errors**2, axis=1) + c.c2 * x[L.indices]
        best = int(np.argmin(indices))  # the first minimum, like the core
        better = indices[best] + c.hysteresis < indices[self.active]
        if best == self.active or not better or t - self.last_switch < c.dwell_time:
            return None
        self.active, self.last_switch = best, t
        self.switches += 1
        return best

    def write_weights(self, system: _ClosedLoop, x: np.ndarray) -> None:
        x[system.layout.alpha_bar] = np.eye(system.n_models)[self.active][:-1]

    def tune(self, system: _ClosedLoop) -> None:
        """Only the active model adapts under ``tuning="active"``."""
        if self.controller.tuning == "active":
            mask = np.zeros(system.n_models)
            mask[self.active] = 1.0
            system.model_gains = system.gamma * system.adaptive * mask


# --------------------------------------------------------------------------- algebraic


class _AlgebraicSchedule:
    """Mirror of ``rust/laws/algebraic.rs``: when to solve ``E alpha_bar = -e_N`` (or, for the
    input-output family, ``M alpha_bar = -v``: :mod:`mmac.reference_output` uses :meth:`due`,
    :meth:`solve` and :meth:`summary`) and what to log."""

    def __init__(self, estimator: Algebraic) -> None:
        self.at = list(estimator.at)
        self.pair_spacing = estimator.pair_spacing
        self.snapshots: List[Optional[np.ndarray]] = [None] * len(self.at)
        self.next_snapshot = 0
        self.next = 0
        self.every_step = estimator.every_step
        self.min_singular = estimator.min_singular
        self.estimated_steps = 0
        self.skipped_steps = 0

    def due(self, t: float, h: float) -> Optional[str]:
        """Which estimate is due: "instant" (one or more listed instants reached), "every_step",
        or None."""
        reached = False
        while self.next < len(self.at) and t + 1e-9 * h >= self.at[self.next]:
            self.next += 1
            reached = True
        if reached:
            return "instant"
        return "every_step" if self.every_step else None

    def take_snapshots(self, t: float, h: float, thetas: np.ndarray) -> None:
        """Keeps theta_1..theta_N for every pair whose first instant at[i] - spacing is reached."""
        if self.pair_spacing is None:
            return
        while (
            self.next_snapshot < len(self.at)
            and t + 1e-9 * h >= self.at[self.next_snapshot] - self.pair_spacing
        ):
            self.snapshots[self.next_snapshot] = thetas.copy()
            self.next_snapshot += 1

    def run(self, system: _ClosedLoop, t: float, h: float, x: np.ndarray, log: List[str]) -> None:
        """Estimates alpha_bar into ``x`` if due; switches the feedback on."""
        thetas_now = x[system.layout.theta_models].reshape(system.n_models, system.n)
        self.take_snapshots(t, h, thetas_now)
        due = self.due(t, h)
        if due is None:
            return
        if self.pair_spacing is not None:
            # [Phi(t1) - Phi(t2)] alpha_bar = theta_N(t2) - theta_N(t1), Phi = [theta_i - theta_N].
            then = self.snapshots[self.next - 1]
            assert then is not None  # taken at the same step or earlier
            matrix = ((then[:-1] - then[-1]) - (thetas_now[:-1] - thetas_now[-1])).T
            rhs = thetas_now[-1] - then[-1]
            regressor = "Phi(t1) - Phi(t2)"
        else:
            matrix = system.e_matrix(x)
            rhs = -(x[system.layout.x_models][-system.n :] - x[system.layout.x_p])
            regressor = "E"
        alpha_bar = self.solve(matrix, rhs, regressor, t, due, log)
        if alpha_bar is not None:
            x[system.layout.alpha_bar] = alpha_bar
            system.feedback = True

    def solve(
        self, matrix: np.ndarray, rhs: np.ndarray, regressor: str, t: float, due: str, log: List[str]
    ) -> Optional[np.ndarray]:
        """The core's guarded least squares ``matrix alpha_bar = rhs`` at step time ``t``: None
        when the smallest singular value of ``matrix`` (named ``regressor`` in the log) is below
        the guard or 1e-12 of the largest. Listed instants are logged, every-step estimates
        counted."""
        singular_values = np.linalg.svd(matrix, compute_uv=False)
        smallest = float(singular_values.min())
        if not (smallest >= self.min_singular and smallest >= 1e-12 * singular_values.max()):
            if due == "instant":
                log.append(
                    f"t = {t}: algebraic estimate skipped: smallest singular value of {regressor} "
                    f"{smallest:.3e} < min_singular {self.min_singular:e}"
                )
            else:
                self.skipped_steps += 1
            return None
        alpha_bar: np.ndarray = np.linalg.lstsq(matrix, rhs, rcond=None)[0]
        if due == "instant":
            log.append(
                f"t = {t}: alpha estimated algebraically, alpha_bar = {[float(a) for a in alpha_bar]} "
                f"(smallest singular value of {regressor} {smallest:.3e})"
            )
        else:
            self.estimated_steps += 1
        return alpha_bar

    def summary(self, regressor: str = "E") -> Optional[str]:
        if not self.every_step:
            return None
        return (
            f"every_step: alpha estimated algebraically at {self.estimated_steps} steps, skipped at "
            f"{self.skipped_steps} (smallest singular value of {regressor} below min_singular "
            f"{self.min_singular:e})"
        )


def project_onto_simplex(values: np.ndarray) -> np.ndarray:
    """The Euclidean projection onto ``{alpha >= 0, sum(alpha) = 1}`` (sort-based algorithm,
    as ``rust/laws/constraint.rs``)."""
    if not np.all(np.isfinite(values)):
        return np.full_like(values, np.nan)  # left to the divergence check, like the core
    ordered = np.sort(values)[::-1]
    candidates = (np.cumsum(ordered) - 1.0) / np.arange(1, values.size + 1)
    threshold = candidates[ordered - candidates > 0.0][-1]
    result: np.ndarray = np.maximum(values - threshold, 0.0)
    return result


def _constrain_alpha(system: _ClosedLoop, x: np.ndarray) -> None:
    if system.simplex_constraint:
        x[system.layout.alpha_bar] = project_onto_simplex(system.alpha(x))[:-1]


class _ExcitationGram:
    """Mirror of ``ExcitationGram`` in ``rust/engine/excitation.rs``: the trapezoidal integral of
    ``E^T E`` over the step times."""

    def __init__(self) -> None:
        self.integral: Any = None
        self.previous: Optional[Tuple[float, np.ndarray]] = None

    def accumulate(self, system: _ClosedLoop, x: np.ndarray, t: float) -> None:
        e_matrix = system.e_matrix(x)
        current = e_matrix.T @ e_matrix
        if self.previous is None:
            self.integral = np.zeros_like(current)
        else:
            t_previous, before = self.previous
            self.integral = self.integral + 0.5 * (t - t_previous) * (current + before)
        self.previous = (t, current)


# --------------------------------------------------------------------------- metrics


class _Metrics:
    """Mirror of ``rust/engine/metrics.rs``: trapezoidal ISE, maxima, last exits from the bands; the
    bands are compared on squared norms."""

    def __init__(self, parameter_tolerance: float, tracking_tolerance: float) -> None:
        self.parameter_tolerance_squared = parameter_tolerance**2
        self.tracking_tolerance_squared = tracking_tolerance**2
        self.ise = 0.0
        self.max_tracking_squared = 0.0
        self.final_tracking_squared = math.nan
        self.final_parameter_squared = math.nan
        self.previous: Optional[Tuple[float, float]] = None
        self.last_parameter_exit: Optional[float] = None
        self.last_tracking_exit: Optional[float] = None
        self.parameter_inside = False
        self.tracking_inside = False

    def update(
        self, t: float, tracking_squared: float, parameter_squared: float, theta_p_squared: float
    ) -> None:
        if self.previous is not None:
            t_previous, squared_previous = self.previous
            self.ise += 0.5 * (t - t_previous) * (tracking_squared + squared_previous)
        self.previous = (t, tracking_squared)
        self.max_tracking_squared = max(self.max_tracking_squared, tracking_squared)
        self.final_tracking_squared = tracking_squared
        self.final_parameter_squared = parameter_squared
        band = self.parameter_tolerance_squared * max(theta_p_squared, 1.0)
        self.parameter_inside = parameter_squared <= band
        if not self.parameter_inside:
            self.last_parameter_exit = t
        self.tracking_inside = tracking_squared <= self.tracking_tolerance_squared
        if not self.tracking_inside:
            self.last_tracking_exit = t

    def finish(self, completed: bool) -> Dict[str, float]:
        def convergence(inside: bool, last_exit: Optional[float]) -> float:
            if completed and inside:
                return 0.0 if last_exit is None else last_exit
            return math.nan

        return {
            "ise": self.ise,
            "max_tracking_error": math.sqrt(self.max_tracking_squared),
            "final_tracking_error": math.sqrt(self.final_tracking_squared),
            "final_parameter_error": math.sqrt(self.final_parameter_squared),
            "parameter_convergence_time": convergence(self.parameter_inside, self.last_parameter_exit),
            "tracking_convergence_time": convergence(self.tracking_inside, self.last_tracking_exit),
        }


# --------------------------------------------------------------------------- the loop


def simulate(scenario: Scenario) -> RunData:
    """Runs ``scenario`` and returns the same dict as the Rust core's ``simulate``."""
    system = _ClosedLoop(scenario)
    L = system.layout
    h_nominal, n_steps = scenario.dt, scenario.n_steps
    rk4 = scenario.method == "rk4"
    fields = ("time", "x_p", "x_m", "theta_hat", "theta_p", "u", "alpha", "theta_models", "k")
    records: Dict[str, List[Any]] = {name: [] for name in (*fields, "e_matrix_min_singular", "active_model")}
    switcher = None if system.switching is None else _Switcher(system.switching)
    if switcher is not None:
        switcher.tune(system)
    box = system.box

    def clamp(x: np.ndarray) -> None:
        """The hard part of the projection: adapted vectors back into the box."""
        if box is None:
            return
        lower, upper = box
        if system.direct:
            x[L.gains] = np.minimum(np.maximum(x[L.gains], lower), upper)
            return
        thetas = x[L.theta_models].reshape(system.n_models, system.n)
        for i in np.flatnonzero(system.adaptive):
            thetas[i] = np.minimum(np.maximum(thetas[i], lower), upper)
        x[L.theta_models] = thetas.ravel()

    def record(
        t: float,
        x: np.ndarray,
        inputs: Inputs,
        observation: Tuple[np.ndarray, np.ndarray, float],
    ) -> None:
        theta_hat, alpha, u = observation
        records["time"].append(t)
        records["x_p"].append(x[L.x_p].copy())
        records["x_m"].append(x[L.x_m].copy())
        records["theta_hat"].append(theta_hat)
        records["theta_p"].append(inputs[0])
        records["u"].append(u)
        if switcher is not None:
            records["active_model"].append(switcher.active)
        if system.direct:
            records["k"].append(x[L.gains].copy())
        else:
            records["alpha"].append(alpha)
            records["theta_models"].append(x[L.theta_models].reshape(system.n_models, system.n).copy())
            if system.n_models >= 2 and scenario.record_excitation:
                singular_values = np.linalg.svd(system.e_matrix(x), compute_uv=False)
                records["e_matrix_min_singular"].append(singular_values.min())

    def measure(t: float, x: np.ndarray, inputs: Inputs, theta_hat: np.ndarray) -> None:
        theta_p = inputs[0]
        metrics.update(
            t,
            float(np.sum((x[L.x_p] - x[L.x_m]) ** 2)),
            float(np.sum((theta_hat - theta_p) ** 2)),
            float(np.sum(theta_p**2)),
        )

    metrics = _Metrics(scenario.parameter_tolerance, scenario.tracking_tolerance)
    started = _time.perf_counter()
    # nu_k is drawn at the start of step k and held over its stages (as in rust/engine/simulate.rs).
    noise = scenario.measurement_noise
    stream = None if noise is None else NoiseStream(noise.std_for(scenario.n), noise.seed)
    if stream is not None:
        system.noise = stream.sample()
    x = system.initial_state()
    inputs = system.inputs(0.0)
    log: List[str] = []
    schedule = None if system.algebraic is None else _AlgebraicSchedule(system.algebraic)
    if schedule is not None:
        schedule.run(system, 0.0, h_nominal, x, log)
    _constrain_alpha(system, x)
    gram = _ExcitationGram() if scenario.accumulate_excitation and system.n_models >= 2 else None
    if gram is not None:
        gram.accumulate(system, x, 0.0)
    observation = system.observe(inputs, x)
    measure(0.0, x, inputs, observation[0])
    record(0.0, x, inputs, observation)

    failure: Optional[Dict[str, Any]] = None
    message = "completed"
    steps = 0
    for k in range(n_steps):
        t, t_next = k * h_nominal, (k + 1) * h_nominal
        h = t_next - t
        if stream is not None and k > 0:
            system.noise = stream.sample()
        inputs_next = system.inputs(t_next)
        if rk4:
            inputs_mid = system.inputs(t + 0.5 * h)
            k1 = system.derivative(inputs, x)
            k2 = system.derivative(inputs_mid, x + 0.5 * h * k1)
            k3 = system.derivative(inputs_mid, x + 0.5 * h * k2)
            k4 = system.derivative(inputs_next, x + h * k3)
            x_next = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        else:
            x_next = x + h * system.derivative(inputs, x)
        bad = np.flatnonzero(~(np.abs(x_next) <= scenario.divergence_bound))
        if bad.size:
            # The core words the failure (which component, the numbers as Rust writes them).
            message, part = _core.divergence(_spec.encode(scenario), [float(v) for v in x_next], t_next)
            failure = {"time": t_next, "part": part, "value": float(x_next[int(bad[0])])}
            break
        x, inputs, steps = x_next, inputs_next, k + 1
        clamp(x)
        if switcher is not None and switcher.update(system, t_next, x) is not None:
            switcher.write_weights(system, x)
            switcher.tune(system)
        if schedule is not None:
            schedule.run(system, t_next, h_nominal, x, log)
        _constrain_alpha(system, x)
        if gram is not None:
            gram.accumulate(system, x, t_next)
        observation = system.observe(inputs, x)
        measure(t_next, x, inputs, observation[0])
        if steps % scenario.record_every == 0 or steps == n_steps:
            record(t_next, x, inputs, observation)
    summary = None if schedule is None else schedule.summary()
    if summary is not None:
        log.append(summary)
    if switcher is not None:
        log.append(f"switching: {switcher.switches} switches, model {switcher.active} in use at the end")
    last_time = steps * h_nominal
    if failure is not None and records["time"][-1] != last_time:
        record(last_time, x, inputs, observation)

    def stack(name: str) -> Optional[np.ndarray]:
        values = records[name]
        return np.array(values, dtype=float) if values else None

    return cast(
        "RunData",
        {
            "time": np.array(records["time"]),
            "x_p": stack("x_p"),
            "x_m": stack("x_m"),
            "theta_hat": stack("theta_hat"),
            "theta_p": stack("theta_p"),
            "u": np.array(records["u"]),
            "alpha": stack("alpha"),
            "theta_models": stack("theta_models"),
            "k": stack("k"),
            "e_matrix_min_singular": stack("e_matrix_min_singular"),
            "active_model": None if switcher is None else np.array(records["active_model"], dtype=np.int64),
            "metrics": metrics.finish(failure is None),
            "stats": {
                "steps": steps,
                "rhs_evaluations": steps * (4 if rk4 else 1),
                "wall_time": _time.perf_counter() - started,
            },
            "success": failure is None,
            "message": message,
            "failure": failure,
            "log": log,
            "excitation_gram": None if gram is None else gram.integral,
            "switches": None if switcher is None else switcher.switches,
        },
    )
