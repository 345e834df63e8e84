"""Command-line start-up: how long ``yarnfit`` takes to answer.

Run: ``.venv/bin/python bench/cli.py [--runs 5]`` (from the repository root).
Each command runs ``--runs`` times in a fresh process after one warm-up run
(which fills the numba cache if it is empty); prints, per command, the median
and best wall time and the median CPU time (user + system of the child), and
the load average, since on a shared machine wall time follows the load.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The entry point as installed (``yarnfit = "core.cli:main"``), run by this interpreter.
YARNFIT = [sys.executable, "-c", "import sys; from core.cli import main; sys.exit(main())"]


def _commands(out: str) -> dict[str, list[str]]:
    return {
        "yarnfit --help": ["--help"],
        "yarnfit generate cotton1 --length 1": ["generate", "cotton1", "--length", "1", "-o", out],
    }


def _run(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``yarnfit args``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(YARNFIT + args, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    opts = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT),
                                                                    os.environ.get("PYTHONPATH")])))
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} cores")
    print(f"{'command':<38} {'wall median':>11} {'wall best':>9} {'cpu median':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for label, args in _commands(str(Path(tmp) / "out.txt")).items():
            _run(args, env)
            runs = [_run(args, env) for _ in range(opts.runs)]
            walls, cpus = [w for w, _ in runs], [c for _, c in runs]
            print(f"{label:<38} {statistics.median(walls):>10.2f}s {min(walls):>8.2f}s "
                  f"{statistics.median(cpus):>9.2f}s", flush=True)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
