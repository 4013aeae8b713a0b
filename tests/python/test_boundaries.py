"""Cases at the edges where the two backends or the two validation layers could part ways.

Each of these was a bug found in review: the heap-scratch path of the core for orders above
16, the record that could not be allocated, signals that skipped validation, and the Hurwitz
and symmetry tests that Python and Rust decided differently.
"""

from __future__ import annotations

import numpy as np
import pytest

import mmac
from mmac import signals as sig
from mmac.model import linalg


def test_orders_above_the_stack_scratch_agree_with_the_reference(helpers) -> None:
    # The core keeps sum_i alpha_i e_i on the stack up to n = 16 and on the heap beyond.
    for n in (16, 17):
        theta_m = helpers.hurwitz_theta([-1.0 - 0.1 * k for k in range(n)])
        # High-order companion coefficients are ill-conditioned (a small change moves the roots
        # far), so the plant is the reference model and the models sit close around it: a
        # simplex theta_p + 0.05 [I; -1/n] whose hull holds theta_p.
        theta_p = theta_m.copy()
        models = theta_p + 0.05 * np.vstack([np.eye(n), -np.ones(n) / n])
        x0 = np.zeros(n)
        x0[0] = 1.0
        scenario = mmac.Scenario(
            plant=mmac.Plant(theta=list(theta_p), x0=x0),
            reference=mmac.ReferenceModel(theta=theta_m),
            controller=mmac.SecondLevel(models=models, adaptive=False, alpha_gain=5.0),
            reference_input=sig.sine(1.0, 1.0),
            t_final=0.2,
            dt=1e-3,
            record_every=20,
        )
        both = helpers.run_both(scenario)
        helpers.assert_agree(both.rust, both.numpy)


def test_a_record_too_large_to_allocate_is_refused_at_construction(example1) -> None:
    controller = mmac.IndirectMRAC(theta0=[0.0, 0.0])
    with pytest.raises(mmac.ConfigurationError) as info:
        example1(controller, t_final=1e7, dt=1e-3, record_every=1)
    assert info.value.field == "record_every"
    assert "GB" in str(info.value)
    # Recording rarely makes the same run acceptable (it is only constructed here).
    example1(controller, t_final=1e7, dt=1e-3, record_every=100_000)


def test_the_core_refuses_the_same_record_size(example1) -> None:
    spec = mmac._spec.encode(example1(mmac.IndirectMRAC(theta0=[0.0, 0.0]), t_final=1.0))
    spec["t_final"] = 1e7
    spec["record_every"] = 1
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac._core.simulate(spec)
    assert info.value.field == "record_every"


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: sig.Square(0.0), "square.period"),
        (lambda: sig.Square(-1.0), "square.period"),
        (lambda: sig.Piecewise([0.0, 1.0, 0.5], [1.0, 2.0, 3.0]), "piecewise.times"),
        (lambda: sig.Table([0.0, 1.0], [1.0]), "table.values"),
        (lambda: sig.Signal(float("nan")), "signal.offset"),
        (lambda: sig.Signal(0.0, ((float("inf"), sig.Step(0.0)),)), "signal.terms[0].coefficient"),
        (lambda: sig.Signal(0.0, ((1.0, "sine"),)), "signal.terms[0]"),
        (lambda: sig.Sine(float("inf")), "sine.omega"),
        (lambda: sig.Cosine(1.0, float("nan")), "cosine.phase"),
        (lambda: sig.Step(float("nan")), "step.t0"),
    ],
)
def test_signal_primitives_validate_when_built_directly(build, field) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        build()
    assert info.value.field == field


def test_primitives_store_immutable_tuples() -> None:
    table = sig.Table([0.0, 0.5], [1.0, 2.0])
    assert table.times == (0.0, 0.5) and table.values == (1.0, 2.0)
    assert hash(table) == hash(sig.Table((0.0, 0.5), (1.0, 2.0)))
    assert hash(sig.piecewise([0, 1], [2, 3]) + 1.0) == hash(1.0 + sig.piecewise([0, 1], [2, 3]))


def test_python_and_rust_decide_hurwitz_alike_at_the_margin() -> None:
    rng = np.random.default_rng(7)
    marginal = [
        [-2.0, -1.0, -2.0],  # (s + 2)(s^2 + 1): roots on the imaginary axis
        [-1.0, -1e-300],
        [0.0, -1.0],
        [-1.0, 0.0],
    ]
    candidates = marginal + [
        list(rng.integers(-4, 5, size=rng.integers(1, 6)).astype(float)) for _ in range(2000)
    ]
    for theta in candidates:
        assert linalg.is_hurwitz(theta) == mmac._core.is_hurwitz(theta), theta
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac.ReferenceModel(theta=[-2.0, -1.0, -2.0])
    assert info.value.field == "reference.theta"


def test_q_symmetry_uses_the_core_tolerance_and_is_stored_symmetric() -> None:
    nearly = [[1.0, 0.5 + 0.4e-12], [0.5, 1.0]]
    reference = mmac.ReferenceModel(theta=[-24.0, -8.0], q=nearly)
    assert reference.q is not None and reference.q[0][1] == reference.q[1][0]
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac.ReferenceModel(theta=[-24.0, -8.0], q=[[1.0, 0.5 + 1.4e-12], [0.5, 1.0]])
    assert info.value.field == "reference.q"


def test_ragged_q_rows_in_a_hand_built_spec_are_refused(example1) -> None:
    spec = mmac._spec.encode(example1(mmac.IndirectMRAC(theta0=[0.0, 0.0]), t_final=0.01))
    spec["reference"]["q"] = [[1.0, 0.0, 0.0], [1.0]]
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac._core.simulate(spec)
    assert info.value.field.startswith("reference.q")


def test_long_runs_still_agree_with_exact_sines(helpers, example1) -> None:
    # Inside the core the inputs are rotated, not evaluated; over 200 s of Example 1 with
    # constant gains the recorded control stays within round-off of the reference's sin().
    scenario = example1(
        mmac.DirectMRAC(gamma=0.0, k0=[-29.0, -11.0]), t_final=200.0, dt=1e-2, record_every=100
    )
    both = helpers.run_both(scenario)
    assert np.max(np.abs(both.rust.u - both.numpy.u)) < 1e-9 * np.max(np.abs(both.numpy.u))


def test_e_matrix_min_singular_is_recorded_for_banks_only(example1) -> None:
    bank = mmac.simulate(example1(mmac.SecondLevel(models=[[-10, -10], [15, -10], [5, 15]]), t_final=2.0))
    sigma = bank.e_matrix_min_singular
    assert sigma is not None and sigma.shape == bank.time.shape
    # All models start at x_p(0), so E(0) = 0; the reference input then excites them.
    assert sigma[0] == 0.0
    assert np.all(sigma[bank.time >= 0.5] > 1e-4)
    for controller in (mmac.IndirectMRAC(theta0=[0.0, 0.0]), mmac.DirectMRAC()):
        assert mmac.simulate(example1(controller, t_final=0.1)).e_matrix_min_singular is None


def test_e_matrix_min_singular_of_a_wide_bank_is_the_smaller_dimension(example1) -> None:
    # N - 1 = 4 > n = 2: E is 2 x 4 and has two singular values, both recorded as the minimum.
    corners = [[-10.0, -10.0], [15.0, -10.0], [15.0, 15.0], [-10.0, 15.0], [5.0, 3.0]]
    both = [
        mmac.simulate(example1(mmac.SecondLevel(models=corners), t_final=1.0), backend=backend)
        for backend in ("rust", "numpy")
    ]
    np.testing.assert_allclose(
        both[0].e_matrix_min_singular, both[1].e_matrix_min_singular, rtol=1e-9, atol=1e-15
    )
    assert np.all(both[0].e_matrix_min_singular[1:] > 0.0)


def test_recording_the_excitation_can_be_turned_off(example1, assert_agree) -> None:
    scenario = example1(mmac.SecondLevel(models=[[-10, -10], [15, -10], [5, 15]]), t_final=1.0)
    quiet = scenario.replace(record_excitation=False)
    for backend in ("rust", "numpy"):
        assert mmac.simulate(quiet, backend=backend).e_matrix_min_singular is None
    # Everything else is unchanged.
    full, reduced = mmac.simulate(scenario), mmac.simulate(quiet)
    np.testing.assert_array_equal(full.x_p, reduced.x_p)
    np.testing.assert_array_equal(full.alpha, reduced.alpha)
    assert_agree(reduced, mmac.simulate(quiet, backend="numpy"))
