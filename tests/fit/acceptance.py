"""The acceptance criteria of the fitting issue, as one function shared by the fit tests.

Tolerances (issue 3, "Done when"): K exact; R_ply, alpha_ply, alpha within 5 %
(sign included, as a relative error of the signed value); e_X, e_Y within
10 %; m within 10 %; R_min within 0.07 absolute; s within 20 % where
R_max - R_min >= 0.1 (fainter migration cannot be timed on a 1 cm sample);
the radial distribution 2R p(R)/q (Eqs. 9-10) within Kolmogorov distance
0.08, or no more than 0.02 beyond the sample's own floor, where the density
stage puts the sample's exact base radii (``tests/fit/sampling_floor.py``: a
hundred draws of R lie some way from their distribution, and on cotton2's
file the exact radii land at 0.104); rho_loop and rho_hair within 30 %; mean loop peak radius and mean hair
tip radius (R_hair_min + R_hair_span) within 15 %.

rho_loop is compared with the loop density the generator realises on the
sample, not the one it was asked for: for a yarn our generator made, the
loops that seed's own plan draws (:func:`drawn_loop_density`); for the
authors' files, whose draws are unknown, the mean over eight seeds of ours
(:func:`realised_loop_density`). Both
generators (docs/model.md, step 4) lift at most every interior maximum of a
fiber's migration once, so where migration is slow (silk1, s = 0.1: one
period is 4.6 cm, about a fifth of the fibers peak inside a 1 cm sample)
fewer loops exist than rho_loop L asks for, and no fit of the sample can see
the rest. Everywhere else the two agree within 3 %.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from core.curves import Curves
from core.fit.density import kolmogorov_distance
from core.generate import plan_yarn
from core.model import Sample, YarnParams
from tests.fit.sampling_floor import drawn_floor, file_radii, floor_of

CRITERIA = ("plies", "ply_radius", "ply_pitch", "fiber_pitch", "ellipse_x", "ellipse_y",
            "fibers_per_ply", "migration_min", "migration_frequency", "radial_distribution",
            "loop_density", "hair_density", "loop_peak", "hair_tip")
# Kolmogorov distance allowed between the fitted and the true radial distribution (Eqs. 9-10),
# and how far beyond the sample's own floor a fit may land where that floor is higher
RADIAL_KS_TOLERANCE = 0.08
RADIAL_KS_BEYOND_FLOOR = 0.02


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


def drawn_loop_density(truth: YarnParams, length: float, seed: int) -> float:
    """Loops per unit length per ply that our generator draws for ``truth`` with ``seed``."""
    return plan_yarn(truth, Sample(length=length), seed=seed).loops.count / (length * truth.plies)


@dataclass(frozen=True)
class Yardstick:
    """What a fit of one sample is measured against: the parameters it was made from, the
    sample's length, the loops it holds (per cm per ply) and the floor of its KS criterion."""

    truth: YarnParams
    length: float
    loops: float
    ks_floor: float

    @classmethod
    def generated(cls, truth: YarnParams, length: float, seed: int) -> Yardstick:
        """A sample our generator made with ``seed``: its own loops and its own drawn radii."""
        return cls(truth, length, drawn_loop_density(truth, length, seed), drawn_floor(truth, seed))

    @classmethod
    def authors(cls, truth: YarnParams, length: float, fibers: Curves) -> Yardstick:
        """An authors' file: loops the mean of eight of our seeds, radii read off its fibers."""
        return cls(truth, length, realised_loop_density(truth, length),
                   floor_of(file_radii(fibers, truth), truth))

    @property
    def ks_tolerance(self) -> float:
        return max(RADIAL_KS_TOLERANCE, self.ks_floor + RADIAL_KS_BEYOND_FLOOR)


def check(fit: YarnParams, ref: Yardstick, name: str) -> tuple[bool, str]:
    """(passes, message) of criterion ``name`` for ``fit`` against the yardstick ``ref``."""
    truth, length = ref.truth, ref.length
    if name == "loop_density":
        a, b = fit.loop_density, ref.loops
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
        return ks <= ref.ks_tolerance, (f"Kolmogorov distance {ks:.3f}, tol {ref.ks_tolerance:.3f} "
                                        f"(floor {ref.ks_floor:.3f}; eps {fit.density_epsilon:.3f} vs "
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


def applies(ref: Yardstick, name: str) -> bool:
    """s is only timed where the migration is strong enough (R_max - R_min >= 0.1); loop peaks
    only where the generator draws loops."""
    if name == "migration_frequency":
        return ref.truth.migration_max - ref.truth.migration_min >= 0.1
    if name == "loop_peak":
        return ref.loops > 0
    return True


def misses(fit: YarnParams, ref: Yardstick) -> dict[str, str]:
    """Criterion -> message of every criterion that applies and that ``fit`` misses."""
    out = {}
    for criterion in CRITERIA:
        if applies(ref, criterion):
            ok, message = check(fit, ref, criterion)
            if not ok:
                out[criterion] = message
    return out


def assert_accepted(fit: YarnParams, ref: Yardstick, known_gaps: set[str]) -> None:
    """Every criterion that applies holds, except the ``known_gaps``, which must still miss.

    A known gap that starts passing fails too, so the list of gaps cannot go stale.
    """
    missed = misses(fit, ref)
    failures = [m for c, m in missed.items() if c not in known_gaps]
    fixed = [check(fit, ref, c)[1] for c in known_gaps if c not in missed]
    assert not failures, "; ".join(failures)
    assert not fixed, "now within tolerance, remove from KNOWN_GAPS: " + "; ".join(fixed)
