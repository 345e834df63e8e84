"""Load figures of the service on loopback, printed as a small table.

1. ``GET /yarns/{id}/params`` at a fixed request rate, latency p50/p90/p99/max. With
   ``wrk`` installed (Debian: ``apt-get install wrk``) the load comes from wrk: 20
   connections, each pausing ``20/rate`` s between requests (a wrk Lua ``delay``), so the
   client costs little CPU; otherwise from an asyncio httpx client in open loop (requests
   leave on schedule whether or not earlier ones have answered).
2. ``GET /yarns/{id}/geometry`` of a long straight yarn in BCC: MB/s through the socket,
   and the API process's peak resident memory while it streams.

The script starts its own API server (uvicorn, one process) on a fresh SQLite database
under a temporary YARNFIT_HOME, or on ``--database-url`` (migrated first)::

    .venv/bin/python bench/load.py [--rate 200] [--seconds 10] [--length 1000]

``--mixed`` runs the whole service instead (``yarnfit serve``: API, fit worker, render
worker, default limits) and loads it with everything at once for ``--seconds``: anonymous
preview renders, 10 cm geometry streams, reads of a yarn's parameters, one API key
hammering ``GET /yarns`` as fast as it can (the others have keys of their own, the renders
and geometry none), and fits of a real 1 cm sample posted one
after another. It prints each fit's wait in the queue (post to running) and its time to
finish, against the same fit on the idle service first, and what every other client got.
Before the load it posts a gzip bomb (2 MB that unpack to 2 GB) and prints how long the
refusal took and the API process's peak resident memory before and after::

    .venv/bin/python bench/load.py --mixed [--seconds 60]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(home: Path, database_url: str | None, port: int) -> subprocess.Popen:
    env = dict(os.environ, YARNFIT_HOME=str(home), RATE_LIMIT_PER_MINUTE="0")
    if database_url:
        env["DATABASE_URL"] = database_url
    subprocess.run([sys.executable, "-c", "from store.migrate import upgrade; upgrade()"], env=env,
                   check=True, cwd=ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "api.main:app", "--host", "127.0.0.1",
                             "--port", str(port), "--log-level", "warning", "--no-access-log"],
                            env=env, cwd=ROOT)
    for _ in range(200):
        try:
            if httpx.get(f"http://127.0.0.1:{port}/yarns?limit=1", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise SystemExit("the API server did not come up")


async def open_loop(url: str, rate: float, seconds: float) -> tuple[np.ndarray, int]:
    """Latencies (s) of requests sent at ``rate`` per second for ``seconds``; and the failures."""
    latencies: list[float] = []
    failures = 0
    limits = httpx.Limits(max_connections=256, max_keepalive_connections=256)
    async with httpx.AsyncClient(limits=limits, timeout=10) as client:
        await client.get(url)  # warm up the connection and the route

        async def one() -> None:
            nonlocal failures
            t0 = time.perf_counter()
            try:
                r = await client.get(url)
                ok = r.status_code == 200
            except httpx.HTTPError:
                ok = False
            if ok:
                latencies.append(time.perf_counter() - t0)
            else:
                failures += 1

        tasks = []
        start = time.perf_counter()
        n = int(rate * seconds)
        for i in range(n):
            delay = start + i / rate - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            tasks.append(asyncio.create_task(one()))
        await asyncio.gather(*tasks)
    return np.array(latencies), failures


WRK_CONNECTIONS = 20


def _wrk(url: str, delay_ms: float, seconds: float) -> str:
    with tempfile.NamedTemporaryFile("w", suffix=".lua", delete=False) as lua:
        lua.write(f"function delay() return {delay_ms:.3f} end\n")
    try:
        return subprocess.run(["wrk", "-t2", f"-c{WRK_CONNECTIONS}", f"-d{seconds:g}s", "--latency",
                               "-s", lua.name, url], capture_output=True, text=True, check=True).stdout
    finally:
        os.unlink(lua.name)


_UNIT = {"us": 1e-3, "ms": 1.0, "s": 1e3}


def wrk_load(url: str, rate: float, seconds: float) -> tuple[dict[str, float], float, int]:
    """Latency percentiles (ms) from wrk at about ``rate`` requests/s; the rate reached; errors.

    Each connection waits ``delay`` between its requests; a 3 s calibration run measures the
    mean latency so that delay + latency spreads ``rate`` over the connections.
    """
    period = 1000.0 * WRK_CONNECTIONS / rate
    avg = re.search(r"Latency\s+([\d.]+)(us|ms|s)", _wrk(url, period, 3))
    delay = max(0.0, period - float(avg.group(1)) * _UNIT[avg.group(2)])
    out = _wrk(url, delay, seconds)
    pct = {m[0]: float(m[1]) * _UNIT[m[2]]
           for m in re.findall(r"^\s+(50|75|90|99)%\s+([\d.]+)(us|ms|s)\s*$", out, re.M)}
    reached = float(re.search(r"Requests/sec:\s+([\d.]+)", out).group(1))
    errors = sum(int(n) for n in re.findall(r"(?:connect|read|write|timeout) (\d+)", out))
    non2xx = re.search(r"Non-2xx or 3xx responses: (\d+)", out)
    return pct, reached, errors + (int(non2xx.group(1)) if non2xx else 0)


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def stream_rate(url: str) -> tuple[int, float, str | None]:
    t0 = time.perf_counter()
    n = 0
    with httpx.stream("GET", url, timeout=600) as r:
        r.raise_for_status()
        announced = r.headers.get("content-length")
        for chunk in r.iter_raw(1 << 20):
            n += len(chunk)
    return n, time.perf_counter() - t0, announced


FIT_SAMPLE = ROOT / "tests" / "data" / "cotton1_seed1.txt.gz"


def start_service(home: Path, port: int) -> subprocess.Popen:
    """``yarnfit serve`` on a fresh home with the default limits; returns once it answers."""
    env = {k: v for k, v in os.environ.items() if k not in ("DATABASE_URL", "REDIS_URL", "BROKER_URL")}
    env.update(YARNFIT_HOME=str(home), PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([str(Path(sys.executable).with_name("yarnfit")), "serve", "--port", str(port)],
                            env=env, cwd=ROOT, stdout=subprocess.DEVNULL, start_new_session=True)
    for _ in range(600):
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).json()["worker"]["ok"]:
                return proc
        except (httpx.HTTPError, ValueError, KeyError):
            pass
        time.sleep(0.2)
    proc.kill()
    raise SystemExit("yarnfit serve did not come up")


def new_key(home: Path) -> str:
    env = dict(os.environ, YARNFIT_HOME=str(home))
    out = subprocess.run([str(Path(sys.executable).with_name("yarnfit")), "apikey", "create", "load"],
                         env=env, capture_output=True, text=True, check=True)
    return out.stdout.split()[-1]


def one_fit(http: httpx.Client, note: str) -> tuple[float, float, str]:
    """Post the sample (``note`` makes it a new job) and follow it: (queue wait s, total s, state)."""
    t0 = time.perf_counter()
    job = http.post("/fits", files=[("fibers", (FIT_SAMPLE.name, FIT_SAMPLE.read_bytes()))],
                    data={"plies": "3", "notes": note}).json()
    started = None
    while True:
        state = http.get(f"/fits/{job['id']}").json()["state"]
        now = time.perf_counter() - t0
        if state != "queued" and started is None:
            started = now
        if state in ("succeeded", "failed"):
            return started, now, state
        time.sleep(0.1)


def gzip_bomb(unpacked_mb: int) -> bytes:
    """``unpacked_mb`` gzip members of one megabyte of newlines each (a valid gzip file)."""
    import gzip

    return gzip.compress(b"\n" * (1 << 20), 9) * unpacked_mb


def api_pid(serve_pid: int) -> int:
    """The uvicorn child of ``yarnfit serve``."""
    for child in Path(f"/proc/{serve_pid}/task/{serve_pid}/children").read_text().split():
        if b"uvicorn" in Path(f"/proc/{child}/cmdline").read_bytes():
            return int(child)
    raise SystemExit("no API process under yarnfit serve")


def bomb(http: httpx.Client, pid: int) -> str:
    data = gzip_bomb(2048)
    before = peak_rss_mb(pid)
    t0 = time.perf_counter()
    r = http.post("/fits", files=[("fibers", ("bomb.txt.gz", data))])
    took = time.perf_counter() - t0
    return (f"gzip bomb {len(data) / 1e6:.1f} MB -> 2048 MiB: {r.status_code} in {took:.2f} s; API peak RSS "
            f"{before:.0f} MB before, {peak_rss_mb(pid):.0f} MB after ({r.json()['error']['message']})")


class Tally:
    """Status codes and latencies of one kind of client."""

    def __init__(self):
        self.codes: dict[int, int] = {}
        self.latency: list[float] = []

    def add(self, code: int, seconds: float) -> None:
        self.codes[code] = self.codes.get(code, 0) + 1
        self.latency.append(seconds)

    def line(self, name: str) -> str:
        lat = np.array(self.latency or [np.nan]) * 1e3
        codes = ", ".join(f"{c}: {n}" for c, n in sorted(self.codes.items()))
        return (f"{name:<28} {sum(self.codes.values()):>6}  p50 {np.percentile(lat, 50):8.1f} ms  "
                f"p99 {np.percentile(lat, 99):8.1f} ms  ({codes})")


def mixed(seconds: float) -> None:
    import threading

    with tempfile.TemporaryDirectory() as home:
        port = free_port()
        server = start_service(Path(home), port)
        base = f"http://127.0.0.1:{port}"
        headers, hammering, reader = ({"X-API-Key": new_key(Path(home))} for _ in range(3))
        stop = threading.Event()
        tallies = {name: Tally() for name in ("anonymous renders", "geometry 10 cm", "reads (params)",
                                              "one key hammering")}
        try:
            with httpx.Client(base_url=base, headers=headers, timeout=300) as http:
                yarn = http.get("/yarns", params={"name": "cotton1"}).json()["items"][0]["id"]
                refused = bomb(http, api_pid(server.pid))
                idle = one_fit(http, "idle")

            def client(name, request, pause):
                with httpx.Client(base_url=base, timeout=300) as http:
                    i = 0
                    while not stop.is_set():
                        t0 = time.perf_counter()
                        try:
                            code = request(http, i)
                        except httpx.HTTPError:
                            code = 0
                        tallies[name].add(code, time.perf_counter() - t0)
                        i += 1
                        stop.wait(pause)

            def render(http, i):
                return http.get(f"/yarns/{yarn}/preview.png", params={"width": 512, "height": 512,
                                                                       "spp": 64, "seed": i}).status_code

            def geometry(http, i):
                with http.stream("GET", f"/yarns/{yarn}/geometry",
                                 params={"length": 10, "seed": i, "format": "bcc"}) as r:
                    for _ in r.iter_raw(1 << 20):
                        pass
                    return r.status_code

            def hammer(http, i):
                return http.get("/yarns", params={"limit": 1}, headers=hammering).status_code

            threads = [threading.Thread(target=client, args=a, daemon=True) for a in (
                ("anonymous renders", render, 0.2), ("geometry 10 cm", geometry, 0.0),
                ("reads (params)", lambda h, i: h.get(f"/yarns/{yarn}/params", headers=reader).status_code,
                 0.15),
                ("one key hammering", hammer, 0.0))]
            for t in threads:
                t.start()
            fits = []
            began = time.perf_counter()
            deadline = began + seconds
            with httpx.Client(base_url=base, headers=headers, timeout=300) as http:
                while time.perf_counter() < deadline or not fits:
                    fits.append(one_fit(http, f"loaded {len(fits)}"))
            stop.set()
            ran = time.perf_counter() - began
            for t in threads:
                t.join(300)
        finally:
            os.killpg(server.pid, 15)
            server.wait(60)
    load = os.getloadavg()[0]
    print(f"mixed load for {ran:.0f} s, until the last fit ended ({os.cpu_count()} cores, "
          f"load average {load:.1f})")
    print(refused)
    print(f"fit of {FIT_SAMPLE.name}, idle service:  queue wait {idle[0]:.1f} s, done in {idle[1]:.1f} s "
          f"({idle[2]})")
    for i, (wait, total, state) in enumerate(fits):
        print(f"fit {i + 1} under load:            queue wait {wait:.1f} s, done in {total:.1f} s ({state})")
    print(f"{'client':<28} {'reqs':>6}")
    for name, tally in tallies.items():
        print(tally.line(name))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=200.0, help="requests per second (default 200)")
    ap.add_argument("--seconds", type=float, default=10.0, help="duration of the load (default 10)")
    ap.add_argument("--length", type=float, default=1000.0, help="geometry length in cm (default 10 m)")
    ap.add_argument("--yarn", default="preset-cotton1")
    ap.add_argument("--database-url", default=None)
    ap.add_argument("--client", choices=("wrk", "python"), default="wrk" if shutil.which("wrk") else "python")
    ap.add_argument("--mixed", action="store_true", help="the mixed run of the whole service (see above)")
    args = ap.parse_args()
    if args.mixed:
        return mixed(args.seconds)

    with tempfile.TemporaryDirectory() as home:
        port = free_port()
        server = start_server(Path(home), args.database_url, port)
        base = f"http://127.0.0.1:{port}"
        try:
            # a short yarn first, so the generator's one-time JIT compilation is not counted
            stream_rate(f"{base}/yarns/{args.yarn}/geometry?length=1&format=bcc&seed=1")
            rss0 = peak_rss_mb(server.pid)
            url = f"{base}/yarns/{args.yarn}/params"
            if args.client == "wrk":
                pct, reached, failures = wrk_load(url, args.rate, args.seconds)
                print(f"GET /yarns/{{id}}/params, wrk at {reached:.0f} req/s for {args.seconds:g} s "
                      f"({failures} failed): p50 {pct['50']:.2f} ms, p90 {pct['90']:.2f} ms, "
                      f"p99 {pct['99']:.2f} ms")
            else:
                lat, failures = asyncio.run(open_loop(url, args.rate, args.seconds))
                p50, p90, p99 = (np.percentile(lat, q) * 1e3 for q in (50, 90, 99))
                print(f"GET /yarns/{{id}}/params, open loop at {args.rate:g} req/s for {args.seconds:g} s "
                      f"({len(lat)} ok, {failures} failed): p50 {p50:.2f} ms, p90 {p90:.2f} ms, "
                      f"p99 {p99:.2f} ms, max {lat.max() * 1e3:.2f} ms")
            size, dt, announced = stream_rate(f"{base}/yarns/{args.yarn}/geometry?length={args.length:g}"
                                              "&format=bcc&seed=1")
            print(f"GET /yarns/{{id}}/geometry {args.length:g} cm bcc: {size / 1e6:.1f} MB in {dt:.2f} s "
                  f"= {size / 1e6 / dt:.1f} MB/s (Content-Length {announced}); API peak RSS "
                  f"{rss0:.0f} MB before (after a 1 cm yarn), {peak_rss_mb(server.pid):.0f} MB after")
        finally:
            server.terminate()
            server.wait(10)


if __name__ == "__main__":
    main()
