"""Side-by-side speed of the Rust engine and the NumPy reference, measured in one run.

Prints ns per RK4 step of a single Rust run at (n, N) = (2, 3) and (4, 5) with adaptive models
(the engine's own loop time and the end-to-end time of ``mmac.simulate`` including the
conversion of arguments and results), and the speed ratio of ``backend="rust"`` over
``backend="numpy"`` on the same scenario.

Usage: ``python benches/python/compare.py [--numpy-steps 2000] [--repeats 7]``. The machine is
shared and noisy: each number is the minimum over the repeats, and the ratio is taken between
numbers measured in this same run.
"""

from __future__ import annotations

import argparse
import time
from typing import Callable, List, Tuple

import numpy as np

import mmac
from mmac import experiments


def scenario(n: int, t_final: float) -> mmac.Scenario:
    """Example 1 for n = 2; a fourth-order analogue with five adaptive models for n = 4."""
    if n == 2:
        controller = mmac.SecondLevel(models=experiments.EXAMPLE1_MODELS, adaptive=True)
        return experiments.example1(controller, t_final=t_final, record_every=10)
    models = np.full((5, 4), -2.0) + 10.0 * np.eye(5, 4)
    return mmac.Scenario(
        plant=mmac.Plant(theta=[1.0, 2.0, 3.0, 4.0], x0=[1.0, 0.0, 0.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-1.0, -4.0, -6.0, -4.0]),
        controller=mmac.SecondLevel(models=models, adaptive=True),
        reference_input=experiments.example1_reference_input(),
        t_final=t_final,
        dt=1e-3,
        record_every=10,
    )


def best_of(repeats: int, run: Callable[[], mmac.Result]) -> Tuple[float, float]:
    """Minimum end-to-end wall time and minimum engine-reported wall time (s)."""
    wall: List[float] = []
    engine: List[float] = []
    for _ in range(repeats):
        started = time.perf_counter()
        result = run()
        wall.append(time.perf_counter() - started)
        engine.append(result.stats.wall_time)
    return min(wall), min(engine)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--numpy-steps", type=int, default=2000)
    parser.add_argument("--rust-steps", type=int, default=30000)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(f"RK4, dt = 1e-3, adaptive models, minimum of {args.repeats} repeats")
    print(
        f"{'':<16} {'rust engine ns/step':>20} {'rust simulate() ns/step':>24} "
        f"{'numpy ns/step':>14} {'rust/numpy speed-up':>20}"
    )
    for n in (2, 4):
        long_run = scenario(n, args.rust_steps * 1e-3)
        short_run = scenario(n, args.numpy_steps * 1e-3)
        rust_wall, rust_engine = best_of(args.repeats, lambda s=long_run: mmac.simulate(s))
        rust_short_wall, _ = best_of(args.repeats, lambda s=short_run: mmac.simulate(s))
        numpy_wall, _ = best_of(
            max(1, args.repeats // 3), lambda s=short_run: mmac.simulate(s, backend="numpy")
        )
        label = f"(n, N) = ({n}, {long_run.controller.n_models})"
        print(
            f"{label:<16} {rust_engine / args.rust_steps * 1e9:>20.1f} "
            f"{rust_wall / args.rust_steps * 1e9:>24.1f} {numpy_wall / args.numpy_steps * 1e9:>14.0f} "
            f"{numpy_wall / rust_short_wall:>19.0f}x"
        )
    print(f"(speed-up: end-to-end mmac.simulate over the same {args.numpy_steps}-step scenario)")


if __name__ == "__main__":
    main()
