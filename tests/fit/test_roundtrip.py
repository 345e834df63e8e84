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

KNOWN_GAPS = {
    # seed 1 (3 plies, 153 fibers) carries many loops on slow migration: a loop spans a whole
    # migration period, most of a 1 cm fiber; the loop model's R_i keep a tail past the ply edge
    ("clean", 1, "radial_distribution"),  # 0.094
}


@pytest.mark.parametrize(("mode", "seed", "plies"), CASES)
def test_roundtrip(mode: str, seed: int, plies: int) -> None:
    truth = random_params(seed, plies)
    fibers = generate(truth, Sample(length=1.0), seed=seed)
    if mode == "degraded":
        fibers = degrade(fibers, seed=seed)
    fit = fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False)).params
    assert_accepted(fit, truth, {c for (m, k, c) in KNOWN_GAPS if (m, k) == (mode, seed)})
