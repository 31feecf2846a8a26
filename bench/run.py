"""`make bench`: every benchmark, each in its own process so none warms another's caches."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHES = ["bench_models.py", "bench_solver.py", "load.py", "cli_sweep.py"]


def main() -> int:
    """Run the benchmarks in order; return non-zero if one crashed (a MISS is only printed)."""
    rc = 0
    for name in BENCHES:
        path = HERE / name
        if not path.exists():
            continue
        print(f"== {name}", flush=True)
        r = subprocess.run([sys.executable, str(path)], cwd=HERE.parent, check=False)
        rc = rc or r.returncode
    return rc


if __name__ == "__main__":
    sys.exit(main())
