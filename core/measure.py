"""Geometry statistics of a yarn measured from its fiber curves.

Every function takes :class:`~core.curves.Curves` (with ``ply`` and ``kind``
per curve where it matters) and, when it needs the yarn's frame, the
:class:`~core.model.YarnParams` that claim to describe it. They serve to
compare generated yarns with the authors' (tests) and to report how well a
fitted model reproduces its input.

The *untwisted ply frame* of ply i undoes Eq. 4: a point is rotated about z
by ``-2 pi z / alpha_ply``, the ply centre ``c_i`` is subtracted, and the
offset is expressed along the tangent and inward radial axes of ``c_i``
(the frame of :mod:`core.generate.plying`) divided by ``e_X`` and ``e_Y``:
regular fibers of a yarn that follows ``params`` then lie in the unit disc
(up to the optional perturbation, at most 12.5 %).
"""

from __future__ import annotations

import math

import numpy as np

from core.curves import HAIR, REGULAR, Curves
from core.errors import FormatError
from core.model import Sample, YarnParams

__all__ = ["label_authors_order", "untwisted", "radial_profile", "bounding_radius", "hair_lengths",
           "hair_count", "loop_count", "vertex_spacing", "measured_ply_pitch",
           "measured_fiber_pitch", "REGULAR_ENVELOPE"]

REGULAR_ENVELOPE = 1.125  # largest ply-frame radius a regular fiber reaches: R_max (1 + 0.25 / 2)


def label_authors_order(curves: Curves, params: YarnParams, sample: Sample | None = None) -> Curves:
    """``curves`` with ``ply`` and ``kind`` set from the authors' output order.

    Per ply: ``m`` regular fibers, then that ply's hairs; every ply has the
    same number of hairs. Regular fibers must all have the same vertex count
    (``sample.steps`` when a sample is given).

    Parameters
    ----------
    curves : Curves
        The curves of the authors' generator, in its output order.
    params : YarnParams
        The parameters they were generated from (K, m).
    sample : Sample, optional
        The sample they were generated for.

    Returns
    -------
    Curves
        The same curves, labelled.
    """
    k, m, total = params.plies, params.fibers_per_ply, len(curves)
    if total < k * m or (total - k * m) % k:
        raise FormatError(f"{total} curves cannot be {k} plies of {m} regular fibers plus an equal "
                          f"number of hairs each")
    hairs = (total - k * m) // k
    kind = np.tile(np.concatenate([np.full(m, REGULAR), np.full(hairs, HAIR)]), k).astype(np.uint8)
    ply = np.repeat(np.arange(k), m + hairs).astype(np.int16)
    reg = curves.counts[kind == REGULAR]
    want = sample.steps if sample is not None else reg[0]
    if np.any(reg != want):
        raise FormatError(f"regular fibers should all have {want} vertices; found "
                          f"{sorted(set(reg.tolist()))[:5]}")
    return Curves(curves.points, curves.offsets, curves.closed, ply, kind)


def _point_labels(curves: Curves) -> tuple[np.ndarray, np.ndarray]:
    if curves.ply is None or curves.kind is None:
        raise ValueError("these curves carry no ply / kind labels (see label_authors_order)")
    return np.repeat(curves.ply, curves.counts), np.repeat(curves.kind, curves.counts)


def untwisted(points: np.ndarray, params: YarnParams, ply: int) -> np.ndarray:
    """(u, v, z) of ``points`` in the untwisted frame of ``ply``: u tangent / e_X, v inward / e_Y.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        Yarn-frame points.
    params : YarnParams
        The yarn (K, R_ply, alpha_ply, e_X, e_Y).
    ply : int
        The ply.

    Returns
    -------
    ndarray, shape (n, 3)
        The points in the ply's frame, in units of its ellipse.
    """
    z = points[:, 2]
    om = -2.0 * math.pi * z / params.ply_pitch
    c, s = np.cos(om), np.sin(om)
    x = c * points[:, 0] - s * points[:, 1]
    y = s * points[:, 0] + c * points[:, 1]
    phi = 2.0 * math.pi * ply / params.plies
    d = np.array([math.cos(phi), math.sin(phi)])
    x = x - 0.5 * params.ply_radius * d[0]
    y = y - 0.5 * params.ply_radius * d[1]
    u = (-d[1] * x + d[0] * y) / params.ellipse_x
    v = -(d[0] * x + d[1] * y) / params.ellipse_y
    return np.stack([u, v, z], axis=1)


def radial_profile(curves: Curves, params: YarnParams, ply: int) -> np.ndarray:
    """Ply-frame radii ``sqrt(u^2 + v^2)`` of every regular-fiber vertex of ``ply``.

    Parameters
    ----------
    curves : Curves
        Labelled curves (``ply``, ``kind``).
    params : YarnParams
        The yarn.
    ply : int
        The ply.

    Returns
    -------
    ndarray
        One radius per vertex, in units of the ply ellipse.
    """
    pply, pkind = _point_labels(curves)
    sel = (pply == ply) & (pkind == REGULAR)
    uvz = untwisted(curves.points[sel], params, ply)
    return np.hypot(uvz[:, 0], uvz[:, 1])


def bounding_radius(curves: Curves, with_flyaways: bool = True) -> float:
    """Largest distance of a vertex from the yarn axis; hairs left out when ``with_flyaways`` is false.

    Loops are regular fibers pulled out, so they count in both.

    Parameters
    ----------
    curves : Curves
        Labelled curves.
    with_flyaways : bool
        Count the hairs.

    Returns
    -------
    float
        The radius; 0 for no vertices.
    """
    pts = curves.points
    if not with_flyaways:
        _, pkind = _point_labels(curves)
        pts = pts[pkind == REGULAR]
    return float(np.hypot(pts[:, 0], pts[:, 1]).max()) if len(pts) else 0.0


def hair_count(curves: Curves) -> np.ndarray:
    """Number of hair curves of each ply.

    Parameters
    ----------
    curves : Curves
        Labelled curves.

    Returns
    -------
    ndarray of int
        One count per ply.
    """
    sel = curves.kind == HAIR
    return np.bincount(curves.ply[sel], minlength=int(curves.ply.max()) + 1 if len(curves) else 0)


def _arc_lengths(curves: Curves) -> np.ndarray:
    seg = np.linalg.norm(np.diff(curves.points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    first, last = curves.offsets[:-1], np.maximum(curves.offsets[1:] - 1, curves.offsets[:-1])
    return cum[last] - cum[first]


def hair_lengths(curves: Curves) -> np.ndarray:
    """Polyline length of every hair.

    Parameters
    ----------
    curves : Curves
        Labelled curves.

    Returns
    -------
    ndarray
        One length per hair curve.
    """
    return _arc_lengths(curves)[curves.kind == HAIR]


def vertex_spacing(curves: Curves) -> float:
    """Mean distance between consecutive vertices of the regular fibers.

    Parameters
    ----------
    curves : Curves
        Labelled curves.

    Returns
    -------
    float
        The mean spacing.
    """
    sel = curves.kind == REGULAR
    lengths = _arc_lengths(curves)[sel]
    return float(lengths.sum() / np.maximum(curves.counts[sel] - 1, 0).sum())


def loop_count(curves: Curves, params: YarnParams, envelope: float = REGULAR_ENVELOPE) -> int:
    """Excursions of regular fibers beyond the regular envelope of their ply (loop flyaways).

    An excursion is a maximal run of consecutive vertices of one fiber whose
    ply-frame radius exceeds ``envelope`` (in units of the ply ellipse).

    Parameters
    ----------
    curves : Curves
        Labelled curves.
    params : YarnParams
        The yarn.
    envelope : float
        The envelope's radius.

    Returns
    -------
    int
        The number of excursions.
    """
    total = 0
    for ply in range(params.plies):
        sel = (curves.kind == REGULAR) & (curves.ply == ply)
        sub = curves.select(sel)
        uvz = untwisted(sub.points, params, ply)
        out = np.hypot(uvz[:, 0], uvz[:, 1]) > envelope
        starts = out.copy()
        starts[1:] &= ~out[:-1]
        starts[sub.offsets[:-1][sub.counts > 0]] = out[sub.offsets[:-1][sub.counts > 0]]
        total += int(starts.sum())
    return total


def _slope(z: np.ndarray, angle: np.ndarray) -> float:
    zc = z - z.mean()
    return float((zc * (angle - angle.mean())).sum() / (zc * zc).sum())


def measured_ply_pitch(curves: Curves, params: YarnParams) -> float:
    """Ply twist pitch alpha_ply (signed) measured from the geometry (Eq. 5).

    Regular-fiber vertices of each ply are binned in z-slices of the mean
    vertex spacing along z; the angle of each slice's centroid about the yarn
    axis is unwrapped and fitted linearly against z; the slopes of the plies
    are averaged.

    Parameters
    ----------
    curves : Curves
        Labelled curves.
    params : YarnParams
        The yarn (K).

    Returns
    -------
    float
        2 pi / slope.
    """
    pply, pkind = _point_labels(curves)
    slopes = []
    for ply in range(params.plies):
        pts = curves.points[(pply == ply) & (pkind == REGULAR)]
        z = pts[:, 2]
        dz = np.median(np.abs(np.diff(z)))
        bins = np.floor((z - z.min()) / dz + 0.5).astype(np.int64)
        w = np.bincount(bins)
        ok = w > 0
        cx = np.bincount(bins, pts[:, 0])[ok] / w[ok]
        cy = np.bincount(bins, pts[:, 1])[ok] / w[ok]
        cz = np.bincount(bins, z)[ok] / w[ok]
        slopes.append(_slope(cz, np.unwrap(np.arctan2(cy, cx))))
    return 2.0 * math.pi / float(np.mean(slopes))


def measured_fiber_pitch(curves: Curves, params: YarnParams) -> float:
    """Fiber twist pitch alpha (signed) inside the plies, measured from the geometry (Eq. 2).

    Each regular fiber's angle in its untwisted ply frame is unwrapped along
    the fiber and fitted linearly against z.

    Parameters
    ----------
    curves : Curves
        Labelled curves.
    params : YarnParams
        The yarn.

    Returns
    -------
    float
        2 pi / (median slope).
    """
    slopes = []
    for ply in range(params.plies):
        sub = curves.select((curves.kind == REGULAR) & (curves.ply == ply))
        uvz = untwisted(sub.points, params, ply)
        ang = np.arctan2(uvz[:, 1], uvz[:, 0])
        for a, b in zip(sub.offsets[:-1], sub.offsets[1:]):
            if b - a >= 3:
                slopes.append(_slope(uvz[a:b, 2], np.unwrap(ang[a:b])))
    return 2.0 * math.pi / float(np.median(slopes))
