"""Which instructions a probe executes: callgrind's per-instruction counts by mnemonic.

Runs a probe of ``rust/flapmav-core/examples`` (built with line tables in its own
target directory, as ``profile.py`` does) under ``valgrind --tool=callgrind
--dump-instr=yes`` and sums the executed instructions of the probe's own code by
mnemonic, with the floating-point ones split by width (scalar, 2-wide xmm, 4-wide ymm)
and the vector moves into loads, stores and register copies. Counts, not times, so
the figures do not depend on the load on a shared VM. Needs valgrind and objdump.

    python benchmarks/instruction_mix.py mission_probe 1
    python benchmarks/instruction_mix.py batch_probe 1024 30 1 1 drifting

Developer tool, not part of the package or the test suite.
"""

from __future__ import annotations

import collections
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "target" / "profile"
MOVES = ("vmovapd", "vmovupd", "vmovsd", "vmovaps", "vmovups", "movsd", "movapd", "movupd")


def executed_counts(out_file: Path, probe: str) -> collections.Counter[int]:
    """Instruction address -> executions, for the probe's own object (callgrind format)."""
    counts: collections.Counter[int] = collections.Counter()
    objects: dict[str, str] = {}
    current: str | None = None
    addr = 0
    skip_next = False
    for line in out_file.read_text().splitlines():
        m = re.match(r"(c?)ob=\((\d+)\)(?: (.*))?", line)
        if m:
            if m.group(3):
                objects[m.group(2)] = m.group(3)
            if not m.group(1):
                current = objects.get(m.group(2))
            continue
        if line.startswith("calls="):
            skip_next = True  # the next cost line is a call's inclusive cost
            continue
        m = re.match(r"^(0x[0-9a-f]+|\+\d+|-\d+|\*)\s+\S+\s+(\d+)$", line)
        if not m:
            continue
        a = m.group(1)
        if a.startswith("0x"):
            addr = int(a, 16)
        elif a[0] in "+-":
            addr += int(a)
        if skip_next:
            skip_next = False
        elif current is not None and current.endswith("/" + probe):
            counts[addr] += int(m.group(2))
    return counts


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    probe, args = argv[0], argv[1:]
    env = {**os.environ, "CARGO_PROFILE_RELEASE_DEBUG": "line-tables-only", "CARGO_TARGET_DIR": str(TARGET)}
    subprocess.run(
        ["cargo", "build", "--release", "--example", probe, "-p", "flapmav-core"], check=True, env=env
    )
    binary = TARGET / "release" / "examples" / probe
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        subprocess.run(
            [
                "valgrind",
                "--tool=callgrind",
                "--dump-instr=yes",
                f"--callgrind-out-file={out}",
                str(binary),
                *args,
            ],
            check=True,
        )
        counts = executed_counts(out, probe)
    listing = subprocess.run(
        ["objdump", "-d", "--no-show-raw-insn", str(binary)], capture_output=True, text=True
    )
    decoded: dict[int, tuple[str, str]] = {}
    for line in listing.stdout.splitlines():
        m = re.match(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$", line)
        if m:
            decoded[int(m.group(1), 16)] = (m.group(2), m.group(3))
    by_op: collections.Counter[str] = collections.Counter()
    width: collections.Counter[str] = collections.Counter()
    moves: collections.Counter[str] = collections.Counter()
    for a, c in counts.items():
        if a not in decoded:
            continue
        op, operands = decoded[a]
        by_op[op] += c
        if op.endswith(("pd", "sd")) and not op.startswith(MOVES):
            width["ymm" if "ymm" in operands else "xmm" if op.endswith("pd") else "scalar"] += c
        if op in MOVES:
            parts = operands.split(",")
            kind = "reg-reg" if "(" not in operands else "store" if "(" in parts[-1] else "load"
            # Stack traffic (spills and stack arrays) is addressed off %rsp.
            moves[kind + (" (stack)" if "(%rsp" in operands else "")] += c
    total = sum(by_op.values())
    print(f"{probe} {' '.join(args)}: {total / 1e6:.1f} M instructions in the probe's code")
    for op, c in by_op.most_common(20):
        print(f"  {op:14s} {c / 1e6:9.1f} M {100 * c / total:5.1f} %")
    print(
        "floating-point arithmetic and shuffles by width: "
        + ", ".join(f"{k} {v / 1e6:.0f} M" for k, v in width.items())
    )
    print("vector and scalar moves: " + ", ".join(f"{k} {v / 1e6:.0f} M" for k, v in moves.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
