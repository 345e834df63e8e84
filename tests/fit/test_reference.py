"""Fitting the nine yarns made by the authors' generator gives back their presets.

Each reference file (tests/data/<preset>_seed1.txt.gz) is fitted once per
module (fixed data, deterministic fit) from its fibers alone, with
tracked-looking ply centres (core.fit.degrade.tracked_ply_centers, fixed
seed) and after CT-like degradation (core.fit.degrade.degrade, fixed seed).
Tolerances: see tests/fit/acceptance.py. Criteria the fit does not meet yet
are listed in KNOWN_GAPS: every other criterion must pass, and a listed one
that starts passing fails the test until it is removed from the list. One
test per (mode, preset) so that every yarn is fitted once.
"""

from __future__ import annotations

from functools import cache

import pytest

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.fit.degrade import degrade, tracked_ply_centers
from core.formats.fiber_txt import read_fiber_txt
from core.presets import PRESET_NAMES, load_preset, load_preset_file
from tests.conftest import reference_path
from tests.fit.acceptance import Yardstick, assert_accepted

# (mode, preset, criterion) the fit misses today, with the measured value in the comment and its
# cause. cotton2's file (108 fibers) had missed KS at 0.103 / 0.103 / 0.099 under the flat 0.08:
# its exact radii, read off its fibers (tests/fit/sampling_floor.py), land at 0.104 themselves,
# and the fits are within that floor + 0.02.
KNOWN_GAPS: set[tuple[str, str, str]] = set()


@cache
def _fit(mode: str, preset: str):
    fibers = read_fiber_txt(reference_path(preset))
    truth = load_preset(preset)
    length = load_preset_file(preset).sample.length
    centres = None
    if mode == "tracked":
        centres = tracked_ply_centers(truth, (-0.5 * length, 0.5 * length), seed=3)
    if mode == "degraded":
        fibers = degrade(fibers, seed=5)
    return fit_yarn(MeasuredSample(fibers, centres), FitOptions(validate_fit=False)).params


CASES = [(mode, p) for mode in ("fibers", "tracked", "degraded") for p in PRESET_NAMES]


@cache
def yardstick(preset: str) -> Yardstick:
    """The preset, the file's length, and the file's own loops and KS floor."""
    return Yardstick.authors(load_preset(preset), load_preset_file(preset).sample.length,
                             read_fiber_txt(reference_path(preset)))


@pytest.mark.parametrize(("mode", "preset"), CASES)
def test_reference_fit(mode: str, preset: str) -> None:
    assert_accepted(_fit(mode, preset), yardstick(preset),
                    {c for (m, k, c) in KNOWN_GAPS if (m, k) == (mode, preset)})
