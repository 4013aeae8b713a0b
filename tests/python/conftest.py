"""Shared builders and comparison helpers for the mmac test suite.

The suite runs with ``--import-mode=importlib``, so test modules cannot import this file; the
builders are handed out as session-scoped fixtures (session scope also keeps them usable from
hypothesis tests).

Builders
--------
``example1(controller, **changes)``
    The paper's Example 1: plant theta [5, 3], x_p(0) = [1, 0], reference theta [-24, -8],
    r = 10 sin t + 5 sin 3t. ``changes`` go to :class:`mmac.Scenario` (t_final, dt, ...), except
    ``plant_theta``, which replaces the plant's parameter vector.
``random_scenario(n, controller, seed=0, **options)``
    A random but valid scenario of order n: reference poles at -1..-n, a plant near the
    reference model, models whose convex hull contains theta_p(0).
``assert_agree(a, b, rtol=1e-9)``
    Every array, metric and status of two results agree.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any, Dict, Optional, Sequence

import numpy as np
import pytest

import mmac
from mmac import signals as sig
from mmac.model import linalg

EXAMPLE1_PLANT_THETA = (5.0, 3.0)
EXAMPLE1_X0 = (1.0, 0.0)
EXAMPLE1_REFERENCE_THETA = (-24.0, -8.0)
EXAMPLE1_MODELS = ((-10.0, -10.0), (15.0, -10.0), (5.0, 15.0))

#: Controller kinds understood by ``make_controller`` / ``random_scenario``.
CONTROLLER_KINDS = ("direct", "indirect", "fixed", "adaptive", "hybrid")

#: Array fields of :class:`mmac.Result`.
ARRAY_FIELDS = (
    "time",
    "x_p",
    "x_m",
    "theta_hat",
    "theta_p",
    "u",
    "alpha",
    "theta_models",
    "k",
    "e_matrix_min_singular",
)

# The metrics' names as the core lists them (test_results checks them against mmac.Metrics).
METRIC_FIELDS = tuple(mmac._core.METRIC_NAMES)


def example1_reference_input() -> sig.Signal:
    """r(t) = 10 sin(t) + 5 sin(3t)."""
    return sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0)


def build_example1(
    controller: Any, plant_theta: Optional[Sequence[Any]] = None, **changes: Any
) -> mmac.Scenario:
    """The paper's Example 1 with ``controller``; ``changes`` override Scenario fields."""
    fields: Dict[str, Any] = {
        "plant": mmac.Plant(
            theta=list(EXAMPLE1_PLANT_THETA if plant_theta is None else plant_theta), x0=list(EXAMPLE1_X0)
        ),
        "reference": mmac.ReferenceModel(theta=list(EXAMPLE1_REFERENCE_THETA)),
        "controller": controller,
        "reference_input": example1_reference_input(),
        "t_final": 2.0,
        "dt": 1e-3,
        "record_every": 10,
    }
    fields.update(changes)
    return mmac.Scenario(**fields)


def hurwitz_theta(poles: Sequence[float]) -> np.ndarray:
    """theta_m (last companion row) of the monic polynomial with the given roots.

    ``np.poly`` gives ``s^n + c_1 s^(n-1) + ... + c_n`` highest power first; the companion row
    is ``theta_j = -c_(n-j)`` (``theta_1`` multiplies x_1), i.e. ``-coeffs[::-1][:-1]``.
    """
    coefficients = np.real(np.poly(np.asarray(poles, dtype=complex)))
    theta = -coefficients[::-1][:-1]
    assert linalg.is_hurwitz(theta), (poles, theta)
    return theta


def barycentric(models: Any, theta: Any) -> np.ndarray:
    """alpha* solving ``sum_i alpha_i theta_i = theta``, ``sum_i alpha_i = 1``; models (n+1, n)."""
    models = np.asarray(models, dtype=float)
    n_models, n = models.shape
    assert n_models == n + 1, "barycentric coordinates need N = n + 1 models"
    system = np.vstack([models.T, np.ones(n_models)])
    return np.linalg.solve(system, np.append(np.asarray(theta, dtype=float), 1.0))


def models_around(theta_p: np.ndarray, rng: np.random.Generator, spread: float = 3.0) -> np.ndarray:
    """N = n + 1 affinely independent models whose convex hull holds theta_p strictly inside.

    Draws positive weights w and n random offsets d_1..d_n, then sets d_N so that
    ``sum w_i d_i = 0``; theta_i = theta_p + d_i has barycentric coordinates w.
    """
    n = theta_p.size
    weights = rng.uniform(0.2, 1.0, n + 1)
    weights /= weights.sum()
    offsets = rng.normal(0.0, spread, (n, n)) + spread * np.eye(n)
    last = -(weights[:-1] @ offsets) / weights[-1]
    models = theta_p + np.vstack([offsets, last])
    alpha_star = barycentric(models, theta_p)
    assert np.all(alpha_star > 0.0) and np.allclose(alpha_star, weights, rtol=1e-8, atol=1e-10)
    return models


def hybrid_mask(n_models: int) -> list:
    """[True, False, True, False, ...]: a mix of adaptive and fixed models."""
    return [i % 2 == 0 for i in range(n_models)]


def make_controller(
    kind: str,
    n: int,
    models: np.ndarray,
    theta0: Sequence[float],
    gamma: float = 1.0,
    alpha_gain: float = 1.0,
    alpha0: Optional[Sequence[float]] = None,
    k0: Optional[Sequence[float]] = None,
) -> Any:
    if kind == "direct":
        return mmac.DirectMRAC(k0=k0, gamma=gamma)
    if kind == "indirect":
        return mmac.IndirectMRAC(theta0=list(theta0), gamma=gamma)
    adaptive: Any = {"fixed": False, "adaptive": True, "hybrid": hybrid_mask(len(models))}[kind]
    return mmac.SecondLevel(
        models=models, adaptive=adaptive, gamma=gamma, alpha_gain=alpha_gain, alpha0=alpha0
    )


def build_random_scenario(
    n: int,
    controller: str = "adaptive",
    seed: int = 0,
    *,
    time_varying: bool = False,
    q: Any = None,
    reference_x0: Any = None,
    gamma: float = 1.0,
    alpha_gain: float = 1.0,
    **changes: Any,
) -> mmac.Scenario:
    """A random, valid scenario of order n that stays bounded over a few seconds.

    Reference poles at -1..-n (a little jittered), plant theta = theta_m + uniform(-2, 2),
    x_p(0) uniform in [-1, 1], models around theta_p, r a sum of two sines. With
    ``time_varying`` the last plant component gets ``+ 0.5 sin(1.3 t)``.
    """
    rng = np.random.default_rng(seed)
    poles = -np.arange(1, n + 1, dtype=float) * rng.uniform(0.9, 1.1)
    theta_m = hurwitz_theta(poles)
    theta_p = theta_m + rng.uniform(-2.0, 2.0, n)
    x0 = rng.uniform(-1.0, 1.0, n)
    models = models_around(theta_p, rng)
    theta0 = theta_p + rng.uniform(-3.0, 3.0, n)
    plant_theta: list = [float(v) for v in theta_p]
    if time_varying:
        plant_theta[-1] = plant_theta[-1] + sig.sine(0.5, 1.3)
    fields: Dict[str, Any] = {
        "plant": mmac.Plant(theta=plant_theta, x0=x0),
        "reference": mmac.ReferenceModel(theta=theta_m, q=q, x0=reference_x0),
        "controller": make_controller(
            controller,
            n,
            models,
            theta0,
            gamma=gamma,
            alpha_gain=alpha_gain,
            k0=rng.uniform(-1.0, 1.0, n) if controller == "direct" else None,
        ),
        "reference_input": sig.sine(2.0, 1.0) + sig.cosine(1.0, 3.0, 0.25),
        "t_final": 2.0,
        "dt": 1e-3,
        "record_every": 10,
    }
    fields.update(changes)
    return mmac.Scenario(**fields)


def relative_error(a: np.ndarray, b: np.ndarray, floor: float = 1e-12) -> float:
    """max|a - b| / max(max|b|, floor)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), floor))


def _largest(*arrays: Optional[np.ndarray]) -> float:
    """max|v| over the given arrays that exist and are finite (0 if none)."""
    values = [float(np.max(np.abs(v))) for v in arrays if v is not None and v.size and np.all(np.isfinite(v))]
    return max(values, default=0.0)


def _array_floor(name: str, expected: mmac.Result) -> float:
    """The scale below which differences in array ``name`` are round-off of its terms."""
    theta_m = np.asarray(expected.scenario.reference.theta)
    if name == "theta_hat":
        return max(1e-12, _largest(expected.theta_models, theta_m if expected.k is not None else None))
    if name == "k":
        return max(1e-12, _largest(expected.theta_hat, theta_m))
    if name == "u":
        terms = (_largest(theta_m) + _largest(expected.theta_hat)) * _largest(expected.x_p)
        return max(1e-12, terms)
    if name == "e_matrix_min_singular":
        # Singular values are perturbed by round-off of the order of |E|, whose entries are
        # differences of model states: a nearly rank-deficient E has a smallest singular value
        # that is itself round-off. The states' scale bounds |E|.
        return max(1e-12, _largest(expected.x_p, expected.x_m))
    return 1e-12


def _assert_agree(actual: mmac.Result, expected: mmac.Result, rtol: float = 1e-9) -> None:
    """Every array field, metric, the step statistics and the status agree.

    Arrays: same shape and ``max|a - b| / max(max|b|, 1e-12) <= rtol``; None only with None.
    Quantities computed by cancellation are compared on the scale of their terms, where the
    round-off lives (hypothesis found both cases): ``theta_hat = sum alpha_i theta_i`` (or
    ``theta_m - k``) on the scale of the models, ``k`` on that of theta_hat, and
    ``u = (theta_m - theta_hat)^T x_p + r`` on ``(|theta_m| + |theta_hat|) |x_p| + |u|``.
    Metrics: NaN only with NaN, otherwise ``|a - b| <= rtol * max(|b|, scale)`` with the scale of
    the measured quantity (states for tracking errors, theta_p for parameter errors, t_final for
    convergence times).
    """
    problems = []
    for name in ARRAY_FIELDS:
        a, b = getattr(actual, name), getattr(expected, name)
        if a is None or b is None:
            if not (a is None and b is None):
                problems.append(f"{name}: {type(a).__name__} vs {type(b).__name__}")
            continue
        if a.shape != b.shape:
            problems.append(f"{name}: shape {a.shape} vs {b.shape}")
            continue
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            if not np.array_equal(a, b, equal_nan=True):
                problems.append(f"{name}: non-finite entries differ")
            continue
        error = relative_error(a, b, _array_floor(name, expected))
        if not error <= rtol:
            index = np.unravel_index(np.argmax(np.abs(a - b)), a.shape)
            problems.append(
                f"{name}: relative error {error:.3e} > {rtol:.1e} "
                f"(worst at {index}: {a[index]!r} vs {b[index]!r})"
            )
    # A metric that is round-off (a converged parameter error of 1e-15) is compared relative to
    # the size of the quantity it measures, like the arrays are.
    finite = [v for v in (expected.x_p, expected.x_m) if np.all(np.isfinite(v))]
    state_scale = max([float(np.max(np.abs(v))) for v in finite] + [1e-12])
    theta_scale = max(float(np.max(np.abs(expected.theta_p))), 1.0)
    floors = {
        "ise": state_scale**2 * expected.scenario.t_final,
        "max_tracking_error": state_scale,
        "final_tracking_error": state_scale,
        "final_parameter_error": theta_scale,
        "parameter_convergence_time": expected.scenario.t_final,
        "tracking_convergence_time": expected.scenario.t_final,
    }
    for name in METRIC_FIELDS:
        a, b = getattr(actual.metrics, name), getattr(expected.metrics, name)
        if math.isnan(a) or math.isnan(b):
            if not (math.isnan(a) and math.isnan(b)):
                problems.append(f"metrics.{name}: {a!r} vs {b!r}")
            continue
        if not abs(a - b) <= rtol * max(abs(b), floors[name]):
            problems.append(f"metrics.{name}: {a!r} vs {b!r}")
    if actual.stats.steps != expected.stats.steps:
        problems.append(f"stats.steps: {actual.stats.steps} vs {expected.stats.steps}")
    if actual.stats.rhs_evaluations != expected.stats.rhs_evaluations:
        problems.append(
            f"stats.rhs_evaluations: {actual.stats.rhs_evaluations} vs {expected.stats.rhs_evaluations}"
        )
    if actual.success != expected.success:
        problems.append(f"success: {actual.success} vs {expected.success}")
    assert not problems, "results disagree:\n  " + "\n  ".join(problems)


def run_both(scenario: mmac.Scenario, **options: Any) -> SimpleNamespace:
    """The scenario on the Rust core and on the NumPy reference."""
    return SimpleNamespace(
        rust=mmac.simulate(scenario, **options),
        numpy=mmac.simulate(scenario, backend="numpy", **options),
    )


def in_scenario(component: Any) -> Any:
    """``component`` placed in a valid Example 1 scenario (t_final = 2 s), so that the core
    validates it: a plant, reference model, controller, estimator, actuator, robust
    modification or noise goes where it belongs; anything else (a scenario, a result) is
    returned as it is. Components only convert their input; their values are checked when
    they join a scenario."""
    modifications = (mmac.SigmaModification, mmac.EModification, mmac.Projection, mmac.DeadZone)
    parts: Dict[str, Any] = {}
    if isinstance(component, mmac.Plant):
        parts["plant"] = component
    elif isinstance(component, mmac.ReferenceModel):
        parts["reference"] = component
    elif isinstance(component, (mmac.DirectMRAC, mmac.IndirectMRAC, mmac.SecondLevel, mmac.SwitchingTuning)):
        parts["controller"] = component
    elif isinstance(component, mmac.Algebraic):
        adaptive = component.pair_spacing is not None
        parts["controller"] = mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=adaptive, estimator=component)
    elif isinstance(component, (mmac.FirstOrderLag, mmac.SecondOrderLag)):
        parts["plant"] = mmac.Plant(theta=EXAMPLE1_PLANT_THETA, x0=EXAMPLE1_X0, actuator=component)
    elif isinstance(component, modifications):
        parts["controller"] = mmac.DirectMRAC(modification=component)
    elif isinstance(component, mmac.GaussianNoise):
        parts["measurement_noise"] = component
    else:
        return component
    controller = parts.pop("controller", mmac.IndirectMRAC(theta0=[0.0, 0.0]))
    return build_example1(controller, t_final=2.0, **parts)


@pytest.fixture(scope="session")
def in_scenario_of():
    """``in_scenario_of(component) -> Scenario``: see :func:`in_scenario`."""
    return in_scenario


@pytest.fixture(scope="session")
def example1():
    """``example1(controller, plant_theta=None, **scenario_changes) -> Scenario``."""
    return build_example1


@pytest.fixture(scope="session")
def random_scenario():
    """``random_scenario(n, controller="adaptive", seed=0, **options) -> Scenario``."""
    return build_random_scenario


@pytest.fixture(scope="session")
def assert_agree():
    """``assert_agree(actual, expected, rtol=1e-9)``: see :func:`_assert_agree`."""
    return _assert_agree


@pytest.fixture(scope="session")
def helpers():
    """Everything else of this module, as attributes."""
    return SimpleNamespace(
        example1=build_example1,
        example1_reference_input=example1_reference_input,
        random_scenario=build_random_scenario,
        assert_agree=_assert_agree,
        run_both=run_both,
        relative_error=relative_error,
        barycentric=barycentric,
        hurwitz_theta=hurwitz_theta,
        models_around=models_around,
        hybrid_mask=hybrid_mask,
        make_controller=make_controller,
        EXAMPLE1_MODELS=EXAMPLE1_MODELS,
        EXAMPLE1_PLANT_THETA=EXAMPLE1_PLANT_THETA,
        EXAMPLE1_REFERENCE_THETA=EXAMPLE1_REFERENCE_THETA,
        CONTROLLER_KINDS=CONTROLLER_KINDS,
        ARRAY_FIELDS=ARRAY_FIELDS,
        METRIC_FIELDS=METRIC_FIELDS,
    )


def _interrupted(code: str, timeout: float = 60.0) -> tuple[float, int, str]:
    """Runs ``code`` (which prints "started" when its long call begins) in a child Python,
    sends it SIGINT one second later, and returns (seconds from the signal to its exit, its
    exit code, its standard error). POSIX only."""
    import os
    import signal
    import subprocess
    import sys
    import time

    child = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        # A test runner started in the background (`cmd &` in a script) ignores SIGINT, and a
        # child inherits that: Python then installs no KeyboardInterrupt handler at all. The
        # child gets the default disposition back, as a terminal's foreground job has it.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    assert child.stdout is not None and child.stdout.readline().strip() == "started"
    time.sleep(1.0)  # well inside the long call
    child.send_signal(signal.SIGINT)
    sent = time.perf_counter()
    _, stderr = child.communicate(timeout=timeout)
    return time.perf_counter() - sent, child.returncode, stderr


@pytest.fixture
def interrupted() -> Any:
    """:func:`_interrupted`: run code in a child, Ctrl-C it, time its exit."""
    return _interrupted


@pytest.fixture
def dask_client() -> Any:
    """A Dask client of a real local cluster: two worker processes of one thread each on
    loopback (skipped without distributed)."""
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=50,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        yield client
