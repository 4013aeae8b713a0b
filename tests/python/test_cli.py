"""The ``mmac`` command line."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mmac import cli


def test_demo_prints_the_three_methods_and_their_metrics(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["demo", "--t-final", "5"]) == 0
    out = capsys.readouterr().out
    for column in ("first level (indirect)", "second level, fixed models", "second level, adaptive models"):
        assert column in out
    for row in ("parameter convergence time", "tracking convergence time", "ISE"):
        assert row in out
    # 5 s is too short for any method to enter the 2 % parameter band.
    assert "not reached" in out


def test_demo_on_the_numpy_backend_prints_the_same_numbers(capsys: pytest.CaptureFixture[str]) -> None:
    cli.main(["demo", "--t-final", "0.5"])
    rust = capsys.readouterr().out.splitlines()
    cli.main(["demo", "--t-final", "0.5", "--backend", "numpy"])
    numpy = capsys.readouterr().out.splitlines()
    # Every line but the backend name and the wall times is identical.
    differing = [(a, b) for a, b in zip(rust, numpy) if a != b]
    assert all("backend" in a or "wall time" in a for a, _ in differing), differing


def test_python_dash_m_runs_the_command() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mmac", "demo", "--t-final", "1"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "second level" in done.stdout


def test_unknown_command_is_a_usage_error() -> None:
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["no-such-command"])
    assert exit_info.value.code == 2
