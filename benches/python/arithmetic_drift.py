"""How far the fast arithmetic (fused multiply-add) drifts from the portable one, and what it
buys: for each scenario, both modes side by side, the largest gap of the trajectories relative
to their size, the gaps of the metrics, and the single run's ns per step in each mode.

Scenarios: Example 1 with adaptive and with fixed models and with first level control (30 s),
and the long time-varying run of the paper's Experiment 1 (third order plant, four fixed
models, 300 s). The gaps are what ``docs/conventions.md`` quotes.

Usage: ``python benches/python/arithmetic_drift.py [--json out.json]``
"""

from __future__ import annotations

import argparse
import json
from typing import Any, Dict, List, Tuple

import numpy as np

import mmac
from mmac.experiments.example1 import EXAMPLE1_MODELS, example1
from mmac.experiments.time_varying import time_varying_scenario, varying_models, varying_plant_theta


def scenarios() -> List[Tuple[str, mmac.Scenario]]:
    def bank(adaptive: bool) -> mmac.SecondLevel:
        return mmac.SecondLevel(models=EXAMPLE1_MODELS, adaptive=adaptive, gamma=1.0, alpha_gain=1.0)

    return [
        ("Example 1, adaptive models, 30 s", example1(bank(True), t_final=30.0, record_every=10)),
        ("Example 1, fixed models, 30 s", example1(bank(False), t_final=30.0, record_every=10)),
        (
            "Example 1, first level, 30 s",
            example1(mmac.IndirectMRAC(theta0=[0.0, 0.0], gamma=1.0), t_final=30.0, record_every=10),
        ),
        (
            "time-varying plant (Experiment 1), 300 s",
            time_varying_scenario(
                varying_plant_theta(),
                mmac.SecondLevel(models=varying_models(), adaptive=False, alpha_gain=10.0),
                t_final=300.0,
                record_every=10,
            ),
        ),
    ]


def relative_gap(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |a| over a recorded array."""
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(a))), 1e-300))


def ns_per_step(s: mmac.Scenario, repeats: int = 5) -> float:
    steps = round(s.t_final / s.dt)
    return min(mmac.simulate(s).stats.wall_time for _ in range(repeats)) / steps * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", default=None, help="also write the table to this file")
    args = parser.parse_args()
    rows: List[Dict[str, Any]] = []
    print(
        f"{'scenario':<44}{'x_p':>9}{'theta_hat':>11}{'u':>9}{'ise':>9}{'final e':>9}"
        f"{'ns port.':>10}{'ns fast':>9}"
    )
    for name, portable in scenarios():
        fast = portable.replace(arithmetic="fast")
        a, b = mmac.simulate(portable), mmac.simulate(fast)
        row: Dict[str, Any] = {"scenario": name}
        for field in ("x_p", "theta_hat", "u"):
            row[field] = relative_gap(getattr(a, field), getattr(b, field))
        row["ise"] = abs(a.metrics.ise - b.metrics.ise) / a.metrics.ise
        row["final_tracking_error"] = abs(a.metrics.final_tracking_error - b.metrics.final_tracking_error)
        row["ns_portable"], row["ns_fast"] = ns_per_step(portable), ns_per_step(fast)
        rows.append(row)
        print(
            f"{name:<44}{row['x_p']:>9.1e}{row['theta_hat']:>11.1e}{row['u']:>9.1e}{row['ise']:>9.1e}"
            f"{row['final_tracking_error']:>9.1e}{row['ns_portable']:>10.1f}{row['ns_fast']:>9.1f}"
        )
    print("gaps relative to the largest |value| of each array; 'final e' is |difference| of ||e_c(T)||")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as out:
            json.dump({"rows": rows}, out, indent=2)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
