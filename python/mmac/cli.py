"""The ``mmac`` command line: ``mmac reproduce`` (the paper's figures and report) and
``mmac demo`` (Example 1's metrics in the terminal)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Dict, Optional, Sequence

import numpy as np

from . import __version__
from .errors import MmacError
from .experiments import example1, example1_controllers
from .experiments.calibration import HOLDS_SOMEWHERE
from .experiments.paper import PaperSettings
from .result import Result
from .simulation import simulate_state as simulate

__all__ = ["main"]

_METRICS = (
    ("parameter_convergence_time", "parameter convergence time (s)"),
    ("tracking_convergence_time", "tracking convergence time (s)"),
    ("final_parameter_error", "final |theta_hat - theta_p|"),
    ("final_tracking_error", "final |e_c|"),
    ("max_tracking_error", "max |e_c|"),
    ("ise", "ISE = int |e_c|^2 dt"),
)


def _format(value: float) -> str:
    if math.isnan(value):
        return "not reached"
    return f"{value:.4g}"


def metrics_table(results: Dict[str, Result]) -> str:
    """A plain-text table with one column per result and one row per metric."""
    names = list(results)
    label_width = max(len(label) for _, label in _METRICS)
    widths = [max(len(name), 12) for name in names]
    lines = [" " * label_width + " | " + " | ".join(n.rjust(w) for n, w in zip(names, widths))]
    lines.append("-" * len(lines[0]))
    for key, label in _METRICS:
        cells = [_format(getattr(results[n].metrics, key)).rjust(w) for n, w in zip(names, widths)]
        lines.append(label.ljust(label_width) + " | " + " | ".join(cells))
    cells = [f"{results[n].stats.wall_time * 1e3:.1f} ms".rjust(w) for n, w in zip(names, widths)]
    lines.append("wall time".ljust(label_width) + " | " + " | ".join(cells))
    return "\n".join(lines)


def demo(args: argparse.Namespace) -> int:
    """Example 1 with first level indirect control and second level (fixed, adaptive models)."""
    results = {
        name: simulate(example1(controller, t_final=args.t_final), backend=args.backend)
        for name, controller in example1_controllers(args.gamma, args.alpha_gain).items()
    }
    print("mmac demo: Example 1 of Narendra, Wang & Chen, 'The Rationale for Second Level Adaptation'")
    print("plant theta_p = [5, 3] (unstable), reference theta_m = [-24, -8], r = 10 sin t + 5 sin 3t,")
    print(
        f"models [-10,-10], [15,-10], [5,15]; gamma = {args.gamma}, alpha_gain = {args.alpha_gain}, "
        f"RK4 dt = 1e-3, {args.t_final:g} s, backend = {args.backend}"
    )
    print("bands: |theta_hat - theta_p| <= 2% of |theta_p|, |e_c| <= 0.01\n")
    print(metrics_table(results))
    return 0


def reproduce(args: argparse.Namespace) -> int:
    """The paper's experiments: figures, report.md and report.json in ``args.out``."""
    from .reproduce.run import reproduce as run

    settings = PaperSettings(square_period=args.square_period, backend=args.backend)
    done = run(
        args.out,
        only=args.only,
        format=args.format,
        settings=settings,
        progress=None if args.quiet else sys.stderr,
        quick=args.quick,
    )
    summary = done.report["summary"]
    verdicts = []
    if summary["claims"]:
        verdicts.append(f"{summary['holding']} of {summary['claims']} claims of the paper hold here")
        somewhere = summary["verdicts"][HOLDS_SOMEWHERE]
        if "calibration" in done.report and somewhere:
            verdicts.append(f"{somewhere} more under some of the choices the paper leaves open")
    if "sensitivity" in done.report:
        table = done.report["sensitivity"]
        verdicts.append(f"the conclusions hold in {table['holds']} of {table['cases']} sensitivity cases")
    if "robustness" in done.report:
        judged = [o["holds"] for o in done.report["robustness"]["observations"] if o["holds"] is not None]
        verdicts.append(f"{sum(judged)} of {len(judged)} robustness checks hold")
    print(
        f"mmac reproduce: wrote {len(done.files)} files to {done.out} in {done.wall_time:.1f} s"
        + "".join(f"; {verdict}" for verdict in verdicts)
        + f" (see {done.out / 'report.md'})"
    )
    return 0


def _positive_seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _add_reproduce(commands: Any) -> None:
    from .reproduce.run import FORMATS, STEPS

    parser = commands.add_parser(
        "reproduce",
        help="reproduce the paper's figures 1-7 and write report.md / report.json",
        description="Runs the experiments of Narendra, Wang & Chen, 'The Rationale for Second Level "
        "Adaptation', draws one figure per paper figure and writes report.md and report.json with "
        "the paper's claims next to the measured numbers.",
    )
    parser.add_argument("--out", default="mmac-results", help="output folder (default mmac-results/)")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=list(STEPS),
        metavar="NAME",
        help=f"run only these: {', '.join(STEPS)} (default: all)",
    )
    parser.add_argument("--format", choices=list(FORMATS), default="png", help="image format (default png)")
    parser.add_argument(
        "--square-period",
        type=_positive_seconds,
        default=PaperSettings.square_period,
        help="period of Experiment 2's square wave in s (default 40, the paper's 'period of 40 "
        "units'; 20 is its 'intervals of 10 units')",
    )
    parser.add_argument("--backend", choices=("rust", "numpy"), default="rust")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a smaller calibration of the open choices (256 settings, not 4096)",
    )
    parser.set_defaults(handler=reproduce)


def sweep(args: argparse.Namespace) -> int:
    """A TOML sweep configuration: per-run table, summary and distribution plot in ``args.out``."""
    from .sweep.config import load
    from .sweep.job import run_config

    config = load(args.config)
    done = run_config(
        config,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        table_format=args.format,
        progress=not args.quiet,
        store=args.store,
    )
    comparison = done["comparison"]
    print(
        f"mmac sweep: {config.runs} runs x {len(comparison.results)} methods; "
        f"wrote {len(done['files'])} files to {args.out}"
    )
    for name, result in comparison.results.items():
        times = result.metrics["parameter_convergence_time"]
        reached = times[np.isfinite(times)]
        median = f"{float(np.median(reached)):.3g} s" if reached.size else "never"
        resumed = getattr(result, "resumed_chunks", 0)
        note = f" ({resumed} chunks resumed from the store)" if resumed else ""
        print(
            f"  {name}: {result.wall_time:.2f} s{note}, {100 * reached.size / len(result):.1f} % converged, "
            f"median parameter convergence time {median}, {int((~result.success).sum())} failed"
        )
    return 0


def _add_sweep(commands: Any) -> None:
    from .sweep.job import TABLE_FORMATS

    parser = commands.add_parser(
        "sweep",
        help="run a Monte-Carlo sweep described in a TOML file",
        description="Runs every method of a TOML sweep configuration over the same sampled variations "
        "and writes runs.csv (or .parquet), summary.md, summary.json and distributions.png. Example "
        "configurations: examples/sweeps/*.toml.",
    )
    parser.add_argument("config", help="the TOML configuration")
    parser.add_argument("--out", default="mmac-sweep", help="output folder (default mmac-sweep/)")
    parser.add_argument(
        "--workers", type=int, default=None, help="threads of the local run (default: all cores)"
    )
    parser.add_argument(
        "--scheduler", default=None, help="address of a Dask scheduler (e.g. tcp://10.0.0.1:8786) to run on"
    )
    parser.add_argument(
        "--format", choices=list(TABLE_FORMATS), default="csv", help="table format (default csv)"
    )
    parser.add_argument(
        "--store",
        default=None,
        help="folder to keep the runs in as they finish (Parquet, one file per chunk): bounded "
        "memory, and the same command resumes an interrupted sweep; replaces runs.csv",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=sweep)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mmac", description=__doc__)
    parser.add_argument("--version", action="version", version=f"mmac {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    _add_reproduce(commands)
    _add_sweep(commands)
    demo_parser = commands.add_parser("demo", help="run the paper's Example 1 and print the metrics")
    demo_parser.add_argument("--t-final", type=float, default=30.0, help="duration in s (default 30)")
    demo_parser.add_argument("--gamma", type=float, default=1.0, help="first level gain (default 1)")
    demo_parser.add_argument(
        "--alpha-gain", type=float, default=1.0, help="gain of the alpha law (default 1)"
    )
    demo_parser.add_argument("--backend", choices=("rust", "numpy"), default="rust")
    demo_parser.set_defaults(handler=demo)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``mmac`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args))
    except KeyboardInterrupt:
        return 130
    except (MmacError, ImportError, OSError, ValueError, MemoryError) as exc:
        # Bad input, a failed run, a missing optional dependency, a full disk or too large a
        # request: a message, not a traceback.
        print(f"mmac {args.command}: error: {exc}", file=sys.stderr)
        return 1
