"""The ply count K and the ply wavenumber from the fibers alone (core.fit.plies)."""

from __future__ import annotations

import numpy as np
import pytest

from core.fit import plies
from core.fit.plies import estimate_ply_count
from core.generate import generate
from core.model import Sample
from core.presets import PRESET_NAMES, load_preset, load_preset_file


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
    peaks only (its twelve highest), K = 3 lands at a wrong wavenumber and scores under 60 %
    of K = 6, which the divisor rule would then have kept."""
    fibers, length = _yarn("cotton2", 1)
    K, scores = estimate_ply_count(fibers, length)
    assert K == 3
    pts, seg = fibers.points, fibers.segment_ids()
    own = plies._candidates(pts, length, range(3, 4), per_harmonic=12)
    k, _, strength = plies._best_k(pts, seg, len(fibers), 3, own, length)
    truth = load_preset("cotton2")
    assert abs(k * truth.ply_pitch / (2 * np.pi) - 1.0) > 0.1
    assert strength < 0.6 * scores[6]


@pytest.mark.parametrize("n,m", [(1, 1), (1, 5), (64, 2), (777, 333), (4000, 9001)])
def test_chirp_z_transform_equals_scipys(n, m):
    from scipy.signal import czt

    rng = np.random.default_rng(n + m)
    x = rng.normal(size=n) + 1j * rng.normal(size=n)
    w, a = np.exp(-1j * 3 * 0.01 * 0.002), np.exp(1j * 3 * -5.0 * 0.002)
    expected = czt(x, m, w=w, a=a)
    assert np.abs(plies._czt(x, m, w, a) - expected).max() <= 1e-12 * np.abs(expected).max()
