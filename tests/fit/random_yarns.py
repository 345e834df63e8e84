"""Random parameter sets across the ranges of Table 2 (the nine presets), for round-trip fits.

Lengths are drawn relative to the ply's balanced radius b so that every set
is a plausible yarn: e_Y / e_X, R_ply / (2 e_Y), loop peaks and hair tips
relative to b span what the nine presets span.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.fit.degrade import Damage, damage_family
from core.model import Normal, YarnParams


def random_params(seed: int, plies: int | None = None) -> YarnParams:
    g = np.random.default_rng(seed)
    K = int(plies or g.integers(2, 5))
    ex = g.uniform(0.025, 0.053)
    ey = ex * g.uniform(0.67, 0.86)
    b = np.sqrt(ex * ey)
    ply_sign = g.choice([-1.0, 1.0])
    hair_tip = b * g.uniform(1.45, 1.75)
    return YarnParams(
        plies=K, fibers_per_ply=int(g.integers(35, 150)),
        ply_radius=float(2.0 * ey * g.uniform(0.75, 0.92) * (1.0 + 0.25 * (K - 2))),
        ply_pitch=float(ply_sign * g.uniform(0.34, 0.70)),
        ellipse_x=float(ex), ellipse_y=float(ey),
        density_epsilon=float(g.uniform(0.0, 0.4)), density_beta=float(g.uniform(0.2, 0.69)),
        fiber_pitch=float(-ply_sign * g.uniform(0.37, 0.71)),
        migration_min=float(g.uniform(0.7, 0.95)), migration_max=1.0,
        migration_frequency=float(g.uniform(0.8, 1.9)),
        loop_density=float(g.uniform(15.0, 64.0)), hair_density=float(g.uniform(20.0, 67.0)),
        loop_max_radius=Normal(mean=float(b * g.uniform(1.05, 1.12)), std=float(b * 0.1)),
        hair_min_radius=Normal(mean=float(b * 0.9), std=float(b * 0.18)),
        hair_span_radius=Normal(mean=float(hair_tip - 0.9 * b), std=float(b * 0.3)),
        hair_span_z=Normal(mean=float(g.uniform(-0.01, 0.02)), std=float(g.uniform(0.02, 0.09))),
        hair_span_theta=Normal(mean=float(g.uniform(0.33, 0.8)), std=float(g.uniform(0.2, 0.5))),
    )


def overlapping_yarn(seed: int, plies: int, overlap: float, fibers_per_ply: int = 30) -> YarnParams:
    """:func:`random_params` with ``fibers_per_ply`` fibers and the ply's long semi-axis e_X
    ``overlap`` times the ply-centre distance R_ply / 2 (plies reaching across the axis)."""
    p = random_params(seed, plies)
    return p.model_copy(update={"fibers_per_ply": fibers_per_ply, "ply_radius": 2.0 * p.ellipse_x / overlap})


@dataclass(frozen=True)
class FamilyYarn:
    """One yarn of the robustness family: parameters, sample length, generator seed, damage."""

    truth: YarnParams
    length: float
    seed: int
    damage: Damage
    traits: tuple[str, ...]


def family_yarn(seed: int) -> FamilyYarn:
    """A random yarn across Table 2 with K 2-5, on 0.5-3 cm, damaged by :func:`damage_family`.

    A third of them get plies that overlap (the ply's long semi-axis e_X 1-2 times the
    ply-centre distance R_ply / 2), a third few fibers (30-50 per ply), a third heavy loops
    (loops for 50-80 % of the fibers on the sample); each independently of the others. No
    yarn asks for loops on more than 80 % of its fibers.
    """
    g = np.random.default_rng([seed, 11])
    K = int(g.integers(2, 6))
    p = random_params(seed, K)
    length = float(g.choice([0.5, 1.0, 1.0, 2.0, 3.0]))
    update, traits = {}, []
    if g.random() < 1 / 3:
        update["ply_radius"] = float(2.0 * p.ellipse_x / g.uniform(1.0, 2.0))
        traits.append("overlap")
    if g.random() < 1 / 3:
        update["fibers_per_ply"] = int(g.integers(30, 51))
        traits.append("few")
    if g.random() < 1 / 3:
        m = update.get("fibers_per_ply", p.fibers_per_ply)
        update["loop_density"] = float(g.uniform(0.5, 0.8) * m / length)
        traits.append("loops")
    m = update.get("fibers_per_ply", p.fibers_per_ply)
    update["loop_density"] = min(update.get("loop_density", p.loop_density), 0.8 * m / length)
    return FamilyYarn(p.model_copy(update=update), length, seed, damage_family(seed), tuple(traits))
