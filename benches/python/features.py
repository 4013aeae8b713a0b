"""Cost of each feature in a sweep: Example 1 with adaptive models (or the feature's own
controller) over R plants, 10 s, RK4 at dt = 1e-3, 2 threads, as ns per run-step and as a ratio
to the plain sweep measured in the same run.

Every number is the minimum over the repeats; the features are measured round-robin (one
repeat of each, then the next repeat), so slow phases of a shared machine spread over all of
them. Uses only the public API, so it also runs against older builds for comparison.

Usage: ``python benches/python/features.py [--runs 512] [--repeats 5] [--json out.json]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Dict, List, Tuple

import numpy as np

import mmac
from _output import write_json
from mmac import sampling
from mmac.experiments.example1 import EXAMPLE1_MODELS, example1


def features(t_final: float) -> List[Tuple[str, mmac.Scenario]]:
    """(name, scenario) for the plain sweep and each feature."""
    adaptive = mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=1.0, alpha_gain=1.0)
    plain = example1(adaptive, t_final=t_final, record_every=10**9)

    def law(**changes: Any) -> mmac.SecondLevel:
        return mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=True, gamma=1.0, alpha_gain=1.0, **changes)

    def with_controller(controller: Any) -> mmac.Scenario:
        return example1(controller, t_final=t_final, record_every=10**9)

    def with_plant(**changes: Any) -> mmac.Scenario:
        plant = mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0], **changes)
        return mmac.Scenario(
            plant=plant,
            reference=plain.reference,
            controller=adaptive,
            reference_input=plain.reference_input,
            t_final=t_final,
            record_every=10**9,
        )

    noisy = mmac.Scenario(
        plant=plain.plant,
        reference=plain.reference,
        controller=adaptive,
        reference_input=plain.reference_input,
        t_final=t_final,
        record_every=10**9,
        measurement_noise=mmac.GaussianNoise(std=0.01, seed=1),
    )
    return [
        ("plain", plain),
        ("sigma-modification", with_controller(law(modification=mmac.SigmaModification(0.1)))),
        ("e-modification", with_controller(law(modification=mmac.EModification(0.1)))),
        (
            "projection",
            with_controller(law(modification=mmac.Projection(lower=[-20, -20], upper=[20, 20]))),
        ),
        ("dead zone", with_controller(law(modification=mmac.DeadZone(0.01)))),
        ("normalized", with_controller(law(normalized=True))),
        ("simplex", with_controller(law(alpha_constraint="simplex"))),
        ("noise", noisy),
        ("actuator lag", with_plant(actuator=mmac.FirstOrderLag(0.02))),
        ("disturbance", with_plant(input_disturbance=mmac.signals.constant(0.2))),
        (
            "switching",
            with_controller(mmac.SwitchingTuning(models=EXAMPLE1_MODELS, adaptive=True, hysteresis=1e-4)),
        ),
        ("direct MRAC", with_controller(mmac.DirectMRAC(k0=[0.0, 0.0], gamma=1.0))),
        ("indirect MRAC", with_controller(mmac.IndirectMRAC(theta0=[0.0, 0.0], gamma=1.0))),
        (
            "Euler",
            example1(adaptive, t_final=t_final, record_every=10**9, method="euler"),
        ),
    ]


ROBUSTNESS = (
    "sigma-modification",
    "e-modification",
    "projection",
    "dead zone",
    "normalized",
    "simplex",
    "noise",
    "actuator lag",
    "disturbance",
    "switching",
)
"""The robustness features (the rest of :func:`features` are other controllers and methods)."""


def measure(
    cases: List[Tuple[str, mmac.Scenario]], runs: int, seconds: float, threads: int, repeats: int
) -> Dict[str, float]:
    """ns per run-step of each case's sweep over Example 1's box, the minimum of ``repeats``
    round-robin repeats."""
    plants = sampling.uniform_box(np.array([4.0, 2.0]), np.array([6.0, 4.0]), runs, seed=0)
    run_steps = runs * round(seconds / 1e-3)
    best: Dict[str, float] = {name: float("inf") for name, _ in cases}
    for _ in range(repeats):
        for name, scenario in cases:
            seeds = {"seeds": 7} if scenario.measurement_noise is not None else {}
            started = time.perf_counter()
            mmac.sweep(scenario, theta_p=plants, threads=threads, progress=False, **seeds)
            wall = time.perf_counter() - started
            best[name] = min(best[name], wall / run_steps * 1e9)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=512, help="plants per sweep")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time per run")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", default=None, help="also write the table to this file")
    args = parser.parse_args()
    cases = features(args.seconds)
    best = measure(cases, args.runs, args.seconds, args.threads, args.repeats)
    print(
        f"ns per run-step; Example 1, {args.runs} plants, {args.seconds:g} s, "
        f"{args.threads} threads; minimum of {args.repeats} repeats"
    )
    print(f"{'feature':<22}{'ns':>8}{'/ plain':>9}")
    for name, _ in cases:
        print(f"{name:<22}{best[name]:>8.1f}{best[name] / best['plain']:>8.2f}x")
    write_json(args.json, best, args.repeats)


if __name__ == "__main__":
    main()
