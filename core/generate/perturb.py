"""The random radial perturbation of a fiber (Algorithm 1 step 3), an option of the generator.

The authors' generator is described as applying it always, but the yarns it
wrote for this project (``tests/data/*_seed1.txt.gz``) show none: their
regular fibers follow Eq. 3 to 7 digits and their hairs are exact lines. So
:func:`core.generate.plan_yarn` applies it only when asked (``perturb=True``).

Along a curve of ``n`` vertices, each vertex ``k`` is an *event* with
probability ``p_event``; an event carries a ratio ``1 + amplitude (u - 1/2)``.
Between two consecutive events ``a < b`` the ratio is eased with a quarter
sine, ``q_a + (q_b - q_a) sin(pi/2 (k - a) / (b - a))``; before the first
event and after the last it is held; a curve without events keeps ratio 1.
The result is smoothed by three passes of the kernel [1/4 1/2 1/4], with the
end values repeated beyond the ends of the curve. The curve's x, y (regular
fibers: p = 0.9, amplitude 0.25) or r (hairs: p = 0.2, amplitude 0.1) are
multiplied by it.

Event tests and ratios are counter-based draws (:mod:`core.generate.random`),
so the ratio at vertex k needs only vertices k-3 .. k+3 and the events just
outside them: :func:`perturbation` computes any range lo .. hi-1 on its own
and gives exactly what the whole curve gives.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from core.generate.random import uniform_pair

__all__ = ["perturbation", "FIBER_EVENT", "FIBER_AMPLITUDE", "HAIR_EVENT", "HAIR_AMPLITUDE",
           "SMOOTHING_PASSES"]

FIBER_EVENT = 0.9
FIBER_AMPLITUDE = 0.25
HAIR_EVENT = 0.2
HAIR_AMPLITUDE = 0.1
SMOOTHING_PASSES = 3


@njit(cache=True)
def _next_event(key, k, n, p_event):
    """The first event index >= k, or n when there is none."""
    while k < n:
        if uniform_pair(key, k)[0] < p_event:
            return k
        k += 1
    return n


@njit(cache=True)
def _prev_event(key, k, p_event):
    """The last event index <= k, or -1 when there is none."""
    while k >= 0:
        if uniform_pair(key, k)[0] < p_event:
            return k
        k -= 1
    return -1


@njit(cache=True)
def _ratio(key, k, amplitude):
    return 1.0 + amplitude * (uniform_pair(key, k)[1] - 0.5)


@njit(cache=True)
def perturbation(key, lo, hi, n, p_event, amplitude, out):
    """Fill ``out[0 : hi - lo]`` with the smoothed ratio of vertices lo .. hi-1 of a curve of n.

    Parameters
    ----------
    key : uint64
        The curve's family of draws (:func:`core.generate.random.stream_key`).
    lo, hi : int
        The vertex range.
    n : int
        The curve's vertex count.
    p_event : float
        The probability of an event at a vertex.
    amplitude : float
        An event's ratio is ``1 + amplitude (u - 1/2)``.
    out : ndarray
        Filled in place.
    """
    a = max(lo - SMOOTHING_PASSES, 0)
    b = min(hi + SMOOTHING_PASSES, n)
    m = b - a
    buf = np.empty(m)
    prev = _prev_event(key, a - 1, p_event)
    q_prev = _ratio(key, prev, amplitude) if prev >= 0 else 1.0
    nxt = _next_event(key, a, n, p_event)
    q_next = _ratio(key, nxt, amplitude) if nxt < n else 1.0
    for j in range(m):
        k = a + j
        if k > nxt:
            prev, q_prev = nxt, q_next
            nxt = _next_event(key, k, n, p_event)
            q_next = _ratio(key, nxt, amplitude) if nxt < n else 1.0
        if k == nxt:
            buf[j] = q_next
        elif prev < 0 and nxt >= n:
            buf[j] = 1.0
        elif prev < 0:
            buf[j] = q_next
        elif nxt >= n:
            buf[j] = q_prev
        else:
            buf[j] = q_prev + (q_next - q_prev) * math.sin(0.5 * math.pi * (k - prev) / (nxt - prev))
    tmp = np.empty(m)
    for _ in range(SMOOTHING_PASSES):
        for j in range(m):
            left = buf[j - 1] if j > 0 else buf[0]
            right = buf[j + 1] if j < m - 1 else buf[m - 1]
            tmp[j] = 0.25 * left + 0.5 * buf[j] + 0.25 * right
        buf, tmp = tmp, buf
    for j in range(hi - lo):
        out[j] = buf[lo - a + j]
