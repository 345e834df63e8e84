"""Stage "axis": find the straight yarn axis and express the fibers in its frame.

The measured yarn may lie along any straight line. The axis is the line
through the centroids of thin slabs cut across the yarn: for ``K >= 2``
identical, evenly spread plies the centroid of every cross-section lies on
the axis, so a least-squares line through the slab centroids is the axis,
unaffected by how the plies twist. Curves far from the yarn (dust) are set
aside before the fit so that they cannot pull the line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.curves import Curves
from core.errors import FitError

__all__ = ["YarnAxis", "fiber_direction", "fit_axis", "to_axis_frame"]

_DUST_FACTOR = 4.0  # a curve whose closest vertex lies beyond 4 median radii is dust
_APART = 1.2  # the direction tensor's axis eigenvalue over the next, and the two across, told apart


@dataclass(frozen=True)
class YarnAxis:
    """A straight yarn axis and the frame it defines.

    ``rotation`` has the frame's unit x, y, z axes as rows (z along the
    yarn); a world point ``p`` has frame coordinates ``rotation @ (p - origin)``,
    with ``origin`` the axis point halfway along the yarn. ``length`` is the
    yarn's extent along the axis, ``inliers`` marks the curves kept (not dust),
    ``tilt`` is the angle between the axis and world z in radians.
    """

    origin: np.ndarray
    rotation: np.ndarray
    length: float
    median_radius: float
    inliers: np.ndarray
    tilt: float

    def to_frame(self, points: np.ndarray) -> np.ndarray:
        """World points in the axis frame: ``rotation @ (p - origin)``.

        Parameters
        ----------
        points : ndarray, shape (n, 3)
            World coordinates.

        Returns
        -------
        ndarray, shape (n, 3)
            The same points with z along the yarn, centred on its middle.
        """
        return (np.asarray(points, dtype=np.float64) - self.origin) @ self.rotation.T


def _rotation_to_z(direction: np.ndarray) -> np.ndarray:
    """The smallest rotation taking ``direction`` to +z, as a matrix with frame axes as rows."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(d, z)
    c = float(d @ z)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _curve_min(values: np.ndarray, curves: Curves) -> np.ndarray:
    out = np.full(len(curves), np.inf)
    nonempty = curves.counts > 0
    out[nonempty] = np.minimum.reduceat(values, curves.offsets[:-1][nonempty])
    return out


def fiber_direction(fibers: Curves) -> np.ndarray:
    """The direction the fibers run in: the leading eigenvector of their segments' direction tensor.

    A yarn's fibers wind about its axis at helix angles well under 45 degrees,
    so the length-weighted mean of ``t t^T`` over the unit segment directions
    ``t`` has the axis as its leading eigenvector however short the sample is;
    the shape of the point cloud shows the axis only on samples longer than
    they are wide. Segments are taken between vertices two spacings apart, so
    that voxel-snapped or jittered vertices do not scatter them.

    Parameters
    ----------
    fibers : Curves
        The measured curves.

    Returns
    -------
    ndarray, shape (3,)
        The unit direction.

    Raises
    ------
    FitError
        When the fibers run in no common direction.
    """
    seg = fibers.segment_ids()
    pts = fibers.points
    d = (pts[2:] - pts[:-2])[seg[2:] == seg[:-2]]
    norm = np.linalg.norm(d, axis=1)
    w = d[norm > 0] / np.sqrt(norm[norm > 0])[:, None]   # w w^T = |d| t t^T
    if len(w) < 3:
        raise FitError("no yarn found: the fibers have too few vertices to show a direction")
    evals, evecs = np.linalg.eigh(w.T @ w)
    # fibers at a helix angle a about the axis, at every angle about it, give it cos^2 a and each
    # direction across sin^2 a / 2: twice the others under 45 degrees, and over it (plies of a
    # wide yarn turning steeply) still apart from the two across, which are alike
    winding = evals[-1] >= _APART * evals[-2] and evals[-2] <= _APART * evals[-3]
    if evals[-1] < 2.0 * evals[-2] and not winding:
        raise FitError("no yarn found: the fiber points are not elongated along any axis and the "
                       "fibers run in no common direction")
    return evecs[:, -1]


def fit_axis(fibers: Curves, slabs: int = 64, iterations: int = 3) -> YarnAxis:
    """Estimate the yarn axis of ``fibers`` (any orientation) and the curves that are dust.

    Parameters
    ----------
    fibers : Curves
        All measured curves, world coordinates.
    slabs : int
        Number of slabs across the yarn whose centroids the axis line is fitted to.
    iterations : int
        Rounds of (set dust aside, refit the line).

    Returns
    -------
    YarnAxis
        The axis line, its frame, the yarn's length along it and the curves kept.

    Raises
    ------
    FitError
        When there are no points, or nothing elongated enough to be a yarn.
    """
    pts = fibers.points
    if len(pts) < 10 or not np.all(np.isfinite(pts)):
        raise FitError("the fibers hold no usable points" if len(pts) < 10
                       else "the fibers contain NaN or infinite coordinates")
    seg = fibers.segment_ids()
    centre = np.median(pts, axis=0)
    sub = pts[:: max(1, len(pts) // 200_000)] - centre
    evals, evecs = np.linalg.eigh(sub.T @ sub / len(sub))
    direction = evecs[:, -1]
    if evals[-1] < 4.0 * evals[-2]:
        # a sample shorter than it is wide: the fibers still run along the yarn
        direction = fiber_direction(fibers)
    if direction[2] < 0:
        direction = -direction
    inliers = np.ones(len(fibers), bool)
    for _ in range(iterations):
        rot = _rotation_to_z(direction)
        local = (pts - centre) @ rot.T
        dist = np.hypot(local[:, 0], local[:, 1])
        keep_pts = inliers[seg]
        r_med = float(np.median(dist[keep_pts]))
        inliers = _curve_min(dist, fibers) <= _DUST_FACTOR * max(r_med, 1e-12)
        keep_pts = inliers[seg]
        t = local[keep_pts, 2]
        edges = np.linspace(t.min(), t.max(), slabs + 1)
        idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, slabs - 1)
        counts = np.bincount(idx, minlength=slabs)
        ok = counts > 0
        cx = np.bincount(idx, weights=local[keep_pts, 0], minlength=slabs)[ok] / counts[ok]
        cy = np.bincount(idx, weights=local[keep_pts, 1], minlength=slabs)[ok] / counts[ok]
        tc = np.bincount(idx, weights=t, minlength=slabs)[ok] / counts[ok]
        if ok.sum() < 3:
            raise FitError("no yarn found: the fibers do not extend along an axis")
        design = np.stack([np.ones_like(tc), tc], axis=1)
        (ax, bx), *_ = np.linalg.lstsq(design, cx, rcond=None)
        (ay, by), *_ = np.linalg.lstsq(design, cy, rcond=None)
        centre = centre + rot.T @ np.array([ax, ay, 0.0])
        direction = rot.T @ np.array([bx, by, 1.0])
        direction /= np.linalg.norm(direction)
    rot = _rotation_to_z(direction)
    local = (pts - centre) @ rot.T
    keep_pts = inliers[seg]
    t = local[keep_pts, 2]
    lo, hi = float(t.min()), float(t.max())
    origin = centre + rot.T @ np.array([0.0, 0.0, 0.5 * (lo + hi)])
    r_med = float(np.median(np.hypot(local[keep_pts, 0], local[keep_pts, 1])))
    if hi - lo <= 2.0 * r_med:
        raise FitError("no yarn found: the fibers are no longer than the yarn is thick")
    tilt = float(np.arccos(np.clip(direction[2], -1.0, 1.0)))
    return YarnAxis(origin=origin, rotation=rot, length=hi - lo, median_radius=r_med,
                    inliers=inliers, tilt=tilt)


def to_axis_frame(curves: Curves, axis: YarnAxis) -> Curves:
    """The same curves in the axis frame (z along the yarn, centred on its middle).

    Parameters
    ----------
    curves : Curves
        Curves in world coordinates.
    axis : YarnAxis
        The frame (:func:`fit_axis`).

    Returns
    -------
    Curves
        The curves' points moved into the frame; offsets and labels unchanged.
    """
    return Curves(axis.to_frame(curves.points), curves.offsets, curves.closed, curves.ply, curves.kind)
