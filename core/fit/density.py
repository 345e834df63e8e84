"""Stage "density": epsilon and beta of Eq. 1 from the likelihood of Eqs. 9-10, with the ply scale.

The fitted base radii ``R_i`` (Eqs. 7-8) follow ``p_MLE(R) = 2 R p(R) / q(eps, beta)``
on ``[0, 1]`` (Eq. 9, 10). They were measured in units of a provisional
ellipse (the paper's 2-sigma rule), which is biased whenever fibers do not
fill the ellipse uniformly: ``std(X) = e_X sqrt(E[r^2] / 2)`` depends on
epsilon, beta and the migration, so the rule only holds for a uniform disc
without migration. The likelihood therefore also carries the scale
``lambda`` of the radii, ``R_obs = lambda R``: the fitted density's edge at
``R = 1`` pins the scale (``p(1) = eps`` is a hard edge; for ``eps = 0`` the
density still falls off as ``(1 - R)^beta``), and ``e_X = lambda e_X0``,
``e_Y = lambda e_Y0`` turn the provisional ellipse into the one the
generator draws.

Measured base radii are not exact: the R_i of Eq. 8 carry a few percent of
error (a loop the fit half explains, a fiber at the edge of its ply's
ellipse), and the density of Eq. 9 has its edge at ``R = 1``, so with exact
radii assumed a handful of fibers just past the edge set lambda and bend the
shape (eps, beta) to reach them. The likelihood therefore convolves Eq. 9
with a relative Gaussian error of the radii, ``R_obs = lambda R (1 + delta)``,
``delta ~ N(0, noise^2)``, which turns the edge soft by that much. How large
the error is depends on the yarn: round trips put the migration fit's R_i
within 2-3 % of the drawn ones where loops sit on the migration humps, and
within 1 % on yarns without migration, where a fixed 3 % softens the edge
too much (docs/fitting.md, density). So the error is not fixed but
integrated over, 1, 2 and 3 %, with the other unknowns (see
:func:`fit_density`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from scipy import sparse
from scipy.optimize import minimize

from core.errors import FitError
from core.fit import kernels

__all__ = ["DensityFit", "fit_density", "radial_pdf", "radial_cdf", "kolmogorov_distance"]

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(200)
_R = 0.5 * (_NODES + 1.0)
_W = 0.5 * _WEIGHTS
_E = np.e


def _p(R: np.ndarray, eps: float, beta: float) -> np.ndarray:
    """Eq. 1: the rejection-sampling acceptance p(R) = (1 - 2 eps) ((e - e^R)/(e - 1))^beta + eps."""
    return (1.0 - 2.0 * eps) * _base(R) ** beta + eps


def _base(R: np.ndarray) -> np.ndarray:
    """Eq. 1's (e - e^R) / (e - 1), R clipped to [0, 1]."""
    return np.clip((_E - np.exp(np.clip(R, 0.0, 1.0))) / (_E - 1.0), 0.0, 1.0)


def _p_pairs(R: np.ndarray, eps: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """:func:`_p` of every pair ``(eps[i], beta[i])`` at the radii ``R``: ``(len(R), pairs)``.

    The same values as ``_p(R[:, None], eps, beta)``, with each power taken
    once per distinct beta (the grid's 1326 pairs have 39).
    """
    betas, which = np.unique(beta, return_inverse=True)
    powers = _base(R)[:, None] ** betas[None, :]
    return (1.0 - 2.0 * eps) * powers[:, which] + eps


def _q(eps: float, beta: float) -> float:
    """Eq. 10: q = int_0^1 2 R p(R) dR."""
    return float(np.sum(_W * 2.0 * _R * _p(_R, eps, beta)))


def radial_pdf(R: np.ndarray, eps: float, beta: float) -> np.ndarray:
    """Eq. 9 normalised: the density of a fiber's base radius, 2 R p(R) / q.

    Parameters
    ----------
    R : ndarray
        Radii on [0, 1].
    eps, beta : float
        Eq. 1's epsilon and beta.

    Returns
    -------
    ndarray
        The density at each ``R``.
    """
    R = np.asarray(R, dtype=np.float64)
    return np.where((R >= 0) & (R <= 1), 2.0 * R * _p(R, eps, beta) / _q(eps, beta), 0.0)


def radial_cdf(R: np.ndarray, eps: float, beta: float) -> np.ndarray:
    """The distribution function of Eq. 9's radial density (trapezoid rule on 2001 nodes).

    Parameters
    ----------
    R : ndarray
        Radii on [0, 1].
    eps, beta : float
        Eq. 1's epsilon and beta.

    Returns
    -------
    ndarray
        The probability of a radius at most ``R``.
    """
    return _cdf_rows(np.asarray(R, dtype=np.float64), np.array([eps]), np.array([beta]))[0]


_CDF_GRID = np.linspace(0.0, 1.0, 2001)


def _cdf_rows(R: np.ndarray, eps: np.ndarray, beta: np.ndarray) -> np.ndarray:
    """:func:`radial_cdf` of every pair ``(eps[i], beta[i])`` at ``R``: one row per pair."""
    grid = _CDF_GRID
    q = (2.0 * _R * _W) @ _p_pairs(_R, eps, beta)
    pdf = 2.0 * grid[:, None] * _p_pairs(grid, eps, beta) / q
    steps = 0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid)[:, None]
    cdf = np.concatenate([np.zeros((1, len(eps))), np.cumsum(steps, axis=0)])
    cdf /= cdf[-1]
    # linear interpolation in the grid, as np.interp does (clamped at both ends)
    x = np.clip(np.ravel(R), grid[0], grid[-1])
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2)
    t = ((x - grid[i]) / (grid[i + 1] - grid[i]))[:, None]
    return ((1.0 - t) * cdf[i] + t * cdf[i + 1]).T.reshape((len(eps),) + np.shape(R))


def kolmogorov_distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Largest gap between the radial distributions (Eq. 9) of two (eps, beta) pairs.

    Parameters
    ----------
    a, b : tuple of float
        Two (epsilon, beta) pairs.

    Returns
    -------
    float
        The Kolmogorov distance between the two distributions.
    """
    grid = np.linspace(0.0, 1.0, 2001)
    return float(np.max(np.abs(radial_cdf(grid, *a) - radial_cdf(grid, *b))))


@dataclass(frozen=True)
class DensityFit:
    """The estimate, its scale, and how well the radii determine the distribution.

    ``spread`` is the posterior mean of the Kolmogorov distance between the
    estimate's radial distribution and the ones the radii leave plausible:
    a figure for how far a fit of this many fibers can be trusted (on
    average: a sample that itself lies far from its truth cannot show it).
    ``log_likelihood`` is that of the estimate at the most probable radius error.
    """

    epsilon: float
    beta: float
    scale: float
    log_likelihood: float
    samples: int
    spread: float = 0.0
    noise: float = 0.0


@cache
def _error_nodes(noise: float) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature radii and weights for the convolution with a relative error ``noise``.

    The kernel has the same width ``noise`` in log R everywhere, so the nodes
    are evenly spaced in log R, one per ``noise`` (the midpoint rule is exact
    to ~1e-9 for a Gaussian sampled at its own width), from R = 0.005 (below
    which Eq. 9 holds ~1e-5 of the fibers) to the edge at R = 1.
    """
    lo = np.log(0.005)
    n = int(np.ceil(-lo / noise))
    R = np.exp(lo + (np.arange(n) + 0.5) * (-lo / n))
    return R, R * (-lo / n)


def _observed_pdf(x: np.ndarray, eps: float, beta: float, noise: float) -> np.ndarray:
    """Density of ``R (1 + delta)``, R ~ Eq. 9, delta ~ N(0, noise^2); Eq. 9 itself for noise 0."""
    if noise <= 0:
        return np.where(x <= 1.0, 2.0 * x * _p(x, eps, beta) / _q(eps, beta), 0.0)
    R, w = _error_nodes(noise)
    return _noise_kernel(x, noise) @ (w * 2.0 * R * _p(R, eps, beta) / _q(eps, beta))


def _noise_kernel(x: np.ndarray, noise: float) -> np.ndarray:
    """``k[v, j]``: density of observing ``x[v]`` from the quadrature radius ``j`` of ``noise``."""
    R, _ = _error_nodes(noise)
    z = (x[:, None] / R[None, :] - 1.0) / noise
    return np.exp(-0.5 * z * z) / (np.sqrt(2.0 * np.pi) * noise * R[None, :])


def _mixture_log_likelihood(density: np.ndarray, weights: np.ndarray, lam: float, outliers: float,
                            top: float) -> np.ndarray:
    """Weighted log-likelihood of radii whose Eq. 9 density at ``R / lam`` is ``density`` (rows),
    mixed with a uniform share ``outliers`` over ``[0, top]``."""
    val = (1.0 - outliers) * density / lam + outliers / top
    return weights @ np.log(np.maximum(val, 1e-300))


# The posterior's grid over (eps, beta): eps in steps of 0.02, beta in steps of 0.05 up to 1, then
# coarser; uniform over these points is the prior (dense where Table 2's yarns lie, beta 0.2-0.7,
# thinning towards the steep profiles beyond beta 3 that hardly differ from each other).
_EPS_GRID = np.linspace(0.0, 0.5, 26)
_BETA_GRID = np.concatenate([np.linspace(0.0, 1.0, 21), np.linspace(1.1, 3.0, 12), [3.5, 4, 5, 6, 8, 10]])
_PAIRS = np.array([(e, b) for e in _EPS_GRID for b in _BETA_GRID])
_CDF_R = np.linspace(0.0, 1.0, 201)
# the scales tried, times the 95th percentile of the radii: Eq. 9 puts its own 95th percentile
# between 0.85 (steep profiles) and 0.975 (the uniform disc), and the radius error moves it by a few %
_SCALE_STEPS = np.linspace(0.95, 1.3, 29)
_BINS = 1000
# log R / scale where the tables hold the observed densities: steps of a quarter of the
# smallest radius error, so linear interpolation is good to a few tenths of a percent
_LOG_X = np.arange(np.log(0.005), np.log(1.5), 0.0025)


@cache
def _pair_cdfs() -> np.ndarray:
    """Every grid pair's CDF on ``_CDF_R``."""
    return _cdf_rows(_CDF_R, _PAIRS[:, 0], _PAIRS[:, 1])


@cache
def _pair_densities(noise: float) -> np.ndarray:
    """Every grid pair's observed density (Eq. 9 with the radius error ``noise``) on ``_LOG_X``.

    ``(pairs, len(_LOG_X))``, float32: the grid's likelihoods interpolate it
    instead of convolving anew at every scale. Eq. 1 is linear in eps, so the
    convolution is taken once per beta (of ``2 R base^beta``) and once for
    ``2 R``, and every pair's table is their mixture divided by its q; the
    error's kernel is cut where it falls below e^-50 of its peak, ten
    standard deviations out (:func:`_cut_noise_kernel`).
    """
    R, w = _error_nodes(noise)
    betas, which = np.unique(_PAIRS[:, 1], return_inverse=True)
    columns = (w * 2.0 * R)[:, None] * np.column_stack([_base(R)[:, None] ** betas[None, :], np.ones_like(R)])
    smooth = np.ascontiguousarray((_cut_noise_kernel(np.exp(_LOG_X), noise) @ columns).T)
    eps = _PAIRS[:, :1]
    table = ((1.0 - 2.0 * eps) * smooth[which] + eps * smooth[-1]) / _pair_q()[:, None]
    return table.astype(np.float32)


def _cut_noise_kernel(x: np.ndarray, noise: float, cut: float = 10.0) -> sparse.csr_array:
    """:func:`_noise_kernel` without its entries below ``e^{-cut^2 / 2}`` of the peak, as a sparse matrix.

    Only the quadrature radii within ``cut`` (and a margin) relative errors of
    each ``x`` are evaluated: the nodes are evenly spaced in log R
    (:func:`_error_nodes`), so they form a band.
    """
    R, _ = _error_nodes(noise)
    reach = (cut + 1.0) * noise
    if reach >= 1.0:  # a band in log R needs R > x / (1 + reach) > 0 to cover the kernel's support
        band = np.tile(np.arange(len(R)), (len(x), 1))
    else:
        lo, step = np.log(R[0]), np.log(R[-1] / R[0]) / max(len(R) - 1, 1)
        first = np.floor((np.log(x) - np.log1p(reach) - lo) / step).astype(np.int64) - 1
        last = np.ceil((np.log(x) - np.log1p(-reach) - lo) / step).astype(np.int64) + 1
        first, last = np.clip(first, 0, len(R) - 1), np.clip(last, 0, len(R) - 1)
        band = first[:, None] + np.arange(int(np.max(last - first)) + 1)[None, :]
        band = np.where(band <= last[:, None], band, -1)
    cols = np.maximum(band, 0)
    z = (x[:, None] / R[cols] - 1.0) / noise
    value = np.exp(-0.5 * z * z) / (np.sqrt(2.0 * np.pi) * noise * R[cols])
    floor = np.exp(-0.5 * cut ** 2)
    keep = (band >= 0) & (value != 0.0) & ~(value * (np.sqrt(2.0 * np.pi) * noise * R[cols]) < floor)
    rows = np.broadcast_to(np.arange(len(x))[:, None], band.shape)
    return sparse.csr_array((value[keep], (rows[keep], cols[keep])), shape=(len(x), len(R)))


@cache
def _pair_cdfs_observed(noise: float) -> np.ndarray:
    """Every grid pair's observed distribution function on ``_LOG_X`` (:func:`_pair_densities` integrated).

    The probability that a radius with error ``noise`` is observed at most
    ``x``: the trapezoid rule in ``x`` over the table's points, from
    ``x = 0.005`` (below which Eq. 9 holds ~1e-5 of the fibers).
    """
    x = np.exp(_LOG_X)
    d = _pair_densities(noise).astype(np.float64)
    steps = 0.5 * (d[:, 1:] + d[:, :-1]) * np.diff(x)[None, :]
    cdf = np.concatenate([np.zeros((len(d), 1)), np.cumsum(steps, axis=1)], axis=1)
    return np.ascontiguousarray(np.minimum(cdf, 1.0), dtype=np.float32)


def _pair_p(R: np.ndarray) -> np.ndarray:
    """Eq. 1 of every grid pair at the radii ``R``: ``(len(R), pairs)``."""
    return _p_pairs(R, _PAIRS[:, 0], _PAIRS[:, 1])


@cache
def _pair_q() -> np.ndarray:
    """Eq. 10 of every grid pair."""
    return (2.0 * _R * _W) @ _pair_p(_R)


def _table_position(R: np.ndarray, scales: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where every ``R / scale`` lies on ``_LOG_X``: the point below it and the share of the way on."""
    x = R[None, :] / scales[:, None]
    t = np.clip((np.log(x) - _LOG_X[0]) / (_LOG_X[1] - _LOG_X[0]), 0.0, len(_LOG_X) - 1.001)
    i = t.astype(np.int64)
    return i, t - i


def _bounded_log_likelihood(R: np.ndarray, W: np.ndarray, scales: np.ndarray, noise: float) -> np.ndarray:
    """Log-likelihood of radii known only as upper bounds, ``sum W log F(R / scale)``, per (scale, pair).

    ``F`` is the observed distribution function (:func:`_pair_cdfs_observed`);
    ``R = 0`` is left out by the caller. Shape ``(len(scales), len(_PAIRS))``.
    """
    scales = np.asarray(scales, dtype=np.float64)
    if len(R) == 0:
        return np.zeros((len(scales), len(_PAIRS)))
    i, f = _table_position(R, scales)
    return kernels.grid_log_likelihood(_pair_cdfs_observed(noise), i, f, np.asarray(W, np.float64),
                                       np.ones(len(scales)), 0.0, 1.0)


def _grid_log_likelihood(R: np.ndarray, W: np.ndarray, scales: np.ndarray, noise: float,
                         outliers: float, top: float) -> np.ndarray:
    """Log-likelihood of every (scale, grid pair): shape ``(len(scales), len(_PAIRS))``.

    With a radius error the pairs' densities at ``R / scale`` are
    interpolated in :func:`_pair_densities` (:func:`core.fit.kernels.grid_log_likelihood`,
    pair by pair on every core).
    """
    scales = np.asarray(scales, dtype=np.float64)
    if noise > 0:
        i, f = _table_position(R, scales)
        return kernels.grid_log_likelihood(_pair_densities(noise), i, f, np.asarray(W, np.float64),
                                           scales, outliers, top)
    out = np.empty((len(scales), len(_PAIRS)))
    for a, lam in enumerate(scales):
        x = R / lam
        val = np.where(x[:, None] <= 1.0, 2.0 * x[:, None] * _pair_p(x) / _pair_q(), 0.0)
        out[a] = _mixture_log_likelihood(val, W, lam, outliers, top)
    return out


def _binned(R: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radii summed into ``_BINS`` bins of their range when there are more (the grid's cost)."""
    if len(R) <= _BINS:
        return R, W
    edges = np.linspace(0.0, R.max() * (1 + 1e-9), _BINS + 1)
    idx = np.minimum(np.searchsorted(edges, R, side="right") - 1, _BINS - 1)
    mass = np.bincount(idx, W, _BINS)
    mean = np.bincount(idx, W * R, _BINS) / np.maximum(mass, 1e-300)
    keep = mass > 0
    return mean[keep], mass[keep]


def _nearest_pair(target: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The (eps, beta) whose CDF lies nearest ``target`` (largest gap), refined from ``start``."""
    def gap(x: np.ndarray) -> float:
        return float(np.max(np.abs(radial_cdf(_CDF_R, *_clip_pair(x)) - target)))

    return _clip_pair(minimize(gap, start, method="Nelder-Mead",
                               options={"xatol": 1e-3, "fatol": 1e-4}).x)


def _clip_pair(x: np.ndarray) -> np.ndarray:
    return np.array([np.clip(x[0], 0.0, 0.5), np.clip(x[1], 0.0, 30.0)])


def fit_density(radii: np.ndarray, fit_scale: bool = True, outliers: float = 0.01,
                noises: tuple[float, ...] = (0.01, 0.02, 0.03),
                weights: np.ndarray | None = None, bounds: np.ndarray | None = None) -> DensityFit:
    """(eps, beta) of Eqs. 9-10 and, if ``fit_scale``, the scale lambda of the radii.

    A few hundred radii determine the distribution far better than they
    determine (eps, beta, lambda) one by one: the likelihood is nearly flat
    along a ridge where a smaller scale and a flatter profile (or a larger
    scale and a steeper one) fit equally well, and its maximum jumps along
    the ridge with a fiber or two. So the estimate is the posterior's, not
    the maximum's. The likelihood is evaluated on a grid of (eps, beta)
    pairs, of scales (0.95-1.3 x the radii's 95th percentile, in steps of
    1.25 %) and of the radius errors ``noises`` (see the module notes: the
    measured radii carry 1-3 % depending on loops and migration), all with
    uniform weights. The estimate's scale is the posterior mean of lambda,
    and its (eps, beta) the pair whose distribution lies nearest (largest CDF
    gap) to the posterior mean of the distributions.

    Parameters
    ----------
    radii : ndarray
        The fibers' fitted base radii R_i.
    fit_scale : bool
        Estimate the scale lambda too; otherwise the radii are taken as scaled.
    outliers : float
        A uniform share (over ``[0, max R]``) mixed into the likelihood, so a
        fiber given to the wrong ply cannot set the scale on its own.
    noises : tuple of float
        The relative radius errors the likelihood is integrated over.
    weights : ndarray, optional
        One per radius (default 1): each radius's log-likelihood weighs as its
        share of one draw of R, so they sum to the number of fibers the radii
        stand for. The pipeline gives each curve its share of the sample's
        length, and the pieces of one broken fiber count as one draw between them.
    bounds : ndarray of bool, optional
        One per radius (default none): the radii known only as upper bounds of
        the base radius, which enter the likelihood as ``F(R / lambda)``, the
        probability of a radius at most that large (left out of the scale
        grid's 95th percentile, of the outliers' range and of the reported
        log-likelihood). The pipeline marks the pieces of fibers whose loop
        the migration fit cannot tell from R_i (``hidden`` of
        :class:`core.fit.migration.LoopHumps`).

    Returns
    -------
    DensityFit
        epsilon, beta, the scale, the likelihood, the spread and the most
        probable radius error.
    """
    R = np.asarray(radii, dtype=np.float64)
    W = np.ones_like(R) if weights is None else np.asarray(weights, dtype=np.float64)
    upper = np.zeros(len(R), bool) if bounds is None else np.asarray(bounds, bool)
    ok = np.isfinite(R) & (R > 0) & np.isfinite(W) & (W > 0)
    R, W, upper = R[ok], W[ok], upper[ok]
    if (~upper).sum() < 2:
        raise FitError(f"the density fit needs at least 2 finite positive radii, got {(~upper).sum()}")
    if upper.any() and min(noises) <= 0:
        raise FitError("radii known only as bounds need a radius error above 0")
    samples = len(R)
    Ru, Wu = R[upper], W[upper]
    R, W = R[~upper], W[~upper]
    if not fit_scale:
        R = np.minimum(R, 1.0)
    top = float(R.max()) if fit_scale else 1.0
    scales = float(np.quantile(R, 0.95)) * _SCALE_STEPS if fit_scale else np.ones(1)
    Rb, Wb = _binned(R, W)
    Ub, UWb = _binned(Ru, Wu)
    ll = np.stack([_grid_log_likelihood(Rb, Wb, scales, nz, outliers, top)
                   + _bounded_log_likelihood(Ub, UWb, scales, nz) for nz in noises])
    post = np.exp(ll - ll.max())
    post /= post.sum()
    cdfs = _pair_cdfs()
    marginal = post.sum(axis=(0, 1))
    mean_cdf = marginal @ cdfs
    start = _PAIRS[int(np.argmin(np.max(np.abs(cdfs - mean_cdf), axis=1)))]
    eps, beta = _nearest_pair(mean_cdf, start)
    lam = float(post.sum(axis=(0, 2)) @ scales)
    cdf = radial_cdf(_CDF_R, eps, beta)
    spread = float(marginal @ np.max(np.abs(cdfs - cdf), axis=1))
    noise = noises[int(np.argmax(post.sum(axis=(1, 2))))]
    loglik = _mixture_log_likelihood(_observed_pdf(R / lam, eps, beta, noise), W, lam, outliers, top)
    return DensityFit(float(eps), float(beta), lam, float(loglik), samples, spread, noise)
