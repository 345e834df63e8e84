"""The Blender add-on in real Blender (``bpy`` from PyPI, headless) against the real running
service: the API under uvicorn and a Celery worker, each its own process.

One Blender process does everything (importing bpy is slow): it browses the library,
imports a preset's fibers and populates a two-loop knit modelled in the test through the
add-on's operators. Counts and points are then checked against the API's own answers;
the points must be equal exactly (both are the float32 values of the same BCC bytes).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import httpx
import numpy as np
import pytest
from liveserver import LiveService

from core.formats.bcc import parse_bcc
from core.presets import PRESET_NAMES, load_preset
from worker.textile_tasks import yarn_radius

pytestmark = [pytest.mark.slow]

SESSION = Path(__file__).with_name("blender_session.py")


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    live = LiveService(tmp_path_factory.mktemp("blender-home"))
    try:
        live.start_api()
        live.start_worker()
        live.wait_worker_ready()
        yield live
    finally:
        live.stop()


def test_blender_addon_imports_a_preset_and_populates_a_knit(service, tmp_path):
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("bpy is not installed (./run.sh setup installs it, Python 3.11 only)")
    out = tmp_path / "scene.json"
    run = subprocess.run([sys.executable, str(SESSION), service.url, service.key, str(out)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    scene = json.loads(out.read_text())
    api = httpx.Client(base_url=service.url, headers={"X-API-Key": service.key}, timeout=120)

    # the library as the add-on lists it
    assert {f"preset-{n}" for n in PRESET_NAMES} <= set(scene["yarns"])

    # a preset's fibers: the curves object holds exactly the API's straight yarn
    r = api.get("/yarns/preset-cotton1/geometry", params={"length": 0.5, "spacing": 0.02, "seed": 1})
    yarn = parse_bcc(r.content).curves
    assert scene["yarn_curves"] == len(yarn) and scene["yarn_sizes"] == yarn.counts.tolist()
    assert np.array_equal(np.load(out.with_suffix(".yarn.npy")), yarn.points.astype(np.float32))

    # the two-loop knit populated by a textile job: one curves object of all its fibers
    job = api.get(f"/textiles/{scene['job']}").json()
    assert job["state"] == "succeeded" and job["curves"] == 2
    assert scene["textile_type"] == "CURVES"
    assert scene["textile_curves"] == job["fibers"]
    assert sum(scene["textile_sizes"]) == job["vertices"]
    assert scene["status"].startswith("succeeded")
    whole = parse_bcc(api.get(f"/textiles/{scene['job']}/geometry").content).curves
    assert scene["textile_sizes"] == whole.counts.tolist()
    assert np.array_equal(np.load(out.with_suffix(".textile.npy")), whole.points.astype(np.float32))
    # the loops went closed and in cm: the fibers hug the two rings (regular fibers lie within
    # the plies' envelope by construction; 10 % leeway for loops and hairs)
    x, y, z = whole.points.T
    near = np.minimum(np.hypot(np.hypot(x, y) - 0.3, z), np.hypot(np.hypot(x - 0.45, z) - 0.3, y))
    assert np.quantile(near, 0.9) < yarn_radius(load_preset("cotton1")), np.quantile(near, [0.5, 0.9, 1])
