"""Exact instruction counts per step of the Rust engine, from callgrind: the regression gate
next to criterion's timings (wall time on a shared machine is noisy; instruction counts of the
same binary and inputs are not).

Builds the ``instructions`` bench target (``benches/instructions.rs``, bench profile: fat LTO,
one codegen unit, as the wheel), runs each workload under ``valgrind --tool=callgrind`` at two
step counts and reports the difference over the extra steps, so set-up and tear-down cancel:

* ``run``: one ``run_prepared`` (metrics, checks, a record every 100 steps), per step;
* ``step``: ``Stepper::advance`` alone (the vector field and RK4), per step;
* ``ensemble``: 8 runs through the batch engine on one thread, per run-step, with the SIMD
  kernel (AVX2: valgrind does not run AVX-512) and with the scalar loop; with fixed models,
  with the two after-step rules the kernel runs on all lanes at once (simplex, switching), with
  the projection and with measurement noise; at (n, N) = (2, 3), (4, 5) and (6, 10), the last
  on the run-time-sized loops.

Usage: ``python benches/python/instructions.py [--json out.json] [--steps 2000]``
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import tempfile
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from _output import write_json

ROOT = Path(__file__).resolve().parents[2]

# Runs of the harness's `ensemble` workload (`benches/instructions.rs`), and the steps of the
# shorter of the two runs whose difference is counted.
ENSEMBLE_RUNS = 8
BASE_STEPS = 1000

# (workload, n, controller, engine) with engine None where there is no choice.
CASES: List[Tuple[str, int, str, Optional[str]]] = [
    ("step", 2, "adaptive", None),
    ("step", 4, "adaptive", None),
    ("run", 2, "adaptive", None),
    ("run", 2, "fixed", None),
    ("run", 2, "indirect", None),
    ("run", 4, "adaptive", None),
    ("ensemble", 2, "adaptive", "simd"),
    ("ensemble", 2, "adaptive", "scalar"),
    ("ensemble", 2, "fixed", "simd"),
    ("ensemble", 2, "simplex", "simd"),
    ("ensemble", 2, "projection", "simd"),
    ("ensemble", 2, "switching", "simd"),
    ("ensemble", 4, "adaptive", "simd"),
    ("ensemble", 6, "adaptive", "simd"),
    ("ensemble", 2, "noise", "simd"),
]


def build(target_dir: Optional[str]) -> Path:
    """Builds the harness and returns its path."""
    env = dict(os.environ)
    if target_dir:
        env["CARGO_TARGET_DIR"] = target_dir
    out = subprocess.run(
        ["cargo", "bench", "--bench", "instructions", "--no-run", "--message-format=json"],
        cwd=ROOT,
        env=env,
        check=True,
        stdout=subprocess.PIPE,
    ).stdout.decode()
    for line in out.splitlines():
        message = json.loads(line)
        if message.get("reason") == "compiler-artifact" and message["target"]["name"] == "instructions":
            if message.get("executable"):
                return Path(message["executable"])
    raise SystemExit("cargo did not report the instructions harness")


def run_callgrind(
    binary: Path, args: List[str], env: Dict[str, str], out_file: Path, dump_instr: bool = False
) -> int:
    """Runs the harness with `args` under callgrind, writing its profile to `out_file`
    (``--dump-instr=yes`` if `dump_instr`), and returns the whole program's instruction count."""
    flags = ["--dump-instr=yes"] if dump_instr else []
    subprocess.run(
        ["valgrind", "--tool=callgrind", *flags, f"--callgrind-out-file={out_file}", str(binary), *args],
        env=env,
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    summary = re.search(
        r"^summary:\s+(\d+)", out_file.read_text(encoding="utf-8", errors="replace"), re.MULTILINE
    )
    if summary is None:
        raise SystemExit(f"no summary in the callgrind output of {args}")
    return int(summary.group(1))


def count(binary: Path, case: Tuple[str, int, str, Optional[str]], steps: int, mode: str) -> int:
    """Instructions executed by the harness for `case` over `steps` steps (whole program)."""
    workload, n, controller, engine = case
    env = dict(os.environ, MMAC_ARITHMETIC=mode)
    if engine == "scalar":
        env["MMAC_ENGINE"] = "scalar"
    with tempfile.TemporaryDirectory() as tmp:
        return run_callgrind(
            binary, [workload, str(n), controller, str(steps)], env, Path(tmp) / "callgrind.out"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="extra steps the difference is taken over")
    parser.add_argument("--modes", default="portable", help="comma-separated arithmetic modes")
    parser.add_argument("--target-dir", default=None, help="CARGO_TARGET_DIR for the build")
    parser.add_argument("--binary", default=None, help="a harness already built (skips the build)")
    parser.add_argument("--json", default=None, help="also write the table to this file")
    args = parser.parse_args()
    binary = Path(args.binary) if args.binary else build(args.target_dir)
    rows: List[Dict[str, object]] = []
    print(f"instructions per step (per run-step for ensembles), difference over {args.steps} steps")
    for mode in args.modes.split(","):
        for case in CASES:
            workload, n, controller, engine = case
            extra = count(binary, case, BASE_STEPS + args.steps, mode) - count(binary, case, BASE_STEPS, mode)
            per_step = extra / args.steps / (ENSEMBLE_RUNS if workload == "ensemble" else 1)
            label = f"{workload} n={n} {controller}" + (f" {engine}" if engine else "")
            print(f"{mode:<9} {label:<32} {per_step:>10.0f}")
            rows.append(
                {
                    "mode": mode,
                    "workload": workload,
                    "n": n,
                    "controller": controller,
                    "engine": engine,
                    "instructions_per_step": per_step,
                }
            )
    write_json(args.json, rows, unit="instructions per run-step")


if __name__ == "__main__":
    main()
