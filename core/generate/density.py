"""Cross-sectional fiber density (Eq. 1) and the rejection sampler of Algorithm 2."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.generate.random import STREAM_RADIUS, stream_key, uniform

__all__ = ["fiber_density", "draw_base_radius", "draw_base_radii", "MAX_REJECTIONS"]

MAX_REJECTIONS = 100_000  # p(R) >= epsilon and p(0) = 1 - epsilon >= 1/2: never reached in practice


@njit(cache=True)
def fiber_density(r, epsilon, beta):
    """Eq. 1 with R_max = 1: p(R) = (1 - 2 eps) ((e - e^R) / (e - 1))^beta + eps.

    Parameters
    ----------
    r : float
        The radius R, in [0, 1].
    epsilon, beta : float
        Eq. 1's epsilon and beta.

    Returns
    -------
    float
        p(R).
    """
    return (1.0 - 2.0 * epsilon) * ((math.e - math.exp(r)) / (math.e - 1.0)) ** beta + epsilon


@njit(cache=True)
def draw_base_radius(seed, ply, fiber, epsilon, beta):
    """Algorithm 2: R = sqrt(u1) (uniform in the unit disc), accepted when u2 < p(R).

    Attempt ``a`` uses draws ``2a`` and ``2a + 1`` of the fiber's own family,
    so the result depends only on (seed, ply, fiber).

    Parameters
    ----------
    seed : int
        The yarn's seed.
    ply, fiber : int
        The fiber's ply and index in it.
    epsilon, beta : float
        Eq. 1's epsilon and beta.

    Returns
    -------
    float
        The base radius R.
    """
    key = stream_key(seed, STREAM_RADIUS, ply, fiber)
    for a in range(MAX_REJECTIONS):
        r = math.sqrt(uniform(key, 2 * a))
        if uniform(key, 2 * a + 1) < fiber_density(r, epsilon, beta):
            return r
    return math.sqrt(uniform(key, 0))


@njit(cache=True)
def draw_base_radii(seed, ply, m, epsilon, beta):
    """The base radii R of the m fibers of one ply (Algorithm 2).

    Parameters
    ----------
    seed : int
        The yarn's seed.
    ply : int
        The ply.
    m : int
        Fibers per ply.
    epsilon, beta : float
        Eq. 1's epsilon and beta.

    Returns
    -------
    ndarray
        R of fibers 0 .. m-1.
    """
    out = np.empty(m)
    for f in range(m):
        out[f] = draw_base_radius(seed, ply, f, epsilon, beta)
    return out
