"""Make clean generated fibers look like CT-derived measurements, and fake tracked ply centres.

CT fiber extraction (Section 4.1 of the paper) gives fibers broken into short
pieces with small gaps, vertices spaced unevenly and slightly off the true
fiber, a little dust far from the yarn, a few fibers lost, and curves in no
particular order or direction. :func:`degrade` applies each of these to clean
fibers (a yarn along z, as the generator makes); :func:`tracked_ply_centers`
writes the ply-centre polylines a ply tracker would give (the helices of
Eq. 5: the ply centres ``c_i`` at ``R_ply / 2`` rotated by ``2 pi z / alpha_ply``),
noisy and shorter than the fibers. Both are deterministic for a seed.

Default magnitudes, in centimetres like all shipped data: pieces average
0.3 cm (a 1 cm CT sample shows each fiber in about three pieces), one vertex
lost at every break, vertex spacing varying by ±50 % around the input's
(each curve keeping its two ends: a hair keeps its tip),
5 µm vertex noise (a third of a cotton fiber's diameter), 3 % of fibers lost,
one dust curve per 10 fibers at 2-4 bounding radii from the axis, half the
curves reversed.
"""

from __future__ import annotations

import numpy as np

from core.curves import Curves
from core.model import YarnParams

__all__ = ["degrade", "tracked_ply_centers"]


def _ranks(counts: np.ndarray) -> np.ndarray:
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.arange(int(counts.sum())) - np.repeat(starts, counts)


def _resample(curves: Curves, spacing: float, variation: float, rng: np.random.Generator) -> Curves:
    """Re-sample every curve along its arc length at spacings drawn from spacing·(1 ± variation)."""
    seg = np.linalg.norm(np.diff(curves.points, axis=0), axis=1)
    first = curves.offsets[:-1]
    # arc length per vertex, restarting at 0 on every curve
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    arc = arc - np.repeat(arc[first], curves.counts)
    length = np.zeros(len(curves))
    nonempty = curves.counts > 0
    length[nonempty] = arc[curves.offsets[1:][nonempty] - 1]
    # a global, increasing parameter: curve c occupies [base_c, base_c + length_c]
    base = np.concatenate([[0.0], np.cumsum(length + 1.0)[:-1]])
    u = arc + np.repeat(base, curves.counts)
    lo = spacing * (1.0 - variation)
    n_max = np.where(length > 0, np.ceil(length / lo).astype(np.int64) + 1, 0)
    if n_max.sum() == 0:
        return Curves(np.empty((0, 3)), np.zeros(len(curves) + 1, np.int64))
    heads = np.concatenate([[0], np.cumsum(n_max)[:-1]])
    steps = rng.uniform(lo, spacing * (1.0 + variation), int(n_max.sum()))
    steps[heads[n_max > 0]] = 0.0                        # each curve starts at arc length 0
    s = np.cumsum(steps)
    s = s - np.repeat(s[np.minimum(heads, len(s) - 1)], n_max)
    owner = np.repeat(np.arange(len(curves)), n_max)
    keep = s <= length[owner]
    s, owner = s[keep], owner[keep]
    # each curve still ends where it ended (a hair at its tip): its last vertex is its end, and
    # a drawn vertex closer than half the least spacing before it gives way
    last = np.flatnonzero(np.concatenate([owner[1:] != owner[:-1], [True]]))
    close = (length[owner[last]] - s[last] < 0.5 * lo) & (s[last] > 0)
    s, owner = np.delete(s, last[close]), np.delete(owner, last[close])
    ends = np.flatnonzero(length > 0)
    s, owner = np.concatenate([s, length[ends]]), np.concatenate([owner, ends])
    order = np.lexsort((s, owner))
    s, owner = s[order], owner[order]
    counts = np.bincount(owner, minlength=len(curves))
    x = s + base[owner]
    pts = np.column_stack([np.interp(x, u, curves.points[:, k]) for k in range(3)])
    return Curves(pts, np.concatenate([[0], np.cumsum(counts)]))


def _break(curves: Curves, piece_length: float, spacing: float, min_vertices: int,
           rng: np.random.Generator) -> Curves:
    """Cut curves at a Poisson process of mean gap ``piece_length`` along the arc; the cut vertex is lost."""
    n = curves.n_points
    p = min(1.0, spacing / piece_length)
    cut = rng.random(n) < p
    cut[curves.offsets[:-1][curves.counts > 0]] = False
    keep = ~cut
    # a new piece starts at each curve start and after each cut
    start = np.zeros(n, bool)
    start[curves.offsets[:-1][curves.counts > 0]] = True
    start[1:] |= cut[:-1]
    start &= keep
    piece = np.cumsum(start) - 1
    pts = curves.points[keep]
    piece = piece[keep]
    counts = np.bincount(piece, minlength=int(start.sum()))
    pieces = Curves(pts, np.concatenate([[0], np.cumsum(counts)]))
    return pieces.select(counts >= min_vertices)


def _dust(count: int, r_range: tuple[float, float], z_range: tuple[float, float], spacing: float,
          rng: np.random.Generator) -> Curves:
    """Short random-walk curves at a radius in ``r_range`` from the z axis."""
    if count == 0:
        return Curves(np.empty((0, 3)), np.zeros(1, np.int64))
    n = rng.integers(3, 13, count)
    r = rng.uniform(*r_range, count)
    phi = rng.uniform(0, 2 * np.pi, count)
    z = rng.uniform(*z_range, count)
    start = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    steps = rng.normal(size=(int(n.sum()), 3))
    steps *= spacing / np.linalg.norm(steps, axis=1, keepdims=True)
    steps[np.concatenate([[0], np.cumsum(n)[:-1]])] = 0.0
    walk = np.cumsum(steps, axis=0)
    walk -= np.repeat(walk[np.concatenate([[0], np.cumsum(n)[:-1]])], n, axis=0)
    return Curves(walk + np.repeat(start, n, axis=0), np.concatenate([[0], np.cumsum(n)]))


def degrade(fibers: Curves, seed: int = 0, *, piece_length: float = 0.3, jitter: float = 5e-4,
            resample: float = 0.5, spacing: float | None = None, dust: float = 0.1,
            dust_radius: tuple[float, float] = (2.0, 4.0), drop: float = 0.03, reverse: float = 0.5,
            min_vertices: int = 3, shuffle: bool = True) -> Curves:
    """CT-like fibers from clean ones (a yarn along the z axis).

    Parameters
    ----------
    fibers : Curves
        Clean fibers, e.g. from the generator.
    seed : int
        Seed of every random choice; equal seeds give equal output.
    piece_length : float
        Mean length (cm) of the pieces fibers break into (exponential gaps
        between breaks); ``inf`` keeps fibers whole. One vertex is lost at
        every break.
    jitter : float
        Standard deviation (cm) of the Gaussian noise added to each coordinate.
    resample : float
        Vertices are re-placed along each fiber at spacings drawn uniformly
        from ``spacing * (1 ± resample)``; 0 keeps them evenly spaced.
    spacing : float or None
        Mean vertex spacing (cm); None takes the input's median segment length.
    dust : float
        Dust curves per input fiber (0.1: one per ten fibers).
    dust_radius : (float, float)
        Dust lies between these multiples of the yarn's bounding radius (the
        largest distance of an input vertex from the axis).
    drop : float
        Fraction of fibers lost entirely.
    reverse : float
        Fraction of output curves whose vertex order is reversed.
    min_vertices : int
        Pieces with fewer vertices are discarded (too short to trace).
    shuffle : bool
        Put the output curves in random order.

    Returns
    -------
    Curves
        Pieces and dust, without ``ply``/``kind`` labels.
    """
    if len(fibers) == 0 or fibers.n_points == 0:
        return Curves(np.empty((0, 3)), np.zeros(1, np.int64))
    if not piece_length > 0 or (spacing is not None and not spacing > 0):
        raise ValueError("piece_length and spacing must be positive")
    if not (0 <= resample < 1 and 0 <= drop < 1 and 0 <= reverse <= 1):
        raise ValueError("resample and drop must be in [0, 1), reverse in [0, 1]")
    if jitter < 0 or dust < 0:
        raise ValueError("jitter and dust must not be negative")
    rng = np.random.default_rng(seed)
    if spacing is None:
        seg = np.linalg.norm(np.diff(fibers.points, axis=0), axis=1)
        within = np.ones(len(seg), bool)
        within[fibers.offsets[1:-1] - 1] = False
        spacing = float(np.median(seg[within])) if within.any() else 0.01
    bound = float(np.sqrt((fibers.points[:, :2] ** 2).sum(axis=1)).max())
    z_range = (float(fibers.points[:, 2].min()), float(fibers.points[:, 2].max()))

    kept = fibers.select(rng.random(len(fibers)) >= drop)
    kept = Curves(kept.points, kept.offsets)
    even = _resample(kept, spacing, resample, rng) if resample > 0 else kept
    pieces = _break(even, piece_length, spacing, min_vertices, rng) if np.isfinite(piece_length) \
        else even.select(even.counts >= min_vertices)
    pieces = Curves(pieces.points + rng.normal(0.0, jitter, pieces.points.shape) if jitter else pieces.points,
                    pieces.offsets)
    n_dust = int(rng.poisson(dust * len(fibers)))
    specks = _dust(n_dust, (dust_radius[0] * bound, dust_radius[1] * bound), z_range, spacing, rng)
    out = Curves.concat([pieces, specks])
    order = rng.permutation(len(out)) if shuffle else np.arange(len(out))
    out = out.select(order)
    flip = np.repeat(rng.random(len(out)) < reverse, out.counts)
    rank = _ranks(out.counts)
    rev = np.repeat(out.offsets[1:] - 1, out.counts) - rank
    idx = np.where(flip, rev, np.arange(out.n_points))
    return Curves(out.points[idx], out.offsets)


def tracked_ply_centers(params: YarnParams, z_range: tuple[float, float], seed: int = 0, *,
                        noise: float = 0.05, shorter_by: float = 0.15, spacing: float = 0.01) -> Curves:
    """Ply-centre polylines as a tracker would report them (Eq. 5's helices, noisy, shortened).

    Ply ``i`` is the curve ``(R_ply / 2) (cos(phi_i + 2 pi z / alpha_ply), sin(...), z)``
    with ``phi_i = 2 pi i / K`` (the generator's roll of the ply centres).

    Parameters
    ----------
    params : YarnParams
        The yarn the fibers were generated from (K, R_ply, alpha_ply).
    z_range : (float, float)
        z extent of the fibers.
    seed : int
        Random seed.
    noise : float
        Standard deviation of the noise on each coordinate, as a fraction of
        the ply-centre distance R_ply / 2.
    shorter_by : float
        Each curve covers a random sub-interval of ``z_range`` that is this
        fraction shorter (trackers lose the ends).
    spacing : float
        Vertex spacing along z (cm).
    """
    if not 0 <= shorter_by < 1:
        raise ValueError("shorter_by must be in [0, 1)")
    rng = np.random.default_rng(seed)
    z0, z1 = z_range
    span = (z1 - z0) * (1.0 - shorter_by)
    rho = params.ply_radius / 2.0
    curves = []
    for i in range(params.plies):
        a = z0 + rng.uniform(0, (z1 - z0) - span)
        z = np.arange(a, a + span + 0.5 * spacing, spacing)
        ang = 2 * np.pi * i / params.plies + 2 * np.pi * z / params.ply_pitch
        pts = np.column_stack([rho * np.cos(ang), rho * np.sin(ang), z])
        curves.append(pts + rng.normal(0.0, noise * rho, pts.shape))
    return Curves.from_list(curves, ply=np.arange(params.plies))
