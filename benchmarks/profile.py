"""Where a batch wingbeat's time goes: a sampled profile of the lockstep loop.

Builds ``rust/flapmav-core/examples/batch_probe.rs`` with line tables (its own
target directory, so the normal build is untouched), runs it under
``perf record -e cpu-clock`` pinned to one core, and attributes every sample to
the function called directly from the lockstep loop (``advance_group_lanes``),
resolving the inlined frames with ``addr2line -i``; library calls (libm) are
listed by symbol. Needs Linux ``perf``, ``addr2line`` and ``readelf``; a VM
without hardware counters is fine (``cpu-clock`` is a software event).

    python benchmarks/profile.py [vehicles] [beats] [reps] [--detail FUNCTION] [--inputs sine|drifting]

(``--detail split_step`` splits that function's share by the functions it calls;
``--inputs drifting`` flies ``flapmav bench``'s unequal-rate workload.)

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
PROBE = TARGET / "release" / "examples" / "batch_probe"
LOOP = "advance_group_lanes"


def build() -> None:
    env = dict(os.environ, CARGO_PROFILE_RELEASE_DEBUG="line-tables-only", CARGO_TARGET_DIR=str(TARGET))
    cmd = ["cargo", "build", "--release", "-q", "-p", "flapmav-core", "--example", "batch_probe"]
    subprocess.run(cmd, cwd=ROOT, env=env, check=True)


def record(data: Path, args: list[str]) -> str:
    cmd = ["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-o", str(data)]
    out = subprocess.run(
        [*cmd, "taskset", "-c", "0", str(PROBE), *args], capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def text_bias() -> int:
    """p_vaddr − p_offset of the executable LOAD segment."""
    headers = subprocess.run(["readelf", "-lW", str(PROBE)], capture_output=True, text=True, check=True)
    for line in headers.stdout.splitlines():
        f = line.split()
        if f[:1] == ["LOAD"] and "E" in f[6:-1]:
            return int(f[2], 16) - int(f[1], 16)
    raise RuntimeError("no executable LOAD segment")


def samples(data: Path) -> tuple[collections.Counter[int], collections.Counter[str]]:
    """Sample counts per probe address (file-relative) and per foreign symbol."""
    out = subprocess.run(
        ["perf", "script", "-i", str(data), "--show-mmap-events", "-F", "ip,sym,dso"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    mmap = re.compile(r"\[0x([0-9a-f]+)\(0x[0-9a-f]+\) @ 0x([0-9a-f]+) .*\]: r-xp (\S+)")
    base, bias = None, text_bias()
    own: collections.Counter[int] = collections.Counter()
    other: collections.Counter[str] = collections.Counter()
    for line in out.splitlines():
        m = mmap.search(line)
        if m and Path(m.group(3)).resolve() == PROBE.resolve():
            base = int(m.group(1), 16) - int(m.group(2), 16)
            continue
        f = line.split()
        if len(f) < 2 or line.startswith("PERF_RECORD"):
            continue
        if str(PROBE) in line and base is not None:
            own[int(f[0], 16) - base + bias] += 1
        else:
            other[f[1]] += 1
    return own, other


def short(fn: str) -> str:
    """`flapmav_core::sim::split_step<…>` → `sim::split_step`."""
    while True:
        stripped = re.sub(r"<[^<>]*>", "", fn)
        if stripped == fn:
            return fn.removeprefix("flapmav_core::")
        fn = stripped


def attribute(own: collections.Counter[int], detail: str | None) -> collections.Counter[str]:
    addrs = sorted(own)
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-f", "-C", "-e", str(PROBE), *map(hex, addrs)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.splitlines()
    frames: dict[int, list[str]] = {}
    i, cur = 0, 0
    while i < len(out):
        if out[i].startswith("0x"):
            cur = int(out[i], 16)
            frames[cur] = []
            i += 1
        else:
            frames[cur].append(out[i])
            i += 2
    by: collections.Counter[str] = collections.Counter()
    for a, c in own.items():
        chain = frames.get(a, [])  # innermost first
        key = "other (outside the lockstep loop)"
        for j, fn in enumerate(chain):
            if LOOP in fn:
                key = short(chain[j - 1]) if j > 0 else "lockstep loop control"
                if detail and key.endswith(detail) and j > 1:
                    key += " > " + short(chain[j - 2])
                break
        by[key] += c
    return by


def main() -> None:
    argv = sys.argv[1:]
    detail = None
    if "--detail" in argv:
        k = argv.index("--detail")
        detail = argv[k + 1]
        del argv[k : k + 2]
    inputs = "sine"
    if "--inputs" in argv:
        k = argv.index("--inputs")
        inputs = argv[k + 1]
        del argv[k : k + 2]
    vehicles, beats, reps = (argv + ["1024", "120", "5"][len(argv) :])[:3]
    build()
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "perf.data"
        print(record(data, [vehicles, beats, "1", reps, inputs]))
        own, other = samples(data)
    by = attribute(own, detail)
    total = sum(own.values()) + sum(other.values())
    print(f"{total} samples (cpu-clock, 4 kHz, core 0)")
    rows = [(c, name) for name, c in by.items()] + [(c, f"[lib] {name}") for name, c in other.items()]
    for c, name in sorted(rows, reverse=True):
        if c / total >= 0.003:
            print(f"{100 * c / total:6.1f} %  {name}")


if __name__ == "__main__":
    main()
