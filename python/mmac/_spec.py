"""The one schema of the specification passed to the core, and its one encoder.

The core (``rust/python/convert.rs``, the one decoder) reads exactly these dicts, lists,
floats, ints, bools and strings; it validates every value (:func:`mmac._core.validate`), so
the encoder only writes what the dataclasses converted. Shapes: n is the plant order, N the
number of models; times in seconds.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import TYPE_CHECKING, Any, Dict, List, Literal, Mapping, Optional, TypedDict, Union, cast

import numpy as np

from .model._validate import fail
from .model.controllers import (
    Algebraic,
    Controller,
    DirectMRAC,
    Estimator,
    Forgetting,
    IndirectMRAC,
    SecondLevel,
    SwitchingTuning,
)
from .model.noise import GaussianNoise
from .model.robust import Actuator, DeadZone, EModification, FirstOrderLag, Modification, Projection
from .model.signals import Cosine, Piecewise, Primitive, Signal, Sine, Square, Step, Table
from .model.transfer import OutputController, OutputIndirectMRAC, OutputReferenceModel, TransferFunctionPlant

if TYPE_CHECKING:
    from .model.scenario import Plant, ReferenceModel, Scenario

__all__ = [
    "OutputRunData",
    "OutputScenarioSpec",
    "AnyScenarioSpec",
    "RunData",
    "ScenarioSpec",
    "encode_any",
    "encode_output",
    "decode_signal",
    "encode",
    "encode_primitive",
    "encode_reference",
    "encode_signal",
    "rebuild",
]


# --------------------------------------------------------------------------- signals


class OscillationTerm(TypedDict):
    """``coefficient * sin(omega t + phase)`` (or cos); omega in rad/s, phase in rad."""

    coefficient: float
    kind: Literal["sine", "cosine"]
    omega: float
    phase: float


class SquareTerm(TypedDict):
    coefficient: float
    kind: Literal["square"]
    period: float
    phase: float


class StepTerm(TypedDict):
    coefficient: float
    kind: Literal["step"]
    t0: float


class PointsTerm(TypedDict):
    """Zero-order hold (``piecewise``) or linear interpolation (``table``); shape (K,) each."""

    coefficient: float
    kind: Literal["piecewise", "table"]
    times: List[float]
    values: List[float]


Term = Union[OscillationTerm, SquareTerm, StepTerm, PointsTerm]


class SignalSpec(TypedDict):
    """``offset + sum(term)``."""

    offset: float
    terms: List[Term]


# --------------------------------------------------------------------------- plant and reference


class FirstOrderLagSpec(TypedDict):
    kind: Literal["first_order"]
    time_constant: float


class SecondOrderLagSpec(TypedDict):
    kind: Literal["second_order"]
    natural_frequency: float
    damping: float


class PlantSpec(TypedDict):
    theta: List[SignalSpec]  # (n,)
    x0: List[float]  # (n,)
    input_disturbance: Optional[SignalSpec]
    state_disturbance: Optional[List[SignalSpec]]  # (n,)
    actuator: Optional[Union[FirstOrderLagSpec, SecondOrderLagSpec]]


class ReferenceSpec(TypedDict):
    theta: List[float]  # (n,)
    q: Optional[List[List[float]]]  # (n, n); None is the identity
    x0: Optional[List[float]]  # (n,); None starts at x_p(0)


# --------------------------------------------------------------------------- controllers


class LeakageSpec(TypedDict):
    kind: Literal["sigma", "e"]
    sigma: float


class ProjectionSpec(TypedDict):
    kind: Literal["projection"]
    lower: List[float]  # (n,)
    upper: List[float]  # (n,)


class DeadZoneSpec(TypedDict):
    kind: Literal["dead_zone"]
    width: float


class AdaptiveLawSpec(TypedDict):
    """The robust form of the controller's first level law (None: the plain gradient law)."""

    modification: Optional[Union[LeakageSpec, ProjectionSpec, DeadZoneSpec]]
    normalized: bool


class DirectSpec(TypedDict):
    kind: Literal["direct"]
    k0: List[float]  # (n,)
    gamma: float
    adaptive_law: AdaptiveLawSpec


class IndirectSpec(TypedDict):
    kind: Literal["indirect"]
    theta0: List[float]  # (n,)
    gamma: float
    adaptive_law: AdaptiveLawSpec


class DifferentialSpec(TypedDict):
    kind: Literal["differential"]


class AlgebraicSpec(TypedDict):
    kind: Literal["algebraic"]
    at: List[float]
    every_step: bool
    min_singular: float
    pair_spacing: Optional[float]
    sigma: float


class ForgettingSpec(TypedDict):
    kind: Literal["forgetting"]
    sigma: float


EstimatorSpec = Union[DifferentialSpec, AlgebraicSpec, ForgettingSpec]


class BankSpec(TypedDict):
    """What every controller with a bank of identification models has."""

    models: List[List[float]]  # (N, n)
    adaptive: List[bool]  # (N,)
    gamma: float
    adaptive_law: AdaptiveLawSpec


class SecondLevelSpec(BankSpec):
    kind: Literal["second_level"]
    alpha_gain: float
    alpha0: Optional[List[float]]  # (N,); None is uniform
    estimator: EstimatorSpec
    simplex_constraint: bool


class SwitchingSpec(BankSpec):
    kind: Literal["switching"]
    c1: float
    c2: float
    forgetting: float
    hysteresis: float
    dwell_time: float
    initial_model: int
    tuning: Literal["active", "all"]


ControllerSpec = Union[DirectSpec, IndirectSpec, SecondLevelSpec, SwitchingSpec]


# --------------------------------------------------------------------------- the scenario


class NoiseSpec(TypedDict):
    std: List[float]  # (n,)
    seed: int  # [0, 2^64)


class _ArithmeticSpec(TypedDict, total=False):
    # "fast"; absent means "portable", so that portable specifications (and the keys of sweeps
    # stored from them) are what they were before the field existed.
    arithmetic: str


class ScenarioSpec(_ArithmeticSpec):
    plant: PlantSpec
    reference: ReferenceSpec
    controller: ControllerSpec
    reference_input: SignalSpec
    t_final: float
    dt: float
    record_every: int
    method: str  # "rk4" or "euler" (the core names anything else)
    parameter_tolerance: float
    tracking_tolerance: float
    divergence_bound: float
    accumulate_excitation: bool
    record_excitation: bool
    measurement_noise: Optional[NoiseSpec]


# --------------------------------------------------------------------------- input-output family


class TransferPlantSpec(TypedDict):
    numerator: List[SignalSpec]  # (m + 1,), highest power first
    denominator: List[SignalSpec]  # (n + 1,), highest power first
    x0: Optional[List[float]]  # (n,)
    input_disturbance: Optional[SignalSpec]


class TransferFunctionSpec(TypedDict):
    numerator: List[float]  # highest power first
    denominator: List[float]


class OutputBankSpec(TypedDict):
    kind: Literal["output_indirect", "output_second_level"]
    models: List[TransferFunctionSpec]  # (N,)
    adaptive: List[bool]  # (N,)
    gamma: float
    alpha_gain: float
    alpha0: Optional[List[float]]  # (N,)
    estimator: EstimatorSpec
    filter: Optional[List[float]]  # Lambda, (n + 1,)
    control: bool
    min_gain: Optional[float]
    control_filter: Optional[List[float]]  # Lambda_0
    leakage: float  # sigma of the models' sigma-modification (0 without)


class OutputScenarioSpec(_ArithmeticSpec):
    family: Literal["output"]
    plant: TransferPlantSpec
    reference: Optional[TransferFunctionSpec]
    controller: OutputBankSpec
    reference_input: SignalSpec
    t_final: float
    dt: float
    record_every: int
    method: str
    parameter_tolerance: float
    tracking_tolerance: float
    divergence_bound: float
    #: Noise on the measured output y: one standard deviation.
    measurement_noise: Optional[NoiseSpec]


class OutputRunData(TypedDict):
    """One input-output run's result (K recorded times); polynomials highest power first."""

    time: np.ndarray  # (K,)
    x_p: np.ndarray  # (K, n)
    y: np.ndarray  # (K,)
    y_m: Optional[np.ndarray]  # (K,), with control
    output_error: Optional[np.ndarray]  # (K,) y - y_m, with control
    u: np.ndarray  # (K,)
    prediction_error: np.ndarray  # (K,) theta_hat^T omega - y
    alpha: np.ndarray  # (K, N)
    theta_hat: np.ndarray  # (K, 2n)
    theta_models: np.ndarray  # (K, N, 2n)
    identified_numerator: np.ndarray  # (K, m + 1)
    identified_denominator: np.ndarray  # (K, n + 1)
    plant_numerator: np.ndarray  # (K, m + 1)
    plant_denominator: np.ndarray  # (K, n + 1)
    metrics: Dict[str, float]
    stats: StatsData
    success: bool
    message: str
    log: List[str]
    failure: Optional[FailureData]


# --------------------------------------------------------------------------- what comes back


class StatsData(TypedDict):
    steps: int
    rhs_evaluations: int
    wall_time: float  # s


class FailureData(TypedDict):
    time: float  # s
    part: str  # the diverged component, e.g. "x_models[1][0]"
    value: float


class RunData(TypedDict):
    """One run's result, from :func:`mmac._core.simulate` or :func:`mmac.reference.simulate`;
    K recorded times."""

    time: np.ndarray  # (K,)
    x_p: np.ndarray  # (K, n)
    x_m: np.ndarray  # (K, n)
    theta_hat: np.ndarray  # (K, n)
    theta_p: np.ndarray  # (K, n)
    u: np.ndarray  # (K,)
    alpha: Optional[np.ndarray]  # (K, N)
    theta_models: Optional[np.ndarray]  # (K, N, n)
    k: Optional[np.ndarray]  # (K, n), direct MRAC only
    e_matrix_min_singular: Optional[np.ndarray]  # (K,)
    active_model: Optional[np.ndarray]  # (K,), switching only
    metrics: Dict[str, float]  # the names of mmac.Metrics
    stats: StatsData
    success: bool
    message: str
    log: List[str]
    switches: Optional[int]  # switching only (the NumPy reference), or always (the core)
    excitation_gram: Optional[np.ndarray]  # (N - 1, N - 1)
    failure: Optional[FailureData]


# --------------------------------------------------------------------------- the encoder


def _floats(values: Any) -> List[float]:
    return [float(v) for v in np.ravel(values)]


def _rows(values: Any) -> List[List[float]]:
    return [[float(v) for v in row] for row in np.atleast_2d(np.asarray(values, dtype=float))]


def _fields(value: Any) -> Dict[str, Any]:
    """A dataclass's fields as plain data: signal primitives, actuators and the switching
    constants are named in the schema as in Python."""
    plain = {f.name: getattr(value, f.name) for f in fields(value)}
    return {k: _floats(v) if isinstance(v, tuple) else v for k, v in plain.items()}


def encode_primitive(primitive: Primitive) -> Dict[str, Any]:
    """The specification of a primitive: a signal's term without its coefficient."""
    return {"kind": primitive.kind, **_fields(primitive)}


def _term(coefficient: float, primitive: Primitive) -> Term:
    return cast(Term, {"coefficient": coefficient, **encode_primitive(primitive)})


def encode_signal(signal: Signal) -> SignalSpec:
    """The specification of a signal."""
    return {"offset": signal.offset, "terms": [_term(k, p) for k, p in signal.terms]}


def _actuator(actuator: Optional[Actuator]) -> Optional[Union[FirstOrderLagSpec, SecondOrderLagSpec]]:
    if actuator is None:
        return None
    kind = "first_order" if isinstance(actuator, FirstOrderLag) else "second_order"
    return cast(Union[FirstOrderLagSpec, SecondOrderLagSpec], {"kind": kind, **_fields(actuator)})


def _plant(plant: Plant) -> PlantSpec:
    input_disturbance: Any = plant.input_disturbance
    state_disturbance: Any = plant.state_disturbance
    return {
        "theta": [encode_signal(s) for s in plant.signals],
        "x0": _floats(plant.x0),
        "input_disturbance": None if input_disturbance is None else encode_signal(input_disturbance),
        "state_disturbance": None
        if state_disturbance is None
        else [encode_signal(d) for d in state_disturbance],
        "actuator": _actuator(plant.actuator),
    }


def encode_reference(reference: ReferenceModel) -> ReferenceSpec:
    """The specification of a reference model."""
    return {
        "theta": _floats(reference.theta),
        "q": None if reference.q is None else _rows(reference.q),
        "x0": None if reference.x0 is None else _floats(reference.x0),
    }


def _modification(
    modification: Optional[Modification], n: int
) -> Optional[Union[LeakageSpec, ProjectionSpec, DeadZoneSpec]]:
    if modification is None:
        return None
    if isinstance(modification, Projection):
        lower, upper = modification.bounds(n)
        return {"kind": "projection", "lower": _floats(lower), "upper": _floats(upper)}
    if isinstance(modification, DeadZone):
        return {"kind": "dead_zone", "width": modification.width}
    return {"kind": "e" if isinstance(modification, EModification) else "sigma", "sigma": modification.sigma}


def _law(controller: Controller, n: int) -> AdaptiveLawSpec:
    return {"modification": _modification(controller.modification, n), "normalized": controller.normalized}


def _estimator(estimator: Estimator) -> EstimatorSpec:
    if isinstance(estimator, Forgetting):
        return {"kind": "forgetting", "sigma": estimator.sigma}
    if not isinstance(estimator, Algebraic):
        return {"kind": "differential"}
    return {
        "kind": "algebraic",
        "at": _floats(estimator.at),
        "every_step": estimator.every_step,
        "min_singular": estimator.min_singular,
        "pair_spacing": estimator.pair_spacing,
        "sigma": estimator.sigma,
    }


def _controller(controller: Controller, n: int) -> ControllerSpec:
    law = _law(controller, n)
    if isinstance(controller, DirectMRAC):
        k0 = _floats(controller.k0) if controller.k0 is not None else [0.0] * n
        return {"kind": "direct", "k0": k0, "gamma": controller.gamma, "adaptive_law": law}
    if isinstance(controller, IndirectMRAC):
        return {
            "kind": "indirect",
            "theta0": _floats(controller.theta0),
            "gamma": controller.gamma,
            "adaptive_law": law,
        }
    models, adaptive = _rows(controller.models), list(controller.adaptive_mask)
    if isinstance(controller, SecondLevel):
        return {
            "kind": "second_level",
            "models": models,
            "adaptive": adaptive,
            "gamma": controller.gamma,
            "adaptive_law": law,
            "alpha_gain": controller.alpha_gain,
            "alpha0": None if controller.alpha0 is None else _floats(controller.alpha0),
            "estimator": _estimator(controller.estimator),
            "simplex_constraint": controller.alpha_constraint == "simplex",
        }
    assert isinstance(controller, SwitchingTuning)
    constants = ("c1", "c2", "forgetting", "hysteresis", "dwell_time", "initial_model", "tuning")
    bank = {"models": models, "adaptive": adaptive, "gamma": controller.gamma, "adaptive_law": law}
    return cast(
        SwitchingSpec, {"kind": "switching", **bank, **{k: getattr(controller, k) for k in constants}}
    )


def _noise(noise: Optional[GaussianNoise], n: int) -> Optional[NoiseSpec]:
    return None if noise is None else {"std": noise.std_for(n), "seed": noise.seed}


def _run_settings(scenario: Scenario) -> Dict[str, Any]:
    """The input, timing and tolerances every family's specification has."""
    return {
        "reference_input": encode_signal(scenario.input_signal),
        "t_final": scenario.t_final,
        "dt": scenario.dt,
        # Recording less often than once per run is recording the ends only; capping keeps
        # the count within the core's integer range (not at this run's step count: a sweep
        # may lengthen runs, which must still record as their own scenario would).
        "record_every": min(scenario.record_every, 2**62),
        "method": scenario.method,
        "parameter_tolerance": scenario.parameter_tolerance,
        "tracking_tolerance": scenario.tracking_tolerance,
        "divergence_bound": scenario.divergence_bound,
        **({"arithmetic": scenario.arithmetic} if scenario.arithmetic != "portable" else {}),
    }


def encode(scenario: Scenario) -> ScenarioSpec:
    """The specification of a state-feedback scenario: what :func:`mmac._core.simulate` reads.
    An input-output scenario (:func:`encode_output`) is refused, naming ``plant``: the paths
    that call this one (sweeps, stores, configs) take state feedback only so far."""
    if scenario.is_output:
        raise fail(
            "plant",
            "sweeps, stores and sweep configs take companion-form plants (mmac.Plant) only so far; "
            "run an mmac.TransferFunctionPlant with mmac.simulate",
        )
    n = scenario.n
    return {
        "plant": _plant(scenario.companion_plant),
        "reference": encode_reference(scenario.state_reference),
        "controller": _controller(scenario.controller, n),
        **_run_settings(scenario),  # type: ignore[typeddict-item]
        "accumulate_excitation": scenario.accumulate_excitation,
        "record_excitation": scenario.record_excitation,
        "measurement_noise": _noise(scenario.measurement_noise, n),
    }


# --------------------------------------------------------------------------- back from the core

_PRIMITIVES: Dict[str, Any] = {"sine": Sine, "cosine": Cosine, "square": Square, "step": Step}
_POINTS: Dict[str, Any] = {"piecewise": Piecewise, "table": Table}


def decode_signal(spec: SignalSpec) -> Signal:
    """The signal a specification describes (the inverse of :func:`encode_signal`)."""
    terms = []
    for term in spec["terms"]:
        options: Dict[str, Any] = {k: v for k, v in term.items() if k not in ("coefficient", "kind")}
        make = _PRIMITIVES.get(term["kind"]) or _POINTS[term["kind"]]
        terms.append((term["coefficient"], make(**options)))
    return Signal(spec["offset"], tuple(terms))


def _changed(new: Mapping[str, Any], old: Mapping[str, Any]) -> Dict[str, Any]:
    return {key: value for key, value in new.items() if value != old[key]}


def rebuild(spec: ScenarioSpec, like: Scenario) -> Scenario:
    """The scenario ``spec`` describes, as ``like`` with what differs written in: ``spec`` is
    ``encode(like)`` changed by the core (a sweep's run, :func:`mmac._core.run_spec`), and every
    entry that differs names the dataclass field it came from. Unchanged parts stay ``like``'s
    own objects (its signals, disturbances, actuator, law)."""
    base = encode(like)
    changes: Dict[str, Any] = _changed(
        {k: v for k, v in spec.items() if k not in ("plant", "reference", "controller", "measurement_noise")},
        base,
    )
    plant = _changed(spec["plant"], base["plant"])
    if "theta" in plant:
        plant["theta"] = [decode_signal(s) for s in spec["plant"]["theta"]]
    if plant:
        changes["plant"] = replace(like.companion_plant, **plant)
    reference = _changed(spec["reference"], base["reference"])
    if reference:
        changes["reference"] = replace(like.state_reference, **reference)
    controller = _changed(spec["controller"], base["controller"])
    if controller:
        changes["controller"] = replace(like.controller, **controller)
    noise, base_noise = spec["measurement_noise"], base["measurement_noise"]
    if noise is not None and base_noise is not None and like.measurement_noise is not None:
        seed = _changed(noise, base_noise)
        if seed:
            changes["measurement_noise"] = replace(like.measurement_noise, **seed)
    return like.replace(**changes) if changes else like


def _transfer_function(numerator: Any, denominator: Any) -> TransferFunctionSpec:
    return {"numerator": _floats(numerator), "denominator": _floats(denominator)}


def _output_controller(controller: OutputController) -> OutputBankSpec:
    common = {
        "gamma": controller.gamma,
        "filter": None if controller.filter is None else _floats(controller.filter),
        "control": controller.control,
        "min_gain": controller.min_gain,
        "control_filter": None if controller.control_filter is None else _floats(controller.control_filter),
        "leakage": 0.0 if controller.modification is None else controller.modification.sigma,
    }
    if isinstance(controller, OutputIndirectMRAC):
        numerator, denominator = controller.initial
        return cast(
            OutputBankSpec,
            {
                "kind": "output_indirect",
                "models": [_transfer_function(numerator, denominator)],
                "adaptive": [True],
                "alpha_gain": 0.0,
                "alpha0": None,
                "estimator": {"kind": "differential"},
                **common,
            },
        )
    return cast(
        OutputBankSpec,
        {
            "kind": "output_second_level",
            "models": [_transfer_function(num, den) for num, den in controller.models],
            "adaptive": list(controller.adaptive_mask),
            "alpha_gain": controller.alpha_gain,
            "alpha0": None if controller.alpha0 is None else _floats(controller.alpha0),
            "estimator": _estimator(controller.estimator),
            **common,
        },
    )


def encode_output(scenario: Scenario) -> OutputScenarioSpec:
    """The specification of an input-output scenario (a :class:`mmac.TransferFunctionPlant`)."""
    plant = cast(TransferFunctionPlant, scenario.plant)
    reference = scenario.reference
    disturbance = cast(Optional[Signal], plant.input_disturbance)
    return {
        "family": "output",
        "plant": {
            "numerator": [encode_signal(s) for s in plant.numerator_signals],
            "denominator": [encode_signal(s) for s in plant.denominator_signals],
            "x0": None if plant.x0 is None else _floats(plant.x0),
            "input_disturbance": None if disturbance is None else encode_signal(disturbance),
        },
        "reference": (
            None
            if not isinstance(reference, OutputReferenceModel)
            else _transfer_function(reference.numerator, reference.denominator)
        ),
        "controller": _output_controller(cast(OutputController, scenario.controller)),
        "measurement_noise": _noise(scenario.measurement_noise, 1),
        **_run_settings(scenario),  # type: ignore[typeddict-item]
    }


#: The specification of either family.
AnyScenarioSpec = Union[ScenarioSpec, OutputScenarioSpec]


def encode_any(scenario: Scenario) -> AnyScenarioSpec:
    """:func:`encode` or :func:`encode_output`, as the scenario's family says."""
    return encode_output(scenario) if scenario.is_output else encode(scenario)
