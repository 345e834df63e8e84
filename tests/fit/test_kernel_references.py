"""The orbit and loop kernels against plain references (tests/fit/naive.py) that solve the same
least-squares problems vertex by vertex with general solvers.

The kernels solve from per-fiber sums with their own elimination (the orbit fit's Schur
complement of 2 x 2 blocks, the loop model's Newton steps on an active set); the references
build every vertex's row and call numpy's ``lstsq`` or scipy's ``nnls``. They agree to rounding
of the sums (relative 1e-7 on the solutions of conditioned systems; the orbit fit's Gram sums of
a few hundred vertices lose a few digits in the elimination).
"""

from __future__ import annotations

import numpy as np
import pytest

from core.curves import Curves
from core.fit import kernels, migration
from tests.fit import naive


def _orbit_fibers(seed: int, plies: int = 3, fibers: int = 12):
    """Fibers of the orbit model (a bowed axis, ply helix, each fiber's ellipse) with noise."""
    g = np.random.default_rng(seed)
    counts = g.integers(20, 60, fibers)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    k, q = 2 * np.pi / 0.8, 2 * np.pi / 0.3
    z = np.concatenate([np.sort(g.uniform(-1, 1, c)) for c in counts])
    seg = np.repeat(np.arange(fibers), counts)
    turn = np.exp(2j * np.pi * (seg % plies) / plies)
    x = np.array([0.01 + 0.02j, 0.003 - 0.001j, 0.004 + 0.002j, 0.03 * np.exp(0.4j)])
    beta = 0.01 * (g.normal(size=(fibers, 2)) + 1j * g.normal(size=(fibers, 2)))
    d, gg = naive.orbit_model_columns(z, turn, k, q)
    w = d @ x + np.sum(gg * beta[seg], axis=1) + 5e-4 * (g.normal(size=len(z)) + 1j * g.normal(size=len(z)))
    vertex = (g.uniform(size=len(z)) > 0.1).astype(np.float64)
    return offsets, z, w, turn, vertex, k * 1.01, q * 0.99  # slightly off the truth, as Nelder-Mead tries


def _kernel_orbit_fit(offsets, z, w, turn, vertex, k, q, weight, slack):
    """The kernels composed as core.fit.orbits._Orbits.solve composes them."""
    sums = kernels.orbit_sums(offsets, z, w, turn, vertex, k, q)
    inv, inv_gd, inv_gw, system, rhs = kernels.orbit_schur(sums, weight)
    system[-1, -1] += slack
    sol = np.linalg.solve(system, rhs)
    beta, per_fiber = kernels.orbit_errors(sums, inv, inv_gd, inv_gw, sol[:-1], sol[-1])
    return sol[:-1], beta, per_fiber


@pytest.mark.parametrize("slack", [1e-6, 1.0, 1e6])
def test_orbit_schur_and_errors_solve_the_dense_orbit_least_squares(slack: float):
    # slack from nearly a hard constraint on the mean orbit term to nearly none
    offsets, z, w, turn, vertex, k, q = _orbit_fibers(1)
    F = len(offsets) - 1
    weight = np.where(np.arange(F) % 4 == 0, 0.5, 1.0)
    x, beta, per_fiber = _kernel_orbit_fit(offsets, z, w, turn, vertex, k, q, weight, slack)
    x0, beta0, per0 = naive.orbit_fit(offsets, z, w, turn, vertex, k, q, weight, slack)
    assert np.allclose(x, x0, rtol=1e-7, atol=1e-9)
    assert np.allclose(beta, beta0, rtol=1e-6, atol=1e-9)
    # the kernel's errors come from the Gram sums, the reference's from the residuals
    assert np.allclose(per_fiber, per0, rtol=1e-6, atol=1e-12)
    # the constraint bites where the slack is small: the weighted mean orbit term is then ~0
    n = np.bincount(np.repeat(np.arange(F), np.diff(offsets)), vertex, F)
    mean = abs(np.sum(weight * n * beta[:, 0])) / np.sum(weight * n)
    if slack <= 1e-6:
        assert mean < 1e-5
    else:
        assert mean > 1e-5 if slack >= 1e6 else True


def test_orbit_fibers_of_weight_zero_take_no_part():
    offsets, z, w, turn, vertex, k, q = _orbit_fibers(2)
    F = len(offsets) - 1
    weight = np.ones(F)
    weight[[1, 5]] = 0.0
    w = w.copy()
    seg = np.repeat(np.arange(F), np.diff(offsets))
    w[seg == 5] += 0.2  # a stray: moves nothing while its weight is 0
    x, beta, _ = _kernel_orbit_fit(offsets, z, w, turn, vertex, k, q, weight, 1.0)
    x0, beta0, _ = naive.orbit_fit(offsets, z, w, turn, vertex, k, q, weight, 1.0)
    used = weight > 0
    assert np.allclose(x, x0, rtol=1e-7, atol=1e-9)
    assert np.allclose(beta[used], beta0[used], rtol=1e-6, atol=1e-9)


def test_orbit_residual_is_the_models_distance_at_every_vertex():
    offsets, z, w, turn, vertex, k, q = _orbit_fibers(3)
    F = len(offsets) - 1
    x, beta, _ = _kernel_orbit_fit(offsets, z, w, turn, vertex, k, q, np.ones(F), 1.0)
    residual, per_fiber = kernels.orbit_residual(offsets, z, w, turn, vertex, k, q, x, beta)
    want = naive.orbit_residual(offsets, z, w, turn, k, q, x, beta)
    assert np.allclose(residual, want, rtol=1e-12, atol=1e-15)
    seg = np.repeat(np.arange(F), np.diff(offsets))
    assert np.allclose(per_fiber, np.bincount(seg, vertex * want ** 2, F), rtol=1e-12)


def _looped_fibers(seed: int, s: float = 0.8, r_min: float = 0.6):
    """Fibers of Eq. 3's migration, loops lifting some of their humps, with noise."""
    g = np.random.default_rng(seed)
    counts = g.integers(30, 90, 24)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    theta = np.concatenate([np.sort(g.uniform(0, g.uniform(8, 30), c)) for c in counts])
    curves = Curves(np.column_stack([np.zeros((len(theta), 2)), theta]), offsets)
    seg = curves.segment_ids()
    phase = g.uniform(0, 2 * np.pi, len(counts))
    R = g.uniform(0.3, 0.9, len(counts))
    psi = s * theta + phase[seg]
    m = 0.5 * (1 + r_min) + 0.5 * (1 - r_min) * np.cos(psi)
    lo, hi = migration._fiber_ends(curves, theta)
    j, h = migration._loop_ramp(psi, s * (theta - lo[seg]), s * (hi[seg] - theta))
    lifted = (g.uniform(size=(len(counts), 64)) < 0.3)[seg, np.clip(j, 0, 63)]
    r = R[seg] * m * (1 + 0.6 * h * lifted) + 0.01 * g.normal(size=len(theta))
    w = g.uniform(0.2, 1.0, len(theta))
    return curves, np.abs(r), w, theta, s, r_min


@pytest.mark.parametrize(("min_gain", "separable"), [(0.0, 0.0), (0.25, 0.15)])
def test_humps_fit_is_the_non_negative_least_squares_of_the_loop_model(min_gain: float, separable: float):
    # (0, 0): plain NNLS; (0.25, 0.15): with the drop rules of core.fit.migration._solve_humps
    curves, r, w, theta, s, r_min = _looped_fibers(4)
    sums = migration.hump_sums(curves, r, w, theta, s, phases=8)
    allowed = sums.whole.copy()
    c0, c1 = 0.5 * (1 + r_min), 0.5 * (1 - r_min)
    err, R, gains = kernels.humps_fit(sums.fiber, sums.hump, allowed, sums.rr, sums.first, c0, c1,
                                      min_gain, separable, 50)
    ends = migration._fiber_ends(curves, theta)
    seg = curves.segment_ids()
    lifted_humps = 0
    for q in (0, 3, 6):
        m, slot, lifted = naive.loop_design(curves, theta, s, sums.phases[q], r_min, ends, sums, q)
        for f in range(len(curves)):
            on = seg == f
            e0, R0, g0 = naive.loop_fit(r[on], w[on], m[on], slot[on], lifted[on], allowed, min_gain,
                                        separable)
            assert np.isclose(err[q, f], e0, rtol=1e-7, atol=1e-10 * sums.rr[f])
            assert np.isclose(R[q, f], R0, rtol=1e-7, atol=1e-10)
            for j, gain in g0.items():
                assert np.isclose(gains[j], gain, rtol=1e-6, atol=1e-8)
                assert gain == 0 or gain >= min_gain  # the weak humps were dropped
                lifted_humps += gain > 0
    assert lifted_humps >= 10  # loops were found, not only fibers without any


def test_humps_fit_keeps_the_humps_that_may_not_carry_a_loop_at_zero():
    curves, r, w, theta, s, r_min = _looped_fibers(5)
    sums = migration.hump_sums(curves, r, w, theta, s, phases=4)
    allowed = np.zeros_like(sums.whole)
    c0, c1 = 0.5 * (1 + r_min), 0.5 * (1 - r_min)
    err, R, gains = kernels.humps_fit(sums.fiber, sums.hump, allowed, sums.rr, sums.first, c0, c1,
                                      0.0, 0.0, 50)
    assert np.all(gains == 0.0)
    # no loop column: R_i is the plain least squares <w r, m> / <w m, m>, the error its residual
    ends = migration._fiber_ends(curves, theta)
    m, slot, _ = naive.loop_design(curves, theta, s, sums.phases[1], r_min, ends, sums, 1)
    seg = curves.segment_ids()
    Rls = np.maximum(np.bincount(seg, w * r * m) / np.bincount(seg, w * m * m), 0.0)
    assert np.allclose(R[1], Rls, rtol=1e-9)
    assert np.allclose(err[1], np.bincount(seg, w * (r - Rls[seg] * m) ** 2), rtol=1e-7, atol=1e-12)
