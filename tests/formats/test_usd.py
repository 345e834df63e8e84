"""USD out: BasisCurves read back with pxr equal our own curves, with their widths, per-curve ply,
fiber kind (regular / hair / loop) and yarn id, and the stage's units and up axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from core.cli import main
from core.export import export
from core.formats.mitsuba import DEFAULT_RADIUS
from core.formats.usd import PRIM_PATH
from core.generate import plan_yarn
from core.model import Sample
from core.presets import load_preset
from core.textile import load_centre_curves, plan_textile

DATA = Path(__file__).parents[1] / "data"
SAMPLE = Sample(length=1.0, spacing=0.02)


def read_back(path: Path) -> dict:
    stage = Usd.Stage.Open(str(path))
    geom = UsdGeom.BasisCurves(stage.GetPrimAtPath(PRIM_PATH))
    pv = UsdGeom.PrimvarsAPI(geom)
    return {"stage": stage, "geom": geom,
            "counts": np.array(geom.GetCurveVertexCountsAttr().Get()),
            "points": np.array(geom.GetPointsAttr().Get(), np.float64),
            "widths": np.array(geom.GetWidthsAttr().Get()),
            **{name: list(pv.GetPrimvar(name).ComputeFlattened())
               for name in ("ply", "fiberKind", "yarnId", "yarnCurve")}}


def save(file, path: Path) -> Path:
    file.write(path)
    return path


@pytest.fixture(scope="module")
def cotton1():
    return load_preset("cotton1")


@pytest.mark.parametrize("fmt", ["usd", "usda"])
def test_yarn_reads_back_as_our_curves(tmp_path, cotton1, fmt):
    plan = plan_yarn(cotton1, SAMPLE, seed=4)
    got = read_back(save(export(plan, fmt, yarn_ids="preset-cotton1"), tmp_path / "y.usd"))
    ref = plan.collect()
    assert np.array_equal(got["counts"], ref.counts)
    # points are float32: relative rounding 6e-8 of coordinates below 1 cm
    np.testing.assert_allclose(got["points"], ref.points, rtol=0, atol=1e-7)
    stage, geom = got["stage"], got["geom"]
    assert UsdGeom.GetStageMetersPerUnit(stage) == 0.01 and UsdGeom.GetStageUpAxis(stage) == "Y"
    assert geom.GetTypeAttr().Get() == "linear"
    assert geom.GetWidthsInterpolation() == "constant"
    np.testing.assert_allclose(got["widths"], [2 * DEFAULT_RADIUS], rtol=1e-7)
    assert got["ply"] == list(ref.ply) and set(got["yarnId"]) == {"preset-cotton1"}
    assert got["yarnCurve"] == [0] * len(ref)
    kinds = np.array(got["fiberKind"])
    assert np.array_equal(kinds == "hair", ref.kind == 1)
    # loop fibers, found independently: the regular fibers that a loop-free yarn draws otherwise
    plain = plan_yarn(cotton1.replace(loop_density=0.0), SAMPLE, seed=4).collect()
    differs = np.array([not np.array_equal(a, b) for a, b in zip(ref, plain)]) & (ref.kind == 0)
    assert differs.any() and np.array_equal(kinds == "loop", differs)


def test_textile_keeps_each_centre_curves_yarn_id(tmp_path, cotton1):
    centre = load_centre_curves(DATA / "glove.bcc", 0.2)
    centre = centre.select(np.argsort(centre.counts)[:3])
    params = cotton1.replace(hair_density=2.0)
    plan = plan_textile(centre, params, spacing=0.1, seed=2, scale=0.5)
    got = read_back(save(export(plan, "usd", yarn_ids=["wool", "silk", "wool"], radius=1e-3, up_axis="Z"),
                         tmp_path / "t.usdc"))
    ref = plan.collect()
    assert np.array_equal(got["counts"], ref.counts)
    # the glove lies within 20 cm of the origin: float32 rounding below 2e-6
    np.testing.assert_allclose(got["points"], ref.points, rtol=0, atol=2e-6)
    assert got["yarnCurve"] == list(plan.yarn)
    names = np.array(["wool", "silk", "wool"])[plan.yarn]
    assert got["yarnId"] == list(names)
    assert UsdGeom.GetStageUpAxis(got["stage"]) == "Z"
    np.testing.assert_allclose(got["widths"], [2e-3], rtol=1e-7)


def test_cli_picks_usda_by_extension(tmp_path):
    out = tmp_path / "yarn.usda"
    assert main(["generate", "silk1", "--length", "0.2", "--spacing", "0.05", "-q", "-o", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("#usda 1.0") and 'string[] primvars:yarnId = ["silk1"]' in text
    back = read_back(out)
    assert len(back["counts"]) > 0 and back["points"].shape == (back["counts"].sum(), 3)


def test_curves_without_labels_and_closed_loops(tmp_path):
    from core.curves import Curves

    square = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]
    curves = Curves.from_list([square, [[0, 0, 1], [0, 0, 2]]], closed=[True, False])
    got = read_back(save(export(curves, "usda", yarn_ids="centre"), tmp_path / "c.usda"))
    # USD has no per-curve closed flag: a loop is written open, its first point repeated at its end
    assert list(got["counts"]) == [5, 2]
    np.testing.assert_array_equal(got["points"], [*square, square[0], [0, 0, 1], [0, 0, 2]])
    assert got["fiberKind"] == ["unknown", "unknown"] and got["ply"] == [-1, -1]
