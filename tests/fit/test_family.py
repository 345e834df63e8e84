"""Fits across the robustness family: random yarns under random CT damage (tests.fit.random_yarns).

Each case is one seed of :func:`tests.fit.random_yarns.family_yarn` (Table 2's
ranges, K 2-5, 0.5-3 cm, overlapping plies, few fibers, heavy loops) damaged
by its own :func:`core.fit.degrade.damage_family` setting, fitted from its
fibers alone or with tracked (noisy, biased, tilted) ply centres, and checked
against every criterion of tests/fit/acceptance.py. The seeds are a sample of
the family chosen to cover its traits within the test budget (short samples);
``bench/fit_family.py`` fits many more and prints the spread
(docs/fit-robustness.md). Misses are listed in KNOWN_GAPS with their cause;
a listed miss that starts passing fails the test.
"""

from __future__ import annotations

import pytest

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.generate import generate
from core.model import Sample, YarnParams
from tests.fit.acceptance import Yardstick, assert_accepted
from tests.fit.random_yarns import FamilyYarn, family_yarn


def family_fit(seed: int, mode: str) -> tuple[YarnParams, Yardstick, FamilyYarn]:
    """(fit, yardstick, yarn) of family yarn ``seed`` fitted from fibers alone or ``tracked``."""
    y = family_yarn(seed)
    sample = Sample(length=y.length)
    fibers = y.damage.fibers(generate(y.truth, sample, seed=seed), seed)
    centres = y.damage.centres(y.truth, sample.z_range, seed) if mode == "tracked" else None
    fit = fit_yarn(MeasuredSample(fibers, centres), FitOptions(validate_fit=False)).params
    return fit, Yardstick.generated(y.truth, y.length, seed), y


# (seed, mode): K, fibers per ply, length, traits, damage (mean piece length, shape)
CASES = [
    (0, "fibers"),    # K 2, 43, 1 cm, overlap (e_X 1.37 x R_ply / 2) and few; pieces 0.11 cm, exp
    (0, "tracked"),
    (4, "fibers"),    # K 5, 36, 0.5 cm, few; pieces 0.94 cm, log-normal
    (15, "tracked"),  # K 2, 41, 1 cm, overlap (1.37) and few; 0.18 cm, log-normal
    (16, "tracked"),  # K 2, 44, 1 cm, few; 0.77 cm, log-normal
    (19, "fibers"),   # K 3, 66, 0.5 cm; 0.17 cm, log-normal
    (23, "fibers"),   # K 3, 49, 0.5 cm, overlap (1.24) and loops on 64 % of the fibers; 0.29 cm
    (23, "tracked"),
    (1, "fibers"),    # K 5, 51, 0.5 cm; 0.23 cm, log-normal
    (7, "fibers"),    # K 5, 124, 0.5 cm, loops on 68 % of the fibers; 0.15 cm, exponential
]

# (seed, mode, criterion) the fit misses on CASES, with the measured value and its cause
# none: the hair tips of seeds 1 and 7 fibers (-16 %, -17 %: inward hairs cross the neighbouring plies
# of these five-ply yarns and read short) came within tolerance once the tip was taken from the hairs
# that point outwards (-10 %, -13 %; core.fit.flyaways.flyaway_params)
KNOWN_GAPS: set[tuple[int, str, str]] = set()


@pytest.mark.parametrize(("seed", "mode"), CASES)
def test_family_fit(seed: int, mode: str) -> None:
    fit, ref, _ = family_fit(seed, mode)
    assert_accepted(fit, ref, {c for (s, m, c) in KNOWN_GAPS if (s, m) == (seed, mode)})
