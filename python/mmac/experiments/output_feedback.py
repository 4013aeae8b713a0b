"""First versus second level from input and output alone (docs/findings.md, section 8).

Two unstable, minimum-phase plants, of which only u and y are measured:

* relative degree 1: ``W_p = 2(s + 3) / (s^2 - s + 2)`` (poles 0.5 +- 1.32j), tracking
  ``W_m = (s + 1) / (s^2 + 3s + 2)``;
* relative degree 2: ``W_p = 1 / (s^2 - 2s + 3)`` (poles 1 +- 1.41j), tracking
  ``W_m = 4 / (s^2 + 4s + 4)``.

Each has a bank of N = n + m + 2 fixed models at the vertices of a simplex around a box of
coefficients (:func:`mmac.placement.coefficient_simplex`) whose hull contains the plant and its stable mirror
image. Second level runs the bank with the forgetting-factor alpha law (sigma =
0.1), first level one adaptive model from the bank's centroid (second level's own starting
estimate); each is reported at the best of three gains (the earliest 2 % band of the
coefficients). Both identify and control at once (certainty equivalence), with
``r = sin t + sin 2.3t``. :func:`identification_comparison` runs the same banks with
``control=False`` (u = r) on the stable mirror images of the plants (their poles reflected).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Sequence, Tuple

import numpy as np

from ..model.controllers import Forgetting
from ..model.placement import coefficient_simplex
from ..model.scenario import Scenario
from ..model.signals import Signal, sine
from ..model.transfer import (
    OutputIndirectMRAC,
    OutputReferenceModel,
    OutputSecondLevel,
    TransferFunctionPlant,
)
from ..output_result import OutputResult
from ..simulation import run
from ._common import markdown_table

__all__ = [
    "OUTPUT_PLANTS",
    "coefficient_simplex",
    "OutputCase",
    "OutputRun",
    "identification_comparison",
    "output_comparison",
    "output_table",
]

TransferFunction = Tuple[Tuple[float, ...], Tuple[float, ...]]


@dataclass(frozen=True)
class OutputCase:
    """A plant, its reference model, its bank and the first level gains tried."""

    plant: TransferFunction
    reference: TransferFunction
    models: Tuple[TransferFunction, ...]
    first_level_gains: Tuple[float, ...]

    @property
    def centroid(self) -> TransferFunction:
        """The models' mean transfer function (their coefficients averaged)."""
        numerator = np.mean([m[0] for m in self.models], axis=0)
        denominator = np.mean([m[1] for m in self.models], axis=0)
        return tuple(numerator.tolist()), tuple(denominator.tolist())

    @property
    def stable_plant(self) -> TransferFunction:
        """The plant with its poles reflected into the left half plane."""
        roots = np.roots(self.plant[1])
        return self.plant[0], tuple(np.real(np.poly(-np.abs(roots.real) + 1j * roots.imag)).tolist())


#: Each bank's hull contains its plant and the plant's stable mirror image (the box spans the
#: sign of the middle denominator coefficient).
OUTPUT_PLANTS: Dict[str, OutputCase] = {
    "relative degree 1": OutputCase(
        plant=((2.0, 6.0), (1.0, -1.0, 2.0)),
        reference=((1.0, 1.0), (1.0, 3.0, 2.0)),
        models=coefficient_simplex([1.5, 5.0, -1.5, 1.5], [2.5, 7.0, 1.5, 2.5], m=1),
        first_level_gains=(50.0, 200.0, 1000.0),
    ),
    "relative degree 2": OutputCase(
        plant=((1.0,), (1.0, -2.0, 3.0)),
        reference=((4.0,), (1.0, 4.0, 4.0)),
        models=coefficient_simplex([0.7, -2.5, 2.5], [1.3, 2.5, 3.5], m=0),
        first_level_gains=(200.0, 1000.0, 2000.0),
    ),
}


#: The alpha gains second level is tried at (the best is reported, as for first level).
SECOND_LEVEL_GAINS = (1.0, 3.0, 10.0, 30.0, 100.0)
#: sigma of second level's forgetting-factor law.
FORGETTING = 0.1


def excitation() -> Signal:
    """r = sin t + sin 2.3t."""
    return sine(1.0, 1.0) + sine(1.0, 2.3)


@dataclass(frozen=True)
class OutputRun:
    """One level on one plant."""

    plant: str
    level: str
    result: OutputResult

    def summary(self) -> Dict[str, Any]:
        """The table row: the 2 % band time and final error of the coefficients, and (with
        control) the output error's largest value over the last 10 s and its ISE."""
        result, metrics = self.result, self.result.metrics
        band = metrics.parameter_convergence_time
        row: Dict[str, Any] = {
            "plant": self.plant,
            "level": self.level,
            "coefficients in 2 % band": "never" if np.isnan(band) else f"{band:.1f} s",
            "final coefficient error": f"{metrics.final_parameter_error:.2g}",
        }
        if result.output_error is not None:
            late = np.abs(result.output_error[result.time >= result.time[-1] - 10.0]).max()
            row["max abs(y − y_m), last 10 s"] = f"{late:.2g}"
            row["ISE of y − y_m"] = f"{metrics.ise:.3g}"
        return row


def _scenario(plant: TransferFunction, reference: Any, controller: Any, t_final: float) -> Scenario:
    return Scenario(
        plant=TransferFunctionPlant(*plant),
        reference=reference,
        controller=controller,
        reference_input=excitation(),
        t_final=t_final,
        dt=1e-3,
        record_every=50,
    )


def _best(
    make: Callable[[float], Any], gains: Sequence[float], run_scenario: Callable[[Any], Any]
) -> Tuple[float, OutputResult]:
    """The run at the best of ``gains`` (the earliest 2 % band time of the coefficients, else the
    smallest final coefficient error; diverged runs are skipped): (gain, result)."""
    best: Any = None
    for gain in gains:
        result = run_scenario(make(gain))
        if not isinstance(result, OutputResult) or not result.success:
            continue
        band = result.metrics.parameter_convergence_time
        key = (bool(np.isnan(band)), result.metrics.final_parameter_error if np.isnan(band) else band)
        if best is None or key < best[0]:
            best = (key, gain, result)
    if best is None:
        raise RuntimeError(f"every gain of {tuple(gains)} diverged")
    return best[1], best[2]


def _compare(control: bool, t_final: float, backend: str, cases: Sequence[str]) -> List[OutputRun]:
    runs = []
    for name in cases:
        case = OUTPUT_PLANTS[name]
        plant = case.plant if control else case.stable_plant
        reference = OutputReferenceModel(*case.reference) if control else None

        def simulate(controller: Any) -> Any:
            scenario = _scenario(plant, reference, controller, t_final)  # noqa: B023
            return run(scenario, backend=backend, raise_on_failure=False)

        def second_level(gain: float) -> OutputSecondLevel:
            return OutputSecondLevel(
                models=list(case.models),  # noqa: B023
                alpha_gain=gain,
                estimator=Forgetting(FORGETTING),
                control=control,
            )

        def first_level(gain: float) -> OutputIndirectMRAC:
            return OutputIndirectMRAC(case.centroid, gamma=gain, control=control)  # noqa: B023

        gain, result = _best(second_level, SECOND_LEVEL_GAINS, simulate)
        runs.append(OutputRun(name, f"second level, N = {len(case.models)} fixed, γ_α = {gain:g}", result))
        gain, result = _best(first_level, case.first_level_gains, simulate)
        runs.append(OutputRun(name, f"first level, γ = {gain:g}", result))
    return runs


def output_comparison(
    t_final: float = 120.0, backend: str = "rust", cases: Sequence[str] = tuple(OUTPUT_PLANTS)
) -> List[OutputRun]:
    """Identification and control at once on the unstable plants: second level, then first
    level at its best gain, per plant."""
    return _compare(True, t_final, backend, cases)


def identification_comparison(
    t_final: float = 120.0, backend: str = "rust", cases: Sequence[str] = tuple(OUTPUT_PLANTS)
) -> List[OutputRun]:
    """Identification only (u = r) on the stable mirror images of the plants."""
    return _compare(False, t_final, backend, cases)


def output_table(runs: Sequence[OutputRun]) -> str:
    """A Markdown table of :meth:`OutputRun.summary` rows."""
    return markdown_table([r.summary() for r in runs])
