"""The Blender side: preferences, scene settings, operators and a sidebar panel (View3D > yarnfit).

The functions before the classes work headless as well (``blender -b`` or ``import bpy``):
:func:`fibers_object` makes a curves object of fibers, :func:`centre_curves_bcc` turns
curve objects into a BCC file of yarn centre polylines, :func:`populate` sends them
and brings the fibers back.

Lengths: the service works in cm; ``Scene.yarnfit.cm_per_unit`` (default 1) says how many
cm one Blender unit is (100 for a scene modelled in metres).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import bpy
import numpy as np
from mathutils import Vector
from mathutils.geometry import interpolate_bezier

from .client import Fibers, TextileStatus, YarnfitClient, encode_bcc

__all__ = ["fibers_object", "centre_curves_bcc", "populate", "client_from_preferences", "register",
           "unregister"]

ADDON = __package__


def fibers_object(fibers: Fibers, name: str, cm_per_unit: float = 1.0,
                  collection: bpy.types.Collection | None = None) -> bpy.types.Object:
    """A new curves object (Blender's hair curves) holding ``fibers``, linked to ``collection``
    (default: the scene's)."""
    data = bpy.data.hair_curves.new(name)
    data.add_curves([int(c) for c in fibers.counts])
    data.position_data.foreach_set("vector", (fibers.points / cm_per_unit).astype(np.float32).ravel())
    obj = bpy.data.objects.new(name, data)
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def _spline_points(spline, matrix) -> np.ndarray:
    if spline.type == "BEZIER":
        bp = list(spline.bezier_points)
        pairs = list(zip(bp, bp[1:] + bp[:1])) if spline.use_cyclic_u else list(zip(bp[:-1], bp[1:]))
        res = max(2, spline.resolution_u + 1)
        pts = []
        for a, b in pairs:
            seg = interpolate_bezier(a.co, a.handle_right, b.handle_left, b.co, res)
            pts += seg[:-1]
        if not spline.use_cyclic_u:
            pts.append(bp[-1].co)
    else:  # POLY and NURBS: the control points as a polyline
        pts = [Vector(p.co[:3]) for p in spline.points]
    return np.array([(matrix @ Vector(p))[:] for p in pts], np.float64)


def centre_curves_bcc(objects: Iterable[bpy.types.Object], cm_per_unit: float = 1.0) -> bytes:
    """Every spline of the curve objects (and every curve of curves objects) as a BCC file of
    polylines in world space, cm; loops (cyclic splines) stay closed."""
    counts, parts, closed = [], [], []
    for obj in objects:
        m = obj.matrix_world
        if obj.type == "CURVE":
            for spline in obj.data.splines:
                pts = _spline_points(spline, m)
                counts.append(len(pts))
                parts.append(pts)
                closed.append(bool(spline.use_cyclic_u))
        elif obj.type == "CURVES":
            pos = np.empty(3 * len(obj.data.points), np.float32)
            obj.data.position_data.foreach_get("vector", pos)
            pos = pos.reshape(-1, 3)
            for c in obj.data.curves:
                local = pos[c.first_point_index:c.first_point_index + c.points_length]
                counts.append(len(local))
                parts.append(np.array([(m @ Vector(p))[:] for p in local]))
                closed.append(False)
    if not counts:
        raise ValueError("no curve objects selected: select the yarn centre curves of the textile")
    return encode_bcc(counts, np.concatenate(parts) * cm_per_unit, closed)


def populate(client: YarnfitClient, objects: Iterable[bpy.types.Object], yarn_id: str, *,
             spacing: float = 0.01, seed: int = 0, scale: float | None = None, cm_per_unit: float = 1.0,
             progress: Callable[[TextileStatus], None] | None = None
             ) -> tuple[bpy.types.Object, TextileStatus]:
    """Send the curve objects to ``POST /textiles`` with one yarn, wait, import the fibers as one
    curves object; returns it and the job's final status."""
    job = client.submit_textile(centre_curves_bcc(objects, cm_per_unit), yarn=yarn_id, filename="blender.bcc",
                                spacing=spacing, seed=seed, scale=scale)
    status = client.wait_textile(job.id, progress=progress)
    obj = fibers_object(client.textile_fibers(job.id), f"fibers {yarn_id}", cm_per_unit)
    obj["yarnfit_textile_job"] = job.id
    return obj, status


def _decimal(value: float) -> float:
    """A Blender float property (float32) as the decimal the user typed (0.02, not 0.0199999996)."""
    return float(f"{value:.6g}")


def client_from_preferences(context) -> YarnfitClient:
    prefs = context.preferences.addons[ADDON].preferences
    return YarnfitClient(prefs.server, prefs.api_key or None)


class YarnfitPreferences(bpy.types.AddonPreferences):
    bl_idname = ADDON

    server: bpy.props.StringProperty(name="Server", default="http://127.0.0.1:8000")
    api_key: bpy.props.StringProperty(name="API key", subtype="PASSWORD",
                                      description="an API key of the service (yarnfit apikey create NAME)")

    def draw(self, _context):
        self.layout.prop(self, "server")
        self.layout.prop(self, "api_key")


#: The yarn library as last read from the server: (id, name, description) per yarn.
LIBRARY: list[tuple[str, str, str]] = []


def _yarns(_self, _context):
    return LIBRARY or [("", "(refresh the library)", "")]


class YarnfitSettings(bpy.types.PropertyGroup):
    yarn: bpy.props.EnumProperty(name="Yarn", items=_yarns)
    length: bpy.props.FloatProperty(name="Length (cm)", default=1.0, min=0.01, max=1000.0)
    spacing: bpy.props.FloatProperty(name="Spacing (cm)", default=0.01, min=1e-4, max=10.0, precision=4)
    seed: bpy.props.IntProperty(name="Seed", default=0, min=0)
    cm_per_unit: bpy.props.FloatProperty(name="cm per unit", default=1.0, min=1e-6)
    status: bpy.props.StringProperty(name="Status", default="")


class YARNFIT_OT_refresh_yarns(bpy.types.Operator):
    """Read the yarn library from the server"""

    bl_idname = "yarnfit.refresh_yarns"
    bl_label = "Refresh yarn library"

    def execute(self, context):
        with client_from_preferences(context) as api:
            yarns = api.yarns()
        LIBRARY[:] = [(y.id, y.name, f"{y.source}: {y.material or ''}") for y in yarns]
        if LIBRARY:
            context.scene.yarnfit.yarn = LIBRARY[0][0]
        self.report({"INFO"}, f"{len(yarns)} yarns")
        return {"FINISHED"}


class YARNFIT_OT_import_yarn(bpy.types.Operator):
    """Import the fibers of a straight sample of the chosen yarn"""

    bl_idname = "yarnfit.import_yarn"
    bl_label = "Import yarn fibers"

    def execute(self, context):
        s = context.scene.yarnfit
        with client_from_preferences(context) as api:
            fibers = api.yarn_fibers(s.yarn, length=_decimal(s.length), spacing=_decimal(s.spacing),
                                     seed=s.seed or 1)
        obj = fibers_object(fibers, f"yarn {s.yarn}", s.cm_per_unit)
        self.report({"INFO"}, f"{obj.name}: {len(fibers)} fibers")
        return {"FINISHED"}


class YARNFIT_OT_populate(bpy.types.Operator):
    """Send the selected curve objects to the server, populate them with the chosen yarn and
    import the fibers back as one curves object"""

    bl_idname = "yarnfit.populate"
    bl_label = "Populate selected curves"

    _timer = None
    _job = None

    def _selected(self, context):
        return [o for o in context.selected_objects if o.type in ("CURVE", "CURVES")]

    def execute(self, context):
        s = context.scene.yarnfit
        with client_from_preferences(context) as api:
            obj, status = populate(api, self._selected(context), s.yarn, spacing=_decimal(s.spacing),
                                   seed=s.seed, cm_per_unit=s.cm_per_unit, progress=lambda st: _show(s, st))
        self.report({"INFO"}, f"{obj.name}: {status.fibers} fibers, {status.vertices} vertices")
        return {"FINISHED"}

    def invoke(self, context, _event):
        s = context.scene.yarnfit
        self._api = client_from_preferences(context)
        try:
            self._job = self._api.submit_textile(centre_curves_bcc(self._selected(context), s.cm_per_unit),
                                                 yarn=s.yarn, filename="blender.bcc",
                                                 spacing=_decimal(s.spacing), seed=s.seed)
        except Exception as exc:
            self._api.close()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._timer = context.window_manager.event_timer_add(0.5, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        s = context.scene.yarnfit
        status = self._api.textile(self._job.id)
        _show(s, status)
        if not status.finished:
            return {"RUNNING_MODAL"}
        context.window_manager.event_timer_remove(self._timer)
        try:
            if status.state == "failed":
                self.report({"ERROR"}, status.reason or "the textile job failed")
                return {"CANCELLED"}
            obj = fibers_object(self._api.textile_fibers(status.id), f"fibers {s.yarn}", s.cm_per_unit)
            obj["yarnfit_textile_job"] = status.id
            return {"FINISHED"}
        finally:
            self._api.close()


def _show(settings, status: TextileStatus) -> None:
    eta = f", {status.eta_s:.0f} s left" if status.eta_s is not None else ""
    units = f"{status.units_done}/{status.units} units" if status.units is not None else "being planned"
    settings.status = f"{status.state}: {units}{eta}"


class YARNFIT_PT_panel(bpy.types.Panel):
    bl_label = "yarnfit"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "yarnfit"

    def draw(self, context):
        s = context.scene.yarnfit
        col = self.layout.column()
        col.operator(YARNFIT_OT_refresh_yarns.bl_idname)
        for name in ("yarn", "length", "spacing", "seed", "cm_per_unit"):
            col.prop(s, name)
        col.operator(YARNFIT_OT_import_yarn.bl_idname)
        col.operator(YARNFIT_OT_populate.bl_idname)
        if s.status:
            col.label(text=s.status)


_CLASSES = (YarnfitPreferences, YarnfitSettings, YARNFIT_OT_refresh_yarns, YARNFIT_OT_import_yarn,
            YARNFIT_OT_populate, YARNFIT_PT_panel)


def register() -> None:
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.yarnfit = bpy.props.PointerProperty(type=YarnfitSettings)


def unregister() -> None:
    del bpy.types.Scene.yarnfit
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
