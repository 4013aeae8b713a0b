"""Sweeps: the batch engine agrees with single runs, does not depend on how it is run, keeps
faults local, stops on Ctrl-C, and refuses bad input naming the field."""

from __future__ import annotations

import concurrent.futures
import sys
import textwrap
from typing import Any, Dict, List

import numpy as np
import pytest

import mmac
from mmac import sampling
from mmac.experiments import EXAMPLE1_MODELS, example1, example1_controllers
from mmac.sweep_result import METRIC_NAMES


def same(a: float, b: float) -> bool:
    """Bit-for-bit equality with NaN equal to NaN ("not reached")."""
    return (np.isnan(a) and np.isnan(b)) or a == b


def assert_metrics_equal(result: mmac.SweepResult, run: int, metrics: mmac.Metrics) -> None:
    for name in METRIC_NAMES:
        assert same(result.metrics[name][run], getattr(metrics, name)), (run, name)


CONTROLLERS: Dict[str, Any] = {
    "direct": mmac.DirectMRAC(gamma=2.0),
    "indirect": mmac.IndirectMRAC(theta0=[3.0, -1.0], gamma=1.5),
    "fixed": mmac.SecondLevel(models=EXAMPLE1_MODELS, alpha_gain=3.0),
    "adaptive": mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=1.0, alpha_gain=2.0),
}


@pytest.mark.parametrize("kind", list(CONTROLLERS))
def test_every_run_of_a_sweep_has_the_metrics_of_simulate(kind: str) -> None:
    base = example1(CONTROLLERS[kind], t_final=3.0)
    rng = np.random.default_rng(7)
    runs = 5
    overrides: Dict[str, Any] = {
        "plant.x0": rng.uniform(-1, 1, (runs, 2)),
        "controller.gamma": rng.uniform(0.5, 3.0, runs),
        "t_final": [1.0, 2.0, 3.0, 2.5, 0.5],
    }
    if kind in ("fixed", "adaptive"):
        overrides["controller.alpha_gain"] = rng.uniform(0.5, 5.0, runs)
        overrides["controller.models"] = np.array(EXAMPLE1_MODELS) + rng.uniform(-1, 1, (runs, 3, 2))
    theta_p = sampling.latin_hypercube([0.0, 0.0], [10.0, 6.0], runs, seed=3)
    result = mmac.sweep(base, theta_p=theta_p, overrides=overrides, progress=False)
    assert result.success.all()
    for run in range(runs):
        alone = mmac.simulate(result.scenario_of(run))
        assert_metrics_equal(result, run, alone.metrics)
        assert result.steps[run] == alone.stats.steps


@pytest.fixture(scope="module")
def plants() -> np.ndarray:
    return sampling.uniform_box([0.0, 0.0], [10.0, 6.0], runs=24, seed=11)


@pytest.fixture(scope="module")
def base() -> mmac.Scenario:
    return example1(example1_controllers()["second level, adaptive models"], t_final=4.0)


@pytest.fixture(scope="module")
def reference(base: mmac.Scenario, plants: np.ndarray) -> mmac.SweepResult:
    return mmac.sweep(base, theta_p=plants, progress=False, threads=1)


def assert_same_sweep(a: mmac.SweepResult, b: mmac.SweepResult) -> None:
    assert len(a) == len(b)
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(a.metrics[name], b.metrics[name], err_msg=name)
    np.testing.assert_array_equal(a.success, b.success)
    assert a.message == b.message


@pytest.mark.parametrize(
    "options",
    [{"threads": 2}, {"chunk_size": 1}, {"chunk_size": 5, "threads": 2}, {"chunk_size": 24}],
    ids=["2 threads", "chunks of 1", "chunks of 5", "one chunk"],
)
def test_results_do_not_depend_on_threads_or_chunks(
    base: mmac.Scenario, plants: np.ndarray, reference: mmac.SweepResult, options: Dict[str, Any]
) -> None:
    assert_same_sweep(reference, mmac.sweep(base, theta_p=plants, progress=False, **options))


@pytest.mark.parametrize(
    "pool", [concurrent.futures.ThreadPoolExecutor, concurrent.futures.ProcessPoolExecutor]
)
def test_results_through_an_executor_equal_the_local_run(
    base: mmac.Scenario, plants: np.ndarray, reference: mmac.SweepResult, pool: Any
) -> None:
    with pool(max_workers=2) as executor:
        assert_same_sweep(reference, mmac.sweep(base, theta_p=plants, executor=executor, progress=False))


def test_results_through_a_dask_cluster_equal_the_local_run(
    base: mmac.Scenario, plants: np.ndarray, reference: mmac.SweepResult, dask_client: Any
) -> None:
    executor = dask_client.get_executor()
    result = mmac.sweep(base, theta_p=plants, executor=executor, chunk_size=5, progress=False)
    assert_same_sweep(reference, result)


def test_a_diverging_run_fails_alone(base: mmac.Scenario) -> None:
    # alpha_gain = 1e6 is far outside RK4's stability region at dt = 1e-3.
    result = mmac.sweep(base, overrides={"controller.alpha_gain": [1.0, 1e6, 1.0, 2.0]}, progress=False)
    assert result.success.tolist() == [True, False, True, True]
    assert "diverged" in result.message[1] and result.message[0] == "completed"
    assert 0.0 < result.failure_time[1] < 4.0 and np.isnan(result.failure_time[0])
    assert np.isnan(result.parameter_convergence_time[1])
    for run in (0, 2, 3):
        assert_metrics_equal(result, run, mmac.simulate(result.scenario_of(run)).metrics)


def test_traced_runs_carry_their_trajectories(base: mmac.Scenario, plants: np.ndarray) -> None:
    result = mmac.sweep(base, theta_p=plants[:4], traces=2, progress=False)
    assert len(result.traces) == 2
    for run, trace in enumerate(result.traces):
        alone = mmac.simulate(result.scenario_of(run))
        np.testing.assert_array_equal(trace.theta_hat, alone.theta_hat)
        np.testing.assert_array_equal(trace.time, alone.time)


def test_the_samplers_cover_the_box() -> None:
    lower, upper = np.array([0.0, -2.0, 5.0]), np.array([10.0, 2.0, 5.0])
    uniform = sampling.uniform_box(lower, upper, 4000, seed=0)
    assert uniform.shape == (4000, 3)
    assert np.all(uniform >= lower) and np.all(uniform <= upper)
    # Every tenth of each free axis gets about a tenth of the points.
    for j in (0, 1):
        counts = np.histogram(uniform[:, j], bins=10, range=(lower[j], upper[j]))[0]
        assert counts.min() > 300 and counts.max() < 500
    np.testing.assert_array_equal(uniform[:, 2], 5.0)
    lhs = sampling.latin_hypercube(lower[:2], upper[:2], 50, seed=1)
    for j in (0, 1):
        strata = np.floor((lhs[:, j] - lower[j]) / (upper[j] - lower[j]) * 50).astype(int)
        assert sorted(strata.tolist()) == list(range(50))
    np.testing.assert_array_equal(
        sampling.uniform_box([0, 0], [1, 1], 5, seed=3), sampling.uniform_box([0, 0], [1, 1], 5, seed=3)
    )


def test_samplers_refuse_bad_boxes() -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        sampling.uniform_box([0.0, 1.0], [1.0, 0.0], 3)
    assert info.value.field == "upper[1]"
    with pytest.raises(mmac.ConfigurationError) as info:
        sampling.latin_hypercube([0.0], [1.0], 0)
    assert info.value.field == "runs"


@pytest.mark.parametrize(
    ("kwargs", "field", "text"),
    [
        ({}, "theta_p", "nothing to sweep"),
        ({"overrides": {"plant.mass": [1.0]}}, 'overrides["plant.mass"]', "cannot vary"),
        ({"theta_p": np.zeros((3, 3))}, "theta_p", "expected shape (runs, 2)"),
        (
            {"theta_p": np.zeros((3, 2)), "overrides": {"controller.gamma": [1.0, 2.0]}},
            'overrides["controller.gamma"]',
            "expected 3 runs",
        ),
        ({"overrides": {"plant.x0": [[1.0, np.nan]]}}, 'overrides["plant.x0"][0, 1]', "finite"),
        (
            {"overrides": {"controller.theta0": [[1.0, 1.0]]}},
            'overrides["controller.theta0"]',
            "controller (SecondLevel) has no such field",
        ),
        ({"overrides": {"controller.gamma": [1.0, -1.0]}}, "runs[1].controller.gamma", "non-negative"),
        ({"theta_p": np.zeros((2, 2)), "seeds": [1, 2]}, "seeds", "nothing to seed"),
    ],
)
def test_bad_sweeps_name_the_field(
    base: mmac.Scenario, kwargs: Dict[str, Any], field: str, text: str
) -> None:
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac.sweep(base, progress=False, **kwargs)
    assert info.value.field is not None and info.value.field.endswith(field), info.value.field
    assert text in str(info.value)


def test_compare_runs_every_method_over_the_same_plants(plants: np.ndarray) -> None:
    methods = {name: example1(c, t_final=4.0) for name, c in example1_controllers().items()}
    comparison = mmac.compare(methods, theta_p=plants[:6], progress=False)
    table = comparison.to_pandas()
    assert sorted(table.index.get_level_values("method").unique()) == sorted(methods)
    assert len(table) == 18
    np.testing.assert_array_equal(table.loc["first level (indirect)"]["plant.theta[0]"], plants[:6, 0])
    summary = comparison.summary()
    assert set(summary) == set(methods)
    assert 0.0 <= summary["second level, fixed models"]["parameter_convergence_time"]["reached"] <= 1.0
    figure = comparison.plot()
    assert len([ax for ax in figure.axes if ax.get_visible()]) == 4


def test_simulate_many_returns_results_in_order() -> None:
    scenarios = [example1(c, t_final=t) for c, t in zip(example1_controllers().values(), (1.0, 2.0, 0.5))] + [
        example1(mmac.SecondLevel(models=EXAMPLE1_MODELS, alpha_gain=1e6), t_final=1.0)
    ]
    results = mmac.simulate_many(scenarios, threads=2)
    for scenario, result in zip(scenarios, results):
        alone = mmac.simulate(scenario, raise_on_failure=False)
        assert result.scenario is scenario
        np.testing.assert_array_equal(result.x_p, alone.x_p)
    assert [r.success for r in results] == [True, True, True, False]
    with pytest.raises(mmac.IntegrationError):
        mmac.simulate_many(scenarios, raise_on_failure=True)


def test_a_sweep_shows_progress_and_a_summary(base: mmac.Scenario, plants: np.ndarray) -> None:
    result = mmac.sweep(base, theta_p=plants[:3], progress=True, label="mine")
    assert result.label == "mine" and "runs=3" in repr(result)
    assert set(result.summary()) == {*METRIC_NAMES, "success"}


LONG_SWEEP = textwrap.dedent(
    """
    import sys, mmac, numpy as np
    from mmac.experiments import example1, example1_controllers
    base = example1(example1_controllers()["second level, adaptive models"], t_final=30.0)
    print("started", flush=True)
    mmac.sweep(base, theta_p=np.tile([5.0, 3.0], (100000, 1)), progress=False)
    print("finished", flush=True)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_stops_a_long_sweep_long_before_it_would_end(interrupted: Any) -> None:
    elapsed, returncode, stderr = interrupted(LONG_SWEEP)
    # The sweep would take minutes; a generous bound (a stop within a second is the design,
    # measured in benches, not here) still tells a working Ctrl-C from one that is ignored.
    assert elapsed < 20.0, elapsed
    assert returncode != 0
    assert "KeyboardInterrupt" in stderr


POOL_SWEEP = textwrap.dedent(
    """
    import concurrent.futures, sys, time, mmac, numpy as np
    from mmac.experiments import example1, example1_controllers
    base = example1(example1_controllers()["second level, adaptive models"], t_final=30.0)
    pool = getattr(concurrent.futures, sys.argv[1])(2)
    list(pool.map(time.sleep, [0.3, 0.3]))  # both workers up before the sweep starts
    print("started", flush=True)
    try:
        # Chunks of 20 000 runs: half a minute each on one core.
        mmac.sweep(base, theta_p=np.tile([5.0, 3.0], (100000, 1)), executor=pool, chunk_size=20000,
                   progress=False)
    except KeyboardInterrupt:
        started = time.perf_counter()
        pool.shutdown(wait=True)  # waits for any worker still computing
        print(f"shutdown took {time.perf_counter() - started:.2f} s", file=sys.stderr)
        raise
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
@pytest.mark.parametrize("pool", ["ThreadPoolExecutor", "ProcessPoolExecutor"])
def test_ctrl_c_stops_a_sweep_on_a_pool_and_every_chunk_in_flight(interrupted: Any, pool: str) -> None:
    """Class 3: with a pool the sweep used to wait for the chunks in flight (2.5-7 s, here it
    would be half a minute). Now the chunks not started are cancelled and the running ones
    see the cancellation: the pool shuts down at once, so no worker is left computing. Only
    the parent gets SIGINT, as from kill, so the workers stop through the cancellation."""
    elapsed, returncode, stderr = interrupted(POOL_SWEEP.replace("sys.argv[1]", repr(pool)))
    assert returncode != 0 and "KeyboardInterrupt" in stderr, stderr[-2000:]
    shutdown = float(stderr.split("shutdown took ")[1].split()[0])
    assert shutdown < 3.0, stderr[-2000:]
    assert elapsed < 15.0, elapsed


MANY_RUNS = textwrap.dedent(
    """
    import mmac
    from mmac.experiments import example1, example1_controllers
    # 1e9 steps each: many minutes.
    long = example1(example1_controllers()["first level (indirect)"], t_final=1e6, record_every=10**7)
    print("started", flush=True)
    mmac.simulate_many([long, long, long], threads=2)
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_stops_simulate_many_and_its_worker_threads(interrupted: Any) -> None:
    """simulate_many's runs are on worker threads, which never see SIGINT; they stop through
    their poll, and the call returns (its pool joins its threads) with KeyboardInterrupt."""
    elapsed, returncode, stderr = interrupted(MANY_RUNS)
    assert returncode != 0 and "KeyboardInterrupt" in stderr, stderr[-2000:]
    assert elapsed < 15.0, elapsed


SIMD_CASES: Dict[str, Any] = {
    "indirect": mmac.IndirectMRAC(theta0=[3.0, -1.0], gamma=1.5),
    "fixed": mmac.SecondLevel(models=EXAMPLE1_MODELS, alpha_gain=3.0),
    "adaptive": mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=1.0, alpha_gain=2.0),
    "hybrid": mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=[True, False, True], alpha_gain=2.0),
}


@pytest.mark.parametrize("isa", ["best", "avx2", "baseline"])
@pytest.mark.parametrize("kind", list(SIMD_CASES))
def test_the_simd_ensemble_equals_the_scalar_path(
    kind: str, isa: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 19 runs: two full groups of 8 lanes and a partial one, several fields per lane, and one
    # lane that diverges (alpha_gain 1e6) in the middle of a group.
    if isa != "best":
        monkeypatch.setenv("MMAC_SIMD", isa)
    base = example1(SIMD_CASES[kind], t_final=3.0)
    rng = np.random.default_rng(5)
    overrides: Dict[str, Any] = {
        "plant.x0": rng.uniform(-1, 1, (19, 2)),
        "controller.gamma": rng.uniform(0.5, 3.0, 19),
    }
    if kind != "indirect":
        gains = rng.uniform(0.5, 5.0, 19)
        gains[10] = 1e6
        overrides["controller.alpha_gain"] = gains
    plants = sampling.uniform_box([0.0, 0.0], [10.0, 6.0], 19, seed=2)
    fast = mmac.sweep(base, theta_p=plants, overrides=overrides, progress=False)
    slow = mmac.sweep(base, theta_p=plants, overrides=overrides, progress=False, engine="scalar")
    assert fast.ensemble.all() and not slow.ensemble.any()
    for name in METRIC_NAMES:
        # The kernel repeats the scalar arithmetic operation for operation (no FMA): equal
        # bit for bit, which is stricter than the 1e-12 relative the design asks for.
        np.testing.assert_array_equal(fast.metrics[name], slow.metrics[name], err_msg=name)
    assert fast.message == slow.message
    np.testing.assert_array_equal(fast.steps, slow.steps)
    if kind != "indirect":
        assert not fast.success[10] and fast.success[9] and fast.success[11]


def test_the_simd_ensemble_runs_time_varying_plants_too() -> None:
    theta = [3.0 + mmac.signals.sine(1.0, 0.5), 4.0 + mmac.signals.cosine(1.0, 0.5), 3.0]
    models = mmac.placement.simplex_around_box([2.0, 3.0, 3.0], [4.0, 5.0, 3.0], margin=0.5)
    base = mmac.Scenario(
        plant=mmac.Plant(theta=theta, x0=[1.0, 0.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-15.0, -23.0, -9.0]),
        controller=mmac.SecondLevel(models=models, alpha_gain=50.0),
        reference_input=mmac.signals.sine(10.0, 1.0) + mmac.signals.sine(5.0, 3.0),
        t_final=4.0,
    )
    gains = {"controller.alpha_gain": np.linspace(10.0, 300.0, 12)}
    fast = mmac.sweep(base, overrides=gains, progress=False)
    slow = mmac.sweep(base, overrides=gains, progress=False, engine="scalar")
    assert fast.ensemble.all() and not slow.ensemble.any()
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(fast.metrics[name], slow.metrics[name], err_msg=name)


def test_summaries_and_plots_count_failed_runs_as_not_reached(base: mmac.Scenario) -> None:
    result = mmac.sweep(base, overrides={"controller.alpha_gain": [1.0, 1e6, 1.0, 2.0]}, progress=False)
    assert not result.success[1] and np.isfinite(result.final_parameter_error[1])  # partial value
    summary = result.summary()
    assert summary["final_parameter_error"]["reached"] == 0.75
    assert summary["final_parameter_error"]["q95"] < 10.0
    assert summary["success"]["fraction"] == 0.75
    assert np.isnan(result.completed_metrics()["ise"][1])


def test_traced_runs_record_like_their_own_scenario_when_t_final_varies(base: mmac.Scenario) -> None:
    short = base.replace(t_final=1.0, record_every=10**6)
    result = mmac.sweep(short, overrides={"t_final": [3.0, 1.0]}, traces=2, progress=False)
    for run, trace in enumerate(result.traces):
        np.testing.assert_array_equal(trace.time, mmac.simulate(result.scenario_of(run)).time)


def test_compare_checks_every_method_before_running_any(
    plants: np.ndarray, monkeypatch: pytest.MonkeyPatch
) -> None:
    methods = {
        "second": example1(mmac.SecondLevel(models=EXAMPLE1_MODELS), t_final=1.0),
        "first": example1(mmac.IndirectMRAC(theta0=[0.0, 0.0]), t_final=1.0),
    }
    swept: List[str] = []
    compare_module = sys.modules[mmac.compare.__module__]
    real_sweep = compare_module.sweep

    def recording_sweep(scenario: mmac.Scenario, **options: Any) -> mmac.SweepResult:
        swept.append(options.get("label", ""))
        return real_sweep(scenario, **options)

    monkeypatch.setattr(compare_module, "sweep", recording_sweep)
    with pytest.raises(mmac.ConfigurationError) as info:
        mmac.compare(
            methods, theta_p=plants, overrides={"controller.alpha_gain": np.ones(24)}, progress=False
        )
    assert info.value.field == 'overrides["controller.alpha_gain"]'
    assert "IndirectMRAC" in str(info.value)
    assert swept == []  # refused up front: not even the second level method ran


def test_a_huge_thread_count_is_capped(
    base: mmac.Scenario, plants: np.ndarray, reference: mmac.SweepResult
) -> None:
    assert_same_sweep(reference, mmac.sweep(base, theta_p=plants, threads=100_000, progress=False))


def test_sweep_fields_and_metric_names_are_the_cores() -> None:
    from dataclasses import fields

    from mmac import _core
    from mmac.sweep import SWEEP_FIELDS

    assert SWEEP_FIELDS == _core.SWEEP_FIELDS
    assert _core.SWEEP_FIELDS["controller.models"] == "(N, n)"
    assert METRIC_NAMES == _core.METRIC_NAMES == tuple(f.name for f in fields(mmac.Metrics))


def test_the_core_writes_back_the_spec_it_reads() -> None:
    """The schema is one on both sides: a spec read by the core and written back (a run
    without overrides) is the spec Python encoded, for a scenario using every part of it."""
    from mmac import _core, _spec
    from mmac import signals as sig

    everything = mmac.Scenario(
        plant=mmac.Plant(
            theta=[sig.sine(1.0, 2.0) + 5.0, sig.table([0.0, 1.0], [3.0, 4.0])],
            x0=[1.0, 0.0],
            input_disturbance=sig.square(0.1, 2.0) + sig.step(0.5, 0.2),
            state_disturbance=[sig.piecewise([0.0, 0.5], [0.0, 0.1]), sig.cosine(0.1, 3.0, 0.5)],
            actuator=mmac.SecondOrderLag(60.0, 0.9),
        ),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0], q=[[2.0, 0.5], [0.5, 1.0]], x0=[0.5, 0.0]),
        controller=mmac.SwitchingTuning(
            models=[[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]],
            adaptive=[True, False, True],
            modification=mmac.Projection(-20.0, [20.0, 30.0]),
            normalized=True,
            hysteresis=0.1,
            tuning="all",
        ),
        reference_input=sig.sine(10.0, 1.0),
        t_final=1.0,
        method="euler",
        measurement_noise=mmac.GaussianNoise([0.01, 0.02], seed=5),
    )
    algebraic = everything.replace(
        controller=mmac.SecondLevel(
            models=[[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]],
            alpha0=[0.2, 0.3, 0.5],
            estimator=mmac.Algebraic(at=[0.5]),
            alpha_constraint="simplex",
            modification=mmac.DeadZone(0.1),
        ),
        measurement_noise=None,
    )
    for scenario in (everything, algebraic):
        spec = _spec.encode(scenario)
        assert _core.run_spec(spec, {"t_final": np.array([1.0])}, 1, 0) == spec
        assert _spec.rebuild(spec, scenario) is scenario


def test_scenario_of_counts_negative_runs_from_the_end(reference: mmac.SweepResult) -> None:
    last = len(reference) - 1
    assert reference.scenario_of(-1) == reference.scenario_of(last)
    assert reference.scenario_of(-len(reference)) == reference.scenario_of(0)
    for outside in (len(reference), -len(reference) - 1):
        with pytest.raises(mmac.ConfigurationError, match="expected an index of one of 24 runs"):
            reference.scenario_of(outside)
