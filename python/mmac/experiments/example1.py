"""Example 1 of the paper: the unstable second order plant, its reference model, three models."""

from __future__ import annotations

from typing import Dict, List, Sequence

import numpy as np

from ..model.controllers import Controller, IndirectMRAC, SecondLevel
from ..model.scenario import Plant, ReferenceModel, Scenario
from ..model.signals import Signal, sine

__all__ = [
    "EXAMPLE1_MODELS",
    "EXAMPLE1_THETA_M",
    "EXAMPLE1_THETA_P",
    "example1",
    "example1_controllers",
    "example1_models_centroid",
    "example1_reference_input",
]


#: Example 1 (Narendra, Wang & Chen): the unstable plant, last row of A_p.
EXAMPLE1_THETA_P: Sequence[float] = (5.0, 3.0)
#: Example 1: the reference model, last row of A_m (poles -4 ± 2.83j).
EXAMPLE1_THETA_M: Sequence[float] = (-24.0, -8.0)
#: Example 1: the three identification models, whose triangle contains theta_p.
EXAMPLE1_MODELS: List[List[float]] = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]


def example1_reference_input() -> Signal:
    """r(t) = 10 sin t + 5 sin 3t. The paper does not state its input; two sinusoids give the
    persistent excitation that a 2-parameter identification needs."""
    return sine(10.0, 1.0) + sine(5.0, 3.0)


def example1(
    controller: Controller,
    *,
    t_final: float = 30.0,
    dt: float = 1e-3,
    record_every: int = 10,
    method: str = "rk4",
    theta_p: Sequence[float] = EXAMPLE1_THETA_P,
) -> Scenario:
    """Example 1 of the paper with the given controller.

    Plant ``theta_p = [5, 3]`` (or another constant ``theta_p``), ``x_p(0) = [1, 0]``;
    reference model ``theta_m = [-24, -8]`` with Q = I; input :func:`example1_reference_input`.
    """
    return Scenario(
        plant=Plant(theta=list(theta_p), x0=[1.0, 0.0]),
        reference=ReferenceModel(theta=list(EXAMPLE1_THETA_M)),
        controller=controller,
        reference_input=example1_reference_input(),
        t_final=t_final,
        dt=dt,
        record_every=record_every,
        method=method,
    )


def example1_models_centroid() -> List[float]:
    """The mean of :data:`EXAMPLE1_MODELS`, [3.33, -1.67]: second level's initial estimate
    (alpha(0) = 1/N), and so first level's starting point in a fair comparison."""
    return [float(v) for v in np.mean(EXAMPLE1_MODELS, axis=0)]


def example1_controllers(gamma: float = 1.0, alpha_gain: float = 1.0) -> Dict[str, Controller]:
    """The three controllers compared on Example 1, with the same first level gain ``gamma``
    and the same initial estimate (the models' centroid, :func:`example1_models_centroid`):
    first level indirect MRAC, and second level adaptation with the three models fixed and
    adaptive."""
    return {
        "first level (indirect)": IndirectMRAC(theta0=example1_models_centroid(), gamma=gamma),
        "second level, fixed models": SecondLevel(
            models=EXAMPLE1_MODELS, adaptive=False, gamma=gamma, alpha_gain=alpha_gain
        ),
        "second level, adaptive models": SecondLevel(
            models=EXAMPLE1_MODELS, adaptive=True, gamma=gamma, alpha_gain=alpha_gain
        ),
    }
