"""Figure 1's conditioning: what the paper's E^-1 and its drifting alpha say about its set-up.

The paper prints E^-1(t) of its algebraic estimation with entries from 72 to 5553 in magnitude,
and estimates of alpha_1 that drift from 0.3471 to 0.3492 between the instants. It gives
neither its models nor its input. Two facts make both numbers informative:

* **E is linear in the models.** Before control starts (u = r) the plant runs open loop, and
  with x_i(0) = x_p(0) each identification error is e_i(t) = Phi(t) (theta_i - theta_p), where
  ``dPhi/dt = A_m Phi + b x_p^T``, Phi(0) = 0, does not depend on the models. So
  E(t) = Phi(t) D with D = [theta_1 - theta_N, ..., theta_{N-1} - theta_N]: the input and x_p(0)
  set Phi, the placement sets D. Scaling D by c scales E^-1 by 1/c; the *ratio* of E^-1's
  largest to smallest entry depends on D's shape only. :func:`conditioning_search` samples
  shapes (with theta_p at the paper's weights alpha, so every hull holds it) and keeps those
  whose ratio matches the paper's 5553 / 72, then scales them to its largest entry.
* **A shared integrator cannot make alpha drift.** Runge-Kutta and Euler steps are linear in
  the models' parameters, and sum_i alpha*_i x_i obeys the plant's own equation with the same
  stage inputs, so E alpha-bar* = -e_N holds after every step to rounding: the estimate is exact
  whatever the step (:func:`integration_drift` shows it). A drift needs e_N and E to disagree:
  :func:`conditioning_search` measures the drift that e_N sampled one step (1 ms) after E gives,
  -h E^-1 de_N/dt, which is independent of the placement's scale.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..model.controllers import Algebraic, SecondLevel
from ..model.linalg import companion
from ..model.scenario import Plant, ReferenceModel, Scenario
from ..model.signals import Signal
from ..placement import barycentric
from ..simulation import simulate
from .design import ALGEBRAIC_MODELS, ALGEBRAIC_THETA_M, ALGEBRAIC_THETA_P
from .example1 import example1_reference_input

__all__ = [
    "PAPER_ALPHA1",
    "PAPER_E_INVERSE",
    "conditioning_search",
    "integration_drift",
    "regressor_map",
]

#: The smallest and the largest magnitude of the entries of the paper's E^-1(t).
PAPER_E_INVERSE: Tuple[float, float] = (72.0, 5553.0)
#: The paper's estimates of alpha_1, at the first and at the last instant.
PAPER_ALPHA1: Tuple[float, float] = (0.3471, 0.3492)
#: Figure 1's instants and initial state.
_INSTANTS: Tuple[float, ...] = (0.5, 1.0, 1.5)
_X0: Tuple[float, float] = (1.0, 0.0)


def regressor_map(
    instants: Sequence[float] = _INSTANTS,
    x0: Sequence[float] = _X0,
    reference_input: Optional[Signal] = None,
    dt: float = 1e-3,
) -> Tuple[np.ndarray, np.ndarray]:
    """Phi(t) and x_p(t) of Figure 1's open-loop phase (u = r) at ``instants``, by RK4 with
    step ``dt`` (the instants on the grid).

    Returns
    -------
    phi : ndarray, shape (T, n, n)
        ``e_i(t) = phi[k] @ (theta_i - theta_p)`` at ``t = instants[k]``.
    x_p : ndarray, shape (T, n)
    """
    r = reference_input if reference_input is not None else example1_reference_input()
    a_p, a_m = companion(ALGEBRAIC_THETA_P), companion(ALGEBRAIC_THETA_M)
    n = a_p.shape[0]
    b = np.zeros(n)
    b[-1] = 1.0

    def rate(t: float, x: np.ndarray, phi: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        return a_p @ x + b * float(r(t)), a_m @ phi + np.outer(b, x)

    steps = {round(t / dt): k for k, t in enumerate(instants)}
    phis, states = np.zeros((len(instants), n, n)), np.zeros((len(instants), n))
    x, phi = np.asarray(x0, dtype=float), np.zeros((n, n))
    for step in range(max(steps) + 1):
        if step in steps:
            phis[steps[step]], states[steps[step]] = phi, x
        t = step * dt
        k1 = rate(t, x, phi)
        k2 = rate(t + dt / 2, x + dt / 2 * k1[0], phi + dt / 2 * k1[1])
        k3 = rate(t + dt / 2, x + dt / 2 * k2[0], phi + dt / 2 * k2[1])
        k4 = rate(t + dt, x + dt * k3[0], phi + dt * k3[1])
        x = x + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        phi = phi + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return phis, states


def _placement(shape: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The models (shape (N, n)) with differences ``shape`` (n, N - 1) whose hull holds theta_p
    at the weights ``alpha``: theta_N = theta_p - shape @ alpha-bar."""
    last = np.asarray(ALGEBRAIC_THETA_P) - shape @ alpha[:-1]
    result: np.ndarray = np.vstack([last + shape.T, last])
    return result


def _timing_errors(phis: np.ndarray, states: np.ndarray, models: np.ndarray, dt: float) -> np.ndarray:
    """alpha-bar's error at each instant when e_N is sampled one step after E: -dt E^-1 de_N/dt,
    shape (T, N - 1)."""
    a_m = companion(ALGEBRAIC_THETA_M)
    theta_p = np.asarray(ALGEBRAIC_THETA_P)
    shape = (models[:-1] - models[-1]).T
    errors = []
    for phi, x in zip(phis, states):
        e_n_rate = a_m @ (phi @ (models[-1] - theta_p))
        e_n_rate[-1] += float((models[-1] - theta_p) @ x)
        errors.append(-dt * np.linalg.solve(phi @ shape, e_n_rate))
    return np.asarray(errors)


def _entries(inverse: np.ndarray) -> Tuple[float, float]:
    magnitudes = np.abs(inverse)
    return float(magnitudes.min()), float(magnitudes.max())


def conditioning_search(
    samples: int = 20000, tolerance: float = 0.25, seed: int = 0, dt: float = 1e-3
) -> Dict[str, Any]:
    """Placements consistent with the paper's E^-1, and the drift a one-step timing offset gives.

    Shapes D with independent standard normal entries are scaled so that E^-1's largest entry is
    the paper's; a shape is consistent at an instant when E^-1's largest / smallest entry is
    within ``tolerance`` (relative, in log) of the paper's ratio. The weights are the paper's
    first estimate, alpha = [0.3471, 0.253, 0.3999].

    Returns
    -------
    dict
        ``instants``: per instant ``t``, ``share`` (of the shapes consistent), ``spread``
        (5/50/95 % quantiles of the largest |theta_i - theta_p| of the consistent placements),
        ``timing_drift`` (5/50/95 % of |alpha_1(last) - alpha_1(first)| between the first and
        last instant under a one-step offset, for the placements consistent at ``t``) and
        ``example`` (the consistent placement nearest the paper's ratio, its models);
        ``ours``: per instant our models' E^-1 entry range and sigma_min(E), and their timing
        drift; ``paper``: the paper's numbers; ``samples``, ``tolerance``.
    """
    rng = np.random.default_rng(seed)
    alpha = np.array([PAPER_ALPHA1[0], 0.253, 1.0 - PAPER_ALPHA1[0] - 0.253])
    low, high = PAPER_E_INVERSE
    phis, states = regressor_map(dt=dt)
    shapes = rng.normal(size=(samples, 2, 2))
    rows: List[Dict[str, Any]] = []
    for k, t in enumerate(_INSTANTS):
        inverses = np.linalg.inv(phis[k] @ shapes)
        magnitudes = np.abs(inverses).reshape(samples, -1)
        miss = np.abs(np.log(magnitudes.max(axis=1) / magnitudes.min(axis=1) / (high / low)))
        consistent = np.flatnonzero(miss <= np.log1p(tolerance))
        spreads, drifts = [], []
        for j in consistent:
            models = _placement(shapes[j] * magnitudes[j].max() / high, alpha)
            spreads.append(float(np.linalg.norm(models - np.asarray(ALGEBRAIC_THETA_P), axis=1).max()))
            errors = _timing_errors(phis, states, models, dt)
            drifts.append(abs(float(errors[-1, 0] - errors[0, 0])))
        best = int(consistent[np.argmin(miss[consistent])]) if consistent.size else None
        rows.append(
            {
                "t": t,
                "share": consistent.size / samples,
                "spread": np.quantile(spreads, (0.05, 0.5, 0.95)).tolist() if spreads else None,
                "timing_drift": np.quantile(drifts, (0.05, 0.5, 0.95)).tolist() if drifts else None,
                "example": None
                if best is None
                else _placement(shapes[best] * magnitudes[best].max() / high, alpha).tolist(),
            }
        )
    ours_models = np.asarray(ALGEBRAIC_MODELS, dtype=float)
    ours_shape = (ours_models[:-1] - ours_models[-1]).T
    ours_errors = _timing_errors(phis, states, ours_models, dt)
    ours = [
        {
            "t": t,
            "e_inverse_entries": list(_entries(np.linalg.inv(phis[k] @ ours_shape))),
            "sigma_min": float(np.linalg.svd(phis[k] @ ours_shape, compute_uv=False).min()),
        }
        for k, t in enumerate(_INSTANTS)
    ]
    return {
        "instants": rows,
        "ours": ours,
        "ours_timing_drift": abs(float(ours_errors[-1, 0] - ours_errors[0, 0])),
        "paper": {"e_inverse_entries": list(PAPER_E_INVERSE), "alpha1": list(PAPER_ALPHA1)},
        "samples": samples,
        "tolerance": tolerance,
    }


def integration_drift(
    models: Any = None, steps: Sequence[Tuple[str, float]] = (("rk4", 1e-3), ("euler", 1e-3), ("euler", 1e-2))
) -> List[Dict[str, Any]]:
    """The largest |alpha-hat - alpha*| of the algebraic estimate at Figure 1's three instants,
    one run per integration method and step, with ``models`` (default ours): the estimate is
    exact to rounding whatever the step, since the plant and the models share the integrator."""
    bank = np.asarray(ALGEBRAIC_MODELS if models is None else models, dtype=float)
    alpha_star = barycentric(bank, ALGEBRAIC_THETA_P)
    rows = []
    for method, dt in steps:
        scenario = Scenario(
            plant=Plant(theta=list(ALGEBRAIC_THETA_P), x0=list(_X0)),
            reference=ReferenceModel(theta=list(ALGEBRAIC_THETA_M)),
            controller=SecondLevel(models=bank.tolist(), estimator=Algebraic(at=list(_INSTANTS))),
            reference_input=example1_reference_input(),
            t_final=max(_INSTANTS) + 0.1,
            dt=dt,
            record_every=1,
            method=method,
        )
        result = simulate(scenario)
        assert result.alpha is not None  # a bank records its weights
        after = [int(np.searchsorted(result.time, t + 0.5 * dt)) for t in _INSTANTS]
        error = max(float(np.abs(result.alpha[k] - alpha_star).max()) for k in after)
        rows.append({"method": method, "dt": dt, "max_alpha_error": error})
    return rows
