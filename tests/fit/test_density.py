"""The density stage (Eqs. 9-10): the estimate, its scale and radius error, weights, spread."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import FitError
from core.fit.density import fit_density, kolmogorov_distance


def _draws(n: int, eps: float, beta: float, seed: int) -> np.ndarray:
    from core.fit.density import radial_cdf

    grid = np.linspace(0, 1, 4001)
    return np.interp(np.random.default_rng(seed).uniform(size=n), radial_cdf(grid, eps, beta), grid)


def test_density_mle_on_exact_radii():
    """Eqs. 9-10 on 20 000 exact draws: Kolmogorov distance below 0.02, scale within 1 %."""
    R = _draws(20000, 0.2, 0.5, seed=2)
    fit = fit_density(0.8 * R, noises=(0.0,))
    assert fit.scale == pytest.approx(0.8, rel=0.01)
    assert kolmogorov_distance((fit.epsilon, fit.beta), (0.2, 0.5)) < 0.02


def test_density_mle_with_radius_errors():
    """5 000 draws with 3 % relative error: the noise-aware MLE keeps the scale within 1 %
    and the distribution within 0.03; the exact-radius MLE, as a control, lets the radii just
    past the edge pull the scale out by more than twice as much."""
    R = _draws(5000, 0.3, 0.4, seed=4)
    noisy = 0.8 * R * (1.0 + 0.03 * np.random.default_rng(5).standard_normal(len(R)))
    fit = fit_density(noisy)
    assert fit.scale == pytest.approx(0.8, rel=0.01)
    assert kolmogorov_distance((fit.epsilon, fit.beta), (0.3, 0.4)) < 0.03
    exact = fit_density(noisy, noises=(0.0,))
    assert abs(exact.scale / 0.8 - 1.0) > 2 * abs(fit.scale / 0.8 - 1.0)


def test_density_mle_counts_the_pieces_of_a_fiber_once():
    """A broken fiber's pieces each carry its R: weighted by their share of the fiber, the MLE
    is that of the whole fibers (to optimiser precision); unweighted, as a control, the outer
    fibers broken into four pieces each pull the distribution away by more than 0.03."""
    R = _draws(600, 0.1, 0.5, seed=6)
    broken = R > 0.7
    pieces = np.concatenate([R[~broken]] + [R[broken]] * 4)
    weights = np.concatenate([np.ones((~broken).sum())] + [np.full(broken.sum(), 0.25)] * 4)
    whole = fit_density(R)
    weighted = fit_density(pieces, weights=weights)
    unweighted = fit_density(pieces)
    assert kolmogorov_distance((weighted.epsilon, weighted.beta), (whole.epsilon, whole.beta)) < 0.005
    assert weighted.scale == pytest.approx(whole.scale, rel=0.002)
    assert kolmogorov_distance((unweighted.epsilon, unweighted.beta), (whole.epsilon, whole.beta)) > 0.03


def _samples(count: int, n: int, eps: float, beta: float, error: float, seed: int,
             inflated: float = 0.0) -> list[np.ndarray]:
    """``count`` sets of ``n`` radii at scale 0.9, each with a relative Gaussian error; a share
    ``inflated`` of them is also raised by up to 15 % (as a loop the fit half explains raises R_i)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        R = 0.9 * _draws(n, eps, beta, seed + 1 + k) * (1.0 + error * rng.standard_normal(n))
        out.append(R * np.where(rng.uniform(size=n) < inflated, 1.0 + rng.uniform(0.0, 0.15, n), 1.0))
    return out


def _grid_maximum(R: np.ndarray) -> tuple[float, float]:
    """Control: the (eps, beta) of the likelihood's maximum over the same grid the posterior uses."""
    from core.fit import density

    scales = float(np.quantile(R, 0.95)) * density._SCALE_STEPS
    ll = np.stack([density._grid_log_likelihood(R, np.ones_like(R), scales, nz, 0.01, float(R.max()))
                   for nz in (0.01, 0.02, 0.03)])
    eps, beta = density._PAIRS[np.unravel_index(np.argmax(ll), ll.shape)[2]]
    return float(eps), float(beta)


@pytest.mark.parametrize(("eps", "beta", "error", "inflated"),
                         [(0.34, 0.42, 0.02, 0.0), (0.0, 0.2, 0.01, 0.15)])
def test_posterior_estimate_is_steadier_than_the_maximum(eps: float, beta: float, error: float,
                                                         inflated: float) -> None:
    """24 samples of 110 radii (a paper-sized ply set) at polyester1's (eps, beta) with a 2 %
    radius error, and at cotton1's with 1 % and 15 % of the radii raised as loops raise them:
    the posterior's estimate lies nearer the truth on average than the likelihood's maximum over
    the same grid, which jumps along the ridge of (eps, beta, lambda) (measured: KS 0.021 vs
    0.033 and 0.031 vs 0.038); and the spread the fit reports matches the distance it lands at
    within a factor 2."""
    landed, maxima, spreads = [], [], []
    for R in _samples(24, 110, eps, beta, error, seed=20, inflated=inflated):
        fit = fit_density(R)
        landed.append(kolmogorov_distance((fit.epsilon, fit.beta), (eps, beta)))
        maxima.append(kolmogorov_distance(_grid_maximum(R), (eps, beta)))
        spreads.append(fit.spread)
    assert np.mean(landed) < 0.9 * np.mean(maxima)
    assert 0.5 < np.mean(landed) / np.mean(spreads) < 2.0


@pytest.mark.parametrize("error", [0.01, 0.03])
def test_the_radius_error_is_read_from_the_radii(error: float) -> None:
    """3 000 radii with a 1 % or a 3 % relative error: the posterior puts the most weight on the
    error that made them, and the scale lands within 1 %."""
    R = _samples(1, 3000, 0.2, 0.5, error, seed=40)[0]
    fit = fit_density(R)
    assert fit.noise == error
    assert fit.scale == pytest.approx(0.9, rel=0.01)


def test_spread_shrinks_with_the_number_of_fibers() -> None:
    """The reported spread of the distribution falls roughly as 1 / sqrt(n): 100 radii leave it
    over three times as open as 3 000 (measured 0.040 and 0.011; sqrt(30) = 5.5)."""
    few = fit_density(_samples(1, 100, 0.2, 0.5, 0.02, seed=50)[0]).spread
    many = fit_density(_samples(1, 3000, 0.2, 0.5, 0.02, seed=50)[0]).spread
    assert few > 3.0 * many


def test_too_few_radii_is_a_fit_error() -> None:
    with pytest.raises(FitError, match="at least 2 finite positive radii, got 1"):
        fit_density(np.array([0.5, np.nan, -1.0]))


def test_radii_known_only_as_bounds_do_not_set_the_scale():
    """A loop the migration fit cannot tell from R_i lifts a piece's R_i to the loop's peak, drawn
    around the ply edge whatever the fiber's own radius (docs/model.md, step 4). 2 000 radii at
    scale 0.9 with 2 % error, 40 % of them lifted to 1.0-1.2 x the scale: taken as upper bounds
    (their likelihood F(R / lambda)) the scale stays within 3 % and the distribution within
    0.04; taken as radii, as a control, the scale comes out more than 10 % large."""
    rng = np.random.default_rng(8)
    R = 0.9 * _draws(2000, 0.1, 0.5, seed=7) * (1.0 + 0.02 * rng.standard_normal(2000))
    lifted = rng.uniform(size=len(R)) < 0.4
    observed = np.where(lifted, 0.9 * rng.uniform(1.0, 1.2, len(R)), R)
    bounded = fit_density(observed, bounds=lifted)
    assert bounded.scale == pytest.approx(0.9, rel=0.03)
    assert kolmogorov_distance((bounded.epsilon, bounded.beta), (0.1, 0.5)) < 0.04
    assert bounded.samples == len(R)
    assert fit_density(observed).scale > 1.1 * 0.9


def test_bounds_need_a_radius_error_and_two_radii():
    R = np.linspace(0.1, 0.9, 50)
    with pytest.raises(FitError, match="radius error above 0"):
        fit_density(R, noises=(0.0,), bounds=R > 0.5)
    with pytest.raises(FitError, match="at least 2"):
        fit_density(R, bounds=R > 0.01)
