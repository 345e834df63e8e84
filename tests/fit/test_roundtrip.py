"""fit(generate(p)) ~ p for random parameter sets across Table 2's ranges, clean and degraded.

Yarns of 1 cm from core.generate.generate (fixed seeds), some after
core.fit.degrade.degrade (fixed seeds); tolerances in tests/fit/acceptance.py.
Criteria the fit misses today are listed in KNOWN_GAPS (see test_reference.py
for how the list is enforced).
"""

from __future__ import annotations

import pytest

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.fit.degrade import degrade
from core.generate import generate
from core.model import Sample
from tests.fit.acceptance import assert_accepted
from tests.fit.random_yarns import random_params

CASES = [("clean", 11, 2), ("clean", 1, 3), ("clean", 4, 4), ("degraded", 6, 3), ("degraded", 12, 2)]
# further random sets (K drawn from 2-4 where None), so that the criteria hold beyond a few seeds
CASES += [("clean", seed, None) for seed in (2, 3, 5, 7, 8, 9, 10, 13, 14, 16, 17, 19)]
CASES += [("clean", 6, 3), ("clean", 12, 2)] + [("degraded", seed, None) for seed in (14, 15, 16, 17)]

KNOWN_GAPS = {
    # seed 1 (3 plies, 153 fibers) carries many loops on slow migration: a loop spans a whole
    # migration period, most of a 1 cm fiber; the loop model's R_i keep a tail past the ply edge
    ("clean", 1, "radial_distribution"),  # 0.094
    # seed 13 (4 plies, s = 1.70): Eq. 7 is lowest on the grid's floor of s (0.71), where one
    # migration cycle spans a fiber and loops pass for migration; the loop-model scan around it
    # lands at 0.85
    ("clean", 13, "migration_frequency"),
    # seed 16 (3 plies of 36 fibers, R_ply / 2 < e_X): the ply search from fibers alone misses
    # the ply pitch by 7 %, the fiber pitch follows it, and the loops are counted twice
    ("clean", 16, "ply_pitch"),
    ("clean", 16, "fiber_pitch"),
    ("clean", 16, "radial_distribution"),  # 0.124
    ("clean", 16, "loop_density"),  # +92 %
    # seed 17 (4 plies of 39 fibers): loops counted on humps the loop model lifts that carry none
    ("clean", 17, "loop_density"),  # +91 %
    # seed 19 (3 plies, R_min 0.93): s is fitted at the grid's floor (0.82 vs 1.28) and R_min 0.86
    ("clean", 19, "migration_min"),
    ("degraded", 14, "migration_min"),  # 0.97 vs 0.89
    ("degraded", 14, "radial_distribution"),  # 0.110
    ("degraded", 17, "loop_density"),  # +50 %
}


@pytest.mark.parametrize(("mode", "seed", "plies"), CASES)
def test_roundtrip(mode: str, seed: int, plies: int) -> None:
    truth = random_params(seed, plies)
    fibers = generate(truth, Sample(length=1.0), seed=seed)
    if mode == "degraded":
        fibers = degrade(fibers, seed=seed)
    fit = fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False)).params
    assert_accepted(fit, truth, {c for (m, k, c) in KNOWN_GAPS if (m, k) == (mode, seed)})
