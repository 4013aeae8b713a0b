"""The NumPy reference implementation of output-feedback adaptation: the executable
specification of :class:`mmac.OutputSecondLevel` and :class:`mmac.OutputIndirectMRAC`.

It follows the last section of ``docs/output-feedback.md`` ("Implementation: what the engine
and mmac.reference compute") equation for equation, with the time stepping, the metrics and
the returned dict of :mod:`mmac.reference`. Written to be read, not to be fast.

Conventions. Internally every polynomial is a coefficient vector **lowest power first**
(index j is the coefficient of s^j), as :mod:`numpy.polynomial.polynomial` has them; the
public classes take and the results return highest power first. ``R_p = s^n + a_{n-1}s^(n-1)
+ ... + a_0``, ``k_p Z_p = b_m s^m + ... + b_0``, ``Lambda = s^n + lambda_{n-1}s^(n-1) + ... +
lambda_0``.

The equations (one function or method each):

* a monic polynomial's companion chain ``dz_j/dt = z_{j+1}``, ``dz_{d-1}/dt = -c^T z + w``, so
  that ``z_j = s^j / c(s) w``: the plant (R_p, driven by ``u + d_u``, ``y = sum_{j<=m} b_j
  x_j``), the reference model (R_m, driven by r, ``y_m = k_m sum_j z_{m,j} x_{m,j}``), the
  identification filters (Lambda, driven by u and y: ``omega = [w_u; w_y]``) and the
  controller's filters (``Lambda_c = Lambda_0 Z_m``, driven by u and y) (:func:`chain_rate`);
* ``y = theta*^T omega``, ``theta* = [b_0..b_{n-1}; lambda_0 - a_0..lambda_{n-1} - a_{n-1}]``
  (:func:`parameter_vector`, inverted by :func:`transfer_function_of`);
* models ``y_hat_i = theta_i^T omega``, ``e_i = y_hat_i - y``; adaptive
  ``dtheta_i/dt = -gamma e_i omega / m^2``, ``m^2 = 1 + omega^T omega``, fixed ones constant;
  the gain projection keeps ``s theta_i[m] >= k_min`` (``s = sign k_p(0)``) for the models
  that adapt (gamma > 0), and the controller uses ``k_hat = s max(s b_hat_m, k_min)``;
* weights ``e_tilde_i = e_i - e_N``; differential ``d(alpha_bar)/dt = -alpha_gain e_tilde
  (e_tilde^T alpha_bar + e_N) / m^2``; forgetting ``dM/dt = -sigma M + e_tilde e_tilde^T / m^2``,
  ``dv/dt = -sigma v + e_tilde e_N / m^2``, ``d(alpha_bar)/dt = -alpha_gain (M alpha_bar + v)``;
  algebraic: the same memory, alpha_bar held, and ``M alpha_bar = -v`` solved after the step at
  each instant (least squares, refused when M's smallest singular value is below the guard);
* measurement noise: ``y_tilde = y + nu`` (nu drawn at the start of each step, the core's
  generator, :class:`mmac.model.noise.NoiseStream`) is what the filters, the errors, the alpha
  laws and the controller see; the record and the metrics use the true y;
* certainty equivalence: from ``theta_hat = sum_i alpha_i theta_i`` the matching equations
  (:func:`matching_parameters`) and ``u = theta_1^T v_u + theta_2^T v_y + theta_3 y + c_0 r``;
  ``u = r`` without control.

State layout: ``[x_p (n) | x_m (p_m) | w_u (n) | w_y (n) | v_u (n-1) | v_y (n-1) | theta_1 ..
theta_N (N 2n) | alpha_bar (N-1) | M (packed upper triangle), v]``, the parts that do not exist
having length 0.

Time stepping: step k goes from ``t_k = k dt`` to ``t_{k+1} = (k+1) dt`` with ``h = t_{k+1} -
t_k``; RK4 evaluates the signals at ``t_k``, ``t_k + h/2`` (twice) and ``t_{k+1}``. The signals
(the plant's coefficients, r and d_u) are sampled once, vectorised, at all those times.
"""

from __future__ import annotations

import time as _time
from typing import Any, Dict, List, NamedTuple, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt
from numpy.polynomial import polynomial as poly

from .model.controllers import Algebraic, Forgetting
from .model.noise import NoiseStream
from .model.transfer import OutputSecondLevel, default_filter
from .reference import _AlgebraicSchedule, _Metrics

__all__ = [
    "simulate",
    "parameter_vector",
    "transfer_function_of",
    "matching_parameters",
    "chain_rate",
]

#: A float vector or matrix.
Array = npt.NDArray[np.float64]


# --------------------------------------------------------------------------- polynomials


def _lowest_first(highest_first: npt.ArrayLike) -> Array:
    """The coefficients reversed: highest power first -> lowest power first, as floats."""
    return np.asarray(highest_first, dtype=float)[::-1].copy()


def _fit(coefficients: npt.ArrayLike, length: int) -> Array:
    """A lowest-first coefficient vector cut or zero-padded to ``length`` entries (the
    :mod:`numpy.polynomial` routines drop trailing zero coefficients)."""
    c = np.asarray(coefficients, dtype=float)[:length]
    return np.concatenate([c, np.zeros(length - c.size)])


def parameter_vector(
    numerator: npt.ArrayLike, denominator: npt.ArrayLike, filter: Optional[Sequence[float]] = None
) -> Array:
    """``theta = [b_0 .. b_{n-1}; lambda_0 - a_0 .. lambda_{n-1} - a_{n-1}]``, shape (2n,): the
    parameters for which ``y = theta^T omega`` when ``y = (numerator / denominator) u``.

    ``numerator`` (m + 1,) and ``denominator`` (n + 1,, monic) are highest power first;
    ``b_j = 0`` for ``j > m``. ``filter`` is Lambda (n + 1,), highest first, ``(s + 2)^n`` if
    None."""
    b = _lowest_first(numerator)
    a = _lowest_first(denominator)
    n = a.size - 1
    if a[n] != 1.0:
        raise ValueError(f"the denominator must be monic, got leading coefficient {a[n]}")
    lam = _lowest_first(default_filter(n) if filter is None else filter)
    return np.concatenate([_fit(b, n), lam[:n] - a[:n]])


def transfer_function_of(theta: npt.ArrayLike, m: int, filter: npt.ArrayLike) -> Tuple[Array, Array]:
    """The transfer function of ``theta`` (2n,): numerator ``b_m .. b_0`` (m + 1,) and
    denominator ``1, a_{n-1} .. a_0`` (n + 1,), highest power first, with ``b = theta[:n]``,
    ``a_j = lambda_j - theta[n + j]``; ``filter`` is Lambda, highest first. The entries of b
    above degree m are left out."""
    theta = np.asarray(theta, dtype=float)
    n = theta.size // 2
    lam = _lowest_first(filter)
    a = lam[:n] - theta[n:]
    return theta[m::-1].copy(), np.concatenate([[1.0], a[::-1]])


def chain_rate(c: Array, z: Array, w: float) -> Array:
    """The companion chain of the monic ``c`` (lowest first, (d + 1,)) driven by w:
    ``dz_j/dt = z_{j+1}`` (j < d - 1), ``dz_{d-1}/dt = -sum_j c_j z_j + w``, shape (d,), so that
    ``z_j = s^j / c(s) w``. An empty z (d = 0) has an empty rate."""
    d = z.size
    rate = np.empty(d)
    if d:
        rate[:-1] = z[1:]
        rate[-1] = -float(c[:d] @ z) + w
    return rate


class _Design(NamedTuple):
    """The fixed polynomials of the controller, lowest first: Lambda_0 (n - 1 - q_m + 1,),
    R_m (p_m + 1,), ``k_m``, Z_m monic (q_m + 1,), ``Lambda_c = Lambda_0 Z_m`` (n,) and
    ``Lambda_0 R_m``."""

    lambda_0: Array
    r_m: Array
    k_m: float
    z_m: Array
    lambda_c: Array
    lambda_0_r_m: Array


def _design(
    n: int,
    reference_numerator: npt.ArrayLike,
    reference_denominator: npt.ArrayLike,
    control_filter: Optional[Sequence[float]],
) -> _Design:
    """The controller's fixed polynomials for a plant of order n and the reference model
    ``k_m Z_m / R_m`` (highest first); ``control_filter`` is Lambda_0, highest first,
    ``(s + 2)^(n - 1 - q_m)`` if None."""
    numerator = _lowest_first(reference_numerator)
    q_m = numerator.size - 1
    k_m = float(numerator[q_m])
    z_m = numerator / k_m
    lambda_0 = _lowest_first(default_filter(n - 1 - q_m) if control_filter is None else control_filter)
    if lambda_0.size - 1 != n - 1 - q_m:
        raise ValueError(f"Lambda_0 must have degree n - 1 - q_m = {n - 1 - q_m}, got {lambda_0.size - 1}")
    r_m = _lowest_first(reference_denominator)
    lambda_c = _fit(poly.polymul(lambda_0, z_m), n)
    lambda_0_r_m = np.asarray(poly.polymul(lambda_0, r_m), dtype=float)
    return _Design(lambda_0, r_m, k_m, z_m, lambda_c, lambda_0_r_m)


def _matching(b: Array, r_hat: Array, k_hat: float, design: _Design) -> Tuple[Array, Array, float, float]:
    """The matching equations from the estimate's numerator coefficients b (m + 1,, lowest
    first), ``R_hat`` (n + 1,, monic, lowest first) and the (projected) gain k_hat:

    ``Z_hat = [b_0 .. b_{m-1}] / k_hat`` with leading coefficient 1 (monic: the estimate's
    ``b_m`` replaced by k_hat, which differs from it only while the projection is active);
    ``Q, rem = divmod(Lambda_0 R_m, R_hat)``;
    ``theta_1 = Lambda_c - Z_hat Q`` (entries 0 .. n - 2);
    ``P = (Q R_hat - Lambda_0 R_m) / k_hat`` (entries 0 .. n - 1), ``theta_3 = P_{n-1}``,
    ``theta_2 = P[0..n-1] - theta_3 Lambda_c[0..n-1]``; ``c_0 = k_m / k_hat``.

    Returns (theta_1 (n - 1,), theta_2 (n - 1,), theta_3, c_0), theta_1 and theta_2 lowest
    first (the weights of ``v_j = s^j / Lambda_c``)."""
    n = r_hat.size - 1
    z_hat = np.concatenate([b[:-1] / k_hat, [1.0]])
    q, rem = poly.polydiv(design.lambda_0_r_m, r_hat)
    theta_1 = design.lambda_c[: n - 1] - _fit(poly.polymul(z_hat, q), n - 1)
    # Q R_hat - Lambda_0 R_m = -rem, of degree <= n - 1.
    p = -_fit(rem, n) / k_hat
    theta_3 = float(p[n - 1])
    theta_2 = p[: n - 1] - theta_3 * design.lambda_c[: n - 1]
    return theta_1, theta_2, theta_3, design.k_m / k_hat


def matching_parameters(
    numerator: npt.ArrayLike,
    denominator: npt.ArrayLike,
    reference_numerator: npt.ArrayLike,
    reference_denominator: npt.ArrayLike,
    control_filter: Optional[Sequence[float]] = None,
) -> Tuple[Array, Array, float, float]:
    """The controller ``u = theta_1^T v_u + theta_2^T v_y + theta_3 y + c_0 r`` (``v_j = s^j /
    Lambda_c``, ``Lambda_c = Lambda_0 Z_m``) that makes ``numerator / denominator`` follow the
    reference model ``reference_numerator / reference_denominator`` (all highest first, the
    plant's denominator monic; ``control_filter`` is Lambda_0, ``(s + 2)^(n - 1 - q_m)`` if
    None). Returns (theta_1 (n - 1,), theta_2 (n - 1,), theta_3, c_0), theta_1 and theta_2
    lowest power first. The same function the simulation applies to its estimate."""
    b = _lowest_first(numerator)
    r = _lowest_first(denominator)
    design = _design(r.size - 1, reference_numerator, reference_denominator, control_filter)
    return _matching(b, r, float(b[-1]), design)


# --------------------------------------------------------------------------- state layout


class _Layout:
    """Named slices of the flat state: ``[x_p (n) | x_m (p_m) | w_u (n) | w_y (n) | v_u (n-1) |
    v_y (n-1) | theta_1..theta_N (N 2n) | alpha_bar (N-1) | M (packed), v]``."""

    def __init__(self, n: int, p_m: int, control: bool, n_models: int, memory: bool) -> None:
        self.n, self.n_models = n, n_models
        lengths = [
            ("x_p", n),
            ("x_m", p_m if control else 0),
            ("filter_u", n),
            ("filter_y", n),
            ("control_filter_u", n - 1 if control else 0),
            ("control_filter_y", n - 1 if control else 0),
            ("theta_models", n_models * 2 * n),
            ("alpha", n_models - 1),
        ]
        unknowns = n_models - 1 if memory else 0
        lengths += [("forgetting_M", unknowns * (unknowns + 1) // 2), ("forgetting_v", unknowns)]
        self.parts: Dict[str, slice] = {}
        start = 0
        for name, length in lengths:
            self.parts[name] = slice(start, start + length)
            start += length
        self.dim = start
        self.x_p, self.x_m = self.parts["x_p"], self.parts["x_m"]
        self.w_u, self.w_y = self.parts["filter_u"], self.parts["filter_y"]
        self.v_u, self.v_y = self.parts["control_filter_u"], self.parts["control_filter_y"]
        self.theta_models, self.alpha_bar = self.parts["theta_models"], self.parts["alpha"]
        self.memory_m, self.memory_v = self.parts["forgetting_M"], self.parts["forgetting_v"]
        self.unknowns = unknowns

    def describe(self, index: int) -> str:
        """The name of state component ``index``: ``x_p[j]``, ``theta_models[i][j]``,
        ``forgetting_M[i][k]``, ..."""
        for name, part in self.parts.items():
            if part.start <= index < part.stop:
                j = index - part.start
                if name == "theta_models":
                    return f"theta_models[{j // (2 * self.n)}][{j % (2 * self.n)}]"
                if name == "forgetting_M":
                    rows, columns = np.triu_indices(self.unknowns)
                    return f"forgetting_M[{rows[j]}][{columns[j]}]"
                return f"{name}[{j}]"
        raise IndexError(index)


# --------------------------------------------------------------------------- signals


class _Inputs(NamedTuple):
    """The signals at one stage time: k_p Z_p (m + 1,) and R_p (n + 1,), lowest first, r and
    d_u."""

    numerator: Array
    denominator: Array
    r: float
    d_u: float


class _Signals:
    """The plant's coefficients, r and d_u sampled (``signal(times)``) at ``t_k = k dt``
    (k = 0 .. n_steps) and at the midpoints ``t_k + h/2``, ``h = t_{k+1} - t_k``."""

    def __init__(self, scenario: Any, n_steps: int) -> None:
        plant = scenario.plant
        steps = np.arange(n_steps + 1) * scenario.dt
        midpoints = steps[:-1] + 0.5 * (steps[1:] - steps[:-1])
        signals = [*plant.numerator, *plant.denominator, scenario.reference_input]
        if plant.input_disturbance is not None:
            signals.append(plant.input_disturbance)
        self.m_1 = len(plant.numerator)
        self.n_1 = len(plant.denominator)
        self.at_steps = self._sample(signals, steps)
        self.at_midpoints = self._sample(signals, midpoints)

    @staticmethod
    def _sample(signals: List[Any], times: Array) -> Array:
        """Each signal at the times, shape (n_signals, times.size)."""
        return np.array([np.asarray(signal(times), dtype=float).reshape(times.shape) for signal in signals])

    def _inputs(self, column: Array) -> _Inputs:
        """The column [k_p Z_p, R_p (highest first), r, d_u (if any)] as lowest-first inputs."""
        m_1, n_1 = self.m_1, self.n_1
        d_u = float(column[m_1 + n_1 + 1]) if column.size > m_1 + n_1 + 1 else 0.0
        numerator = column[:m_1][::-1].copy()
        denominator = column[m_1 : m_1 + n_1][::-1].copy()
        return _Inputs(numerator, denominator, float(column[m_1 + n_1]), d_u)

    def at_step(self, k: int) -> _Inputs:
        """The signals at ``t_k``."""
        return self._inputs(self.at_steps[:, k])

    def at_midpoint(self, k: int) -> _Inputs:
        """The signals at ``t_k + h/2``."""
        return self._inputs(self.at_midpoints[:, k])


# --------------------------------------------------------------------------- closed loop


class _Observation(NamedTuple):
    """What the loop computes from (inputs, x) at one instant."""

    y: float
    y_measured: float  # y + nu with measurement noise, else y: what the filters and laws see
    omega: Array  # [w_u; w_y] (2n,)
    thetas: Array  # theta_i (N, 2n)
    predictions: Array  # y_hat_i = theta_i^T omega (N,)
    alpha: Array  # (N,)
    theta_hat: Array  # sum_i alpha_i theta_i (2n,)
    u: float  # the commanded input (without d_u)
    y_m: float  # nan without control


class _ClosedLoop:
    """The plant, the filters, the bank, the weights and the controller of one scenario."""

    def __init__(self, scenario: Any, signals: _Signals) -> None:
        plant, controller = scenario.plant, scenario.controller
        self.n, self.m = n, m = plant.n, plant.m
        # nu of the current step (measurement noise on y), drawn by the loop.
        self.noisy = getattr(scenario, "measurement_noise", None) is not None
        self.noise = 0.0
        self.control = bool(controller.control)
        models = [
            (np.asarray(num, dtype=float), np.asarray(den, dtype=float)) for num, den in controller.models
        ]
        self.n_models = len(models)
        self.filter = tuple(default_filter(n) if controller.filter is None else controller.filter)
        self.lam = _lowest_first(self.filter)
        self.theta0 = np.array([parameter_vector(num, den, self.filter) for num, den in models])
        self.adaptive = np.array(controller.adaptive_mask, dtype=bool)
        self.gamma = float(controller.gamma)
        modification = controller.modification
        self.leakage = 0.0 if modification is None else float(modification.sigma)
        second_level = isinstance(controller, OutputSecondLevel)
        estimator = controller.estimator if second_level else None
        # The algebraic estimator integrates the forgetting law's memory M, v and solves
        # M alpha_bar = -v at its instants; its law holds alpha_bar in between (gain 0).
        self.algebraic = estimator if isinstance(estimator, Algebraic) else None
        self.alpha_gain = float(controller.alpha_gain) if second_level and self.algebraic is None else 0.0
        self.sigma = estimator.sigma if isinstance(estimator, (Forgetting, Algebraic)) else None
        self.alpha0 = np.full(self.n_models, 1.0 / self.n_models)
        if second_level and controller.alpha0 is not None:
            self.alpha0 = np.asarray(controller.alpha0, dtype=float)
        # The gain projection: s = sign k_p(0), k_min from the options or the models.
        self.sign = 1.0 if signals.at_step(0).numerator[m] > 0.0 else -1.0
        k_min = controller.min_gain
        self.k_min = float(0.1 * min(abs(num[0]) for num, _ in models) if k_min is None else k_min)
        self.design: Optional[_Design] = None
        p_m = 0
        if self.control:
            reference = scenario.reference
            self.design = _design(n, reference.numerator, reference.denominator, controller.control_filter)
            p_m = self.design.r_m.size - 1
        self.layout = _Layout(n, p_m, self.control, self.n_models, self.sigma is not None)
        # Constant per run: the models' gains, and where M's packed entries sit.
        self.gains = np.where(self.adaptive, self.gamma, 0.0)
        self.triangle = np.triu_indices(self.n_models - 1)

    def initial_state(self, x0: Array) -> Array:
        """x_p(0) = x0, theta_i(0) from the models, alpha_bar(0) = alpha0[:-1], the rest zero."""
        L = self.layout
        x = np.zeros(L.dim)
        x[L.x_p] = x0
        x[L.theta_models] = self.theta0.ravel()
        x[L.alpha_bar] = self.alpha0[:-1]
        return x

    def clamp(self, x: Array) -> None:
        """The gain projection after a step: an adaptive model's (gamma > 0) ``s theta_i[m] <
        k_min`` is set to ``theta_i[m] = s k_min`` (in place)."""
        thetas = x[self.layout.theta_models].reshape(self.n_models, 2 * self.n)
        below = (self.gains > 0.0) & (self.sign * thetas[:, self.m] < self.k_min)
        thetas[below, self.m] = self.sign * self.k_min
        x[self.layout.theta_models] = thetas.ravel()

    def alpha(self, x: Array) -> Array:
        """All N weights, ``alpha_N = 1 - sum(alpha_bar)``; [1] for one model."""
        alpha_bar = x[self.layout.alpha_bar]
        return np.concatenate([alpha_bar, [1.0 - alpha_bar.sum()]])

    def identified(self, theta_hat: Array) -> Tuple[Array, Array]:
        """The transfer function of theta_hat, highest first: (m + 1,), (n + 1,)."""
        return transfer_function_of(theta_hat, self.m, self.filter)

    def control_input(self, theta_hat: Array, x: Array, y: float, r: float) -> float:
        """``u = theta_1^T v_u + theta_2^T v_y + theta_3 y + c_0 r`` from the matching equations
        of theta_hat, with ``k_hat = s max(s b_hat_m, k_min)``; ``u = r`` without control."""
        if self.design is None:
            return r
        n, m, L = self.n, self.m, self.layout
        b_hat = theta_hat[: m + 1]
        r_hat = np.concatenate([self.lam[:n] - theta_hat[n:], [1.0]])
        k_hat = self.sign * max(self.sign * float(b_hat[m]), self.k_min)
        theta_1, theta_2, theta_3, c_0 = _matching(b_hat, r_hat, k_hat, self.design)
        return float(theta_1 @ x[L.v_u] + theta_2 @ x[L.v_y] + theta_3 * y + c_0 * r)

    def observe(self, inputs: _Inputs, x: Array) -> _Observation:
        """y, omega, the models, the weights, theta_hat, u and y_m at state x."""
        L, m = self.layout, self.m
        y = float(inputs.numerator @ x[L.x_p][: m + 1])
        y_measured = y + self.noise if self.noisy else y
        omega = np.concatenate([x[L.w_u], x[L.w_y]])
        thetas = x[L.theta_models].reshape(self.n_models, 2 * self.n)
        alpha = self.alpha(x)
        theta_hat = alpha @ thetas
        u = self.control_input(theta_hat, x, y_measured, inputs.r)
        y_m = float("nan")
        if self.design is not None:
            q_m = self.design.z_m.size - 1
            y_m = self.design.k_m * float(self.design.z_m @ x[L.x_m][: q_m + 1])
        return _Observation(y, y_measured, omega, thetas, thetas @ omega, alpha, theta_hat, u, y_m)

    def model_rates(self, observation: _Observation, m_squared: float) -> Array:
        """``dtheta_i/dt = -gamma (e_i omega / m^2 + sigma (theta_i - theta_i(0)))`` for adaptive
        models (sigma of the sigma-modification, 0 without), 0 for fixed ones, (N, 2n);
        the rate of ``theta_i[m]`` is zeroed while ``s theta_i[m] <= k_min`` and it points
        outwards (``s rate < 0``), and the numerator's known zeros ``theta_i[m+1:n]`` stay."""
        thetas, omega = observation.thetas, observation.omega
        if not np.any(self.gains > 0.0):
            return np.zeros_like(thetas)
        errors = observation.predictions - observation.y_measured
        rates: Array = -(self.gains * errors / m_squared)[:, None] * omega[None, :]
        if self.leakage > 0.0:
            # sigma-modification: -gamma sigma (theta_i - theta_i(0)).
            rates = rates - (self.gains * self.leakage)[:, None] * (thetas - self.theta0)
        outwards = (
            (self.gains > 0.0)
            & (self.sign * thetas[:, self.m] <= self.k_min)
            & (self.sign * rates[:, self.m] < 0.0)
        )
        rates[outwards, self.m] = 0.0
        # b_j for m < j < n are known zeros of the numerator: they do not adapt.
        rates[:, self.m + 1 : self.n] = 0.0
        return rates

    def weight_rates(
        self, observation: _Observation, x: Array, m_squared: float
    ) -> Tuple[Array, Array, Array]:
        """d(alpha_bar)/dt (N - 1,) and, with forgetting, dM/dt (packed) and dv/dt (N - 1,), from
        ``e_tilde_i = y_hat_i - y_hat_N`` and ``e_N = y_hat_N - y``:
        differential ``-alpha_gain e_tilde (e_tilde^T alpha_bar + e_N) / m^2``; forgetting
        ``-alpha_gain (M alpha_bar + v)``, ``dM/dt = -sigma M + e_tilde e_tilde^T / m^2``,
        ``dv/dt = -sigma v + e_tilde e_N / m^2``."""
        L = self.layout
        predictions = observation.predictions
        e_tilde = predictions[:-1] - predictions[-1]
        e_n = float(predictions[-1] - observation.y_measured)
        alpha_bar = x[L.alpha_bar]
        if self.sigma is None:
            combined = float(e_tilde @ alpha_bar) + e_n  # sum_i alpha_i e_i
            return -self.alpha_gain * e_tilde * combined / m_squared, np.zeros(0), np.zeros(0)
        rows, columns = self.triangle
        memory, v = self.memory(x)
        dalpha_bar = -self.alpha_gain * (memory @ alpha_bar + v)
        dm = -self.sigma * x[L.memory_m] + np.outer(e_tilde, e_tilde)[rows, columns] / m_squared
        dv = -self.sigma * v + e_tilde * e_n / m_squared
        return dalpha_bar, dm, dv

    def memory(self, x: Array) -> Tuple[Array, Array]:
        """M ((N - 1, N - 1), symmetric, from its packed upper triangle) and v (N - 1,)."""
        L = self.layout
        rows, columns = self.triangle
        memory = np.zeros((self.n_models - 1, self.n_models - 1))
        memory[rows, columns] = x[L.memory_m]
        memory[columns, rows] = x[L.memory_m]
        return memory, x[L.memory_v]

    def derivative(self, inputs: _Inputs, x: Array) -> Array:
        """dx/dt of the whole state at one stage."""
        L = self.layout
        observation = self.observe(inputs, x)
        # The filters, the models' errors and the controller see the measured output.
        y, u = observation.y_measured, observation.u
        dx = np.zeros_like(x)
        dx[L.x_p] = chain_rate(inputs.denominator, x[L.x_p], u + inputs.d_u)
        dx[L.w_u] = chain_rate(self.lam, x[L.w_u], u)
        dx[L.w_y] = chain_rate(self.lam, x[L.w_y], y)
        if self.design is not None:
            dx[L.x_m] = chain_rate(self.design.r_m, x[L.x_m], inputs.r)
            dx[L.v_u] = chain_rate(self.design.lambda_c, x[L.v_u], u)
            dx[L.v_y] = chain_rate(self.design.lambda_c, x[L.v_y], y)
        m_squared = 1.0 + float(observation.omega @ observation.omega)
        dx[L.theta_models] = self.model_rates(observation, m_squared).ravel()
        if self.n_models > 1:
            dx[L.alpha_bar], dx[L.memory_m], dx[L.memory_v] = self.weight_rates(observation, x, m_squared)
        return dx


# --------------------------------------------------------------------------- the loop


def _solve_algebraically(
    schedule: _AlgebraicSchedule, system: _ClosedLoop, t: float, h: float, x: Array, log: List[str]
) -> None:
    """The algebraic estimator at step time ``t``, if due: ``M alpha_bar = -v`` from the memory
    in ``x``, by the state-feedback schedule's guarded least squares (the regressor named M)."""
    due = schedule.due(t, h)
    if due is None:
        return
    memory, v = system.memory(x)
    alpha_bar = schedule.solve(memory, -v, "M", t, due, log)
    if alpha_bar is not None:
        x[system.layout.alpha_bar] = alpha_bar


def _divergence(layout: _Layout, x: Array, t: float, bound: float) -> Optional[Tuple[str, Dict[str, Any]]]:
    """The failure message and record for the first component of x that is not finite or beyond
    ±bound, or None."""
    bad = np.flatnonzero(~(np.abs(x) <= bound))
    if not bad.size:
        return None
    index = int(bad[0])
    value = float(x[index])
    part = layout.describe(index)
    reason = f"|value| exceeds the divergence bound {bound:e}" if np.isfinite(value) else "non-finite value"
    message = f"simulation diverged at t = {t}: {part} = {value} ({reason})"
    return message, {"time": t, "part": part, "value": value}


def simulate(scenario: Any) -> Dict[str, Any]:
    """Runs an output-feedback ``scenario`` (attributes ``plant`` (TransferFunctionPlant),
    ``reference`` (OutputReferenceModel or None without control), ``controller``
    (OutputSecondLevel or OutputIndirectMRAC), ``reference_input``, ``t_final``, ``dt``,
    ``record_every``, ``method`` ("rk4" or "euler"), ``parameter_tolerance``,
    ``tracking_tolerance``, ``divergence_bound``, optionally ``measurement_noise``) and returns
    the result dict: the records (K recorded times; see docs/output-feedback.md), "metrics",
    "stats", "success", "message", "failure" and "log"."""
    n_steps: int = round(float(scenario.t_final) / float(scenario.dt))
    signals = _Signals(scenario, n_steps)
    system = _ClosedLoop(scenario, signals)
    L = system.layout
    rk4 = scenario.method == "rk4"
    names = (
        "time x_p y u y_m output_error prediction_error alpha theta_hat theta_models identified_numerator "
        "identified_denominator plant_numerator plant_denominator"
    ).split()
    records: Dict[str, List[Any]] = {name: [] for name in names}
    metrics = _Metrics(scenario.parameter_tolerance, scenario.tracking_tolerance)

    def record(t: float, x: Array, inputs: _Inputs, observation: _Observation) -> None:
        numerator, denominator = system.identified(observation.theta_hat)
        values = {
            "time": t,
            "x_p": x[L.x_p].copy(),
            "y": observation.y,
            "u": observation.u,
            "y_m": observation.y_m,
            "output_error": observation.y - observation.y_m,
            "prediction_error": float(observation.theta_hat @ observation.omega) - observation.y,
            "alpha": observation.alpha,
            "theta_hat": observation.theta_hat,
            "theta_models": observation.thetas.copy(),
            "identified_numerator": numerator,
            "identified_denominator": denominator,
            "plant_numerator": inputs.numerator[::-1].copy(),
            "plant_denominator": inputs.denominator[::-1].copy(),
        }
        for name, value in values.items():
            records[name].append(value)

    def measure(t: float, inputs: _Inputs, observation: _Observation) -> None:
        """The metrics: tracking ``y - y_m`` (prediction error without control), parameters
        ``c_hat - c_p``, ``c = [numerator; denominator[1:]]``."""
        if system.control:
            tracking = observation.y - observation.y_m
        else:
            tracking = float(observation.theta_hat @ observation.omega) - observation.y
        numerator, denominator = system.identified(observation.theta_hat)
        c_hat = np.concatenate([numerator, denominator[1:]])
        c_p = np.concatenate([inputs.numerator[::-1], inputs.denominator[-2::-1]])
        metrics.update(t, tracking**2, float(np.sum((c_hat - c_p) ** 2)), float(np.sum(c_p**2)))

    started = _time.perf_counter()
    x = system.initial_state(scenario.plant.initial_state)
    system.clamp(x)
    # nu_k is drawn at the start of step k and held over its stages, as for state feedback.
    noise = getattr(scenario, "measurement_noise", None)
    stream = None if noise is None else NoiseStream(noise.std_for(1), noise.seed)
    if stream is not None:
        system.noise = float(stream.sample()[0])
    log: List[str] = []
    schedule = None if system.algebraic is None else _AlgebraicSchedule(system.algebraic)
    if schedule is not None:
        _solve_algebraically(schedule, system, 0.0, scenario.dt, x, log)
    inputs = signals.at_step(0)
    observation = system.observe(inputs, x)
    measure(0.0, inputs, observation)
    record(0.0, x, inputs, observation)
    failure: Optional[Dict[str, Any]] = None
    message = "completed"
    steps = 0
    dt = scenario.dt
    for k in range(n_steps):
        t, t_next = k * dt, (k + 1) * dt
        h = t_next - t
        if stream is not None and k > 0:
            system.noise = float(stream.sample()[0])
        inputs_next = signals.at_step(k + 1)
        if rk4:
            inputs_mid = signals.at_midpoint(k)
            k1 = system.derivative(inputs, x)
            k2 = system.derivative(inputs_mid, x + 0.5 * h * k1)
            k3 = system.derivative(inputs_mid, x + 0.5 * h * k2)
            k4 = system.derivative(inputs_next, x + h * k3)
            x_next = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        else:
            x_next = x + h * system.derivative(inputs, x)
        diverged = _divergence(L, x_next, t_next, scenario.divergence_bound)
        if diverged is not None:
            message, failure = diverged
            break
        x, inputs, steps = x_next, inputs_next, k + 1
        system.clamp(x)
        if schedule is not None:
            _solve_algebraically(schedule, system, t_next, h, x, log)
        observation = system.observe(inputs, x)
        measure(t_next, inputs, observation)
        if steps % scenario.record_every == 0 or steps == n_steps:
            record(t_next, x, inputs, observation)
    last_time = steps * dt
    if failure is not None and records["time"][-1] != last_time:
        record(last_time, x, inputs, observation)

    def stack(name: str) -> Array:
        return np.array(records[name], dtype=float)

    result: Dict[str, Any] = {name: stack(name) for name in names}
    summary = None if schedule is None else schedule.summary("M")
    if not system.control:
        result["y_m"] = result["output_error"] = None
    result.update(
        {
            "metrics": metrics.finish(failure is None),
            "stats": {
                "steps": steps,
                "rhs_evaluations": steps * (4 if rk4 else 1),
                "wall_time": _time.perf_counter() - started,
            },
            "success": failure is None,
            "message": message,
            "failure": failure,
            "log": log + ([summary] if summary else []),
        }
    )
    return result
