"""The fitting pipeline (Fig. 4): runs the stages in order, reports progress, pools samples.

:func:`fit_yarn` runs one function per stage of :data:`core.fit.options.STAGES`
over one :class:`~core.fit.state.FitState`, and
:func:`~core.fit.state.yarn_params` assembles the model's parameters from it.
The stages: ``axis`` (:mod:`~core.fit.axis`), ``plies`` (:mod:`~core.fit.plies`,
Eq. 5; then the pieces of broken fibers are joined, :mod:`~core.fit.chain`),
``untie`` (:mod:`~core.fit.untie`, Sec. 4.2), ``classify``
(:mod:`~core.fit.classify`, Eq. 6), ``migration`` (:mod:`~core.fit.migration`,
Eqs. 2, 3, 7, 8), ``density`` (:mod:`~core.fit.density`, Eqs. 9-10),
``flyaways`` (:mod:`~core.fit.flyaways`, Sec. 5.2, Eq. 11) and ``validate``
(:mod:`~core.fit.report`). docs/fitting.md describes each stage's estimator.

Several samples of one yarn are pooled: each gets its own axis, ply phase
and untying; the ply helix parameters are averaged weighted by sample
length, and all later stages run on the union of the samples' fibers with
densities divided by the total length.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from functools import partial

import numpy as np

from core.curves import Curves
from core.errors import FitError
from core.fit import report as fit_report
from core.fit.axis import fit_axis, to_axis_frame
from core.fit.centreline import fit_centreline, straighten
from core.fit.chain import join_pieces
from core.fit.classify import ALIEN, REGULAR, Classes, classify, radii, reclaim_plies
from core.fit.coverage import Coverage, follow_fibers, linked_fibers, regular_lost_share
from core.fit.damage import RADIUS_EDGES, measure_scan
from core.fit.density import fit_density
from core.fit.flyaways import (
    FlyawayFit,
    detectable_share,
    flyaway_params,
    lifted_humps,
    short_hairs,
)
from core.fit.intervals import fit_intervals
from core.fit.migration import fit_migration, fit_twist, refit_with_loops, winding
from core.fit.options import FitOptions, FitResult, MeasuredSample
from core.fit.orbits import fit_orbits
from core.fit.plies import (
    PlyHelix,
    assign_plies,
    check_helix,
    estimate_ply_centers,
    estimate_ply_count,
    fit_ply_helix,
)
from core.fit.report import MIN_HUMP_SHARE
from core.fit.state import FitState, FollowedHumps, SampleFit, yarn_params
from core.fit.synthesis import (
    Measured,
    calibrate_hairs,
    compare,
    follow_bias,
    pool,
    regenerate_rest,
    synthesize,
)
from core.fit.synthesis import measure as measure_scan_flyaways
from core.fit.untie import fiber_count, plane_crossings, reassign_plies, spans, untie, z_extent

__all__ = ["fit_yarn"]

Progress = Callable[[str, float], None]
Step = Callable[[float], None]
DEFAULT_OPTIONS = FitOptions()


class _Clock:
    def __init__(self, progress: Progress | None):
        self.progress = progress
        self.timings: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._t = time.perf_counter()
        self._cpu = time.process_time()

    def step(self, stage: str, fraction: float) -> None:
        if self.progress is not None:
            self.progress(stage, float(fraction))

    def done(self, stage: str) -> None:
        now, cpu = time.perf_counter(), time.process_time()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._t
        self.cpu[stage] = self.cpu.get(stage, 0.0) + cpu - self._cpu
        self._t, self._cpu = now, cpu
        self.step(stage, 1.0)


def fit_yarn(samples: MeasuredSample | Sequence[MeasuredSample], options: FitOptions = DEFAULT_OPTIONS,
             progress: Progress | None = None) -> FitResult:
    """Fit every parameter of the procedural yarn model to measured fibers (Secs. 4-5).

    Parameters
    ----------
    samples : MeasuredSample or sequence of them
        One or more measured pieces of the same yarn; they are pooled.
    options : FitOptions
        The fit's settings; every field has a working default.
    progress : callable(stage, fraction), optional
        Called as the stages advance; stage names are :data:`core.fit.options.STAGES`.

    Returns
    -------
    FitResult
        The fitted parameters, the JSON report of every stage and the seconds and CPU
        seconds per stage; with ``options.intervals``, every parameter's 90 % interval
        (:func:`core.fit.intervals.fit_intervals`, about half the fit's time more).

    Raises
    ------
    FitError
        Too few fibers, no yarn found, ply-centre curves contradicting the ply count, NaNs.
    """
    if isinstance(samples, MeasuredSample):
        samples = [samples]
    measured = list(samples)
    if not measured:
        raise FitError("no measured sample was given")
    clock = _Clock(progress)
    state = FitState(options=options, measured=measured, report={"samples": len(measured)})
    for name, stage in _STAGES:
        stage(state, partial(clock.step, name))
        clock.done(name)
    if options.intervals:
        state.report["intervals"] = fit_intervals(state, flyaway_stage, options.interval_replicates,
                                                  options.interval_seed)
        clock.done("intervals")
    return FitResult(params=state.params, report=state.report, timings=dict(clock.timings),
                     cpu_seconds=dict(clock.cpu), intervals=state.report.get("intervals", {}))


# -- axis ----------------------------------------------------------------------------------

def _check_curves(curves: Curves, what: str) -> None:
    if not np.all(np.isfinite(curves.points)):
        raise FitError(f"the {what} contain NaN or infinite coordinates")


def _prepare(sample: MeasuredSample, min_fibers: int) -> SampleFit:
    """One sample's yarn axis, its curves on the yarn and its ply centres, in the axis frame."""
    fibers = sample.fibers
    _check_curves(fibers, "fibers")
    fibers = fibers.select(fibers.counts >= 2)
    if len(fibers) < min_fibers:
        raise FitError(f"too few fibers to fit: {len(fibers)} curves with two or more vertices, "
                       f"at least {min_fibers} are needed")
    axis = first = fit_axis(fibers)
    frame = to_axis_frame(fibers, axis)
    # a bent yarn (core.fit.centreline): straightened along its centreline, then its axis refitted
    line = fit_centreline(frame.select(axis.inliers), axis.length)
    if line is not None:
        straight = straighten(frame, line)
        axis = fit_axis(straight)
        frame = to_axis_frame(straight, axis)
    inside = frame.select(axis.inliers)
    if len(inside) < min_fibers:
        raise FitError(f"too few fibers to fit: {len(inside)} curves lie on the yarn")
    centers = None
    if sample.ply_centers is not None:
        _check_curves(sample.ply_centers, "ply-centre curves")
        centers = to_axis_frame(sample.ply_centers.select(sample.ply_centers.counts >= 2), first)
        if line is not None:
            centers = to_axis_frame(straighten(centers, line), axis)
    return SampleFit(axis=axis, fibers=inside, centers=centers, centreline=line)


def _bend_radius(p: SampleFit) -> float | None:
    """The sample's bend radius for the report, None for a straight yarn."""
    r = p.centreline.radius if p.centreline is not None else np.inf
    return float(r) if np.isfinite(r) else None


def axis_stage(state: FitState, step: Step) -> None:
    """Stage ``axis``: each sample's yarn axis (a line through slab centroids) and its dust.

    The paper takes the axis as given; any tilt, offset, curve order or
    direction is accepted here, and a bent yarn is straightened along its
    centreline (:mod:`~core.fit.centreline`). Sets ``samples`` and ``lengths``.
    """
    state.samples = []
    for i, s in enumerate(state.measured):
        state.samples.append(_prepare(s, state.options.min_fibers))
        step((i + 1) / len(state.measured))
    state.report["axis"] = [{"tilt_rad": p.axis.tilt, "length": p.axis.length,
                             "dust_curves": int((~p.axis.inliers).sum()),
                             "bend_radius": _bend_radius(p),
                             "bow": p.centreline.bow if p.centreline is not None else 0.0}
                            for p in state.samples]
    state.lengths = np.array([p.axis.length for p in state.samples])
    state.damage = measure_scan([p.fibers for p in state.samples],
                                [(-0.5 * v, 0.5 * v) for v in state.lengths])
    state.report["damage"] = state.damage.as_report()


# -- plies ---------------------------------------------------------------------------------

def _ply_count(state: FitState) -> int:
    """K: given in the options, else the number of tracked centres, else estimated."""
    prepared = state.samples
    given = [p.centers for p in prepared if p.centers is not None]
    K = state.options.plies
    if K is None and given:
        K = len(given[0])
    if K is None:
        longest = max(prepared, key=lambda p: p.axis.length)
        K, scores = estimate_ply_count(longest.fibers, longest.axis.length, state.options.max_plies)
        state.report["ply_count_scores"] = {str(k): v for k, v in scores.items()}
    for p in prepared:
        if p.centers is not None and len(p.centers) != K:
            raise FitError(f"{len(p.centers)} ply-centre curves were given but the yarn has {K} plies")
    return K


def _near_ply_centre(points: np.ndarray, helix: PlyHelix, share: float = 0.25) -> np.ndarray:
    """Which points lie within ``share`` of the ply-centre distance of some ply's centre line."""
    near = np.zeros(len(points), bool)
    for ply in range(helix.plies):
        gap = points[:, :2] - helix.centers(points[:, 2], ply)
        near |= np.hypot(gap[:, 0], gap[:, 1]) < share * helix.radius
    return near


def ply_stage(state: FitState, step: Step) -> None:
    """Stage ``plies``: K and the ply-centre helix of Eqs. 4-5, per sample.

    With tracked centres, Eq. 5 by least squares; without, the helix is
    estimated from the fibers (:func:`~core.fit.plies.estimate_ply_centers`).
    The broken pieces of fibers are then joined (:mod:`core.fit.chain`), each
    curve assigned a ply, and the helix refitted to the fibers' orbits
    (:mod:`core.fit.orbits`). Sets ``plies`` and each sample's ``helix``,
    ``ply``, ``fibers`` and ``joins``.
    """
    options, prepared = state.options, state.samples
    K = state.plies = _ply_count(state)
    for i, p in enumerate(prepared):
        # tracked centres are a hint, checked against the fibers (core.fit.plies.check_helix)
        hint = check_helix(p.fibers, p.axis.length, fit_ply_helix(p.centers, K)) if p.centers is not None \
            else None
        if hint is not None:
            p.helix = hint
        else:
            _, p.ply, p.helix = estimate_ply_centers(p.fibers, p.axis.length, K)
        if options.join_pieces:
            chained = join_pieces(p.fibers, apart=partial(_near_ply_centre, helix=p.helix))
            p.fibers, p.joins = chained.curves, chained.joins
        if options.join_pieces or hint is not None:
            p.ply = assign_plies(p.fibers, p.helix)
        p.helix = fit_orbits(p.fibers, p.ply, p.helix)
        step((i + 1) / len(prepared))
    signs = {np.sign(p.helix.wavenumber) for p in prepared}
    if len(signs) > 1:
        raise FitError("the samples disagree on the ply twist direction; are they the same yarn?")
    state.report["plies"] = {"plies": K, "from_tracked_centres": [p.centers is not None for p in prepared],
                             "residual_rms": [p.helix.residual for p in prepared],
                             "joined_pieces": [p.joins for p in prepared],
                             "ply_radius": [p.helix.ply_radius for p in prepared],
                             "ply_pitch": [p.helix.pitch for p in prepared]}


# -- untie ---------------------------------------------------------------------------------

def _winding_share(curves: Curves, ex: float, ey: float) -> float:
    """The share of untied ``curves``' length (z spans) on curves that wind with one fiber twist
    inside their plies (:func:`~core.fit.migration.fit_twist`); 0 where none can be measured."""
    extent = z_extent(curves)
    try:
        _, _, twisting = fit_twist(curves, *_ellipse_xy(curves, ex, ey))
    except FitError:
        return 0.0
    return float(extent[twisting].sum() / max(extent.sum(), 1e-300))


def _better_untied(refit: Curves, own: Curves, ex: float, ey: float, slack: float = 0.1) -> bool:
    """Whether a sample's curves untied by the refit helix (``refit``) wind no worse than untied by
    its own (``own``): the share of their length that winds with the fiber twist falls by at most
    ``slack``.

    The untie stage's reassignment in the ellipse's metric moves a few fibers to their
    neighbouring ply, and the orbit fit on them then moves R_ply by under 0.1 % (the six
    external cases, fourteen family yarns). Where plies overlap heavily on a sample under a ply
    turn long, the orbit fit has other minima, and either helix may be the one in the wrong
    one: a 0.4 cm view of a K 5 yarn with e_X as large as the ply-centre distance went from
    R_ply 0.088 to 0.049 cm, and no fiber wound with its ply after that (refused); a 0.18 cm
    view with tracked centres had fallen to 0.041 cm in the plies stage and came back to 0.052
    (true 0.055) here. The refit that leaves more of the fibers winding with their ply is
    the one that follows the plies.
    """
    return _winding_share(refit, ex, ey) >= _winding_share(own, ex, ey) - slack


def untie_stage(state: FitState, step: Step) -> None:
    """Stage ``untie``: every ply moved onto the z axis, and its elliptical cross-section (Sec. 4.2).

    Each ply is turned back and shifted onto z (:func:`~core.fit.untie.untie`);
    the fibers' crossings of ``options.planes`` planes form the stacked
    cross-section (Fig. 7), and (e_X, e_Y) = 2 sigma of it. A second round
    reassigns the fibers to plies in that ellipse's metric and refits the
    helix to their orbits. Sets ``ellipse0``, ``cloud``, ``helix_radius``,
    ``ply_wavenumber`` and each sample's ``untied``.
    """
    prepared = state.samples
    ex0 = ey0 = 0.0
    for rnd in range(2):
        cloud = []
        for p in prepared:
            if rnd:
                ply = reassign_plies(p.fibers, p.helix, ex0, ey0)
                helix = fit_orbits(p.fibers, ply, p.helix)
                untied = untie(p.fibers, helix, ply, p.axis.length)
                # p.untied is the first round's, by the helix the refit started from
                if _better_untied(untied.curves, p.untied.curves, ex0, ey0):
                    p.ply, p.helix, p.untied = ply, helix, untied
            else:
                p.untied = untie(p.fibers, p.helix, p.ply, p.axis.length)
            half = 0.5 * p.axis.length
            pts, _ = plane_crossings(p.untied.curves, -half, half, state.options.planes)
            cloud.append(pts[:, :2])
        cloud = np.concatenate(cloud)
        if len(cloud) < 10:
            raise FitError("no yarn found: hardly any fiber crosses the yarn's cross-sections")
        ex0, ey0 = 2.0 * cloud.std(axis=0)
    state.ellipse0, state.cloud = (ex0, ey0), cloud
    state.helix_radius = float(np.average([p.helix.radius for p in prepared], weights=state.lengths))
    state.ply_wavenumber = float(np.average([p.helix.wavenumber for p in prepared], weights=state.lengths))
    state.report["plies"]["ply_radius_refitted"] = [p.helix.ply_radius for p in prepared]


# -- classify ------------------------------------------------------------------------------

def classify_stage(state: FitState, step: Step) -> None:
    """Stage ``classify``: regular, flyaway and alien curves by d_min and d_max, per ply (Eq. 6).

    Radii are measured in the provisional ellipse's metric. The flyaway
    curves that are another ply's regular fibers go back to it and the
    sample is classified again (:func:`~core.fit.classify.reclaim_plies`).
    Sets each sample's ``radius`` and ``classes`` (and ``ply``, ``untied``).
    """
    ex0, ey0 = state.ellipse0
    options = state.options

    def classified(p: SampleFit) -> None:
        p.radius = radii(p.untied.curves, ex0, ey0)
        p.classes = classify(p.untied.curves, p.ply, p.radius, state.plies, options.c_min, options.c_max)

    for p in state.samples:
        classified(p)
        ply = reclaim_plies(p.fibers, p.helix, p.ply, p.classes, ex0, ey0)
        if not np.array_equal(ply, p.ply):
            p.ply, p.untied = ply, untie(p.fibers, p.helix, ply, p.axis.length)
            classified(p)


# -- migration -----------------------------------------------------------------------------

def _ellipse_xy(curves: Curves, ex: float, ey: float) -> tuple[np.ndarray, np.ndarray]:
    """Every vertex's (X/e_X, Y/e_Y): the ply ellipse made a unit circle."""
    return curves.points[:, 0] / ex, curves.points[:, 1] / ey


def _pooled_span(regular: list[Curves], quarter_turn: float, fewest: int) -> float:
    """The least z extent of the curves that enter Eqs. 7-8: a quarter of a fiber turn, or, where
    fewer than ``fewest`` curves span that (a sample of a few millimetres, pieces of one or two
    millimetres), the extent of the ``4 fewest`` longest curves: their migration is pooled."""
    extent = np.sort(np.concatenate([z_extent(c) for c in regular]))[::-1]
    if len(extent) == 0 or (extent >= quarter_turn).sum() >= fewest:
        return quarter_turn
    return float(extent[min(4 * fewest, len(extent)) - 1])


def _regular(p: SampleFit) -> np.ndarray:
    """The curves of a sample Eq. 6 calls regular, less the hairs under the threshold and points."""
    return (p.classes.label == REGULAR) & ~p.whole_hairs & (z_extent(p.untied.curves) > 0)


def migration_stage(state: FitState, step: Step) -> None:
    """Stage ``migration``: the fiber twist (Eq. 2) and migration (Eqs. 3, 7-8), loops included.

    The regular curves, less the hairs under the threshold, give the twist
    q (:func:`~core.fit.migration.fit_twist`); the curves spanning a quarter
    of a fiber turn and winding with it then enter the grid fit of Eqs. 7-8
    (:func:`~core.fit.migration.fit_migration`) and its refit with a loop
    bump per migration hump (:func:`~core.fit.migration.refit_with_loops`).
    Sets ``fiber_wavenumber``, ``twist_rms``, ``regular``, ``regular_xy``,
    ``coverage``, ``migrated_share``, ``hump_share``, ``migration``, ``kept``, ``humps`` and
    each sample's ``whole_hairs``.
    """
    options, prepared = state.options, state.samples
    ex0, ey0 = state.ellipse0
    regular = []
    for p in prepared:
        p.whole_hairs = short_hairs(p.untied.curves, p.radius) & (p.classes.label == REGULAR)
        regular.append(p.untied.curves.select(_regular(p)))
    pooled = Curves.concat(regular)
    k_fib, _, _ = fit_twist(pooled, *_ellipse_xy(pooled, ex0, ey0))
    if k_fib == 0.0:
        raise FitError("the regular fibers show no twist inside their plies")
    min_span = 0.25 * abs(2.0 * np.pi / k_fib)
    # the regular fibers' length, as shares of their samples: the loops the migration fit counts
    # on what of it enters Eqs. 7-8 stand for the loops on all of it
    shares = [np.minimum(z_extent(c) / p.axis.length, 1.0) for c, p in zip(regular, prepared)]
    regular_length = sum(float(v.sum()) for v in shares)
    min_span = _pooled_span(regular, min_span, options.min_fibers)
    regular_all = regular
    regular = [c.select(z_extent(c) >= min_span) for c in regular]
    # each curve's sample length: its share of it makes the density stage count a broken fiber
    # once, and the loops of a broken piece ramp down to the sample's ends
    sample_length = np.concatenate([np.full(len(c), p.axis.length) for c, p in zip(regular, prepared)])
    reg = Curves.concat(regular)
    if len(reg) < options.min_fibers:
        raise FitError(f"too few regular fibers to fit migration: {len(reg)} span a quarter "
                       f"of a fiber turn, at least {options.min_fibers} are needed")
    x, y = _ellipse_xy(reg, ex0, ey0)
    k_fib, twist_rms, twisting = fit_twist(reg, x, y)
    reg, sample_length = reg.select(twisting), sample_length[twisting]
    state.coverage = np.minimum(z_extent(reg) / sample_length, 1.0)
    state.migrated_share = min(float(state.coverage.sum()) / regular_length, 1.0)
    x, y = _ellipse_xy(reg, ex0, ey0)
    mig, state.kept = fit_migration(reg, x, y, k_fib)
    state.migration, state.humps = refit_with_loops(reg, x, y, k_fib, mig, half_length=0.5 * sample_length)
    state.fiber_wavenumber, state.twist_rms = k_fib, twist_rms
    state.regular, state.regular_xy = reg, (x, y)
    # a loop lifts its fiber over one migration period (docs/model.md, step 4): a piece shows its
    # hump only where it spans half of one, or half the sample where the sample is shorter
    period = abs(2.0 * np.pi / k_fib) / max(state.migration.s, 1e-9)
    state.hump_share = sum(float(v[z_extent(c) >= 0.5 * min(period, p.axis.length)].sum())
                           for v, c, p in zip(shares, regular_all, prepared)) / max(regular_length, 1e-12)
    if state.hump_share < MIN_HUMP_SHARE:
        state.followed = _followed_humps(prepared, ex0, ey0, k_fib, state.migration.r_min, min_span,
                                         regular_length)
        if state.followed is not None:
            state.migrated_share = state.followed.share


def _followed_humps(prepared: list[SampleFit], ex0: float, ey0: float, k: float, r_min: float,
                    min_span: float, regular_length: float) -> FollowedHumps | None:
    """The loop humps of the regular pieces followed across their gaps into fibers, for pieces too
    short to show a hump themselves (a loop spans a migration period, docs/model.md step 4).

    Each sample's regular pieces are linked as :func:`~core.fit.coverage.follow_fibers` links them
    for m, each fiber's pieces put end to end; the fibers spanning a quarter turn and winding with
    the twist ``k`` are fitted as the pieces are (Eqs. 7-8 and a loop bump per hump,
    :func:`~core.fit.migration.refit_with_loops`). None where fewer than two fibers remain.
    """
    chains, lengths, held = [], [], []
    for p in prepared:
        use = _regular(p)
        c = p.untied.curves.select(use)
        extent = z_extent(c)
        for members in linked_fibers(follow_fibers(c, p.ply[use], ex0, ey0, k, r_min)):
            pieces = [c[j] for j in members]
            chains.append(np.concatenate([q if q[-1, 2] >= q[0, 2] else q[::-1] for q in pieces]))
            lengths.append(p.axis.length)
            held.append(min(float(extent[members].sum()) / p.axis.length, 1.0))
    fibers = Curves.from_list(chains)
    lengths, held = np.asarray(lengths), np.asarray(held)
    use = z_extent(fibers) >= min_span
    fibers, lengths, held = fibers.select(use), lengths[use], held[use]
    if len(fibers) < 2:
        return None
    twisting = winding(fibers, *_ellipse_xy(fibers, ex0, ey0), k)
    fibers, lengths, held = fibers.select(twisting), lengths[twisting], held[twisting]
    if len(fibers) < 2:
        return None
    x, y = _ellipse_xy(fibers, ex0, ey0)
    fit, _ = fit_migration(fibers, x, y, k)
    _, humps = refit_with_loops(fibers, x, y, k, fit, half_length=0.5 * lengths)
    return FollowedHumps(humps, np.hypot(x, y), min(float(held.sum()) / max(regular_length, 1e-12), 1.0))


# -- density -------------------------------------------------------------------------------

def density_stage(state: FitState, step: Step) -> None:
    """Stage ``density``: epsilon, beta of Eqs. 9-10 and the scale of the fitted radii R_i.

    Each curve weighs its share of its sample's length; the R_i of pieces
    under a loop their fit cannot tell from R_i (``humps.hidden``) are upper
    bounds (:func:`~core.fit.density.fit_density`). The scale lambda
    turns the provisional ellipse into the final one: (e_X, e_Y) =
    lambda (e_X0, e_Y0). Sets ``density``, ``ellipse`` and ``balanced``.
    """
    state.density = fit_density(state.migration.radius, weights=state.coverage, bounds=state.humps.hidden)
    ex0, ey0 = state.ellipse0
    ex, ey = ex0 * state.density.scale, ey0 * state.density.scale
    state.ellipse = (ex, ey)
    state.balanced = float(np.sqrt(ex * ey))


# -- flyaways ------------------------------------------------------------------------------

def _sample_flyaways(state: FitState, p: SampleFit) -> tuple[Measured, float]:
    """One sample's hairs and loops (Sec. 5.2) and radial statistics, and the summed z spans of its
    non-hair fibers."""
    scale = state.density.scale
    c = p.classes
    classes = Classes(c.label, c.d_min / scale, c.d_max / scale, c.alien_threshold / scale,
                      c.flyaway_threshold / scale)
    half = 0.5 * p.axis.length
    found = measure_scan_flyaways(p.untied.curves, p.radius / scale, classes, p.ply, p.whole_hairs,
                                  state.ellipse, (-half, half), state.fiber_wavenumber, state.plies,
                                  gap=state.damage.gap_segments)
    extent = spans(p.untied.curves, (-half, half))
    return found, float(extent[c.label != ALIEN].sum()) - found.flyaways.hair_extent


def _coverage(state: FitState, p: SampleFit) -> Coverage:
    """What the scan kept of one sample's regular fibers (:func:`~core.fit.coverage.regular_lost_share`)."""
    half = 0.5 * p.axis.length
    return regular_lost_share(p.untied.curves, p.classes.label, p.whole_hairs, p.ply, *state.ellipse,
                              state.fiber_wavenumber, (-half, half), state.migration.r_min)


def fiber_estimate(state: FitState, bias: float) -> int:
    """m from the regular fibers followed across the scan's gaps, less what the following adds itself.

    The fibers followed at the samples' middles (:func:`~core.fit.coverage.lost_share`, the
    samples' mean weighted by length, over K) count the fibers whose length the scan lost too,
    but the following links pieces of different fibers and carries lonely ends on, and where
    length is lost it loses fibers, more or less by the yarn and the damage. A regeneration of
    the fitted yarn damaged as the scan was shows how many fibers it follows per fiber drawn
    (:func:`~core.fit.synthesis.follow_bias`); the scan's followed count over it is m.

    Parameters
    ----------
    state : FitState
        A state whose samples' ``coverage`` is set.
    bias : float
        The follow bias that corrects the count.

    Returns
    -------
    int
        m so estimated (at least 1), or the length's count where the regeneration follows no fiber.
    """
    if bias <= 0:
        return state.fibers_per_ply
    followed = float(np.average([p.coverage.followed for p in state.samples], weights=state.lengths))
    return max(1, int(round(followed / (state.plies * bias))))


def flyaway_stage(state: FitState, step: Step) -> None:
    """Stage ``flyaways``: rho_loop, rho_hair and the flyaway shapes (Sec. 5.2, Eq. 11), and m.

    The flyaway curves of Eq. 6 and the hairs under the threshold are split
    into hairs and loops (Fig. 14, :func:`~core.fit.flyaways.fit_flyaways`);
    the migration humps the loop model lifted are loops on regular fibers.
    m counts the z spans of the non-hair, non-alien curves (Sec. 4.2's
    L_total / (L_ply K)), a count of what the scan kept; where the regular
    fibers followed across the gaps of lost material, corrected by what the
    following makes of the fitted yarn regenerated with nothing lost
    (:func:`fiber_estimate`), are more, the yarn is regenerated at that m
    with as much lost as the scan lacks, m is the count corrected by that
    regeneration's following (at least the length's count), and the loops
    are divided by the share kept (docs/fitting.md, "lost material"). With
    ``options.calibrate_flyaways`` the hair density and tip radius are then
    those with which the fitted yarn, regenerated and damaged as the scan
    was, shows the measured hairs (:func:`~core.fit.synthesis.calibrate_hairs`).
    The loops too small to lift their hump visibly
    are added by the share of them the fitted yarn draws
    (:func:`~core.fit.flyaways.detectable_share`), and those on the regular
    pieces too short for Eqs. 7-8 by ``migrated_share``. Sets ``flyaways``,
    ``hairs``, ``loops``, ``fibers_per_ply``, ``kept_share``, ``rest``, ``follow_bias``,
    ``follow_bias_lost``, ``regular_loops``, ``regular_loop_count``,
    ``flyaway_fields``, ``loop_share`` and ``params``.
    """
    hairs = loops = 0
    parts = []
    extent_sum = 0.0
    scans = []
    for p in state.samples:
        scan, extent = _sample_flyaways(state, p)
        found = scan.flyaways
        scans.append(scan)
        parts.append(found)
        hairs += found.hairs
        loops += found.loops
        p.coverage = _coverage(state, p)
        extent_sum += extent
    total = state.total_length
    state.fibers_per_ply = fiber_count(extent_sum, total, state.plies)
    state.kept_share = 1.0
    if state.followed is None:
        x, y = state.regular_xy
        reg_loops, reg_count = lifted_humps(state.humps, np.hypot(x, y) / state.density.scale, state.balanced)
    else:  # pieces too short to show their humps: the humps of the fibers they were followed into
        f = state.followed
        reg_loops, reg_count = lifted_humps(f.humps, f.radius / state.density.scale, state.balanced)
    parts.append(FlyawayFit(hairs=0, loops=reg_count, hair_tips=[], loop_peaks=reg_loops,
                            slopes_z=[], slopes_theta=[], hair_extent=0.0))
    loops += reg_count
    state.flyaways, state.hairs, state.loops, state.regular_loops = parts, hairs, loops, reg_loops
    state.regular_loop_count = reg_count
    state.flyaway_fields = flyaway_params(parts, total, state.plies, state.balanced)
    # lifted humps count only the loops that lift their hump by MIN_GAIN: add the share unseen
    if reg_loops:
        state.loop_share = detectable_share(yarn_params(state), min(float(state.lengths.mean()), 2.0))
    state.params = yarn_params(state)
    state.scan = pool(scans, state.lengths)
    options = state.options
    # the regenerations' damage, length, flyaway threshold and Eq. 6's constants: the scan's
    like_scan = (state.damage, float(state.lengths.max()), state.scan.boundary, options.c_min, options.c_max)
    if state.follow_bias is None:
        state.follow_bias = follow_bias(state.params, *like_scan)
        if options.validate_fit:  # the regenerate-and-compare check's, at the length's m
            state.rest = regenerate_rest(state.params, *like_scan)
    held = state.fibers_per_ply
    m = fiber_estimate(state, state.follow_bias)
    if m > held:
        if state.follow_bias_lost is None:
            state.follow_bias_lost = follow_bias(state.params.replace(fibers_per_ply=m), *like_scan,
                                                 lost=1.0 - held / m)
        m = max(held, fiber_estimate(state, state.follow_bias_lost))
    if m > held:
        state.kept_share = held / m
        state.fibers_per_ply = m
        state.params = yarn_params(state)
    if options.calibrate_flyaways:
        state.params, rounds, state.synthesis = calibrate_hairs(
            state.params, state.scan, state.damage, float(state.lengths.max()), options.c_min, options.c_max)
        state.report["hair_calibration"] = rounds


# -- validate ------------------------------------------------------------------------------

def validate_stage(state: FitState, step: Step) -> None:
    """Stage ``validate``: the per-stage report, the regenerate-and-compare check and, unless turned
    off, the undamaged regeneration's profile.

    The check compares the scan with the fitted yarn regenerated and damaged
    as the scan was (:func:`core.fit.synthesis.compare`, on the hair
    calibration's last regeneration, or one made here when the calibration is
    off); a mismatch over its threshold adds a warning to ``report["warnings"]``.
    See :func:`core.fit.report.stage_report` and :func:`core.fit.report.validate`.
    """
    options = state.options
    length = state.scan.length
    state.report["damage"]["length_by_radius"] = {
        "radius_edges": [round(float(v), 6) for v in RADIUS_EDGES],
        "share": [round(float(v), 6) for v in length / max(float(length.sum()), 1e-12)]}
    if state.synthesis is None and options.validate_fit and state.params.hair_density > 0:
        state.synthesis = synthesize(state.params, state.damage, float(state.lengths.max()),
                                     state.scan.boundary, options.c_min, options.c_max, rest=state.rest)
    if state.synthesis is not None:
        rest, hairs, drawn = state.synthesis
        check = compare(state.scan, rest, hairs, state.params.hair_density / drawn)
        state.report["synthesis"] = check
        if not check["ok"]:
            worst = max(check["relative_difference"], key=check["relative_difference"].get)
            state.report.setdefault("warnings", []).append(
                f"the fitted yarn, regenerated and damaged as the scan was, does not reproduce the scan: "
                f"{worst.replace('_', ' ')} differs by {100 * check['relative_difference'][worst]:.0f} % "
                f"(threshold {100 * check['threshold']:.0f} %); its flyaway parameters may be wrong")
    state.report.update(fit_report.stage_report(
        prepared=state.samples, cloud=state.cloud, ellipse0=state.ellipse0, scale=state.density.scale,
        twist_rms=state.twist_rms, migration=state.migration, kept=state.kept, density=state.density,
        flyaways=state.flyaways, hairs=state.hairs, loops=state.loops, options=options))
    state.report["flyaways"]["detectable_loop_share"] = state.loop_share
    state.report["density"]["radii_as_bounds"] = int(state.humps.hidden.sum())
    state.report["flyaways"]["migrated_share"] = state.migrated_share
    state.report["flyaways"]["hump_share"] = state.hump_share
    state.report["flyaways"]["loops_on_followed_fibers"] = state.followed is not None
    period = abs(state.params.fiber_pitch) / max(state.params.migration_frequency, 1e-9)
    short = fit_report.sampling_warnings(state.lengths, state.params.ply_pitch, state.hump_share, period)
    if short:
        state.report.setdefault("warnings", []).extend(short)
    state.report["coverage"] = [{"kept_share": p.coverage.share, "fibers_followed": p.coverage.followed,
                                 "fibers_held": p.coverage.held, "gaps_bridged": p.coverage.links,
                                 "gap_length": p.coverage.gap_length} for p in state.samples]
    state.report["lost_material"] = {
        "fibers_per_ply": state.fibers_per_ply, "kept_share": state.kept_share,
        "follow_bias": state.follow_bias, "follow_bias_lost": state.follow_bias_lost}
    if options.validate_fit:
        state.report["validation"] = fit_report.validate(state.params, state.samples, state.total_length,
                                                         options)


_STAGES: tuple[tuple[str, Callable[[FitState, Step], None]], ...] = (
    ("axis", axis_stage), ("plies", ply_stage), ("untie", untie_stage), ("classify", classify_stage),
    ("migration", migration_stage), ("density", density_stage), ("flyaways", flyaway_stage),
    ("validate", validate_stage))
