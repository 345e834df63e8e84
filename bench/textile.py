"""Textile population speed: glove.bcc populated with a preset, streamed to BCC; vertices/s and peak memory.

Run: ``.venv/bin/python bench/textile.py [--preset cotton1] [--spacing 0.01] [--curves N]
[--out /dev/null] [--jobs none,bcc] [--service [--scale 0.5]]``.
With ``--service`` it first measures the textile job through the service: a real
``yarnfit serve --concurrency 2`` (the API and one embedded worker of two pool
processes, SQLite and the embedded broker in a temporary home), from the POST of
the curves to the last byte of the downloaded BCC (wall time, and the CPU time of
all the service's processes), after a coarse warm-up job.
Prints the textile (yarn curves, total yarn length, fibers, vertices) and one
line per job: "none" = population alone (the chunks are made and dropped),
"bcc" = population streamed to a BCC file at ``--out``. Timings are wall time
on one core (numba kernels compiled and cached by a warm-up first), one run;
"plan" is the time to count every fiber (a straight-yarn plan per curve) and
is included in the total. Peak memory is the job's peak resident set size,
measured in a fresh subprocess per job; "base" is that size after imports,
curve loading and warm-up, before the job.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

JOB = r"""
import json, os, resource, sys, time
import numpy as np
from core import formats
from core.params_io import load_params
from core.textile import load_centre_curves, plan_textile
path, preset, spacing, limit, job, out = sys.argv[1:7]
spacing, limit = float(spacing), int(limit)
params, _ = load_params(preset)
t0 = time.perf_counter()
curves = load_centre_curves(path, spacing)
if limit > 0:
    curves = curves.select(np.arange(min(limit, len(curves))))
t_load = time.perf_counter() - t0
warm = plan_textile(curves.select(np.arange(1)), params.replace(hair_density=1.0), spacing=1.0)
formats.write_stream(os.devnull, warm.stream(1000), "bcc")
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
t0 = time.perf_counter()
plan = plan_textile(curves, params, spacing=spacing, seed=1)
t_plan = time.perf_counter() - t0
if job == "none":
    n = 0
    for block in plan.stream().chunks():
        n += len(block)
    nbytes = 0
else:
    nbytes = formats.write_stream(out, plan.stream(), job)
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"curves": len(plan.centre), "length": plan.centre.total_length, "fibers": len(plan),
                  "n": plan.n_points, "load": t_load, "plan": t_plan, "seconds": dt, "bytes": nbytes,
                  "peak_mb": peak, "base_mb": base}))
"""


def run(args: argparse.Namespace, job: str) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-c", JOB, args.curves_file, args.preset, str(args.spacing),
                           str(args.curves), job, args.out], capture_output=True, text=True, env=env,
                          check=True, cwd=ROOT)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _tree_cpu(root: int) -> float:
    """CPU seconds (user + system) of process ``root`` and all its descendants now alive."""
    stats = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                f = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            stats[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK"))
    tree, grew = {root}, True
    while grew:
        more = {pid for pid, (ppid, _) in stats.items() if ppid in tree} - tree
        tree |= more
        grew = bool(more)
    return sum(stats[p][1] for p in tree if p in stats)


def service(args: argparse.Namespace) -> dict:
    """POST the curves to a real ``yarnfit serve --concurrency 2`` (API + one embedded worker),
    follow the job and download the file: seconds from the POST to the last byte."""
    import shutil
    import signal
    import tempfile
    import time

    import httpx
    import numpy as np

    from core.formats import encode_curves
    from core.formats.bcc import parse_bcc

    home = Path(tempfile.mkdtemp(prefix="yarnfit-bench-"))
    env = dict(os.environ, YARNFIT_HOME=str(home), RATE_LIMIT_PER_MINUTE="0", NUMBA_NUM_THREADS="1")
    for k in ("DATABASE_URL", "REDIS_URL", "BROKER_URL", "BLOB_DIR"):
        env.pop(k, None)
    yarnfit = str(Path(sys.executable).with_name("yarnfit"))
    curves_path = Path(args.curves_file)
    if args.curves:
        bcc = parse_bcc(curves_path.read_bytes())
        subset = bcc.curves.select(np.arange(min(args.curves, len(bcc.curves))))
        curves_path = home / "curves.bcc"
        curves_path.write_bytes(encode_curves(subset, "bcc", curve_type=bcc.curve_type))
    with socket_port() as port:
        pass
    serve = subprocess.Popen([yarnfit, "serve", "--port", str(port), "--concurrency", "2"], env=env, cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(240):
            try:
                if httpx.get(url + "/health").json()["worker"]["ok"]:
                    break
            except (httpx.HTTPError, ValueError, KeyError):
                pass
            time.sleep(0.5)
        key = subprocess.run([yarnfit, "apikey", "create", "bench"], env=env, check=True, capture_output=True,
                             text=True).stdout.split()[-1]
        api = httpx.Client(base_url=url, headers={"X-API-Key": key}, timeout=600)

        def job(path: Path, spacing: float) -> tuple[dict, int]:
            with open(path, "rb") as fh:
                r = api.post("/textiles", files={"curves": (path.name, fh)},
                             data={"yarn": f"preset-{args.preset}", "spacing": str(spacing), "seed": "1",
                                   "scale": str(args.scale), "format": "bcc"})
            r.raise_for_status()
            jid = r.json()["id"]
            while (status := api.get(f"/textiles/{jid}").json())["state"] not in ("succeeded", "failed"):
                time.sleep(0.1)
            assert status["state"] == "succeeded", status["reason"]
            n = 0
            with api.stream("GET", f"/textiles/{jid}/geometry") as g:
                for part in g.iter_bytes(1 << 20):
                    n += len(part)
            api.delete(f"/textiles/{jid}")
            return status, n

        job(curves_path, 1.0)  # warm-up: the pool processes load the compiled kernels
        cpu0, t0 = _tree_cpu(serve.pid), time.perf_counter()
        status, nbytes = job(curves_path, args.spacing)
        dt, cpu = time.perf_counter() - t0, _tree_cpu(serve.pid) - cpu0
    finally:
        os.killpg(serve.pid, signal.SIGTERM)
        serve.wait(60)
        shutil.rmtree(home, ignore_errors=True)
    return {"n": status["vertices"], "units": status["units"], "seconds": dt, "cpu": cpu, "bytes": nbytes,
            "curves": status["curves"], "load": os.getloadavg()[0]}


class socket_port:
    """A free TCP port on 127.0.0.1 (``with socket_port() as port``)."""

    def __enter__(self) -> int:
        import socket

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        return self.sock.getsockname()[1]

    def __exit__(self, *_exc) -> None:
        self.sock.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curves-file", default=str(ROOT / "tests" / "data" / "glove.bcc"))
    ap.add_argument("--preset", default="cotton1")
    ap.add_argument("--spacing", type=float, default=0.01, help="fiber vertex spacing, cm (default 0.01)")
    ap.add_argument("--curves", type=int, default=0, help="populate only the first N curves (0 = all)")
    ap.add_argument("--out", default=os.devnull, help="where the BCC goes (default: /dev/null)")
    ap.add_argument("--jobs", default="none,bcc", help="'none' = population alone; or curve formats")
    ap.add_argument("--service", action="store_true",
                    help="also through the service: POST to the last byte, yarnfit serve --concurrency 2")
    ap.add_argument("--scale", type=float, default=0.5, help="yarn cross-section scale for --service")
    args = ap.parse_args()
    if args.service:
        r = service(args)
        print(f"service   {r['curves']} curves, {r['n']} vertices in {r['units']} units, {r['bytes']} bytes: "
              f"{r['seconds']:.2f} s wall, {r['cpu']:.1f} s CPU, {r['n'] / r['seconds'] / 1e6:.2f} Mvert/s "
              f"(load {r['load']:.1f})")
    first = True
    for job in filter(None, args.jobs.split(",")):
        r = run(args, job)
        if first:
            print(f"{Path(args.curves_file).name}: {r['curves']} yarn curves, {r['length']:.1f} cm of yarn, "
                  f"{args.preset} at spacing {args.spacing:g}: {r['fibers']} fibers, {r['n']} vertices "
                  f"(curves loaded in {r['load']:.2f} s)")
            print(f"{'job':<10} {'plan s':>8} {'total s':>8} {'Mvert/s':>8} {'MB/s':>7} {'peak MB':>8} "
                  f"{'(base)':>7}")
            first = False
        name = "populate" if job == "none" else f"pop+{job}"
        print(f"{name:<10} {r['plan']:>8.2f} {r['seconds']:>8.2f} {r['n'] / r['seconds'] / 1e6:>8.2f} "
              f"{r['bytes'] / r['seconds'] / 1e6:>7.1f} {r['peak_mb']:>8.0f} {r['base_mb']:>7.0f}")


if __name__ == "__main__":
    main()
