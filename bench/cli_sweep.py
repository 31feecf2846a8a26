"""Benchmark: ``bilatune sweep`` of 10,000 stiffnesses, wall time and peak memory.

Runs, as a user would,

    bilatune sweep --kc 0.01:50:10000 --log --af 6e6 --out /tmp/bilatune-bench.csv --workers 2

in a subprocess and prints its wall time, throughput and peak memory: the largest single
process (``getrusage(RUSAGE_CHILDREN).ru_maxrss``, exact) and the whole process tree (the
CLI and its workers, the sum of their RSS sampled every 50 ms with psutil).

usage: python bench/cli_sweep.py [--count N] [--workers N] [--out FILE]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import os
import resource
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil

SAMPLE_S = 0.05  # s between two samples of the process tree's memory


def _tree_rss(proc: psutil.Process) -> int:
    """Resident memory of a process and all its descendants (bytes)."""
    total = 0
    for p in [proc, *proc.children(recursive=True)]:
        with contextlib.suppress(psutil.Error):  # a worker may exit between the two calls
            total += p.memory_info().rss
    return total


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=10_000, help="stiffnesses (default 10000)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--out", default="/tmp/bilatune-bench.csv", help="sweep output file")
    args = ap.parse_args()

    exe = shutil.which("bilatune", path=str(Path(sys.executable).parent)) or "bilatune"
    cmd = [
        exe,
        "sweep",
        "--kc",
        f"0.01:50:{args.count}",
        "--log",
        "--af",
        "6e6",
        "--out",
        args.out,
        "--workers",
        str(args.workers),
    ]
    print("$ " + " ".join(["bilatune", *cmd[1:]]), flush=True)
    peak = 0
    start = time.perf_counter()
    child = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    ps = psutil.Process(child.pid)
    done = threading.Event()

    def sample() -> None:
        nonlocal peak
        while not done.is_set():
            try:
                peak = max(peak, _tree_rss(ps))
            except psutil.Error:
                return
            time.sleep(SAMPLE_S)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    _, stderr = child.communicate()
    wall = time.perf_counter() - start
    done.set()
    sampler.join()
    if child.returncode != 0:
        print(stderr, file=sys.stderr)
        print(f"bilatune sweep failed with exit code {child.returncode}", file=sys.stderr)
        return 1
    maxrss_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # KiB on Linux
    with open(args.out, newline="") as f:
        rows = list(csv.DictReader(f))
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    print(stderr.strip())
    print(f"machine           {os.cpu_count()} CPUs, Python {sys.version.split()[0]}")
    print(f"stiffnesses       {args.count} (log-spaced 0.01-50 N/m), {args.workers} workers")
    print(
        f"results           {len(rows)} rows: " + ", ".join(f"{n} {s}" for s, n in statuses.items())
    )
    print(f"wall time         {wall:.1f} s ({args.count / wall:.0f} tunings/s)")
    print(f"peak RSS, largest process   {maxrss_kib / 1024:.0f} MiB")
    print(f"peak RSS, process tree      {peak / 2**20:.0f} MiB (sampled each {SAMPLE_S:g} s)")
    return 0 if len(rows) == args.count else 1


if __name__ == "__main__":
    raise SystemExit(main())
