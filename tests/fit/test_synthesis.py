"""The regenerate-and-compare check (core.fit.synthesis): it passes a yarn that matches its scan and
warns about one that does not.

cotton1 (1 cm), regenerated twice with different seeds and damaged as a CT-like scan of it was
(the damage measured on that scan), must agree with itself within the check's threshold on the
fiber length inside the ply, the length beyond the flyaway threshold and the piece ends beyond it
(measured: 11 % beyond the boundary, 8 % on the ends). Control: the same yarn with three times
its hairs misses by more than the threshold, on the length and the ends beyond the boundary.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from core.fit.damage import measure_scan
from core.fit.degrade import degrade
from core.fit.synthesis import MISMATCH_THRESHOLD, Measured, compare, synthesize, weighted_ks
from core.generate import generate
from core.model import Sample
from core.presets import load_preset


@pytest.fixture(scope="module")
def setting():
    params = load_preset("cotton1")
    scan = degrade(generate(params, Sample(length=1.0), seed=2), seed=4, dust=0.0)
    return params, measure_scan([scan], [(-0.5, 0.5)])


def _scan(params, damage, seed: int) -> Measured:
    rest, hairs, drawn = synthesize(params, damage, 1.0, 1.2, 2.0, 2.0, seed=seed)
    share = params.hair_density / drawn
    scatter = np.concatenate([rest.scatter, hairs.scatter * np.array([1.0, 1.0, share])])
    return Measured(rest.flyaways, rest.length + share * hairs.length, rest.ends + share * hairs.ends,
                    rest.boundary, rest.per, scatter)


def test_a_yarn_reproduces_its_own_scan(setting) -> None:
    params, damage = setting
    measured = _scan(params, damage, seed=11)
    rest, hairs, drawn = synthesize(params, damage, 1.0, 1.2, 2.0, 2.0, seed=1)
    check = compare(measured, rest, hairs, params.hair_density / drawn)
    assert check["ok"], check["relative_difference"]
    assert check["mismatch"] <= MISMATCH_THRESHOLD


def test_three_times_the_hairs_is_a_mismatch(setting) -> None:
    params, damage = setting
    measured = _scan(params, damage, seed=11)
    rest, hairs, drawn = synthesize(params, damage, 1.0, 1.2, 2.0, 2.0, seed=1)
    check = compare(measured, rest, hairs, 3 * params.hair_density / drawn)
    assert not check["ok"]
    assert check["relative_difference"]["length_beyond_boundary"] > MISMATCH_THRESHOLD
    assert np.isfinite(check["mismatch"])


def test_fig8_scatter_tells_three_times_the_hairs(setting) -> None:
    # Fig. 8's d_max distribution, reported beside the mismatch: the yarn's own scan lies closer to
    # its regeneration than the same regeneration with three times the hairs
    params, damage = setting
    measured = _scan(params, damage, seed=11)
    rest, hairs, drawn = synthesize(params, damage, 1.0, 1.2, 2.0, 2.0, seed=1)
    same = compare(measured, rest, hairs, params.hair_density / drawn)["scatter"]
    more = compare(measured, rest, hairs, 3 * params.hair_density / drawn)["scatter"]
    assert same["d_max_ks"] < more["d_max_ks"]
    assert more["d_max_quantiles_regenerated"][2] > more["d_max_quantiles_measured"][2]


def test_weighted_ks_is_the_two_sample_statistic():
    # equal weights: the two-sample Kolmogorov statistic (scipy's); weights count as repeats
    rng = np.random.default_rng(3)
    a, b = rng.normal(0, 1, 200), rng.normal(0.3, 1.2, 150)
    assert weighted_ks(a, np.ones(200), b, np.ones(150)) == pytest.approx(stats.ks_2samp(a, b).statistic)
    twice = weighted_ks(a, np.full(200, 2.0), b, np.ones(150))
    assert twice == pytest.approx(weighted_ks(np.repeat(a, 2), np.ones(400), b, np.ones(150)))
    assert weighted_ks(a, np.ones(200), a[:0], np.ones(0)) == 0.0
