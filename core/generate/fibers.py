"""Regular fibers inside a ply: twist (Eq. 2) and migration (Eq. 3).

Fiber ``f`` of ply ``i`` has a base radius ``R`` (Algorithm 2), a twist
offset ``theta_i`` and a migration phase ``theta_i0``, both uniform on
[0, 2 pi). Its vertex ``k`` sits at ``z_k = spacing (k - n/2)`` with fiber
angle ``theta_k = 2 pi z_k / alpha`` (signed pitch) and relative radius

    r_k = R [R_min + (R_max - R_min) (cos(s theta_k + theta_i0) + 1) / 2]      (Eq. 3)

so that its ply-local point is ``b r_k (cos(theta_k + theta_i), sin(theta_k + theta_i), z_k)``
with ``b = sqrt(e_X e_Y)`` (Eq. 2). Angle sums are evaluated with the addition
formulas from per-vertex tables (``cos theta_k``, ``cos s theta_k``, ...) shared
by all fibers, which is what makes a vertex cost a few multiplications.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.generate.density import draw_base_radii
from core.generate.random import STREAM_ANGLES, stream_key, uniform

__all__ = ["FiberBase", "draw_fibers", "z_at", "fill_z_table", "relative_radius_at"]

TWO_PI = 2.0 * math.pi


class FiberBase:
    """Per-fiber draws of every regular fiber, indexed ``g = ply * m + f``.

    Attributes are float64 arrays: ``radius`` (R), ``theta`` (theta_i),
    ``phase`` (theta_i0) and their cosines and sines.
    """

    def __init__(self, radius: np.ndarray, theta: np.ndarray, phase: np.ndarray) -> None:
        self.radius = radius
        self.theta = theta
        self.phase = phase
        self.cos_theta = np.cos(theta)
        self.sin_theta = np.sin(theta)
        self.cos_phase = np.cos(phase)
        self.sin_phase = np.sin(phase)


@njit(cache=True)
def _draw_angles(seed, ply, m):
    theta = np.empty(m)
    phase = np.empty(m)
    for f in range(m):
        key = stream_key(seed, STREAM_ANGLES, ply, f)
        theta[f] = TWO_PI * uniform(key, 0)
        phase[f] = TWO_PI * uniform(key, 1)
    return theta, phase


def draw_fibers(params, seed: int) -> FiberBase:
    """Algorithm 1 step 1 for every fiber of every ply: R (Alg. 2), theta_i, theta_i0.

    Parameters
    ----------
    params : YarnParams
        The yarn (K, m, epsilon, beta).
    seed : int
        The yarn's seed.

    Returns
    -------
    FiberBase
        The draws, indexed ``g = ply * m + f``.
    """
    radius, theta, phase = [], [], []
    for ply in range(params.plies):
        radius.append(draw_base_radii(seed, ply, params.fibers_per_ply, params.density_epsilon,
                                      params.density_beta))
        t, p = _draw_angles(seed, ply, params.fibers_per_ply)
        theta.append(t)
        phase.append(p)
    return FiberBase(np.concatenate(radius), np.concatenate(theta), np.concatenate(phase))


@njit(cache=True)
def z_at(k, n, spacing):
    """z of vertex k of a regular fiber of n vertices: spacing (k - n/2).

    Parameters
    ----------
    k : int
        The vertex.
    n : int
        Vertices per regular fiber.
    spacing : float
        The vertex spacing along z.

    Returns
    -------
    float
        z.
    """
    return spacing * (k - 0.5 * n)


@njit(cache=True)
def fill_z_table(lo, hi, n, spacing, fiber_pitch, frequency, ply_pitch, table):
    """Per-vertex quantities shared by all fibers, for vertices lo .. hi-1.

    Parameters
    ----------
    lo, hi : int
        The vertex range.
    n : int
        Vertices per regular fiber.
    spacing : float
        The vertex spacing along z.
    fiber_pitch : float
        alpha (Eq. 2).
    frequency : float
        s (Eq. 3).
    ply_pitch : float
        alpha_ply (Eq. 4).
    table : ndarray, shape (7, hi - lo)
        Filled in place, by rows: z, cos/sin theta_k (Eq. 2), cos/sin of
        s theta_k (Eq. 3), cos/sin of the ply rotation 2 pi z / alpha_ply (Eq. 4).
    """
    for j in range(hi - lo):
        z = z_at(lo + j, n, spacing)
        th = TWO_PI * z / fiber_pitch
        om = TWO_PI * z / ply_pitch
        table[0, j] = z
        table[1, j] = math.cos(th)
        table[2, j] = math.sin(th)
        table[3, j] = math.cos(frequency * th)
        table[4, j] = math.sin(frequency * th)
        table[5, j] = math.cos(om)
        table[6, j] = math.sin(om)


@njit(cache=True)
def relative_radius(base, r_min, r_max, cos_s, sin_s, cos_phase, sin_phase):
    """Eq. 3 from cos/sin of s theta_k and of theta_i0."""
    c = cos_s * cos_phase - sin_s * sin_phase
    return base * (r_min + (r_max - r_min) * 0.5 * (c + 1.0))


@njit(cache=True)
def relative_radius_at(k, n, spacing, fiber_pitch, frequency, base, r_min, r_max,
                       cos_phase, sin_phase):
    """Eq. 3 at vertex k, computed exactly as the vertex kernel computes it.

    Parameters
    ----------
    k : int
        The vertex.
    n : int
        Vertices per regular fiber.
    spacing : float
        The vertex spacing along z.
    fiber_pitch : float
        alpha (Eq. 2).
    frequency : float
        s (Eq. 3).
    base : float
        The fiber's base radius R_i.
    r_min, r_max : float
        R_min, R_max (Eq. 3).
    cos_phase, sin_phase : float
        cos and sin of the fiber's theta_i0.

    Returns
    -------
    float
        R_i(theta_k), relative to the ply's radius.
    """
    th = TWO_PI * z_at(k, n, spacing) / fiber_pitch
    return relative_radius(base, r_min, r_max, math.cos(frequency * th), math.sin(frequency * th),
                           cos_phase, sin_phase)
