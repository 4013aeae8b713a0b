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

Then the table of issue 12's targets: the rows above, the worst robustness feature over the plain
sweep (``features.py``), 10 000 runs of Example 1 (30 s, fixed models, 2 threads: wall time and
the peak memory the sweep adds) and the scaling from 1 to 2 threads. With ``--baseline DIR`` (a
directory holding a built ``mmac`` package, say the previous commit's wheel unpacked) every
measurement runs in a child process, alternately under the baseline and under this tree, so the
"before" column is measured side by side with "now" in the same run.

Last, each missed target is explained by its profile (``where_time_goes.py``'s
``where-time-goes-results.json``, or ``--profile FILE``): the instructions a step of that
workload executes and where they go, the rate this machine executed them at in this run
(instructions per ns per core: the profile's count over the measured time), and the instruction
budget the target would leave at that rate, next to the floating-point arithmetic alone; for a
robustness feature over the bound, its instruction ratio to the plain sweep and the parts its
extra instructions go to. The profiles are of the harness's scenarios (Example 1 and its
analogues at the same sizes, ``benches/common``): the single run's reference input there has
two sinusoids where this script's has three, so its rate is a few per cent high.

``--arithmetic fast`` measures this tree with fused multiply-add (``Scenario.arithmetic``); the
baseline always computes portably.

Usage: ``python benches/python/compare.py [--runs 200] [--repeats 5] [--json out.json]
[--baseline DIR] [--arithmetic fast] [--profile FILE]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

import mmac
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


def in_arithmetic(s: mmac.Scenario, arithmetic: str) -> mmac.Scenario:
    """``s`` in the given arithmetic (left alone when portable, so that builds from before the
    field existed run it too)."""
    return s if arithmetic == "portable" else s.replace(arithmetic=arithmetic)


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


def measure_size(n: int, n_models: int, args: argparse.Namespace) -> Dict[str, Any]:
    """The row of one size: single run, sweeps on 1 and 2 threads, NumPy and scipy."""
    row: Dict[str, Any] = {"n": n, "N": n_models}
    single = in_arithmetic(scenario(n, n_models, args.single_seconds), args.arithmetic)
    row["rust_single"] = rust_single(single, args.repeats)
    sweep_scenario = in_arithmetic(scenario(n, n_models, args.sweep_seconds), args.arithmetic)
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
    return row


# Issue 12's Example 1 workload: each run 30 s of simulated time, RK4 with dt = 1e-3.
EXAMPLE1_SECONDS = 30.0
EXAMPLE1_STEPS = round(EXAMPLE1_SECONDS / 1e-3)


def measure_example1_10k(args: argparse.Namespace) -> Dict[str, Any]:
    """10 000 runs of Example 1 (30 s each, fixed models) on 2 threads: wall time (s) and the
    peak resident memory the sweep adds to the process (MB; Linux reports ru_maxrss in KiB).
    Run once, in a fresh process, so that the peak is this sweep's."""
    from mmac.experiments.example1 import EXAMPLE1_MODELS, example1

    fixed = mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=False, gamma=1.0, alpha_gain=1.0)
    base = in_arithmetic(example1(fixed, t_final=EXAMPLE1_SECONDS, record_every=10**9), args.arithmetic)
    plants = sampling.uniform_box(np.array([4.0, 2.0]), np.array([6.0, 4.0]), args.example1_runs, seed=0)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    started = time.perf_counter()
    result = mmac.sweep(base, theta_p=plants, threads=2, progress=False)
    wall = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if not result.success.all():
        raise SystemExit("Example 1's box: some runs diverged")
    return {"runs": args.example1_runs, "seconds": wall, "memory_mb": (peak - before) / 1024}


def measure_robustness(args: argparse.Namespace) -> Dict[str, Any]:
    """ns per run-step of the plain Example 1 sweep and of each robustness feature (features.py),
    2 threads."""
    import features

    wanted = ("plain", *features.ROBUSTNESS)
    cases = [
        (name, in_arithmetic(case, args.arithmetic))
        for name, case in features.features(args.sweep_seconds)
        if name in wanted
    ]
    return features.measure(cases, args.runs, args.sweep_seconds, 2, args.repeats)


def measure(item: str, args: argparse.Namespace) -> Dict[str, Any]:
    if item.startswith("size:"):
        n, n_models = (int(v) for v in item.split(":")[1:])
        return measure_size(n, n_models, args)
    if item == "example1_10k":
        return measure_example1_10k(args)
    if item == "robustness":
        return measure_robustness(args)
    raise SystemExit(f"unknown item {item}")


def in_child(item: str, package: Optional[str], argv: List[str]) -> Dict[str, Any]:
    """`measure(item)` in a fresh Python process, with `package` (a directory holding `mmac`)
    first on the path if given, else this process's `mmac`."""
    here = str(Path(__file__).resolve().parent)
    path = [package] if package else []
    path += [os.path.dirname(os.path.dirname(mmac.__file__)), here]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    # NumPy's OpenBLAS threads spin for a while after a call and would take a core from the
    # sweep's threads (seen in perf as 11 % of a profile); mmac itself calls no BLAS.
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    out = subprocess.run(
        [sys.executable, __file__, "--child", item, *argv], env=env, check=True, stdout=subprocess.PIPE
    ).stdout.decode()
    return json.loads(out.splitlines()[-1])


def print_sizes(rows: List[Dict[str, Any]], repeats: int) -> None:
    print(f"ns per run-step; RK4, dt = 1e-3, adaptive models; minimum of {repeats} repeats")
    print(
        f"{'(n, N)':<9}{'single':>9}{'sweep 1t':>10}{'sweep 2t':>10}{'scaling':>9}{'numpy':>11}{'scipy':>11}"
        f"{'numpy/single':>14}{'scipy/single':>14}{'numpy/sweep2t':>15}"
    )
    for row in rows:
        print(
            f"({row['n']}, {row['N']}){'':<3}{row['rust_single']:>9.1f}{row['rust_sweep_1_thread']:>10.1f}"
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


# Issue 12's targets: (label, how to read the number from the results, target, unit); the
# comparison is "at most" except for the scaling, "at least".
def _size(results: Dict[str, Any], n: int, key: str) -> float:
    return float(next(row[key] for row in results["sizes"] if row["n"] == n))


TARGETS: List[Any] = [
    ("single run (2, 3), ns/step", lambda r: _size(r, 2, "rust_single"), 70.0),
    ("sweep (2, 3), 2 threads, ns/run-step", lambda r: _size(r, 2, "rust_sweep_2_threads"), 10.0),
    ("sweep (4, 5), 2 threads", lambda r: _size(r, 4, "rust_sweep_2_threads"), 40.0),
    ("sweep (6, 10), 2 threads", lambda r: _size(r, 6, "rust_sweep_2_threads"), 150.0),
    (
        "worst robustness feature / plain",
        lambda r: max(v for k, v in r["robustness"].items() if k != "plain") / r["robustness"]["plain"],
        1.5,
    ),
    ("10 000 runs of Example 1, s", lambda r: r["example1_10k"]["seconds"], 2.5),
    ("10 000 runs of Example 1, MB", lambda r: r["example1_10k"]["memory_mb"], 100.0),
    ("scaling 1 -> 2 threads at (2, 3)", lambda r: _size(r, 2, "scaling_1_to_2_threads"), 1.85),
]


def print_targets(now: Dict[str, Any], before: Optional[Dict[str, Any]]) -> List[Dict[str, Any]]:
    note = " (before: the --baseline build, measured alternately)" if before else ""
    print(f"\nissue 12's targets{note}")
    print(f"{'workload':<40}{'before':>9}{'now':>9}{'target':>9}  met")
    table = []
    for label, read, target in TARGETS:
        value = read(now)
        previous = read(before) if before else float("nan")
        met = value >= target if "scaling" in label else value <= target
        print(f"{label:<40}{previous:>9.2f}{value:>9.2f}{target:>9.2f}  {'yes' if met else 'no'}")
        table.append({"workload": label, "before": previous, "now": value, "target": target, "met": met})
    return table


# Where each target's time goes: (target label, the where_time_goes.py case behind it, the threads it
# runs on, the measured ns per run-step read from the results).
PROFILED: List[Any] = [
    ("single run (2, 3), ns/step", ("run", 2, "adaptive"), 1, lambda r: _size(r, 2, "rust_single")),
    (
        "sweep (2, 3), 2 threads, ns/run-step",
        ("ensemble", 2, "adaptive"),
        2,
        lambda r: _size(r, 2, "rust_sweep_2_threads"),
    ),
    (
        "sweep (4, 5), 2 threads",
        ("ensemble", 4, "adaptive"),
        2,
        lambda r: _size(r, 4, "rust_sweep_2_threads"),
    ),
    (
        "sweep (6, 10), 2 threads",
        ("ensemble", 6, "adaptive"),
        2,
        lambda r: _size(r, 6, "rust_sweep_2_threads"),
    ),
    (
        "10 000 runs of Example 1, s",
        ("ensemble", 2, "fixed"),
        2,
        lambda r: r["example1_10k"]["seconds"] / (r["example1_10k"]["runs"] * EXAMPLE1_STEPS) * 1e9,
    ),
]


def _listing(values: Dict[str, float]) -> str:
    """``name count, ...`` of the entries of at least one instruction."""
    return ", ".join(f"{name} {value:.0f}" for name, value in values.items() if value >= 1.0)


def load_profiles(path: str, mode: str) -> Dict[Tuple[str, int, str], Dict[str, Any]]:
    """where_time_goes.py's rows of `mode` by case, or nothing if the file is missing."""
    if not os.path.exists(path):
        return {}
    with open(path, encoding="utf-8") as source:
        rows = json.load(source)["rows"]
    return {(row["workload"], row["n"], row["controller"]): row for row in rows if row["mode"] == mode}


def explain_misses(
    table: List[Dict[str, Any]], now: Dict[str, Any], profiles: Dict[Tuple[str, int, str], Dict[str, Any]]
) -> List[Dict[str, Any]]:
    """For each missed target with a profile: the instructions a step executes, where they go,
    the rate this machine executed them at in this run (instructions per ns per core), and the
    instruction budget the target leaves at that rate. Returns the explanations for the JSON."""
    missed = {row["workload"] for row in table if not row["met"]}
    explanations: List[Dict[str, Any]] = []
    if not profiles:
        print("\n(no where-time-goes-results.json: run where_time_goes.py to explain the misses)")
        return explanations
    print("\nwhere the time goes (where_time_goes.py, callgrind instructions per run-step)")
    for label, case, threads, read in PROFILED:
        if label not in missed or case not in profiles:
            continue
        profile = profiles[case]
        target = next(row["target"] for row in table if row["workload"] == label)
        measured = read(now)
        if "Example 1" in label:  # the target is in seconds for all the runs
            target = target / (now["example1_10k"]["runs"] * EXAMPLE1_STEPS) * 1e9
        rate = profile["total"] / (measured * threads)
        budget = target * threads * rate
        arithmetic = profile["kinds"].get("floating-point arithmetic", 0.0)
        print(
            f"{label}: {measured:.1f} against {target:.1f} ns per run-step\n"
            f"    {profile['total']:.0f} instructions per run-step, executed at {rate:.2f} per ns per core "
            f"in this run ({threads} thread(s)); the target leaves {budget:.0f} at that rate "
            f"({budget / profile['total']:.0%})\n"
            f"    by kind: {_listing(profile['kinds'])}\n"
            f"    by part: {_listing(profile['parts'])}"
        )
        explanations.append(
            {
                "workload": label,
                "case": list(case),
                "instructions": profile["total"],
                "instructions_per_ns_per_core": rate,
                "instruction_budget_at_target": budget,
                "floating_point_arithmetic": arithmetic,
                "parts": profile["parts"],
                "kinds": profile["kinds"],
            }
        )
    if "worst robustness feature / plain" in missed:
        plain = profiles.get(("ensemble", 2, "adaptive"))
        ratios = {k: v / now["robustness"]["plain"] for k, v in now["robustness"].items() if k != "plain"}
        for name, ratio in sorted(ratios.items(), key=lambda item: -item[1]):
            if ratio <= 1.5:
                continue
            feature = profiles.get(("ensemble", 2, name))
            if feature is None or plain is None:
                print(
                    f"{name}: {ratio:.2f}x the plain sweep, and no profile of it (where_time_goes.py CASES)"
                )
                continue
            extra = {
                part: value - plain["parts"].get(part, 0.0)
                for part, value in feature["parts"].items()
                if abs(value - plain["parts"].get(part, 0.0)) >= 1.0
            }
            where = ", ".join(
                f"{part} {value:+.0f}" for part, value in sorted(extra.items(), key=lambda i: -i[1])
            )
            counted = feature["total"] / plain["total"]
            print(
                f"{name}: {ratio:.2f}x the plain sweep in wall time, {counted:.2f}x "
                f"in instructions ({feature['total']:.0f} against {plain['total']:.0f}); the extra: {where}"
            )
            explanations.append(
                {
                    "workload": f"robustness feature {name}",
                    "wall_ratio": ratio,
                    "instruction_ratio": counted,
                    "extra_by_part": extra,
                }
            )
    return explanations


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200, help="runs per sweep")
    parser.add_argument("--sweep-seconds", type=float, default=10.0, help="simulated time per sweep run")
    parser.add_argument("--single-seconds", type=float, default=30.0, help="simulated time of a single run")
    parser.add_argument("--numpy-seconds", type=float, default=1.0, help="simulated time of the NumPy run")
    parser.add_argument("--scipy-seconds", type=float, default=2.0, help="simulated time of the scipy run")
    parser.add_argument("--example1-runs", type=int, default=10_000, help="runs of the Example 1 sweep")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", default=None, help="also write the table to this file")
    parser.add_argument("--no-reference", action="store_true", help="skip the NumPy and scipy columns")
    parser.add_argument("--baseline", default=None, help="a directory with an older mmac build")
    parser.add_argument(
        "--arithmetic", default="portable", choices=("portable", "fast"), help="this tree's arithmetic"
    )
    parser.add_argument(
        "--profile",
        default=str(Path(__file__).resolve().parent / "where-time-goes-results.json"),
        help="where_time_goes.py's JSON, to explain the missed targets with",
    )
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.child, args)))
        return
    # What a child measures with: every setting but the output and the baseline.
    settings = (
        "runs",
        "sweep_seconds",
        "single_seconds",
        "numpy_seconds",
        "scipy_seconds",
        "example1_runs",
        "repeats",
    )
    argv = [part for name in settings for part in (f"--{name.replace('_', '-')}", str(getattr(args, name)))]
    if args.no_reference:
        argv.append("--no-reference")
    items = [f"size:{n}:{m}" for n, m in SIZES] + ["robustness", "example1_10k"]
    now: Dict[str, Any] = {"sizes": []}
    before: Optional[Dict[str, Any]] = {"sizes": []} if args.baseline else None
    for item in items:
        # Baseline first, then this tree, for every item: slow phases of the machine hit both.
        results = [(before, args.baseline)] if before is not None else []
        for target, package in [*results, (now, None)]:
            # The baseline computes portably (it may predate the field).
            mode = [] if package else ["--arithmetic", args.arithmetic]
            value = in_child(item, package, argv + mode)
            if item.startswith("size:"):
                target["sizes"].append(value)
            else:
                target[item] = value
    if before is not None:
        print("before (--baseline):")
        print_sizes(before["sizes"], args.repeats)
        print("now:")
    print_sizes(now["sizes"], args.repeats)
    print(f"\nrobustness features, ns per run-step (plain {now['robustness']['plain']:.1f}):")
    for name, value in now["robustness"].items():
        print(f"  {name:<22}{value:>8.1f}{value / now['robustness']['plain']:>7.2f}x")
    table = print_targets(now, before)
    explanations = explain_misses(table, now, load_profiles(args.profile, args.arithmetic))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as out:
            json.dump(
                {
                    "unit": "ns per run-step",
                    "repeats": args.repeats,
                    "rows": now["sizes"],
                    "now": now,
                    "before": before,
                    "targets": table,
                    "explanations": explanations,
                },
                out,
                indent=2,
            )
        print(f"wrote {args.json}")


def growth_exponent(rows: List[Dict[str, Any]], key: str) -> float:
    """The slope p of log(ns) = log(c) + p log(n) by least squares over the rows."""
    n = np.log([row["n"] for row in rows])
    cost = np.log([row[key] for row in rows])
    return float(np.polyfit(n, cost, 1)[0])


if __name__ == "__main__":
    main()
