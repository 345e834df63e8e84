"""Fits of scans as they come: a bent yarn, lost material, swaps, voxels, biased centres, short samples.

Each case is a random yarn (tests/fit/random_yarns.py) under the default
damage (core.fit.degrade.Damage: pieces of 0.3 cm, 5 um jitter, dust, 3 % of
the fibers lost) and one kind of damage of core.fit.degrade.scan_damage's,
at a strength inside its range, checked against every criterion of
tests/fit/acceptance.py (its tolerances). Before the centreline, the
following of fibers across gaps and the axis from the fibers' directions
(docs/fit-robustness.md, "Scans as they come"), each of the first, second
and last kinds missed or was refused; the figures are there.
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.fit.degrade import Damage, short_scan_damage
from core.generate import generate
from core.model import Sample, YarnParams
from tests.fit.acceptance import Yardstick, assert_accepted, misses
from tests.fit.random_yarns import family_yarn, random_params

BASE = Damage()

# lost material, each kind inside scan_damage's range: gaps of 0.03 cm after every break, 15 % of
# the pieces lost where fibers crowd, both ends cut 12 degrees off square, pieces under 0.04 cm
# discarded (about 30 % of the length lost, with the default's)
LOSS = replace(BASE, gap=0.03, crowd_loss=0.15, end_cut_degrees=12.0, min_piece_length=0.04)


def fit_case(truth: YarnParams, length: float, seed: int, damage: Damage, tracked: bool = False):
    sample = Sample(length=length)
    fibers = damage.fibers(generate(truth, sample, seed=seed), seed)
    centres = damage.centres(truth, sample.z_range, seed) if tracked else None
    result = fit_yarn(MeasuredSample(fibers, centres), FitOptions(validate_fit=False))
    return result, Yardstick.generated(truth, length, seed)


# (name, truth, length, seed, damage, tracked, known gaps with their cause)
CASES = [
    # 2 cm bent to a 12 cm radius: the arc leaves its chord by 0.042 cm, 0.8 e_X
    ("bent", random_params(1), 2.0, 1, replace(BASE, bend_radius=12.0, bend_azimuth=0.7), False, set()),
    ("bent tracked", random_params(2), 2.0, 2, replace(BASE, bend_radius=15.0, bend_azimuth=2.0), True,
     set()),
    # 1 cm bent to 12.5 cm: a bow of 0.01 cm (0.25 e_X), under what the centreline takes; the orbit
    # fit's axis bows with it (core.fit.orbits). Before, with the fiber twist nearly undoing the ply
    # twist (k + q = 0.6 per cm), the fibers' orbits took the bow up: e_X +117 %, e_Y +177 %, rho_loop -66 %
    ("gently bent", random_params(6, plies=4), 1.0, 6, replace(BASE, bend_radius=12.5, bend_azimuth=5.3),
     False, set()),
    # m from the fibers followed across the gaps, less what the following adds and loses on the
    # fitted yarn regenerated as damaged and as lost as the scan (docs/fitting.md, "lost material"):
    # 60 against 63 (the length's count: 46), rho_loop 0.85 of the truth. Tracked, m 63 against 73
    # (-14 %; the length's count 53) and rho_loop 0.64: on this yarn the following finds 9 % fewer
    # fibers than there are, and its regenerations follow 13 % more than they hold lost or not,
    # hairs that pass for regular fibers among them; with the humps that breaks cut open to loops
    # fewer of the humps whose centre a piece holds are lifted
    ("lost material", random_params(1), 1.0, 1, LOSS, False, set()),
    ("lost material tracked", random_params(2), 1.0, 2, LOSS, True, {"fibers_per_ply", "loop_density"}),
    # a tracker that lags 0.7 rad behind the plies (more than half the 0.79 rad between two of
    # four plies), reports them 4 % too close to the axis and wanders by 5 % of their distance
    ("biased centres", random_params(3, plies=4), 1.0, 3,
     replace(BASE, radial_bias=-0.04, phase_bias=0.7, centre_wander=0.05), True, set()),
    # 8 % of the pieces jump onto a neighbour, vertices snapped to 6 um voxels
    ("swaps and voxels", random_params(2), 1.0, 2, replace(BASE, swap=0.08, voxel=6e-4, jitter=1e-4), False,
     set()),
    # a yarn 0.21 cm across (K 5, 104 fibers per ply) on 0.3 cm, pieces of 0.15 cm; its hair tip
    # comes out 0.060 against 0.071 (-15 %): of its 23 tips fewer than 20 point outwards, so the
    # inward ones, which cross the neighbouring plies and read short, are taken too
    ("short", family_yarn(9).truth, 0.3, 9, replace(BASE, piece_length=0.15), False, {"hair_tip"}),
    ("short few", family_yarn(4).truth, 0.3, 4, replace(BASE, piece_length=0.15), False, set()),
]


@pytest.mark.parametrize(("name", "truth", "length", "seed", "damage", "tracked", "gaps"), CASES,
                         ids=[c[0] for c in CASES])
def test_scan_fit(name, truth, length, seed, damage, tracked, gaps) -> None:
    result, ref = fit_case(truth, length, seed, damage, tracked)
    assert_accepted(result.params, ref, gaps)


def test_a_short_view_of_overlapping_plies_keeps_its_ply_helix() -> None:
    # a micro-CT view (core.fit.degrade.short_scan_damage(43)): 0.40 cm, under a ply turn, of a
    # K 5 yarn of 37 fibers per ply whose e_X is as large as the ply-centre distance, traced in
    # pieces of 0.043 cm. The untie stage's refit after the reassignment in the ellipse's metric
    # fell into another minimum (alpha_ply 0.59 cm against 0.42, R_ply 0.049 against 0.087) and no
    # fiber wound with its ply after it: the fit was refused. The ply helix and the ellipse must
    # hold now; m, the flyaways and R_min, from 0.04 cm traces of such a view, are the known gaps
    # of docs/fit-robustness.md ("Short traces")
    length, damage = short_scan_damage(43)
    result, ref = fit_case(random_params(43, plies=5), length, 43, damage)
    held = {"plies", "ply_radius", "ply_pitch", "fiber_pitch", "ellipse_x", "ellipse_y"}
    missed = misses(result.params, ref)
    assert not held & set(missed), missed


def test_a_short_view_takes_the_refit_that_unties_its_plies() -> None:
    # short_scan_damage(54) with its tracked centres: 0.18 cm of a K 4 yarn. The plies stage's
    # orbit fit fell from the tracked centres' R_ply 0.056 to 0.041 cm (true 0.055) and the untie
    # stage's refit brought it back to 0.052; a rule that kept the helix where a refit moved R_ply
    # by more than 25 % kept the wrong one, one fiber then wound with its ply and the fit was
    # refused. It must fit with K and R_ply (within 10 %: the view is under a ply turn long and
    # the tracker's centres 3 % too close to the axis) right
    length, damage = short_scan_damage(54)
    truth = random_params(54, plies=4)
    result, _ = fit_case(truth, length, 54, damage, tracked=True)
    assert result.params.plies == 4
    assert abs(result.params.ply_radius / truth.ply_radius - 1) < 0.1
