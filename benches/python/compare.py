"""Side-by-side speed of the Rust engine (single runs and sweeps), the NumPy reference and
scipy's ``solve_ivp``, measured in one run, as ns per run-step.

For (n, N) in {(2, 3), (3, 4), (4, 5), (6, 10), (8, 16)} (RK4, dt = 1e-3, adaptive models), it
prints:

* Rust single run: the engine's own loop time of one ``mmac.simulate`` (recording every 100th
  step), per step;
* Rust sweep, 1 and 2 threads: wall time of ``mmac.sweep`` over R plants, per run-step, and the
  scaling from 1 to 2 threads;
* NumPy: the reference backend (``backend="numpy"``), per step;
* scipy: ``solve_ivp`` (RK45, rtol 1e-6, atol 1e-9) on the same right-hand side in NumPy, per
  1e-3 s of simulated time (the same unit of work as an RK4 step);

with the ratios of NumPy and scipy over the Rust single run and the 2-thread sweep, and the
cost growth: the exponent p of a least-squares fit ns ~ c n^p of the single run and of the
2-thread sweep over the sizes (the state dimension of the closed loop grows as n(N + 2)). The
machine is shared and noisy: every number is the minimum over the repeats, and ratios are taken
between numbers of this same run. ``--json FILE`` writes the table as JSON.

Usage: ``python benches/python/compare.py [--runs 200] [--repeats 5] [--json out.json]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable, Dict, List

import numpy as np

import mmac
from _output import write_json
from mmac import sampling

SIZES = ((2, 3), (3, 4), (4, 5), (6, 10), (8, 16))


def scenario(n: int, n_models: int, t_final: float, record_every: int = 100) -> mmac.Scenario:
    """A plant of order n with reference poles at -1, -2, ..., -n and N adaptive models around
    theta_p = [1, ..., 1] (a simplex scaled by 5 plus further random models; by 0.5 from n = 8,
    where the wider bank makes the loop diverge within 0.03 s at dt = 1e-3). The cost of a step
    does not depend on these values, only on the sizes; a run must not diverge, though, or
    it stops early."""
    poles = -np.arange(1.0, n + 1.0)
    theta_m = -np.real(np.poly(poles))[::-1][:-1]
    theta_p = np.ones(n)
    rng = np.random.default_rng(n * 100 + n_models)
    models = mmac.placement.random_hull(theta_p, n_models, rng, spread=5.0 if n < 8 else 0.5)
    return mmac.Scenario(
        plant=mmac.Plant(theta=list(theta_p), x0=[1.0] + [0.0] * (n - 1)),
        reference=mmac.ReferenceModel(theta=theta_m),
        controller=mmac.SecondLevel(models=models, adaptive=True, gamma=1.0, alpha_gain=1.0),
        reference_input=mmac.signals.sine(10.0, 1.0)
        + mmac.signals.sine(5.0, 3.0)
        + mmac.signals.sine(2.0, 0.5),
        t_final=t_final,
        dt=1e-3,
        record_every=record_every,
        record_excitation=False,
    )


def best(repeats: int, run: Callable[[], Any]) -> float:
    times: List[float] = []
    for _ in range(repeats):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return min(times)


def rust_single(s: mmac.Scenario, repeats: int) -> float:
    steps = round(s.t_final / s.dt)
    return min(mmac.simulate(s).stats.wall_time for _ in range(repeats)) / steps * 1e9


def rust_sweep(s: mmac.Scenario, runs: int, threads: int, repeats: int) -> float:
    steps = round(s.t_final / s.dt)
    plants = sampling.uniform_box(np.full(s.plant.n, 0.5), np.full(s.plant.n, 1.5), runs, seed=0)
    first = mmac.sweep(s, theta_p=plants, threads=threads, progress=False)
    if not first.success.all():  # diverged runs stop early: the number would flatter
        raise SystemExit(f"(n, N) = ({s.n}, {len(plants)}): {int((~first.success).sum())} runs diverged")
    wall = best(repeats, lambda: mmac.sweep(s, theta_p=plants, threads=threads, progress=False))
    return wall / (runs * steps) * 1e9


def numpy_reference(s: mmac.Scenario, repeats: int) -> float:
    steps = round(s.t_final / s.dt)
    return best(repeats, lambda: mmac.simulate(s, backend="numpy")) / steps * 1e9


def scipy_rk45(s: mmac.Scenario, repeats: int) -> float:
    from scipy.integrate import solve_ivp

    from mmac.reference import _ClosedLoop  # the reference's right-hand side

    system = _ClosedLoop(s)
    x0 = system.initial_state()

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return system.derivative(system.inputs(t), x)

    wall = best(repeats, lambda: solve_ivp(rhs, (0.0, s.t_final), x0, method="RK45", rtol=1e-6, atol=1e-9))
    return wall / (s.t_final / s.dt) * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200, help="runs per sweep")
    parser.add_argument("--sweep-seconds", type=float, default=10.0, help="simulated time per sweep run")
    parser.add_argument("--single-seconds", type=float, default=30.0, help="simulated time of a single run")
    parser.add_argument("--numpy-seconds", type=float, default=1.0, help="simulated time of the NumPy run")
    parser.add_argument("--scipy-seconds", type=float, default=2.0, help="simulated time of the scipy run")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", default=None, help="also write the table to this file")
    parser.add_argument("--no-reference", action="store_true", help="skip the NumPy and scipy columns")
    args = parser.parse_args()
    rows: List[Dict[str, Any]] = []
    header = (
        f"{'(n, N)':<9}{'single':>9}{'sweep 1t':>10}{'sweep 2t':>10}{'scaling':>9}{'numpy':>11}{'scipy':>11}"
        f"{'numpy/single':>14}{'scipy/single':>14}{'numpy/sweep2t':>15}"
    )
    print(f"ns per run-step; RK4, dt = 1e-3, adaptive models; minimum of {args.repeats} repeats")
    print(header)
    for n, n_models in SIZES:
        row: Dict[str, Any] = {"n": n, "N": n_models}
        row["rust_single"] = rust_single(scenario(n, n_models, args.single_seconds), args.repeats)
        sweep_scenario = scenario(n, n_models, args.sweep_seconds)
        row["rust_sweep_1_thread"] = rust_sweep(sweep_scenario, args.runs, 1, args.repeats)
        row["rust_sweep_2_threads"] = rust_sweep(sweep_scenario, args.runs, 2, args.repeats)
        row["scaling_1_to_2_threads"] = row["rust_sweep_1_thread"] / row["rust_sweep_2_threads"]
        row["numpy"] = row["scipy_rk45"] = float("nan")
        if not args.no_reference:
            reference_repeats = max(1, args.repeats // 2)
            row["numpy"] = numpy_reference(scenario(n, n_models, args.numpy_seconds), reference_repeats)
            try:
                row["scipy_rk45"] = scipy_rk45(scenario(n, n_models, args.scipy_seconds), reference_repeats)
            except ImportError:
                pass
        rows.append(row)
        print(
            f"({n}, {n_models}){'':<3}{row['rust_single']:>9.1f}{row['rust_sweep_1_thread']:>10.1f}"
            f"{row['rust_sweep_2_threads']:>10.1f}{row['scaling_1_to_2_threads']:>8.2f}x{row['numpy']:>11.0f}"
            f"{row['scipy_rk45']:>11.0f}{row['numpy'] / row['rust_single']:>13.0f}x"
            f"{row['scipy_rk45'] / row['rust_single']:>13.0f}x"
            f"{row['numpy'] / row['rust_sweep_2_threads']:>14.0f}x"
        )
    growth = {key: growth_exponent(rows, key) for key in ("rust_single", "rust_sweep_2_threads")}
    print(
        "cost growth with the plant order n (fit ns ~ c n^p over the sizes): "
        f"single run p = {growth['rust_single']:.2f}, "
        f"sweep on 2 threads p = {growth['rust_sweep_2_threads']:.2f}"
    )
    for row in rows:
        row["growth_exponent"] = growth
    write_json(args.json, rows, args.repeats)


def growth_exponent(rows: List[Dict[str, Any]], key: str) -> float:
    """The slope p of log(ns) = log(c) + p log(n) by least squares over the rows."""
    n = np.log([row["n"] for row in rows])
    cost = np.log([row[key] for row in rows])
    return float(np.polyfit(n, cost, 1)[0])


if __name__ == "__main__":
    main()
