"""Eq. 5 refitted from the fibers' orbits (core.fit.orbits): ply centres and the yarn axis.

Yarns from our generator (fixed seeds, 1 cm, no flyaway perturbation) have
their axis on world z through the origin; :func:`core.fit.axis.fit_axis`
finds it from slab centroids, which the yarn's few hundred random fiber
positions pull off by up to a tenth or more of the balanced radius b. Where
the fiber twist turns the fibers' orbits against the plies (seeds 1, 2, 5:
a third of a turn or more of ``k + q`` over the sample) the orbit fit must
put the axis back within 0.03 b (a base-radius error of 0.03, under the 3 %
the density stage allows for). Where the orbits stand still in the world
(``alpha = -alpha_ply``) or a yarn holds barely a hundred fibers, only the
mean of the fibers' orbits places the axis, which F fibers know to about
0.6 b / sqrt(F): there 0.07 b. Ply radius and pitch: within 1 % (Table 2
asks 5 %).
"""

from __future__ import annotations

import numpy as np
import pytest

from core.fit.axis import fit_axis, to_axis_frame
from core.fit.degrade import bend
from core.fit.orbits import fit_orbits
from core.fit.plies import estimate_ply_centers
from core.generate import generate
from core.model import Sample
from tests.fit.random_yarns import random_params


def _true_axis(axis, z: np.ndarray) -> np.ndarray:
    """(x, y) in the axis frame of the world z axis, at frame heights ``z``."""
    ends = axis.to_frame(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]))
    t = (z - ends[0, 2]) / (ends[1, 2] - ends[0, 2])
    return ends[0, :2] + t[:, None] * (ends[1, :2] - ends[0, :2])


def _fit(params, seed, bend_radius=np.inf):
    fibers = bend(generate(params, Sample(length=1.0), seed=seed), bend_radius)
    axis = fit_axis(fibers)
    local = to_axis_frame(fibers, axis)
    _, ply, helix = estimate_ply_centers(local, axis.length, params.plies)
    return axis, helix, fit_orbits(local, ply, helix)


@pytest.mark.parametrize(("seed", "plies", "balanced", "tolerance"),
                         [(1, 3, False, 0.03), (2, None, False, 0.03), (5, None, False, 0.03),
                          (3, None, False, 0.07), (16, None, False, 0.07), (11, 2, True, 0.07)])
def test_orbits_find_axis_and_ply_centres(seed, plies, balanced, tolerance) -> None:
    params = random_params(seed, plies)
    if balanced:
        # the fiber twist undoes the ply twist exactly: every fiber's orbit stands still in the
        # world, and only the soft constraint on the orbits' mean can place the axis
        params = params.model_copy(update={"fiber_pitch": -params.ply_pitch})
    axis, centroid, orbits = _fit(params, seed)
    b = params.balanced_radius
    z = np.linspace(-0.45, 0.45, 10)
    truth = _true_axis(axis, z)
    off = np.hypot(*(orbits.axis_at(z) - truth).T).max() / b
    assert off < tolerance, f"axis off by {off:.3f} b"
    assert abs(orbits.ply_radius / params.ply_radius - 1) < 0.01
    assert abs(orbits.pitch / params.ply_pitch - 1) < 0.01
    for ply in range(params.plies):
        phi = 2 * np.pi * z / params.ply_pitch + 2 * np.pi * ply / params.plies
        world = np.stack([0.5 * params.ply_radius * np.cos(phi), 0.5 * params.ply_radius * np.sin(phi),
                          z], axis=1)
        expected = axis.to_frame(world)
        fitted = orbits.centers(expected[:, 2], ply)
        gap = np.hypot(*(fitted - expected[:, :2]).T).max() / b
        assert gap < tolerance + 0.01, f"ply {ply} centre off by {gap:.3f} b"
    if tolerance < 0.05:
        # the slab-centroid helix the orbit fit starts from misses by more (seeds 1, 2, 5:
        # 0.17, 0.08, 0.06 b), so the test can fail
        assert np.hypot(*(centroid.axis_at(z) - truth).T).max() / b > 2 * tolerance


def test_too_few_fibers_leave_the_helix_as_it_came() -> None:
    params = random_params(1, 3)
    fibers = generate(params, Sample(length=1.0), seed=1)
    axis = fit_axis(fibers)
    local = to_axis_frame(fibers, axis)
    _, ply, helix = estimate_ply_centers(local, axis.length, params.plies)
    few = np.arange(5)
    assert fit_orbits(local.select(few), ply[few], helix) == helix


@pytest.mark.parametrize(("seed", "plies"), [(6, 4), (1, 3), (3, None)])
def test_a_gentle_bend_is_the_axis_bow(seed, plies) -> None:
    # 1 cm bent to a 25 cm radius: a bow of 1 / 2R = 0.02 per cm^2, 0.005 cm at the ends (0.12-0.17
    # b), under what the centreline takes (core.fit.centreline). Left out of the orbit model, the
    # bow was taken up by every fiber's slowly turning orbit term and the axis moved off: on seed 6
    # (k + q = 0.6 per cm) by 0.019 cm, 0.6 b, which doubled the ellipse
    params = random_params(seed, plies)
    axis, _, orbits = _fit(params, seed, bend_radius=25.0)
    bow = np.hypot(*orbits.axis[4:])
    # the bow's error, measured on halves of the fibers, is 0.0012-0.0017 per cm^2 here
    assert abs(bow / 0.02 - 1) < 0.15, f"bow {bow:.4f}"
    b = params.balanced_radius
    z = np.linspace(-0.45, 0.45, 10)
    # the arc through the world origin, in the axis frame: the chord's line plus the bow
    world = np.stack([(1 - np.cos(z / 25.0)) * 25.0, np.zeros_like(z), 25.0 * np.sin(z / 25.0)], axis=1)
    truth = axis.to_frame(world)
    off = np.hypot(*(orbits.axis_at(truth[:, 2]) - truth[:, :2]).T).max() / b
    assert off < 0.07, f"axis off by {off:.3f} b"
    assert abs(orbits.ply_radius / params.ply_radius - 1) < 0.01


@pytest.mark.parametrize("seed", [1, 2, 3, 16])
def test_a_straight_yarn_keeps_a_straight_axis(seed) -> None:
    # the bow a straight yarn's fibers show stands 0.8-2.6 of its error clear of zero: not taken
    _, _, orbits = _fit(random_params(seed, 3 if seed == 1 else None), seed)
    assert orbits.axis[4:] == (0.0, 0.0)
