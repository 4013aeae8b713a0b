"""The paper's experiments as named scenarios.

Each function returns :class:`~mmac.Scenario` objects (data, not results) or the measured
data of an experiment, so the same experiment can run on either backend, be swept, or be
modified with ``scenario.replace``.

Modules: :mod:`.example1` (Example 1), :mod:`.time_varying` (the third order time-varying
plant), :mod:`.design` (the design questions of issue 3), :mod:`.paper` (the paper's figures
and claims, run by ``mmac reproduce``), :mod:`.robustness` (noise, disturbance pulse,
actuator lag, switching and tuning; also run by ``mmac reproduce``), :mod:`.fixed_adaptive`
(the paper's fixed-versus-adaptive claims), :mod:`.conditioning` (what Figure 1's E^-1 and
drift say), :mod:`.open_choices` and :mod:`.calibration` (which of the settings the paper
leaves open give its claims), :mod:`.statistics` (tests over noise seeds), :mod:`.forgetting`
(the α law with memory against the differential law), :mod:`.output_feedback` (first versus
second level from input and output alone).
"""

from ._common import markdown_table
from .design import (
    ALGEBRAIC_MODELS,
    ALGEBRAIC_THETA_M,
    ALGEBRAIC_THETA_P,
    algebraic_estimation,
    fixed_adaptive_hybrid,
    number_and_placement,
    run_design_experiments,
)
from .example1 import (
    EXAMPLE1_MODELS,
    EXAMPLE1_THETA_M,
    EXAMPLE1_THETA_P,
    example1,
    example1_controllers,
    example1_reference_input,
)
from .forgetting import forgetting_comparison, forgetting_table
from .robustness import (
    disturbance_pulse,
    lag_tolerance,
    noise_experiment,
    run_robustness_experiments,
    switching_comparison,
)
from .time_varying import (
    SQUARE_PERIOD,
    VARYING_THETA_M,
    square_wave_theta,
    time_varying_scenario,
    varying_models,
    varying_plant_theta,
)

__all__ = [
    "ALGEBRAIC_MODELS",
    "ALGEBRAIC_THETA_M",
    "ALGEBRAIC_THETA_P",
    "EXAMPLE1_MODELS",
    "EXAMPLE1_THETA_M",
    "EXAMPLE1_THETA_P",
    "SQUARE_PERIOD",
    "VARYING_THETA_M",
    "algebraic_estimation",
    "disturbance_pulse",
    "forgetting_comparison",
    "forgetting_table",
    "example1",
    "example1_controllers",
    "example1_reference_input",
    "fixed_adaptive_hybrid",
    "lag_tolerance",
    "markdown_table",
    "noise_experiment",
    "number_and_placement",
    "run_design_experiments",
    "run_robustness_experiments",
    "square_wave_theta",
    "switching_comparison",
    "time_varying_scenario",
    "varying_models",
    "varying_plant_theta",
]
