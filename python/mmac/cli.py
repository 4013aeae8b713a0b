"""The ``mmac`` command line: ``mmac demo``."""

from __future__ import annotations

import argparse
import math
from typing import Dict, Optional, Sequence

from . import __version__
from .experiments import example1, example1_controllers
from .result import Result
from .simulation import simulate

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mmac", description=__doc__)
    parser.add_argument("--version", action="version", version=f"mmac {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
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
