"""``yarnfit generate`` in a fresh process: its quick start (core/cli/numba_start.py) uses the
numba cache, leaves out what a cached kernel does not need, and writes the library's bytes.

The reference bytes are made in this process, where numba starts as it always does (its
target refreshed, OpenBLAS with its default threads); the CLI's must equal them exactly.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from core.export import export
from core.generate import plan_yarn
from core.params_io import load_params

#: Modules numba's target refresh imports that a cached generator kernel does not need.
REGISTRY_MODULES = ("numba.typed.typeddict", "numba.np.npyimpl", "numba.cpython.listobj",
                    "numba.experimental.function_type", "numba.np.random.generator_methods")

_REPORT = """
import json, os, sys
from core.cli import main
status = main(sys.argv[1:])
from core.generate.stream import _fill_segments
tasks = os.listdir("/proc/self/task") if os.path.isdir("/proc/self/task") else None
print(json.dumps({
    "status": status,
    "registries": [m for m in REGISTRY_MODULES if m in sys.modules],
    "hits": sum(_fill_segments.stats.cache_hits.values()),
    "misses": sum(_fill_segments.stats.cache_misses.values()),
    "threads": None if tasks is None else len(tasks),
    "blas_env": os.environ.get("OPENBLAS_NUM_THREADS"),
}))
""".replace("REGISTRY_MODULES", repr(REGISTRY_MODULES))


def _fresh_generate(argv: list[str], cwd, **env) -> dict:
    """Run ``yarnfit argv`` in a new interpreter; what it loaded and used, as a dict."""
    child_env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    child_env.update(env)
    out = subprocess.run([sys.executable, "-c", _REPORT, *argv], capture_output=True, text=True,
                         check=True, cwd=cwd, env=child_env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _library_bytes(preset: str, length: float, seed: int, fmt: str, perturb: bool) -> bytes:
    params, sample = load_params(preset)
    sample = sample.model_copy(update={"length": length})
    plan = plan_yarn(params, sample, seed=seed, perturb=perturb)
    return b"".join(export(plan, fmt, yarn_ids=preset).chunks())


def _argv(preset, length, seed, fmt, perturb, out) -> list[str]:
    return (["generate", preset, "--length", str(length), "--seed", str(seed), "--format", fmt,
             "-o", str(out), "-q"] + (["--perturb"] if perturb else []))


@pytest.mark.parametrize("preset, length, seed, fmt, perturb", [
    ("cotton1", 1.0, 0, "bcc", False),
    ("cotton1", 0.5, 7, "txt", True),
    ("rayon1", 0.3, 11, "ply", False),
    ("silk2", 0.4, 2, "obj", True),
    ("polyester1", 0.3, 5, "usda", True),
    ("cotton2", 0.3, 1, "mitsuba", False),
])
def test_a_fresh_generate_writes_the_librarys_bytes(tmp_path, preset, length, seed, fmt, perturb):
    out = tmp_path / f"y.{fmt}"
    report = _fresh_generate(_argv(preset, length, seed, fmt, perturb, out), tmp_path)
    assert report["status"] == 0
    assert out.read_bytes() == _library_bytes(preset, length, seed, fmt, perturb)


def test_a_fresh_generate_loads_cached_kernels_without_the_compiler_registries(tmp_path):
    report = _fresh_generate(["generate", "cotton1", "--length", "0.2", "-o", "x.bcc", "-q"], tmp_path)
    assert report["status"] == 0
    assert report["hits"] == 1 and report["misses"] == 0  # the vertex kernel came from the cache
    assert report["registries"] == []
    assert report["blas_env"] is None  # put back once numpy and scipy's BLAS were loaded
    if report["threads"] is not None:
        assert report["threads"] == 1  # no OpenBLAS worker threads


@pytest.mark.slow
def test_a_cold_cache_compiles_and_is_then_used(tmp_path):
    cache = tmp_path / "numba-cache"
    argv = _argv("cotton2", 0.3, 3, "txt", True, tmp_path / "y.txt")
    cold = _fresh_generate(argv, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert cold["status"] == 0 and cold["misses"] == 1 and cold["hits"] == 0
    assert (tmp_path / "y.txt").read_bytes() == _library_bytes("cotton2", 0.3, 3, "txt", True)
    warm = _fresh_generate(argv, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert warm["status"] == 0 and warm["hits"] == 1 and warm["misses"] == 0
    assert warm["registries"] == []
    assert (tmp_path / "y.txt").read_bytes() == _library_bytes("cotton2", 0.3, 3, "txt", True)
