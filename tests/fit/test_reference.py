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
from tests.fit.acceptance import assert_accepted

# (mode, preset, criterion) the fit misses today, with the measured value in the comment.
# cotton2 holds 108 fibers: fitted on yarns our generator makes from its preset, the base radii
# come out exact up to one scale (every fiber within 0.5 % of it), so this is the distance of the
# file's own radii: taken exactly from its fibers (Eq. 3 inverted with the true parameters), their
# empirical distribution lies 0.139 from the true one (108 draws land that far 2.8 % of the time),
# and the density stage on them lands at 0.102 (0.077-0.081 if told the radii are exact or the scale).
# On exact radii of that many fibers the density stage itself lands past 0.08 on 13 % of samples
# (bench/density_floor.py). silk1 (99 fibers, 21 % of such samples past 0.08) passes at 0.077.
KNOWN_GAPS = {
    ("fibers", "cotton2", "radial_distribution"),  # 0.103
    ("tracked", "cotton2", "radial_distribution"),  # 0.103
    ("degraded", "cotton2", "radial_distribution"),  # 0.099
}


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


@pytest.mark.parametrize(("mode", "preset"), CASES)
def test_reference_fit(mode: str, preset: str) -> None:
    truth = load_preset(preset)
    fit = _fit(mode, preset)
    assert_accepted(fit, truth, {c for (m, k, c) in KNOWN_GAPS if (m, k) == (mode, preset)},
                    length=load_preset_file(preset).sample.length)
