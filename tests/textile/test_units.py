"""Work units: independent pieces whose outputs, concatenated, are the single-process output."""

import json

import numpy as np
import pytest

from core.errors import ParameterError
from core.textile import plan_textile
from core.textile.populate import make_textile
from core.textile.units import Unit, plan_units, split_plan, unit_chunks

SETTINGS = {"spacing": 0.25, "seed": 11, "scale": 1.3}


@pytest.fixture(scope="module")
def setup(cotton1, glove_few):
    params = cotton1.replace(hair_density=3.0)
    plan = plan_textile(glove_few, params, **SETTINGS)
    return params, glove_few, plan, plan.points(0, plan.n_points)


def _run(units, params, curves, max_points=1000):
    textile = make_textile(curves, params, **SETTINGS)   # what a worker builds from the job
    return np.concatenate([b for u in units for b in unit_chunks(textile, u, max_points)])


@pytest.mark.parametrize("target", [10**9, 60_000, 15_000, 100])
def test_units_concatenate_to_the_one_shot_output(setup, target):
    params, curves, plan, whole = setup
    units = split_plan(plan, target)
    # what a queue carries: JSON text
    units = [Unit.from_json(json.loads(json.dumps(u.to_json()))) for u in units]
    got = _run(units, params, curves)
    assert np.array_equal(got, whole)
    assert [u.start for u in units[1:]] == [u.stop for u in units[:-1]]
    assert units[0].start == 0 and units[-1].stop == plan.n_points
    assert all(u.count == len(units) and u.index == i for i, u in enumerate(units))


def test_unit_sizes_follow_the_target(setup):
    _, _, plan, _ = setup
    yarn = np.diff(plan.yarn_offsets)
    # whole yarns grouped: one unit per yarn when the target sits between one and two yarns
    units = split_plan(plan, int(yarn.max()))
    assert len(units) == len(yarn) and all(u.curve_stop - u.curve_start == 1 for u in units)
    # yarns cut at fiber starts: each piece within the target plus one fiber
    target = 15_000
    units = split_plan(plan, target)
    assert max(u.n_points for u in units) <= target + plan.counts.max()
    fiber_starts = set(np.concatenate([[0], np.cumsum(plan.counts)]).tolist())
    assert all(u.start in fiber_starts for u in units)
    # a target below one fiber's length cuts fibers along z
    units = split_plan(plan, 100)
    assert max(u.n_points for u in units) <= 100 + plan.counts.max()
    assert any(u.start not in fiber_starts for u in units)


def test_plan_units_matches_split_plan(setup):
    params, curves, plan, _ = setup
    assert plan_units(curves, params, target_vertices=60_000, **SETTINGS) == split_plan(plan, 60_000)


def test_a_unit_of_another_textile_is_refused(setup):
    params, curves, plan, _ = setup
    unit = split_plan(plan, 60_000)[1]
    other = make_textile(curves, params, **{**SETTINGS, "seed": 12})
    with pytest.raises(ParameterError, match="planned for other curves or settings"):
        next(unit_chunks(other, unit))


@pytest.mark.parametrize("data, message", [
    ({"version": 99}, "not a version-1"),
    ({"version": 1, "index": 0}, "lacks"),
    ({"version": 1, "index": 0, "count": 1, "curve_start": 0, "curve_stop": 1, "first": 0, "last": 5,
      "start": 0, "stop": "5", "key": "k"}, "must be integers"),
    ({"version": 1, "index": 2, "count": 1, "curve_start": 0, "curve_stop": 1, "first": 0, "last": 5,
      "start": 0, "stop": 5, "key": "k"}, "inconsistent"),
])
def test_malformed_unit_descriptions_are_refused(data, message):
    with pytest.raises(ParameterError, match=message):
        Unit.from_json(data)


def test_the_fingerprint_is_stable_and_names_the_settings(setup):
    params, curves, plan, _ = setup
    same = make_textile(curves, params, **SETTINGS)
    assert same.key == plan.textile.key and len(same.key) == 32
    for change in ({"seed": 12}, {"spacing": 0.26}, {"scale": 1.0}, {"perturb": True}):
        assert make_textile(curves, params, **{**SETTINGS, **change}).key != same.key
    assert make_textile(curves, params.replace(fiber_pitch=0.5), **SETTINGS).key != same.key


def test_the_fingerprint_is_the_one_units_were_planned_with(setup):
    # units already queued carry their textile's key: a textile made again must keep it
    params, curves, plan, _ = setup
    assert plan.textile.key == "8aa47c5f9a15e95d55aed3b42238f488"
