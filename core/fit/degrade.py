"""Make clean generated fibers look like CT-derived measurements, and fake tracked ply centres.

CT fiber extraction (Section 4.1 of the paper) gives fibers broken into short
pieces with small gaps, vertices spaced unevenly and slightly off the true
fiber, a little dust far from the yarn, a few fibers lost, and curves in no
particular order or direction; sometimes two fibers' pieces traced as one
(end to end), and the yarn not quite along the scanner's axis.
:func:`degrade` applies each of these to clean fibers (a yarn along z, as the
generator makes), hairs and loops broken like any fiber;
:func:`tracked_ply_centers` writes the ply-centre polylines a ply tracker
would give (the helices of Eq. 5: the ply centres ``c_i`` at ``R_ply / 2``
rotated by ``2 pi z / alpha_ply``), noisy, biased and shorter than the
fibers. Both are deterministic for a seed.

:class:`Damage` holds one setting of all of it, and :func:`damage_family`
draws settings across the range CT extraction gives (pieces of mean
0.1-1 cm, exponential or log-normal, jitter up to 5 um, tilts up to
5 degrees, ...), so that a fit can be measured on many damage models, not one.

Default magnitudes, in centimetres like all shipped data: pieces average
0.3 cm (a 1 cm CT sample shows each fiber in about three pieces), one vertex
lost at every break, vertex spacing varying by ±50 % around the input's
(each curve keeping its two ends: a hair keeps its tip),
5 µm vertex noise (a third of a cotton fiber's diameter), 3 % of fibers lost,
one dust curve per 10 fibers at 2-4 bounding radii from the axis, half the
curves reversed; no merged pieces, no tilt.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from core.curves import Curves
from core.errors import ParameterError
from core.model import YarnParams

__all__ = ["Damage", "bend", "damage_family", "degrade", "scan_damage", "short_scan_damage", "tilt",
           "tracked_ply_centers"]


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
           rng: np.random.Generator) -> tuple[Curves, np.ndarray]:
    """Cut curves at a Poisson process of mean gap ``piece_length`` along the arc; the cut vertex is lost."""
    cut = rng.random(curves.n_points) < min(1.0, spacing / piece_length)
    return _pieces(curves, cut, min_vertices)


def _pieces(curves: Curves, cut: np.ndarray, min_vertices: int) -> tuple[Curves, np.ndarray]:
    """The pieces left when the vertices ``cut`` are lost (a curve's first vertex is never cut),
    and the index of the curve each piece comes from."""
    n = curves.n_points
    cut = cut.copy()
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
    owner = np.repeat(np.arange(len(curves)), curves.counts)[start]
    return pieces.select(counts >= min_vertices), owner[counts >= min_vertices]


def _break_renewal(curves: Curves, piece_length: float, spread: float, min_vertices: int,
                   rng: np.random.Generator) -> tuple[Curves, np.ndarray]:
    """Cut curves where log-normal piece lengths (mean ``piece_length``, log-sd ``spread``) laid
    end to end along each curve's arc fall (the vertex nearest each cut is lost)."""
    seg = np.linalg.norm(np.diff(curves.points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    first = curves.offsets[:-1]
    local = arc - np.repeat(arc[np.minimum(first, len(arc) - 1)], curves.counts)
    mu = np.log(piece_length) - 0.5 * spread ** 2
    cut = np.zeros(curves.n_points, bool)
    for c in np.flatnonzero(curves.counts > 1):
        lo, hi = curves.offsets[c], curves.offsets[c + 1]
        n_draw = int(local[hi - 1] / (piece_length * np.exp(-2 * spread))) + 8
        # the first piece starts at a random point of a renewal cycle (the fiber enters the scan)
        at = np.cumsum(rng.lognormal(mu, spread, n_draw)) - rng.uniform(0, piece_length)
        at = at[(at > 0) & (at < local[hi - 1])]
        cut[lo + np.searchsorted(local[lo:hi], at).clip(1, hi - lo - 1)] = True
    return _pieces(curves, cut, min_vertices)


def _merge(curves: Curves, owner: np.ndarray, share: float, reach: float,
           rng: np.random.Generator) -> Curves:
    """Trace a ``share`` of the curves on into the piece of another fiber (``owner`` differs)
    whose start lies nearest their end, within ``reach``, end to end, as one curve."""
    if share <= 0 or len(curves) < 2:
        return curves
    starts = curves.points[curves.offsets[:-1]]
    ends = curves.points[curves.offsets[1:] - 1]
    k = min(len(curves), 16)
    dist, nearest = cKDTree(starts).query(ends, k=k)
    dist = np.where(owner[nearest] == owner[:, None], np.inf, dist.reshape(len(curves), k))
    pick = np.argmin(dist, axis=1)
    other = np.take_along_axis(nearest.reshape(len(curves), k), pick[:, None], 1)[:, 0]
    gap = dist[np.arange(len(curves)), pick]
    nxt = np.full(len(curves), -1)
    taken = np.zeros(len(curves), bool)
    for c in rng.permutation(len(curves))[: int(round(share * len(curves)))]:
        o = other[c]
        if gap[c] <= reach and not taken[c] and not taken[o] and nxt[o] != c:
            nxt[c], taken[o] = o, True
    # walk each chain from a curve nothing leads into
    order = []
    for c in np.flatnonzero(~taken):
        while c >= 0:
            order.append(c)
            c = nxt[c]
    head = ~taken[np.array(order, np.int64)]
    joined = curves.select(np.array(order, np.int64))
    chain = np.cumsum(head) - 1
    counts = np.bincount(np.repeat(chain, joined.counts), minlength=int(head.sum()))
    return Curves(joined.points, np.concatenate([[0], np.cumsum(counts)]))


def tilt(curves: Curves, degrees: float, azimuth: float) -> Curves:
    """Curves rotated about a horizontal axis through the origin (a yarn tilted in the scanner).

    Parameters
    ----------
    curves : Curves
        The curves.
    degrees : float
        The rotation angle, degrees.
    azimuth : float
        The horizontal rotation axis's angle from x, radians.

    Returns
    -------
    Curves
        The rotated curves.
    """
    if degrees == 0 or len(curves) == 0:
        return curves
    a, u = np.radians(degrees), np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    rot = np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k   # Rodrigues
    return Curves(curves.points @ rot.T, curves.offsets)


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


def bend(curves: Curves, radius: float, azimuth: float = 0.0) -> Curves:
    """Curves of a straight yarn along z laid onto a circular arc (a yarn that sags in the scanner).

    The yarn's axis, the z axis, becomes an arc of ``radius`` through the
    origin, tangent to z there, curving towards the direction ``azimuth``
    (radians from x) in the plane of that direction and z. A point at
    height z and offset (u, v) from the axis (u towards ``azimuth``, v across)
    goes to ``c(z) + u N(z) + v B``: ``c`` the arc at arc length z, ``N`` its
    in-plane normal, ``B`` the plane's normal. Lengths along the axis are kept,
    and cross-sections stay cross-sections.

    Parameters
    ----------
    curves : Curves
        Curves of a yarn along the z axis.
    radius : float
        The arc's radius (cm); ``inf`` leaves the curves straight.
    azimuth : float
        The direction the arc curves towards, radians from x.

    Returns
    -------
    Curves
        The bent curves.
    """
    if not np.isfinite(radius) or len(curves) == 0:
        return curves
    if not radius > 0:
        raise ParameterError("bend radius must be positive")
    d = np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    b = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    z_hat = np.array([0.0, 0.0, 1.0])
    p = curves.points
    u, v, a = p @ d, p @ b, p[:, 2] / radius
    centre = radius * (1.0 - np.cos(a))[:, None] * d + radius * np.sin(a)[:, None] * z_hat
    normal = np.cos(a)[:, None] * d - np.sin(a)[:, None] * z_hat
    return Curves(centre + u[:, None] * normal + v[:, None] * b, curves.offsets)


def _end_cuts(curves: Curves, degrees: float, min_vertices: int, rng: np.random.Generator) -> Curves:
    """The curves cut at each end of the sample by a plane tilted ``degrees`` from the cross-section
    (a blade not square to the yarn), each end in its own random direction; what lies beyond goes."""
    if degrees == 0 or len(curves) == 0:
        return curves
    p = curves.points
    z0, z1 = float(p[:, 2].min()), float(p[:, 2].max())
    reach = float(np.hypot(p[:, 0], p[:, 1]).max())
    slope = np.tan(np.radians(degrees))
    lost = np.zeros(len(p), bool)
    for end, sign in ((z0, 1.0), (z1, -1.0)):
        psi = rng.uniform(0, 2 * np.pi)
        lean = slope * (p[:, 0] * np.cos(psi) + p[:, 1] * np.sin(psi))
        # the plane passes the sample's end at the rim that reaches furthest in: nothing sticks out
        lost |= sign * (p[:, 2] - end) < slope * reach + lean
    return _pieces(curves, lost, min_vertices)[0]


def _drop_crowded(curves: Curves, owner: np.ndarray, share: float, spacing: float,
                  rng: np.random.Generator) -> tuple[Curves, np.ndarray]:
    """Lose pieces where fibers crowd (a tracker cannot part touching fibers): each piece is lost
    with probability ``2 share`` times its crowding rank among the pieces (0 the least crowded,
    1 the most), ``share`` of them on average. Crowding is the number of vertices (its own
    among them) within two vertex spacings of the piece's vertices, per vertex."""
    if share <= 0 or len(curves) < 2:
        return curves, owner
    pts = curves.points
    step = max(1, len(pts) // 200_000)
    tree = cKDTree(pts[::step])
    probe = np.arange(0, len(pts), step)
    near = tree.query_ball_point(pts[probe], 2.0 * spacing, return_length=True)
    seg = curves.segment_ids()
    probes = np.maximum(np.bincount(seg[probe], None, len(curves)), 1)
    crowd = np.bincount(seg[probe], near, len(curves)) / probes
    rank = np.argsort(np.argsort(crowd)) / max(len(curves) - 1, 1)
    keep = rng.random(len(curves)) >= np.minimum(2.0 * share * rank, 1.0)
    return curves.select(keep), owner[keep]


def _gaps(curves: Curves, owner: np.ndarray, gap: float, min_vertices: int,
          rng: np.random.Generator) -> tuple[Curves, np.ndarray]:
    """Lose a stretch of exponential arc length (mean ``gap``) at the start of every piece that
    follows a break of the same fiber (the tracker picks the fiber up again only after a while)."""
    if gap <= 0 or len(curves) == 0:
        return curves, owner
    follows = np.concatenate([[False], owner[1:] == owner[:-1]])
    seg = np.linalg.norm(np.diff(curves.points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    local = arc - np.repeat(arc[np.minimum(curves.offsets[:-1], len(arc) - 1)], curves.counts)
    lose = np.repeat(np.where(follows, rng.exponential(gap, len(curves)), 0.0), curves.counts)
    keep = local >= lose
    counts = np.bincount(curves.segment_ids()[keep], minlength=len(curves))
    out = Curves(curves.points[keep], np.concatenate([[0], np.cumsum(counts)]))
    ok = counts >= min_vertices
    return out.select(ok), owner[ok]


def _swap(curves: Curves, owner: np.ndarray, share: float, reach: float,
          rng: np.random.Generator) -> Curves:
    """Tracking swaps: a ``share`` of the pieces jump, at a random vertex, onto the nearest vertex
    of another fiber's piece within ``reach`` and follow that one on to its end; what each left
    behind (its own rest, the other's start) stays as pieces of their own."""
    if share <= 0 or len(curves) < 2:
        return curves
    pts, off = curves.points, curves.offsets
    seg = curves.segment_ids()
    tree = cKDTree(pts)
    parts = [curves[i] for i in range(len(curves))]
    busy = np.zeros(len(curves), bool)
    for c in rng.permutation(len(curves))[: int(round(share * len(curves)))]:
        n = off[c + 1] - off[c]
        if busy[c] or n < 6:
            continue
        j = off[c] + int(rng.integers(2, n - 2))
        dist, idx = tree.query(pts[j], k=16, distance_upper_bound=reach)
        idx = idx[np.isfinite(dist)]
        idx = idx[(owner[seg[idx]] != owner[c]) & ~busy[seg[idx]]]
        if len(idx) == 0:
            continue
        o, k = seg[idx[0]], idx[0]
        if k + 1 >= off[o + 1] or k - off[o] < 1:
            continue
        busy[c] = busy[o] = True
        mine, theirs = parts[c], parts[o]
        cut_c, cut_o = j - off[c], k - off[o]
        parts[c] = np.concatenate([mine[:cut_c + 1], theirs[cut_o + 1:]])
        parts[o] = theirs[:cut_o + 1]
        parts.append(mine[cut_c + 1:])
    return Curves.from_list([q for q in parts if len(q) >= 2])


def _snap(curves: Curves, voxel: float) -> Curves:
    """Every vertex snapped to the nearest centre of a cubic voxel grid of edge ``voxel``; a vertex
    that lands on its predecessor's voxel goes (a tracker reports voxels, not positions)."""
    if voxel <= 0 or curves.n_points == 0:
        return curves
    pts = np.round(curves.points / voxel) * voxel
    seg = curves.segment_ids()
    repeat = np.zeros(len(pts), bool)
    repeat[1:] = (seg[1:] == seg[:-1]) & np.all(pts[1:] == pts[:-1], axis=1)
    counts = np.bincount(seg[~repeat], minlength=len(curves))
    return Curves(pts[~repeat], np.concatenate([[0], np.cumsum(counts)]))


def degrade(fibers: Curves, seed: int = 0, *, piece_length: float = 0.3, jitter: float = 5e-4,
            resample: float = 0.5, spacing: float | None = None, dust: float = 0.1,
            dust_radius: tuple[float, float] = (2.0, 4.0), drop: float = 0.03, reverse: float = 0.5,
            min_vertices: int = 3, shuffle: bool = True, piece_shape: str = "exponential",
            piece_spread: float = 0.8, merge: float = 0.0, merge_reach: float = 3.0,
            tilt_degrees: float = 0.0, tilt_azimuth: float = 0.0, bend_radius: float = np.inf,
            bend_azimuth: float = 0.0, end_cut_degrees: float = 0.0, min_piece_length: float = 0.0,
            gap: float = 0.0, crowd_loss: float = 0.0, swap: float = 0.0, swap_reach: float = 3.0,
            voxel: float = 0.0) -> Curves:
    """CT-like fibers from clean ones (a yarn along the z axis).

    Parameters
    ----------
    fibers : Curves
        Clean fibers, e.g. from the generator.
    seed : int
        Seed of every random choice; equal seeds give equal output.
    piece_length : float
        Mean length (cm) of the pieces fibers (hairs and looped fibers too)
        break into; ``inf`` keeps fibers whole. One vertex is lost at every
        break.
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
    piece_shape : "exponential" or "lognormal"
        Exponential piece lengths (breaks a Poisson process along the arc) or
        log-normal ones (breaks spaced more evenly, or more unevenly).
    piece_spread : float
        The log-normal's standard deviation in log length.
    merge : float
        Share of pieces traced on into the nearest piece start within
        ``merge_reach`` vertex spacings of their end, end to end, as one curve
        (another fiber's piece, mostly: a tracing error).
    merge_reach : float
        How far (vertex spacings) a merged piece reaches for the next start.
    tilt_degrees, tilt_azimuth : float
        The whole scan rotated by this angle (degrees) about the horizontal
        axis at ``tilt_azimuth`` (radians) from x (:func:`tilt`).
    bend_radius, bend_azimuth : float
        The yarn laid on an arc of this radius (cm), curving towards
        ``bend_azimuth`` (:func:`bend`), before the tilt; ``inf``: straight.
    end_cut_degrees : float
        Each end of the sample cut by a plane this many degrees off the
        cross-section, in a random direction (the fibers' ends on one side lost).
    min_piece_length : float
        Pieces shorter than this arc length (cm) are discarded (too short to keep).
    gap : float
        Mean arc length (cm) lost after every break (exponential): the material
        between two pieces of a fiber that the tracker missed.
    crowd_loss : float
        Share of the pieces lost where fibers crowd (the dense core of a ply):
        each piece with a probability rising with its crowding rank.
    swap : float
        Share of pieces that jump, at a random vertex, onto a neighbouring
        fiber's piece within ``swap_reach`` vertex spacings and follow it on.
    swap_reach : float
        How far (vertex spacings) a swapping piece jumps.
    voxel : float
        Vertices (dust too) snapped to a voxel grid of this edge (cm), after the
        jitter; 0: off.

    Returns
    -------
    Curves
        Pieces and dust, without ``ply``/``kind`` labels.
    """
    if len(fibers) == 0 or fibers.n_points == 0:
        return Curves(np.empty((0, 3)), np.zeros(1, np.int64))
    if not piece_length > 0 or (spacing is not None and not spacing > 0):
        raise ParameterError("piece_length and spacing must be positive")
    if not (0 <= resample < 1 and 0 <= drop < 1 and 0 <= reverse <= 1):
        raise ParameterError("resample and drop must be in [0, 1), reverse in [0, 1]")
    if jitter < 0 or dust < 0:
        raise ParameterError("jitter and dust must not be negative")
    if piece_shape not in ("exponential", "lognormal") or not piece_spread > 0:
        raise ParameterError("piece_shape must be 'exponential' or 'lognormal', piece_spread positive")
    if not (0 <= merge <= 1 and merge_reach > 0 and abs(tilt_degrees) <= 90):
        raise ParameterError("merge must be in [0, 1], merge_reach positive, tilt_degrees within 90")
    if not (0 <= swap <= 1 and swap_reach > 0 and 0 <= crowd_loss <= 0.5 and 0 <= end_cut_degrees < 60):
        raise ParameterError("swap must be in [0, 1], swap_reach positive, crowd_loss in [0, 0.5], "
                         "end_cut_degrees in [0, 60)")
    if min(gap, voxel, min_piece_length) < 0 or not bend_radius > 0:
        raise ParameterError("gap, voxel and min_piece_length must not be negative, bend_radius positive")
    rng = np.random.default_rng(seed)
    # the settings the default has no use for draw from a stream of their own, so that the
    # default's output stays what it was
    extra = np.random.default_rng([seed, 1])
    scan = np.random.default_rng([seed, 2])   # and those of the scans as they come, of theirs
    if spacing is None:
        seg = np.linalg.norm(np.diff(fibers.points, axis=0), axis=1)
        within = np.ones(len(seg), bool)
        within[fibers.offsets[1:-1] - 1] = False
        spacing = float(np.median(seg[within])) if within.any() else 0.01
    bound = float(np.sqrt((fibers.points[:, :2] ** 2).sum(axis=1)).max())
    z_range = (float(fibers.points[:, 2].min()), float(fibers.points[:, 2].max()))

    kept = fibers.select(rng.random(len(fibers)) >= drop)
    kept = _end_cuts(Curves(kept.points, kept.offsets), end_cut_degrees, min_vertices, scan)
    even = _resample(kept, spacing, resample, rng) if resample > 0 else kept
    if not np.isfinite(piece_length):
        whole = even.counts >= min_vertices
        pieces, owner = even.select(whole), np.flatnonzero(whole)
    elif piece_shape == "lognormal":
        pieces, owner = _break_renewal(even, piece_length, piece_spread, min_vertices, extra)
    else:
        pieces, owner = _break(even, piece_length, spacing, min_vertices, rng)
    pieces, owner = _gaps(pieces, owner, gap, min_vertices, scan)
    if min_piece_length > 0:
        long_enough = _arc_lengths(pieces) >= min_piece_length
        pieces, owner = pieces.select(long_enough), owner[long_enough]
    pieces, owner = _drop_crowded(pieces, owner, crowd_loss, spacing, scan)
    pieces = _merge(pieces, owner, merge, merge_reach * spacing, extra)
    pieces = _swap(pieces, owner, swap, swap_reach * spacing, scan) if swap > 0 else pieces
    pieces = Curves(pieces.points + rng.normal(0.0, jitter, pieces.points.shape) if jitter else pieces.points,
                    pieces.offsets)
    n_dust = int(rng.poisson(dust * len(fibers)))
    specks = _dust(n_dust, (dust_radius[0] * bound, dust_radius[1] * bound), z_range, spacing, rng)
    out = _snap(Curves.concat([pieces, specks]), voxel)
    order = rng.permutation(len(out)) if shuffle else np.arange(len(out))
    out = out.select(order)
    flip = np.repeat(rng.random(len(out)) < reverse, out.counts)
    rank = _ranks(out.counts)
    rev = np.repeat(out.offsets[1:] - 1, out.counts) - rank
    idx = np.where(flip, rev, np.arange(out.n_points))
    bent = bend(Curves(out.points[idx], out.offsets), bend_radius, bend_azimuth)
    return tilt(bent, tilt_degrees, tilt_azimuth)


def _arc_lengths(curves: Curves) -> np.ndarray:
    seg = np.linalg.norm(np.diff(curves.points, axis=0), axis=1)
    inner = curves.segment_ids()[1:] == curves.segment_ids()[:-1]
    return np.bincount(curves.segment_ids()[1:][inner], seg[inner], len(curves))


def tracked_ply_centers(params: YarnParams, z_range: tuple[float, float], seed: int = 0, *,
                        noise: float = 0.05, shorter_by: float = 0.15, spacing: float = 0.01,
                        radial_bias: float = 0.0, phase_bias: float = 0.0, tilt_degrees: float = 0.0,
                        tilt_azimuth: float = 0.0, wander: float = 0.0, bend_radius: float = np.inf,
                        bend_azimuth: float = 0.0) -> Curves:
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
    radial_bias, phase_bias : float
        A tracker's systematic error: every centre reported at ``1 +
        radial_bias`` times the true distance from the axis and ``phase_bias``
        radians ahead in its turn.
    tilt_degrees, tilt_azimuth : float
        The same tilt as the fibers' (:func:`tilt`).
    wander : float
        A smooth error that drifts along the yarn (a tracker following a
        damaged cloud): each centre off by a random sum of slow sines in x and
        y, periods of 0.5-3 ply pitches, of RMS ``wander`` times R_ply / 2.
    bend_radius, bend_azimuth : float
        The same bend as the fibers' (:func:`bend`).

    Returns
    -------
    Curves
        One polyline per ply, in ply order, labelled with its ply.
    """
    if not 0 <= shorter_by < 1:
        raise ParameterError("shorter_by must be in [0, 1)")
    rng = np.random.default_rng(seed)
    z0, z1 = z_range
    span = (z1 - z0) * (1.0 - shorter_by)
    rho = params.ply_radius / 2.0
    curves = []
    for i in range(params.plies):
        a = z0 + rng.uniform(0, (z1 - z0) - span)
        z = np.arange(a, a + span + 0.5 * spacing, spacing)
        ang = 2 * np.pi * i / params.plies + 2 * np.pi * z / params.ply_pitch + phase_bias
        biased = rho * (1.0 + radial_bias)
        pts = np.column_stack([biased * np.cos(ang), biased * np.sin(ang), z])
        curves.append(pts + rng.normal(0.0, noise * rho, pts.shape))
    if wander > 0:
        drift = np.random.default_rng([seed, 3])
        for c in curves:
            periods = drift.uniform(0.5, 3.0, (4, 2)) * abs(params.ply_pitch)
            phases = drift.uniform(0, 2 * np.pi, (4, 2))
            waves = np.sin(2 * np.pi * c[:, 2, None, None] / periods + phases).sum(axis=1)
            c[:, :2] += wander * rho * waves / np.sqrt(2.0)
    bent = bend(Curves.from_list(curves, ply=np.arange(params.plies)), bend_radius, bend_azimuth)
    return tilt(Curves(bent.points, bent.offsets, ply=np.arange(params.plies)), tilt_degrees, tilt_azimuth)


@dataclass(frozen=True)
class Damage:
    """One setting of the CT damage: the keyword arguments of :func:`degrade` (``fibers``) and of
    :func:`tracked_ply_centers` (``centres``), the tilt shared by both."""

    piece_length: float = 0.3
    piece_shape: str = "exponential"
    piece_spread: float = 0.8
    jitter: float = 5e-4
    resample: float = 0.5
    dust: float = 0.1
    drop: float = 0.03
    merge: float = 0.0
    tilt_degrees: float = 0.0
    tilt_azimuth: float = 0.0
    centre_noise: float = 0.05
    radial_bias: float = 0.0
    phase_bias: float = 0.0
    bend_radius: float = np.inf
    bend_azimuth: float = 0.0
    end_cut_degrees: float = 0.0
    min_piece_length: float = 0.0
    gap: float = 0.0
    crowd_loss: float = 0.0
    swap: float = 0.0
    voxel: float = 0.0
    centre_wander: float = 0.0

    def fibers(self, fibers: Curves, seed: int) -> Curves:
        """``fibers`` degraded with this setting (:func:`degrade`).

        Parameters
        ----------
        fibers : Curves
            Clean fibers along the z axis.
        seed : int
            Seed of every random choice.

        Returns
        -------
        Curves
            Pieces and dust.
        """
        keys = ("piece_length", "piece_shape", "piece_spread", "jitter", "resample", "dust", "drop",
                "merge", "tilt_degrees", "tilt_azimuth", "bend_radius", "bend_azimuth", "end_cut_degrees",
                "min_piece_length", "gap", "crowd_loss", "swap", "voxel")
        return degrade(fibers, seed, **{k: v for k, v in asdict(self).items() if k in keys})

    def centres(self, params: YarnParams, z_range: tuple[float, float], seed: int) -> Curves:
        """Tracked ply centres with this setting's noise, biases and tilt (:func:`tracked_ply_centers`).

        Parameters
        ----------
        params : YarnParams
            The yarn the fibers were generated from.
        z_range : tuple of float
            z extent of the fibers.
        seed : int
            Random seed.

        Returns
        -------
        Curves
            One polyline per ply.
        """
        return tracked_ply_centers(params, z_range, seed, noise=self.centre_noise,
                                   radial_bias=self.radial_bias, phase_bias=self.phase_bias,
                                   tilt_degrees=self.tilt_degrees, tilt_azimuth=self.tilt_azimuth,
                                   wander=self.centre_wander, bend_radius=self.bend_radius,
                                   bend_azimuth=self.bend_azimuth)


def damage_family(seed: int) -> Damage:
    """A damage setting drawn across what CT extraction gives (fixed for a seed).

    Pieces of mean 0.1-1 cm (log-uniform), exponential or log-normal (log-sd
    0.3-1.2); vertex jitter 0-5 um; spacing varying by 0-60 %; 0-0.3 dust
    curves per fiber; 0-8 % of the fibers lost; 0-5 % of the pieces traced on
    into another; a tilt of 0-5 degrees in any direction; ply centres with
    noise of 2-15 % of the ply-centre distance, reported up to 5 % too far
    out or in and up to 0.05 rad ahead or behind.

    Parameters
    ----------
    seed : int
        Selects the setting.

    Returns
    -------
    Damage
        The setting.
    """
    g = np.random.default_rng([seed, 7])
    return Damage(piece_length=float(np.exp(g.uniform(np.log(0.1), np.log(1.0)))),
                  piece_shape=str(g.choice(["exponential", "lognormal"])),
                  piece_spread=float(g.uniform(0.3, 1.2)), jitter=float(g.uniform(0.0, 5e-4)),
                  resample=float(g.uniform(0.0, 0.6)), dust=float(g.uniform(0.0, 0.3)),
                  drop=float(g.uniform(0.0, 0.08)), merge=float(g.uniform(0.0, 0.05)),
                  tilt_degrees=float(g.uniform(0.0, 5.0)), tilt_azimuth=float(g.uniform(0, 2 * np.pi)),
                  centre_noise=float(g.uniform(0.02, 0.15)), radial_bias=float(g.uniform(-0.05, 0.05)),
                  phase_bias=float(g.uniform(-0.05, 0.05)))


def scan_damage(seed: int) -> Damage:
    """A harsher damage setting: :func:`damage_family`'s, and what scans bring as they come.

    On top of the family's setting for ``seed`` (its pieces shortened to a
    mean of 0.12-0.3 cm): the yarn bent on an arc of radius 12-40 cm
    (log-uniform, any direction); material lost in gaps after each break
    (mean 0.01-0.05 cm), where fibers crowd (0-25 % of the pieces), at
    oblique end cuts (0-20 degrees) and in pieces too short to keep (under
    0.02-0.05 cm); tracking swaps onto a neighbouring fiber (0-8 % of the
    pieces); vertices snapped to voxels of 3-6 um; and ply centres 2-5 %
    too close to the axis, up to 0.1 rad behind or ahead, and wandering by
    up to 8 % of the ply-centre distance.

    Parameters
    ----------
    seed : int
        Selects the setting.

    Returns
    -------
    Damage
        The setting.
    """
    g = np.random.default_rng([seed, 13])
    base = damage_family(seed)
    return replace(base, piece_length=float(np.exp(g.uniform(np.log(0.12), np.log(0.3)))),
                   bend_radius=float(np.exp(g.uniform(np.log(12.0), np.log(40.0)))),
                   bend_azimuth=float(g.uniform(0, 2 * np.pi)), gap=float(g.uniform(0.01, 0.05)),
                   crowd_loss=float(g.uniform(0.0, 0.25)), end_cut_degrees=float(g.uniform(0.0, 20.0)),
                   min_piece_length=float(g.uniform(0.02, 0.05)), swap=float(g.uniform(0.0, 0.08)),
                   voxel=float(g.uniform(3e-4, 6e-4)), radial_bias=float(-g.uniform(0.02, 0.05)),
                   phase_bias=float(g.uniform(-0.1, 0.1)), centre_wander=float(g.uniform(0.0, 0.08)))


def short_scan_damage(seed: int) -> tuple[float, Damage]:
    """A micro-CT field of view: its length, and the damage of a fiber tracker's traces in it.

    A scan of about a thousand slices sees 0.15-0.5 cm of yarn (uniform), and
    a tracker traces its fibers in pieces a few times shorter than they are:
    a mean of 0.04-0.1 cm, exponential, with a gap of 0.003-0.01 cm (mean)
    after every break, 5-15 % of the pieces lost where fibers crowd, pieces
    under 0.02 cm discarded, 5-20 % of them hopping onto a neighbouring
    fiber, vertices snapped to 2.6-3.3 um voxels with 1 um of jitter, and ply
    centres 3 % too close to the axis, wandering by 5 % of the ply-centre
    distance; the default's dust and 3 % of the fibers lost whole.

    Parameters
    ----------
    seed : int
        Selects the setting.

    Returns
    -------
    tuple
        (the field of view in cm, the damage).
    """
    g = np.random.default_rng([seed, 99])
    length = float(g.uniform(0.15, 0.5))
    return length, Damage(piece_length=float(g.uniform(0.04, 0.1)), gap=float(g.uniform(0.003, 0.01)),
                          crowd_loss=float(g.uniform(0.05, 0.15)), swap=float(g.uniform(0.05, 0.2)),
                          voxel=float(g.uniform(2.6e-4, 3.3e-4)), jitter=1e-4, min_piece_length=0.02,
                          radial_bias=-0.03, centre_wander=0.05)
