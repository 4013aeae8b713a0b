"""The experiments of the paper's design questions run, write their files and support the
claims stated in docs/findings.md."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import mmac
from mmac import experiments


def test_algebraic_estimation_recovers_alpha_star_at_every_instant() -> None:
    data = experiments.algebraic_estimation()
    assert [row["instant (s)"] for row in data["rows"]] == [0.5, 1.0, 1.5]
    for row in data["rows"]:
        np.testing.assert_allclose(row["alpha estimated"], row["alpha*"], atol=1e-4)
    # The later the switch, the further the open-loop unstable plant drifts first.
    peaks = [row["peak abs(e_c1) after the switch"] for row in data["rows"]]
    assert peaks == sorted(peaks)


def test_number_and_placement_favours_loose_simplices_and_more_random_models() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", mmac.HullWarning)  # every bank contains its plant
        rows = {row["placement"]: row for row in experiments.number_and_placement()["rows"]}
    assert rows["loose simplex (margin 1)"]["median time (s)"] < rows["tight simplex"]["median time (s)"]
    assert rows["random hulls, N = 8"]["median time (s)"] < rows["random hulls, N = 3"]["median time (s)"]
    assert rows["loose simplex (margin 1)"]["converged"] == "6/6"


def test_fixed_adaptive_hybrid_table_has_every_combination() -> None:
    data = experiments.fixed_adaptive_hybrid(t_final=20.0)
    keys = {(row["plant"], row["bank"]) for row in data["rows"]}
    assert keys == {(p, b) for p in ("constant", "time-varying") for b in ("fixed", "adaptive", "hybrid")}
    constant = {row["bank"]: row for row in data["rows"] if row["plant"] == "constant"}
    assert constant["fixed"]["RMS norm(theta_hat - theta_p), 2nd half"] < 1e-6
    assert constant["adaptive"]["RMS norm(theta_hat - theta_p), 2nd half"] < 1e-6


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_run_design_experiments_writes_tables_and_figures(tmp_path) -> None:
    data = experiments.run_design_experiments(str(tmp_path))
    for name in ("algebraic_estimation", "number_and_placement", "fixed_adaptive_hybrid"):
        table = (tmp_path / f"{name}.md").read_text()
        assert table.startswith("| ") and table.count("\n") == len(data[name]["rows"]) + 2
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
