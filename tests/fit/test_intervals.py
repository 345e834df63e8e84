"""The fit's 90 % intervals (core.fit.intervals, docs/fitting.md "intervals").

The intervals hold their estimate, are reproducible with their seed, narrow
with more data, are off by default, and on a few yarns of the damage family
that the systematic error was not measured on (bench/fit_intervals.py
calibrates on seeds 0-39) hold the truth about as often as they say.
"""

from __future__ import annotations

import numpy as np
import pytest

from core.fit import FitOptions, MeasuredSample, fit_yarn
from core.fit.intervals import PARAMETERS, SYSTEMATIC, interval, parameter_values
from core.generate import generate
from core.model import Sample
from tests.fit.acceptance import drawn_loop_density
from tests.fit.random_yarns import family_yarn, random_params

#: the quantities a straight hair does not show (the fit states R_hair_min = N(0, 0)); only their
#: sum, hair_tip, is calibrated (bench/fit_intervals.py)
UNIDENTIFIABLE = {"hair_min_radius.mean", "hair_min_radius.std", "hair_span_radius.mean",
                  "hair_span_radius.std"}


def _fit(length: float, fibers: int, seed: int = 0, **options):
    truth = random_params(5, plies=2).model_copy(update={"fibers_per_ply": fibers})
    curves = generate(truth, Sample(length=length), seed=1)
    return fit_yarn(MeasuredSample(curves),
                    FitOptions(validate_fit=False, intervals=True, interval_seed=seed, **options))


@pytest.fixture(scope="module")
def small():
    return _fit(0.5, 30)


def test_every_interval_holds_its_estimate(small):
    iv = small.intervals
    assert iv == small.report["intervals"]
    assert iv["replicates"] + iv["failed"] == 6 and iv["replicates"] >= 5
    values = parameter_values(small.params)
    assert set(PARAMETERS) | {"plies", "migration_max"} == set(iv["parameters"])
    for name in PARAMETERS:
        e = iv["parameters"][name]
        assert e["estimate"] == pytest.approx(values[name], rel=1e-6, abs=1e-8), name
        assert e["low"] <= e["estimate"] <= e["high"], name
    # the systematic error alone makes every calibrated interval wider than a point
    wide = [n for n in PARAMETERS if SYSTEMATIC[n] > 0 and iv["parameters"][n]["estimate"] != 0]
    assert wide and all(iv["parameters"][n]["high"] > iv["parameters"][n]["low"] for n in wide)


def test_intervals_are_off_by_default():
    assert FitOptions().intervals is False
    truth = random_params(5, plies=2).model_copy(update={"fibers_per_ply": 30})
    curves = generate(truth, Sample(length=0.5), seed=1)
    res = fit_yarn(MeasuredSample(curves), FitOptions(validate_fit=False))
    assert res.intervals == {} and "intervals" not in res.report and "intervals" not in res.timings


def test_intervals_are_reproducible_with_their_seed(small):
    assert _fit(0.5, 30).intervals["parameters"] == small.intervals["parameters"]
    other = _fit(0.5, 30, seed=1).intervals["parameters"]
    first = small.intervals["parameters"]
    assert any(other[n]["bootstrap_sd"] != first[n]["bootstrap_sd"] for n in PARAMETERS)


def test_intervals_narrow_with_more_data(small):
    # four times the fibers on twice the length: the bootstrap's spread should about halve
    # (1 / sqrt(4) for the per-fiber quantities, 1 / sqrt(2) for the per-length counts); from 6
    # replicates one spread is known to about 30 %, so the median over the parameters is
    # compared, with room: below 0.8 of the small sample's
    big = _fit(1.0, 120)
    a, b = small.intervals["parameters"], big.intervals["parameters"]
    both = [n for n in PARAMETERS if a[n]["bootstrap_sd"] > 0 and b[n]["bootstrap_sd"] > 0]
    assert len(both) >= 10
    assert np.median([b[n]["bootstrap_sd"] / a[n]["bootstrap_sd"] for n in both]) < 0.8
    # and the intervals themselves (the systematic part stays): narrower on the median
    width = {n: [(e[n]["high"] - e[n]["low"]) / max(abs(e[n]["estimate"]), 1e-12) for e in (a, b)]
             for n in both}
    assert np.median([w[1] / w[0] for w in width.values()]) < 1.0


def test_interval_bounds():
    # log scale: estimate x exp(+-h), h = sqrt((t sd)^2 + (z sigma)^2); linear: clipped to the range
    lo, hi = interval("hair_density", 40.0, 0.0, "log", 6, sigma=0.1)
    assert (lo, hi) == pytest.approx((40.0 * np.exp(-0.1645), 40.0 * np.exp(0.1645)), rel=1e-3)
    lo, hi = interval("migration_min", 0.95, 0.05, "linear", 6, sigma=0.0)
    assert hi == 1.0 and lo == pytest.approx(0.95 - 2.015 * 0.05, rel=1e-3)
    # a magnitude whose replicates reach 0 (no loop found) is on the linear scale: it stops at 0,
    # where a signed quantity (the hairs' winding) goes on past it
    loops = interval("loop_density", 0.5, 1.0, "linear", 6, sigma=0.0)
    assert loops == pytest.approx((0.0, 0.5 + 2.015), rel=1e-3)
    winding = interval("hair_span_theta.mean", 0.5, 1.0, "linear", 6, sigma=0.0)
    assert winding[0] == pytest.approx(0.5 - 2.015, rel=1e-3)


def test_a_left_handed_pitch_has_the_interval_of_its_magnitude():
    # a negative fiber pitch (left-handed twist) is the mirror of the positive one: same relative
    # width, its sign kept; replicates that change sign fall back to a linear interval whose
    # systematic part is the relative sigma times the estimate's magnitude
    from core.fit.intervals import SYSTEMATIC, _entry

    draws = np.array([0.42, 0.45, 0.43, 0.44, 0.46, 0.41])
    right, left = _entry("fiber_pitch", 0.435, draws, 0.9), _entry("fiber_pitch", -0.435, -draws, 0.9)
    assert left["scale"] == right["scale"] == "log"
    assert (left["low"], left["high"]) == pytest.approx((-right["high"], -right["low"]))
    mixed = _entry("fiber_pitch", 0.01, np.array([0.02, -0.01, 0.015, 0.0, 0.01, 0.03]), 0.9)
    h = np.hypot(2.015 * np.std([0.02, -0.01, 0.015, 0.0, 0.01, 0.03], ddof=1),
                 1.645 * SYSTEMATIC["fiber_pitch"] * 0.01)
    assert mixed["scale"] == "linear"
    assert (mixed["low"], mixed["high"]) == pytest.approx((0.01 - h, 0.01 + h), rel=1e-3)


# family yarns of at most 1 cm outside the calibration seeds 0-39 (bench/fit_intervals.py)
CALIBRATION_CHECK = (45, 57, 61)


@pytest.mark.slow
def test_intervals_hold_the_truth_on_damaged_yarns():
    # 3 yarns x 19 calibrated parameters: at a true coverage of 90 % the pooled share inside
    # lies below 75 % with a probability of about 0.1 % if the cases were independent; they
    # are not (one yarn's parameters move together), so 75 % is the stated floor
    inside = total = 0
    missed = []
    for seed in CALIBRATION_CHECK:
        y = family_yarn(seed)
        fibers = y.damage.fibers(generate(y.truth, Sample(length=y.length), seed=seed), seed)
        res = fit_yarn(MeasuredSample(fibers), FitOptions(validate_fit=False, intervals=True))
        truth = parameter_values(y.truth)
        truth["loop_density"] = drawn_loop_density(y.truth, y.length, seed)
        for name in PARAMETERS:
            if name in UNIDENTIFIABLE:
                continue
            e = res.intervals["parameters"][name]
            ok = e["low"] - 1e-9 <= truth[name] <= e["high"] + 1e-9
            inside, total = inside + ok, total + 1
            if not ok:
                missed.append(f"seed {seed} {name} {truth[name]:.4g} "
                              f"outside [{e['low']:.4g}, {e['high']:.4g}]")
    assert inside >= 0.75 * total, f"{inside} of {total} inside: " + "; ".join(missed)
