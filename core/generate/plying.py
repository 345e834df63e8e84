"""Rolling the plies into a yarn (Eq. 4, Algorithm 1 step 6).

Ply ``i`` of ``K`` is centred at ``c_i = (R_ply / 2)(cos phi_i, sin phi_i)``,
``phi_i = 2 pi i / K``. A ply-local point (x, y, z) (fibers laid out in the
circle of radius ``b = sqrt(e_X e_Y)``) is divided by ``b``, its x scaled by
``e_X`` along the tangent ``(-sin phi_i, cos phi_i)`` and its y by ``e_Y``
along the inward radial axis ``-(cos phi_i, sin phi_i)`` (the ellipse is the
scaled circle turned by ``phi_i + pi/2``, a rotation, so the handedness of the
fiber twist is kept), offset by ``c_i``, and the cross-section is rotated
about z by ``2 pi z / alpha_ply`` (signed pitch).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

__all__ = ["ply_frames", "roll"]


@functools.lru_cache(maxsize=256)
def ply_frames(params) -> np.ndarray:
    """Per ply, the frame that rolls it into the yarn (see the module notes); made once per distinct
    ``params`` (every yarn plan of them shares the array, which nothing writes).

    Parameters
    ----------
    params : YarnParams
        The yarn (K, R_ply, e_X, e_Y).

    Returns
    -------
    ndarray, shape (K, 6)
        Per ply: (c_x, c_y, e_X t_x / b, e_X t_y / b, -e_Y d_x / b, -e_Y d_y / b).
    """
    k = params.plies
    phi = 2.0 * math.pi * np.arange(k) / k
    c, s = np.cos(phi), np.sin(phi)
    b = params.balanced_radius
    ex, ey = params.ellipse_x / b, params.ellipse_y / b
    half = 0.5 * params.ply_radius
    return np.stack([half * c, half * s, -ex * s, ex * c, -ey * c, -ey * s], axis=1)


@njit(cache=True)
def roll(frame, x, y, cos_om, sin_om):
    """The yarn-space (X, Y) of ply-local (x, y) given the ply rotation cos/sin at this z.

    Parameters
    ----------
    frame : ndarray, shape (6,)
        The ply's row of :func:`ply_frames`.
    x, y : float
        The ply-local point, in the circle of radius b.
    cos_om, sin_om : float
        cos and sin of the ply rotation 2 pi z / alpha_ply.

    Returns
    -------
    tuple of float
        (X, Y).
    """
    px = frame[0] + x * frame[2] + y * frame[4]
    py = frame[1] + x * frame[3] + y * frame[5]
    return cos_om * px - sin_om * py, sin_om * px + cos_om * py
