"""The fit's compiled kernels (core.fit.kernels) against the formulas they compile."""

from __future__ import annotations

import numpy as np
import pytest

from core.curves import Curves
from core.fit import kernels, migration


def _curves(seed: int) -> tuple[Curves, np.ndarray, np.ndarray, np.ndarray]:
    g = np.random.default_rng(seed)
    counts = g.integers(2, 40, 30)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    theta = np.concatenate([np.sort(g.uniform(-8, 8, c)) for c in counts])
    curves = Curves(np.column_stack([np.zeros((len(theta), 2)), theta]), offsets)
    return curves, g.uniform(0.1, 1.0, len(theta)), g.uniform(0.2, 1.1, len(theta)), theta


def test_grid_errors_is_the_least_squares_of_eq_8():
    # per (R_min, phase, fiber): R_i = <r, m> / <m, m> (at least 0), error <r - R_i m, r - R_i m>;
    # the kernel keeps the best phase. Rounding only: 1e-9 relative.
    curves, w, r, theta = _curves(1)
    r_mins, phases, s = np.array([0.0, 0.4, 0.9]), np.linspace(0, 2 * np.pi, 16, endpoint=False), 1.3
    err, arg, rad = kernels.grid_errors(curves.offsets, w, r, theta, s, r_mins, phases)
    for f in range(len(curves)):
        sl = slice(curves.offsets[f], curves.offsets[f + 1])
        for i, rm in enumerate(r_mins):
            m = 0.5 * (1 + rm) + 0.5 * (1 - rm) * np.cos(s * theta[sl][None, :] + phases[:, None])
            R = np.maximum((m * w[sl] * r[sl]).sum(1) / (m * w[sl] * m).sum(1), 0.0)
            e = ((r[sl] - R[:, None] * m) ** 2 * w[sl]).sum(1)
            assert arg[i, f] == np.argmin(e)
            assert np.isclose(err[i, f], e.min(), rtol=1e-9, atol=1e-12)
            assert np.isclose(rad[i, f], R[np.argmin(e)], rtol=1e-9)


def test_cis_is_e_to_the_i_t_within_two_ulp():
    # one range reduction and fdlibm's polynomials; numpy's exp (libm) as the reference: both within
    # an ulp of the true value, so 2 ulp (4.4e-16) apart at most, over every quadrant and the
    # arguments the fit forms (wavenumbers up to 1e3 / cm times heights up to 1e2 cm) and up to
    # the reduction's limit, 1e6, where libm takes over
    g = np.random.default_rng(0)
    t = np.concatenate([np.linspace(-np.pi, np.pi, 4001), g.uniform(-1e5, 1e5, 20000),
                        g.uniform(-1e6, 1e6, 5000), [-1e6, 1e6, 3e7, -1e12], np.arange(-8, 9) * np.pi / 4])
    got = np.array([kernels._cis(x) for x in t])
    assert np.max(np.abs(got - np.exp(1j * t))) <= 4.5e-16


# (2e11, 0.7): k |z| up to 1.6e12, far past the one-reduction range (there 1e-4 off): libm's sine
# and cosine must take over
@pytest.mark.parametrize(("k", "q"), [(2.1, -0.7), (2e11, 0.7)])
def test_orbit_sums_are_the_fibers_gram_sums(k: float, q: float):
    curves, w, _, z = _curves(2)
    vertex = (np.arange(len(z)) % 7 != 0).astype(np.float64)
    wc = w + 1j * np.sin(z)
    turn = np.exp(2j * np.pi * (np.arange(len(z)) % 3) / 3)
    sums = kernels.orbit_sums(curves.offsets, z, wc, turn, vertex, k, q)
    ek, eq = np.exp(1j * k * z), np.exp(1j * q * z)  # the products of the model's two turns
    g = [ek * eq, ek * np.conj(eq)]
    d = [np.ones_like(z), z, z * z, ek * turn]
    cols = ([np.conj(g[0]) * g[1]] + [np.conj(a) * b for a in g for b in d] + [np.conj(a) * wc for a in g]
            + [np.conj(a) * b for a in d for b in d] + [np.conj(a) * wc for a in d] + [np.abs(wc) ** 2])
    seg = curves.segment_ids()
    for c, v in enumerate(cols):
        want = np.bincount(seg, (vertex * v).real) + 1j * np.bincount(seg, (vertex * v).imag)
        assert np.allclose(sums[:, c], want, rtol=1e-12, atol=1e-12)
    assert sums.shape[1] == len(cols)


def test_turned_moments_are_every_curves_mean_and_slope_in_each_turning_frame():
    curves, w, _, z = _curves(3)
    points = np.column_stack([w, np.cos(z), z])
    ks = np.array([-3.0, 0.0, 0.4, 7.5])
    mean, slope = kernels.turned_moments(curves.offsets, points, ks)
    for j, k in enumerate(ks):
        v = (points[:, 0] + 1j * points[:, 1]) * np.exp(-1j * k * z)
        for f, (lo, hi) in enumerate(zip(curves.offsets[:-1], curves.offsets[1:])):
            line = np.polyfit(z[lo:hi], v[lo:hi], 1)  # least-squares line in z: (slope, intercept)
            assert np.isclose(mean[j, f], v[lo:hi].mean(), rtol=1e-12, atol=1e-12)
            assert np.isclose(slope[j, f], line[0], rtol=1e-9, atol=1e-9)


def test_turned_moments_of_a_curve_at_one_height_have_no_slope():
    points = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [2.0, 3.0, 1.0]])
    mean, slope = kernels.turned_moments(np.array([0, 2, 3]), points, np.array([0.0]))
    assert np.allclose(mean[0], [0.5 + 0.5j, 2.0 + 3.0j])
    assert np.all(slope == 0.0)


def test_centre_votes_are_the_best_k_fold_vote_over_the_rates():
    # every rate's vote in numpy; the kernel tries every other rate and the two next to the best
    g = np.random.default_rng(5)
    mean = g.normal(size=(3, 50)) + 1j * g.normal(size=(3, 50))
    slope = g.normal(size=(3, 50)) + 1j * g.normal(size=(3, 50))
    counts, rates, K = g.integers(2, 30, 50).astype(float), np.linspace(-2.0, 2.0, 9), 3
    c = mean[:, None, :] + 1j * rates[None, :, None] * slope[:, None, :]
    h = np.sum(counts * np.abs(mean[:, None, :]) * np.exp(1j * K * np.angle(c)), axis=2)
    every = np.abs(h) / counts.sum()
    strength, phase, best = kernels.centre_votes(mean, slope, counts, K, rates)
    for j in range(3):
        coarse = 2 * int(np.argmax(every[j, ::2]))
        tried = [coarse] + [a for a in (coarse - 1, coarse + 1) if 0 <= a < len(rates)]
        a = max(tried, key=lambda i: every[j, i])
        assert best[j] == a
        assert np.isclose(strength[j], every[j, a], rtol=1e-12)
        assert np.isclose(np.exp(1j * K * phase[j]), h[j, a] / abs(h[j, a]), rtol=1e-9)


def test_turned_moments_step_through_runs_of_evenly_spaced_wavenumbers():
    # runs of 5: e^{-ikz} by products within a run; the same means as one sine and cosine per k,
    # to rounding (a few ulp per step)
    curves, w, _, z = _curves(5)
    points = np.column_stack([w, np.cos(z), z])
    ks = np.concatenate([-2.0 + 0.3 * np.arange(5), 6.1 + 0.05 * np.arange(5)])
    stepped = kernels.turned_moments(curves.offsets, points, ks, run=5)
    for a, b in zip(stepped, kernels.turned_moments(curves.offsets, points, ks)):
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="runs of 3"):
        kernels.turned_moments(curves.offsets, points, ks, run=3)


def test_hump_sums_are_the_loop_ramps_sums():
    # every vertex's hump and ramp from core.fit.migration._loop_ramp (cut short where the fiber's
    # ramps end inside a hump), summed per (phase, fiber) and per hump slot; rounding only
    curves, w, r, theta = _curves(6)
    seg = curves.segment_ids()
    lo, hi = migration._fiber_ends(curves, theta)
    lo = lo - np.where(np.arange(len(lo)) % 2, 0.0, 3.0)  # half the fibers' ramps run past their ends
    s, phases = 0.7, np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    sums = migration.hump_sums(curves, r, w, theta, s, phases=8, ends=(lo, hi))
    whole_humps = cut_humps = 0
    for q, ph in enumerate(phases):
        psi = s * theta + ph
        to_lo, to_hi = s * (theta - lo[seg]), s * (hi[seg] - theta)
        j, h = migration._loop_ramp(psi, to_lo, to_hi)
        d = psi - 2 * np.pi * j
        whole = np.where(d <= 0, to_lo - d, to_hi + d) >= np.pi
        whole_humps += whole.sum()
        cut_humps += (~whole).sum()
        c = np.cos(psi)
        for i, v in enumerate([w, w * c, w * c * c, w * r, w * r * c]):
            assert np.allclose(sums.fiber[i, q], np.bincount(seg, v, len(curves)), rtol=1e-12, atol=1e-12)
        slot = sums.first[q, seg] + j - sums.low[q, seg]
        for i, v in enumerate([w * h, w * h * c, w * h * c * c, w * h * h, w * h * h * c, w * h * h * c * c,
                               w * h * r, w * h * r * c]):
            assert np.allclose(sums.hump[i][slot], np.bincount(slot, v, sums.hump.shape[1])[slot],
                               rtol=1e-12, atol=1e-12)
    assert whole_humps > 0 and cut_humps > 0  # both ramps are exercised


def test_grid_log_likelihood_is_the_interpolated_mixture():
    g = np.random.default_rng(4)
    table = g.uniform(0.0, 3.0, (5, 40)).astype(np.float32)
    index = g.integers(0, 39, (3, 25))
    frac = g.uniform(0.0, 1.0, (3, 25))
    W, scales = g.uniform(0.1, 2.0, 25), np.array([0.8, 1.0, 1.3])
    out = kernels.grid_log_likelihood(table, index, frac, W, scales, 0.01, 1.2)
    for a in range(3):
        val = (1 - frac[a]) * table[:, index[a]] + frac[a] * table[:, index[a] + 1]
        want = np.log(0.99 * val / scales[a] + 0.01 / 1.2) @ W
        assert np.allclose(out[a], want, rtol=1e-12)

