"""Stage "migration": fiber twist alpha (Eq. 2) and migration R_min, R_max, s (Eqs. 3, 7, 8).

Works on regular fibers in the circular ply frame ``(x, y) = (X/e_X, Y/e_Y)``.

Twist. A fiber's angle in its ply is ``theta(z) = 2 pi z / alpha + theta_i``;
migration and the generator's perturbation only scale the radius, so the
angle is exactly linear in z. alpha (with its sign) is the pooled slope of
the unwrapped angles, one intercept per fiber, weighted by ``r^2`` since an
angle's error grows as ``1/r`` near the ply centre.

Migration (Eqs. 7-8). With the twist known, a fiber's radius follows
``R_i m(z)``, ``m = R_min + (R_max - R_min) (cos(s theta + theta_i0) + 1) / 2``.
Since the angle already matches, Eq. 8's error reduces to the squared
radius error, integrated over z (trapezoid weights). For each grid point
``(R_min, s)`` and every fiber, the best ``R_i`` is linear least squares and
the best phase ``theta_i0`` is found on a fine grid, all from ten
per-fiber sums, so the whole grid costs one pass over the vertices per ``s``
(:func:`core.fit.kernels.grid_errors`, fiber by fiber on every core).
``R_max`` and the radius scale are the same degree of freedom (scaling
``R_max``, ``R_min`` by ``a`` and ``R_i`` by ``1/a`` draws the same fiber), so
``R_max = 1`` as in all of the authors' files and the grid spans
``R_min / R_max`` and ``s``; the scale goes into ``e_X``, ``e_Y``
(:mod:`core.fit.density`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from core.curves import Curves
from core.errors import FitError
from core.fit import kernels

__all__ = ["MigrationFit", "LoopHumps", "HumpSums", "hump_sums", "fit_twist", "winding", "fit_migration",
           "fit_loop_humps", "open_ends",
           "refit_with_loops", "vertex_weights"]


def vertex_weights(curves: Curves) -> np.ndarray:
    """Trapezoid weights of every vertex for an integral over z along its curve.

    Parameters
    ----------
    curves : Curves
        Curves, z along the yarn.

    Returns
    -------
    ndarray
        One weight per vertex; a curve's weights sum to its summed |dz|.
    """
    z = curves.points[:, 2]
    seg = curves.segment_ids()
    d = np.abs(np.diff(z)) * (seg[1:] == seg[:-1])
    w = np.zeros_like(z)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def _unwrapped(curves: Curves, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    phi = np.arctan2(y, x)
    d = np.diff(phi)
    d = (d + np.pi) % (2 * np.pi) - np.pi
    seg = curves.segment_ids()
    d[seg[1:] != seg[:-1]] = 0.0
    out = np.concatenate([[0.0], np.cumsum(d)])
    # restart every curve at its own first angle
    first = np.repeat(out[curves.offsets[:-1]] - phi[curves.offsets[:-1]], curves.counts)
    return out - first


def fit_twist(curves: Curves, x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray]:
    """The pooled angular slope of the fibers inside their plies, ``k = 2 pi / alpha`` (Eq. 2).

    Curves that do not wind with the ply (hairs, strays) are left out of the
    pooled slope, and the pipeline leaves them out of Eqs. 7-8 too.

    Parameters
    ----------
    curves : Curves
        Untied regular curves.
    x, y : ndarray
        Every vertex's (X/e_X, Y/e_Y).

    Returns
    -------
    k : float
        The fiber wavenumber, radians per unit length.
    rms : float
        RMS residual of the angles about the pooled slope, radians.
    twisting : ndarray of bool
        The curves whose own slope is within 50 % of ``k``.

    Raises
    ------
    FitError
        When the curves are too short to measure a slope.
    """
    seg = curves.segment_ids()
    n = len(curves)
    phi = _unwrapped(curves, x, y)
    z = curves.points[:, 2]
    w = (x * x + y * y) * vertex_weights(curves)
    keep = np.ones(n, bool)
    k = 0.0
    for _ in range(3):
        zm, pm, szz, szp, good = _slope_sums(seg, n, z, phi, w * keep[seg])
        if szz.sum() <= 0:
            raise FitError("the regular fibers are too short to measure their twist")
        k = float(szp.sum() / szz.sum())
        own = np.where(szz > 0, szp / np.where(szz > 0, szz, 1), k)
        keep = (np.abs(own - k) <= 0.5 * abs(k) + 1e-9) & good
    res = phi - pm[seg] - k * (z - zm[seg])
    rms = float(np.sqrt(np.sum(w * keep[seg] * res ** 2) / max(np.sum(w * keep[seg]), 1e-300)))
    return k, rms, keep


def winding(curves: Curves, x: np.ndarray, y: np.ndarray, k: float) -> np.ndarray:
    """Which curves wind with the fiber twist ``k``: each one's own angular slope (as
    :func:`fit_twist` measures the pooled one) within 50 % of it.

    Parameters
    ----------
    curves : Curves
        Untied regular curves.
    x, y : ndarray
        Every vertex's (X/e_X, Y/e_Y).
    k : float
        The fiber wavenumber.

    Returns
    -------
    ndarray of bool
        One flag per curve.
    """
    w = (x * x + y * y) * vertex_weights(curves)
    phi = _unwrapped(curves, x, y)
    _, _, szz, szp, good = _slope_sums(curves.segment_ids(), len(curves), curves.points[:, 2], phi, w)
    own = szp / np.where(szz > 0, szz, 1)
    return good & (szz > 0) & (np.abs(own - k) <= 0.5 * abs(k) + 1e-9)


def _slope_sums(seg: np.ndarray, n: int, z: np.ndarray, phi: np.ndarray, w: np.ndarray) -> tuple:
    """Per curve: the weighted means of z and of the angle, the sums of squares and products of
    their deviations (the least-squares slope is the ratio) and whether the curve has weight."""
    sw = np.bincount(seg, w, n)
    good = sw > 0
    zm = np.where(good, np.bincount(seg, w * z, n) / np.where(good, sw, 1), 0)
    pm = np.where(good, np.bincount(seg, w * phi, n) / np.where(good, sw, 1), 0)
    dz, dp = z - zm[seg], phi - pm[seg]
    return zm, pm, np.bincount(seg, w * dz * dz, n), np.bincount(seg, w * dz * dp, n), good


@dataclass(frozen=True)
class MigrationFit:
    """Result of Eqs. 7-8: the grid optimum and every fiber's R_i, theta_i0 and error."""

    r_min: float
    r_max: float
    s: float
    radius: np.ndarray
    phase: np.ndarray
    error: np.ndarray
    grid_r_min: np.ndarray
    grid_s: np.ndarray
    grid_error: np.ndarray

    @property
    def total_error(self) -> float:
        return float(self.error.sum())

    def model_radius(self, curves: Curves, k: float) -> np.ndarray:
        """The fitted radius ``R_i m(z)`` (Eq. 3) at every vertex of ``curves``.

        Parameters
        ----------
        curves : Curves
            The curves the fit was made on.
        k : float
            The fiber wavenumber.

        Returns
        -------
        ndarray
            One radius per vertex.
        """
        seg = curves.segment_ids()
        c0, c1 = 0.5 * (self.r_max + self.r_min), 0.5 * (self.r_max - self.r_min)
        theta = abs(k) * curves.points[:, 2]
        return self.radius[seg] * (c0 + c1 * np.cos(self.s * theta + self.phase[seg]))


def fit_migration(curves: Curves, x: np.ndarray, y: np.ndarray, k: float,
                  rounds: int = 3, outlier_ratio: float = 1.2) -> tuple[MigrationFit, np.ndarray]:
    """Eqs. 7-8, robust to loops: refit without the vertices far above the fitted radius.

    A loop (Sec. 5.1) pulls a stretch of a fiber out of the ply. Loops whose
    peak stays under the flyaway threshold of Eq. 6 remain among the
    regular fibers, and their bumps inflate R_i and the radial variation
    the grid must explain (R_min too low). Vertices whose radius exceeds
    ``outlier_ratio`` times the fitted ``R_i m(z)`` (the generator's own
    perturbation stays within 1.125) are dropped and the grid refitted.

    Parameters
    ----------
    curves : Curves
        Untied regular curves.
    x, y : ndarray
        Every vertex's (X/e_X, Y/e_Y).
    k : float
        The fiber wavenumber (:func:`fit_twist`).
    rounds : int
        Grid fits, each without the outliers of the one before.
    outlier_ratio : float
        See above.

    Returns
    -------
    fit : MigrationFit
        R_min, R_max, s, every R_i and theta_i0, and the grid's error surface.
    kept : ndarray of bool
        The vertices kept.
    """
    w = vertex_weights(curves)
    keep = np.ones(len(w), bool)
    r = np.hypot(x, y)
    theta = abs(k) * curves.points[:, 2]
    fit = None
    for _ in range(rounds):
        fit = _grid_fit(curves, r, w * keep, theta)
        model = fit.model_radius(curves, k)
        new = r <= outlier_ratio * model + 1e-12
        if np.array_equal(new, keep):
            break
        keep = new
    return fit, keep


def _grid_fit(curves: Curves, r: np.ndarray, w: np.ndarray, theta: np.ndarray,
              r_min_grid: np.ndarray | None = None, s_grid: np.ndarray | None = None,
              phases: int = 32) -> MigrationFit:
    """Grid search of Eq. 7 over (R_min, s) with every fiber's best (R_i, theta_i0) (Eq. 8).

    A coarse grid is followed by a finer one around its optimum. The grid
    starts at the smallest ``s`` whose migration completes one cycle over the
    longer fibers' z extent (90th percentile, as pieces of broken fibers are
    short): below it, ``m`` is nearly constant along each fiber and the free
    phase ``theta_i0`` lets every fiber fit any slow trend of its radius, a
    degenerate optimum (R_min -> 0, s -> 0) of Eq. 7 that says nothing about
    migration. Slower migration cannot be timed from the
    sample and is reported at that smallest ``s``.
    """
    r_min_grid = np.linspace(0.0, 1.0, 26) if r_min_grid is None else r_min_grid
    starts = curves.offsets[:-1]
    span = float(np.quantile(np.maximum.reduceat(theta, starts) - np.minimum.reduceat(theta, starts), 0.9))
    s_lo = 2.0 * np.pi / max(span, 1e-12)
    s_grid = np.linspace(s_lo, max(4.0, 2.0 * s_lo), 48) if s_grid is None else s_grid
    ph = np.linspace(0.0, 2 * np.pi, phases, endpoint=False)
    offsets = curves.offsets
    surface = np.empty((len(r_min_grid), len(s_grid)))
    for j, s in enumerate(s_grid):
        surface[:, j] = kernels.grid_errors(offsets, w, r, theta, s, r_min_grid, ph)[0].sum(axis=1)
    i, j = np.unravel_index(np.argmin(surface), surface.shape)
    dr = r_min_grid[1] - r_min_grid[0]
    ds = s_grid[1] - s_grid[0]
    fine_r = np.clip(r_min_grid[i] + dr * np.linspace(-1, 1, 11), 0.0, 1.0)
    fine_s = np.maximum(s_grid[j] + ds * np.linspace(-1, 1, 11), s_grid[0])
    ph_f = np.linspace(0.0, 2 * np.pi, 4 * phases, endpoint=False)
    best = (np.inf, 0.0, 0.0)
    for s in fine_s:
        tot = kernels.grid_errors(offsets, w, r, theta, s, fine_r, ph_f)[0].sum(axis=1)
        q = int(np.argmin(tot))
        if tot[q] < best[0]:
            best = (float(tot[q]), float(fine_r[q]), float(s))
    _, rmin, s = best
    err, q, radius = (v[0] for v in kernels.grid_errors(offsets, w, r, theta, s, np.array([rmin]), ph_f))
    return MigrationFit(r_min=rmin, r_max=1.0, s=s, radius=radius, phase=ph_f[q],
                        error=err, grid_r_min=r_min_grid, grid_s=s_grid,
                        grid_error=surface)


@dataclass(frozen=True)
class LoopHumps:
    """Per-fiber helix with one loop bump per migration hump (Eq. 3 times the loop ramp).

    ``radius``, ``phase`` are every fiber's R_i, theta_i0; ``gain`` is the
    loop gain ``g`` of every vertex's hump (0 where the hump carries no loop)
    and ``hump`` the hump's index, unique over the fibers. ``hidden`` marks
    the fibers (pieces, mostly) that lie under a hump that may carry a loop
    but are too short for the loop's ramp to show: their R_i and a loop's
    gain are one column, so R_i takes both and is only an upper bound of
    the fiber's base radius (loops only lift). ``centred`` marks the
    vertices whose curve holds their hump's centre, where a loop peaks: a
    piece of a broken fiber may end inside a hump whose centre lies on the
    next piece (None: every curve holds its humps' centres).
    """

    radius: np.ndarray
    phase: np.ndarray
    error: np.ndarray
    gain: np.ndarray
    hump: np.ndarray
    hidden: np.ndarray
    centred: np.ndarray | None = None


@dataclass(frozen=True)
class HumpSums:
    """Per-phase weighted sums of a fit of :func:`fit_loop_humps`, free of R_min.

    ``m = c0 + c1 cos(psi)`` is linear in ``c0 = (1 + R_min) / 2`` and
    ``c1 = (1 - R_min) / 2``, so every sum of the per-phase least squares is
    a quadratic form in (c0, c1) of sums over powers of ``cos(psi)``; they
    are taken once over the vertices and an R_min scan then costs
    O(fibers x humps) per R_min instead of O(vertices). ``peak`` is each
    hump's largest radius, ``whole`` whether the fiber covers the hump's
    centre: a loop lifts an interior maximum of the fiber (docs/model.md, step 4),
    and a bump on the edge of a hump cut off by the fiber's end would fit a
    0.5 % wobble with a gain of 0.2 or more. A piece of a broken fiber is not
    its fiber: a hump cut off by an end the fiber goes on past (``open_ends``
    of :func:`hump_sums`) is whole too.

    All phases are held at once: ``fiber`` is (5, phases, fibers); the flat
    ``hump`` (8, humps), ``peak`` and ``whole`` hold each fiber's own humps
    only, those its vertices lie on (a piece of a broken fiber covers a few
    of the sample's humps, so holding every fiber's every hump would grow
    with pieces times length): hump ``j`` of fiber ``seg`` at phase ``q`` is
    ``first[q, seg] + j - low[q, seg]``, and the humps of (q, seg) run to the
    next one's first. The sums are taken by :func:`core.fit.kernels.hump_sums`.
    """

    phases: np.ndarray
    fiber: np.ndarray
    hump: np.ndarray
    first: np.ndarray
    low: np.ndarray
    peak: np.ndarray
    whole: np.ndarray
    rr: np.ndarray


def _fiber_ends(curves: Curves, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every curve's smallest and largest ``theta``: where its loops' ramps may end."""
    starts = curves.offsets[:-1]
    return np.minimum.reduceat(theta, starts), np.maximum.reduceat(theta, starts)


def _loop_ramp(psi: np.ndarray, to_lo: np.ndarray, to_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every vertex's hump ``j`` and the ramp ``h`` by which a loop on that hump lifts it.

    The generator (docs/model.md, step 4) ramps a loop from the minimum before the
    maximum ``psi = 2 pi j`` to the one after, ``sin(pi/2 (t - k0) / (k - k0))``,
    which is ``cos(d / 2)`` on a whole hump (``d = psi - 2 pi j``); where the
    fiber ends before the hump's minimum, the ramp starts at the fiber's end
    instead: ``cos(pi/2 |d| / w)`` with ``w`` the distance from the maximum to
    that end. ``to_lo``, ``to_hi`` are every vertex's distance in ``psi`` to
    its fiber's ends. On a migration period several times the sample's length
    every loop is such a truncated one, and a ramp that ran on past
    the ends would read it as a larger R_i.
    """
    j = _hump_index(psi)
    d = psi - 2 * np.pi * j
    width = np.minimum(np.where(d <= 0, to_lo - d, to_hi + d), np.pi)
    ramp = np.cos(0.5 * np.pi * np.minimum(np.abs(d) / np.maximum(width, 1e-12), 1.0))
    return j, ramp


def _hump_index(psi: np.ndarray) -> np.ndarray:
    """The migration hump ``j`` of every phase ``psi``: the one centred on ``psi = 2 pi j``."""
    return np.floor(psi / (2 * np.pi) + 0.5).astype(np.int64)


def hump_sums(curves: Curves, r: np.ndarray, w: np.ndarray, theta: np.ndarray, s: float,
              phases: int = 64, ends: tuple[np.ndarray, np.ndarray] | None = None,
              open_ends: tuple[np.ndarray, np.ndarray] | None = None) -> HumpSums:
    """The sums of :func:`fit_loop_humps` for every phase of a grid (see :class:`HumpSums`).

    Parameters
    ----------
    curves : Curves
        Untied regular curves.
    r : ndarray
        Every vertex's normalised radius.
    w : ndarray
        Every vertex's weight (:func:`vertex_weights`).
    theta : ndarray
        Every vertex's fiber angle ``|k| z``.
    s : float
        The migration frequency.
    phases : int
        Phases theta_i0 of the grid.
    ends : tuple of ndarray, optional
        Every curve's ``theta`` where its fiber ends (default: the curves' own ends).
    open_ends : tuple of ndarray of bool, optional
        Per curve, whether its fiber goes on beyond its lower and its upper end (a piece
        broken inside the sample): a hump the piece's end cuts there is still an interior
        maximum of the fiber, so it counts as whole (default: no curve goes on).

    Returns
    -------
    HumpSums
        Per-phase, per-hump weighted sums, free of R_min.
    """
    seg = curves.segment_ids()
    n = len(curves)
    lo, hi = _fiber_ends(curves, theta) if ends is None else ends
    grid = np.linspace(0.0, 2 * np.pi, phases, endpoint=False)
    # every fiber's humps at every phase: those from its first vertex's to its last's
    own_lo, own_hi = _fiber_ends(curves, theta)
    low = _hump_index(s * own_lo[None, :] + grid[:, None])
    count = _hump_index(s * own_hi[None, :] + grid[:, None]) - low + 1
    first = np.cumsum(count).reshape(count.shape) - count
    fiber, hump, peak, whole = kernels.hump_sums(curves.offsets, w, r, theta, lo, hi, s, grid, first, low,
                                                 int(count.sum()))
    if open_ends is not None:
        whole = whole | _cut_open(open_ends, own_lo, own_hi, s, grid, first, low, len(peak))
    return HumpSums(phases=grid, fiber=fiber, hump=hump, first=first, low=low,
                    peak=peak, whole=whole, rr=np.bincount(seg, w * r * r, n))


def _cut_open(open_ends: tuple[np.ndarray, np.ndarray], own_lo: np.ndarray, own_hi: np.ndarray, s: float,
              grid: np.ndarray, first: np.ndarray, low: np.ndarray, humps: int) -> np.ndarray:
    """Which hump slots a piece's open end cuts: the hump's centre lies beyond an end its fiber
    goes on past (:func:`hump_sums`), with the piece's vertices on the hump's near side."""
    n = first.shape[1]
    slot = np.arange(humps)
    task = np.repeat(np.arange(first.size), np.diff(first.ravel(), append=humps))
    q, f = task // n, task % n
    centre = 2 * np.pi * (low.ravel()[task] + slot - first.ravel()[task])
    lo_open, hi_open = (np.asarray(v, bool) for v in open_ends)
    below = s * own_lo[f] + grid[q] <= centre
    above = s * own_hi[f] + grid[q] > centre
    return (below & hi_open[f]) | (above & lo_open[f])


def open_ends(curves: Curves, half_length: float | np.ndarray,
              spacings: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Per curve, whether it ends more than ``spacings`` median vertex spacings inside its sample
    ``[-half_length, half_length]`` at its lower and at its upper end: there its fiber goes on.

    Parameters
    ----------
    curves : Curves
        Untied curves.
    half_length : float or ndarray
        The sample's half-length, one value or one per curve.
    spacings : float
        The margin, in median vertex spacings.

    Returns
    -------
    tuple of ndarray of bool
        (lower end open, upper end open).
    """
    z = curves.points[:, 2]
    starts = curves.offsets[:-1]
    lo, hi = np.minimum.reduceat(z, starts), np.maximum.reduceat(z, starts)
    step = np.linalg.norm(np.diff(curves.points, axis=0), axis=1)
    inner = np.ones(len(step), bool)
    inner[curves.offsets[1:-1] - 1] = False
    margin = spacings * float(np.median(step[inner])) if inner.any() else 0.0
    half = np.broadcast_to(np.asarray(half_length, float), (len(curves),))
    return lo > -half + margin, hi < half - margin


# A fiber's R_i and its loops are told apart only where at least this share of the R_i column's
# weight is left once the loop columns explain what they can: a piece of a broken fiber that
# lies wholly under one loop (its ramp nearly constant) could put its radius into either.
_SEPARABLE = 0.15


def _normal_equations(sums: HumpSums, r_min: float, min_peak: float) -> tuple[np.ndarray, ...]:
    """(A, a, B, C, b) of the loop model's normal equations (:func:`_solve_humps`) at one R_min.

    C is zero on the humps that may not carry a loop.
    """
    c0, c1 = 0.5 * (1.0 + r_min), 0.5 * (1.0 - r_min)
    S1, Sc, Scc, Sr, Src = (v.ravel() for v in sums.fiber)
    H, Hc, Hcc, HH, HHc, HHcc, Hr, Hrc = sums.hump
    A = c0 * c0 * S1 + 2 * c0 * c1 * Sc + c1 * c1 * Scc
    a = c0 * Sr + c1 * Src
    B = c0 * c0 * H + 2 * c0 * c1 * Hc + c1 * c1 * Hcc
    C = (c0 * c0 * HH + 2 * c0 * c1 * HHc + c1 * c1 * HHcc) * ((sums.peak >= min_peak) & sums.whole)
    b = c0 * Hr + c1 * Hrc
    return A, a, B, C, b


def _solve_humps(sums: HumpSums, r_min: float, min_peak: float, min_gain: float,
                 iterations: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Best phase per fiber: (error, R_i, phase index, every phase's gain per hump) for one R_min.

    The normal equations are ``A R + sum_j B_j c_j = a`` and ``B_j R + C_j c_j = b_j``
    (each hump column only overlaps its fiber's R_i column). Given R_i every
    ``c_j = max(0, (b_j - B_j R_i) / C_j)``, so the error is a convex piecewise
    quadratic in R_i alone, and Newton's method on its slope (the active humps'
    ``c_j`` eliminated, R_i exact) reaches the optimum in a few steps, at most
    ``iterations``. Then the humps below ``min_gain R_i``, and those of a fiber
    whose R_i they could stand in for (see ``_SEPARABLE``), are dropped and R_i
    solved again, until none is. Every fiber of every phase at once
    (:func:`core.fit.kernels.humps_fit`); each fiber keeps its phase of least error.
    """
    c0, c1 = 0.5 * (1.0 + r_min), 0.5 * (1.0 - r_min)
    allowed = (sums.peak >= min_peak) & sums.whole
    err, R, gains = kernels.humps_fit(sums.fiber, sums.hump, allowed, sums.rr, sums.first, c0, c1, min_gain,
                                      _SEPARABLE, iterations)
    best = np.argmin(err, axis=0)
    cols = np.arange(len(sums.rr))
    return np.maximum(err[best, cols], 0.0), R[best, cols], best, gains


def _hump_fibers(sums: HumpSums) -> np.ndarray:
    """Each hump's (phase, fiber), flat, as in ``sums.fiber[k].ravel()``."""
    counts = np.diff(sums.first.ravel(), append=sums.hump.shape[1])
    return np.repeat(np.arange(counts.size), counts)


def _hidden(sums: HumpSums, r_min: float, min_peak: float, best: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """Which fibers may carry a loop that their fit cannot tell from R_i (:attr:`LoopHumps.hidden`).

    At each fiber's best phase: a hump may carry a loop (it reaches
    ``min_peak`` and the fiber covers its centre), the R_i column keeps at
    most ``_SEPARABLE`` of its weight once those humps' columns explain what
    they can, and no hump was lifted.
    """
    A, _, B, C, _ = _normal_equations(sums, r_min, min_peak)
    fib = _hump_fibers(sums)
    may = C > 0
    explained = np.bincount(fib[may], B[may] ** 2 / C[may], len(A))
    lifted = np.bincount(fib, gains > 0, len(A)) > 0
    hidden = (np.bincount(fib, may, len(A)) > 0) & (A - explained <= _SEPARABLE * A) & ~lifted
    n = len(sums.rr)
    return hidden.reshape(-1, n)[best, np.arange(n)]


def _holds_centre(psi: np.ndarray, key: np.ndarray) -> np.ndarray:
    """Whether every vertex's curve holds its hump's centre (:attr:`LoopHumps.centred`): vertices
    on both sides of ``psi = 2 pi j``."""
    if len(psi) == 0:
        return np.ones(0, bool)
    d = psi - 2 * np.pi * _hump_index(psi)
    slots = int(key.max()) + 1
    below = np.bincount(key, d <= 0, slots) > 0
    above = np.bincount(key, d > 0, slots) > 0
    return (below & above)[key]


def _humps_at(curves: Curves, theta: np.ndarray, s: float, sums: HumpSums, r_min: float, min_peak: float,
              min_gain: float, iterations: int) -> LoopHumps:
    err, radius, best, gains = _solve_humps(sums, r_min, min_peak, min_gain, iterations)
    seg = curves.segment_ids()
    q = best[seg]
    psi = s * theta + sums.phases[q]
    key = sums.first[q, seg] + _hump_index(psi) - sums.low[q, seg]
    return LoopHumps(radius=radius, phase=sums.phases[best], error=err, gain=gains[key], hump=key,
                     hidden=_hidden(sums, r_min, min_peak, best, gains), centred=_holds_centre(psi, key))


def fit_loop_humps(curves: Curves, r: np.ndarray, w: np.ndarray, theta: np.ndarray, r_min: float,
                   s: float, min_peak: float = 0.0, min_gain: float = 0.0, phases: int = 64,
                   iterations: int = 12, sums: HumpSums | None = None,
                   ends: tuple[np.ndarray, np.ndarray] | None = None) -> LoopHumps:
    """Every fiber's R_i, theta_i0 with a loop bump on each migration hump (Eqs. 3, 8; Sec. 4.3).

    The generator lifts a loop over one hump of a fiber's radius ``R_i m(z)``
    (Eq. 3), from the minimum before a maximum to the one after, by the factor
    ``1 + g sin(pi/2 (t - k0) / (k - k0))``; in the migration phase
    ``psi = s theta + theta_i0`` that ramp is ``|cos(psi / 2)|`` on the hump
    ``|psi - 2 pi j| <= pi``, and where the fiber ends inside the hump it
    starts at that end (:func:`_loop_ramp`). So a fiber's radius is
    ``R_i m(psi) + sum_j c_j m(psi) h_j`` with ``c_j = R_i g_j >= 0``, linear
    in ``R_i`` and the ``c_j``. Where a migration period spans most of a
    fiber, a loop looks like migration to Eq. 8 alone (``R_i`` too large,
    ``R_min`` too low); with the bumps in the model it does not. For each
    phase of a grid the non-negative least squares is solved exactly
    (:func:`_solve_humps`), and each fiber keeps its best phase. Only humps
    whose centre the fiber covers and whose largest radius reaches
    ``min_peak`` may carry a loop: the generator lifts interior maxima, and
    it draws loop peaks around the ply edge, so a bump well inside the ply is
    the generator's perturbation, not a loop.

    Parameters
    ----------
    curves : Curves
        Untied regular curves.
    r : ndarray
        Every vertex's normalised radius.
    w : ndarray
        Every vertex's weight (:func:`vertex_weights`).
    theta : ndarray
        Every vertex's fiber angle ``|k| z``.
    r_min : float
        Eq. 3's R_min (R_max = 1).
    s : float
        The migration frequency.
    min_peak : float
        See above.
    min_gain : float
        The least gain a bump may carry.
    phases : int
        Phases theta_i0 of the grid.
    iterations : int
        Newton iterations of each fiber's piecewise quadratic in R_i.
    sums : HumpSums, optional
        :func:`hump_sums` for this ``s`` and ``phases``, so that a scan over
        R_min reuses the sums over the vertices.
    ends : tuple of ndarray, optional
        Every curve's ``theta`` where its fiber ends (default: its own ends),
        where the loops' ramps stop.

    Returns
    -------
    LoopHumps
        Every fiber's R_i, theta_i0 and error, and every vertex's hump and gain.
    """
    sums = hump_sums(curves, r, w, theta, s, phases, ends) if sums is None else sums
    return _humps_at(curves, theta, s, sums, r_min, min_peak, min_gain, iterations)


def _hump_model(curves: Curves, theta: np.ndarray, s: float, r_min: float, humps: LoopHumps,
                ends: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The loop model's radius at every vertex: R_i m(psi) (1 + g_j h) (h: :func:`_loop_ramp`)."""
    seg = curves.segment_ids()
    psi = s * theta + humps.phase[seg]
    m = 0.5 * (1.0 + r_min) + 0.5 * (1.0 - r_min) * np.cos(psi)
    ramp = _loop_ramp(psi, s * (theta - ends[0][seg]), s * (ends[1][seg] - theta))[1]
    return humps.radius[seg] * m * (1.0 + humps.gain * ramp)


def refit_with_loops(curves: Curves, x: np.ndarray, y: np.ndarray, k: float, fit: MigrationFit,
                     min_peak: float = 0.9, min_gain: float = 0.15, step: float = 0.04,
                     s_range: float = 0.2, s_steps: int = 9, outlier_ratio: float = 1.2,
                     edge_floor: float = 0.8, trim: float = 0.95,
                     half_length: float | np.ndarray | None = None) -> tuple[MigrationFit, LoopHumps]:
    """R_min, s and every R_i refitted with loops in the model (:func:`fit_loop_humps`).

    Eqs. 7-8 alone read a loop spanning a migration hump as migration, so
    ``fit.r_min`` comes out low, ``fit.s`` off and the R_i high wherever loops
    are many and migration slow (a hump spans most of a 1 cm fiber). Here
    (R_min, s) is scanned with the loop bumps in Eq. 7's error: s over
    ``fit.s (1 +- s_range)``, R_min from just below ``fit.r_min`` to 1. At each
    point loops may only sit on humps reaching ``min_peak`` times the ply edge
    (the 95th percentile of the R_i fitted with a bump allowed on every hump,
    but at least ``edge_floor`` times the 95th percentile of the vertex radii:
    otherwise, near R_min = 1, a bump on every hump can stand in for the whole
    migration while the R_i and the edge shrink with it), and a bump lifts its
    hump by at least ``min_gain``: loop peaks are drawn around the ply edge and
    far above most fibers' own radius, and without these bounds every hump
    takes a small bump and the bumps stand in for migration. The scan's error
    is that of the ``trim`` share of the fibers the model fits best (least
    trimmed squares): a fiber whose loop the model does not explain (a bump
    its hump's bounds shut out at this R_min, a loop off its hump's centre)
    has many times the error of the others and is let in and out by those
    bounds as R_min moves, so the full sum jumps between neighbouring R_min
    (docs/fitting.md, migration). At the optimum, vertices above
    ``outlier_ratio`` times the loop model (pieces of loops it does not
    explain) are dropped and the R_i refitted; those R_i go to the density
    stage.

    Where ``fit.s`` is its grid's floor (a migration too slow to time), half
    of it is scanned too: every hump centred on a fiber then reaches past both
    its ends, as the generator's loops do on a slow migration (silk1), whose
    ramps run from the fiber's ends to its maximum.

    Parameters
    ----------
    curves : Curves
        Untied regular curves.
    x, y : ndarray
        Every vertex's (X/e_X, Y/e_Y).
    k : float
        The fiber wavenumber.
    fit : MigrationFit
        The grid fit of Eqs. 7-8 (:func:`fit_migration`).
    min_peak, min_gain : float
        The bounds on the humps that may carry a loop (see above).
    step : float
        The coarse R_min step of the scan (refined in quarter steps).
    s_range : float
        The relative range of s scanned.
    s_steps : int
        How many values of s are scanned.
    outlier_ratio : float
        See above.
    edge_floor : float
        See above.
    trim : float
        The share of the fibers whose error the scan sums.
    half_length : float or ndarray, optional
        The sample's half-length (one value or one per curve): a curve ending
        inside the sample is a broken piece, its loops' ramps run on to the
        sample's ends, and, where it spans half a migration period or more, a
        hump it ends in before the hump's centre may carry a loop
        (:func:`open_ends`: the hump is an interior maximum of the fiber, and a
        loop there lifts the piece's end; taken as migration, its flank raises
        R_i and lowers R_min); without it the curves' own ends are taken.

    Returns
    -------
    fit : MigrationFit
        R_min, s and the R_i of the loop model (the grid fields as in ``fit``).
    humps : LoopHumps
        The loop model at the optimum.
    """
    r = np.hypot(x, y)
    w = vertex_weights(curves)
    theta = abs(k) * curves.points[:, 2]
    ends = own = _fiber_ends(curves, theta)
    cut = None
    if half_length is not None:
        reach = abs(k) * np.broadcast_to(half_length, (len(curves),))
        ends = (np.minimum(ends[0], -reach), np.maximum(ends[1], reach))
        # a piece spanning under half a migration period sees one flank of Eq. 3's cosine, which a
        # bump on a cut hump could stand in for entirely
        wide = fit.s * (own[1] - own[0]) >= np.pi
        cut = tuple(v & wide for v in open_ends(curves, half_length))
        cut = cut if cut[0].any() or cut[1].any() else None

    floor = edge_floor * float(np.quantile(r, 0.95))

    def peak_bound(sums: HumpSums, r_min: float) -> float:
        """The radius a hump must reach to carry a loop: min_peak x the ply edge at this R_min."""
        free = _solve_humps(sums, r_min, 0.0, 0.0, 12)[1]
        return min_peak * max(float(np.quantile(free, 0.95)), floor)

    def scan_error(sums: HumpSums, r_min: float) -> float:
        err = _solve_humps(sums, r_min, peak_bound(sums, r_min), min_gain, 12)[0]
        return float(np.sort(err)[:max(1, int(trim * len(err)))].sum())

    coarse = np.arange(max(fit.r_min - 2 * step, 0.0), 1.0 + 1e-9, step)
    best = (np.inf, fit.r_min, fit.s, None)
    s_values = fit.s * np.linspace(1.0 - s_range, 1.0 + s_range, s_steps)
    if fit.s <= fit.grid_s[0]:
        s_values = np.concatenate([[0.5 * fit.s], s_values])
    for s in s_values:
        sums = hump_sums(curves, r, w, theta, s, phases=32, ends=ends, open_ends=cut)
        for v in coarse:
            e = scan_error(sums, v)
            if e < best[0]:
                best = (e, float(v), float(s), sums)
    _, r_min, s, sums = best
    fine = np.clip(r_min + 0.25 * step * np.arange(-3, 4), 0.0, 1.0)
    r_min = float(fine[int(np.argmin([scan_error(sums, v) for v in fine]))])

    def final(weights: np.ndarray) -> LoopHumps:
        sums = hump_sums(curves, r, weights, theta, s, phases=64, ends=ends, open_ends=cut)
        return _humps_at(curves, theta, s, sums, r_min, peak_bound(sums, r_min), min_gain, 12)

    humps = final(w)
    keep = r <= outlier_ratio * _hump_model(curves, theta, s, r_min, humps, ends) + 1e-12
    humps = final(w * keep)
    return replace(fit, r_min=r_min, s=s, radius=humps.radius, phase=humps.phase), humps
