"""How fast the dashboard's library shows 100 yarns, in a real browser on loopback.

Run: ``.venv/bin/python bench/dashboard.py [--repeat N]`` (from the repository root; needs
Debian's Chromium). Starts the API under uvicorn on a migrated SQLite home (as the
dashboard's browser tests do, ``tests/dashboard/liveserver.py``), adds derived yarns up to
100 in all, and opens the library in headless Chromium N times, each in a fresh browser
context (nothing cached). It prints, per visit, the time from navigation start until all
100 cards are in the page (name, material, K x m, a thumbnail placeholder), the time of
``GET /yarns?limit=100`` alone, the CPU time the API process spent and the page's main
thread worked (Chromium's TaskDuration), and the load: on a loaded machine the wall time
is mostly waiting for a core.
Thumbnails are not waited for: no worker runs, so each stays a placeholder (the render
queue is the worker's business, measured by ``bench/render.py``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "dashboard"))

from liveserver import LiveService, launch_chromium  # noqa: E402

YARNS = 100
ALL_CARDS = f"() => document.querySelectorAll('li.card').length === {YARNS} && performance.now()"


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def fill_library(live: LiveService) -> None:
    with httpx.Client(base_url=live.url, headers={"X-API-Key": live.key}, timeout=60) as http:
        have = http.get("/yarns", params={"limit": 1}).json()["total"]
        for i in range(YARNS - have):
            http.post("/yarns/preset-cotton1/derive",
                      json={"name": f"cotton1 hair x{1 + i / 10:.1f}", "scale": {"hair_density": 1 + i / 10}}
                      ).raise_for_status()
        assert http.get("/yarns", params={"limit": 1}).json()["total"] == YARNS


def main(repeat: int) -> None:
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as home:
        live = LiveService(Path(home))
        try:
            live.start_api()
            fill_library(live)
            api_pid = live.procs[0].pid
            print(f"{YARNS} yarns; load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
            print(f"{'visit':>5} {'cards shown ms':>15} {'GET /yarns ms':>14} {'API CPU ms':>11} "
                  f"{'page CPU ms':>12}")
            shown, listed = [], []
            with sync_playwright() as p:
                browser = launch_chromium(p)
                for visit in range(repeat):
                    t0 = time.perf_counter()
                    httpx.get(live.url + "/yarns", params={"limit": YARNS}, timeout=30).raise_for_status()
                    listed.append(1000 * (time.perf_counter() - t0))
                    context = browser.new_context(base_url=live.url, viewport={"width": 1280, "height": 900})
                    page = context.new_page()
                    cdp = context.new_cdp_session(page)
                    cdp.send("Performance.enable")
                    cpu0 = cpu_seconds(api_pid)
                    page.goto("/dashboard")
                    shown.append(page.wait_for_function(ALL_CARDS, timeout=60_000).json_value())
                    cpu = 1000 * (cpu_seconds(api_pid) - cpu0)
                    metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
                    print(f"{visit + 1:>5} {shown[-1]:>15.0f} {listed[-1]:>14.0f} {cpu:>11.0f} "
                          f"{1000 * metrics['TaskDuration']:>12.0f}")
                    context.close()
                browser.close()
            print(f"median: cards shown {statistics.median(shown):.0f} ms, "
                  f"GET /yarns {statistics.median(listed):.0f} ms; load {os.getloadavg()[0]:.1f}")
        finally:
            live.stop()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    main(parser.parse_args().repeat)
