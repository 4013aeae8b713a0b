"""Writes the fixtures of the Rust integration tests with the NumPy reference implementation.

Run from the repository root: ``python tests/data/make_fixtures.py``. Each CSV holds one
controller on Example 1 of the paper (2 s, dt = 1e-3, every 50th step) with the columns named
in its header; ``tests/rust/engine.rs`` builds the same scenarios and compares.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import mmac
from mmac import signals as sig

HERE = Path(__file__).parent
MODELS = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]]
CONTROLLERS = {
    "direct": mmac.DirectMRAC(gamma=1.0),
    "indirect": mmac.IndirectMRAC(theta0=[0.0, 0.0], gamma=1.0),
    "second_level_fixed": mmac.SecondLevel(models=MODELS, adaptive=False),
    "second_level_adaptive": mmac.SecondLevel(models=MODELS, adaptive=True),
}


def scenario(controller: mmac.model.controllers.Controller) -> mmac.Scenario:
    return mmac.Scenario(
        plant=mmac.Plant(theta=[5.0, 3.0], x0=[1.0, 0.0]),
        reference=mmac.ReferenceModel(theta=[-24.0, -8.0]),
        controller=controller,
        reference_input=sig.sine(10.0, 1.0) + sig.sine(5.0, 3.0),
        t_final=2.0,
        dt=1e-3,
        record_every=50,
    )


def main() -> None:
    for name, controller in CONTROLLERS.items():
        result = mmac.simulate(scenario(controller), backend="numpy")
        columns = {"time": result.time, "u": result.u}
        for j in range(2):
            columns[f"x_p{j}"] = result.x_p[:, j]
            columns[f"x_m{j}"] = result.x_m[:, j]
            columns[f"theta_hat{j}"] = result.theta_hat[:, j]
        if result.alpha is not None:
            for i in range(result.alpha.shape[1]):
                columns[f"alpha{i}"] = result.alpha[:, i]
        table = np.column_stack(list(columns.values()))
        np.savetxt(
            HERE / f"example1_{name}.csv",
            table,
            delimiter=",",
            header=",".join(columns),
            comments="",
            fmt="%.17g",
        )


if __name__ == "__main__":
    main()
