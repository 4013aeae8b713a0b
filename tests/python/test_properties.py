"""Hypothesis properties over random valid scenarios and signals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import mmac
from mmac import _core, reference
from mmac import signals as sig
from mmac.model import linalg

SETTINGS = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

finite = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False, allow_infinity=False)


@st.composite
def scenarios(draw):
    """A random valid scenario: n in 1..4, Hurwitz theta_m from random real or complex poles,
    plant theta within a box around theta_m, N = n + 1 models within 8 of theta_p whose hull
    contains theta_p (drawn through their barycentric weights), any controller, 200-500 steps."""
    n = draw(st.integers(1, 4))
    poles = []
    while len(poles) < n:
        real = -draw(st.floats(0.3, 4.0))
        if n - len(poles) >= 2 and draw(st.booleans()):
            imaginary = draw(st.floats(0.1, 3.0))
            poles += [complex(real, imaginary), complex(real, -imaginary)]
        else:
            poles.append(real)
    theta_m = -np.real(np.poly(poles))[::-1][:-1]
    assume(linalg.is_hurwitz(theta_m))
    theta_p = theta_m + np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    weights = np.array(draw(st.lists(st.floats(0.25, 1.0), min_size=n + 1, max_size=n + 1)))
    weights /= weights.sum()
    offsets = np.array(draw(st.lists(st.lists(finite, min_size=n, max_size=n), min_size=n, max_size=n)))
    offsets = offsets + 2.0 * np.eye(n)
    # A (nearly) singular set of offsets is a degenerate simplex, which SecondLevel refuses.
    assume(np.linalg.cond(offsets) < 1e6)
    models = theta_p + np.vstack([offsets, -(weights[:-1] @ offsets) / weights[-1]])
    # Far models make the alpha law stiff for RK4 at this dt (|lambda h| beyond its stability
    # region), which amplifies round-off past 1e-9 without any bug: keep the bank compact.
    assume(np.abs(models - theta_p).max() <= 8.0)
    kind = draw(st.sampled_from(["direct", "indirect", "fixed", "adaptive", "hybrid"]))
    gamma = draw(st.floats(0.0, 5.0))
    if kind == "direct":
        controller = mmac.DirectMRAC(k0=draw(st.lists(finite, min_size=n, max_size=n)), gamma=gamma)
    elif kind == "indirect":
        controller = mmac.IndirectMRAC(
            theta0=theta_p + np.array(draw(st.lists(finite, min_size=n, max_size=n))), gamma=gamma
        )
    else:
        adaptive = {"fixed": False, "adaptive": True, "hybrid": [i % 2 == 0 for i in range(n + 1)]}[kind]
        controller = mmac.SecondLevel(
            models=models, adaptive=adaptive, gamma=gamma, alpha_gain=draw(st.floats(0.0, 5.0))
        )
    plant_theta = [float(v) for v in theta_p]
    if draw(st.booleans()):
        component = draw(st.integers(0, n - 1))
        plant_theta[component] += draw(
            st.sampled_from(
                [
                    sig.sine(0.5, 2.0),
                    sig.square(0.5, 0.1),
                    sig.table([0.0, 0.3], [0.0, 1.0]),
                    sig.step(0.15, -1.0),
                ]
            )
        )
    steps = draw(st.integers(200, 500))
    record_every = draw(st.integers(1, 40))
    return mmac.Scenario(
        plant=mmac.Plant(theta=plant_theta, x0=draw(st.lists(finite, min_size=n, max_size=n))),
        reference=mmac.ReferenceModel(theta=theta_m),
        controller=controller,
        reference_input=sig.sine(draw(st.floats(0.0, 5.0)), draw(st.floats(0.1, 5.0))) + draw(finite),
        t_final=steps * 1e-3,
        dt=1e-3,
        record_every=record_every,
        method=draw(st.sampled_from(["rk4", "euler"])),
    )


@SETTINGS
@given(scenario=scenarios())
def test_rust_agrees_with_numpy_on_random_scenarios(helpers, scenario):
    both = helpers.run_both(scenario, raise_on_failure=False)
    helpers.assert_agree(both.rust, both.numpy, rtol=1e-9)


@SETTINGS
@given(scenario=scenarios())
def test_alpha_sums_to_one_and_theta_hat_is_the_weighted_model(scenario):
    result = mmac.simulate(scenario, raise_on_failure=False)
    if result.alpha is None:
        assert isinstance(scenario.controller, mmac.DirectMRAC)
        np.testing.assert_allclose(
            result.theta_hat,
            np.array(scenario.reference.theta) - result.k,
            rtol=0,
            atol=1e-12 * max(1.0, np.abs(scenario.reference.theta).max()),
        )
        return
    np.testing.assert_allclose(result.alpha.sum(axis=1), 1.0, rtol=0, atol=1e-12)
    weighted = np.einsum("ki,kij->kj", result.alpha, result.theta_models)
    scale = max(1.0, np.abs(result.theta_models).max() * np.abs(result.alpha).max())
    np.testing.assert_allclose(result.theta_hat, weighted, rtol=0, atol=1e-12 * scale)


@SETTINGS
@given(scenario=scenarios())
def test_record_grid_and_stats(scenario):
    """Completed runs record every ``record_every`` steps and the last; a run that diverges (some
    random banks are stiff for RK4 at this dt) records the same grid up to its last finite step."""
    result = mmac.simulate(scenario, raise_on_failure=False)
    steps, every = result.stats.steps, scenario.record_every
    if result.success:
        assert steps == scenario.n_steps
    else:
        assert steps < scenario.n_steps
        assert result.failure["time"] == pytest.approx((steps + 1) * scenario.dt, rel=1e-12)
    assert result.stats.rhs_evaluations == steps * (4 if scenario.method == "rk4" else 1)
    assert result.time.size == steps // every + 1 + (1 if steps % every else 0)
    assert result.time[-1] == pytest.approx(steps * scenario.dt, rel=1e-12, abs=0)


# --------------------------------------------------------------------------- signals


@st.composite
def signals(draw):
    """A random signal built with the public constructors and the algebra."""
    amplitude = st.floats(-10.0, 10.0)
    times = st.lists(st.floats(-5.0, 20.0), min_size=1, max_size=6, unique=True).map(sorted)

    def primitive():
        kind = draw(st.sampled_from(["constant", "sine", "cosine", "square", "step", "table", "piecewise"]))
        if kind == "constant":
            return sig.constant(draw(amplitude))
        if kind in ("sine", "cosine"):
            make = sig.sine if kind == "sine" else sig.cosine
            return make(draw(amplitude), draw(st.floats(0.0, 10.0)), draw(st.floats(-4.0, 4.0)))
        if kind == "square":
            return sig.square(draw(amplitude), draw(st.floats(0.05, 10.0)), draw(st.floats(-4.0, 4.0)))
        if kind == "step":
            return sig.step(draw(st.floats(-5.0, 20.0)), draw(amplitude))
        knots = draw(times)
        values = draw(st.lists(amplitude, min_size=len(knots), max_size=len(knots)))
        return (sig.table if kind == "table" else sig.piecewise)(knots, values)

    signal = primitive()
    for _ in range(draw(st.integers(0, 3))):
        signal = signal + primitive() if draw(st.booleans()) else signal - primitive()
    return signal


def _scale(signal):
    """A bound on |signal(t)|: offset plus the sum of |coefficient| * max|primitive|."""
    total = abs(signal.offset)
    for coefficient, primitive in signal.terms:
        peak = max(abs(v) for v in primitive.values) if hasattr(primitive, "values") else 1.0
        total += abs(coefficient) * peak
    return max(total, 1.0)


times_arrays = st.lists(st.floats(-10.0, 30.0), min_size=1, max_size=30).map(np.array)


@SETTINGS
@given(a=signals(), b=signals(), t=times_arrays)
def test_signal_sum_and_difference_evaluate_termwise(a, b, t):
    tolerance = 1e-13 * (_scale(a) + _scale(b))
    np.testing.assert_allclose((a + b)(t), a(t) + b(t), rtol=0, atol=tolerance)
    np.testing.assert_allclose((a - b)(t), a(t) - b(t), rtol=0, atol=tolerance)
    np.testing.assert_allclose((-a)(t), -a(t), rtol=0, atol=0)
    assert len((a + b).terms) == len(a.terms) + len(b.terms)


@SETTINGS
@given(a=signals(), c=st.floats(-100.0, 100.0), t=times_arrays)
def test_signal_scaling_and_constants(a, c, t):
    tolerance = 1e-13 * _scale(a) * max(abs(c), 1.0)
    np.testing.assert_allclose((c * a)(t), c * a(t), rtol=0, atol=tolerance)
    np.testing.assert_allclose((a * c)(t), c * a(t), rtol=0, atol=tolerance)
    np.testing.assert_allclose((a + c)(t), a(t) + c, rtol=0, atol=tolerance)
    np.testing.assert_allclose((c - a)(t), c - a(t), rtol=0, atol=tolerance)
    np.testing.assert_allclose((c + a)(t), a(t) + c, rtol=0, atol=tolerance)


@SETTINGS
@given(a=signals(), t=times_arrays)
def test_signal_core_evaluation_matches_reference(a, t):
    np.testing.assert_allclose(a(t), reference.evaluate_signal(a, t), rtol=0, atol=1e-13 * _scale(a))


def test_signals_do_not_multiply_by_signals():
    with pytest.raises(TypeError):
        sig.sine(1.0, 1.0) * sig.sine(1.0, 2.0)


# --------------------------------------------------------------------------- linear algebra


@SETTINGS
@given(theta=st.lists(st.floats(-20.0, 20.0), min_size=1, max_size=6))
def test_hurwitz_test_agrees_between_python_and_rust(theta):
    eigenvalues = np.linalg.eigvals(linalg.companion(theta))
    # Away from the imaginary axis, where both tests are well conditioned.
    assume(np.min(np.abs(eigenvalues.real)) > 1e-6 * max(1.0, np.abs(eigenvalues).max()))
    assert linalg.is_hurwitz(theta) == _core.is_hurwitz(theta)


@SETTINGS
@given(poles=st.lists(st.floats(0.2, 5.0), min_size=1, max_size=5))
def test_lyapunov_solution_agrees_and_solves_the_equation(poles):
    theta = -np.real(np.poly(-np.array(poles)))[::-1][:-1]
    n = len(poles)
    a = linalg.companion(theta)
    rng = np.random.default_rng(len(poles))
    m = rng.normal(size=(n, n))
    q = m @ m.T + n * np.eye(n)
    p = linalg.solve_lyapunov(a, q)
    scale = np.abs(p).max() * np.abs(a).max()
    np.testing.assert_allclose(a.T @ p + p @ a, -q, rtol=0, atol=1e-8 * max(scale, 1.0))
    assert np.min(np.linalg.eigvalsh(p)) > 0.0
    p_core = np.array(_core.lyapunov(list(theta), list(q.ravel()))).reshape(n, n)
    np.testing.assert_allclose(p_core, p, rtol=1e-6, atol=1e-9 * np.abs(p).max())
