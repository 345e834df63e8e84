"""Analysis by synthesis: regenerate the fitted yarn, damage it as the scan was, measure it alike.

The flyaway split (:mod:`core.fit.flyaways`) sees CT's pieces, not fibers:
pieces of loops that end above the flyaway threshold pass for hairs, hair
tips lost at a break or pointing into a neighbouring ply lie short of
their drawn radius, and a gap loses the length it spans. Each of these
depends on the yarn and on the damage, and the scan shows both. So the fit
regenerates its own yarn (:func:`core.generate.generate`), damages it with
the damage measured on the scan (:func:`core.fit.damage.measure_scan`:
piece lengths, their shape, vertex jitter and spacing; :func:`core.fit.degrade.degrade`),
and runs the same measurement on it as on the scan (:func:`measure`:
ply assignment, Eq. 6's classes, the flyaway split). The hairs are
regenerated apart from the rest, so that what hairs lay beyond the
threshold and what the loops and fibers lay there are known separately.

:func:`calibrate_hairs` then solves for the hair density and tip radius
that make the regenerated scan lay as much hair length beyond the
threshold, and tips as far out, as the measured one (two rounds: each is
linear in the density given the tip). :func:`compare` puts the measured and
the regenerated scan side by side on the statistics that matter for the
look of a yarn: the fiber length at each distance from the ply centre,
inside and beyond the ply boundary, and the piece ends beyond each
distance; its ``mismatch`` is the largest relative difference of the
length inside the ply, the length beyond the boundary and the ends beyond
it, and a fit whose regeneration misses by more than :data:`MISMATCH_THRESHOLD`
says so in its report. Fig. 8's (d_min, d_max) scatter is compared beside it.

:func:`follow_bias` regenerates the yarn to follow its fibers across their
gaps as the fit follows the scan's (:func:`core.fit.coverage.lost_share`):
what the following adds on a scan that lost nothing corrects m
(:func:`core.fit.pipeline.fiber_estimate`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.curves import HAIR, Curves
from core.fit.classify import ALIEN, FLYAWAY, REGULAR, Classes, classify, radii, reclaim_plies
from core.fit.coverage import regular_lost_share
from core.fit.damage import RADIUS_EDGES, ScanDamage, length_by_radius
from core.fit.degrade import degrade
from core.fit.flyaways import FlyawayFit, fit_flyaways, short_hairs
from core.fit.plies import PlyHelix
from core.fit.untie import reassign_plies, untie
from core.generate import generate
from core.model import Normal, Sample, YarnParams

__all__ = ["Measured", "measure", "pool", "regenerate_rest", "follow_bias", "synthesize", "calibrate_hairs",
           "compare", "weighted_ks", "MISMATCH_THRESHOLD"]

#: The largest relative difference between the measured and the regenerated scan a fit passes with.
#: Flyaway densities are held to 30 % (tests/fit/acceptance.py); a regeneration that lays 25 % more
#: or less length beyond the ply boundary than the scan, or ends there, has flyaways that far off.
MISMATCH_THRESHOLD = 0.25
_MIN_HAIRS = 300  # hairs regenerated at least, so that their share is known to about 6 %
_MAX_REGENERATIONS = 4
_FOLLOW_REGENERATIONS = 3  # whose fibers followed are averaged (core.fit.pipeline.fiber_estimate)


@dataclass(frozen=True)
class Measured:
    """One scan measured as the fit measures it (lengths in cm, per cm of yarn and per ply).

    ``flyaways`` is the flyaway split's result; ``length`` the fiber length in each bin of
    normalised radius (:data:`core.fit.damage.RADIUS_EDGES`); ``ends`` the piece ends
    beyond each bin's lower edge, the sample's own ends left out; ``boundary`` the flyaway
    threshold (normalised, mean over the plies); ``per`` the sample's length times K, which
    the split's totals are divided by; ``scatter`` Fig. 8's scatter of the curves on the yarn
    (the aliens left out), one row (d_min, d_max, vertices) per curve.
    """

    flyaways: FlyawayFit
    length: np.ndarray
    ends: np.ndarray
    boundary: float
    per: float
    scatter: np.ndarray = field(default_factory=lambda: np.empty((0, 3)))

    @property
    def reach(self) -> float:
        """The hair pieces' radial length beyond the threshold, per cm and ply."""
        return self.flyaways.hair_reach / self.per

    def beyond(self) -> tuple[float, float, float]:
        """The three compared figures, per cm and ply.

        Returns
        -------
        tuple of float
            The fiber length inside the ply (r < 1), the length beyond the boundary and
            the piece ends beyond it.
        """
        lo = RADIUS_EDGES[:-1]
        inside = float(self.length[lo < 1.0].sum())
        out = float(np.interp(self.boundary, RADIUS_EDGES, np.concatenate([[0.0], np.cumsum(self.length)])))
        end = float(np.interp(self.boundary, lo, self.ends))
        return inside, float(self.length.sum()) - out, end


def _ends_beyond(curves: Curves, r: np.ndarray, z_range: tuple[float, float], margin: float) -> np.ndarray:
    ok = curves.counts > 0
    ends = np.concatenate([curves.offsets[:-1][ok], curves.offsets[1:][ok] - 1])
    z = curves.points[ends, 2]
    inner = (z - z_range[0] > margin) & (z_range[1] - z > margin)
    re = r[ends[inner]]
    return np.array([np.sum(re > e) for e in RADIUS_EDGES[:-1]], float)


def measure(untied: Curves, radius: np.ndarray, classes: Classes, ply: np.ndarray, whole_hairs: np.ndarray,
            ellipse: tuple[float, float], z_range: tuple[float, float], wavenumber: float,
            plies: int, gap: float = 2.0, margin: float = 0.015) -> Measured:
    """A scan's flyaway split and radial statistics, as the ``flyaways`` stage takes them.

    Parameters
    ----------
    untied : Curves
        The curves in their ply's frame (X, Y, z).
    radius : ndarray
        Every vertex's normalised radius in the final ellipse's metric.
    classes : Classes
        Eq. 6's classes, thresholds in the same metric.
    ply : ndarray of int
        Each curve's ply.
    whole_hairs : ndarray of bool
        The hairs under the threshold (:func:`core.fit.flyaways.short_hairs`).
    ellipse : tuple of float
        (e_X, e_Y).
    z_range : tuple of float
        The sample's (z_start, z_end).
    wavenumber : float
        The fiber twist q.
    plies : int
        K.
    gap : float
        A break's gap in vertex spacings (:func:`core.fit.flyaways.fit_flyaways`).
    margin : float
        Ends this close to the sample's ends are the sample's, not CT's.

    Returns
    -------
    Measured
        The split and the statistics, per cm and ply.
    """
    ex, ey = ellipse
    b = float(np.sqrt(ex * ey))
    sel = (classes.label == FLYAWAY) | whole_hairs
    fly = untied.select(sel)
    fly = Curves(fly.points / np.array([ex, ey, 1.0]), fly.offsets)
    r_fly = np.concatenate([radius[untied.offsets[i]:untied.offsets[i + 1]] for i in np.flatnonzero(sel)]) \
        if sel.any() else np.empty(0)
    found = fit_flyaways(fly, r_fly, classes.flyaway_threshold, ply[sel], b, z_range,
                         whole_hairs=whole_hairs[sel], wavenumber=wavenumber, gap=gap)
    keep = classes.label != ALIEN
    on = untied.select(keep)
    r_on = radius[np.repeat(keep, untied.counts)]
    per = (z_range[1] - z_range[0]) * plies
    scatter = np.column_stack([classes.d_min[keep], classes.d_max[keep], untied.counts[keep]]).astype(float)
    return Measured(found, length_by_radius(on, r_on) / per, _ends_beyond(on, r_on, z_range, margin) / per,
                    float(np.mean(classes.flyaway_threshold)), per, scatter)


def pool(parts: list[Measured], lengths: np.ndarray) -> Measured:
    """Several samples' measurements as one: flyaway reach and tips pooled, profiles length-weighted.

    Parameters
    ----------
    parts : list of Measured
        One per sample.
    lengths : ndarray
        The samples' lengths.

    Returns
    -------
    Measured
        The pooled measurement.
    """
    if len(parts) == 1:
        return parts[0]
    w = np.asarray(lengths, float) / float(np.sum(lengths))
    f = [m.flyaways for m in parts]
    found = FlyawayFit(hairs=sum(x.hairs for x in f), loops=sum(x.loops for x in f),
                       hair_tips=[t for x in f for t in x.hair_tips],
                       loop_peaks=[t for x in f for t in x.loop_peaks],
                       slopes_z=[t for x in f for t in x.slopes_z],
                       slopes_theta=[t for x in f for t in x.slopes_theta],
                       hair_extent=sum(x.hair_extent for x in f), hair_reach=sum(x.hair_reach for x in f),
                       tip_outward=[t for x in f for t in x.tip_outward],
                       reach_from=float(np.average([x.reach_from for x in f], weights=w)))
    return Measured(found, sum(wi * m.length for wi, m in zip(w, parts)),
                    sum(wi * m.ends for wi, m in zip(w, parts)),
                    float(np.average([m.boundary for m in parts], weights=w)),
                    float(sum(m.per for m in parts)), np.concatenate([m.scatter for m in parts]))


def _helix(params: YarnParams) -> PlyHelix:
    """The generator's ply-centre helix (Eq. 4): ply i at angle 2 pi i / K + 2 pi z / alpha_ply."""
    return PlyHelix(plies=params.plies, radius=0.5 * params.ply_radius,
                    wavenumber=float(2.0 * np.pi / params.ply_pitch), phase=0.0)


def _damaged(curves: Curves, damage: ScanDamage, seed: int) -> Curves:
    """``curves`` damaged as measured: pieces of the scan's mean length and shape, its jitter and its
    vertex spacing's spread (no dust, nothing lost)."""
    resample = float(np.clip(np.sqrt(3.0) * damage.spacing_cv, 0.0, 0.6))
    return degrade(curves, seed, piece_length=max(damage.piece_length_mean, 1e-3),
                   piece_shape=damage.piece_shape, piece_spread=max(damage.piece_length_log_sd, 0.05),
                   jitter=damage.jitter_xy, resample=resample,
                   spacing=damage.spacing if damage.spacing > 0 else None, dust=0.0, drop=0.0)


@dataclass(frozen=True)
class _Split:
    """Regenerated, damaged curves classified as the scan's were (:func:`_split`)."""

    untied: Curves
    radius: np.ndarray
    classes: Classes
    ply: np.ndarray
    whole: np.ndarray
    params: YarnParams
    length: float

    @property
    def z_range(self) -> tuple[float, float]:
        """The regenerated sample's (z_start, z_end)."""
        return -0.5 * self.length, 0.5 * self.length

    @property
    def wavenumber(self) -> float:
        """The fitted fiber twist q (Eq. 2)."""
        return float(2.0 * np.pi / self.params.fiber_pitch)

    def measured(self, gap: float) -> Measured:
        """Measured as the scan was (:func:`measure`)."""
        p = self.params
        return measure(self.untied, self.radius, self.classes, self.ply, self.whole,
                       (p.ellipse_x, p.ellipse_y), self.z_range, self.wavenumber, p.plies, gap=gap)

    def followed(self) -> float:
        """The regular fibers followed across their gaps (:func:`core.fit.coverage.regular_lost_share`),
        per ply."""
        p = self.params
        cover = regular_lost_share(self.untied, self.classes.label, self.whole, self.ply, p.ellipse_x,
                                   p.ellipse_y, self.wavenumber, self.z_range, p.migration_min)
        return cover.followed / p.plies


def _split(curves: Curves, params: YarnParams, boundary: float, length: float, c_min: float, c_max: float,
           alien: np.ndarray | None = None) -> _Split:
    """Regenerated, damaged ``curves`` given to the plies and classified as the scan's were, split at
    the scan's ``boundary``; the alien thresholds are Eq. 6's own unless ``alien`` is given."""
    helix = _helix(params)
    ex, ey = params.ellipse_x, params.ellipse_y
    ply = reassign_plies(curves, helix, ex, ey)
    common = np.full(params.plies, boundary)

    def classes_of(ply: np.ndarray) -> tuple[Curves, np.ndarray, Classes]:
        un = untie(curves, helix, ply, length).curves
        r = radii(un, ex, ey)
        own = classify(un, ply, r, params.plies, c_min, c_max)
        t_alien = own.alien_threshold if alien is None else alien
        label = np.where(own.d_min > np.maximum(t_alien[ply], boundary), ALIEN,
                         np.where(own.d_max > boundary, FLYAWAY, REGULAR)).astype(np.int8)
        return un, r, Classes(label, own.d_min, own.d_max, t_alien, common)

    un, r, classes = classes_of(ply)
    again = reclaim_plies(curves, helix, ply, classes, ex, ey)
    if not np.array_equal(again, ply):
        ply = again
        un, r, classes = classes_of(ply)
    whole = short_hairs(un, r) & (classes.label == REGULAR)
    return _Split(un, r, classes, ply, whole, params, length)


def regenerate_rest(params: YarnParams, damage: ScanDamage, length: float, boundary: float, c_min: float,
                    c_max: float, seed: int = 1, yarn: Curves | None = None) -> tuple[Measured, np.ndarray]:
    """The fitted yarn without its hairs regenerated, damaged as measured and measured as the scan was.

    Parameters
    ----------
    params, damage, length, boundary, c_min, c_max, seed
        As for :func:`synthesize`.
    yarn : Curves, optional
        The yarn :func:`core.generate.generate` makes of ``params`` with ``seed``, when it is made.

    Returns
    -------
    tuple
        The measurement and the alien thresholds of Eq. 6 its split took (the hairs are split
        with the same).
    """
    if yarn is None:
        yarn = generate(params, Sample(length=length, spacing=0.01), seed=seed)
    pieces = _damaged(yarn.select(yarn.kind != HAIR), damage, seed)
    rest = _split(pieces, params, boundary, length, c_min, c_max)
    return rest.measured(damage.gap_segments), rest.classes.alien_threshold


def follow_bias(params: YarnParams, damage: ScanDamage, length: float, boundary: float, c_min: float,
                c_max: float, seed: int = 1, lost: float = 0.0) -> float:
    """Fibers followed per fiber drawn on the fitted yarn regenerated, damaged as measured and
    classified as the scan was (:func:`core.fit.coverage.lost_share`).

    The whole yarn is followed, hairs too (the scan's regular curves hold the hairs that pass for
    regular ones), and the count is the mean over :data:`_FOLLOW_REGENERATIONS` seeds from
    ``seed`` (one regeneration's count spreads by 3-5 %).

    Parameters
    ----------
    params, damage, length, boundary, c_min, c_max, seed
        As for :func:`synthesize`.
    lost : float
        The share of the pieces taken out at random after the damage (0: nothing lost).

    Returns
    -------
    float
        The fibers followed per ply over m.
    """
    followed = []
    for j in range(_FOLLOW_REGENERATIONS):
        yarn = generate(params, Sample(length=length, spacing=0.01), seed=seed + j)
        pieces = _damaged(yarn, damage, seed + j)
        if lost > 0:
            pieces = pieces.select(np.random.default_rng([seed + j, 1]).random(len(pieces)) >= lost)
        followed.append(_split(pieces, params, boundary, length, c_min, c_max).followed())
    return float(np.mean(followed)) / params.fibers_per_ply


def synthesize(params: YarnParams, damage: ScanDamage, length: float, boundary: float, c_min: float,
               c_max: float, seed: int = 1,
               rest: tuple[Measured, np.ndarray] | None = None) -> tuple[Measured, Measured, float]:
    """The fitted yarn regenerated, damaged as measured and measured as the scan was.

    The hairs are regenerated apart from the loops and fibers: the yarn
    without its hairs once, and the hairs of as many regenerations (seeds
    ``seed``, ``seed + 1``, ...) as give :data:`_MIN_HAIRS` hairs, each
    measured on its own, so that they lie as densely as the scan's.

    Parameters
    ----------
    params : YarnParams
        The fitted parameters.
    damage : ScanDamage
        The damage measured on the scan.
    length : float
        The regenerated sample's length (cm).
    boundary : float
        The scan's flyaway threshold (normalised, :attr:`Measured.boundary`): the regenerated
        curves are split at it, in every ply, so that both are measured beyond the same radius
        (Eq. 6 would give the regenerated yarn a threshold of its own).
    c_min, c_max : float
        Eq. 6's constants (the alien curves).
    seed : int
        Seed of the generator and of the damage.
    rest : tuple, optional
        The yarn without its hairs as :func:`regenerate_rest` made it with this ``seed``, when it
        was made already.

    Returns
    -------
    tuple
        (the yarn without its hairs, its hairs, the hair density they were drawn at: the
        fitted density times the regenerations), each measured per cm and ply of one sample.
    """
    sample = Sample(length=length, spacing=0.01)
    per_yarn = params.hair_density * length * params.plies
    reps = int(np.clip(np.ceil(_MIN_HAIRS / max(per_yarn, 1e-9)), 1, _MAX_REGENERATIONS))
    yarn = generate(params, sample, seed=seed)
    rest, alien = rest if rest is not None else regenerate_rest(params, damage, length, boundary, c_min,
                                                                c_max, seed, yarn)
    found = []
    for j in range(reps):
        y = yarn if j == 0 else generate(params, sample, seed=seed + j)
        hairs = _damaged(y.select(y.kind == HAIR), damage, seed + 7919 * (j + 1))
        if len(hairs):
            split = _split(hairs, params, boundary, length, c_min, c_max, alien)
            found.append(split.measured(damage.gap_segments))
    hairs = _sum(found, rest) if found else Measured(FlyawayFit(0, 0, [], [], [], [], 0.0), 0 * rest.length,
                                                        0 * rest.ends, boundary, rest.per)
    return rest, hairs, params.hair_density * reps


def _sum(parts: list[Measured], like: Measured) -> Measured:
    """Measurements of independent regenerations of one sample added up (per cm and ply of one)."""
    pooled = pool(parts, np.ones(len(parts)))
    n = len(parts)
    return Measured(pooled.flyaways, pooled.length * n, pooled.ends * n, pooled.boundary, like.per,
                    np.concatenate([m.scatter for m in parts]))


def _tip(found: FlyawayFit) -> float:
    return float(np.mean(found.hair_tips)) if found.hair_tips else 0.0


def calibrate_hairs(params: YarnParams, measured: Measured, damage: ScanDamage, length: float,
                    c_min: float, c_max: float, rounds: int = 3,
                    seed: int = 1) -> tuple[YarnParams, list[dict]]:
    """The hair density and tip radius with which the regenerated scan shows the measured hairs.

    Each round regenerates ``params`` (:func:`synthesize`) and takes, from
    the measured scan and the regenerated one alike, the hair pieces'
    radial length beyond the threshold per cm and ply (``reach``) and their mean tip
    radius. The regenerated reach is that of its loops and fibers (``A``)
    plus the hairs' ``B`` per unit hair density, so the density that lays
    the measured reach is ``(S - A) / B``. In every round but the last the
    drawn tip radius then moves so that the regenerated mean tip meets the
    measured one (the same estimator on both, so its bias cancels):
    proportionally in the first round, by a secant step after it (the
    regenerated tip rises about half as fast as the drawn one: tips lost
    at a break, tips lying in a neighbouring ply), at most 25 % a round;
    the z and theta spans move with it (the hair's slopes are kept). The
    last round sets the density for the tip it regenerated.

    Parameters
    ----------
    params : YarnParams
        The fitted parameters.
    measured : Measured
        The scan as measured (:func:`measure`), pooled over its samples.
    damage : ScanDamage
        The damage measured on the scan.
    length : float
        The regenerated sample's length.
    c_min, c_max : float
        Eq. 6's constants.
    rounds : int
        Rounds of regeneration (the last one sets the density only).
    seed : int
        The first round's seed.

    Returns
    -------
    tuple
        (the parameters with the calibrated hair density and tip radius; one dict per round,
        the density and tip it started from and what it found; the last round's
        :func:`synthesize` result, or None when no round ran).
    """
    history, last = [], None
    s_meas, tip_meas = measured.reach, _tip(measured.flyaways)
    tried: list[tuple[float, float]] = []  # (drawn tip, regenerated tip) of each round
    for k in range(rounds):
        if params.hair_density <= 0 or s_meas <= 0:
            break
        rest, hairs, drawn = synthesize(params, damage, length, measured.boundary, c_min, c_max,
                                        seed=seed + k)
        last = (rest, hairs, drawn)
        a, b = rest.reach, hairs.reach / drawn
        tip_syn = _tip(hairs.flyaways)
        history.append({"hair_density": round(params.hair_density, 6),
                        "tip": round(params.hair_span_radius.mean, 6), "reach_measured": round(s_meas, 6),
                        "reach_regenerated": round(a + b * params.hair_density, 6),
                        "reach_not_hairs": round(a, 6), "tip_measured": round(tip_meas, 6),
                        "tip_regenerated": round(tip_syn, 6)})
        if b <= 0:
            break
        density = float(max((s_meas - a) / b, 0.0))
        if k == rounds - 1 or tip_meas <= 0 or tip_syn <= 0:
            params = params.replace(hair_density=density)
            break
        # the regenerated tip rises more slowly than the drawn one (lost tips, tips in other plies):
        # a secant step once two rounds are in, a proportional one before
        drawn_tip = params.hair_span_radius.mean
        tried.append((drawn_tip, tip_syn))
        target = drawn_tip * tip_meas / tip_syn
        if len(tried) > 1:
            (t0, s0), (t1, s1) = tried[-2:]
            slope = (s1 - s0) / (t1 - t0) if t1 != t0 else 0.0
            if slope > 0.1:
                target = t1 + (tip_meas - s1) / slope
        ratio = float(np.clip(target / drawn_tip, 0.8, 1.25))
        params = params.replace(hair_density=density,
                                **{f: _scaled(getattr(params, f), ratio) for f in _TIP_FIELDS})
    return params, history, last


_TIP_FIELDS = ("hair_span_radius", "hair_span_z", "hair_span_theta")


def _scaled(v: Normal, ratio: float) -> Normal:
    return Normal(mean=v.mean * ratio, std=v.std * ratio)


def weighted_ks(a: np.ndarray, wa: np.ndarray, b: np.ndarray, wb: np.ndarray) -> float:
    """The Kolmogorov distance between two weighted samples' distributions (0 where either is empty).

    Parameters
    ----------
    a, b : ndarray
        The two samples.
    wa, wb : ndarray
        Their weights (non-negative).

    Returns
    -------
    float
        The largest difference of the two weighted empirical distribution functions.
    """
    if len(a) == 0 or len(b) == 0 or wa.sum() <= 0 or wb.sum() <= 0:
        return 0.0
    at = np.union1d(a, b)

    def cdf(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        order = np.argsort(x, kind="stable")
        cum = np.concatenate([[0.0], np.cumsum(w[order])]) / w.sum()
        return cum[np.searchsorted(x[order], at, side="right")]

    return float(np.max(np.abs(cdf(a, wa) - cdf(b, wb))))


def _scatter_distance(measured: Measured, rest: Measured, hairs: Measured, hair_share: float) -> dict:
    """Fig. 8's (d_min, d_max) scatter of the scan against the regenerated one: the Kolmogorov
    distance of each coordinate's distribution, curves weighted by their vertices (the regenerated
    hairs by the fitted density's share of them too), and the quantiles of d_max."""
    m = measured.scatter
    g = np.concatenate([rest.scatter, hairs.scatter])
    wg = np.concatenate([rest.scatter[:, 2], hair_share * hairs.scatter[:, 2]])
    out = {f"{name}_ks": round(weighted_ks(m[:, k], m[:, 2], g[:, k], wg), 6)
           for k, name in enumerate(("d_min", "d_max"))}
    levels = (0.5, 0.9, 0.99)
    for what, (x, w) in {"measured": (m[:, 1], m[:, 2]), "regenerated": (g[:, 1], wg)}.items():
        if len(x) and w.sum() > 0:
            order = np.argsort(x)
            at = np.minimum(np.searchsorted(np.cumsum(w[order]) / w.sum(), levels), len(x) - 1)
            out[f"d_max_quantiles_{what}"] = [round(float(v), 6) for v in x[order][at]]
    out["quantile_levels"] = list(levels)
    return out


def compare(measured: Measured, rest: Measured, hairs: Measured, hair_share: float) -> dict:
    """The measured and the regenerated scan on the radial statistics, and their mismatch.

    Parameters
    ----------
    measured : Measured
        The scan.
    rest, hairs : Measured
        The regenerated yarn without hairs and its hairs (:func:`synthesize`).
    hair_share : float
        The fitted hair density over the density the hairs were regenerated at.

    Returns
    -------
    dict
        Both profiles (length per cm per ply in each radius bin, ends beyond each bin's
        lower edge), the three compared figures of each and ``mismatch``, the largest
        relative difference, with ``threshold`` (:data:`MISMATCH_THRESHOLD`) and ``ok``;
        ``scatter``, Fig. 8's scatter compared (:func:`weighted_ks` of d_min and of d_max,
        d_max's quantiles), reported beside the mismatch, not part of it.
    """
    length = rest.length + hair_share * hairs.length
    ends = rest.ends + hair_share * hairs.ends
    regen = Measured(rest.flyaways, length, ends, rest.boundary, rest.per)
    names = ("length_inside_ply", "length_beyond_boundary", "ends_beyond_boundary")
    m, g = measured.beyond(), regen.beyond()
    rel = [abs(b - a) / a if a > 0 else (0.0 if b == 0 else 1.0) for a, b in zip(m, g)]
    mismatch = float(max(rel))

    def rounded(v) -> list:
        return [round(float(x), 6) for x in v]

    return {"radius_edges": rounded(RADIUS_EDGES), "boundary": round(measured.boundary, 6),
            "length_measured": rounded(measured.length), "length_regenerated": rounded(length),
            "ends_measured": rounded(measured.ends), "ends_regenerated": rounded(ends),
            "measured": dict(zip(names, rounded(m))), "regenerated": dict(zip(names, rounded(g))),
            "relative_difference": dict(zip(names, rounded(rel))),
            "mismatch": round(mismatch, 6), "threshold": MISMATCH_THRESHOLD,
            "ok": mismatch <= MISMATCH_THRESHOLD,
            "scatter": _scatter_distance(measured, rest, hairs, hair_share)}
