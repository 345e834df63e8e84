"""Command-line start-up: how long ``yarnfit`` takes to answer.

Run: ``.venv/bin/python bench/cli.py [--runs 5]`` (from the repository root).
Each command runs ``--runs`` times in a fresh process of the installed
``yarnfit`` (this interpreter's, with this tree first on ``PYTHONPATH``)
after one warm-up run, which fills the numba cache and the bytecode cache
if they are empty. Prints, per command, the median and best wall time and
the median CPU time (user + system of the child), and the load average
before and after, since on a shared machine wall time follows the load.

``yarnfit fit ... (first progress)`` is the time from start to the fit's
first progress line on stderr (the process is then stopped): its start-up
and the reading of a 1 cm sample.

``PYTHONDONTWRITEBYTECODE`` is dropped from the children's environment: an
installed package has its bytecode cached, and compiling every module from
source on each start would time something users do not run.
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
SAMPLE = ROOT / "tests" / "data" / "cotton1_seed1.txt.gz"


def _yarnfit() -> list[str]:
    """The installed ``yarnfit`` command next to this interpreter, else the same entry point via ``-c``."""
    script = Path(sys.executable).parent / "yarnfit"
    if script.is_file():
        return [sys.executable, str(script)]
    return [sys.executable, "-c", "import sys; from core.cli import main; sys.exit(main())"]


def _commands(tmp: Path) -> dict[str, list[str]]:
    return {
        "yarnfit --help": ["--help"],
        "yarnfit generate --help": ["generate", "--help"],
        "yarnfit generate cotton1 --length 1": ["generate", "cotton1", "--length", "1", "-o",
                                                str(tmp / "x.bcc")],
    }


def _cpu_children() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds of one run of ``yarnfit args``."""
    cpu0, t0 = _cpu_children(), time.perf_counter()
    subprocess.run(_yarnfit() + args, env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0, _cpu_children() - cpu0


def _fit_first_progress(tmp: Path, env: dict[str, str]) -> tuple[float, float]:
    """Wall and CPU seconds from the start of ``yarnfit fit`` to its first byte on stderr."""
    args = ["fit", str(SAMPLE), "-o", str(tmp / "fitted.json")]
    cpu0, t0 = _cpu_children(), time.perf_counter()
    proc = subprocess.Popen(_yarnfit() + args, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    first = proc.stderr.read(1)
    wall = time.perf_counter() - t0
    proc.kill()
    proc.wait()
    proc.stderr.close()
    if not first:
        raise RuntimeError("yarnfit fit wrote nothing on stderr")
    return wall, _cpu_children() - cpu0


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    opts = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))
    print(f"load average {_load()}, {os.cpu_count()} cores, {opts.runs} runs after a warm-up")
    print(f"{'command':<40} {'wall median':>11} {'wall best':>9} {'cpu median':>10}")
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        timed = {label: (lambda a=args: _run(a, env)) for label, args in _commands(tmp).items()}
        timed["yarnfit fit ... (first progress)"] = lambda: _fit_first_progress(tmp, env)
        for label, once in timed.items():
            once()
            runs = [once() for _ in range(opts.runs)]
            walls, cpus = [w for w, _ in runs], [c for _, c in runs]
            print(f"{label:<40} {statistics.median(walls):>10.2f}s {min(walls):>8.2f}s "
                  f"{statistics.median(cpus):>9.2f}s", flush=True)
    print(f"load average {_load()}")


if __name__ == "__main__":
    main()
