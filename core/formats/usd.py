"""OpenUSD ``BasisCurves``: fibers for Houdini, Blender, Maya, Omniverse and Unreal (``usd-core``, ``pxr``).

Layout written (one stage, crate binary ``.usdc`` or text ``.usda``)::

    (defaultPrim = "Yarn", metersPerUnit = 0.01, upAxis = "Y")
    def Xform "Yarn"
        def BasisCurves "Fibers"
            uniform token type = "linear"
            int[] curveVertexCounts        one per fiber
            point3f[] points               curve after curve, in centimetres
            float[] widths (constant)      the fiber diameter, 2 x radius
            float3[] extent
            uniform int[] primvars:ply                 ply index, -1 unknown
            uniform token[] primvars:fiberKind         "regular", "hair", "loop" (or "unknown"), indexed
            uniform string[] primvars:yarnId           the yarn each fiber belongs to, indexed
            uniform int[] primvars:yarnCurve           the centre curve it follows (0 for a straight yarn)

Lengths are centimetres (``metersPerUnit = 0.01``). A *loop* fiber is a
regular fiber that carries at least one loop flyaway (Section 4.3). USD has
no per-curve closed flag (``wrap`` holds for all curves of a prim), so a
closed curve is written open with its first point repeated at its end, as
the text formats do. USD is written whole: the points are held in memory as
float32 (12 bytes a vertex) and the library writes the file.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from core.errors import FormatError

__all__ = ["UsdCurves", "usd_bytes", "FIBER_KINDS", "UP_AXES", "METERS_PER_UNIT", "PRIM_PATH"]

FIBER_KINDS = ("regular", "hair", "loop", "unknown")   # indices: core.curves.REGULAR, HAIR, then loop
UP_AXES = ("Y", "Z")
METERS_PER_UNIT = 0.01   # our lengths are centimetres
PRIM_PATH = "/Yarn/Fibers"


@dataclass(frozen=True, eq=False)
class UsdCurves:
    """What a USD file of fibers holds: open polylines and their per-curve labels.

    ``points`` (N, 3) float32, ``counts`` (n,) int; ``ply``, ``kind`` (index
    into :data:`FIBER_KINDS`), ``yarn`` (index into ``yarn_ids``) and
    ``yarn_curve``: (n,) int arrays.
    """

    points: np.ndarray
    counts: np.ndarray
    ply: np.ndarray
    kind: np.ndarray
    yarn: np.ndarray
    yarn_ids: tuple[str, ...]
    yarn_curve: np.ndarray


def _check(curves: UsdCurves, width: float, up_axis: str) -> None:
    if up_axis not in UP_AXES:
        raise FormatError(f"USD up axis must be one of {', '.join(UP_AXES)}, not {up_axis!r}")
    if not (np.isfinite(width) and width > 0):
        raise FormatError(f"USD fiber width must be a positive number, not {width!r}")
    if int(np.max(curves.counts, initial=0)) > np.iinfo(np.int32).max:
        raise FormatError("USD stores per-curve counts as int32; a curve has too many points")


def _stage(curves: UsdCurves, width: float, up_axis: str):
    from pxr import Sdf, Usd, UsdGeom, Vt

    stage = Usd.Stage.CreateInMemory()
    root = UsdGeom.Xform.Define(stage, "/Yarn")
    stage.SetDefaultPrim(root.GetPrim())
    UsdGeom.SetStageMetersPerUnit(stage, METERS_PER_UNIT)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if up_axis == "Y" else UsdGeom.Tokens.z)
    geom = UsdGeom.BasisCurves.Define(stage, PRIM_PATH)
    geom.CreateTypeAttr(UsdGeom.Tokens.linear)
    pts = np.ascontiguousarray(curves.points, np.float32).reshape(-1, 3)
    geom.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    geom.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(curves.counts, np.int32)))
    geom.CreateWidthsAttr(Vt.FloatArray([width]))
    geom.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    if len(pts):
        half = np.float32(0.5 * width)
        lo, hi = pts.min(axis=0) - half, pts.max(axis=0) + half
        geom.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([lo, hi]).astype(np.float32)))
    api = UsdGeom.PrimvarsAPI(geom)

    def ints(name, values):
        pv = api.CreatePrimvar(name, Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform)
        pv.Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(values, np.int32)))

    def indexed(name, type_name, array_type, labels, index):
        pv = api.CreatePrimvar(name, type_name, UsdGeom.Tokens.uniform)
        pv.Set(array_type(list(labels)))
        pv.SetIndices(Vt.IntArray.FromNumpy(np.ascontiguousarray(index, np.int32)))

    ints("ply", curves.ply)
    indexed("fiberKind", Sdf.ValueTypeNames.TokenArray, Vt.TokenArray, FIBER_KINDS, curves.kind)
    indexed("yarnId", Sdf.ValueTypeNames.StringArray, Vt.StringArray, curves.yarn_ids, curves.yarn)
    ints("yarnCurve", curves.yarn_curve)
    return stage


def usd_bytes(curves: UsdCurves, *, ascii: bool = False, width: float = 1.5e-3,
              up_axis: str = "Y", piece: int = 1 << 20) -> Iterator[bytes]:
    """The bytes of ``curves`` as a USD stage (``.usda`` text with ``ascii``, else ``.usdc`` crate).

    The library writes the file to a temporary directory; it is read back in
    pieces of ``piece`` bytes and removed. The same curves always give the
    same bytes (no time stamps are written).

    Parameters
    ----------
    curves : UsdCurves
        The curves and their labels.
    ascii : bool
        Write text (``.usda``) rather than crate.
    width : float
        The fiber width written, cm.
    up_axis : {"Y", "Z"}
        The stage's up axis.
    piece : int
        Bytes read back at a time.

    Yields
    ------
    bytes
        The file, in order.
    """
    _check(curves, width, up_axis)
    stage = _stage(curves, width, up_axis)
    with tempfile.TemporaryDirectory(prefix="yarnfit-usd-") as tmp:
        # Sdf picks the file format from the extension; a .usd name takes either by argument
        scratch = os.path.join(tmp, "fibers.usd")
        if not stage.GetRootLayer().Export(scratch, args={"format": "usda" if ascii else "usdc"}):
            raise FormatError("USD: the library could not write the stage")
        del stage
        with open(scratch, "rb") as fh:
            while block := fh.read(piece):
                yield block
