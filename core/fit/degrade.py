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

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial import cKDTree

from core.curves import Curves
from core.model import YarnParams

__all__ = ["Damage", "damage_family", "degrade", "tilt", "tracked_ply_centers"]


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


def degrade(fibers: Curves, seed: int = 0, *, piece_length: float = 0.3, jitter: float = 5e-4,
            resample: float = 0.5, spacing: float | None = None, dust: float = 0.1,
            dust_radius: tuple[float, float] = (2.0, 4.0), drop: float = 0.03, reverse: float = 0.5,
            min_vertices: int = 3, shuffle: bool = True, piece_shape: str = "exponential",
            piece_spread: float = 0.8, merge: float = 0.0, merge_reach: float = 3.0,
            tilt_degrees: float = 0.0, tilt_azimuth: float = 0.0) -> Curves:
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
    if piece_shape not in ("exponential", "lognormal") or not piece_spread > 0:
        raise ValueError("piece_shape must be 'exponential' or 'lognormal', piece_spread positive")
    if not (0 <= merge <= 1 and merge_reach > 0 and abs(tilt_degrees) <= 90):
        raise ValueError("merge must be in [0, 1], merge_reach positive, tilt_degrees within 90")
    rng = np.random.default_rng(seed)
    # the settings the default has no use for draw from a stream of their own, so that the
    # default's output stays what it was
    extra = np.random.default_rng([seed, 1])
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
    if not np.isfinite(piece_length):
        whole = even.counts >= min_vertices
        pieces, owner = even.select(whole), np.flatnonzero(whole)
    elif piece_shape == "lognormal":
        pieces, owner = _break_renewal(even, piece_length, piece_spread, min_vertices, extra)
    else:
        pieces, owner = _break(even, piece_length, spacing, min_vertices, rng)
    pieces = _merge(pieces, owner, merge, merge_reach * spacing, extra)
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
    return tilt(Curves(out.points[idx], out.offsets), tilt_degrees, tilt_azimuth)


def tracked_ply_centers(params: YarnParams, z_range: tuple[float, float], seed: int = 0, *,
                        noise: float = 0.05, shorter_by: float = 0.15, spacing: float = 0.01,
                        radial_bias: float = 0.0, phase_bias: float = 0.0, tilt_degrees: float = 0.0,
                        tilt_azimuth: float = 0.0) -> Curves:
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

    Returns
    -------
    Curves
        One polyline per ply, in ply order, labelled with its ply.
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
        ang = 2 * np.pi * i / params.plies + 2 * np.pi * z / params.ply_pitch + phase_bias
        biased = rho * (1.0 + radial_bias)
        pts = np.column_stack([biased * np.cos(ang), biased * np.sin(ang), z])
        curves.append(pts + rng.normal(0.0, noise * rho, pts.shape))
    return tilt(Curves.from_list(curves, ply=np.arange(params.plies)), tilt_degrees, tilt_azimuth)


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
                "merge", "tilt_degrees", "tilt_azimuth")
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
                                   tilt_degrees=self.tilt_degrees, tilt_azimuth=self.tilt_azimuth)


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
