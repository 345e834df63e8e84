"""Stage "untie": move every ply onto the z axis and measure its elliptical cross-section (Sec. 4.2).

Each vertex of a fiber of ply ``i`` is turned back by the ply's angle
``k z + theta_1 + 2 pi i / K`` and shifted by the ply centre, which leaves
it in the ply's own frame: ``X`` along the tangent (the long ellipse axis
``e_X``), ``Y`` along the radial direction, pointing from the ply centre
towards the yarn axis (the short axis ``e_Y``, Fig. 6). ``(X, Y)`` is a
proper rotation of the yarn cross-section, so twist directions measured in
the ply frame keep their sign.

The stacked cross-section (Fig. 7) samples every fiber where it crosses
``planes`` equally spaced planes ``z = const``, so that each fiber counts
by its length along z whatever its vertex spacing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.curves import Curves
from core.fit.plies import PlyHelix

__all__ = ["UntiedPlies", "untie", "plane_crossings", "fiber_count", "z_extent", "reassign_plies",
           "spans"]


@dataclass(frozen=True, eq=False)
class UntiedPlies:
    """Fibers in their ply's frame: ``curves`` hold (X, Y, z) per vertex, ``ply`` per curve."""

    curves: Curves
    ply: np.ndarray
    length: float


def untie(fibers: Curves, helix: PlyHelix, ply: np.ndarray, length: float) -> UntiedPlies:
    """The axis-frame ``fibers`` in their plies' frames (Sec. 4.2, Fig. 6).

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    helix : PlyHelix
        The ply-centre helix (Eq. 4).
    ply : ndarray of int
        Each curve's ply.
    length : float
        The sample's length along z.

    Returns
    -------
    UntiedPlies
        The curves as (X, Y, z) about their ply's centre, with their plies.
    """
    pts = helix.centered(fibers.points)
    pidx = np.asarray(ply)[fibers.segment_ids()]
    a = -helix.angle(pts[:, 2], pidx)
    c, s = np.cos(a), np.sin(a)
    u = c * pts[:, 0] - s * pts[:, 1] - helix.radius
    v = s * pts[:, 0] + c * pts[:, 1]
    local = np.stack([v, -u, pts[:, 2]], axis=1)
    return UntiedPlies(Curves(local, fibers.offsets, ply=np.asarray(ply)), np.asarray(ply), length)


def reassign_plies(fibers: Curves, helix: PlyHelix, ex: float, ey: float) -> np.ndarray:
    """The ply of every curve, by the least mean normalised squared radius ``(X/e_X)^2 + (Y/e_Y)^2``.

    Where neighbouring ellipses overlap (e_Y above R_ply / 2, common for two
    and four plies), the plain distance to the ply centre gives fibers on the
    far side of a flat ply to its neighbour; measured in the ellipse's own
    metric they go back to the ply they wind around.

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    helix : PlyHelix
        The ply-centre helix (Eq. 4).
    ex, ey : float
        The ply ellipse's semi-axes e_X, e_Y.

    Returns
    -------
    ndarray of int
        Each curve's ply.
    """
    seg = fibers.segment_ids()
    n = np.maximum(fibers.counts, 1)
    cost = np.empty((helix.plies, len(fibers)))
    for i in range(helix.plies):
        u = untie(fibers, helix, np.full(len(fibers), i, np.int16), 0.0).curves.points
        cost[i] = np.bincount(seg, (u[:, 0] / ex) ** 2 + (u[:, 1] / ey) ** 2, len(fibers)) / n
    return np.argmin(cost, axis=0).astype(np.int16)


def plane_crossings(curves: Curves, lo: float, hi: float, planes: int) -> tuple[np.ndarray, np.ndarray]:
    """Where the curves cross ``planes`` planes ``z = const`` spread over ``[lo, hi]``.

    Parameters
    ----------
    curves : Curves
        Curves, z along the yarn.
    lo, hi : float
        The z range the planes are spread over.
    planes : int
        How many planes.

    Returns
    -------
    points : ndarray, shape (n, 3)
        The crossing points (linear interpolation along each segment).
    curve : ndarray of int
        The index of the curve of each crossing.
    """
    pts = curves.points
    if len(pts) < 2:
        return np.empty((0, 3)), np.empty(0, np.int64)
    dz = (hi - lo) / planes
    seg = curves.segment_ids()
    same = seg[1:] == seg[:-1]
    a, b = pts[:-1][same], pts[1:][same]
    sid = seg[:-1][same]
    za, zb = a[:, 2], b[:, 2]
    zl, zh = np.minimum(za, zb), np.maximum(za, zb)
    j_lo = np.ceil((zl - lo) / dz - 0.5)
    j_hi = np.floor((zh - lo) / dz - 0.5)
    # half-open segments [zl, zh) so that a crossing at a shared vertex is counted once
    j_hi = np.where((lo + (j_hi + 0.5) * dz) >= zh, j_hi - 1, j_hi)
    j_lo, j_hi = np.maximum(j_lo, 0), np.minimum(j_hi, planes - 1)
    n = np.maximum(j_hi - j_lo + 1, 0).astype(np.int64)
    rep = np.repeat(np.arange(len(n)), n)
    first = np.repeat(np.cumsum(n) - n, n)
    j = j_lo[rep] + (np.arange(n.sum()) - first)
    zp = lo + (j + 0.5) * dz
    t = ((zp - za[rep]) / (zb[rep] - za[rep]))[:, None]
    return a[rep] + t * (b[rep] - a[rep]), sid[rep]


def z_extent(curves: Curves) -> np.ndarray:
    """Each curve's extent along z, max(z) - min(z).

    Parameters
    ----------
    curves : Curves
        Curves, z along the yarn.

    Returns
    -------
    ndarray
        One extent per curve.
    """
    out = np.zeros(len(curves))
    ok = curves.counts > 0
    z = curves.points[:, 2]
    starts = curves.offsets[:-1][ok]
    out[ok] = np.maximum.reduceat(z, starts) - np.minimum.reduceat(z, starts)
    return out


def spans(curves: Curves, z_range: tuple[float, float]) -> np.ndarray:
    """Each curve's length along z, counting every vertex for the spacing it stands for.

    A curve of ``n`` evenly spaced vertices stands for ``n`` spacings of
    yarn although its extent is ``n - 1``; a curve ending inside the sample
    was broken there and lost about a vertex. So each curve gets its extent
    plus half the median vertex spacing at an end on the sample's boundary
    and one spacing at an end inside it (where a piece broke off).

    Parameters
    ----------
    curves : Curves
        Curves, z along the yarn.
    z_range : tuple of float
        The sample's (z_start, z_end).

    Returns
    -------
    ndarray
        One span per curve.
    """
    ext = z_extent(curves)
    z = curves.points[:, 2]
    seg = curves.segment_ids()
    same = seg[1:] == seg[:-1]
    dz = np.abs(np.diff(z))[same]
    sp = float(np.median(dz)) if len(dz) else 0.0
    ok = curves.counts > 0
    out = ext.copy()
    for ends in (curves.offsets[:-1][ok], curves.offsets[1:][ok] - 1):
        inside = (z[ends] - z_range[0] > 1.5 * sp) & (z_range[1] - z[ends] > 1.5 * sp)
        out[ok] += np.where(inside, sp, 0.5 * sp)
    return out


def fiber_count(extent_sum: float, length: float, plies: int) -> int:
    """m: fibers per ply, from the summed z extent of the non-hair fibers (Sec. 4.2).

    The paper's ``floor(L_total / (L_ply K))`` divides arc length by the ply
    centre's length; but a fiber winds around its ply centre and is longer
    than it, so that ratio overcounts. Every regular fiber (with or without
    a loop) spans the sample along z, and pieces of a broken fiber add up to
    its span, so the summed z extents (:func:`spans`) over ``length K``
    count fibers.

    Parameters
    ----------
    extent_sum : float
        The summed spans of the non-hair, non-alien curves.
    length : float
        The total sample length L.
    plies : int
        K.

    Returns
    -------
    int
        m, rounded to the nearest integer and at least 1.
    """
    return max(1, int(round(extent_sum / (length * plies))))
