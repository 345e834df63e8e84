"""The acceptance criteria of the fitting issue, as one function shared by the fit tests.

Tolerances (issue 3, "Done when"): K exact; R_ply, alpha_ply, alpha within 5 %
(sign included, as a relative error of the signed value); e_X, e_Y within
10 %; m within 10 %; R_min within 0.07 absolute; s within 20 % where
R_max - R_min >= 0.1 (fainter migration cannot be timed on a 1 cm sample);
the radial distribution 2R p(R)/q (Eqs. 9-10) within Kolmogorov distance
0.08; rho_loop and rho_hair within 30 %; mean loop peak radius and mean hair
tip radius (R_hair_min + R_hair_span) within 15 %.

rho_loop is compared with the loop density the generator realises on the
sample (:func:`realised_loop_density`), not the one it was asked for: both
generators (docs/model.md, step 4) lift at most every interior maximum of a
fiber's migration once, so where migration is slow (silk1, s = 0.1: one
period is 4.6 cm, about a fifth of the fibers peak inside a 1 cm sample)
fewer loops exist than rho_loop L asks for, and no fit of the sample can see
the rest. Everywhere else the two agree within 3 %.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from core.fit.density import kolmogorov_distance
from core.generate import plan_yarn
from core.model import Sample, YarnParams

CRITERIA = ("plies", "ply_radius", "ply_pitch", "fiber_pitch", "ellipse_x", "ellipse_y",
            "fibers_per_ply", "migration_min", "migration_frequency", "radial_distribution",
            "loop_density", "hair_density", "loop_peak", "hair_tip")
# Kolmogorov distance allowed between the fitted and the true radial distribution (Eqs. 9-10)
RADIAL_KS_TOLERANCE = 0.08


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


@cache
def _realised_loops(truth_json: str, length: float) -> float:
    truth = YarnParams.model_validate_json(truth_json)
    counts = [plan_yarn(truth, Sample(length=length), seed=s).loops.count for s in range(1, 9)]
    return float(np.mean(counts)) / (length * truth.plies)


def realised_loop_density(truth: YarnParams, length: float) -> float:
    """Loops per unit length per ply that ``truth`` actually draws on a sample of ``length``
    (mean over eight seeds of :func:`core.generate.plan_yarn`)."""
    return _realised_loops(truth.model_dump_json(), float(length))


def check(fit: YarnParams, truth: YarnParams, name: str, length: float = 1.0) -> tuple[bool, str]:
    """(passes, message) of criterion ``name`` for ``fit`` against ``truth`` on a sample of ``length``."""
    if name == "loop_density":
        a, b = fit.loop_density, realised_loop_density(truth, length)
        if b == 0:
            # nothing drawn (no migration maximum to lift): less than one loop per ply in the sample
            return a * length < 1.0, f"loop_density {a:.5g} where the generator draws none"
        return _rel(a, b) <= 0.30, (f"loop_density {a:.5g} vs {b:.5g} realised of {truth.loop_density:.5g} "
                                    f"({_rel(a, b):+.3f}, tol 0.3)")
    if name == "plies":
        return fit.plies == truth.plies, f"K {fit.plies} vs {truth.plies}"
    rel5 = ("ply_radius", "ply_pitch", "fiber_pitch")
    rel10 = ("ellipse_x", "ellipse_y", "fibers_per_ply")
    rel30 = ("hair_density",)
    if name in rel5 + rel10 + rel30:
        tol = 0.05 if name in rel5 else 0.10 if name in rel10 else 0.30
        a, b = getattr(fit, name), getattr(truth, name)
        return _rel(a, b) <= tol, f"{name} {a:.5g} vs {b:.5g} ({_rel(a, b):+.3f}, tol {tol})"
    if name == "migration_min":
        d = abs(fit.migration_min - truth.migration_min)
        return d <= 0.07, f"R_min {fit.migration_min:.3f} vs {truth.migration_min:.3f}"
    if name == "migration_frequency":
        a, b = fit.migration_frequency, truth.migration_frequency
        return _rel(a, b) <= 0.20, f"s {a:.3f} vs {b:.3f}"
    if name == "radial_distribution":
        ks = kolmogorov_distance((fit.density_epsilon, fit.density_beta),
                                 (truth.density_epsilon, truth.density_beta))
        return ks <= RADIAL_KS_TOLERANCE, (f"Kolmogorov distance {ks:.3f} (eps {fit.density_epsilon:.3f} vs "
                                           f"{truth.density_epsilon:.3f}, beta {fit.density_beta:.3f} vs "
                                           f"{truth.density_beta:.3f})")
    if name == "loop_peak":
        a, b = fit.loop_max_radius.mean, truth.loop_max_radius.mean
        return _rel(a, b) <= 0.15, f"loop peak {a:.4f} vs {b:.4f}"
    if name == "hair_tip":
        a = fit.hair_min_radius.mean + fit.hair_span_radius.mean
        b = truth.hair_min_radius.mean + truth.hair_span_radius.mean
        return _rel(a, b) <= 0.15, f"hair tip {a:.4f} vs {b:.4f}"
    raise KeyError(name)


def applies(truth: YarnParams, name: str, length: float = 1.0) -> bool:
    """s is only timed where the migration is strong enough (R_max - R_min >= 0.1); loop peaks
    only where the generator draws loops."""
    if name == "migration_frequency":
        return truth.migration_max - truth.migration_min >= 0.1
    if name == "loop_peak":
        return realised_loop_density(truth, length) > 0
    return True


def assert_accepted(fit: YarnParams, truth: YarnParams, known_gaps: set[str], length: float = 1.0) -> None:
    """Every criterion that applies holds, except the ``known_gaps``, which must still miss.

    A known gap that starts passing fails too, so the list of gaps cannot go stale.
    """
    failures, fixed = [], []
    for criterion in CRITERIA:
        if not applies(truth, criterion, length):
            continue
        ok, message = check(fit, truth, criterion, length)
        gap = criterion in known_gaps
        if ok and gap:
            fixed.append(message)
        elif not ok and not gap:
            failures.append(message)
    assert not failures, "; ".join(failures)
    assert not fixed, "now within tolerance, remove from KNOWN_GAPS: " + "; ".join(fixed)
