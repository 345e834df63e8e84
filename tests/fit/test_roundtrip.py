"""fit(generate(p)) ~ p for random parameter sets across Table 2's ranges, clean and degraded.

Yarns of 1 cm from core.generate.generate (fixed seeds), some after
core.fit.degrade.degrade (fixed seeds); tolerances in tests/fit/acceptance.py.
Every criterion holds on every random set; the yarns without migration list
the one they miss (see test_reference.py for how such a list is enforced).
"""

from __future__ import annotations

import pytest

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.fit.degrade import degrade
from core.generate import generate
from core.model import Sample, YarnParams
from tests.fit.acceptance import Yardstick, assert_accepted
from tests.fit.random_yarns import random_params

CASES = [("clean", 11, 2), ("clean", 1, 3), ("clean", 4, 4), ("degraded", 6, 3), ("degraded", 12, 2)]
# further random sets (K drawn from 2-4 where None), so that the criteria hold beyond a few seeds
CASES += [("clean", seed, None) for seed in (2, 3, 5, 7, 8, 9, 10, 13, 14, 16, 17, 19)]
CASES += [("clean", 6, 3), ("clean", 12, 2)] + [("degraded", seed, None) for seed in (14, 15, 16, 17)]

def roundtrip_fit(mode: str, seed: int, plies: int | None) -> tuple[YarnParams, Yardstick]:
    """(fit, yardstick) of one round trip of CASES."""
    truth = random_params(seed, plies)
    fibers = generate(truth, Sample(length=1.0), seed=seed)
    if mode == "degraded":
        fibers = degrade(fibers, seed=seed)
    return (fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False)).params,
            Yardstick.generated(truth, 1.0, seed))


@pytest.mark.parametrize(("mode", "seed", "plies"), CASES)
def test_roundtrip(mode: str, seed: int, plies: int) -> None:
    assert_accepted(*roundtrip_fit(mode, seed, plies), set())


# yarns without migration (R_min = R_max = 1): Eqs. 7-8 must find R_min 1 (within 0.07), and no
# loops, as the generator draws none on them (no interior maximum to lift). Seed 11 (2 plies, 208
# fibers) has radii exact to ~1 %: a fixed 3 % radius error in the density stage put it at KS 0.095;
# with the error read from the radii it lands at 0.019
NO_MIGRATION_GAPS = {2: set(), 11: set(), 7: set()}


def no_migration_fit(seed: int) -> tuple[YarnParams, Yardstick]:
    """(fit, yardstick) of the random set ``seed`` with R_min = R_max = 1."""
    truth = random_params(seed, 2 if seed == 11 else None).model_copy(
        update={"migration_min": 1.0, "migration_max": 1.0})
    fibers = generate(truth, Sample(length=1.0), seed=3)
    return (fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False)).params,
            Yardstick.generated(truth, 1.0, 3))


@pytest.mark.parametrize("seed", sorted(NO_MIGRATION_GAPS))
def test_roundtrip_without_migration(seed: int) -> None:
    assert_accepted(*no_migration_fit(seed), NO_MIGRATION_GAPS[seed])
