"""Inputs within the upload caps that no yarn makes: each ends in a FitError naming the problem
(or in a fit), never in another exception and never in a stage whose cost runs away."""

from __future__ import annotations

import numpy as np
import pytest

from core.curves import Curves
from core.errors import FitError
from core.fit import MeasuredSample, fit_yarn
from core.fit.flyaways import FlyawayFit, flyaway_params
from core.formats import read_curves
from tests.conftest import reference_path


@pytest.fixture(scope="module")
def yarn() -> Curves:
    return read_curves(reference_path("cotton1"))


def _fit_error(curves: Curves) -> str:
    with pytest.raises(FitError) as info:
        fit_yarn(MeasuredSample(curves))
    return str(info.value)


def test_all_fibers_at_one_point():
    assert "no yarn found" in _fit_error(Curves(np.zeros((5000, 3)), np.arange(0, 5001, 50)))


def test_all_fibers_within_a_nanometre_of_one_point():
    points = np.random.default_rng(0).normal(0.0, 1e-9, (5000, 3))
    assert "no yarn found" in _fit_error(Curves(points, np.arange(0, 5001, 50)))


def test_a_cloud_of_random_curves():
    points = np.random.default_rng(0).uniform(0.0, 1.0, (200_000, 3))
    assert "no yarn found" in _fit_error(Curves(points, np.arange(0, 200_001, 100)))


def test_a_yarn_with_dust_kilometres_off_the_axis(yarn):
    far = Curves(yarn.points[:2000] + [1e6, 0.0, 0.0], np.arange(0, 2001, 100))
    both = Curves(np.concatenate([yarn.points, far.points]),
                  np.concatenate([yarn.offsets, yarn.offsets[-1] + far.offsets[1:]]))
    assert "no yarn found" in _fit_error(both)


def test_flyaway_shapes_beyond_the_models_bounds_are_a_fit_error():
    part = FlyawayFit(hairs=3, loops=0, hair_tips=[0.02, 0.03, 0.025], loop_peaks=[],
                      slopes_z=[2e4, 1e4, 3e4], slopes_theta=[1.0, 2.0, 1.5], hair_extent=0.0)
    with pytest.raises(FitError, match="hair_span_z the model cannot hold"):
        flyaway_params([part], total_length=1.0, plies=3, balanced=0.02)
    within = FlyawayFit(hairs=3, loops=0, hair_tips=[0.02, 0.03, 0.025], loop_peaks=[],
                        slopes_z=[2.0, 1.0, 3.0], slopes_theta=[1.0, 2.0, 1.5], hair_extent=0.0)
    assert flyaway_params([within], total_length=1.0, plies=3, balanced=0.02)["hair_span_z"].mean > 0


def test_a_yarn_stretched_ten_thousand_times_along_its_axis(yarn):
    """The fibers barely twist over a 100 m sample: what they measure is outside the model."""
    points = yarn.points * [1.0, 1.0, 1e4]
    assert "the model cannot hold" in _fit_error(Curves(points, yarn.offsets))


def test_the_ply_search_scores_a_bounded_number_of_vertices(yarn, monkeypatch):
    """Many tiny curves (or very dense sampling) within the caps: the (K, k) search of the
    plies stage, some 300 wavenumbers scored, visits a bounded share of the vertices."""
    from core.fit import kernels, plies

    rng = np.random.default_rng(1)
    copies = [yarn.points + rng.normal(0.0, 1e-4, yarn.points.shape) for _ in range(8)]
    dense = Curves(np.concatenate(copies), np.concatenate(
        [[0], *(yarn.offsets[1:] + i * yarn.n_points for i in range(8))]))
    seen = []
    turned_moments = kernels.turned_moments
    monkeypatch.setattr(kernels, "turned_moments",
                        lambda o, p, k, run=1: seen.append(len(p)) or turned_moments(o, p, k, run))
    K, _ = plies.estimate_ply_count(dense, length=1.0)
    assert K == 3
    assert dense.n_points > plies._SEARCH_VERTICES >= max(seen)
