"""Issue 14's reproducers: every bad input of these classes gets a clean ConfigurationError
naming the field (or the documented behaviour), and signal algebra stays linear in the terms."""

from __future__ import annotations

import copy
import pathlib
import sys
import time
from typing import Any, Callable, Dict

import numpy as np
import pytest

import mmac
from mmac.sweep import budget
from mmac.sweep.config import SweepConfig

try:
    import tomllib
except ImportError:  # pragma: no cover - Python < 3.11
    import tomli as tomllib  # type: ignore[no-redef]

EXAMPLE = pathlib.Path(__file__).parents[2] / "examples" / "sweeps" / "example1_box.toml"


def _scenario(**changes: Any) -> mmac.Scenario:
    fields: Dict[str, Any] = dict(
        plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=mmac.IndirectMRAC(theta0=[3.0, -1.0]),
    )
    return mmac.Scenario(**{**fields, **changes})


def _refused(make: Callable[[], Any], field: str, words: str) -> None:
    with pytest.raises(mmac.ConfigurationError) as caught:
        make()
    assert caught.value.field == field and words in str(caught.value), str(caught.value)


BAD_INPUTS: Dict[str, Any] = {
    # 1. sizes that overflow before they are checked
    "t_final 1e308": (lambda: _scenario(t_final=1e308, dt=1e-3), "dt", "steps"),
    "dt 1e-320": (lambda: _scenario(dt=1e-320), "dt", "steps"),
    "a box too wide to sample": (
        lambda: mmac.sampling.uniform_box([-1e308], [1e308], runs=2, seed=0),
        "upper[0]",
        "finite",
    ),
    # 4. values silently changed
    "complex array": (
        lambda: mmac.Plant(theta=np.array([5 + 1j, 3.0]), x0=[1.0, 0.0]),
        "plant.theta[0]",
        "complex",
    ),
    "complex x0": (lambda: mmac.Plant(theta=[5.0, 3.0], x0=np.array([1 + 0j, 0.0])), "plant.x0", "complex"),
    "numeric string": (lambda: _scenario(t_final="2.5"), "t_final", "str"),
    "string in a vector": (lambda: mmac.Plant(theta=[5.0, 3.0], x0=["1.0", "0.0"]), "plant.x0", "text"),
    "set as a vector": (lambda: mmac.Plant(theta=[5.0, 3.0], x0={1.0, 0.0}), "plant.x0", "set"),
    "generator as a vector": (
        lambda: mmac.Plant(theta=[5.0, 3.0], x0=(v for v in [1.0, 0.0])),
        "plant.x0",
        "generator",
    ),
    "set of plant parameters": (lambda: mmac.Plant(theta={5.0, 3.0}, x0=[1.0, 0.0]), "plant.theta", "set"),
    # 5. wrong exception types
    "0-d plant parameters": (lambda: mmac.Plant(np.array(5.0), [1.0]), "plant.theta", "shape ()"),
    "threads 0": (
        lambda: mmac.sweep(_scenario(t_final=0.01), theta_p=[[5.0, 3.0]], threads=0, progress=False),
        "threads",
        "integer >= 1",
    ),
    "executor as a string": (
        lambda: mmac.sweep(_scenario(t_final=0.01), theta_p=[[5.0, 3.0]], executor="pool", progress=False),
        "executor",
        "Executor",
    ),
    "no seeds": (
        lambda: mmac.sweep(
            _scenario(t_final=0.01, measurement_noise=mmac.GaussianNoise(0.1, seed=1)), seeds=[]
        ),
        "seeds",
        "non-empty",
    ),
    "a signal at None": (lambda: mmac.signals.sine(1, 1)(None), "t", "None"),
    "a signal's terms as a number": (lambda: mmac.signals.Signal(0.0, 5), "signal.terms", "int"),
}


@pytest.mark.parametrize("name", list(BAD_INPUTS))
def test_bad_input_is_refused_naming_the_field(name: str) -> None:
    make, field, words = BAD_INPUTS[name]
    _refused(make, field, words)


def test_more_traces_than_runs_keeps_every_run_and_huge_thread_counts_are_capped() -> None:
    plants = [[5.0, 3.0], [4.0, 2.0]]
    result = mmac.sweep(_scenario(t_final=0.01), theta_p=plants, traces=2**64, threads=2**64, progress=False)
    assert len(result.traces) == 2 and bool(result.success.all())


def _config(mutate: Callable[[Dict[str, Any]], None]) -> Dict[str, Any]:
    data = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    data = copy.deepcopy(data)
    mutate(data)
    return data


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["scenario"]["plant"].pop("x0"), "scenario.plant.x0"),
        (
            lambda d: d["scenario"].__setitem__("measurement_noise", {"std": 0.1}),
            "scenario.measurement_noise.seed",
        ),
        (
            lambda d: d["methods"]["second level"].__setitem__(
                "modification", {"kind": "sigma", "sigma": -1.0}
            ),
            'methods."second level".modification.sigma',
        ),
        (lambda d: d["scenario"].__setitem__("t_final", "0.1"), "scenario.t_final"),
    ],
)
def test_toml_messages_name_the_right_path(mutate: Callable[[Dict[str, Any]], None], field: str) -> None:
    with pytest.raises(mmac.ConfigurationError) as caught:
        SweepConfig.from_dict(_config(mutate))
    assert caught.value.field == field and str(caught.value).startswith(field + ":")


def test_memory_is_estimated_before_it_is_allocated(monkeypatch: pytest.MonkeyPatch) -> None:
    hulls = _config(
        lambda d: d["vary"].__setitem__("controller.models", {"sampler": "random_hull", "n_models": 10**9})
    )
    started = time.perf_counter()
    _refused(lambda: SweepConfig.from_dict(hulls), 'vary."controller.models".n_models', "memory budget")
    assert time.perf_counter() - started < 30.0  # refused up front, not after allocating (generous)
    monkeypatch.setenv(budget.ENV, "4G")  # 10**7 runs of 2 methods need about 8.4 GiB
    _refused(
        lambda: SweepConfig.from_dict(_config(lambda d: d["sweep"].__setitem__("runs", 10**7))),
        "sweep.runs",
        "GiB",
    )
    long = _scenario(t_final=1000.0, record_every=1)
    _refused(
        lambda: mmac.sweep(long, theta_p=np.tile([5.0, 3.0], (100, 1)), traces=100), "traces", "memory budget"
    )
    monkeypatch.setenv(budget.ENV, "1K")
    _refused(lambda: mmac.sweep(_scenario(t_final=0.01), theta_p=[[5.0, 3.0]] * 10), "theta_p", "1 KiB")
    monkeypatch.setenv(budget.ENV, "lots")
    _refused(lambda: mmac.sweep(_scenario(t_final=0.01), theta_p=[[5.0, 3.0]]), budget.ENV, "'lots'")
    monkeypatch.setenv(budget.ENV, "16G")
    assert budget.memory_budget() == 16 * 2**30


def test_signal_algebra_is_linear_in_the_terms() -> None:
    """10 000 terms added one at a time: linear work (the whole sum used to be re-validated on
    every addition). A ratio, not a wall-clock bound: 4x the terms may cost well under 16x."""

    def build(count: int) -> float:
        started = time.perf_counter()
        total = mmac.signals.sine(1.0, 1.0)
        for k in range(count):
            total = total + mmac.signals.sine(1.0, 1.0 + k)
        return time.perf_counter() - started

    build(200)  # warm up
    small, large = min(build(1000) for _ in range(2)), min(build(4000) for _ in range(2))
    assert large < 10.0 * small
    summed = mmac.signals.sine(1.0, 1.0) + mmac.signals.constant(2.0) + 3.0
    assert summed.offset == 5.0 and summed(0.0) == 5.0
    with pytest.raises(mmac.ConfigurationError, match=r"signal\.offset"):
        _ = mmac.signals.constant(1e308) + 1e308


def test_reference_models_the_step_cannot_carry_are_refused() -> None:
    # P of A_m^T P + P A_m = -Q is infinite (or beyond 1e100): the laws' P b e would overflow.
    _refused(lambda: mmac.ReferenceModel([-5e-324]), "reference.theta", "Lyapunov")
    _refused(lambda: mmac.ReferenceModel([-1e-300, -8.0]), "reference.theta", "Lyapunov")
    # A stiff A_m: RK4 at dt = 1e-3 amplifies a mode of -2e4 1/s (|h lambda| = 20 > 2.79).
    stiff = dict(reference=mmac.ReferenceModel([-1e8, -2e4]))
    _refused(lambda: _scenario(**stiff), "reference.theta", "unstably")
    # The same check as the actuator's: a mode of -3000 1/s needs dt <= 2.78 / 3000 with RK4.
    fast = dict(plant=mmac.Plant(theta=[0.0], x0=[1.0]), controller=mmac.IndirectMRAC(theta0=[0.0]))
    _refused(
        lambda: _scenario(**fast, reference=mmac.ReferenceModel([-3000.0])), "reference.theta", "unstably"
    )
    _scenario(**fast, reference=mmac.ReferenceModel([-3000.0]), dt=1e-4)  # resolved: accepted
    # -2500 1/s at dt = 1e-3: inside RK4's stability interval (-2.79, 0], outside Euler's [-2, 0].
    _scenario(**fast, reference=mmac.ReferenceModel([-2500.0]))
    _refused(
        lambda: _scenario(**fast, reference=mmac.ReferenceModel([-2500.0]), method="euler"),
        "reference.theta",
        "unstably",
    )


def test_a_degenerate_bank_is_refused_on_every_path() -> None:
    """Class 6: the constructor, a sweep override and a TOML 'values' sampler give one message."""
    degenerate = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]
    good = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
    words = "affinely independent fixed models (a simplex in R^2), got a degenerate one"
    _refused(lambda: _scenario(controller=mmac.SecondLevel(degenerate)), "controller.models", words)
    base = _scenario(controller=mmac.SecondLevel(good), t_final=0.01)
    _refused(
        lambda: mmac.sweep(base, overrides={"controller.models": [good, degenerate]}, progress=False),
        "runs[1].controller.models",
        words,
    )

    def values(data: Dict[str, Any]) -> None:
        data["sweep"]["runs"] = 2
        del data["methods"]["first level"]
        data["methods"]["second level"]["adaptive"] = False
        data["vary"] = {"controller.models": {"sampler": "values", "values": [good, degenerate]}}

    _refused(
        lambda: SweepConfig.from_dict(_config(values)),
        'methods."second level".runs[1].controller.models',
        words,
    )


LONG_RUN = """
import mmac
scenario = mmac.Scenario(
    plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
    reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
    controller=mmac.IndirectMRAC(theta0=[3.0, -1.0]),
    t_final=1e5,  # 1e8 steps: minutes
    record_every=10**6,
)
print("started", flush=True)
mmac.simulate(scenario)
print("finished", flush=True)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_stops_a_long_simulate(interrupted: Any) -> None:
    """Class 3: a 1e8-step simulate used to ignore SIGINT; now it stops with KeyboardInterrupt."""
    elapsed, returncode, stderr = interrupted(LONG_RUN)
    # A generous bound (the design is a stop within 0.1 s) that still tells a working Ctrl-C
    # from an ignored one: the run would take minutes.
    assert elapsed < 20.0, elapsed
    assert returncode != 0 and "KeyboardInterrupt" in stderr


REPRODUCE = """
import sys, tempfile
from mmac.cli import main
out = tempfile.mkdtemp()
print("started", flush=True)
sys.exit(main(["reproduce", "--out", out, "--quiet"]))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_stops_mmac_reproduce_with_exit_code_130(interrupted: Any) -> None:
    elapsed, returncode, _ = interrupted(REPRODUCE)
    assert returncode == 130
    assert elapsed < 20.0, elapsed  # the whole run takes about 35 s; generous


MMAC_SWEEP = """
import pathlib, sys, tempfile
from mmac.cli import main
folder = pathlib.Path(tempfile.mkdtemp())
text = pathlib.Path(EXAMPLE).read_text().replace("runs = 1000", "runs = 200000")
(folder / "big.toml").write_text(text)  # two methods, 200 000 plants each: minutes
print("started", flush=True)
sys.exit(main(["sweep", str(folder / "big.toml"), "--out", str(folder / "out"), "--quiet"]))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="SIGINT to a child process is POSIX")
def test_ctrl_c_stops_mmac_sweep_with_exit_code_130(interrupted: Any) -> None:
    elapsed, returncode, _ = interrupted(MMAC_SWEEP.replace("EXAMPLE", repr(str(EXAMPLE))))
    assert returncode == 130
    assert elapsed < 20.0, elapsed


def _child(code: str, env: Dict[str, str], timeout: float = 300.0) -> str:
    """Runs ``code`` in a fresh Python with ``env`` added; returns its standard output, failing
    the test with its standard error if it did not exit cleanly."""
    import os
    import subprocess

    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **env},
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


#: Sets a hard address-space limit of the child's current size plus ``HEADROOM`` MiB.
LIMITED = """
import os, resource
size = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmSize"))
limit = size + int(os.environ["HEADROOM"]) * 2**20
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
"""

RECORD_TOO_BIG = """
import mmac
from mmac.experiments import example1, example1_controllers
scenario = example1(example1_controllers()["second level, adaptive models"], t_final=1e4, record_every=1)
try:
    mmac.simulate(scenario)  # a record of 1e7 times x 22 values: 1.8 GB
except MemoryError as error:
    print("MemoryError:", error)
small = mmac.simulate(example1(example1_controllers()["second level, adaptive models"], t_final=1.0))
print("then", small.success)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc, sets RLIMIT_AS")
def test_a_refused_allocation_in_the_core_is_a_memory_error_not_an_abort() -> None:
    """Class 2: under a hard memory limit the core used to abort ("memory allocation of ...
    failed", signal 6); the record it cannot get is now a MemoryError, and the process goes on."""
    out = _child(LIMITED + RECORD_TOO_BIG, {"HEADROOM": "768"})
    assert "MemoryError: not enough memory for the record of 10000002 times" in out, out
    assert "then True" in out


SWEEP_TOO_BIG = """
import mmac, numpy as np
from mmac.experiments import example1, example1_controllers
base = example1(example1_controllers()["second level, adaptive models"], t_final=0.01)
try:
    mmac.sweep(base, theta_p=np.tile([5.0, 3.0], (5_000_000, 1)), progress=False)
except mmac.ConfigurationError as error:
    print("refused:", error.field, error)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc, sets RLIMIT_AS")
def test_a_sweep_under_a_hard_memory_limit_ends_in_a_clean_error() -> None:
    """The default budget is at most half the process's address-space limit, so a sweep that
    cannot fit is refused before it allocates, naming the field."""
    out = _child(LIMITED + SWEEP_TOO_BIG, {"HEADROOM": "1024"})
    assert "refused: theta_p" in out and "over the memory budget" in out, out


# The peak resident size of this process image (VmHWM: unlike ru_maxrss, not inherited from
# the parent that forked it).
PEAK = """
import numpy as np, mmac
from mmac.experiments import example1, example1_controllers
from mmac.sweep import budget
def peak():
    return next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmHWM"))
base = example1(example1_controllers()["second level, adaptive models"], t_final=0.01)
plants = np.tile([5.0, 3.0], (RUNS, 1))
mmac.sweep(base, theta_p=plants[:1000], progress=False)  # warm: threads, imports
before = peak()
result = mmac.sweep(base, theta_p=plants, progress=False)
print(peak() - before, RUNS * budget.BYTES_PER_RUN + plants.nbytes)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_memory_estimate_of_a_sweep_bounds_its_measured_peak() -> None:
    """What :mod:`mmac.sweep.budget` estimates for a sweep is above what it really takes at its
    peak, and not so far above that the budget refuses sweeps that would fit."""
    measured, estimate = map(int, _child(PEAK.replace("RUNS", "300_000"), {}).split())
    assert measured <= estimate <= 2.5 * measured, (measured, estimate)
