"""A job's plan (worker.textile_tasks.plan_job, no service): its curves alternating two yarns, a run
a curve, planned in several processes, is the plan made in one, unit for unit."""

from __future__ import annotations

import numpy as np
import pytest

from core.curves import Curves
from core.presets import load_preset
from core.textile.yarns import RunMap
from store.textile_jobs import JobRuns
from worker.textile_tasks import plan_job, run_textiles


@pytest.mark.parametrize("jobs", [2, 3])
def test_a_job_of_one_curve_runs_planned_in_several_processes_is_the_same_plan(jobs):
    pieces = [np.c_[np.linspace(0, 0.8, 6), 0.02 * np.sin(np.arange(6) + c), np.full(6, 0.3 * c)]
              for c in range(11)]
    per_curve = ["cotton1", "silk1"] * 5 + ["silk1"]
    runs = JobRuns(RunMap.of(per_curve), {y: load_preset(y).model_dump() for y in ("cotton1", "silk1")},
                   {"cotton1": 1.0, "silk1": 0.5}, 4)
    options = {"spacing": 0.05, "perturb": False, **runs.options()}
    textiles = run_textiles(Curves.from_list(pieces), options)
    assert len(textiles) == 10
    one = plan_job(textiles, 20_000, 10**9, 1, run_yarns=runs.map.run_yarns)
    many = plan_job(textiles, 20_000, 10**9, jobs, run_yarns=runs.map.run_yarns)
    assert len(one.units) > 2 and one.units == many.units
    for name, arr in one.arrays.items():
        assert np.array_equal(arr, many.arrays[name]), name
    assert np.array_equal(np.unique(one.curve), np.arange(11))
