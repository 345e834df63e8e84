"""The fitting pipeline (Fig. 4): runs the stages in order, reports progress, pools samples.

Stages (:data:`core.fit.options.STAGES`): ``axis`` (:mod:`~core.fit.axis`),
``plies`` (:mod:`~core.fit.plies`, Eq. 5; then the pieces of broken fibers
are joined, :mod:`~core.fit.chain`), ``untie`` (:mod:`~core.fit.untie`,
Sec. 4.2), ``classify`` (:mod:`~core.fit.classify`, Eq. 6), ``migration``
(:mod:`~core.fit.migration`, Eqs. 2, 3, 7, 8), ``density``
(:mod:`~core.fit.density`, Eqs. 9-10), ``flyaways`` (:mod:`~core.fit.flyaways`,
Sec. 5.2) and ``validate`` (:mod:`~core.fit.report`).

Several samples of one yarn are pooled: each gets its own axis, ply phase
and untying; the ply helix parameters are averaged weighted by sample
length, and all later stages run on the union of the samples' fibers with
densities divided by the total length.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from core.curves import Curves
from core.errors import FitError
from core.fit import report as fit_report
from core.fit.axis import YarnAxis, fit_axis, to_axis_frame
from core.fit.chain import join_pieces
from core.fit.classify import ALIEN, FLYAWAY, REGULAR, Classes, classify, radii
from core.fit.density import fit_density
from core.fit.flyaways import (
    FlyawayFit,
    detectable_share,
    fit_flyaways,
    flyaway_params,
    lifted_humps,
    short_hairs,
)
from core.fit.migration import fit_migration, fit_twist, refit_with_loops
from core.fit.options import FitOptions, FitResult, MeasuredSample
from core.fit.orbits import fit_orbits
from core.fit.plies import (
    PlyHelix,
    assign_plies,
    estimate_ply_centers,
    estimate_ply_count,
    fit_ply_helix,
)
from core.fit.untie import UntiedPlies, fiber_count, plane_crossings, reassign_plies, spans, untie, z_extent
from core.model import YarnParams

__all__ = ["fit_yarn"]

Progress = Callable[[str, float], None]
DEFAULT_OPTIONS = FitOptions()


@dataclass
class _Sample:
    axis: YarnAxis
    fibers: Curves
    centers: Curves | None
    helix: PlyHelix | None = None
    ply: np.ndarray | None = None
    untied: UntiedPlies | None = None
    classes: Classes | None = None
    r: np.ndarray | None = None
    hairs: np.ndarray | None = None
    joins: int = 0


class _Clock:
    def __init__(self, progress: Progress | None):
        self.progress = progress
        self.timings: dict[str, float] = {}
        self._t = time.perf_counter()

    def step(self, stage: str, fraction: float) -> None:
        if self.progress is not None:
            self.progress(stage, float(fraction))

    def done(self, stage: str) -> None:
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._t
        self._t = now
        self.step(stage, 1.0)


def _check_curves(curves: Curves, what: str) -> None:
    if not np.all(np.isfinite(curves.points)):
        raise FitError(f"the {what} contain NaN or infinite coordinates")


def _prepare(sample: MeasuredSample, min_fibers: int) -> _Sample:
    fibers = sample.fibers
    _check_curves(fibers, "fibers")
    fibers = fibers.select(fibers.counts >= 2)
    if len(fibers) < min_fibers:
        raise FitError(f"too few fibers to fit: {len(fibers)} curves with two or more vertices, "
                       f"at least {min_fibers} are needed")
    axis = fit_axis(fibers)
    inside = fibers.select(axis.inliers)
    if len(inside) < min_fibers:
        raise FitError(f"too few fibers to fit: {len(inside)} curves lie on the yarn")
    centers = None
    if sample.ply_centers is not None:
        _check_curves(sample.ply_centers, "ply-centre curves")
        centers = to_axis_frame(sample.ply_centers.select(sample.ply_centers.counts >= 2), axis)
    return _Sample(axis=axis, fibers=to_axis_frame(inside, axis), centers=centers)


def fit_yarn(samples: MeasuredSample | Sequence[MeasuredSample], options: FitOptions = DEFAULT_OPTIONS,
             progress: Progress | None = None) -> FitResult:
    """Fit every parameter of the procedural yarn model to measured fibers (Secs. 4-5).

    Parameters
    ----------
    samples : MeasuredSample or sequence of them
        One or more measured pieces of the same yarn; they are pooled.
    options : FitOptions
    progress : callable(stage, fraction), optional
        Called as the stages advance; stage names are :data:`core.fit.options.STAGES`.

    Raises
    ------
    FitError
        Too few fibers, no yarn found, ply-centre curves contradicting the ply count, NaNs.
    """
    if isinstance(samples, MeasuredSample):
        samples = [samples]
    samples = list(samples)
    if not samples:
        raise FitError("no measured sample was given")
    clock = _Clock(progress)
    rep: dict = {"samples": len(samples)}

    # -- axis ------------------------------------------------------------------------------
    prepared = []
    for i, s in enumerate(samples):
        prepared.append(_prepare(s, options.min_fibers))
        clock.step("axis", (i + 1) / len(samples))
    rep["axis"] = [{"tilt_rad": p.axis.tilt, "length": p.axis.length,
                    "dust_curves": int((~p.axis.inliers).sum())} for p in prepared]
    clock.done("axis")

    # -- plies -----------------------------------------------------------------------------
    given = [p.centers for p in prepared if p.centers is not None]
    K = options.plies
    if K is None and given:
        K = len(given[0])
    if K is None:
        longest = max(prepared, key=lambda p: p.axis.length)
        K, scores = estimate_ply_count(longest.fibers, longest.axis.length, options.max_plies)
        rep["ply_count_scores"] = {str(k): v for k, v in scores.items()}
    for p in prepared:
        if p.centers is not None and len(p.centers) != K:
            raise FitError(f"{len(p.centers)} ply-centre curves were given but the yarn has {K} plies")
    for i, p in enumerate(prepared):
        if p.centers is not None:
            p.helix = fit_ply_helix(p.centers, K)
        else:
            _, p.ply, p.helix = estimate_ply_centers(p.fibers, p.axis.length, K)
        if options.join_pieces:
            chained = join_pieces(p.fibers, apart=partial(_near_ply_centre, helix=p.helix))
            p.fibers, p.joins = chained.curves, chained.joins
        if options.join_pieces or p.centers is not None:
            p.ply = assign_plies(p.fibers, p.helix)
        p.helix = fit_orbits(p.fibers, p.ply, p.helix)
        clock.step("plies", (i + 1) / len(prepared))
    lengths = np.array([p.axis.length for p in prepared])
    signs = {np.sign(p.helix.wavenumber) for p in prepared}
    if len(signs) > 1:
        raise FitError("the samples disagree on the ply twist direction; are they the same yarn?")
    rep["plies"] = {"plies": K, "from_tracked_centres": [p.centers is not None for p in prepared],
                    "residual_rms": [p.helix.residual for p in prepared],
                    "joined_pieces": [p.joins for p in prepared],
                    "ply_radius": [p.helix.ply_radius for p in prepared],
                    "ply_pitch": [p.helix.pitch for p in prepared]}
    clock.done("plies")

    # -- untie -----------------------------------------------------------------------------
    ex0 = ey0 = 0.0
    for rnd in range(2):
        cloud = []
        for p in prepared:
            if rnd:
                p.ply = reassign_plies(p.fibers, p.helix, ex0, ey0)
                p.helix = fit_orbits(p.fibers, p.ply, p.helix)
            p.untied = untie(p.fibers, p.helix, p.ply, p.axis.length)
            half = 0.5 * p.axis.length
            pts, _ = plane_crossings(p.untied.curves, -half, half, options.planes)
            cloud.append(pts[:, :2])
        cloud = np.concatenate(cloud)
        if len(cloud) < 10:
            raise FitError("no yarn found: hardly any fiber crosses the yarn's cross-sections")
        ex0, ey0 = 2.0 * cloud.std(axis=0)
    rho = float(np.average([p.helix.radius for p in prepared], weights=lengths))
    k_ply = float(np.average([p.helix.wavenumber for p in prepared], weights=lengths))
    rep["plies"]["ply_radius_refitted"] = [p.helix.ply_radius for p in prepared]
    clock.done("untie")

    # -- classify --------------------------------------------------------------------------
    for p in prepared:
        p.r = radii(p.untied.curves, ex0, ey0)
        p.classes = classify(p.untied.curves, p.ply, p.r, K, options.c_min, options.c_max)
    clock.done("classify")

    # -- migration -------------------------------------------------------------------------
    regular = []
    for p in prepared:
        p.hairs = short_hairs(p.untied.curves, p.r) & (p.classes.label == REGULAR)
        use = (p.classes.label == REGULAR) & ~p.hairs & (z_extent(p.untied.curves) > 0)
        regular.append(p.untied.curves.select(use))
    k_fib, twist_rms, _ = fit_twist(Curves.concat(regular), *_xy(Curves.concat(regular), ex0, ey0))
    if k_fib == 0.0:
        raise FitError("the regular fibers show no twist inside their plies")
    min_span = 0.25 * abs(2.0 * np.pi / k_fib)
    regular = [c.select(z_extent(c) >= min_span) for c in regular]
    # each curve's sample length: its share of it makes the density stage count a broken fiber
    # once, and the loops of a broken piece ramp down to the sample's ends
    sample_length = np.concatenate([np.full(len(c), p.axis.length) for c, p in zip(regular, prepared)])
    reg = Curves.concat(regular)
    if len(reg) < options.min_fibers:
        raise FitError(f"too few regular fibers to fit migration: {len(reg)} span a quarter "
                       f"of a fiber turn, at least {options.min_fibers} are needed")
    x, y = _xy(reg, ex0, ey0)
    k_fib, twist_rms, twisting = fit_twist(reg, x, y)
    reg, sample_length = reg.select(twisting), sample_length[twisting]
    coverage = np.minimum(z_extent(reg) / sample_length, 1.0)
    x, y = _xy(reg, ex0, ey0)
    mig, kept = fit_migration(reg, x, y, k_fib)
    mig, humps = refit_with_loops(reg, x, y, k_fib, mig, half_length=0.5 * sample_length)
    clock.done("migration")

    # -- density ---------------------------------------------------------------------------
    dens = fit_density(mig.radius, weights=coverage)
    ex, ey = ex0 * dens.scale, ey0 * dens.scale
    b = float(np.sqrt(ex * ey))
    clock.done("density")

    # -- flyaways --------------------------------------------------------------------------
    hairs = loops = 0
    fly_parts = []
    extent_sum = 0.0
    for p in prepared:
        cur = p.untied.curves
        r = p.r / dens.scale
        lab = p.classes.label
        thr = p.classes.flyaway_threshold / dens.scale
        whole = p.hairs
        sel = (lab == FLYAWAY) | whole
        fly = cur.select(sel)
        fly = Curves(fly.points / np.array([ex, ey, 1.0]), fly.offsets)
        rf = np.concatenate([r[cur.offsets[i]:cur.offsets[i + 1]] for i in np.flatnonzero(sel)]) \
            if sel.any() else np.empty(0)
        half = 0.5 * p.axis.length
        fa = fit_flyaways(fly, rf, thr, p.ply[sel], b, (-half, half), whole_hairs=whole[sel],
                          wavenumber=k_fib)
        fly_parts.append(fa)
        hairs += fa.hairs
        loops += fa.loops
        ext = spans(cur, (-half, half))
        extent_sum += float(ext[lab != ALIEN].sum()) - fa.hair_extent
    total = float(lengths.sum())
    m = fiber_count(extent_sum, total, K)
    reg_loops = lifted_humps(humps, np.hypot(x, y) / dens.scale, b)
    fly_parts.append(FlyawayFit(hairs=0, loops=len(reg_loops), hair_tips=[], loop_peaks=reg_loops,
                                slopes_z=[], slopes_theta=[], hair_extent=0.0))
    loops += len(reg_loops)
    fa = flyaway_params(fly_parts, total, K, b)

    params = YarnParams(
        plies=K, fibers_per_ply=int(min(m, 5000)), ply_radius=2.0 * rho,
        ply_pitch=float(2.0 * np.pi / k_ply) if k_ply != 0 else 1e6,
        ellipse_x=float(ex), ellipse_y=float(ey),
        density_epsilon=float(np.clip(dens.epsilon, 0, 0.5)),
        density_beta=float(np.clip(dens.beta, 0, 100)),
        fiber_pitch=float(2.0 * np.pi / k_fib), migration_min=float(mig.r_min),
        migration_max=float(mig.r_max), migration_frequency=float(mig.s),
        loop_density=fa["loop_density"], hair_density=fa["hair_density"],
        loop_max_radius=fa["loop_max_radius"], hair_min_radius=fa["hair_min_radius"],
        hair_span_radius=fa["hair_span_radius"], hair_span_z=fa["hair_span_z"],
        hair_span_theta=fa["hair_span_theta"])
    # lifted humps count only the loops that lift their hump by MIN_GAIN: add the share unseen
    share = detectable_share(params, min(float(lengths.mean()), 2.0)) if reg_loops else 1.0
    unseen = len(reg_loops) * (1.0 / max(share, 0.5) - 1.0)
    params = params.model_copy(update={"loop_density": params.loop_density + unseen / (total * K)})
    clock.done("flyaways")

    rep.update(fit_report.stage_report(
        prepared=prepared, cloud=cloud, ellipse0=(ex0, ey0), scale=dens.scale, twist_rms=twist_rms,
        migration=mig, kept=kept, density=dens, flyaways=fly_parts, hairs=hairs, loops=loops,
        options=options))
    rep["flyaways"]["detectable_loop_share"] = share

    # -- validate --------------------------------------------------------------------------
    if options.validate_fit:
        rep["validation"] = fit_report.validate(params, prepared, total, options)
    clock.done("validate")
    return FitResult(params=params, report=rep, timings=dict(clock.timings))


def _near_ply_centre(points: np.ndarray, helix: PlyHelix, share: float = 0.25) -> np.ndarray:
    """Which points lie within ``share`` of the ply-centre distance of some ply's centre line."""
    near = np.zeros(len(points), bool)
    for ply in range(helix.plies):
        gap = points[:, :2] - helix.centers(points[:, 2], ply)
        near |= np.hypot(gap[:, 0], gap[:, 1]) < share * helix.radius
    return near


def _xy(curves: Curves, ex: float, ey: float) -> tuple[np.ndarray, np.ndarray]:
    return curves.points[:, 0] / ex, curves.points[:, 1] / ey
