"""The ply ellipse of heavily looped yarns: loops on 50-80 % of the fibers, broken by CT.

Issue 12 asks for e_X and e_Y within 10 % (the tolerance of tests/fit/acceptance.py) when up
to 80 % of the fibers carry a loop. The yarns are the family's (tests.fit.random_yarns) with
the "loops" trait, each damaged by its own setting of the damage family, on short samples
(0.5 cm, where a migration period is longer than the sample and CT's pieces, 0.15-0.3 cm, are
shorter than the hump a loop lifts) and long ones (1-3 cm), from fibers alone and with tracked
centres. A piece that lies under a loop shows no ramp to tell the loop from its base radius,
so its R_i is only an upper bound (:attr:`core.fit.migration.LoopHumps.hidden`); the density
stage takes it as one (docs/fit-robustness.md, heavy loops). The control shows what the test
guards: seed 7 with those bounds taken as radii misses by more than 10 %.
"""

from __future__ import annotations

import pytest

from tests.fit.test_family import family_fit

# (seed, mode): K, fibers per ply, length, share of the fibers looped, mean piece length
HEAVY = [
    (7, "fibers"),    # K 5, 124, 0.5 cm, 68 %, 0.15 cm (exponential)
    (7, "tracked"),
    (23, "fibers"),   # K 3, 49, 0.5 cm, 64 %, 0.29 cm; plies overlap
    (2, "tracked"),   # K 4, 41, 1 cm, 70 %, 0.13 cm; plies overlap, few fibers
    (29, "fibers"),   # K 3, 94, 1 cm, 74 %, 0.37 cm
    (31, "tracked"),  # K 3, 112, 1 cm, 57 %, 0.11 cm
    (3, "fibers"),    # K 3, 127, 2 cm, 65 %, 0.48 cm; plies overlap
    (12, "tracked"),  # K 5, 56, 3 cm, 51 %, 0.25 cm
]
TOLERANCE = 0.10  # relative, e_X and e_Y (tests/fit/acceptance.py)


def _errors(seed: int, mode: str) -> tuple[float, float]:
    fit, _, y = family_fit(seed, mode)
    return fit.ellipse_x / y.truth.ellipse_x - 1.0, fit.ellipse_y / y.truth.ellipse_y - 1.0


@pytest.mark.parametrize(("seed", "mode"), HEAVY)
def test_heavily_looped_yarn_keeps_its_ellipse(seed: int, mode: str) -> None:
    ex, ey = _errors(seed, mode)
    assert abs(ex) <= TOLERANCE and abs(ey) <= TOLERANCE, f"e_X {ex:+.3f}, e_Y {ey:+.3f}"


def test_pieces_under_loops_taken_as_radii_widen_the_ellipse(monkeypatch) -> None:
    """Control: seed 7 (fibers alone) with the hidden loops' R_i taken as base radii."""
    import core.fit.pipeline as pipeline
    from core.fit.density import fit_density

    def as_radii(radii, weights=None, bounds=None):
        return fit_density(radii, weights=weights)

    monkeypatch.setattr(pipeline, "fit_density", as_radii)
    ex, ey = _errors(7, "fibers")
    assert ex > TOLERANCE and ey > TOLERANCE, f"e_X {ex:+.3f}, e_Y {ey:+.3f}"
