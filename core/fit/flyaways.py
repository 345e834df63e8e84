"""Stage "flyaways": hair and loop flyaways (Sec. 5.2).

Each flyaway fiber (Eq. 6) is split as in Fig. 14: an end whose radius is
above the flyaway threshold is cut off at the nearest local radius minimum
below the threshold and becomes a hair; each remaining excursion above the
threshold is a loop, whose peak radius is its ``R_loop_max``. Radii are in
the balanced ply frame (the normalised radius times ``b = sqrt(e_X e_Y)``),
the frame in which the generator draws flyaways.

Hair parametrisation. A generated hair is a straight line in ``(r, z, phi)``
that starts at the ply centre and ends at ``r0 + re`` (docs/model.md, step 5), so
only its tip radius ``T = r0 + re`` and its slopes ``dz/dr = ze / re`` and
``dphi/dr = pe / re`` are visible. The fit states hairs as drawn from the ply
centre: ``R_hair_min = N(0, 0)``, ``R_hair_span ~ T``, and ``z_hair_span``,
``theta_hair_span`` ~ the per-hair slopes times ``T``, which regenerates the same
geometry. Tips of hairs cut off by the end of the sample are censored (only
a lower bound), so ``T`` is averaged over hairs whose outer end lies inside.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import norm

from core.curves import Curves
from core.errors import FitError
from core.fit.chain import join_pieces
from core.fit.migration import LoopHumps
from core.generate import plan_yarn
from core.model import Normal, Sample, YarnParams, flyaway_bound_problem

MIN_GAIN = 0.17  # the least loop gain a lifted migration hump is counted with (lifted_humps)
MIN_OUTWARD_TIPS = 20  # the outward hairs' tips the tip radius is taken from, at least (flyaway_params)

__all__ = ["FlyawayFit", "fit_flyaways", "flyaway_params", "hair_reach", "lifted_humps", "short_hairs"]


@dataclass(frozen=True)
class FlyawayFit:
    """What one sample's flyaways show: counts, hair tips, hair slopes, loop peaks (cm).

    ``hair_reach`` is the hair pieces' summed radial length beyond the ply edge,
    ``reach_from`` that edge (both cm): the length :func:`flyaway_params` turns into hairs.
    ``tip_outward`` says of each tip whether it lies on the yarn's outer side of its ply
    centre (a hair that points away from the yarn's axis).
    """

    hairs: int
    loops: float
    hair_tips: list
    loop_peaks: list
    slopes_z: list
    slopes_theta: list
    hair_extent: float
    hair_reach: float = 0.0
    reach_from: float = 0.0
    tip_outward: list = field(default_factory=list)


def _normal(v: list[float], fallback: float = 0.0) -> Normal:
    if not v:
        return Normal(mean=fallback, std=0.0)
    a = np.asarray(v)
    return Normal(mean=float(a.mean()), std=float(a.std(ddof=1)) if len(a) > 1 else 0.0)


def _cut(r: np.ndarray, t: float, from_end: bool) -> int:
    """Index where a hair at one end of radius profile ``r`` is cut off (Fig. 14)."""
    n = len(r)
    idx = range(n - 1, -1, -1) if from_end else range(n)
    for j in idx:
        if r[j] < t and (j == 0 or r[j] <= r[j - 1]) and (j == n - 1 or r[j] <= r[j + 1]):
            return j
    return 0 if from_end else n - 1


def _hair(p: np.ndarray, rb: np.ndarray, z_lo: float, z_hi: float, margin: float):
    """(tip radius, censored, dz/dr, dphi/dr) of one hair piece ordered from root to tip."""
    tip = float(rb[-1])
    censored = (p[-1, 2] - z_lo < margin) or (z_hi - p[-1, 2] < margin)
    sel = rb > 0.3 * max(tip, 1e-12)
    if sel.sum() < 2 or np.ptp(rb[sel]) <= 0:
        return tip, censored, None, None
    phi = np.unwrap(np.arctan2(p[sel, 1], p[sel, 0]))
    dz = float(np.polyfit(rb[sel], p[sel, 2], 1)[0])
    dphi = float(np.polyfit(rb[sel], phi, 1)[0])
    return tip, censored, dz, dphi


def _winds_with_ply(p: np.ndarray, r: np.ndarray, inner: float, wavenumber: float,
                    max_rise: float = 10.0, root: float = 0.1) -> bool:
    """Whether a would-be hair is a broken-off piece of a loop: it winds like a fiber.

    A loop is a regular fiber lifted out over a migration period: its angle
    still advances at the fiber twist ``k`` and its radius changes slowly
    along z. A hair leaves the ply straight, its radius rising fast along z
    (``re / ze``, tens of ply radii per unit length). A piece whose angular
    slope is within 50 % of ``k`` and whose radius rises by less than
    ``max_rise`` normalised radii per unit length is a loop fragment, unless
    the curve it was cut from comes within ``root`` of the ply centre
    (``inner``: the least radius of that curve inward of the piece, its own
    first radius for a whole curve): hairs are drawn from the centre
    (docs/model.md, step 5), and the long, slowly turning ones wind like a fiber
    (docs/fitting.md, flyaways), while a fiber's own radius stays at R_i m above 0.1 but for about 1 % of the
    fibers (Eq. 9's 2 R p(R)).
    """
    if wavenumber == 0.0 or len(p) < 3 or np.ptp(p[:, 2]) <= 0 or inner < root:
        return False
    phi = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    slope = np.polyfit(p[:, 2], phi, 1)[0]
    rise = abs(np.polyfit(p[:, 2], r, 1)[0])
    return abs(slope - wavenumber) <= 0.5 * abs(wavenumber) and rise < max_rise


def _hair_line(p: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(z, phi) of a hair piece as straight lines in its radius r: ``np.polyfit`` coefficients,
    or None when the piece spans too little radius to have a direction."""
    if len(r) < 2 or np.ptp(r) < 0.02:
        return None
    phi = np.unwrap(np.arctan2(p[:, 1], p[:, 0]))
    return np.polyfit(r, p[:, 2], 1), np.polyfit(r, phi, 1)


def _continued(pieces: list, balanced: float, reach: float = 1.0, tolerance: float = 0.005,
               per_gap: float = 0.15) -> np.ndarray:
    """For each hair piece, the piece whose hair it carries on further out (-1: none).

    A generated hair is a straight line in ``(r, z, phi)`` from its ply centre
    (docs/model.md, step 5), so the pieces CT breaks it into lie on one such line.
    ``pieces`` are ``(ply, points, r)`` ordered root to tip (x, y normalised to
    the ply ellipse, so that ``phi`` is the generator's); piece B continues
    piece A when B starts at most ``reach`` (normalised radius) beyond A's tip
    and no more than 0.1 inside it, and each piece's line, extrapolated to the
    other's near end, misses it by at most ``tolerance`` (cm) plus ``per_gap``
    times the gap between them. Only mutual best matches count (one outward
    continuation per piece, one inward per piece), as the join stage does for
    fiber ends.
    """
    n = len(pieces)
    lines = [_hair_line(p, r) for _, p, r in pieces]
    root = np.array([r[0] for _, _, r in pieces]) if n else np.empty(0)
    tip = np.array([r[-1] for _, _, r in pieces]) if n else np.empty(0)
    ply = np.array([k for k, _, _ in pieces])

    has = np.array([line is not None for line in lines], bool)
    zl = np.array([line[0] if line is not None else (0.0, 0.0) for line in lines]).reshape(n, 2)
    pl = np.array([line[1] if line is not None else (0.0, 0.0) for line in lines]).reshape(n, 2)
    z_in = np.array([p[0, 2] for _, p, _ in pieces]) if n else np.empty(0)
    z_out = np.array([p[-1, 2] for _, p, _ in pieces]) if n else np.empty(0)
    phi_in = np.array([np.arctan2(p[0, 1], p[0, 0]) for _, p, _ in pieces]) if n else np.empty(0)
    phi_out = np.array([np.arctan2(p[-1, 1], p[-1, 0]) for _, p, _ in pieces]) if n else np.empty(0)

    def miss(i: np.ndarray, r: np.ndarray, z: np.ndarray, phi: np.ndarray) -> np.ndarray:
        dz = zl[i, 0] * r + zl[i, 1] - z
        dphi = np.angle(np.exp(1j * (pl[i, 0] * r + pl[i, 1] - phi)))
        return np.hypot(dz, balanced * r * dphi)

    best_out = np.full(n, -1)
    best_in = np.full(n, -1)
    pairs = [(a, np.flatnonzero((ply == ply[a]) & (root >= tip[a] - 0.1) & (root <= tip[a] + reach) & has))
             for a in np.flatnonzero(has)]
    if pairs:
        ia = np.concatenate([np.full(len(c), a) for a, c in pairs])
        ic = np.concatenate([c for _, c in pairs])
        keep = ia != ic
        ia, ic = ia[keep], ic[keep]
        lateral = np.abs(root[ic] * np.exp(1j * phi_in[ic]) - tip[ia] * np.exp(1j * phi_out[ia]))
        gap = np.hypot(z_in[ic] - z_out[ia], balanced * lateral)
        score = 0.5 * (miss(ia, root[ic], z_in[ic], phi_in[ic]) + miss(ic, tip[ia], z_out[ia], phi_out[ia]))
        ok = score <= tolerance + per_gap * gap
        ia, ic, score = ia[ok], ic[ok], score[ok]
        # each piece's best continuation outwards and best predecessor inwards (first of equals)
        for src, dst, best in ((ia, ic, best_out), (ic, ia, best_in)):
            order = np.lexsort((dst, score, src))
            first = np.ones(len(order), bool)
            first[1:] = src[order][1:] != src[order][:-1]
            best[src[order][first]] = dst[order][first]
    mutual = (best_in >= 0) & (best_out[np.maximum(best_in, 0)] == np.arange(n))
    return np.where(mutual, best_in, -1)


def _end_links(pieces: list, balanced: float, inner_of: np.ndarray, tolerance: float = 1.0,
               max_angle: float = 50.0) -> np.ndarray:
    """``inner_of`` of :func:`_continued` with the hair pieces whose ends meet end to end added.

    Where CT breaks a hair, one vertex is lost and the outer piece starts a
    vertex spacing or two beyond the inner one's tip, along its direction.
    A piece of a few vertices has no line of its own in ``(r, z, phi)`` (its
    angle near the ply centre is noise), so the line match misses it and the
    inner piece's end was taken for the hair's tip (family seed 1, pieces of
    0.23 cm at 0.011 cm spacing: a quarter of the short tips had their outer
    piece in the sample). The join stage's rule (:func:`core.fit.chain.join_pieces`:
    mutual best continuation along both end tangents) links such ends; among
    hair pieces, sparse outside the ply, it is run looser (``tolerance``
    vertex spacings of lateral miss, ``max_angle``). A link counts when it
    runs outwards, from a tip to a root no more than 0.1 inside it, within a
    ply, and neither piece is linked that way already.
    """
    n = len(pieces)
    if n < 2:
        return inner_of
    curves = Curves.from_list([p * np.array([balanced, balanced, 1.0]) for _, p, _ in pieces])
    chains = join_pieces(curves, tolerance=tolerance, max_angle=max_angle).members
    out = inner_of.copy()
    has_outer = np.zeros(n, bool)
    has_outer[inner_of[inner_of >= 0]] = True
    for chain in chains:
        for a, c in zip(chain[:-1], chain[1:]):
            inner, outer = (a, c) if pieces[a][2][-1] <= pieces[c][2][-1] else (c, a)
            _, _, ri = pieces[inner]
            ko, _, ro = pieces[outer]
            if ko != pieces[inner][0] or ro[0] < ri[-1] - 0.1 or has_outer[inner] or out[outer] >= 0:
                continue
            out[outer] = inner
            has_outer[inner] = True
    return out


def _whole_loops(fragments: list, balanced: float, reach: float = 0.04) -> list[float]:
    """Peak radii (cm) of the loops that the loop fragments make up: two fragments are one loop
    cut by CT when their outer ends (the cut) lie within ``reach`` (cm) of each other in the
    same ply, each the other's nearest; the loop's peak is the larger of the two.

    ``fragments`` are ``(ply, outer end, peak)``, the outer end with x, y normalised to the
    ply ellipse, and a ply of its own (negative) for a fragment the sample's end cut. A loop
    rises out of its fiber and comes back (docs/model.md, step 4); a piece that leaves the ply and
    ends outside it is half of one, its other half the piece that starts where it ended
    (fragments lie outside the ply, a few per ply and cm, so the nearest end within a few
    vertex spacings is the other half).
    """
    if len(fragments) < 2:
        return [f[2] for f in fragments]
    ply = np.array([f[0] for f in fragments])
    ends = np.array([f[1] for f in fragments]) * np.array([balanced, balanced, 1.0])
    gap = np.linalg.norm(ends[:, None] - ends[None], axis=2)
    gap[(ply[:, None] != ply[None]) | np.eye(len(ply), dtype=bool)] = np.inf
    nearest = np.argmin(gap, axis=1)
    pair = (gap[np.arange(len(ply)), nearest] <= reach) & (nearest[nearest] == np.arange(len(ply)))
    peaks = []
    for i, f in enumerate(fragments):
        if not pair[i]:
            peaks.append(f[2])
        elif i < nearest[i]:
            peaks.append(max(f[2], fragments[nearest[i]][2]))
    return peaks


def fit_flyaways(curves: Curves, r: np.ndarray, threshold: np.ndarray, ply: np.ndarray,
                 balanced: float, z_range: tuple[float, float], whole_hairs: np.ndarray | None = None,
                 wavenumber: float = 0.0, margin: float = 0.015, dip: float = 0.08,
                 edge: float = 1.0, gap: float = 2.0) -> FlyawayFit:
    """Split the flyaway ``curves`` into hairs and loops and fit Sec. 5.2's statistics.

    A loop is an excursion above the threshold between the hair cuts, but
    not one within two vertices of a cut, nor one from which the radius does
    not fall more than ``dip`` (relative) under the threshold before the cut:
    where a jittered hair crosses the threshold its radius can dip below and
    back above it, and the vertices left above next to the cut are not a
    loop, while a loop comes back down to its fiber's radius, at or under
    the ply edge, 10 % or more under the threshold.

    Parameters
    ----------
    curves : Curves
        The flyaway curves, untied, in the balanced frame (X/e_X, Y/e_Y, z).
    r : ndarray
        The normalised radius of every vertex of ``curves``.
    threshold : ndarray
        The flyaway threshold of each ply (normalised).
    ply : ndarray of int
        Each curve's ply.
    balanced : float
        The ply's b = sqrt(e_X e_Y); radii in cm are normalised ones times b.
    z_range : tuple of float
        The sample's (z_start, z_end).
    whole_hairs : ndarray of bool, optional
        Curves known to be hairs whole (:func:`short_hairs`).
    wavenumber : float
        The fiber twist q; a piece winding with it is a loop fragment.
    margin : float
        A hair tip this close to the sample's end is cut by it (censored).
    dip : float
        See above.
    edge : float
        The ply boundary (normalised; 1, the edge of Eq. 9's density, where the density
        stage's scale puts the fibers' largest radius): the hairs' reach is their radial
        length beyond it.
    gap : float
        A break's gap in vertex spacings (2: one vertex lost; the scan's own, measured by
        :func:`core.fit.damage.measure_scan`): a hair piece that starts beyond the threshold
        gets the radius it would have risen over the gap added to its reach.

    Returns
    -------
    FlyawayFit
        Hair and loop counts, hair tips and slopes, loop peaks (cm), the
        summed z span of the hairs and their radial length beyond the
        ply edge (``hair_reach``, the rise over a break's ``gap`` added to
        each piece starting beyond the edge), which :func:`flyaway_params`
        turns into the hair density.
    """
    tips, outward, loops, slopes_z, slopes_phi = [], [], [], [], []
    hair_pieces, fragments = [], []
    z_lo, z_hi = z_range
    for c in range(len(curves)):
        a, b = curves.offsets[c], curves.offsets[c + 1]
        if b - a < 2:
            continue
        p, rc, t = curves.points[a:b], r[a:b], threshold[ply[c]]
        lo, hi = 0, len(rc) - 1
        pieces = []
        if (whole_hairs is not None and whole_hairs[c]) or rc.min() > t:
            # a whole hair, or a piece lying wholly outside (the outer piece of a broken hair,
            # or of a loop): one piece, from its lower end out
            up = rc[-1] >= rc[0]
            pieces.append((p, rc, rc[0]) if up else (p[::-1], rc[::-1], rc[-1]))
            lo, hi = 0, -1
        else:
            if rc[-1] > t:
                j = _cut(rc, t, True)
                pieces.append((p[j:], rc[j:], rc[:j + 1].min()))
                hi = j
            if rc[0] > t:
                j = _cut(rc[:hi + 1], t, False)
                pieces.append((p[:j + 1][::-1], rc[:j + 1][::-1], rc[j:].min()))
                lo = j
        for hp, hr, inner in pieces:
            if _winds_with_ply(hp, hr, inner, wavenumber):
                # a fragment whose outer end is the sample's end was cut by the sample, not by CT
                cut = z_lo + margin < hp[-1, 2] < z_hi - margin
                fragments.append((int(ply[c]) if cut else -1 - c, hp[-1], float(hr.max() * balanced)))
                continue
            hair_pieces.append((int(ply[c]), hp, hr))
        mid = rc[lo:hi + 1]
        above = mid > t
        if len(mid) and np.any(above):
            edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(np.int8), [0]])))
            near = (1.0 - dip) * t
            for s, e in zip(edges[::2], edges[1::2]):
                if (rc[0] > t and (s <= 2 or mid[:s].min() > near)) or \
                        (rc[-1] > t and (e >= len(mid) - 2 or mid[e:].min() > near)):
                    continue  # the jitter of a hair where it was cut off
                loops.append(float(mid[s:e].max() * balanced))
    loops += _whole_loops(fragments, balanced)
    # a hair broken by CT is one hair: a piece that carries another on outwards adds no hair,
    # and the inner piece's end is no tip
    inner_of = _end_links(hair_pieces, balanced, _continued(hair_pieces, balanced))
    continued = inner_of >= 0
    has_outer = np.zeros(len(hair_pieces), bool)
    has_outer[inner_of[continued]] = True
    hair_extent = reach = 0.0
    boundary = edge
    for (_, hp, hr), cont, outer in zip(hair_pieces, continued, has_outer):
        hair_extent += float(np.ptp(hp[:, 2]))
        reach += max(float(hr.max()) - max(float(hr.min()), boundary), 0.0)
        rise = max(float(hr[-1] - hr[0]) / (len(hr) - 1), 0.0) if len(hr) > 1 else 0.0
        if hr[0] > boundary:
            # a piece starting beyond the ply edge is the outer piece of a break: the gap before it
            # held its radius' rise over ``gap`` vertex spacings
            reach += min(rise * gap, float(hr[0]) - boundary)
        tip, censored, dz, dphi = _hair(hp, hr * balanced, z_lo, z_hi, margin)
        if not (censored or outer):
            tips.append(tip)
            outward.append(bool(hp[-1, 1] <= 0.0))  # Y points from the ply centre to the yarn's axis
        if dz is not None and not cont:
            slopes_z.append(dz)
            slopes_phi.append(dphi)
    hairs = int(len(hair_pieces) - continued.sum())
    return FlyawayFit(hairs=hairs, loops=len(loops), hair_tips=tips, loop_peaks=loops,
                      slopes_z=slopes_z, slopes_theta=slopes_phi, hair_extent=hair_extent,
                      hair_reach=reach * balanced, reach_from=boundary * balanced, tip_outward=outward)


def short_hairs(curves: Curves, r: np.ndarray, rise: float = 0.5, root: float = 0.5) -> np.ndarray:
    """Which curves are hairs whose tip stays under the flyaway threshold.

    A generated hair runs straight out from its ply centre; when its tip is
    short of Eq. 6's threshold the paper's split misses it, and the hair
    count and the mean tip radius come out biased (only long hairs seen).
    Regular fibers keep their radius within the migration range.

    Parameters
    ----------
    curves : Curves
        Untied curves.
    r : ndarray
        The normalised radius of every vertex.
    rise : float
        A hair's radius rises by at least this much from one end to the other.
    root : float
        A hair starts within this radius of the centre.

    Returns
    -------
    ndarray of bool
        One per curve.
    """
    a, b = curves.offsets[:-1], curves.offsets[1:] - 1
    ok = curves.counts >= 2
    out = np.zeros(len(curves), bool)
    r0, r1 = r[a[ok]], r[b[ok]]
    out[ok] = (np.abs(r1 - r0) >= rise) & (np.minimum(r0, r1) <= root)
    return out


def lifted_humps(humps: LoopHumps, r: np.ndarray, balanced: float,
                 min_gain: float = MIN_GAIN) -> tuple[list[float], float]:
    """Peak radii (cm) of the loops on fibers Eq. 6 calls regular: their lifted migration humps.

    The generator raises a loop to at least 1.05 times the fiber's own
    radius there, and its peak is drawn around the ply edge, so most loops
    on fibers near the edge stay under Eq. 6's flyaway threshold and the
    paper's split (Fig. 14) never sees them. The migration fit models them
    (:func:`core.fit.migration.fit_loop_humps`): every migration hump gets a
    loop gain ``g``. A hump lifted by ``g >= min_gain`` is a loop: loop peaks
    are drawn near the ply edge, far above most fibers' own radius, while
    smaller fitted gains are the leftovers of fibers the helix does not
    quite follow (the fit admits bumps from 0.15 and counts them from 0.17).
    A loop is counted on the curve that holds its hump's centre, where it
    peaks (:attr:`~core.fit.migration.LoopHumps.centred`): a loop broken in
    two, both pieces lifted, is one loop, as a fiber broken in two is one
    fiber for m.

    Parameters
    ----------
    humps : LoopHumps
        The migration fit with a loop bump per hump.
    r : ndarray
        The normalised radius of every vertex of the fitted curves.
    balanced : float
        b = sqrt(e_X e_Y).
    min_gain : float
        The least gain counted as a loop.

    Returns
    -------
    peaks : list of float
        One peak per lifted hump: its largest radius times ``balanced``.
    count : float
        The loops they make up: the lifted humps whose centre their curve holds.
    """
    lifted = humps.gain >= min_gain
    if not lifted.any():
        return [], 0.0
    key, inverse = np.unique(humps.hump[lifted], return_inverse=True)
    peak = np.zeros(len(key))
    np.maximum.at(peak, inverse, r[lifted])
    centred = np.ones(len(key), bool)
    if humps.centred is not None:
        centred[inverse] = humps.centred[lifted]
    return [float(v * balanced) for v in peak], float(centred.sum())


def detectable_share(params: YarnParams, length: float, min_gain: float = MIN_GAIN, seeds: int = 4) -> float:
    """The share of the loops ``params`` draws that lift their hump by at least ``min_gain``.

    :func:`lifted_humps` sees only those: a loop's gain ``r1 / r_k - 1`` is
    small where its fiber already runs near the drawn peak (docs/model.md, step 4),
    and such a bump cannot be told from the fiber's own radius. The share
    depends on the yarn (docs/fitting.md, flyaways), so it is taken from
    the generator's loop step on the fitted parameters (mean over ``seeds``
    plans of a sample of ``length``; the pipeline plans at most 2 cm, as the
    share does not depend on the length), and the counted humps are divided
    by it. 1 when the fitted yarn draws no loops.
    """
    gains = np.concatenate([plan_yarn(params, Sample(length=length), seed=s).loops.gain
                            for s in range(1, seeds + 1)])
    return float(np.mean(gains >= min_gain)) if len(gains) else 1.0


def flyaway_params(parts: list[FlyawayFit], total_length: float, plies: int, balanced: float) -> dict:
    """The flyaway fields of :class:`~core.model.YarnParams` from the pooled samples.

    rho_loop is the loops counted over the total length times K. rho_hair
    counts hairs by length, which breaking cannot change (Sec. 4.2's m =
    L_total / (L_ply K) counts fibers the same way): the hair pieces' radial
    length beyond the ply edge ``t`` (each gap's rise added back), divided
    by what one hair lays there, ``E[(T - t)+]`` for a tip radius ``T``
    distributed as the measured tips (:func:`hair_reach`), over the total
    length times K. A hair broken into five pieces lays the same length
    beyond ``t`` as a whole one; a piece of a loop or a fiber that passes the
    threshold adds only what it lays beyond ``t``, where a count adds a whole
    hair. Where no tip passes ``t`` the pieces are counted.

    ``R_hair_span`` is the tips of the hairs that point away from the yarn's
    axis, where there are :data:`MIN_OUTWARD_TIPS` of them (all tips
    otherwise): hairs leave their ply centre at a uniform angle (Eq. 11,
    docs/model.md step 5), but one pointing inwards crosses the neighbouring
    plies, where its outer part is given to another ply or lies under the
    threshold, so that inward tips read short. The hair spans are the
    measured slopes times that mean tip radius (see the module notes).

    Parameters
    ----------
    parts : list of FlyawayFit
        What each sample (and the loops on regular fibers) showed.
    total_length : float
        The samples' summed length.
    plies : int
        K.
    balanced : float
        b, the fallback peak and tip radius when none was seen.

    Returns
    -------
    dict
        ``loop_density``, ``hair_density`` and the five Normal shape fields.

    Raises
    ------
    FitError
        A shape beyond the model's bounds (:func:`core.model.flyaway_bound_problem`).
    """
    tips = [t for p in parts for t in p.hair_tips]
    outward = [t for p in parts for t, out in zip(p.hair_tips, p.tip_outward) if out]
    shown = outward if len(outward) >= MIN_OUTWARD_TIPS else tips
    peaks = [v for p in parts for v in p.loop_peaks]
    tip = float(np.mean(shown)) if shown else balanced
    per = total_length * plies
    shapes = {"loop_max_radius": _normal(peaks, balanced),
              "hair_min_radius": Normal(mean=0.0, std=0.0),
              "hair_span_radius": _normal(shown, balanced),
              "hair_span_z": _normal([v * tip for p in parts for v in p.slopes_z]),
              "hair_span_theta": _normal([v * tip for p in parts for v in p.slopes_theta])}
    for name, value in shapes.items():
        problem = flyaway_bound_problem(name, value)
        if problem:
            raise FitError(f"the measured flyaways give a {name} the model cannot hold ({problem}): "
                           "these fibers are not a yarn's, or not in centimetres")
    reach = sum(p.hair_reach for p in parts)
    # the reach is of every hair piece, the inward ones too: what one hair lays is taken from the
    # tips of all of them alike
    tip_radius = _normal(tips, balanced)
    each = [hair_reach(tip_radius, p.reach_from) for p in parts if p.reach_from > 0]
    each_hair = float(np.mean(each)) if each else 0.0
    hairs = reach / each_hair if tips and each_hair > 0.01 * tip_radius.mean else sum(p.hairs for p in parts)
    return {"loop_density": sum(p.loops for p in parts) / per, "hair_density": hairs / per, **shapes}


def hair_reach(tip: Normal, edge: float) -> float:
    """The mean radial length a hair lays beyond ``edge``: ``E[(T - t)+]``, ``T ~ tip``.

    A generated hair runs straight from its ply centre out to its tip radius
    ``T`` (docs/model.md, step 5), so it spans ``T - t`` of radius beyond
    ``t`` when ``T > t`` and none otherwise; for a normal ``T`` of mean ``mu``
    and deviation ``sigma``, ``(mu - t) Phi(a) + sigma phi(a)``,
    ``a = (mu - t) / sigma``.

    Parameters
    ----------
    tip : Normal
        The tip radius distribution (cm), R_hair_min + R_hair_span.
    edge : float
        ``t`` (cm).

    Returns
    -------
    float
        The mean reach beyond ``t`` (cm).
    """
    gap = tip.mean - edge
    if tip.std <= 0:
        return max(gap, 0.0)
    a = gap / tip.std
    return float(gap * norm.cdf(a) + tip.std * norm.pdf(a))
