"""Rotation-minimising frames along a polyline (double reflection, Wang et al. 2008).

A yarn's cross-section is carried along its centre curve by a frame
``(T, N, B)``: unit tangent, normal and binormal, ``B = T x N``. The frame
of least rotation turns about no axis along the tangent, so the yarn is not
twisted by the curve's own geometry (a Frenet frame would spin at the
torsion's rate and flip at inflections). The double reflection method
reflects the frame in the plane bisecting each chord, then in the plane
that maps the reflected tangent onto the next tangent; it is a fourth-order
approximation of the exact rotation-minimising frame.

On a closed curve the frame transported once around does not come back to
itself: it is turned about the tangent by the curve's holonomy angle
``phi``. The frame is then rotated about the tangent by ``-phi * s / L`` at
arc length ``s`` (curve length ``L``), so that it closes; the twist this adds
is spread evenly along the curve, ``-phi / L`` per unit length.

References
----------
W. Wang, B. Juettler, D. Zheng, Y. Liu, "Computation of rotation minimizing
frames", ACM Transactions on Graphics 27(1), 2008, Section 4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["Frames", "tangents", "rotation_minimising_frames", "initial_normal"]


@dataclass(frozen=True, eq=False)
class Frames:
    """Orthonormal frames at the vertices of a polyline.

    Attributes
    ----------
    tangent, normal, binormal : (M, 3) float64
        ``binormal = tangent x normal``.
    closure : float
        The holonomy angle (radians, in (-pi, pi]) spread along a closed curve;
        0 for an open curve.
    """

    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray
    closure: float = 0.0

    def __len__(self) -> int:
        return len(self.tangent)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / n


def tangents(points: np.ndarray, closed: bool = False) -> np.ndarray:
    """Unit tangents at the vertices: central differences (one-sided at the ends of an open curve).

    Parameters
    ----------
    points : ndarray, shape (M, 3)
        The polyline; a closed curve holds each vertex once.
    closed : bool
        Whether it is a loop.

    Returns
    -------
    ndarray, shape (M, 3)
        The unit tangents.
    """
    p = np.asarray(points, np.float64)
    if closed:
        d = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
    else:
        d = np.empty_like(p)
        d[1:-1] = p[2:] - p[:-2]
        d[0] = p[1] - p[0]
        d[-1] = p[-1] - p[-2]
    n = np.linalg.norm(d, axis=1)
    if np.any(n == 0):
        raise ValueError(f"the tangent at vertex {int(np.argmax(n == 0))} is undefined "
                         "(the curve turns back on itself)")
    return d / n[:, None]


def initial_normal(tangent: np.ndarray) -> np.ndarray:
    """A unit vector normal to ``tangent``: the coordinate axis least aligned with it, projected.

    For a tangent along z this is the x axis, so a straight yarn along z keeps
    its own x and y axes as normal and binormal.

    Parameters
    ----------
    tangent : ndarray, shape (3,)
        A unit tangent.

    Returns
    -------
    ndarray, shape (3,)
        The normal.
    """
    t = np.asarray(tangent, np.float64)
    e = np.zeros(3)
    e[int(np.argmin(np.abs(t)))] = 1.0
    r = e - np.dot(e, t) * t
    return r / np.linalg.norm(r)


@njit(cache=True)
def _double_reflection(x, t, r0, closed, out):
    """Transport ``r0`` from vertex 0 along the polyline; return it transported back to 0 if closed."""
    m = len(x)
    r = r0.copy()
    out[0] = r0
    steps = m if closed else m - 1
    v1 = np.empty(3)
    rl = np.empty(3)
    tl = np.empty(3)
    v2 = np.empty(3)
    for i in range(steps):
        j = i + 1 if i + 1 < m else 0
        for d in range(3):
            v1[d] = x[j, d] - x[i, d]
        c1 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
        a = 2.0 * (v1[0] * r[0] + v1[1] * r[1] + v1[2] * r[2]) / c1
        b = 2.0 * (v1[0] * t[i, 0] + v1[1] * t[i, 1] + v1[2] * t[i, 2]) / c1
        for d in range(3):
            rl[d] = r[d] - a * v1[d]
            tl[d] = t[i, d] - b * v1[d]
            v2[d] = t[j, d] - tl[d]
        c2 = v2[0] * v2[0] + v2[1] * v2[1] + v2[2] * v2[2]
        g = 0.0
        if c2 > 1e-30:
            g = 2.0 * (v2[0] * rl[0] + v2[1] * rl[1] + v2[2] * rl[2]) / c2
        # re-project onto the plane normal to t[j] and renormalise against rounding drift
        for d in range(3):
            r[d] = rl[d] - g * v2[d]
        p = r[0] * t[j, 0] + r[1] * t[j, 1] + r[2] * t[j, 2]
        for d in range(3):
            r[d] -= p * t[j, d]
        n = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
        for d in range(3):
            r[d] /= n
        if j != 0:
            out[j] = r
    return r


def rotation_minimising_frames(points: np.ndarray, closed: bool = False, tangent: np.ndarray | None = None,
                               normal: np.ndarray | None = None) -> Frames:
    """Rotation-minimising frames at the vertices of a polyline (double reflection).

    Parameters
    ----------
    points : (M, 3) float64
        The polyline; a closed curve holds each vertex once (the closing
        segment from the last vertex to the first is implied).
    closed : bool
        Spread the holonomy so the frame closes (see the module docstring).
    tangent : (M, 3) float64, optional
        Unit tangents at the vertices; default :func:`tangents`.
    normal : (3,) float64, optional
        The normal at vertex 0 (projected normal to the tangent); default
        :func:`initial_normal`.

    Returns
    -------
    Frames

    References
    ----------
    Wang et al. 2008, Algorithm "double reflection" (Section 4).
    """
    x = np.ascontiguousarray(points, np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or len(x) < (3 if closed else 2):
        raise ValueError("points must be (M, 3) with M >= 2 (M >= 3 for a closed curve)")
    t = tangents(x, closed) if tangent is None else np.ascontiguousarray(tangent, np.float64)
    r0 = initial_normal(t[0]) if normal is None else np.asarray(normal, np.float64)
    r0 = r0 - np.dot(r0, t[0]) * t[0]
    r0 = r0 / np.linalg.norm(r0)
    r = np.empty_like(x)
    back = _double_reflection(x, t, r0, closed, r)
    phi = 0.0
    if closed:
        phi = float(np.arctan2(np.dot(np.cross(r0, back), t[0]), np.dot(r0, back)))
        chord = np.linalg.norm(np.diff(np.concatenate([x, x[:1]]), axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(chord)[:-1]])
        angle = -phi * s / chord.sum()
        r = r * np.cos(angle)[:, None] + np.cross(t, r) * np.sin(angle)[:, None]
    r = _unit(r - np.sum(r * t, axis=1, keepdims=True) * t)
    return Frames(t, r, np.cross(t, r), phi)
