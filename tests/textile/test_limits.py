"""The vertex bounds counted at once for many curves (core.generate.vertex_bounds, as
core.textile.limits.upload_estimate and textile_bound use it) equal the per-curve definition,
core.generate.vertex_bound of each curve's Sample, summed."""

import numpy as np
import pytest

from core.curves import Curves
from core.errors import ParameterError
from core.generate import vertex_bound, vertex_bounds
from core.model import MAX_SAMPLE_LENGTH, Sample
from core.presets import load_preset
from core.textile.curves import length_lower_bounds
from core.textile.limits import textile_bound, upload_estimate
from core.textile.populate import make_textile

SPACING = 0.05


def _lengths(rng, n):
    """Lengths over nine decades and past the longest sample, with values on the rounding edges of
    the vertex count (multiples of the spacing) and of the hair count (halves of 1 / density)."""
    spread = 10.0 ** rng.uniform(-4, 5.5, n)
    on_steps = SPACING * rng.integers(1, 10**6, 40)
    on_hairs = (rng.integers(0, 10**4, 40) + 0.5) / 30.3559   # cotton1's hair density
    return np.concatenate([spread, on_steps, on_hairs, [0.0, MAX_SAMPLE_LENGTH, 2 * MAX_SAMPLE_LENGTH]])


def _segments(lengths):
    """One straight open polyline of each length (two points; a zero length repeats its point)."""
    return Curves.from_list([np.array([[0.0, 0.0, 0.0], [x, 0.0, 0.0]]) for x in lengths])


@pytest.mark.parametrize("spacing", [SPACING, 0.003])
def test_the_upload_estimate_is_the_sum_of_each_curves_bound(spacing):
    rng = np.random.default_rng(5)
    lengths = _lengths(rng, 300)
    control = _segments(lengths)
    yarns = [load_preset("cotton1"), load_preset("silk1").replace(hair_density=7.3)]
    # runs of one curve alternating yarns, then longer runs
    edges = np.concatenate([np.arange(0, 200), np.arange(200, len(lengths), 37), [len(lengths)]])
    runs = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]
    params = [yarns[r % 2] for r in range(len(runs))]
    clipped = np.clip(length_lower_bounds(control, "PL"), np.finfo(float).tiny, MAX_SAMPLE_LENGTH)
    assert (clipped == MAX_SAMPLE_LENGTH).sum() >= 2 and (clipped == np.finfo(float).tiny).sum() == 1
    expected = sum(vertex_bound(p, Sample(length=float(clipped[c]), spacing=spacing), hair_vertices=2)
                   for (a, b), p in zip(runs, params) for c in range(a, b))
    assert upload_estimate(control, "PL", runs, spacing, params) == expected
    # a yarn's runs given as equal but distinct objects count the same
    copies = [p.model_copy() for p in params]
    assert upload_estimate(control, "PL", runs, spacing, copies) == expected


def test_vertex_bounds_are_each_samples_bound():
    rng = np.random.default_rng(8)
    lengths = np.clip(_lengths(rng, 200), 1e-3, MAX_SAMPLE_LENGTH)
    for p in (load_preset("cotton1"), load_preset("silk1")):
        for hair_vertices in (2, 101):
            got = vertex_bounds(p, lengths, SPACING, hair_vertices)
            assert got.dtype == np.int64
            assert got.tolist() == [vertex_bound(p, Sample(length=float(x), spacing=SPACING), hair_vertices)
                                    for x in lengths]


def test_the_textile_bound_is_the_sum_of_each_curves_bound():
    rng = np.random.default_rng(3)
    lengths = 0.5 + 20.0 * rng.random(60)
    bends = [np.column_stack([np.linspace(0, x, 5), 0.1 * np.sin(np.arange(5)), np.zeros(5)])
             for x in lengths]
    params = [load_preset("cotton1"), load_preset("silk1")]
    textiles = [make_textile(Curves.from_list(bends[a:a + 7]), params[a % 2], spacing=SPACING)
                for a in range(0, len(bends), 7)]
    expected = sum(vertex_bound(t.params, t.sample(c), hair_vertices=2)
                   for t in textiles for c in range(len(t)))
    assert textile_bound(textiles) == expected


def test_the_textile_bound_names_the_first_curve_whose_sample_is_refused():
    # curve 0 is neither the shortest nor the longest; a spacing over 10 cm is no sample's
    pieces = [np.array([[0.0, 0.0, 0.0], [x, 0.0, 0.0]]) for x in (300.0, 100.0, 900.0)]
    textile = make_textile(Curves.from_list(pieces), load_preset("cotton1"), spacing=12.0)
    with pytest.raises(ParameterError, match="curve 0: sample spacing"):
        textile_bound([textile])
