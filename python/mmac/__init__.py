"""mmac: first and second level adaptive control of linear plants with many models.

Build a :class:`Scenario` (plant, reference model, controller, reference input, timing), call
:func:`simulate`, read the :class:`Result`. The integration runs in a Rust core; the same
equations in NumPy (:mod:`mmac.reference`) are available with ``backend="numpy"``.

>>> import mmac
>>> from mmac import signals as sig
>>> scenario = mmac.Scenario(
...     plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
...     reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
...     controller=mmac.SecondLevel(models=[[-10, -10], [15, -10], [5, 15]], adaptive=True),
...     reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
...     t_final=5.0, dt=1e-3, record_every=10,
... )
>>> result = mmac.simulate(scenario)
>>> result.alpha.shape
(501, 3)
"""

from . import placement, robust, sampling, signals, simulation
from ._core import __version__
from .errors import ConfigurationError, HullWarning, IntegrationError, MmacError
from .model.controllers import Algebraic, DirectMRAC, Forgetting, IndirectMRAC, SecondLevel, SwitchingTuning
from .model.noise import GaussianNoise
from .model.robust import (
    DeadZone,
    EModification,
    FirstOrderLag,
    Projection,
    SecondOrderLag,
    SigmaModification,
)
from .model.scenario import Plant, ReferenceModel, Scenario
from .model.transfer import OutputIndirectMRAC, OutputReferenceModel, OutputSecondLevel, TransferFunctionPlant
from .output_result import OutputResult
from .result import Metrics, Result, Stats
from .simulation import simulate
from .sweep.result import Comparison, SweepResult
from .sweep.runner import compare, simulate_many, sweep
from .sweep.store import StoredSweep, open_store

# ``excitation`` runs a pilot simulation, so it lives with the engine front end
# (mmac.simulation) and the geometry of mmac.placement imports no simulation; the name stays
# reachable where users found it first.
placement.excitation = simulation.excitation

__all__ = [
    "__version__",
    "signals",
    "placement",
    "robust",
    "sampling",
    "Plant",
    "ReferenceModel",
    "Scenario",
    "TransferFunctionPlant",
    "OutputReferenceModel",
    "DirectMRAC",
    "IndirectMRAC",
    "SecondLevel",
    "Algebraic",
    "Forgetting",
    "SwitchingTuning",
    "OutputIndirectMRAC",
    "OutputSecondLevel",
    "SigmaModification",
    "EModification",
    "Projection",
    "DeadZone",
    "FirstOrderLag",
    "SecondOrderLag",
    "GaussianNoise",
    "simulate",
    "simulate_many",
    "sweep",
    "compare",
    "SweepResult",
    "StoredSweep",
    "open_store",
    "Comparison",
    "Result",
    "OutputResult",
    "Metrics",
    "Stats",
    "MmacError",
    "ConfigurationError",
    "IntegrationError",
    "HullWarning",
]
