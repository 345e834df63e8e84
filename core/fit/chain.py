"""Joining the pieces of broken fibers back into whole curves (before the stages of Sec. 4).

CT fiber extraction loses a fiber wherever it touches its neighbours or the
contrast drops, so one fiber comes out as several pieces (the paper's Fig. 3
input). The later stages fit one helix (Eqs. 2, 3) per curve: on a piece
shorter than a migration period, Eq. 8's free phase lets any ``R_i`` between
``r / R_max`` and ``r / R_min`` fit, a piece of a loop looks like a fiber of a
larger radius, and a hair's outer piece loses its root. Joining the pieces
first restores what the fiber shows as a whole.

Two curve ends are joined when each continues the other: the gap between
them is short (``max_gap`` times the median vertex spacing), runs along both
end tangents (within ``max_angle``), and the straight extrapolation of each
end passes the other end within ``tolerance`` times the spacing (lateral
miss). Fibers of a yarn lie a few spacings apart side by side, but a fiber
continues along its own tangent, so the lateral miss separates the true
continuation from a neighbour. Only mutual best matches are joined, so a
curve end is never claimed twice; ambiguous ends (a second candidate within
``ambiguity`` times the best miss) are left alone.

Hairs (Sec. 4.3) start at their ply's centre, so the roots of two hairs of a
ply that leave in opposite directions look like one straight fiber through
the centre; the pipeline therefore runs the joining once the ply centres are
known and forbids joins there (``apart``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from core.curves import Curves

__all__ = ["ChainResult", "join_pieces"]


@dataclass(frozen=True)
class ChainResult:
    """The joined curves, how many joins were made, and which input curves each output holds."""

    curves: Curves
    joins: int
    members: list


def _ends(curves: Curves, reach: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions and outward unit tangents of every curve's two ends (rows 2i: start, 2i+1: end)."""
    a = curves.offsets[:-1]
    b = curves.offsets[1:] - 1
    k = np.minimum(reach, b - a)
    pts = curves.points
    pos = np.empty((2 * len(a), 3))
    tan = np.empty((2 * len(a), 3))
    pos[0::2], pos[1::2] = pts[a], pts[b]
    tan[0::2] = pts[a] - pts[a + k]
    tan[1::2] = pts[b] - pts[b - k]
    norm = np.linalg.norm(tan, axis=1, keepdims=True)
    return pos, tan / np.where(norm > 0, norm, 1.0)


def _unjoined(curves: Curves) -> ChainResult:
    return ChainResult(curves, 0, [[i] for i in range(len(curves))])


def _miss(p: np.ndarray, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Distance of ``q`` from the ray ``p + t u`` (u >= 0), row by row."""
    d = q - p
    along = np.maximum(np.einsum("ij,ij->i", d, t), 0.0)
    return np.linalg.norm(d - along[:, None] * t, axis=1)


def join_pieces(curves: Curves, max_gap: float = 4.0, tolerance: float = 0.5,
                max_angle: float = 25.0, ambiguity: float = 2.0, reach: int = 3,
                apart: Callable[[np.ndarray], np.ndarray] | None = None) -> ChainResult:
    """Join curve ends that continue each other (see the module notes).

    Curves are reoriented as needed inside a chain; per-curve labels are
    dropped. Lengths are in median vertex spacings.

    Parameters
    ----------
    curves : Curves
        The curves, any order and direction.
    max_gap : float
        Longest gap joined, in vertex spacings.
    tolerance : float
        Largest lateral miss of either end's extrapolation, in vertex spacings.
    max_angle : float
        Largest angle, degrees, between the gap and either end tangent.
    ambiguity : float
        An end is left alone when a second candidate misses by less than this
        many times the best.
    reach : int
        Vertices back from an end over which its tangent is taken.
    apart : callable, optional
        ``apart(points)``, an ``(N, 3)`` array of gap midpoints to a bool per
        row, marks where no join may be made.

    Returns
    -------
    ChainResult
        The joined curves, the number of joins and the input curves in each.
    """
    n = len(curves)
    if n < 2 or curves.n_points < 4:
        return _unjoined(curves)
    seg = np.diff(curves.points, axis=0)
    inner = curves.segment_ids()[1:] == curves.segment_ids()[:-1]
    spacing = float(np.median(np.linalg.norm(seg[inner], axis=1))) if inner.any() else 0.0
    if spacing <= 0:
        return _unjoined(curves)
    pos, tan = _ends(curves, reach)
    usable = np.repeat(curves.counts >= 2, 2)
    pairs = cKDTree(pos).query_pairs(max_gap * spacing, output_type="ndarray")
    if len(pairs) == 0:
        return _unjoined(curves)
    i, j = pairs[:, 0], pairs[:, 1]
    ok = (i // 2 != j // 2) & usable[i] & usable[j]
    i, j = i[ok], j[ok]
    cos = np.cos(np.radians(max_angle))
    gap = pos[j] - pos[i]
    dist = np.linalg.norm(gap, axis=1)
    unit = gap / np.where(dist > 0, dist, 1.0)[:, None]
    facing = -np.einsum("ij,ij->i", tan[i], tan[j]) >= cos
    along = (dist < 0.5 * spacing) | ((np.einsum("ij,ij->i", unit, tan[i]) >= cos)
                                      & (-np.einsum("ij,ij->i", unit, tan[j]) >= cos))
    score = 0.5 * (_miss(pos[i], tan[i], pos[j]) + _miss(pos[j], tan[j], pos[i]))
    good = facing & along
    if apart is not None and good.any():
        good[good] = ~np.asarray(apart(0.5 * (pos[i[good]] + pos[j[good]])), bool)
    i, j, score = i[good], j[good], score[good]
    # each end's best and second-best candidate score
    ends = np.concatenate([i, j])
    other = np.concatenate([j, i])
    sc = np.concatenate([score, score])
    order = np.lexsort((sc, ends))
    ends, other, sc = ends[order], other[order], sc[order]
    first = np.ones(len(ends), bool)
    first[1:] = ends[1:] != ends[:-1]
    best = np.full(2 * n, -1)
    best_score = np.full(2 * n, np.inf)
    second = np.full(2 * n, np.inf)
    best[ends[first]] = other[first]
    best_score[ends[first]] = sc[first]
    nxt = np.flatnonzero(first) + 1
    has_second = nxt < len(ends)
    has_second[has_second] &= ~first[nxt[has_second]]
    second[ends[first][has_second]] = sc[nxt[has_second]]
    e = np.arange(2 * n)
    link = (best >= 0) & (best[np.maximum(best, 0)] == e) & (best_score <= tolerance * spacing)
    clear = second > ambiguity * np.maximum(best_score, 0.05 * spacing)
    link &= clear & clear[np.maximum(best, 0)]
    partner = np.where(link, best, -1)
    return _chains(curves, partner)


def _chains(curves: Curves, partner: np.ndarray) -> ChainResult:
    """Follow the end-to-end links into chains and concatenate each chain's vertices."""
    n = len(curves)
    seen = np.zeros(n, bool)
    parts, members = [], []
    joins = 0
    for c in range(n):
        if seen[c]:
            continue
        # walk back from c's start to the chain's first curve
        head, head_end = c, 2 * c
        steps = 0
        while partner[head_end] >= 0 and steps <= n:
            nxt = partner[head_end] // 2
            if nxt == c:
                break
            head_end = partner[head_end] ^ 1
            head = nxt
            steps += 1
        # head_end is the free end of the chain's first curve: walk forward from it
        chain, pieces = [], []
        cur, entry = head, head_end
        while True:
            seen[cur] = True
            p = curves[cur]
            pieces.append(p if entry % 2 == 0 else p[::-1])
            chain.append(cur)
            out = entry ^ 1
            nxt_end = partner[out]
            if nxt_end < 0 or seen[nxt_end // 2]:
                break
            cur, entry = nxt_end // 2, nxt_end
        joins += len(chain) - 1
        parts.append(np.concatenate(pieces))
        members.append(chain)
    return ChainResult(Curves.from_list(parts), joins, members)
