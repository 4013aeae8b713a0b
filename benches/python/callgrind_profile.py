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
from typing import Counter, Dict, List

# Frames that say how, not where: skipped when attributing an instruction to a source line.
HOW_FRAMES = ("lane.rs", "lane_avx2.rs", "arithmetic.rs", "/rustc/")


def function_costs(profile: str, name_part: str) -> Dict[int, int]:
    """Self cost (instructions executed) per instruction address of the functions whose name
    contains `name_part`, from a ``--dump-instr=yes`` callgrind file (compressed names,
    relative addresses and call lines handled)."""
    names: Dict[str, str] = {}
    costs: Counter[int] = collections.Counter()
    inside, address, after_call = False, 0, False
    with open(profile, encoding="utf-8", errors="replace") as lines:
        for line in lines:
            line = line.rstrip("\n")
            named = re.match(r"^(c?)fn=\((\d+)\)(?: (.*))?$", line)
            if named:
                is_callee, key, name = named.groups()
                if name:
                    names[key] = name
                if not is_callee:
                    inside = name_part in names.get(key, "")
                continue
            if line.startswith("calls="):
                after_call = True  # the next cost line is the call's inclusive cost
                continue
            if not inside or line.startswith(("cob=", "cfi=", "cfl=", "fl=", "fi=", "fe=", "ob=")):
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
                after_call = False
                continue
            costs[address] += int(count)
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
