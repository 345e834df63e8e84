"""Population: a straight yarn bent onto each centre curve."""

import math
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.curves import HAIR, REGULAR, Curves
from core.errors import FormatError, ParameterError
from core.generate import generate
from core.generate.flyaways import flyaway_count
from core.model import Sample
from core.presets import load_preset
from core.textile import load_centre_curves, plan_textile, populate_stream, yarn_seed
from core.textile.curves import centre_curves
from core.textile.populate import curve_keys, make_textile, plan_made_textiles, populate

from .conftest import DATA


def _line(length, m=7):
    return Curves.from_list([np.c_[np.zeros(m), np.zeros(m), np.linspace(-length / 2, length / 2, m)]])


def _straight(params, curves, length, spacing, seed, c=0):
    """The straight yarn a textile bends onto curve ``c``: seeded by the curve's points, hairs
    sampled at the spacing."""
    key = int(curve_keys(centre_curves(curves))[c])
    return generate(params, Sample(length=length, spacing=spacing), yarn_seed(seed, key),
                    hair_spacing=spacing)


def _circle(radius=1.0, m=400):
    t = np.linspace(0, 2 * np.pi, m, endpoint=False)
    return Curves.from_list([np.c_[radius * np.cos(t), radius * np.sin(t), 0 * t]], closed=[True])


def test_on_a_straight_line_the_population_is_the_generated_yarn(cotton1):
    # a line along z from -L/2: frame (x, y, z), so every vertex is the straight yarn's, to rounding
    out = populate(_line(1.5), cotton1, spacing=0.01, seed=3)
    ref = _straight(cotton1, _line(1.5), 1.5, 0.01, 3)
    assert np.array_equal(out.counts, ref.counts)
    assert np.array_equal(out.ply, ref.ply) and np.array_equal(out.kind, ref.kind)
    assert np.abs(out.points - ref.points).max() < 1e-12


def test_on_a_rotated_line_the_yarn_is_rigidly_moved(cotton1):
    # any straight line: the yarn up to a rigid motion (pairwise distances kept to rounding)
    d = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    pts = np.array([5.0, -1, 2]) + np.linspace(0, 1.5, 4)[:, None] * d
    out = populate(Curves.from_list([pts]), cotton1, spacing=0.02, seed=3)
    ref = _straight(cotton1, Curves.from_list([pts]), 1.5, 0.02, 3)
    idx = np.random.default_rng(0).integers(0, ref.n_points, (2000, 2))
    dist = lambda p: np.linalg.norm(p[idx[:, 0]] - p[idx[:, 1]], axis=1)  # noqa: E731
    assert np.abs(dist(out.points) - dist(ref.points)).max() < 1e-12
    # the yarn's axis is the line: mean of the regular fibers' points along it
    s = (out.points - pts[0]) @ d
    assert s.min() > -0.02 and s.max() < 1.5


@pytest.mark.parametrize("scale", [1.0, 1.5])
def test_on_a_circle_each_vertex_keeps_its_distance_from_the_axis(cotton1, scale):
    # each bent vertex lies at its straight radius (scaled) from the circle; the error is the
    # chord sagitta of the frame table (h^2 / 8R = 1.3e-5 for h = 0.01, R = 1) plus the O(h^2 r)
    # of the interpolated frame, so 1e-4 is a safe bound
    radius = 1.0
    out = populate(_circle(radius), cotton1, spacing=0.01, seed=4, scale=scale)
    length = 2 * 400 * radius * math.sin(math.pi / 400)
    ref = _straight(cotton1, _circle(radius), length, 0.01, 4)
    p = out.points
    dist = np.hypot(np.hypot(p[:, 0], p[:, 1]) - radius, p[:, 2])
    r_straight = np.hypot(ref.points[:, 0], ref.points[:, 1])
    assert np.abs(dist - scale * r_straight).max() < 1e-4
    # so the fibers stay within the yarn's bounding radius, flyaways included
    assert dist.max() <= scale * r_straight.max() + 1e-4


def test_closed_curve_fibers_start_and_end_at_the_seam(cotton1):
    out = populate(_circle(1.0), cotton1.replace(hair_density=0.0, loop_density=0.0), spacing=0.01, seed=1)
    ang = np.arctan2(out.points[:, 1], out.points[:, 0]) % (2 * np.pi)
    first, last = out.offsets[:-1], out.offsets[1:] - 1
    # the seam is at angle 0: first vertices within half a spacing before it, last within a spacing
    assert np.all((ang[first] > 2 * np.pi - 0.006) | (ang[first] < 1e-9))
    assert np.all(ang[last] > 2 * np.pi - 0.011) and np.all(ang[last] < 2 * np.pi)
    # consecutive vertices stay about a spacing apart across the seam (no jump)
    steps = np.linalg.norm(np.diff(out[0], axis=0), axis=1)
    assert steps.max() < 0.02


def test_glove_loops_populate_with_counts_from_their_lengths(cotton1, glove_few):
    spacing = 0.2
    plan = plan_textile(glove_few, cotton1, spacing=spacing, seed=2)
    k, m = cotton1.plies, cotton1.fibers_per_ply
    for c, length in enumerate(plan.centre.lengths):
        mine = plan.yarn == c
        regular = plan.counts[mine & (plan.kind == REGULAR)]
        hairs = plan.counts[mine & (plan.kind == HAIR)]
        assert len(regular) == k * m and np.all(regular == math.ceil(length / spacing))
        assert len(hairs) == k * flyaway_count(cotton1.hair_density, length)
        assert np.all((hairs >= 2) & (hairs <= math.ceil(length / spacing) + 2))
    assert plan.n_points == plan.counts.sum() == plan.yarn_offsets[-1]
    # every vertex of a yarn lies no farther from the curve it is bent onto (the centre curve,
    # its kinks eased) than from the straight yarn's axis: the distance to the nearest point of
    # that polyline cut 0.005 apart overestimates the distance to it by at most half that
    c = 0
    pts = plan.points(plan.yarn_offsets[c], plan.yarn_offsets[c + 1])
    straight = plan.textile.yarn_plan(c).collect().points
    table = plan.textile.yarn(c)[1].points
    cuts = math.ceil(plan.textile.frame_spacing / 0.005)
    f = np.arange(cuts)[:, None, None] / cuts
    fine = (table[:-1] + f * (table[1:] - table[:-1])).transpose(1, 0, 2).reshape(-1, 3)
    d, _ = cKDTree(fine).query(pts)
    assert np.all(d <= np.hypot(straight[:, 0], straight[:, 1]) + 0.003)


def test_knittube_populates_every_loop(cotton1):
    params = cotton1.replace(hair_density=1.0)
    curves = load_centre_curves(DATA / "knittubeinit.bcc", 0.5)
    stream = populate_stream(curves, params, spacing=0.5, seed=1, max_points=1 << 19)
    n, total = 0, 0
    for block in stream.chunks():
        assert np.isfinite(block).all()
        n += len(block)
    lengths = plan_textile(curves, params, spacing=0.5, seed=1).centre.lengths
    total = sum(params.plies * params.fibers_per_ply * math.ceil(L / 0.5) for L in lengths)
    assert n == stream.n_points and stream.n_points > total  # regular fibers plus hairs
    assert len(stream) == 39 * params.plies * (params.fibers_per_ply + 0) + sum(
        params.plies * flyaway_count(1.0, L) for L in lengths)


def test_output_does_not_depend_on_the_chunk_size(cotton1, glove_few):
    params = cotton1.replace(hair_density=2.0)
    plan = plan_textile(glove_few, params, spacing=0.5, seed=7)
    whole = plan.collect().points
    assert np.array_equal(plan.stream(12345).collect().points, whole)
    assert np.array_equal(populate(glove_few, params, spacing=0.5, seed=7).points, whole)


def test_each_curve_has_its_own_seed(cotton1):
    two = Curves.concat([_line(1.0), Curves(_line(1.0).points + [1.0, 0, 0], _line(1.0).offsets)])
    out = populate(two, cotton1.replace(hair_density=0.0), spacing=0.05, seed=1)
    half = out.n_points // 2
    assert not np.allclose(out.points[:half], out.points[half:] - [1.0, 0, 0])
    assert yarn_seed(1, 0) != yarn_seed(1, 1) != yarn_seed(2, 1)


def test_bad_requests_are_refused(cotton1):
    line = _line(1.0)
    with pytest.raises(ParameterError, match="scale of curve 0 must be positive"):
        populate(line, cotton1, scale=0.0)
    with pytest.raises(ParameterError, match="one number per curve"):
        populate(line, cotton1, scale=[1.0, 2.0])
    with pytest.raises(ParameterError, match="spacing must be positive"):
        populate(line, cotton1, spacing=-1.0)
    with pytest.raises(ParameterError, match="seed"):
        populate(line, cotton1, seed=-1)
    with pytest.raises(ParameterError, match="more than the limit"):
        populate(line, cotton1, max_vertices=1000)
    with pytest.raises(FormatError, match="zero length"):
        populate(Curves.from_list([np.zeros((3, 3))]), cotton1)
    with pytest.raises(FormatError, match="turns back"):
        populate(Curves.from_list([[[0, 0, 0], [1, 0, 0], [0, 0, 0]]]), cotton1, spacing=0.5)
    with pytest.raises(ParameterError, match="max_points"):
        populate_stream(line, cotton1, max_points=0)


def test_per_curve_scale_scales_only_the_cross_section(cotton1):
    # two lines along z, far apart, each with its own scale: the second yarn's offsets from its
    # axis are its straight yarn's times 2, its z (arc length) unchanged
    a, b = _line(1.0), _line(1.0)
    b = Curves(b.points + [10.0, 0, 0], b.offsets)
    out = populate(Curves.concat([a, b]), cotton1, spacing=0.02, seed=1, scale=[1.0, 2.0])
    ref = _straight(cotton1, Curves.concat([a, b]), 1.0, 0.02, 1, c=1)
    second = out.points[out.n_points - ref.n_points:] - [10.0, 0, 0]
    assert np.abs(second[:, :2] - 2 * ref.points[:, :2]).max() < 1e-12
    assert np.abs(second[:, 2] - ref.points[:, 2]).max() < 1e-12


@pytest.mark.parametrize("jobs", [2, 3, 8])
def test_planning_in_forked_processes_gives_the_same_plan(cotton1, glove_few, jobs):
    one = plan_textile(glove_few, cotton1, spacing=0.05, seed=2, scale=0.5)
    many = plan_textile(glove_few, cotton1, spacing=0.05, seed=2, scale=0.5, jobs=jobs)
    for name in ("counts", "ply", "kind", "fiber_kind", "yarn", "yarn_offsets", "fiber_offsets"):
        assert np.array_equal(getattr(one, name), getattr(many, name)), name
    assert len(np.unique(one.yarn)) == 3


def _runs(n_curves=9):
    """Short wavy curves split into runs of 1, 1, 1, 2 and 4 curves, the runs alternating two yarns
    (what a textile whose curves alternate yarns is planned as)."""
    pieces = [np.c_[np.linspace(0, 0.8 + 0.1 * c, 6), 0.02 * np.sin(np.arange(6) + c), np.full(6, 0.3 * c)]
              for c in range(n_curves)]
    edges = [0, 1, 2, 3, 5, n_curves]
    return [(Curves.from_list(pieces[a:b]), r % 2) for r, (a, b) in enumerate(zip(edges[:-1], edges[1:]))]


@pytest.mark.parametrize("jobs", [1, 2, 3])
def test_runs_planned_together_are_each_runs_own_plan(cotton1, jobs):
    yarns = [cotton1, load_preset("silk1")]
    settings = {"spacing": 0.05, "seed": 4, "scale": 0.7}
    runs = _runs()
    plans = plan_made_textiles([make_textile(c, yarns[y], **settings) for c, y in runs], jobs=jobs)
    assert len(plans) == len(runs)
    for (curves, y), plan in zip(runs, plans):
        alone = plan_textile(curves, yarns[y], **settings)
        assert plan.textile.key == alone.textile.key
        for name in ("counts", "ply", "kind", "fiber_kind", "yarn", "yarn_offsets", "fiber_offsets"):
            assert np.array_equal(getattr(plan, name), getattr(alone, name)), name


def test_runs_planned_together_are_refused_each_over_the_limit(cotton1):
    textiles = [make_textile(c, cotton1, spacing=0.05) for c, _ in _runs()]
    each = [plan_textile(t.centre, cotton1, spacing=0.05).n_points for t in textiles]
    assert len(plan_made_textiles(textiles, max_vertices=max(each))) == len(textiles)
    with pytest.raises(ParameterError, match="populating 4 curves"):
        plan_made_textiles(textiles, max_vertices=max(each) - 1)


class _Stopped(Exception):
    """What the test's stop callback raises."""


def _children() -> set[str]:
    """This process's child processes (zombies too: a child not reaped is still listed)."""
    return set(Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").read_text().split())


@pytest.mark.parametrize("jobs,stop_at", [(1, 3), (2, 2)])
def test_a_stop_callback_ends_the_planning_inside_a_textile(cotton1, jobs, stop_at, monkeypatch):
    # called before each curve and each ply's loops and hairs with one process (the third call
    # raises, in the first curve's loops: a kilometre of yarn takes seconds a ply), or before
    # several processes start and every STOP_POLL_S while they plan (the second call, a
    # millisecond in); what it raises ends the planning, and no planning process is left, not
    # even unreaped
    import core.textile.populate as populate_module

    monkeypatch.setattr(populate_module, "STOP_POLL_S", 0.001)
    curves = Curves.concat([Curves(_line(40.0).points + [0.5 * c, 0, 0], _line(40.0).offsets)
                            for c in range(12)])
    calls, before = [], _children()

    def stop():
        calls.append(1)
        if len(calls) == stop_at:
            raise _Stopped

    with pytest.raises(_Stopped):
        plan_textile(curves, cotton1, spacing=0.01, jobs=jobs, stop=stop)
    assert len(calls) == stop_at and _children() == before
    whole = plan_textile(curves, cotton1, spacing=0.01, jobs=jobs, stop=lambda: None)
    assert np.array_equal(whole.counts, plan_textile(curves, cotton1, spacing=0.01).counts)
