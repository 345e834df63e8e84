"""Evaluate curve control polygons (BCC's ``PL``, ``C0``, ``BS``) into dense polylines.

``C0`` is the uniform Catmull-Rom spline: it passes through every control
point; segment ``P_i -> P_{i+1}`` uses ``P_{i-1} .. P_{i+2}``. An open curve
gets phantom end points reflected through its ends (``P_{-1} = 2 P_0 - P_1``),
so it starts and ends exactly at its first and last control points. ``BS``
is the uniform cubic B-spline: smooth, approximating; an open curve of
``n >= 4`` control points has ``n - 3`` segments and does not reach its end
points, a closed one has ``n`` segments. ``PL`` is returned unchanged. A
closed curve stays a closed polyline (its first point is not repeated).
Curves with too few control points for their basis (open ``BS`` below 4,
closed curves below 3) are returned as their control polygon.
"""

from __future__ import annotations

import numpy as np

from core.curves import Curves

__all__ = ["evaluate", "CURVE_TYPES"]

CURVE_TYPES = ("PL", "C0", "BS")

_CATMULL_ROM = 0.5 * np.array([[0, 2, 0, 0], [-1, 0, 1, 0], [2, -5, 4, -1], [-1, 3, -3, 1]], float)
_BSPLINE = np.array([[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], float) / 6.0


def evaluate(curves: Curves, curve_type: str, samples_per_segment: int = 8) -> Curves:
    """Polylines through ``samples_per_segment`` points per spline segment.

    Parameters
    ----------
    curves : Curves
        Control points; ``curves.closed`` marks loops.
    curve_type : {"PL", "C0", "BS"}
        Polyline (returned unchanged), Catmull-Rom or uniform cubic B-spline.
    samples_per_segment : int
        Points evaluated per segment (at ``t = j / samples``); open curves also
        get the segment end of their last segment.

    Returns
    -------
    Curves
        The evaluated polylines.
    """
    if curve_type not in CURVE_TYPES:
        raise ValueError(f"curve type must be one of {CURVE_TYPES}, not {curve_type!r}")
    s = int(samples_per_segment)
    if s < 1:
        raise ValueError("samples_per_segment must be at least 1")
    if curve_type == "PL" or len(curves) == 0:
        return curves
    n = curves.counts
    closed = curves.is_closed()
    spline = np.where(closed, n >= 3, n >= (4 if curve_type == "BS" else 2))
    if curve_type == "BS":
        n_seg = np.where(closed, n, n - 3)
    else:
        n_seg = np.where(closed, n, n - 1)
    n_seg = np.where(spline, n_seg, 0)
    # segment table: curve, local index of the segment's P_1
    seg_curve = np.repeat(np.arange(len(curves)), n_seg)
    seg_first = np.concatenate([[0], np.cumsum(n_seg)])
    local = np.arange(int(n_seg.sum())) - np.repeat(seg_first[:-1], n_seg)
    if curve_type == "BS":
        local = local + np.where(closed[seg_curve], 0, 1)
    nc = n[seg_curve]
    base = curves.offsets[:-1][seg_curve]
    k = local[:, None] + np.arange(-1, 3)[None, :]
    wrap = closed[seg_curve][:, None]
    idx = np.where(wrap, np.mod(k, nc[:, None]), np.clip(k, 0, nc[:, None] - 1))
    g = curves.points[base[:, None] + idx]                    # (S, 4, 3)
    if curve_type == "C0":
        lo = ~wrap[:, 0] & (k[:, 0] < 0)
        g[lo, 0] = 2 * g[lo, 1] - g[lo, 2]
        hi = ~wrap[:, 0] & (k[:, 3] > nc - 1)
        g[hi, 3] = 2 * g[hi, 2] - g[hi, 1]
    basis = _CATMULL_ROM if curve_type == "C0" else _BSPLINE
    t = np.arange(s) / s
    w = (t[:, None] ** np.arange(4)[None, :]) @ basis         # (s, 4)
    dense = np.einsum("jk,skd->sjd", w, g).reshape(-1, 3)
    w_end = np.ones(4) @ basis
    # assemble per curve: spline samples (+ end point when open), or the control polygon
    open_end = spline & ~closed
    out_counts = np.where(spline, n_seg * s + open_end, n)
    out_off = np.concatenate([[0], np.cumsum(out_counts)]).astype(np.int64)
    pts = np.empty((int(out_off[-1]), 3))
    # spline samples
    dense_curve = np.repeat(seg_curve, s)
    dense_rank = np.arange(len(dense)) - np.repeat(seg_first[:-1] * s, n_seg * s)
    pts[out_off[:-1][dense_curve] + dense_rank] = dense
    # end points of open splines: the last segment at t = 1
    last_seg = seg_first[1:] - 1
    ends = np.flatnonzero(open_end)
    pts[out_off[1:][ends] - 1] = w_end @ g[last_seg[ends]]
    # control polygons of curves too short for their basis
    plain = np.flatnonzero(~spline)
    if len(plain):
        cnt = n[plain]
        src = np.repeat(curves.offsets[:-1][plain], cnt) + _ranks(cnt)
        dst = np.repeat(out_off[:-1][plain], cnt) + _ranks(cnt)
        pts[dst] = curves.points[src]
    extra = {name: getattr(curves, name) for name in ("closed", "ply", "kind")
             if getattr(curves, name) is not None}
    return Curves(pts, out_off, **extra)


def _ranks(counts: np.ndarray) -> np.ndarray:
    """0..c-1 for each count c, concatenated."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.arange(int(counts.sum())) - np.repeat(starts, counts)
