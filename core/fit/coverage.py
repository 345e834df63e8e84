"""How much of the yarn the scan lost: fibers followed across their gaps (for m, Sec. 4.2).

m is counted from length (Sec. 4.2: m = L_total / (L K); here the summed z
spans of the fibers, :func:`core.fit.untie.fiber_count`), so every piece
of fiber the scan lost lowers it: gaps where the tracker let go of a fiber
and found it again later, pieces lost where fibers crowd, pieces too short
to keep, ends cut off by an oblique cut. On a tracker's output 15-40 % of
the length can be missing, and m comes out that much short. The join stage
(:mod:`core.fit.chain`) bridges only gaps of a few vertex spacings.

What the scan keeps tells where the rest went. In its ply's frame turning
with the fiber twist q (Eq. 2), a regular fiber stands still at its own
angle theta_i: only its radius moves, with migration (Eq. 3). Two pieces of
one ply at the same angle, one beginning after the other ends, at radii
migration can join over the gap, are one fiber with a gap between them
(:func:`follow_fibers` links them, cheapest pairs first). A fiber so
followed covers the sample from its first piece to its last; regular
fibers run through the sample, so where nothing anywhere beyond a
fiber's last piece could carry it on, it lost its rest up to the sample's
end. :func:`lost_share` counts the fibers so followed at cross-sections
through the middle of the sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from core.curves import Curves
from core.fit.classify import REGULAR
from core.fit.untie import spans

__all__ = ["Coverage", "follow_fibers", "followed_spans", "linked_fibers", "lost_share",
           "regular_lost_share"]

_ANGLE_TOLERANCE = 0.06   # tangential miss allowed between two pieces of a fiber, in ply semi-axes
_RADIAL_TOLERANCE = 0.06  # radial miss allowed across no gap, in ply semi-axes
_RADIAL_RATE = 0.3        # radial change migration allows per radian of fiber twist over a gap
_MAX_GAP_TURNS = 1.0     # the longest gap followed, in fiber turns
_CENTRAL = 0.5            # share of the sample's length, about its middle, where fibers are counted


@dataclass(frozen=True)
class Coverage:
    """What the scan kept of the regular fibers.

    ``followed`` is the number of fibers the followed pieces give at the
    sample's middle (a median over cross-sections there); ``held`` the
    number the pieces' length gives (summed spans over L); ``links`` the gaps
    bridged; ``gap_length`` the z length they bridged. ``share`` = held /
    followed, the share of the fibers' length the scan kept (1 when nothing
    is missing).
    """

    followed: float
    held: float
    links: int
    gap_length: float

    @property
    def share(self) -> float:
        """held / followed, at most 1."""
        return float(min(1.0, self.held / self.followed)) if self.followed > 0 else 1.0


def _ends(curves: Curves, ex: float, ey: float, q: float, reach: int = 3) -> tuple:
    """Per curve: (z start, z end, mean turning-frame angle, radius at the start, radius at the
    end, radius of the mean), in the ellipse's metric."""
    p = curves.points
    w = (p[:, 0] / ex + 1j * p[:, 1] / ey) * np.exp(-1j * q * p[:, 2])
    seg = curves.segment_ids()
    n = np.maximum(curves.counts, 1)
    mean = (np.bincount(seg, w.real, len(curves)) + 1j * np.bincount(seg, w.imag, len(curves))) / n
    z = p[:, 2]
    first, last = curves.offsets[:-1], curves.offsets[1:] - 1
    flip = z[last] < z[first]   # curves run either way: order each by z
    lo, hi = np.where(flip, last, first), np.where(flip, first, last)
    k = np.minimum(reach, curves.counts - 1)
    step = np.where(flip, -1, 1)
    r_lo = np.abs(0.5 * (w[lo] + w[lo + step * k]))
    r_hi = np.abs(0.5 * (w[hi] + w[hi - step * k]))
    return z[lo], z[hi], np.angle(mean), r_lo, r_hi, np.abs(mean)


def _pairs(curves: Curves, ply: np.ndarray, ex: float, ey: float, q: float, migration_min: float,
           max_gap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i, j, cost) of every pair where curve j may carry curve i on across a gap up to ``max_gap``
    (:func:`follow_fibers`' tolerances)."""
    z0, z1, ang, r0, r1, r_mean = _ends(curves, ex, ey, q)
    dz = np.abs(np.diff(curves.points[:, 2]))
    spacing = float(np.median(dz)) if len(dz) else 0.0
    arc = np.maximum(r_mean, 0.25)
    # candidate pairs: angles within the largest tolerance, as chords of the unit circle
    unit = np.column_stack([np.cos(ang), np.sin(ang), 1e3 * np.asarray(ply, np.float64)])
    pairs = cKDTree(unit).query_pairs(_ANGLE_TOLERANCE / 0.25, output_type="ndarray")
    if len(pairs) == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0)
    a = np.concatenate([pairs[:, 0], pairs[:, 1]])
    b = np.concatenate([pairs[:, 1], pairs[:, 0]])
    gap = z0[b] - z1[a]
    ok = (gap >= -2.0 * spacing) & (gap <= max_gap)
    a, b, gap = a[ok], b[ok], np.maximum(gap[ok], 0.0)
    tangential = np.abs(np.angle(np.exp(1j * (ang[a] - ang[b])))) * np.minimum(arc[a], arc[b])
    radial = np.abs(r1[a] - r0[b])
    # migration (Eq. 3) moves a radius between R_min and 1 times the fiber's R_i, at a rate of at
    # most about _RADIAL_RATE per radian of twist
    swing = (1.0 - migration_min) * np.maximum(r1[a], r0[b])
    allowed = _RADIAL_TOLERANCE + np.minimum(_RADIAL_RATE * abs(q) * gap, swing)
    ok = (tangential <= _ANGLE_TOLERANCE) & (radial <= allowed)
    scale = max_gap if np.isfinite(max_gap) else 1.0
    cost = (tangential[ok] / _ANGLE_TOLERANCE) ** 2 + (radial[ok] / allowed[ok]) ** 2 + (gap[ok] / scale) ** 2
    return a[ok], b[ok], cost


def follow_fibers(curves: Curves, ply: np.ndarray, ex: float, ey: float, q: float,
                  migration_min: float = 0.0) -> np.ndarray:
    """The curves linked into fibers across gaps: ``next[i]`` is the curve that carries curve i on
    (-1: none).

    Curve j may carry curve i on when both are of one ply, j starts at most
    ``_MAX_GAP_TURNS`` fiber turns after i ends (and not before it, but for two
    vertex spacings of overlap), their mean angles in the frame turning with
    q differ by at most ``_ANGLE_TOLERANCE`` (as an arc, radius at least a
    quarter semi-axis), and the radius at j's start is within
    ``_RADIAL_TOLERANCE`` of the radius at i's end, plus what migration can
    move it over the gap (``_RADIAL_RATE`` per radian of twist, at most
    ``1 - R_min`` of the radius). The pairs are then taken cheapest first
    (the misses relative to their tolerances and the gap relative to the
    longest, squared and summed), each end and each start once.

    Parameters
    ----------
    curves : Curves
        Curves in their ply's frame (X, Y, z) (:func:`core.fit.untie.untie`).
    ply : ndarray of int
        Each curve's ply.
    ex, ey : float
        The ply ellipse's semi-axes.
    q : float
        The fiber twist's wavenumber (Eq. 2).
    migration_min : float
        R_min of Eq. 3 (R_max = 1): how far migration moves a fiber's radius.

    Returns
    -------
    ndarray of int
        The link of every curve.
    """
    n = len(curves)
    nxt = np.full(n, -1)
    if n < 2 or q == 0:
        return nxt
    a, b, cost = _pairs(curves, ply, ex, ey, q, migration_min, _MAX_GAP_TURNS * 2.0 * np.pi / abs(q))
    taken_end = np.zeros(n, bool)
    taken_start = np.zeros(n, bool)
    for k in np.argsort(cost, kind="stable"):
        i, j = a[k], b[k]
        if not taken_end[i] and not taken_start[j]:
            nxt[i], taken_end[i], taken_start[j] = j, True, True
    return nxt


def followed_spans(curves: Curves, ply: np.ndarray, ex: float, ey: float, q: float,
                   z_range: tuple[float, float], migration_min: float = 0.0) -> tuple:
    """The z spans of the fibers the regular pieces are followed into (see :func:`lost_share`).

    Parameters
    ----------
    curves : Curves
        The regular curves in their ply's frame (hairs left out).
    ply : ndarray of int
        Each curve's ply.
    ex, ey : float
        The ply ellipse's semi-axes.
    q : float
        The fiber twist's wavenumber (Eq. 2).
    z_range : tuple of float
        The sample's (z_start, z_end).
    migration_min : float
        R_min of Eq. 3 (R_max = 1): how far migration moves a fiber's radius.

    Returns
    -------
    lo, hi : ndarray
        Where each followed fiber starts and ends along z.
    links : ndarray of int
        :func:`follow_fibers`' links.
    """
    nxt = follow_fibers(curves, ply, ex, ey, q, migration_min)
    z0, z1 = _ends(curves, ex, ey, q)[:2]
    a, b, _ = _pairs(curves, ply, ex, ey, q, migration_min, np.inf)
    fiber_like = z1 - z0 >= 0.25 * 2.0 * np.pi / abs(q)
    after = np.zeros(len(curves), bool)
    before = np.zeros(len(curves), bool)
    after[a], before[b] = True, True
    z0 = np.where(fiber_like & ~before, z_range[0], z0)
    z1 = np.where(fiber_like & ~after, z_range[1], z1)
    # walk every chain from a curve nothing links into; its fiber covers [first start, last end]
    fibers = linked_fibers(nxt)
    lo = np.array([z0[f[0]] for f in fibers])
    hi = np.array([z1[f].max() for f in fibers])
    return lo, hi, nxt


def linked_fibers(nxt: np.ndarray) -> list[np.ndarray]:
    """The fibers :func:`follow_fibers`' links make: each one's curves in order, from a curve nothing
    links into.

    Parameters
    ----------
    nxt : ndarray of int
        The curve that carries each curve on (-1: none).

    Returns
    -------
    list of ndarray of int
        One array of curve indices per fiber.
    """
    has_prev = np.zeros(len(nxt), bool)
    has_prev[nxt[nxt >= 0]] = True
    fibers = []
    for c in np.flatnonzero(~has_prev):
        members = [c]
        while nxt[c] >= 0 and len(members) <= len(nxt):
            c = nxt[c]
            members.append(c)
        fibers.append(np.array(members))
    return fibers


def lost_share(curves: Curves, ply: np.ndarray, ex: float, ey: float, q: float,
               z_range: tuple[float, float], migration_min: float = 0.0) -> Coverage:
    """How many fibers the regular pieces stand for, followed across their gaps, against their length.

    The pieces are linked into fibers (:func:`follow_fibers`); a fiber so
    followed covers the sample from its first piece's start to its last
    piece's end. Regular fibers run through the sample, so a fiber-like end
    (of a piece spanning a quarter of a fiber turn or more) that no curve
    anywhere beyond could carry on (by the same tolerances, with no limit on
    the gap) lost the rest of its fiber up to the sample's end, an oblique
    end cut or a run of lost pieces: its fiber covers that too
    (:func:`followed_spans`). The fibers are counted at 41 cross-sections
    over the middle ``_CENTRAL`` of the sample, and the median taken.

    Parameters
    ----------
    curves : Curves
        The regular curves in their ply's frame (hairs left out).
    ply : ndarray of int
        Each curve's ply.
    ex, ey : float
        The ply ellipse's semi-axes.
    q : float
        The fiber twist's wavenumber (Eq. 2).
    z_range : tuple of float
        The sample's (z_start, z_end).
    migration_min : float
        R_min of Eq. 3 (R_max = 1): how far migration moves a fiber's radius.

    Returns
    -------
    Coverage
        The fibers followed at the sample's middle, the fibers the pieces'
        length holds (summed :func:`core.fit.untie.spans` over L), the links
        and the gap length bridged.
    """
    length = z_range[1] - z_range[0]
    if len(curves) == 0 or length <= 0 or q == 0:
        return Coverage(0.0, 0.0, 0, 0.0)
    held = float(spans(curves, z_range).sum()) / length
    lo, hi, nxt = followed_spans(curves, ply, ex, ey, q, z_range, migration_min)
    z0, z1 = _ends(curves, ex, ey, q)[:2]
    gaps = float(np.maximum(z0[nxt[nxt >= 0]] - z1[nxt >= 0], 0.0).sum())
    mid = 0.5 * (z_range[0] + z_range[1])
    planes = mid + _CENTRAL * length * (np.linspace(0.0, 1.0, 41) - 0.5)
    counts = ((lo[None, :] <= planes[:, None]) & (hi[None, :] >= planes[:, None])).sum(axis=1)
    return Coverage(followed=float(np.median(counts)), held=held, links=int((nxt >= 0).sum()),
                    gap_length=gaps)


def regular_lost_share(untied: Curves, label: np.ndarray, whole_hairs: np.ndarray, ply: np.ndarray,
                       ex: float, ey: float, q: float, z_range: tuple[float, float],
                       migration_min: float = 0.0) -> Coverage:
    """:func:`lost_share` of a sample's regular curves: Eq. 6's, the hairs under the threshold left out.

    Parameters
    ----------
    untied : Curves
        Every curve in its ply's frame.
    label : ndarray of int8
        Each curve's class (:data:`core.fit.classify.REGULAR`, ...).
    whole_hairs : ndarray of bool
        The hairs under the threshold (:func:`core.fit.flyaways.short_hairs`).
    ply : ndarray of int
        Each curve's ply.
    ex, ey, q, z_range, migration_min
        As for :func:`lost_share`.

    Returns
    -------
    Coverage
        What :func:`lost_share` gives of the regular curves.
    """
    regular = (label == REGULAR) & ~whole_hairs
    return lost_share(untied.select(regular), ply[regular], ex, ey, q, z_range, migration_min)
