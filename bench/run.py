"""`make bench`: every benchmark, each in its own process so none warms another's caches."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: Scripts and their arguments; load.py runs twice: with the paper's scaling (s the same for
#: every kc, so solves are reused) and with af fixed (every request a new case).
BENCHES = [
    ("bench_models.py",),
    ("bench_robust.py",),
    ("bench_solver.py",),
    ("bench_jets.py",),
    ("bench_takes.py",),
    ("bench_hard_bands.py", "--mixed"),
    ("bench_gc.py",),
    ("bench_sim.py",),
    ("bench_destabilize.py",),
    ("bench_robust_tune.py",),
    ("load.py",),
    ("load.py", "--af", "6e6"),
    ("server_share.py",),
    ("service.py",),
    ("faults.py",),
    ("cli_sweep.py",),
    ("client.py",),
    ("faults_workers.py",),
    ("bench_identify.py",),
]


def main() -> int:
    """Run the benchmarks in order; return non-zero if one crashed (a MISS is only printed)."""
    rc = 0
    # The scripts import bench._timing: the repository root must be on their path (the
    # editable install maps the package bilatune, not bench/).
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(HERE.parent), path]))}
    for name, *args in BENCHES:
        script = HERE / name
        if not script.exists():
            continue
        print(f"== {' '.join([name, *args])}", flush=True)
        r = subprocess.run(
            [sys.executable, str(script), *args], cwd=HERE.parent, env=env, check=False
        )
        rc = rc or r.returncode
    return rc


if __name__ == "__main__":
    sys.exit(main())
