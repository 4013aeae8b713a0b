"""The NumPy reference of output-feedback adaptation (mmac.reference_output) checked on its own:
the identity y = theta*^T omega, identification, control, the matching equations, time stepping,
recording and failures (docs/output-feedback.md has the equations).

Scenarios are SimpleNamespace objects with the attributes mmac.reference_output.simulate reads.
The plants: relative degree 1, W_p = 2(s + 3)/(s^2 -+ s + 2), and relative degree 2,
W_p = 1.5/(s^2 -+ 2s + 3) (unstable with the minus sign, stable with the plus), r = sin t +
sin 2.3t. The banks hold N = n + m + 2 models around the plant whose true weights alpha* are
not uniform, so alpha starts away from them.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

import mmac
from mmac import reference_output as ro
from mmac import signals as sig
from mmac.model.transfer import (
    OutputIndirectMRAC,
    OutputReferenceModel,
    OutputSecondLevel,
    TransferFunctionPlant,
    default_filter,
)

TF = Tuple[Tuple[float, ...], Tuple[float, ...]]

RD1_UNSTABLE: TF = ((2.0, 6.0), (1.0, -1.0, 2.0))  # 2(s + 3) / (s^2 - s + 2)
RD1_STABLE: TF = ((2.0, 6.0), (1.0, 1.0, 2.0))  # 2(s + 3) / (s^2 + s + 2)
RD1_REFERENCE: TF = ((3.0, 3.0), (1.0, 3.0, 3.0))  # 3(s + 1) / (s^2 + 3s + 3), W_m(0) = 1
RD2_UNSTABLE: TF = ((1.5,), (1.0, -2.0, 3.0))  # 1.5 / (s^2 - 2s + 3)
RD2_STABLE: TF = ((1.5,), (1.0, 2.0, 3.0))  # 1.5 / (s^2 + 2s + 3)
RD2_REFERENCE: TF = ((4.0,), (1.0, 2.0, 4.0))  # 4 / (s^2 + 2s + 4), W_m(0) = 1
REFERENCE_OF = {RD1_UNSTABLE: RD1_REFERENCE, RD2_UNSTABLE: RD2_REFERENCE}


def reference_input() -> sig.Signal:
    """r = sin t + sin 2.3t: rich enough for the 4 (3) unknowns of the plants."""
    return sig.sine(1.0, 1.0) + sig.sine(1.0, 2.3)


def scenario(
    plant: Any,
    controller: Any,
    reference: Optional[OutputReferenceModel] = None,
    t_final: float = 10.0,
    dt: float = 1e-2,
    record_every: int = 1,
    method: str = "rk4",
    divergence_bound: float = 1e8,
    r: Optional[sig.Signal] = None,
) -> SimpleNamespace:
    return SimpleNamespace(
        plant=plant,
        reference=reference,
        controller=controller,
        reference_input=reference_input() if r is None else r,
        t_final=t_final,
        dt=dt,
        record_every=record_every,
        method=method,
        parameter_tolerance=0.05,
        tracking_tolerance=0.05,
        divergence_bound=divergence_bound,
    )


def coefficients(tf: TF) -> np.ndarray:
    """c = [numerator; denominator[1:]] (n + m + 1,), highest power first."""
    return np.concatenate([tf[0], tf[1][1:]])


def transfer_function(c: np.ndarray, m: int) -> TF:
    """The inverse of ``coefficients``: (numerator (m + 1,), monic denominator)."""
    return tuple(float(v) for v in c[: m + 1]), (1.0, *(float(v) for v in c[m + 1 :]))


def bank(tf: TF, scale: float = 2.0, shift: float = 0.1) -> List[TF]:
    """N = n + m + 2 models c_p + scale (v_i - shift), v_i the vertices e_1, ..., e_{n+m+1}, 0:
    affinely independent, alpha* = (shift, ..., shift, 1 - (N - 1) shift). The last model (the
    e_N of e_tilde_i = e_i - e_N) is the vertex 0, so that the directions theta_i - theta_N are
    orthogonal and M is no worse conditioned than the regressor's Gram matrix."""
    c_p = coefficients(tf)
    k = c_p.size
    vertices = np.vstack([np.eye(k), np.zeros(k)])
    return [transfer_function(c_p + scale * (v - shift), len(tf[0]) - 1) for v in vertices]


def alpha_star(models: Sequence[TF], tf: TF) -> np.ndarray:
    """The true weights: least squares of [c_1 ... c_N; 1 ... 1] alpha = [c_p; 1]."""
    matrix = np.vstack([np.array([coefficients(model) for model in models]).T, np.ones(len(models))])
    alpha, *_ = np.linalg.lstsq(matrix, np.append(coefficients(tf), 1.0), rcond=None)
    residual = matrix @ alpha - np.append(coefficients(tf), 1.0)
    assert np.linalg.norm(residual) < 1e-12 and np.linalg.matrix_rank(matrix) == len(models)
    return np.asarray(alpha)


def relative_coefficient_error(result: Dict[str, Any]) -> np.ndarray:
    """||c_hat - c_p|| / ||c_p|| at every recorded time."""
    identified = np.hstack([result["identified_numerator"], result["identified_denominator"][:, 1:]])
    plant = np.hstack([result["plant_numerator"], result["plant_denominator"][:, 1:]])
    return np.asarray(np.linalg.norm(identified - plant, axis=1) / np.linalg.norm(plant, axis=1))


def window(result: Dict[str, Any], name: str, start: float, stop: float) -> float:
    """max |result[name]| over start <= t <= stop."""
    t = result["time"]
    return float(np.max(np.abs(result[name][(t >= start) & (t <= stop)])))


def test_the_plants_are_as_described() -> None:
    """Minimum phase everywhere; the 'unstable' plants have right half plane poles, the stable
    ones and the reference models none; the reference models have the plants' relative degree."""
    for tf in (RD1_UNSTABLE, RD1_STABLE, RD2_UNSTABLE, RD2_STABLE, RD1_REFERENCE, RD2_REFERENCE):
        assert np.all(np.roots(tf[0]).real < 0.0)
    for tf in (RD1_UNSTABLE, RD2_UNSTABLE):
        assert np.max(np.roots(tf[1]).real) > 0.0
    for tf in (RD1_STABLE, RD2_STABLE, RD1_REFERENCE, RD2_REFERENCE):
        assert np.max(np.roots(tf[1]).real) < 0.0
    for plant, reference in REFERENCE_OF.items():
        assert len(plant[1]) - len(plant[0]) == len(reference[1]) - len(reference[0])


# --------------------------------------------------------------------------- 1. the identity


@pytest.mark.parametrize("plant_tf", [RD1_STABLE, RD2_STABLE], ids=["rd1", "rd2"])
@pytest.mark.parametrize(
    "estimator", ["differential", mmac.Forgetting(0.0)], ids=["differential", "forgetting"]
)
def test_identity_y_equals_theta_star_omega(plant_tf: TF, estimator: Any) -> None:
    """With fixed models weighted by alpha*, theta_hat = theta* and theta_hat^T omega - y stays
    at rounding level (zero initial states: epsilon = 0); alpha does not move, since
    sum_i alpha*_i e_i = 0 leaves the alpha law without a drive."""
    models = bank(plant_tf)
    weights = alpha_star(models, plant_tf)
    assert np.ptp(weights) > 0.4  # alpha* is far from the uniform start of the other tests
    controller = OutputSecondLevel(
        models=models, adaptive=False, alpha_gain=10.0, alpha0=weights, estimator=estimator, control=False
    )
    result = ro.simulate(scenario(TransferFunctionPlant(*plant_tf), controller, t_final=10.0))
    assert result["success"] and result["message"] == "completed"
    assert result["y_m"] is None and result["output_error"] is None
    y_max = np.max(np.abs(result["y"]))
    assert y_max > 0.1
    assert np.max(np.abs(result["prediction_error"])) <= 1e-9 * y_max
    assert np.max(np.abs(result["alpha"] - weights)) <= 1e-9
    theta_star = ro.parameter_vector(*plant_tf)
    np.testing.assert_allclose(result["theta_hat"], np.tile(theta_star, (result["time"].size, 1)), atol=1e-10)
    assert np.max(relative_coefficient_error(result)) <= 1e-10


def test_parameter_vector_and_its_inverse() -> None:
    """theta* = [b_0 .. b_{n-1}; lambda - a] (lowest first, zeros above degree m), and back."""
    lam = (1.0, 5.0, 6.0)  # (s + 2)(s + 3)
    theta = ro.parameter_vector((1.5,), (1.0, 2.0, 3.0), lam)
    np.testing.assert_array_equal(theta, [1.5, 0.0, 6.0 - 3.0, 5.0 - 2.0])
    numerator, denominator = ro.transfer_function_of(theta, 0, lam)
    np.testing.assert_array_equal(numerator, [1.5])
    np.testing.assert_array_equal(denominator, [1.0, 2.0, 3.0])
    default = ro.parameter_vector((2.0, 6.0), (1.0, -1.0, 2.0))  # Lambda = (s + 2)^2
    np.testing.assert_array_equal(default, [6.0, 2.0, 4.0 - 2.0, 4.0 + 1.0])


# --------------------------------------------------------------------------- 2. identification


@functools.cache
def identification_run(kind: str) -> Dict[str, Any]:
    """Identification only (u = r) of the stable relative degree 1 plant over 40 s."""
    models = bank(RD1_STABLE)
    if kind == "fixed":
        controller: Any = OutputSecondLevel(
            models=models, adaptive=False, alpha_gain=5.0, estimator=mmac.Forgetting(0.0), control=False
        )
    elif kind == "adaptive":
        controller = OutputSecondLevel(
            models=models,
            adaptive=True,
            gamma=1.0,
            alpha_gain=5.0,
            estimator=mmac.Forgetting(0.0),
            control=False,
        )
    else:
        controller = OutputIndirectMRAC(initial=models[1], gamma=10.0, control=False)
    return ro.simulate(scenario(TransferFunctionPlant(*RD1_STABLE), controller, t_final=40.0))


def test_identification_with_fixed_models_converges() -> None:
    """Fixed models, forgetting factor sigma = 0: alpha -> alpha*, and the identified transfer
    function -> the plant's to 1e-10 relative by t = 40 s (measured: 6e-2, 9e-3,
    4e-5, 4e-9 at t = 0, 10, 20, 30 s and 9e-15 at 40 s)."""
    result = identification_run("fixed")
    assert result["success"]
    error = relative_coefficient_error(result)
    weights = alpha_star(bank(RD1_STABLE), RD1_STABLE)
    assert error[0] > 0.02
    assert error[-1] <= 1e-10
    assert np.max(np.abs(result["alpha"][-1] - weights)) <= 1e-10
    assert np.max(np.abs(result["alpha"][0] - weights)) > 0.3
    # The metrics state the same parameter error (absolute): ||c_hat - c_p|| at the end.
    c_p = coefficients(RD1_STABLE)
    assert result["metrics"]["final_parameter_error"] == pytest.approx(error[-1] * np.linalg.norm(c_p))


def test_identification_with_adaptive_models_converges() -> None:
    """Adaptive models (gamma = 1) under the same alpha law: theta_hat converges to theta* too
    (measured: 6e-2, 1e-2, 7e-5, 2e-8 at t = 0, 10, 20, 30 s and 2e-13 at 40 s)."""
    result = identification_run("adaptive")
    assert result["success"]
    error = relative_coefficient_error(result)
    assert error[-1] <= 1e-9
    assert error[-1] <= 1e-7 * error[0]
    # The models moved: they adapt.
    assert np.max(np.abs(result["theta_models"][-1] - result["theta_models"][0])) > 0.1


def test_identification_with_one_adaptive_model_converges() -> None:
    """First level identification (OutputIndirectMRAC, control=False): one normalized gradient
    model, far slower than the bank with memory (the regressor's Gram matrix has condition
    number ~170 for this r): measured relative error 0.27, 0.22, 0.17 at t = 0, 20, 40 s and
    |prediction error| 0.22 over the first 5 s, 0.11 over the last."""
    result = identification_run("indirect")
    assert result["success"]
    assert result["alpha"].shape == (result["time"].size, 1) and np.all(result["alpha"] == 1.0)
    error = relative_coefficient_error(result)
    middle = error[np.searchsorted(result["time"], 20.0)]
    assert error[-1] <= 0.75 * error[0]
    assert error[-1] <= 0.9 * middle
    early, late = window(result, "prediction_error", 0.0, 5.0), window(result, "prediction_error", 35.0, 40.0)
    assert late <= 0.6 * early


# --------------------------------------------------------------------------- 3. control


def centroid(models: Sequence[TF]) -> TF:
    """The model of the uniform weights (theta is affine in the coefficients)."""
    return transfer_function(
        np.mean([coefficients(model) for model in models], axis=0), len(models[0][0]) - 1
    )


@functools.cache
def control_run(plant_tf: TF, kind: str) -> Dict[str, Any]:
    """Tracking by the unstable plant over 25 s from rest, the bank's weights uniform at first;
    ``kind`` is "frozen" (alpha_gain = 0: the initial controller kept), "forgetting",
    "differential" or "indirect" (one adaptive model starting at the bank's centroid)."""
    models = bank(plant_tf)
    controller: Any
    if kind == "indirect":
        controller = OutputIndirectMRAC(initial=centroid(models), gamma=30.0)
    else:
        estimator: Any = mmac.Forgetting(0.0) if kind == "forgetting" else "differential"
        gain = 0.0 if kind == "frozen" else 10.0
        controller = OutputSecondLevel(models=models, alpha_gain=gain, estimator=estimator)
    reference = OutputReferenceModel(*REFERENCE_OF[plant_tf])
    return ro.simulate(scenario(TransferFunctionPlant(*plant_tf), controller, reference, t_final=25.0))


#: (bound, factor_frozen, factor_early): the largest |y - y_m| allowed over the last 5 s, and the
#: factors by which it must be below the frozen initial controller's error over the same 5 s
#: and its own error over the first 5 s. Measured: rd1 frozen 0.21 late; forgetting 1e-9 late
#: (0.13 early), differential 0.012 (0.084), indirect 0.014 (0.091); rd2 frozen 1.4 late;
#: forgetting 6e-8 (0.61), differential 0.061 (0.52), indirect 0.079 (0.73).
CONTROL_BOUNDS = {
    (RD1_UNSTABLE, "forgetting"): (1e-5, 1e-4, 1e-4),
    (RD1_UNSTABLE, "differential"): (0.03, 0.15, 0.3),
    (RD1_UNSTABLE, "indirect"): (0.03, 0.15, 0.35),
    (RD2_UNSTABLE, "forgetting"): (1e-5, 1e-4, 1e-4),
    (RD2_UNSTABLE, "differential"): (0.15, 0.15, 0.3),
    (RD2_UNSTABLE, "indirect"): (0.2, 0.15, 0.3),
}


@pytest.mark.parametrize("plant_tf", [RD1_UNSTABLE, RD2_UNSTABLE], ids=["rd1", "rd2"])
@pytest.mark.parametrize("kind", ["forgetting", "differential", "indirect"])
def test_control_tracks_the_reference_model(plant_tf: TF, kind: str) -> None:
    """The unstable plant follows W_m: |y - y_m| over the last 5 s is small and well below both
    the error of the frozen initial controller and the error over the first 5 s."""
    result = control_run(plant_tf, kind)
    frozen = control_run(plant_tf, "frozen")
    assert result["success"] and frozen["success"]
    late, early = window(result, "output_error", 20.0, 25.0), window(result, "output_error", 0.0, 5.0)
    late_frozen = window(frozen, "output_error", 20.0, 25.0)
    bound, factor_frozen, factor_early = CONTROL_BOUNDS[(plant_tf, kind)]
    assert late <= bound, (late, early, late_frozen)
    assert late <= factor_frozen * late_frozen, (late, early, late_frozen)
    assert late <= factor_early * early, (late, early, late_frozen)
    np.testing.assert_allclose(result["output_error"], result["y"] - result["y_m"], rtol=0, atol=0)
    # y_m is the reference model's own output: nonzero, bounded.
    assert 0.3 < np.max(np.abs(result["y_m"])) < 3.0


# --------------------------------------------------------------------------- 4. matching


def closed_loop(plant_tf: TF, reference_tf: TF, control_filter: Optional[Sequence[float]] = None) -> Any:
    """y/r of the plant under the matching controller, by polynomial arithmetic (lowest first):
    ``(Lambda_c - theta_1) u = (theta_2 + theta_3 Lambda_c) y + c_0 Lambda_c r`` and
    ``R_p y = k_p Z_p u`` give y/r = c_0 k_p Z_p Lambda_c / [(Lambda_c - theta_1) R_p -
    k_p Z_p (theta_2 + theta_3 Lambda_c)]."""
    theta_1, theta_2, theta_3, c_0 = ro.matching_parameters(*plant_tf, *reference_tf, control_filter)
    n = len(plant_tf[1]) - 1
    q_m = len(reference_tf[0]) - 1
    k_m = reference_tf[0][0]
    lambda_0 = np.array(default_filter(n - 1 - q_m) if control_filter is None else control_filter)[::-1]
    lambda_c = P.polymul(lambda_0, np.array(reference_tf[0])[::-1] / k_m)
    kz, r_p = np.array(plant_tf[0])[::-1], np.array(plant_tf[1])[::-1]
    numerator = c_0 * P.polymul(kz, lambda_c)
    denominator = P.polysub(
        P.polymul(P.polysub(lambda_c, theta_1), r_p), P.polymul(kz, P.polyadd(theta_2, theta_3 * lambda_c))
    )
    return numerator, denominator, lambda_0, (theta_1, theta_2, theta_3, c_0)


DOC_PLANT: TF = ((2.0, 6.0), (1.0, -1.0, 2.0, 5.0))  # 2(s + 3)/(s^3 - s^2 + 2s + 5)
DOC_REFERENCE: TF = ((4.0, 8.0), tuple(float(c) for c in np.poly([-1.0, -2.0, -5.0])))


@pytest.mark.parametrize(
    "plant_tf, reference_tf, control_filter",
    [
        (RD1_UNSTABLE, RD1_REFERENCE, None),
        (RD2_UNSTABLE, RD2_REFERENCE, None),
        (RD2_UNSTABLE, RD2_REFERENCE, (1.0, 7.0)),
        (DOC_PLANT, DOC_REFERENCE, (1.0, 6.0)),
    ],
    ids=["rd1", "rd2", "rd2-lambda0", "docs-example"],
)
def test_matching_equations_give_the_reference_model(
    plant_tf: TF, reference_tf: TF, control_filter: Optional[Sequence[float]]
) -> None:
    """The closed loop of the true plant and the matching controller is W_m exactly: its
    denominator is Z_p Lambda_0 R_m (Z_p cancelled) and its numerator k_m Z_p Lambda_0 Z_m."""
    numerator, denominator, lambda_0, (_, _, _, c_0) = closed_loop(plant_tf, reference_tf, control_filter)
    k_p = plant_tf[0][0]
    z_p = np.array(plant_tf[0])[::-1] / k_p
    k_m = reference_tf[0][0]
    z_m = np.array(reference_tf[0])[::-1] / k_m
    r_m = np.array(reference_tf[1])[::-1]
    assert c_0 == pytest.approx(k_m / k_p, rel=1e-15)
    expected_denominator = P.polymul(P.polymul(z_p, lambda_0), r_m)
    expected_numerator = k_m * P.polymul(P.polymul(z_p, lambda_0), z_m)
    scale = np.max(np.abs(expected_denominator))
    np.testing.assert_allclose(denominator, expected_denominator, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(numerator, expected_numerator, rtol=0, atol=1e-10 * scale)
    # Cross-multiplied: N R_m - k_m Z_m D = 0.
    cross = P.polysub(P.polymul(numerator, r_m), P.polymul(k_m * z_m, denominator))
    assert np.max(np.abs(cross)) <= 1e-10 * scale * np.max(np.abs(r_m))


def test_matching_of_the_documented_example() -> None:
    """docs/output-feedback.md: Lambda_0 = s + 6 gives Q = s + 15 for its third order plant; the
    controller's polynomials follow (theta_1 = Lambda_c - Z_p Q, P = (Q R_p - Lambda_0 R_m)/k_p)."""
    theta_1, theta_2, theta_3, c_0 = ro.matching_parameters(*DOC_PLANT, *DOC_REFERENCE, (1.0, 6.0))
    lambda_c = P.polymul([6.0, 1.0], [2.0, 1.0])  # Lambda_0 Z_m = (s + 6)(s + 2)
    q = np.array([15.0, 1.0])
    z_p = np.array([3.0, 1.0])
    np.testing.assert_allclose(theta_1, P.polysub(lambda_c, P.polymul(z_p, q))[:2], rtol=1e-14)
    p = P.polysub(
        P.polymul(q, np.array(DOC_PLANT[1])[::-1]), P.polymul([6.0, 1.0], np.array(DOC_REFERENCE[1])[::-1])
    )
    p = p[:3] / 2.0
    assert theta_3 == pytest.approx(p[2], rel=1e-14)
    np.testing.assert_allclose(theta_2, p[:2] - theta_3 * lambda_c[:2], rtol=1e-14)
    assert c_0 == 2.0


@pytest.mark.parametrize("plant_tf", [RD1_UNSTABLE, RD2_UNSTABLE], ids=["rd1", "rd2"])
def test_matched_controller_tracks_exactly(plant_tf: TF) -> None:
    """With the bank's weights held at alpha*, the simulated controller is the matching one: from
    rest, y = W_m r and y - y_m stays at rounding level, for the unstable plants."""
    models = bank(plant_tf)
    controller = OutputSecondLevel(models=models, alpha0=alpha_star(models, plant_tf), alpha_gain=0.0)
    reference = OutputReferenceModel(*REFERENCE_OF[plant_tf])
    result = ro.simulate(scenario(TransferFunctionPlant(*plant_tf), controller, reference, t_final=10.0))
    assert result["success"]
    y_max = np.max(np.abs(result["y_m"]))
    assert y_max > 0.3
    assert np.max(np.abs(result["output_error"])) <= 1e-9 * y_max
    assert result["metrics"]["max_tracking_error"] <= 1e-9 * y_max


# --------------------------------------------------------------------------- 5. stepping, records, failures


def short_control(method: str = "rk4", dt: float = 1e-2, record_every: int = 1, t_final: float = 5.0) -> Any:
    models = bank(RD1_UNSTABLE)
    controller = OutputSecondLevel(models=models, alpha_gain=10.0, estimator=mmac.Forgetting(0.1))
    reference = OutputReferenceModel(*RD1_REFERENCE)
    return scenario(
        TransferFunctionPlant(*RD1_UNSTABLE),
        controller,
        reference,
        t_final=t_final,
        dt=dt,
        method=method,
        record_every=record_every,
    )


def test_euler_and_rk4_differ_and_rk4_converges() -> None:
    """Euler and RK4 give different runs; RK4 moves far less than Euler when dt is halved."""
    rk4 = ro.simulate(short_control("rk4"))
    euler = ro.simulate(short_control("euler"))
    rk4_fine = ro.simulate(short_control("rk4", dt=5e-3, record_every=2))
    assert rk4["success"] and euler["success"] and rk4_fine["success"]
    assert rk4["stats"]["rhs_evaluations"] == 4 * rk4["stats"]["steps"] == 4 * 500
    assert euler["stats"]["rhs_evaluations"] == euler["stats"]["steps"] == 500
    np.testing.assert_allclose(rk4_fine["time"], rk4["time"], rtol=0, atol=1e-12)
    euler_gap = np.max(np.abs(euler["y"] - rk4["y"]))
    rk4_gap = np.max(np.abs(rk4_fine["y"] - rk4["y"]))
    assert 1e-4 < euler_gap < 0.1
    assert rk4_gap < 1e-3 * euler_gap
    assert np.max(np.abs(euler["alpha"] - rk4["alpha"])) > 1e-6


def test_record_every_decimates() -> None:
    """record_every = 7 over 100 steps records t = 0, 7 dt, ..., 98 dt and the last step, the
    same values as the full record at those steps; the metrics use every step either way."""
    full = ro.simulate(short_control(t_final=1.0))
    sparse = ro.simulate(short_control(t_final=1.0, record_every=7))
    steps = [*range(0, 100, 7), 100]
    np.testing.assert_allclose(sparse["time"], np.array(steps) * 1e-2, rtol=0, atol=1e-15)
    for name in (
        "x_p y u y_m output_error prediction_error alpha theta_hat theta_models identified_numerator "
        "identified_denominator plant_numerator plant_denominator"
    ).split():
        assert sparse[name].shape[0] == len(steps)
        np.testing.assert_array_equal(sparse[name], full[name][steps], err_msg=name)
    assert full["time"].size == 101
    assert sparse["metrics"] == full["metrics"]


def test_a_divergence_is_reported_with_its_part() -> None:
    """A huge alpha gain makes the weights blow up: the run stops at the first step whose state
    leaves the bound, names the component and keeps the last good state as the last record."""
    models = bank(RD1_STABLE)
    controller = OutputSecondLevel(models=models, alpha_gain=1e7, control=False)
    result = ro.simulate(
        scenario(TransferFunctionPlant(*RD1_STABLE), controller, t_final=5.0, divergence_bound=1e6)
    )
    assert not result["success"]
    failure = result["failure"]
    assert failure["part"].startswith("alpha[")
    assert abs(failure["value"]) > 1e6 or not np.isfinite(failure["value"])
    assert 0.0 < failure["time"] < 5.0
    steps = result["stats"]["steps"]
    assert failure["time"] == pytest.approx((steps + 1) * 1e-2, rel=1e-12)
    assert result["time"][-1] == pytest.approx(steps * 1e-2, rel=1e-12)
    assert np.all(np.abs(result["alpha"][-1]) <= 1e6)
    assert result["message"].startswith(f"simulation diverged at t = {failure['time']}: {failure['part']} = ")
    assert "divergence bound" in result["message"] or "non-finite" in result["message"]
    assert np.isnan(result["metrics"]["parameter_convergence_time"])


def test_an_unstable_plant_without_control_diverges_in_x_p() -> None:
    """u = r on the unstable plant: x_p grows like e^(t/2) and crosses the bound first."""
    controller = OutputSecondLevel(models=bank(RD1_UNSTABLE), alpha_gain=1.0, control=False)
    plant = TransferFunctionPlant(*RD1_UNSTABLE)
    result = ro.simulate(scenario(plant, controller, t_final=40.0, divergence_bound=1e3))
    assert not result["success"]
    failure = result["failure"]
    assert failure["part"] in ("x_p[0]", "x_p[1]")
    assert result["message"] == (
        f"simulation diverged at t = {failure['time']}: {failure['part']} = {failure['value']} "
        f"(|value| exceeds the divergence bound {1e3:e})"
    )
    assert 5.0 < failure["time"] < 40.0
    assert np.max(np.abs(result["x_p"])) <= 1e3


def test_state_layout_names() -> None:
    """The parts in order: x_p, x_m, filter_u, filter_y, control_filter_u, control_filter_y,
    theta_models, alpha, forgetting_M (upper triangle by rows), forgetting_v."""
    layout = ro._Layout(n=2, p_m=2, control=True, n_models=4, memory=True)
    names = [layout.describe(i) for i in range(layout.dim)]
    expected = (
        ["x_p[0]", "x_p[1]", "x_m[0]", "x_m[1]", "filter_u[0]", "filter_u[1]", "filter_y[0]", "filter_y[1]"]
        + ["control_filter_u[0]", "control_filter_y[0]"]
        + [f"theta_models[{i}][{j}]" for i in range(4) for j in range(4)]
        + ["alpha[0]", "alpha[1]", "alpha[2]"]
        + ["forgetting_M[0][0]", "forgetting_M[0][1]", "forgetting_M[0][2]", "forgetting_M[1][1]"]
        + [
            "forgetting_M[1][2]",
            "forgetting_M[2][2]",
            "forgetting_v[0]",
            "forgetting_v[1]",
            "forgetting_v[2]",
        ]
    )
    assert names == expected
    identification = ro._Layout(n=2, p_m=2, control=False, n_models=1, memory=False)
    assert [identification.describe(i) for i in range(identification.dim)] == [
        "x_p[0]",
        "x_p[1]",
        "filter_u[0]",
        "filter_u[1]",
        "filter_y[0]",
        "filter_y[1]",
        *(f"theta_models[0][{j}]" for j in range(4)),
    ]


# --------------------------------------------------------------------------- details


def test_gain_projection_keeps_the_sign_and_the_bound() -> None:
    """The k entry theta[m] of an adaptive model: clamped to s k_min at t = 0 when it starts with
    |k| < k_min, and held there while the gradient pushes it towards the plant's smaller
    gain (here s = -1: a plant with negative k_p)."""
    plant_tf: TF = ((-0.2, -0.6), (1.0, 1.0, 2.0))  # -0.2(s + 3)/(s^2 + s + 2)
    initial: TF = ((-0.5, -0.6), (1.0, 1.0, 2.0))
    controller = OutputIndirectMRAC(initial=initial, gamma=20.0, control=False, min_gain=1.0)
    result = ro.simulate(scenario(TransferFunctionPlant(*plant_tf), controller, t_final=10.0))
    assert result["success"]
    k = result["theta_models"][:, 0, 1]  # m = 1
    assert k[0] == -1.0  # clamped from -0.5
    assert np.all(k <= -1.0)
    assert np.sum(k == -1.0) > 0.5 * k.size  # it sits on the bound most of the time
    # Without the bound the same law takes the gain to the plant's.
    free = OutputIndirectMRAC(initial=initial, gamma=20.0, control=False, min_gain=0.01)
    k_free = ro.simulate(scenario(TransferFunctionPlant(*plant_tf), free, t_final=10.0))["theta_models"][
        :, 0, 1
    ]
    assert k_free[0] == -0.5 and np.max(k_free) > -0.5


def test_gain_projection_gates_the_rate_at_the_bound() -> None:
    """In the derivative: the k entry's rate is zeroed while s theta[m] <= k_min and s rate < 0,
    kept when it points inwards or the entry is inside the bound; the other entries keep the
    gradient law -gamma e omega / m^2 (plant with s = -1)."""
    plant_tf: TF = ((-0.2, -0.6), (1.0, 1.0, 2.0))
    controller = OutputIndirectMRAC(
        initial=((-0.5, -0.6), (1.0, 1.0, 2.0)), gamma=20.0, control=False, min_gain=1.0
    )
    setting = scenario(TransferFunctionPlant(*plant_tf), controller, t_final=0.01)
    signals = ro._Signals(setting, 1)
    system = ro._ClosedLoop(setting, signals)
    layout = system.layout
    omega = np.array([0.3, -0.2, 0.1, 0.4])
    rates = {}
    for k in (-1.0, -1.5):
        for error in (1.0, -1.0):
            x = system.initial_state(np.zeros(2))
            x[layout.theta_models.start + 1] = k
            x[layout.w_u], x[layout.w_y] = omega[:2], omega[2:]
            theta = x[layout.theta_models]
            x[layout.x_p] = [(float(theta @ omega) - error) / -0.6, 0.0]  # y = theta^T omega - e
            raw = -20.0 * error * omega / (1.0 + omega @ omega)
            rate = system.derivative(signals.at_step(0), x)[layout.theta_models]
            rates[(k, error)] = rate
            np.testing.assert_allclose(rate[[0, 2, 3]], raw[[0, 2, 3]], rtol=1e-14)
            outwards = k == -1.0 and -raw[1] < 0.0
            assert rate[1] == (0.0 if outwards else pytest.approx(raw[1], rel=1e-14)), (k, error)
    assert rates[(-1.0, 1.0)][1] == 0.0 or rates[(-1.0, -1.0)][1] == 0.0  # one of the two points outwards
    assert rates[(-1.5, 1.0)][1] != 0.0 and rates[(-1.5, -1.0)][1] != 0.0


def test_default_min_gain_is_a_tenth_of_the_smallest_model_gain() -> None:
    """min_gain None: 0.1 min_i |k_i| over the models (OutputIndirectMRAC: its initial estimate);
    an adaptive model starting below the bound is clamped at t = 0, a fixed one (or one with
    gamma = 0) is not."""
    models: List[TF] = [
        ((2.0, 6.0), (1.0, 1.0, 2.0)),
        ((0.1, 6.0), (1.0, 1.0, 2.0)),
        ((3.0, 5.0), (1.0, 2.0, 2.0)),
    ]
    controller = OutputSecondLevel(models=models, adaptive=[True, False, True], control=False)
    result = ro.simulate(scenario(TransferFunctionPlant(*RD1_STABLE), controller, t_final=0.1))
    k = result["theta_models"][0, :, 1]
    np.testing.assert_array_equal(k, [2.0, 0.1, 3.0])  # none below 0.1 * 0.1 = 0.01
    setting = scenario(TransferFunctionPlant(*RD1_STABLE), controller)
    assert ro._ClosedLoop(setting, ro._Signals(setting, 1)).k_min == pytest.approx(0.01, rel=1e-15)
    single = scenario(
        TransferFunctionPlant(*RD1_STABLE), OutputIndirectMRAC(initial=models[2], control=False)
    )
    assert ro._ClosedLoop(single, ro._Signals(single, 1)).k_min == pytest.approx(0.3, rel=1e-15)
    low = OutputSecondLevel(models=models, adaptive=[True, False, True], control=False, min_gain=0.5)
    k_low = ro.simulate(scenario(TransferFunctionPlant(*RD1_STABLE), low, t_final=0.1))["theta_models"][
        0, :, 1
    ]
    np.testing.assert_array_equal(k_low, [2.0, 0.1, 3.0])  # fixed models are not clamped
    mixed = OutputSecondLevel(models=models[::-1], adaptive=[True, True, False], control=False, min_gain=0.5)
    k_mixed = ro.simulate(scenario(TransferFunctionPlant(*RD1_STABLE), mixed, t_final=0.1))["theta_models"][
        0, :, 1
    ]
    np.testing.assert_array_equal(k_mixed, [3.0, 0.5, 2.0])
    # An "adaptive" model with gamma = 0 does not adapt: it is not clamped either.
    still = OutputSecondLevel(models=models[::-1], adaptive=True, gamma=0.0, control=False, min_gain=0.5)
    k_still = ro.simulate(scenario(TransferFunctionPlant(*RD1_STABLE), still, t_final=0.1))["theta_models"]
    np.testing.assert_array_equal(k_still[:, :, 1], np.tile([3.0, 0.1, 2.0], (k_still.shape[0], 1)))


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("plant_tf", [RD1_UNSTABLE, RD2_UNSTABLE], ids=["rd1", "rd2"])
def test_controller_uses_the_projected_gain(plant_tf: TF, sign: float) -> None:
    """Certainty equivalence with k_hat = s max(s b_hat_m, k_min): an estimate whose gain is
    below the bound (b_hat_m = 0.05 s, k_min = 0.5) is controlled as the plant k_hat Z_hat /
    R_hat with Z_hat monic (Z_hat_j = b_hat_j / k_hat below the leading 1), recomputed here by
    hand: u = theta_1^T v_u + theta_2^T v_y + theta_3 y + c_0 r."""
    reference_tf = REFERENCE_OF[plant_tf]
    numerator = tuple(sign * c for c in plant_tf[0])
    model: TF = ((0.05 * sign, *numerator[1:]), plant_tf[1])
    controller = OutputIndirectMRAC(initial=model, min_gain=0.5)
    setting = scenario(
        TransferFunctionPlant(numerator, plant_tf[1]), controller, OutputReferenceModel(*reference_tf)
    )
    system = ro._ClosedLoop(setting, ro._Signals(setting, 1))
    assert system.sign == sign and system.k_min == 0.5
    theta_hat = ro.parameter_vector(*model)
    n, m, q_m = 2, len(model[0]) - 1, len(reference_tf[0]) - 1
    x = np.zeros(system.layout.dim)
    v_u, v_y, y, r = 0.7, -0.4, 0.3, 0.9
    x[system.layout.v_u], x[system.layout.v_y] = v_u, v_y
    # By hand, lowest power first.
    k_hat = 0.5 * sign
    b = np.array(model[0])[::-1]
    z_hat = np.append(b[:m] / k_hat, 1.0)
    r_hat = np.array(model[1])[::-1]
    k_m = reference_tf[0][0]
    lambda_0 = np.array(default_filter(n - 1 - q_m))[::-1]
    lambda_c = P.polymul(lambda_0, np.array(reference_tf[0])[::-1] / k_m)
    q, remainder = P.polydiv(P.polymul(lambda_0, np.array(reference_tf[1])[::-1]), r_hat)
    theta_1 = lambda_c[0] - P.polymul(z_hat, q)[0]
    p = -np.append(remainder, np.zeros(2))[:2] / k_hat  # (Q R_hat - Lambda_0 R_m) / k_hat
    theta_3 = p[1]
    theta_2 = p[0] - theta_3 * lambda_c[0]
    expected = theta_1 * v_u + theta_2 * v_y + theta_3 * y + k_m / k_hat * r
    assert system.control_input(theta_hat, x, y, r) == pytest.approx(expected, rel=1e-13)
    # With a lower bound the estimate's own gain 0.05 s is used: another u.
    system.k_min = 0.01
    assert system.control_input(theta_hat, x, y, r) != pytest.approx(expected, rel=1e-3)


def test_input_disturbance_enters_the_plant_only() -> None:
    """d_u is added to u at the plant: the same y as a plant without it driven by r + d_u, while
    the recorded u (and the filter w_u) stay those of u = r."""
    d_u = sig.constant(0.5) + sig.sine(0.3, 0.7)
    controller = OutputSecondLevel(models=bank(RD1_STABLE), control=False)
    disturbed = ro.simulate(
        scenario(TransferFunctionPlant(*RD1_STABLE, input_disturbance=d_u), controller, t_final=5.0)
    )
    shifted = ro.simulate(
        scenario(TransferFunctionPlant(*RD1_STABLE), controller, t_final=5.0, r=reference_input() + d_u)
    )
    plain = ro.simulate(scenario(TransferFunctionPlant(*RD1_STABLE), controller, t_final=5.0))
    np.testing.assert_allclose(disturbed["y"], shifted["y"], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(disturbed["u"], plain["u"])
    np.testing.assert_allclose(disturbed["u"], reference_input()(disturbed["time"]), rtol=0, atol=1e-15)
    assert np.max(np.abs(disturbed["y"] - plain["y"])) > 0.1
    # The model of the undisturbed input-output relation no longer explains y.
    assert np.max(np.abs(disturbed["prediction_error"])) > 0.1


def test_time_varying_plant_is_recorded_at_each_time() -> None:
    """Coefficients given as signals are evaluated at the recorded times (and the stage times)."""
    a_0 = sig.constant(2.0) + sig.step(2.0, 1.0)  # R_p = s^2 + s + 2, then + 1 from t = 2
    plant = TransferFunctionPlant((2.0, 6.0), (1.0, 1.0, a_0), x0=[0.1, 0.0])
    controller = OutputSecondLevel(models=bank(RD1_STABLE), control=False)
    result = ro.simulate(scenario(plant, controller, t_final=4.0, record_every=10))
    t = result["time"]
    np.testing.assert_array_equal(result["plant_denominator"][:, 2], np.where(t >= 2.0, 3.0, 2.0))
    np.testing.assert_array_equal(result["plant_numerator"], np.tile([2.0, 6.0], (t.size, 1)))
    np.testing.assert_array_equal(result["x_p"][0], [0.1, 0.0])
    assert result["y"][0] == pytest.approx(0.6)


def test_metrics_follow_the_records() -> None:
    """Tracking: output_error with control, prediction_error without; the final values and the
    maximum agree with the full records."""
    control = ro.simulate(short_control(t_final=2.0))
    metrics = control["metrics"]
    assert metrics["final_tracking_error"] == pytest.approx(abs(control["output_error"][-1]), rel=1e-12)
    assert metrics["max_tracking_error"] == pytest.approx(np.max(np.abs(control["output_error"])), rel=1e-12)
    c_hat = np.concatenate([control["identified_numerator"][-1], control["identified_denominator"][-1, 1:]])
    assert metrics["final_parameter_error"] == pytest.approx(
        np.linalg.norm(c_hat - coefficients(RD1_UNSTABLE))
    )
    squared = control["output_error"] ** 2
    ise = float(np.sum(0.5 * np.diff(control["time"]) * (squared[1:] + squared[:-1])))
    assert metrics["ise"] == pytest.approx(ise, rel=1e-12)
    identification = ro.simulate(
        scenario(
            TransferFunctionPlant(*RD1_STABLE),
            OutputSecondLevel(models=bank(RD1_STABLE), control=False),
            t_final=2.0,
        )
    )
    assert identification["metrics"]["max_tracking_error"] == pytest.approx(
        np.max(np.abs(identification["prediction_error"])), rel=1e-12
    )
    assert set(control["stats"]) == {"steps", "rhs_evaluations", "wall_time"}
    assert control["log"] == [] and control["failure"] is None
