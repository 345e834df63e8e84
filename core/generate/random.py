"""Counter-based random numbers: every draw is a pure function of its coordinates.

A draw is ``uniform(key, k)`` with ``key = stream_key(seed, stream, a, b)``
(for instance ``a`` = ply, ``b`` = fiber) and ``k`` a counter (the vertex
index, or an attempt number). The mixing function is splitmix64's finaliser
(Steele, Lea and Flood, 2014). Because no state is carried from one draw to
the next, any block of fibers x vertices can be computed on its own and gives
the same numbers as the whole yarn: this is what makes the generator stream
with identical output whatever the chunk size.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["mix64", "stream_key", "uniform", "uniform_pair", "check_seed",
           "STREAM_RADIUS", "STREAM_ANGLES", "STREAM_PERTURB", "STREAM_HAIR_PERTURB"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_S40 = np.uint64(40)
_LOW40 = np.uint64((1 << 40) - 1)
_TWO_M53 = 1.0 / 9007199254740992.0
_TWO_M24 = 1.0 / 16777216.0
_TWO_M40 = 1.0 / 1099511627776.0

# stream ids: one per independent family of draws
STREAM_RADIUS = 1  # Algorithm 2 rejection draws of a fiber's base radius
STREAM_ANGLES = 2  # theta_i and theta_i0 of a fiber (Eqs. 2-3)
STREAM_PERTURB = 3  # per-vertex perturbation of a regular fiber
STREAM_HAIR_PERTURB = 4  # per-vertex perturbation of a hair

MAX_SEED = (1 << 63) - 1


def check_seed(seed: int) -> int:
    """The seed as a Python int, refused when it is not an integer in [0, 2^63).

    Parameters
    ----------
    seed : int
        The seed.

    Returns
    -------
    int
        The seed.

    Raises
    ------
    ParameterError
        When it is not an integer in range.
    """
    from core.errors import ParameterError

    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ParameterError(f"seed must be an integer, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ParameterError(f"seed must be in [0, 2^63), got {seed}")
    return int(seed)


@njit(cache=True)
def mix64(x):
    """splitmix64: a bijective avalanche mix of one 64-bit word.

    Parameters
    ----------
    x : uint64
        The word.

    Returns
    -------
    uint64
        Its mix.
    """
    z = x + _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True)
def stream_key(seed, stream, a, b):
    """The key of one family of draws, e.g. (seed, STREAM_PERTURB, ply, fiber).

    Parameters
    ----------
    seed : int
        The yarn's seed.
    stream : int
        The family's stream id (``STREAM_*``).
    a, b : int
        The family's coordinates, e.g. ply and fiber.

    Returns
    -------
    uint64
        The key.
    """
    h = mix64(np.uint64(seed))
    h = mix64(h ^ np.uint64(stream))
    h = mix64(h ^ np.uint64(a))
    return mix64(h ^ np.uint64(b))


@njit(cache=True)
def uniform(key, k):
    """Draw number ``k`` of the family ``key``: uniform on [0, 1) with 53 bits.

    Parameters
    ----------
    key : uint64
        The family (:func:`stream_key`).
    k : int
        The counter.

    Returns
    -------
    float
        The draw.
    """
    return np.float64(mix64(key ^ (np.uint64(k) * _M1)) >> _S11) * _TWO_M53


@njit(cache=True)
def uniform_pair(key, k):
    """Two uniforms on [0, 1) from one hash (24 and 40 bits): event test and value.

    Parameters
    ----------
    key : uint64
        The family (:func:`stream_key`).
    k : int
        The counter.

    Returns
    -------
    tuple of float
        (test, value).
    """
    h = mix64(key ^ (np.uint64(k) * _M1))
    return np.float64(h >> _S40) * _TWO_M24, np.float64(h & _LOW40) * _TWO_M40
