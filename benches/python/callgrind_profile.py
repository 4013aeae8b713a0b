"""Where one function's instructions go, from a callgrind profile: per mnemonic, and per source
line of our code (the first inline frame under ``rust/`` outside the lane types and the
arithmetic policy, so that ``a + b`` inside ``Lanes`` counts for the vector-field line that
wrote it).

Used to profile the ensemble kernel before changing it (issue 12): run the ``instructions``
harness under callgrind with ``--dump-instr=yes``, then point this at the output, the binary
and a part of the function's name. Costs are divided by ``--per`` (say steps × lanes, for
instructions per run-step).

Usage::

    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=cg.out \\
        target/release/deps/instructions-HASH ensemble 2 adaptive 20000
    python benches/python/callgrind_profile.py cg.out target/release/deps/instructions-HASH \\
        run_avx2 --per 160000 [--lines REGEX]

Needs ``objdump`` and ``addr2line`` (binutils); the binary should carry line tables
(``CARGO_PROFILE_BENCH_DEBUG=line-tables-only``).
"""

from __future__ import annotations

import argparse
import collections
import re
import subprocess
from typing import Counter, Dict, Iterator, List, NamedTuple, Optional

# Frames that say how, not where: skipped when attributing an instruction to a source line.
HOW_FRAMES = ("lane.rs", "lane_avx2.rs", "arithmetic.rs", "/rustc/")


# Library functions that call back into the program (its start, a thread's start): their
# inclusive cost is the program's own work, already counted where it runs.
RUNTIME_ENTRIES = ("__libc_start", "(below main)", "start_thread", "clone")


class Cost(NamedTuple):
    """One cost line of a callgrind file: `instructions` executed at `address` of `function` in
    `obj`; for the inclusive cost of a call, the callee's object and function too."""

    obj: str
    function: str
    address: int
    instructions: int
    callee_obj: Optional[str]
    callee_function: Optional[str]


def costs_of(profile: str) -> Iterator[Cost]:
    """The cost lines of a ``--dump-instr=yes`` callgrind file, with its compressed names,
    relative addresses and call lines resolved (a call's callee object is the caller's unless
    a ``cob=`` line names another)."""
    objects: Dict[str, str] = {}
    functions: Dict[str, str] = {}
    obj = function = ""
    callee_obj: Optional[str] = None
    callee_function = ""
    address, after_call = 0, False
    with open(profile, encoding="utf-8", errors="replace") as lines:
        for line in lines:
            line = line.rstrip("\n")
            named = re.match(r"^(c?)(ob|fn)=\((\d+)\)(?: (.*))?$", line)
            if named:
                is_callee, kind, key, name = named.groups()
                table = objects if kind == "ob" else functions
                if name:
                    table[key] = name
                if kind == "ob" and is_callee:
                    callee_obj = table[key]
                elif kind == "ob":
                    obj = table[key]
                elif is_callee:
                    callee_function = table[key]
                else:
                    function, callee_obj = table[key], None
                continue
            if line.startswith("calls="):
                after_call = True  # the next cost line is the call's inclusive cost
                continue
            cost = re.match(r"^(0x[0-9a-f]+|[+-]\d+|\*)\s+\S+\s+(\d+)", line)
            if cost is None:
                continue
            where, count = cost.groups()
            if where.startswith("0x"):
                address = int(where, 16)
            elif where[0] in "+-":
                address += int(where)
            if after_call:
                yield Cost(obj, function, address, int(count), callee_obj or obj, callee_function)
                after_call, callee_obj = False, None
            else:
                yield Cost(obj, function, address, int(count), None, None)


def function_costs(profile: str, name_part: str) -> Dict[int, int]:
    """Self cost (instructions executed) per instruction address of the functions whose name
    contains `name_part`."""
    costs: Counter[int] = collections.Counter()
    for cost in costs_of(profile):
        if cost.callee_obj is None and name_part in cost.function:
            costs[cost.address] += cost.instructions
    return dict(costs)


def object_costs(profile: str, object_part: str) -> Dict[int, int]:
    """Cost per instruction address of every function in the object (executable or library)
    whose path contains `object_part`: the self cost of each instruction, plus, at a call
    site, the inclusive cost of a call into another object (libm's ``log``, libc's
    ``memcpy``), so that a library's work counts for the line of ours that asked for it. Calls
    within the object are left to the callee's own self costs, and so are the runtime's entry
    points (``RUNTIME_ENTRIES``), which call back into the object."""
    costs: Counter[int] = collections.Counter()
    for cost in costs_of(profile):
        if object_part not in cost.obj:
            continue
        if cost.callee_obj is not None:
            foreign = object_part not in cost.callee_obj
            if not foreign or (cost.callee_function or "").startswith(RUNTIME_ENTRIES):
                continue
        costs[cost.address] += cost.instructions
    return dict(costs)


def mnemonics(binary: str, costs: Dict[int, int]) -> Dict[int, str]:
    """The mnemonic of each address in `costs` (``mem`` appended for memory operands)."""
    low, high = min(costs), max(costs) + 16
    span = [f"--start-address={low:#x}", f"--stop-address={high:#x}"]
    listing = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", *span, binary],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    found: Dict[int, str] = {}
    for line in listing.splitlines():
        parsed = re.match(r"^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if parsed and int(parsed.group(1), 16) in costs:
            operands = parsed.group(3)
            found[int(parsed.group(1), 16)] = parsed.group(2) + (" mem" if "(" in operands else "")
    return found


def source_lines(binary: str, addresses: List[int]) -> Dict[int, str]:
    """The first inline frame of each address that is our code and not a lane or arithmetic
    helper (``rust/...rs:LINE``)."""
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-e", binary, *(hex(a) for a in addresses)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    blocks = re.split(r"^0x[0-9a-f]+\n", out, flags=re.MULTILINE)[1:]
    found: Dict[int, str] = {}
    for address, block in zip(addresses, blocks):
        frames = [frame.split(" ")[0] for frame in block.splitlines() if frame]
        ours = [f for f in frames if "/rust/" in f and not any(how in f for how in HOW_FRAMES)]
        pick = ours[0] if ours else (frames[0] if frames else "?")
        found[address] = pick[pick.find("rust/") :] if "rust/" in pick else pick
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("profile", help="callgrind output written with --dump-instr=yes")
    parser.add_argument("binary", help="the profiled executable")
    parser.add_argument("function", help="a part of the function's (demangled) name")
    parser.add_argument("--per", type=float, default=1.0, help="divide every count by this")
    parser.add_argument("--top", type=int, default=30, help="rows per table")
    parser.add_argument(
        "--lines", default=None, help="attribute the mnemonics matching this regex to source lines"
    )
    args = parser.parse_args()
    costs = function_costs(args.profile, args.function)
    if not costs:
        raise SystemExit(f"no function matching {args.function!r} has costs in {args.profile}")
    kinds = mnemonics(args.binary, costs)
    by_kind: Counter[str] = collections.Counter()
    for address, count in costs.items():
        by_kind[kinds.get(address, "?")] += count
    total = sum(costs.values()) / args.per
    print(f"{total:.1f} instructions per unit in functions matching {args.function!r}")
    for kind, count in by_kind.most_common(args.top):
        print(f"{count / args.per:9.1f}  {kind}")
    if args.lines:
        wanted = re.compile(args.lines)
        chosen = sorted(a for a in costs if wanted.search(kinds.get(a, "")))
        where = source_lines(args.binary, chosen)
        by_line: Counter[str] = collections.Counter()
        for address in chosen:
            by_line[where[address]] += costs[address]
        print(f"\ninstructions matching {args.lines!r}, by source line")
        for line, count in by_line.most_common(args.top):
            print(f"{count / args.per:9.1f}  {line}")


if __name__ == "__main__":
    main()
