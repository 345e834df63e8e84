"""A fit says where the scan is too short for what it reads off it (core.fit.report.sampling_warnings).

Two shortfalls are warned about in the report: a sample spanning under half a ply turn (K and the ply
helix rest on too little of it) and pieces too short to show a loop's hump (the loops on regular
fibers are counted where a piece's fit lifts one; docs/fit-robustness.md, "Short traces"). A yarn
sampled long enough and broken as the default damage breaks it draws neither.
"""

from __future__ import annotations

import numpy as np

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.fit.degrade import Damage, short_scan_damage
from core.fit.report import MIN_HUMP_SHARE, MIN_PLY_TURN, sampling_warnings
from core.generate import generate
from core.model import Sample
from tests.fit.random_yarns import random_params


def _warnings(fibers) -> tuple[list[str], float]:
    report = fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False)).report
    return report.get("warnings", []), report["flyaways"]["hump_share"]


def test_each_shortfall_warns_on_its_own_side_of_its_threshold() -> None:
    assert sampling_warnings(np.array([0.2]), -0.5, 1.0, 0.4) == [
        "the sample spans 0.40 of a ply turn (the fitted ply pitch is 0.5 cm): K, the ply pitch and the "
        "ply radius rest on less than half a turn and may be wrong"]
    assert sampling_warnings(np.array([0.3]), 0.5, 1.0, 0.4) == []
    assert MIN_PLY_TURN == 0.5
    loops = sampling_warnings(np.array([1.0]), 0.5, 0.8 * MIN_HUMP_SHARE, 0.4)
    assert len(loops) == 1 and loops[0].startswith("only 20 % of the regular fibers' length lies in pieces "
                                                   "spanning 0.2 cm")
    assert sampling_warnings(np.array([1.0]), 0.5, 1.2 * MIN_HUMP_SHARE, 0.4) == []


def test_traces_of_a_micro_ct_view_warn_that_loops_go_unseen() -> None:
    """A field of view of 0.46 cm traced in pieces of 0.07 cm (core.fit.degrade.short_scan_damage,
    seed 12; its loops fit to 0.34 of the truth): 12 % of the regular length lies in pieces
    spanning half a migration period, under the 25 % that warns. Control: the same view under the
    default damage (pieces of 0.3 cm; loops 0.90 of the truth) holds 89 %, and warns of nothing."""
    length, damage = short_scan_damage(12)
    truth = random_params(12, plies=2)
    clean = generate(truth, Sample(length=length), seed=12)
    short, share = _warnings(damage.fibers(clean, 12))
    assert share < MIN_HUMP_SHARE
    assert any("half a migration period" in w for w in short)
    default, share = _warnings(Damage().fibers(clean, 12))
    assert share > 2 * MIN_HUMP_SHARE and default == []


def test_a_sample_under_half_a_ply_turn_warns() -> None:
    """0.19 cm of a three-ply yarn whose plies turn every 0.48 cm: its fit puts the ply pitch at
    0.54 cm, +13 %, and says the sample spans 0.37 of a turn. Control: 1 cm of it warns of nothing."""
    truth = random_params(17, plies=3)
    short, _ = _warnings(generate(truth, Sample(length=0.19), seed=17))
    assert any("of a ply turn" in w for w in short)
    long, _ = _warnings(generate(truth, Sample(length=1.0), seed=17))
    assert long == []


def test_loops_too_short_to_show_on_pieces_are_counted_on_the_fibers_followed() -> None:
    """Where the pieces are too short to show a loop's hump, the loops are counted on the fibers the
    pieces are followed into across their gaps (core.fit.coverage.follow_fibers, as for m): the
    micro-CT view of seed 12 (0.46 cm, traces of 0.07 cm) fits every criterion of
    tests/fit/acceptance.py, its loops 0.71 of those realised; counted on the pieces they came out
    0.34 of them, a miss (docs/fit-robustness.md, "Short traces")."""
    from tests.fit.acceptance import Yardstick, assert_accepted

    length, damage = short_scan_damage(12)
    truth = random_params(12, plies=2)
    fibers = damage.fibers(generate(truth, Sample(length=length), seed=12), 12)
    result = fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False))
    assert result.report["flyaways"]["loops_on_followed_fibers"]
    assert_accepted(result.params, Yardstick.generated(truth, length, 12), set())
