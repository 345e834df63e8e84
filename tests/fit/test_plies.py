"""The ply count K and the ply wavenumber from the fibers alone (core.fit.plies)."""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import FitError
from core.fit import plies
from core.fit.axis import fit_axis, to_axis_frame
from core.fit.degrade import damage_family
from core.fit.plies import estimate_ply_count
from core.generate import generate
from core.model import Sample
from core.presets import PRESET_NAMES, load_preset, load_preset_file
from tests.fit.random_yarns import overlapping_yarn


def _yarn(preset: str, seed: int):
    length = load_preset_file(preset).sample.length
    return generate(load_preset(preset), Sample(length=length), seed=seed), length


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_ply_count_of_the_presets(preset: str) -> None:
    """K exactly on four yarns per preset (the issue's criterion), 2 and 3 plies alike."""
    truth = load_preset(preset)
    for seed in range(1, 5):
        fibers, length = _yarn(preset, seed)
        assert estimate_ply_count(fibers, length)[0] == truth.plies, f"seed {seed}"


def test_ply_count_where_the_plies_overlap_at_the_axis() -> None:
    """cotton2, seed 1: the plies' cross-sections reach across the axis, and the 3-fold point
    periodogram has no peak at the ply wavenumber among its highest, while the 6-fold one has.
    Searched at the peaks of every harmonic, K = 3 is found. Control: searched at the 3-fold
    peaks only (its twelve highest), K = 3 lands at a wrong wavenumber (18 % off), scoring 70 %
    of what it scores at the true one. (Scored by the curve means, before orbit centres, that
    was under 60 % of K = 6, which the divisor rule then kept.)"""
    fibers, length = _yarn("cotton2", 1)
    K, scores = estimate_ply_count(fibers, length)
    assert K == 3
    pts, seg = fibers.points, fibers.segment_ids()
    own = plies._candidates(pts, length, range(3, 4), per_harmonic=12)
    k, _, strength = plies._best_k(pts, seg, len(fibers), 3, own, length)
    truth = load_preset("cotton2")
    assert abs(k * truth.ply_pitch / (2 * np.pi) - 1.0) > 0.1
    assert strength < 0.8 * scores[3]


# (seed, length): K 2-5 x e_X 1, 1.5 and 2 times the ply-centre distance each, 30 fibers per ply
OVERLAP_GRID = [(seed, length, K, overlap) for seed, length in [(0, 0.5), (1, 0.5), (2, 0.5), (3, 0.5),
                                                               (0, 1.0), (1, 1.0)]
                for K in range(2, 6) for overlap in (1.0, 1.5, 2.0)]


def _overlapping_sample(seed: int, length: float, K: int, overlap: float):
    """A yarn of :func:`~tests.fit.random_yarns.overlapping_yarn`, damaged by the family's setting
    of ``seed`` and taken into its axis frame as the pipeline's axis stage does."""
    truth = overlapping_yarn(seed, K, overlap)
    fibers = damage_family(seed).fibers(generate(truth, Sample(length=length), seed=seed), seed)
    axis = fit_axis(fibers)
    return to_axis_frame(fibers.select(axis.inliers), axis), axis.length


def _ply_count_misses(samples) -> list:
    misses = []
    for (seed, length, K, overlap), (fibers, sample_length) in zip(OVERLAP_GRID, samples):
        try:
            found = estimate_ply_count(fibers, sample_length)[0]
        except FitError:
            found = None
        if found != K:
            misses.append((seed, length, K, overlap, found))
    return misses


def test_ply_count_of_overlapping_plies_of_30_broken_fibers(monkeypatch):
    """Without a tracker, K exactly on every yarn of the grid (issue 12): plies whose long
    semi-axis is up to twice the ply-centre distance, 30 fibers per ply, on 0.5 and 1 cm broken
    by the damage family (seed 0: pieces of 0.11 cm mean, a fifth of a fiber turn). The worst
    case scores its K 1.6 times any other trial K but its multiples.

    Control: scored by the curve means (orbit rate u = 0 only), as before, K is wrong or not
    found on 17 of the 72, among them the two the issue measured (seed 0, 1 cm: K 3 at 2 x taken
    for 5, K 4 at 1.5 x for 6): each piece's mean lies off its ply centre by its part of an orbit."""
    samples = [_overlapping_sample(*case) for case in OVERLAP_GRID]
    assert _ply_count_misses(samples) == []
    monkeypatch.setattr(plies, "_ORBIT_RATES", np.zeros(1))
    misses = _ply_count_misses(samples)
    assert len(misses) >= 12
    assert {(0, 1.0, 3, 2.0, 5), (0, 1.0, 4, 1.5, 6)} <= set(misses)
