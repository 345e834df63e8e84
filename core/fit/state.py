"""The state the fitting stages share, and the model's parameters assembled from it.

:class:`FitState` holds what the stages of :mod:`core.fit.pipeline` have
produced so far, :class:`SampleFit` what they did to one measured sample;
each field names the stage that sets it. :func:`yarn_params` is the one
place the fitted quantities become :class:`~core.model.YarnParams`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from core.curves import Curves
from core.fit.axis import YarnAxis
from core.fit.centreline import Centreline
from core.fit.classify import Classes
from core.fit.coverage import Coverage
from core.fit.damage import ScanDamage
from core.fit.density import DensityFit
from core.fit.flyaways import FlyawayFit
from core.fit.migration import LoopHumps, MigrationFit
from core.fit.options import FitOptions, MeasuredSample
from core.fit.plies import PlyHelix
from core.fit.synthesis import Measured
from core.fit.untie import UntiedPlies
from core.model import MAX_FIBERS_PER_PLY, MAX_PITCH, YarnParams

__all__ = ["SampleFit", "FollowedHumps", "FitState", "yarn_params"]


@dataclass(frozen=True)
class FollowedHumps:
    """The loop humps of the regular fibers followed across their gaps (``migration``, where the
    pieces are too short to show their own; :func:`core.fit.pipeline.migration_stage`).

    ``humps`` is the fit with a loop bump per migration hump, ``radius`` every vertex's
    provisional normalised radius, ``share`` the share of the regular fibers' length the fitted
    fibers' pieces hold.
    """

    humps: LoopHumps
    radius: np.ndarray
    share: float


@dataclass
class SampleFit:
    """One measured sample as the stages transform it; every curve in the sample's axis frame.

    Attributes
    ----------
    axis : YarnAxis
        ``axis``: the sample's yarn axis, its length L and which curves are dust.
    fibers : Curves
        ``axis``: the curves on the yarn, in the axis frame; ``plies``: broken pieces joined.
    centers : Curves or None
        The tracked ply centres in the axis frame, when given.
    helix : PlyHelix
        ``plies``: the ply-centre helix of Eq. 5 (rho, k, theta_1), refitted to the
        fibers' orbits; ``untie``: refitted again after the fibers are reassigned.
    ply : ndarray of int
        ``plies``, ``untie``: each curve's ply.
    joins : int
        ``plies``: how many broken pieces were joined end to end.
    untied : UntiedPlies
        ``untie``: the curves in their ply's frame (X, Y, z), Sec. 4.2.
    radius : ndarray
        ``classify``: every vertex's distance from its ply centre in the provisional
        ellipse metric, ``||(X/e_X0, Y/e_Y0)||``.
    classes : Classes
        ``classify``: Eq. 6's labels (regular, flyaway, alien), d_min, d_max, thresholds.
    whole_hairs : ndarray of bool
        ``migration``: the regular curves that are hairs under the flyaway threshold.
    coverage : Coverage
        ``flyaways``: what the scan kept of the regular fibers (the share m is divided by).
    centreline : Centreline or None
        ``axis``: the bent yarn's centreline the curves were straightened along, None when
        the yarn is straight.
    """

    axis: YarnAxis
    fibers: Curves
    centers: Curves | None
    helix: PlyHelix = field(init=False)
    ply: np.ndarray | None = None
    joins: int = 0
    untied: UntiedPlies = field(init=False)
    radius: np.ndarray = field(init=False)
    classes: Classes = field(init=False)
    whole_hairs: np.ndarray = field(init=False)
    centreline: Centreline | None = None
    coverage: Coverage = field(init=False)


@dataclass
class FitState:
    """What the stages have produced so far; each field is named with the stage that sets it.

    Attributes
    ----------
    options : FitOptions
        The fit's settings.
    measured : list of MeasuredSample
        The input samples.
    report : dict
        The JSON report, filled stage by stage (:mod:`core.fit.report`).
    samples : list of SampleFit
        ``axis``: one per measured sample, in their order.
    lengths : ndarray
        ``axis``: each sample's length L along its axis.
    damage : ScanDamage
        ``axis``: the damage the scan shows (:func:`core.fit.damage.measure_scan`).
    plies : int
        ``plies``: K, given, counted from the tracked centres, or estimated.
    helix_radius : float
        ``untie``: rho of Eq. 5, the ply centres' distance from the axis, length-weighted
        over the samples (R_ply = 2 rho).
    ply_wavenumber : float
        ``untie``: k = 2 pi / alpha_ply of Eq. 4, length-weighted over the samples.
    ellipse0 : tuple of float
        ``untie``: (e_X, e_Y) as twice the standard deviation of the stacked cross-section
        (Sec. 4.2), before the density stage's scale.
    cloud : ndarray, shape (n, 2)
        ``untie``: the stacked cross-section (Fig. 7), (X, Y) of the plane crossings.
    fiber_wavenumber : float
        ``migration``: q = 2 pi / alpha, the fiber twist of Eq. 2 inside the plies.
    twist_rms : float
        ``migration``: RMS residual (radians) of the twist fit.
    regular : Curves
        ``migration``: the regular curves that enter Eqs. 7-8.
    regular_xy : tuple of ndarray
        ``migration``: their vertices in the provisional ellipse metric, (X/e_X0, Y/e_Y0).
    migration : MigrationFit
        ``migration``: Eqs. 7-8's grid fit (R_min, R_max, s; every R_i, theta_i0).
    kept : ndarray of bool
        ``migration``: the vertices the grid fit kept (the rest lie on loops).
    humps : LoopHumps
        ``migration``: the fit with a loop bump per migration hump.
    coverage : ndarray
        ``migration``: each regular curve's share of its sample's length (its weight in Eq. 10).
    migrated_share : float
        ``migration``: the share of the regular fibers' length (summed ``coverage`` of the curves
        Eq. 6 calls regular, less the hairs under the threshold) that enters Eqs. 7-8.
    hump_share : float
        ``migration``: the share of that length in pieces spanning half a migration period (half the
        sample, where it is shorter) or more, on which a loop's hump shows
        (:func:`core.fit.report.sampling_warnings`).
    followed : FollowedHumps or None
        ``migration``: where ``hump_share`` is under :data:`core.fit.report.MIN_HUMP_SHARE`, the
        humps of the pieces followed into fibers, on which the loops are counted instead.
    density : DensityFit
        ``density``: epsilon, beta (Eqs. 9-10) and the scale lambda of the radii.
    ellipse : tuple of float
        ``density``: (e_X, e_Y), the provisional ellipse times lambda.
    balanced : float
        ``density``: b = sqrt(e_X e_Y).
    flyaways : list of FlyawayFit
        ``flyaways``: one per sample, then one for the loops on regular fibers.
    hairs, loops : int
        ``flyaways``: hairs and loops counted.
    fibers_per_ply : int
        ``flyaways``: m, the summed z spans of the non-hair, non-alien curves / (L K), or the
        regular fibers followed across the scan's gaps where they are more
        (:func:`core.fit.pipeline.fiber_estimate`).
    kept_share : float
        ``flyaways``: the share of the fibers' length the scan kept (the length's m over m; 1
        where the following finds no more fibers than the length holds).
    rest : tuple or None
        ``flyaways``: the fitted yarn without hairs, regenerated and damaged as the scan was, at
        the length's m (:func:`core.fit.synthesis.regenerate_rest`), for the regenerate-and-compare
        check (with ``validate_fit``); made once, as the follow biases.
    follow_bias : float or None
        ``flyaways``: fibers followed per fiber drawn on the fitted yarn regenerated and damaged
        as the scan was (:func:`core.fit.synthesis.follow_bias`); made once, the bootstrap's
        replicates reuse it.
    follow_bias_lost : float or None
        ``flyaways``: the same at the m the following gives, with as large a share of its pieces
        lost as the scan lacks; made where that m is more than the length's count, once.
    flyaway_fields : dict
        ``flyaways``: the flyaway fields of :class:`~core.model.YarnParams` (Sec. 5.2).
    regular_loops : list of float
        ``flyaways``: peak radii of the loops on regular fibers (lifted migration humps).
    regular_loop_count : float
        ``flyaways``: the loops those humps make up, each counted on the curve that holds
        its hump's centre (:func:`core.fit.flyaways.lifted_humps`).
    scan : Measured
        ``flyaways``: the flyaway split and radial statistics of the samples, pooled
        (:func:`core.fit.synthesis.measure`).
    synthesis : tuple or None
        ``flyaways``: the last regeneration of the hair calibration (:func:`core.fit.synthesis.synthesize`).
    loop_share : float
        ``flyaways``: the share of drawn loops that lift their hump enough to be counted.
    params : YarnParams
        ``flyaways``: the fitted parameters (:func:`yarn_params`).
    """

    options: FitOptions
    measured: list[MeasuredSample]
    report: dict
    samples: list[SampleFit] = field(init=False)
    lengths: np.ndarray = field(init=False)
    damage: ScanDamage = field(init=False)
    plies: int = field(init=False)
    helix_radius: float = field(init=False)
    ply_wavenumber: float = field(init=False)
    ellipse0: tuple[float, float] = field(init=False)
    cloud: np.ndarray = field(init=False)
    fiber_wavenumber: float = field(init=False)
    twist_rms: float = field(init=False)
    regular: Curves = field(init=False)
    regular_xy: tuple[np.ndarray, np.ndarray] = field(init=False)
    migration: MigrationFit = field(init=False)
    kept: np.ndarray = field(init=False)
    humps: LoopHumps = field(init=False)
    coverage: np.ndarray = field(init=False)
    migrated_share: float = 1.0
    hump_share: float = 1.0
    followed: FollowedHumps | None = None
    density: DensityFit = field(init=False)
    ellipse: tuple[float, float] = field(init=False)
    balanced: float = field(init=False)
    flyaways: list[FlyawayFit] = field(init=False)
    hairs: int = field(init=False)
    loops: int = field(init=False)
    fibers_per_ply: int = field(init=False)
    kept_share: float = 1.0
    rest: tuple | None = None
    follow_bias: float | None = None
    follow_bias_lost: float | None = None
    flyaway_fields: dict = field(init=False)
    regular_loops: list[float] = field(init=False)
    regular_loop_count: float = 0.0
    scan: Measured = field(init=False)
    synthesis: tuple | None = None
    loop_share: float = 1.0
    params: YarnParams = field(init=False)

    @property
    def total_length(self) -> float:
        """The summed length of the samples, the L of every density."""
        return float(self.lengths.sum())


def yarn_params(state: FitState) -> YarnParams:
    """The model's parameters (Table 1) from what the stages fitted.

    Parameters
    ----------
    state : FitState
        A state through the ``flyaways`` stage's counts and ``flyaway_fields``.

    Returns
    -------
    YarnParams
        R_ply = 2 rho and alpha_ply = 2 pi / k (Eq. 4; MAX_PITCH for untwisted
        plies), m capped at the model's bound, (e_X, e_Y) from the density
        stage, epsilon and beta clipped to [0, 0.5] and [0, 100],
        alpha = 2 pi / q and R_min, R_max, s (Eqs. 2-3), and the flyaway
        fields; rho_loop is raised by the loops on regular fibers too small to
        be seen and those on the regular pieces too short for the migration
        fit, 1 / (``loop_share`` ``migrated_share``) - 1 times those counted
        (``loop_share`` taken as at least 0.5), and all of them over ``kept_share``: the loops
        on the length the scan lost are not there to count.
    """
    dens, mig, fa = state.density, state.migration, state.flyaway_fields
    k_ply, (ex, ey) = state.ply_wavenumber, state.ellipse
    seen = max(state.loop_share, 0.5) * state.migrated_share
    unseen = state.regular_loop_count * (1.0 / seen - 1.0)
    return YarnParams(
        plies=state.plies, fibers_per_ply=int(min(state.fibers_per_ply, MAX_FIBERS_PER_PLY)),
        ply_radius=2.0 * state.helix_radius,
        ply_pitch=float(2.0 * np.pi / k_ply) if k_ply != 0 else MAX_PITCH,
        ellipse_x=float(ex), ellipse_y=float(ey),
        density_epsilon=float(np.clip(dens.epsilon, 0, 0.5)),
        density_beta=float(np.clip(dens.beta, 0, 100)),
        fiber_pitch=float(2.0 * np.pi / state.fiber_wavenumber), migration_min=float(mig.r_min),
        migration_max=float(mig.r_max), migration_frequency=float(mig.s),
        loop_density=(fa["loop_density"] + unseen / (state.total_length * state.plies)) / state.kept_share,
        hair_density=fa["hair_density"],
        loop_max_radius=fa["loop_max_radius"], hair_min_radius=fa["hair_min_radius"],
        hair_span_radius=fa["hair_span_radius"], hair_span_z=fa["hair_span_z"],
        hair_span_theta=fa["hair_span_theta"])
