"""Speed of input-output sweeps (transfer-function plants, issue 13): the SIMD ensemble kernel
(``engine="auto"``) against the scalar loop (``engine="scalar"``) on the same runs, measured
side by side in one run, as ns per run-step on 1 and 2 threads, with the single run and the
NumPy reference for scale.

Workloads (RK4, dt = 1e-3, 2 s per run, plants from a box of coefficients of
``k(s + z) / (s^2 + a_1 s + a_0)``, the fixed coefficient simplex around it, N = 5):

* control, fixed bank, differential alpha law;
* control, adaptive bank, forgetting alpha law;
* identification, first level (one adaptive model).

Both engines give the same numbers bit for bit (tests/rust/output.rs); every figure is the
minimum over the repeats. ``--json FILE`` writes the table as JSON.

Usage: ``python benches/python/output_sweep.py [--runs 256] [--repeats 3] [--json out.json]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any, Callable, Dict, List

import mmac
from _output import write_json
from mmac import placement, sampling
from mmac import signals as sig

LOWER, UPPER = [1.6, 5.2, -1.2, 1.6], [2.4, 6.8, -0.2, 2.4]
BANK = placement.coefficient_simplex([1.5, 5.0, -1.5, 1.5], [2.5, 7.0, 1.5, 2.5], m=1)
T_FINAL, DT = 2.0, 1e-3


def workloads() -> Dict[str, mmac.Scenario]:
    common: Dict[str, Any] = dict(
        plant=mmac.TransferFunctionPlant([2.0, 6.0], [1.0, -1.0, 2.0]),
        reference_input=sig.sine(1.0, 1.0) + sig.sine(1.0, 2.3),
        t_final=T_FINAL,
        dt=DT,
        record_every=1000,
    )
    reference = mmac.OutputReferenceModel([1.0, 1.0], [1.0, 3.0, 2.0])
    return {
        "control, fixed, differential": mmac.Scenario(
            reference=reference, controller=mmac.OutputSecondLevel(BANK, alpha_gain=3.0), **common
        ),
        "control, adaptive, forgetting": mmac.Scenario(
            reference=reference,
            controller=mmac.OutputSecondLevel(
                BANK, adaptive=True, gamma=2.0, alpha_gain=2.0, estimator=mmac.Forgetting(0.1)
            ),
            **common,
        ),
        "identification, first level": mmac.Scenario(
            reference=None, controller=mmac.OutputIndirectMRAC(BANK[0], gamma=50.0, control=False), **common
        ),
    }


def best(repeats: int, call: Callable[[], Any]) -> float:
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json", default=None)
    options = parser.parse_args()
    steps = round(T_FINAL / DT)
    plants = sampling.uniform_box(LOWER, UPPER, runs=options.runs, seed=0)
    rows: List[Dict[str, Any]] = []
    print(f"ns per run-step, {options.runs} runs of {steps} RK4 steps, minimum of {options.repeats}")
    columns = ("single", "numpy", "scalar 1t", "ensemble 1t", "scalar 2t", "ensemble 2t", "speed-up 2t")
    print(f"{'workload':32} " + " ".join(f"{c:>12}" for c in columns))
    for name, scenario in workloads().items():
        single = mmac.simulate(scenario)
        short = scenario.replace(t_final=0.2)
        numpy_time = best(1, lambda short=short: mmac.simulate(short, backend="numpy"))
        row: Dict[str, Any] = {
            "workload": name,
            "single": single.stats.wall_time / single.stats.steps * 1e9,
            "numpy": numpy_time / 200 * 1e9,
        }
        for threads in (1, 2):
            for engine in ("scalar", "auto"):

                def run(s: mmac.Scenario = scenario, t: int = threads, e: str = engine) -> Any:
                    return mmac.sweep(s, theta_p=plants, threads=t, engine=e, progress=False)

                seconds = best(options.repeats, run)
                label = f"{'ensemble' if engine == 'auto' else 'scalar'} {threads}t"
                row[label] = seconds / (options.runs * steps) * 1e9
        check = mmac.sweep(scenario, theta_p=plants, progress=False)
        assert check.ensemble.all(), "the ensemble kernel took every run"
        row["speed-up 2t"] = row["scalar 2t"] / row["ensemble 2t"]
        rows.append(row)
        print(
            f"{name:32} " + " ".join(f"{row[c]:12.0f}" for c in columns[:-1]) + f" {row[columns[-1]]:11.2f}x"
        )
    write_json(options.json, rows, options.repeats)


if __name__ == "__main__":
    main()
