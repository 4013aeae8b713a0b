"""Where the time goes: the instructions of a step (a run-step for ensembles) broken down by the
part of the engine that executes them and by kind of instruction, from callgrind. This is the
profile ``compare.py`` explains issue 12's missed targets with.

Each case of the ``instructions`` harness (``benches/instructions.rs``) runs under
``valgrind --tool=callgrind --dump-instr=yes`` at two step counts; every instruction of the
harness binary is charged to the first source line of ours in its inline stack
(``callgrind_profile.py``), a call into a library (libm's ``sin`` and ``log``, libc) to the line
that made it, and the difference over the extra steps is divided by the steps (times the 8 runs
for an ensemble), so set-up and tear-down cancel. The parts are groups of source files
(``PARTS``); the kinds group mnemonics (``KINDS``). The parts add up to the whole-program count
of ``instructions.py`` (the difference is printed as ``outside the harness``).

Usage: ``python benches/python/where_time_goes.py --binary HARNESS [--json where-time-goes-results.json]
[--modes portable,fast] [--steps 2000]`` (build the harness with line tables:
``CARGO_PROFILE_BENCH_DEBUG=line-tables-only cargo bench --bench instructions --no-run``).
"""

from __future__ import annotations

import argparse
import collections
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Tuple

from _output import write_json
from callgrind_profile import mnemonics, object_costs, source_lines
from instructions import BASE_STEPS, ENSEMBLE_RUNS, run_callgrind

# (workload, n, controller): the single run and the ensembles behind issue 12's targets.
CASES: List[Tuple[str, int, str]] = [
    ("run", 2, "adaptive"),
    ("ensemble", 2, "adaptive"),
    ("ensemble", 2, "fixed"),
    ("ensemble", 4, "adaptive"),
    ("ensemble", 6, "adaptive"),
    ("ensemble", 2, "noise"),
    ("ensemble", 2, "projection"),
    ("ensemble", 2, "switching"),
    ("ensemble", 2, "simplex"),
]

# The part of the engine a source file belongs to, first match wins.
PARTS: List[Tuple[str, Tuple[str, ...]]] = [
    ("integrator", ("rust/engine/integrate.rs",)),
    ("reference signal", ("rust/model/signal.rs",)),
    ("noise", ("rust/engine/noise.rs",)),
    ("metrics", ("rust/engine/metrics.rs",)),
    (
        "after-step rules",
        ("rust/engine/after_step.rs", "rust/sweep/lane_rules.rs", "rust/laws/constraint.rs"),
    ),
    (
        "vector field",
        (
            "rust/engine/dynamics.rs",
            "rust/laws/",
            "rust/engine/actuator.rs",
            "rust/engine/compiled.rs",
            "rust/linalg/",
        ),
    ),
    ("sizes and scratch", ("rust/engine/dims.rs", "rust/engine/layout.rs")),
    ("run loop (checks, recording)", ("rust/engine/simulate.rs", "rust/sweep/", "rust/engine/excitation.rs")),
]

# Kinds of instruction, first match wins (a "mem" suffix marks a memory operand).
KINDS: List[Tuple[str, str]] = [
    ("floating-point arithmetic", r"^v?(add|sub|mul|div|sqrt|min|max|f?n?m(add|sub)\d*)[ps]d\b"),
    ("compares, blends, masks", r"^v?(cmp\w*[ps]d|u?comisd|blendv?pd|andn?pd|x?orpd|movmskpd|testpd)\b"),
    ("loads and stores", r"^v?mov\w*.* mem$|^vbroadcast\w* mem$|^vmaskmov"),
    ("shuffles and register moves", r"^v?(mov|perm|unpck|shuf|broadcast|insert|extract)"),
]


def part_of(line: str) -> str:
    for part, prefixes in PARTS:
        if line.startswith(prefixes):
            return part
    return "other code" if line.startswith("rust/") else "outside our code (std, alloc)"


def kind_of(mnemonic: str) -> str:
    for kind, pattern in KINDS:
        if re.search(pattern, mnemonic):
            return kind
    return "integer, branches, other"


def profile_once(
    binary: Path, case: Tuple[str, int, str], steps: int, mode: str
) -> Tuple[int, Dict[int, int]]:
    """(whole-program instructions, cost per harness address) of `case` over `steps` steps."""
    workload, n, controller = case
    env = dict(os.environ, MMAC_ARITHMETIC=mode)
    with tempfile.TemporaryDirectory() as tmp:
        out_file = Path(tmp) / "callgrind.out"
        args = [workload, str(n), controller, str(steps)]
        total = run_callgrind(binary, args, env, out_file, dump_instr=True)
        return total, object_costs(str(out_file), binary.name)


def breakdown(binary: Path, case: Tuple[str, int, str], steps: int, mode: str) -> Dict[str, Any]:
    """Instructions per step of `case`: ``total``, ``parts`` and ``kinds`` (name → count, the
    largest first), from the difference over `steps` extra steps."""
    total_low, low = profile_once(binary, case, BASE_STEPS, mode)
    total_high, high = profile_once(binary, case, BASE_STEPS + steps, mode)
    per = steps * (ENSEMBLE_RUNS if case[0] == "ensemble" else 1)
    extra = {a: high.get(a, 0) - low.get(a, 0) for a in set(high) | set(low)}
    extra = {a: c for a, c in extra.items() if c != 0}
    lines = source_lines(str(binary), sorted(extra))
    kinds = mnemonics(str(binary), extra)
    by_part: Dict[str, float] = collections.defaultdict(float)
    by_kind: Dict[str, float] = collections.defaultdict(float)
    for address, count in extra.items():
        by_part[part_of(lines[address])] += count
        by_kind[kind_of(kinds.get(address, "?"))] += count
    total = (total_high - total_low) / per
    by_part["outside the harness"] = total * per - sum(by_part.values())
    return {
        "workload": case[0],
        "n": case[1],
        "controller": case[2],
        "mode": mode,
        "total": total,
        "parts": {k: v / per for k, v in sorted(by_part.items(), key=lambda item: -item[1])},
        "kinds": {k: v / per for k, v in sorted(by_kind.items(), key=lambda item: -item[1])},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--binary", required=True, help="the instructions harness, built with line tables")
    parser.add_argument("--steps", type=int, default=2000, help="extra steps the difference is taken over")
    parser.add_argument("--modes", default="portable", help="comma-separated arithmetic modes")
    parser.add_argument("--json", default=None, help="also write the profiles to this file")
    args = parser.parse_args()
    rows = []
    for mode in args.modes.split(","):
        for case in CASES:
            row = breakdown(Path(args.binary), case, args.steps, mode)
            rows.append(row)
            print(f"\n{mode} {case[0]} (n = {case[1]}) {case[2]}: {row['total']:.1f} instructions per step")
            for heading in ("parts", "kinds"):
                print(f"  by {heading[:-1]}:")
                for name, value in row[heading].items():
                    print(f"    {name:<34}{value:>9.1f}")
    write_json(args.json, rows, unit="instructions per run-step")


if __name__ == "__main__":
    main()
