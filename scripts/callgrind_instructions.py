#!/usr/bin/env python3
"""Instructions executed per machine instruction of one function, from a callgrind profile.

callgrind_annotate counts by source line, and in the shear-warp's inlined loops one line stands for code in several
places; this prints the function's disassembly with each instruction's count instead, so that a loop's body and the
bookkeeping around it can be told apart (how many instructions run once a voxel, once a run, once a row).

    valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file=cg.out PROGRAM ARGS...
    scripts/callgrind_instructions.py cg.out PROGRAM 'shadeScanline<' [--divide N] [--min COUNT]

The pattern picks every function whose (demangled) name contains it. --divide divides the counts (by the frames
rendered, say); --min hides instructions that ran fewer times. The last lines group the instructions by how often
they ran, in decades.
"""
import argparse
import collections
import re
import subprocess
import sys


def position(token, previous):
    """A callgrind position: absolute, relative (+n / -n) or the same as before (*)."""
    if token == "*":
        return previous
    if token[0] in "+-":
        return previous + int(token, 0)
    return int(token, 0)


def counts_for(profile, pattern):
    names = {}
    counts = collections.Counter()
    inside = False
    address = line = 0
    call_cost_next = False
    with open(profile) as f:
        for raw in f:
            raw = raw.rstrip("\n")
            if not raw:
                continue
            m = re.match(r"(c?fn)=\((\d+)\)(?: (.*))?", raw)
            if m:
                if m.group(3):
                    names[m.group(2)] = m.group(3)
                if m.group(1) == "fn":
                    inside = pattern in names.get(m.group(2), "")
                continue
            if raw.startswith("calls="):
                call_cost_next = True  # the next cost line is the call's inclusive cost, not this function's
                continue
            if raw[0] not in "0123456789+-*":
                continue
            tokens = raw.split()
            address = position(tokens[0], address)
            if len(tokens) > 1:
                line = position(tokens[1], line)
            if call_cost_next:
                call_cost_next = False
                continue
            if inside and len(tokens) > 2:
                counts[address] += int(tokens[2])
    return counts


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("profile")
    parser.add_argument("program")
    parser.add_argument("pattern")
    parser.add_argument("--divide", type=float, default=1.0)
    parser.add_argument("--min", type=float, default=0.0)
    args = parser.parse_args()
    if "positions: instr" not in open(args.profile).read(4096):
        sys.exit(f"{args.profile}: not recorded with --dump-instr=yes")
    counts = counts_for(args.profile, args.pattern)
    if not counts:
        sys.exit(f"{args.profile}: no instructions of a function matching '{args.pattern}'")
    lo, hi = min(counts), max(counts)
    disassembly = subprocess.run(["objdump", "-d", "-C", "--no-show-raw-insn", f"--start-address={lo:#x}",
                                  f"--stop-address={hi + 16:#x}", args.program],
                                 capture_output=True, text=True, check=True).stdout
    decades = collections.Counter()
    distinct = collections.Counter()
    for text in disassembly.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(.*)", text)
        if not m:
            continue
        n = counts.get(int(m.group(1), 16), 0) / args.divide
        if n > 0:
            decade = 10 ** len(str(int(n))) // 10 if n >= 1 else 0
            decades[decade] += n
            distinct[decade] += 1
        if n >= args.min and n > 0:
            print(f"{n:12.0f}  {m.group(1)}: {m.group(2)[:100]}")
    print(f"total {sum(decades.values()):.0f}")
    for decade in sorted(decades, reverse=True):
        times = f"{decade}-{decade * 10 - 1} times" if decade else "less than once"
        print(f"  run {times}: {distinct[decade]} instructions, {decades[decade]:.0f} executed")


if __name__ == "__main__":
    main()
