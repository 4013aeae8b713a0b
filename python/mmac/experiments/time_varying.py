"""The paper's time-varying third order plant (its Experiments 1 and 2).

``theta_m = [-15, -23, -9]`` (poles -1, -3, -5); the plant's last row varies in the box
``[2, 4] x [3, 5] x {3}``:

* Experiment 1: ``theta_p(t) = [3 + sin 0.5t, 4 + cos 0.5t, 3]`` (a circle in the first two
  components);
* Experiment 2: ``theta_p(t) = [3 + f(t), 4 + f(t), 3]`` with ``f`` a zero-mean square wave of
  amplitude 1 (jumps along the diagonal).

The paper states both "a period of 40 units" and "vary discontinuously over intervals of 10
units" for ``f``; these disagree. The default is the stated period, 40 (f holds for 20 units);
``square_period=20`` gives the other reading (f holds for 10 units).
"""

from __future__ import annotations

from typing import List, Sequence, Union

import numpy as np

from .. import placement
from ..model.controllers import Controller
from ..model.scenario import Plant, ReferenceModel, Scenario
from ..model.signals import Signal, cosine, sine, square
from .example1 import example1_reference_input

__all__ = [
    "SQUARE_PERIOD",
    "VARYING_BOX",
    "VARYING_THETA_M",
    "VARYING_X0",
    "square_wave_theta",
    "time_varying_scenario",
    "varying_models",
    "varying_plant_theta",
]

#: The reference model of the time-varying experiments, last row of A_m: (s + 1)(s + 3)(s + 5).
VARYING_THETA_M: Sequence[float] = (-15.0, -23.0, -9.0)
#: Initial plant state of the time-varying experiments.
VARYING_X0: Sequence[float] = (1.0, 0.0, 0.0)
#: The box (lower, upper) that theta_p(t) stays in, in both experiments.
VARYING_BOX = ((2.0, 3.0, 3.0), (4.0, 5.0, 3.0))
#: Default period of Experiment 2's square wave (the paper's "period of 40 units").
SQUARE_PERIOD = 40.0


def varying_plant_theta() -> List[Signal]:
    """Experiment 1: theta_p(t) = [3 + sin 0.5t, 4 + cos 0.5t, 3]."""
    return [3.0 + sine(1.0, 0.5), 4.0 + cosine(1.0, 0.5), Signal(3.0)]


def square_wave_theta(period: float = SQUARE_PERIOD) -> List[Signal]:
    """Experiment 2: theta_p(t) = [3 + f(t), 4 + f(t), 3], f = +1 on [0, period/2), -1 on
    [period/2, period), repeated (a zero-mean square wave of amplitude 1; ``period`` in s)."""
    f = square(1.0, period)
    return [3.0 + f, 4.0 + f, Signal(3.0)]


def varying_models(margin: float = 0.5) -> np.ndarray:
    """The four fixed models of the time-varying experiments (the paper does not give them):
    the corner simplex around :data:`VARYING_BOX` widened by ``margin`` on every side,
    ``[[1, 2, 2.5], [13, 2, 2.5], [1, 14, 2.5], [1, 2, 8.5]]`` for the default margin 0.5;
    its hull contains every value theta_p(t) takes. Shape (4, 3)."""
    lower, upper = VARYING_BOX
    return placement.simplex_around_box(lower, upper, margin=margin)


def time_varying_scenario(
    theta: Sequence[Union[Signal, float]],
    controller: Controller,
    *,
    t_final: float = 120.0,
    dt: float = 1e-3,
    record_every: int = 20,
    reference_input: Union[Signal, float, None] = None,
) -> Scenario:
    """The third order plant with parameters ``theta`` (signals), x_p(0) = [1, 0, 0], reference
    model :data:`VARYING_THETA_M` with Q = I and the given controller; r(t) defaults to Example
    1's input ``10 sin t + 5 sin 3t``."""
    return Scenario(
        plant=Plant(theta=list(theta), x0=list(VARYING_X0)),
        reference=ReferenceModel(theta=list(VARYING_THETA_M)),
        controller=controller,
        reference_input=example1_reference_input() if reference_input is None else reference_input,
        t_final=t_final,
        dt=dt,
        record_every=record_every,
    )
