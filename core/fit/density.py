"""Stage "density": epsilon and beta of Eq. 1 by maximum likelihood (Eqs. 9-10), with the ply scale.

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
``delta ~ N(0, noise^2)`` (3 % by default: round trips through the generator
put the migration fit's R_i within 2-3 % of the drawn ones at every
quantile), which turns the edge soft by exactly that much.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

__all__ = ["DensityFit", "fit_density", "radial_pdf", "radial_cdf", "kolmogorov_distance"]

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(200)
_R = 0.5 * (_NODES + 1.0)
_W = 0.5 * _WEIGHTS
_E = np.e


def _p(R: np.ndarray, eps: float, beta: float) -> np.ndarray:
    """Eq. 1: the rejection-sampling acceptance p(R) = (1 - 2 eps) ((e - e^R)/(e - 1))^beta + eps."""
    base = np.clip((_E - np.exp(np.clip(R, 0.0, 1.0))) / (_E - 1.0), 0.0, 1.0)
    return (1.0 - 2.0 * eps) * base ** beta + eps


def _q(eps: float, beta: float) -> float:
    """Eq. 10: q = int_0^1 2 R p(R) dR."""
    return float(np.sum(_W * 2.0 * _R * _p(_R, eps, beta)))


def radial_pdf(R: np.ndarray, eps: float, beta: float) -> np.ndarray:
    """Eq. 9 normalised: the density of a fiber's base radius, 2 R p(R) / q."""
    R = np.asarray(R, dtype=np.float64)
    return np.where((R >= 0) & (R <= 1), 2.0 * R * _p(R, eps, beta) / _q(eps, beta), 0.0)


def radial_cdf(R: np.ndarray, eps: float, beta: float) -> np.ndarray:
    grid = np.linspace(0.0, 1.0, 2001)
    pdf = radial_pdf(grid, eps, beta)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid))])
    return np.interp(R, grid, cdf / cdf[-1])


def kolmogorov_distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Largest gap between the radial distributions (Eq. 9) of two (eps, beta) pairs."""
    grid = np.linspace(0.0, 1.0, 2001)
    return float(np.max(np.abs(radial_cdf(grid, *a) - radial_cdf(grid, *b))))


@dataclass(frozen=True)
class DensityFit:
    epsilon: float
    beta: float
    scale: float
    log_likelihood: float
    samples: int


_NOISE_NODES, _NOISE_WEIGHTS = np.polynomial.legendre.leggauss(96)
_RN = 0.5 * (_NOISE_NODES + 1.0)
_WN = 0.5 * _NOISE_WEIGHTS


def _observed_pdf(x: np.ndarray, eps: float, beta: float, noise: float) -> np.ndarray:
    """Density of ``R (1 + delta)``, R ~ Eq. 9, delta ~ N(0, noise^2); Eq. 9 itself for noise 0."""
    if noise <= 0:
        return np.where(x <= 1.0, 2.0 * x * _p(x, eps, beta) / _q(eps, beta), 0.0)
    prior = _WN * 2.0 * _RN * _p(_RN, eps, beta) / _q(eps, beta)
    z = (x[:, None] / _RN[None, :] - 1.0) / noise
    kernel = np.exp(-0.5 * z * z) / (np.sqrt(2.0 * np.pi) * noise * _RN[None, :])
    return kernel @ prior


def _nll(params: np.ndarray, R: np.ndarray, weights: np.ndarray, outliers: float, top: float,
         noise: float) -> float:
    eps, beta, lam = params
    val = _observed_pdf(R / lam, eps, beta, noise) / lam
    val = (1.0 - outliers) * val + outliers / top
    return float(-np.sum(weights * np.log(np.maximum(val, 1e-300))))


def fit_density(radii: np.ndarray, fit_scale: bool = True, outliers: float = 0.02,
                noise: float = 0.03, weights: np.ndarray | None = None) -> DensityFit:
    """MLE of (eps, beta) and, if ``fit_scale``, of the scale lambda of the radii (Eqs. 9-10).

    Several starts guard against the local optima the paper mentions: the
    exact-radius likelihood (fast) from nine starts, then the likelihood
    with the radii's relative error ``noise`` (see the module notes) from its
    best three. The likelihood mixes in a small uniform share ``outliers``
    (over ``[0, max R]``): without it a single fiber given to the wrong ply
    would set the scale (``lambda >= max R``), and every e_X, e_Y with it.
    ``weights`` (one per radius, default 1) weigh each radius's log-likelihood:
    the pipeline gives each curve its share of the sample's length, so that
    the pieces of one broken fiber count as one draw of R between them.
    """
    R = np.asarray(radii, dtype=np.float64)
    W = np.ones_like(R) if weights is None else np.asarray(weights, dtype=np.float64)
    ok = np.isfinite(R) & (R > 0) & np.isfinite(W) & (W > 0)
    R, W = R[ok], W[ok]
    W = W * (len(W) / W.sum())
    top = float(R.max())
    best = None
    q95 = float(np.quantile(R, 0.95))
    if not fit_scale:
        R = np.minimum(R, 1.0)
        top = 1.0
    lo = 0.85 * q95 if noise > 0 else q95
    bounds = [(0.0, 0.5), (0.0, 30.0), (lo, 1.5 * top) if fit_scale else (1.0, 1.0)]
    lam0 = q95 * 1.05 if fit_scale else 1.0
    exact = []
    for eps0 in (0.02, 0.2, 0.4):
        for beta0 in (0.3, 1.0, 3.0):
            exact.append(minimize(_nll, np.array([eps0, beta0, lam0]), args=(R, W, outliers, top, 0.0),
                                  method="L-BFGS-B", bounds=bounds))
    exact.sort(key=lambda sol: sol.fun)
    best = exact[0]
    if noise > 0:
        noisy = [minimize(_nll, sol.x, args=(R, W, outliers, top, noise), method="L-BFGS-B", bounds=bounds)
                 for sol in exact[:3]]
        best = min(noisy, key=lambda sol: sol.fun)
    eps, beta, lam = best.x
    return DensityFit(float(eps), float(beta), float(lam), float(-best.fun), len(R))
