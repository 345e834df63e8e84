"""End to end, over HTTP: upload CT-like fibers, fit them in a separate worker process, read
the fitted parameters and stream 1 m of geometry back.

Twice: on PostgreSQL + Redis (the API under uvicorn and a Celery worker, each its own
process) and on the embedded default (``yarnfit serve`` alone, a fresh ``YARNFIT_HOME``,
no ``DATABASE_URL``/``REDIS_URL``).
"""

from __future__ import annotations

import gzip
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from servicekit.workerproc import ROOT, WorkerProcess, free_port, service_env, wait_for

from core.curves import Curves
from core.formats import encode_curves, read_curves
from core.presets import load_preset
from store.migrate import upgrade
from store.settings import Settings

pytestmark = [pytest.mark.service, pytest.mark.slow]

DATA = Path(__file__).resolve().parents[1] / "data"
YARNFIT = str(Path(sys.executable).with_name("yarnfit"))
FIT_TIMEOUT_S = 180.0   # one 1 cm cotton fit takes seconds; the machine is shared
LENGTH_CM = 100.0       # 1 m of geometry


@pytest.fixture(scope="module")
def upload() -> dict[str, tuple[str, bytes, str]]:
    """cotton1 (the authors' generator, seed 1) degraded like a CT scan, with tracked ply centres."""
    from core.fit.degrade import degrade, tracked_ply_centers

    clean = read_curves(DATA / "cotton1_seed1.txt.gz")
    z = clean.points[:, 2]
    fibers = degrade(clean, seed=1)
    centres = tracked_ply_centers(load_preset("cotton1"), (float(z.min()), float(z.max())), seed=1)
    return {
        "fibers": ("cotton1-degraded.txt.gz", gzip.compress(encode_curves(fibers, "txt")),
                   "application/gzip"),
        "ply_centers": ("cotton1-centres.bcc", encode_curves(centres, "bcc"), "application/octet-stream"),
    }


def _create_key(env: dict[str, str]) -> str:
    out = subprocess.run([YARNFIT, "apikey", "create", "e2e"], env=env, cwd=ROOT, capture_output=True,
                         text=True, timeout=120, check=True)
    return out.stdout.strip().splitlines()[-1]


def _fit_and_stream(base: str, key: str, upload) -> dict:
    """The user's whole flow; returns what it measured."""
    with httpx.Client(base_url=base, headers={"X-API-Key": key}, timeout=120) as http:
        t0 = time.monotonic()
        r = http.post("/fits", files=[("fibers", upload["fibers"]), ("ply_centers", upload["ply_centers"])],
                      data={"name": "cotton e2e", "material": "cotton", "plies": "3"})
        assert r.status_code == 202, r.text
        job = r.json()
        assert job["state"] == "queued" and r.headers["Location"] == f"/fits/{job['id']}"

        seen = set()

        def finished():
            body = http.get(f"/fits/{job['id']}").json()
            seen.add((body["state"], body["stage"]))
            return body if body["state"] in ("succeeded", "failed") else None

        job = wait_for(finished, FIT_TIMEOUT_S, "the fit to finish", step=0.25)
        fitted_s = time.monotonic() - t0
        assert job["state"] == "succeeded", job["reason"]
        assert job["yarn_id"] and job["report"] and job["timings"]
        assert job["warnings"] == job["report"].get("warnings", [])
        assert any(state == "running" for state, _ in seen) or fitted_s < 2, seen

        params = http.get(f"/yarns/{job['yarn_id']}/params").json()
        assert params["plies"] == 3  # cotton1 has three plies (Table 2); K must come out exact

        t1 = time.monotonic()
        with http.stream("GET", f"/yarns/{job['yarn_id']}/geometry",
                         params={"length": LENGTH_CM, "format": "bcc", "seed": 7}) as g:
            assert g.status_code == 200
            body = b"".join(g.iter_bytes())
            declared = int(g.headers["Content-Length"])
        streamed_s = time.monotonic() - t1
    assert declared == len(body)
    curves: Curves = read_curves(body, "bcc")
    regular = params["plies"] * params["fibers_per_ply"]
    assert len(curves) >= regular
    assert np.isfinite(curves.points).all()
    z = curves.points[:, 2]
    # The sample spans z in [-L/2, L/2] (Sample.z_range) at 0.01 cm spacing; float32 storage.
    assert z.min() == pytest.approx(-LENGTH_CM / 2, abs=0.02)
    assert z.max() == pytest.approx(LENGTH_CM / 2, abs=0.02)
    return {"fit_s": fitted_s, "stream_s": streamed_s, "mb": len(body) / 1e6, "curves": len(curves)}


def test_fit_on_postgresql_and_redis(pg_schema_url, redis_url, tmp_path, upload):
    upgrade(pg_schema_url)
    settings = Settings(home=tmp_path / "home", database_url=pg_schema_url, broker_url=redis_url)
    env = service_env(settings, RATE_LIMIT_PER_MINUTE=0)
    worker = WorkerProcess(env, tmp_path / "worker.log", "e2e")
    port = free_port()
    api_log = open(tmp_path / "api.log", "wb")
    api = subprocess.Popen([sys.executable, "-m", "uvicorn", "api.main:app", "--port", str(port),
                            "--log-level", "warning"], cwd=ROOT, env=env, stdout=api_log,
                           stderr=subprocess.STDOUT, start_new_session=True)
    try:
        base = f"http://127.0.0.1:{port}"
        wait_for(lambda: _answers(base), 60, "the API to start", step=0.2)
        worker.wait_ready()
        key = _create_key(env)
        figures = _fit_and_stream(base, key, upload)
        print(f"\nPostgreSQL + Redis: fit done {figures['fit_s']:.1f} s after upload; "
              f"1 m BCC ({figures['curves']} curves, {figures['mb']:.1f} MB) in {figures['stream_s']:.1f} s")
    finally:
        worker.stop()
        os.killpg(api.pid, signal.SIGTERM)
        api.wait(20)
        api_log.close()


def _answers(base: str) -> bool:
    try:
        return httpx.get(base + "/health", timeout=2).status_code in (200, 503)
    except httpx.HTTPError:
        return False


def test_fit_on_the_embedded_default(tmp_path, upload):
    home = tmp_path / "home"
    env = {k: v for k, v in os.environ.items()
           if k not in ("DATABASE_URL", "REDIS_URL", "BROKER_URL", "BLOB_DIR")}
    env.update(YARNFIT_HOME=str(home), RATE_LIMIT_PER_MINUTE="0", PYTHONUNBUFFERED="1")
    port = free_port()
    out = open(tmp_path / "serve.out", "wb")
    serve = subprocess.Popen([YARNFIT, "serve", "--port", str(port)], cwd=tmp_path, env=env,
                             stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        line = wait_for(lambda: next((ln for ln in (tmp_path / "serve.out").read_text().splitlines()
                                      if "serving at" in ln), None) or serve.poll() is not None,
                        120, "yarnfit serve to print its URL", step=0.2)
        assert serve.poll() is None, (tmp_path / "serve.out").read_text()
        base = line.split("serving at ")[1].split()[0]
        assert base == f"http://127.0.0.1:{port}"
        assert (home / "yarnfit.sqlite3").is_file() and (home / "broker.sqlite3").is_file()
        wait_for(lambda: httpx.get(base + "/health").json()["worker"]["ok"], 60, "the worker to be alive")
        key = _create_key(env)
        figures = _fit_and_stream(base, key, upload)
        print(f"\nembedded default: fit done {figures['fit_s']:.1f} s after upload; "
              f"1 m BCC ({figures['curves']} curves, {figures['mb']:.1f} MB) in {figures['stream_s']:.1f} s")
    finally:
        serve.send_signal(signal.SIGTERM)
        code = serve.wait(60)
        out.close()
    assert code == 0, (tmp_path / "serve.out").read_text()
    assert _no_process_uses(home), "a service process outlived yarnfit serve"
    with httpx.Client() as http, pytest.raises(httpx.ConnectError):
        http.get(f"http://127.0.0.1:{port}/health")


def _no_process_uses(home: Path) -> bool:
    needle = f"YARNFIT_HOME={home}".encode()
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and proc.name != str(os.getpid()):
            try:
                if needle in (proc / "environ").read_bytes().split(b"\0"):
                    return False
            except OSError:
                continue
    return True
