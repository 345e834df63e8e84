"""Run inside Blender (``python blender_session.py URL KEY OUT``, with bpy importable): enable the
add-on, browse the library, import a preset's fibers, model a two-loop knit and populate it
through the add-on's operators; write what the scene then holds to OUT (JSON + .npy files)."""

import json
import sys
from pathlib import Path

import bpy
import numpy as np

ROOT = Path(__file__).resolve().parents[2]
url, key, out = sys.argv[1], sys.argv[2], Path(sys.argv[3])
sys.path.insert(0, str(ROOT / "clients" / "blender"))

bpy.ops.wm.read_factory_settings(use_empty=True)
addon_utils = __import__("addon_utils")  # Blender's own module, on the path once bpy is imported
addon_utils.enable("yarnfit_blender", default_set=True, handle_error=None)
prefs = bpy.context.preferences.addons["yarnfit_blender"].preferences
prefs.server, prefs.api_key = url, key
scene = bpy.context.scene


def points_of(obj) -> tuple[np.ndarray, np.ndarray]:
    pos = np.empty(3 * len(obj.data.points), np.float32)
    obj.data.position_data.foreach_get("vector", pos)
    sizes = np.array([c.points_length for c in obj.data.curves])
    return sizes, pos.reshape(-1, 3)


bpy.ops.yarnfit.refresh_yarns()
settings = scene.yarnfit
yarn_ids = [item[0] for item in sys.modules["yarnfit_blender.addon"].LIBRARY]
settings.yarn, settings.length, settings.spacing, settings.seed = "preset-cotton1", 0.5, 0.02, 1
bpy.ops.yarnfit.import_yarn()
yarn_sizes, yarn_points = points_of(bpy.data.objects["yarn preset-cotton1"])

# a two-loop knit: two interlocking rings of 0.3 cm (one Blender unit = 1 cm), 24 points each
t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
for i in range(2):
    data = bpy.data.curves.new(f"loop {i}", "CURVE")
    spline = data.splines.new("POLY")
    spline.points.add(len(t) - 1)
    u, v = 0.3 * np.cos(t), 0.3 * np.sin(t)
    xyz = np.column_stack([u + 0.45 * i, v, 0 * t] if i == 0 else [u + 0.45 * i, 0 * t, v])
    spline.points.foreach_set("co", np.column_stack([xyz, np.ones(len(t))]).astype(np.float32).ravel())
    spline.use_cyclic_u = True
    obj = bpy.data.objects.new(f"loop {i}", data)
    scene.collection.objects.link(obj)
    obj.select_set(True)
settings.spacing, settings.seed = 0.01, 5
bpy.ops.yarnfit.populate()
fibers = next(o for o in bpy.data.objects if "yarnfit_textile_job" in o)
textile_sizes, textile_points = points_of(fibers)

np.save(out.with_suffix(".yarn.npy"), yarn_points)
np.save(out.with_suffix(".textile.npy"), textile_points)
out.write_text(json.dumps({
    "yarns": yarn_ids, "yarn_curves": len(yarn_sizes), "yarn_sizes": yarn_sizes.tolist(),
    "job": fibers["yarnfit_textile_job"], "textile_object": fibers.name, "textile_type": fibers.type,
    "textile_curves": len(textile_sizes), "textile_sizes": textile_sizes.tolist(), "status": settings.status,
}))
