"""The description of one simulation: plant, reference model, controller, input and timing.

All classes are frozen dataclasses that convert their input on construction; a
:class:`Scenario` then has the core validate the whole specification (the one validator,
:func:`mmac._core.validate`), so a :class:`Scenario` that exists is one the core accepts.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Tuple, Union, cast

import numpy as np
import numpy.typing as npt

from .. import _core, _spec
from ..errors import HullWarning
from ._validate import fail, integer, number, number_rows, numbers, sequence
from .controllers import CONTROLLERS, SecondLevel
from .linalg import companion, solve_lyapunov
from .noise import GaussianNoise
from .robust import Actuator, FirstOrderLag, SecondOrderLag
from .signals import Signal, as_signal
from .transfer import OUTPUT_CONTROLLERS, OutputReferenceModel, OutputSecondLevel, TransferFunctionPlant

__all__ = ["ARITHMETIC", "Plant", "ReferenceModel", "Scenario"]

#: The values of ``Scenario.arithmetic`` (``rust/engine/arithmetic.rs``).
ARITHMETIC = ("portable", "fast")


@dataclass(frozen=True)
class Plant:
    """The plant ``dx_p/dt = A_p(theta(t)) x_p + b u`` in companion form, ``b = e_n``.

    Parameters
    ----------
    theta : sequence of float or Signal, shape (n,)
        The last row of A_p; each component constant or a :class:`~mmac.signals.Signal`.
    x0 : array_like, shape (n,)
        Initial state x_p(0).
    input_disturbance : Signal or float, optional
        d_u(t), added to the plant's input (after the actuator): the plant gets ``u_a + d_u``.
    state_disturbance : sequence of Signal or float, shape (n,), optional
        d_x(t), added to ``dx_p/dt``.
    actuator : FirstOrderLag or SecondOrderLag, optional
        Dynamics between the commanded u and the plant that the controller's design ignores
        (:mod:`mmac.robust`).
    """

    theta: Sequence[Union[Signal, float]]
    x0: npt.ArrayLike
    input_disturbance: Optional[Union[Signal, float]] = None
    state_disturbance: Optional[Sequence[Union[Signal, float]]] = None
    actuator: Optional[Actuator] = None

    def __post_init__(self) -> None:
        items = sequence(self.theta, "plant.theta", "a sequence of n numbers or signals")
        theta = tuple(as_signal(c, f"plant.theta[{i}]") for i, c in enumerate(items))
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "x0", numbers(self.x0, "plant.x0"))
        if self.input_disturbance is not None:
            object.__setattr__(
                self, "input_disturbance", as_signal(self.input_disturbance, "plant.input_disturbance")
            )
        if self.state_disturbance is not None:
            disturbance = sequence(
                self.state_disturbance, "plant.state_disturbance", "a sequence of n numbers or signals"
            )
            signals = tuple(as_signal(d, f"plant.state_disturbance[{j}]") for j, d in enumerate(disturbance))
            object.__setattr__(self, "state_disturbance", signals)
        if self.actuator is not None and not isinstance(self.actuator, (FirstOrderLag, SecondOrderLag)):
            raise fail(
                "plant.actuator",
                "expected None, mmac.FirstOrderLag or mmac.SecondOrderLag, "
                f"got {type(self.actuator).__name__}",
            )

    @property
    def n(self) -> int:
        """Plant order."""
        return len(self.signals)

    @property
    def signals(self) -> Tuple[Signal, ...]:
        """theta as signals (what the constructor stored), shape (n,)."""
        return cast(Tuple[Signal, ...], self.theta)

    @property
    def is_time_varying(self) -> bool:
        return any(not s.is_constant for s in self.signals)

    def theta_at(self, t: float) -> np.ndarray:
        """theta_p(t), shape (n,)."""
        return np.array([s(t) for s in self.signals])

    @property
    def actuator_states(self) -> int:
        """States the actuator adds (0 without one, or with a zero lag)."""
        return 0 if self.actuator is None else self.actuator.states

    @classmethod
    def from_control(cls, sys: Any, x0: Any = None, **options: Any) -> Plant:
        """The plant of a controllable SISO python-control ``StateSpace`` or
        ``TransferFunction``: its companion form (``x_p = T x``), with ``x0`` given in the
        system's own coordinates (default zero) and mapped by T. ``options`` as for ``Plant``.
        :func:`mmac.interop.companion_form` gives T and the output map, to read recorded
        states back in the system's coordinates. Needs python-control."""
        from ..interop.pycontrol import companion_form

        return companion_form(sys).plant(x0, **options)


@dataclass(frozen=True)
class ReferenceModel:
    """The reference model ``dx_m/dt = A_m x_m + b r`` with A_m Hurwitz.

    Parameters
    ----------
    theta : array_like, shape (n,)
        The last row of A_m.
    q : array_like, shape (n, n), optional
        Symmetric positive definite Q of ``A_m^T P + P A_m = -Q``; identity if omitted.
    x0 : array_like, shape (n,), optional
        Initial state x_m(0); the plant's x_p(0) if omitted.
    """

    theta: npt.ArrayLike
    q: Optional[npt.ArrayLike] = None
    x0: Optional[npt.ArrayLike] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "theta", numbers(self.theta, "reference.theta"))
        if self.x0 is not None:
            object.__setattr__(self, "x0", numbers(self.x0, "reference.x0"))
        if self.q is not None:
            object.__setattr__(self, "q", number_rows(self.q, "reference.q"))
        _core.validate_reference(_spec.encode_reference(self))
        if self.q is not None:
            # Symmetric within the core's tolerance; stored exactly symmetric.
            q = np.array(self.q)
            object.__setattr__(self, "q", tuple(tuple(row) for row in (0.5 * (q + q.T)).tolist()))

    @property
    def n(self) -> int:
        return np.size(self.theta)

    @property
    def a(self) -> np.ndarray:
        """A_m, shape (n, n)."""
        return companion(self.theta)

    @property
    def p(self) -> np.ndarray:
        """P solving ``A_m^T P + P A_m = -Q``, shape (n, n)."""
        q = None if self.q is None else np.array(self.q)
        return solve_lyapunov(self.a, q)

    @classmethod
    def from_poles(cls, poles: Any, q: Any = None, x0: Any = None) -> ReferenceModel:
        """The reference model with these poles (complex ones in conjugate pairs), e.g.
        ``from_poles([-4, -6])`` is s^2 + 10 s + 24, theta = [-24, -10]."""
        from ..interop.pycontrol import poles_to_theta

        return cls(theta=poles_to_theta(poles).tolist(), q=q, x0=x0)

    @classmethod
    def from_control(cls, sys: Any, q: Any = None) -> ReferenceModel:
        """The reference model with the poles of a SISO python-control system (the reference
        input enters through e_n with unit gain, so only the denominator is used). Needs
        python-control."""
        from ..interop.pycontrol import reference_from_control

        return reference_from_control(sys, q)


@dataclass(frozen=True)
class Scenario:
    """One closed-loop simulation.

    Two families: state feedback (a companion-form :class:`Plant`, a :class:`ReferenceModel`
    and a state-feedback controller) and input-output (a :class:`mmac.TransferFunctionPlant`,
    an :class:`mmac.OutputReferenceModel` or None for identification only, and an
    :class:`mmac.OutputIndirectMRAC` or :class:`mmac.OutputSecondLevel`).

    Parameters
    ----------
    plant : Plant or TransferFunctionPlant
    reference : ReferenceModel, OutputReferenceModel or None
    controller : DirectMRAC, IndirectMRAC, SecondLevel, SwitchingTuning, or (input-output)
        OutputIndirectMRAC, OutputSecondLevel
    reference_input : Signal or float
        r(t).
    t_final : float
        Duration (s); the run takes ``round(t_final / dt)`` steps, which must be whole.
    dt : float
        Fixed step (s).
    record_every : int
        Record every this many steps; the last step is always recorded.
    method : {"rk4", "euler"}
        Classical Runge-Kutta 4 or explicit Euler.
    parameter_tolerance : float
        Band of the parameter convergence time, ``|theta_hat - theta_p| <= tol * max(|theta_p|, 1)``.
    tracking_tolerance : float
        Band of the tracking convergence time, ``|e_c| <= tol``.
    divergence_bound : float
        A state component beyond this magnitude stops the run as diverged.
    accumulate_excitation : bool
        Accumulate ``result.excitation_gram`` = integral of ``E^T E`` dt over the run (banks of
        N >= 2 models); see :func:`mmac.placement.excitation`.
    record_excitation : bool
        Record ``result.e_matrix_min_singular`` (banks of N >= 2 models). It costs about 0.1 us
        per record at (n, N) = (2, 3) and 0.65 us at (4, 5); turn it off for long runs that
        record often.
    measurement_noise : GaussianNoise, optional
        Noise on the measured plant state: the controller and the identifiers see x_p + nu,
        nu drawn once per step (see :mod:`mmac.noise`); the plant moves on its true state and
        the metrics measure the true errors. With a :class:`mmac.TransferFunctionPlant` it is
        noise on the measured output (one standard deviation): the filters, the models' errors
        and the controller see y + nu; ``result.y`` and the metrics are the true output's.
    arithmetic : {"portable", "fast"}
        How the Rust engine multiplies and adds. ``"portable"`` (default): every product and
        sum rounded separately, the same bits on every CPU. ``"fast"``: fused multiply-add
        in the vector field and the integrator where the CPU has FMA (x86-64-v3 and up;
        portable elsewhere), faster and the same bits on every CPU with FMA, but different
        from portable by rounding (``docs/conventions.md`` gives the measured drift). The
        NumPy backend and input-output scenarios compute portably only and refuse ``"fast"``.
    """

    plant: Union[Plant, TransferFunctionPlant]
    reference: Optional[Union[ReferenceModel, OutputReferenceModel]]
    controller: Any
    reference_input: Union[Signal, float] = field(default_factory=lambda: Signal(0.0))
    t_final: float = 10.0
    dt: float = 1e-3
    record_every: int = 1
    method: str = "rk4"
    parameter_tolerance: float = 0.02
    tracking_tolerance: float = 1e-2
    divergence_bound: float = 1e8
    accumulate_excitation: bool = False
    record_excitation: bool = True
    measurement_noise: Optional[GaussianNoise] = None
    arithmetic: str = "portable"

    def __post_init__(self) -> None:
        if isinstance(self.plant, TransferFunctionPlant):
            self._check_output_family()
        else:
            self._check_state_family()
        if self.measurement_noise is not None and not isinstance(self.measurement_noise, GaussianNoise):
            raise fail(
                "measurement_noise",
                f"expected None or mmac.GaussianNoise, got {type(self.measurement_noise).__name__}",
            )
        object.__setattr__(self, "reference_input", as_signal(self.reference_input, "reference_input"))
        for name in ("t_final", "dt", "parameter_tolerance", "tracking_tolerance", "divergence_bound"):
            object.__setattr__(self, name, number(getattr(self, name), name))
        object.__setattr__(self, "record_every", integer(self.record_every, "record_every", 0))
        if self.arithmetic not in ARITHMETIC:
            raise fail("arithmetic", f"expected one of {ARITHMETIC}, got {self.arithmetic!r}")
        for name in ("accumulate_excitation", "record_excitation"):
            flag = getattr(self, name)
            if not isinstance(flag, (bool, np.bool_)):
                raise fail(name, f"expected a bool, got {flag!r}")
            object.__setattr__(self, name, bool(flag))
        _core.validate(_spec.encode_any(self))
        self._warn_if_outside_hull()

    def _check_state_family(self) -> None:
        if not isinstance(self.plant, Plant):
            raise fail(
                "plant",
                f"expected mmac.Plant or mmac.TransferFunctionPlant, got {type(self.plant).__name__}",
            )
        if not isinstance(self.reference, ReferenceModel):
            raise fail("reference", f"expected mmac.ReferenceModel, got {type(self.reference).__name__}")
        if not isinstance(self.controller, CONTROLLERS):
            raise fail(
                "controller",
                "expected mmac.DirectMRAC, IndirectMRAC, SecondLevel or SwitchingTuning with an "
                f"mmac.Plant, got {type(self.controller).__name__}",
            )

    def _check_output_family(self) -> None:
        if not isinstance(self.controller, OUTPUT_CONTROLLERS):
            raise fail(
                "controller",
                "expected mmac.OutputIndirectMRAC or mmac.OutputSecondLevel with an "
                f"mmac.TransferFunctionPlant, got {type(self.controller).__name__}",
            )
        if self.reference is not None and not isinstance(self.reference, OutputReferenceModel):
            raise fail(
                "reference",
                "expected mmac.OutputReferenceModel (or None for identification only) with an "
                f"mmac.TransferFunctionPlant, got {type(self.reference).__name__}",
            )
        if self.accumulate_excitation:
            raise fail("accumulate_excitation", "not supported with a transfer-function plant")

    @property
    def is_output(self) -> bool:
        """Whether this is an input-output scenario (a :class:`mmac.TransferFunctionPlant`)."""
        return isinstance(self.plant, TransferFunctionPlant)

    @property
    def n(self) -> int:
        """Plant order."""
        return self.plant.n

    @property
    def companion_plant(self) -> Plant:
        """The plant of a state-feedback scenario (typed for the code of that family)."""
        if not isinstance(self.plant, Plant):
            raise TypeError("an input-output scenario has no companion-form plant")
        return self.plant

    @property
    def state_reference(self) -> ReferenceModel:
        """The reference model of a state-feedback scenario."""
        if not isinstance(self.reference, ReferenceModel):
            raise TypeError("an input-output scenario has no state-feedback reference model")
        return self.reference

    def _warn_if_outside_hull(self) -> None:
        if isinstance(self.plant, TransferFunctionPlant):
            self._warn_if_outside_coefficient_hull()
            return
        controller = self.controller
        if not isinstance(controller, SecondLevel) or any(controller.adaptive_mask):
            return
        if not isinstance(self.plant, Plant) or self.plant.is_time_varying:
            return
        from .placement import contains

        theta_p = [s.offset for s in self.plant.signals]
        if not contains(controller.models, theta_p):
            warnings.warn(
                HullWarning(
                    f"plant.theta = {theta_p} lies outside the convex hull of the "
                    f"{controller.n_models} fixed models: no convex weights reproduce it"
                ),
                stacklevel=4,
            )

    def _warn_if_outside_coefficient_hull(self) -> None:
        """The input-output form of the hull check: a constant plant's coefficients
        ``[numerator; denominator[1:]]`` against a fixed bank's."""
        controller = self.controller
        plant = cast(TransferFunctionPlant, self.plant)
        if not isinstance(controller, OutputSecondLevel) or any(controller.adaptive_mask):
            return
        if plant.is_time_varying:
            return
        from .placement import contains

        numerator, denominator = plant.coefficients_at(0.0)
        point = np.concatenate([numerator, denominator[1:]])
        bank = [np.concatenate([num, den[1:]]) for num, den in controller.models]
        if len(bank[0]) == point.size and not contains(bank, point):
            warnings.warn(
                HullWarning(
                    f"the plant's coefficients {point.tolist()} lie outside the convex hull of "
                    f"the {controller.n_models} fixed models' (N >= n + m + 2 = {point.size + 1} "
                    "affinely independent models are needed to hold a generic plant): no convex "
                    "weights reproduce it"
                ),
                stacklevel=4,
            )

    @property
    def input_signal(self) -> Signal:
        """reference_input as a signal (what the constructor stored)."""
        return cast(Signal, self.reference_input)

    @property
    def n_steps(self) -> int:
        """Number of integration steps."""
        return round(self.t_final / self.dt)

    def __repr__(self) -> str:
        from ..display import scenario_text

        return scenario_text(self)

    def _repr_html_(self) -> str:
        from ..display import scenario_html

        return scenario_html(self)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (validated again)."""
        from dataclasses import replace

        return replace(self, **changes)
