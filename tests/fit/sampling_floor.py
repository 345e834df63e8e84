"""Where the density stage puts a sample's own exact base radii: the floor of the KS criterion.

A yarn of a hundred fibers draws a hundred base radii R (Algorithm 2), and
those lie some way from the distribution they were drawn from; the density
stage (Eqs. 9-10, :func:`core.fit.density.fit_density`, scale fitted as the
pipeline must) lands at some Kolmogorov distance from the truth even on the
exact radii. No fit of the measured fibers can be asked to do better than
that, so the criterion allows a fit 0.02 beyond it (``tests/fit/acceptance.py``).

Exact radii come from the generator's own draws for yarns it made
(:func:`drawn_radii`), and from the fibers themselves for the authors' files
(:func:`file_radii`): those follow Eq. 3 exactly (no perturbation), so each
regular fiber, taken into its ply's frame with the true parameters (docs/model.md,
step 6 inverted), is R times the migration profile, raised only where a loop
lifts it.
"""

from __future__ import annotations

from functools import cache

import numpy as np

from core.curves import REGULAR, Curves
from core.fit.density import fit_density, kolmogorov_distance
from core.generate.fibers import draw_fibers
from core.model import YarnParams

_PHASES = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)


def drawn_radii(truth: YarnParams, seed: int) -> np.ndarray:
    """The base radii our generator drew for ``truth`` with ``seed`` (every fiber of every ply)."""
    return draw_fibers(truth, seed).radius


def _relative_radius(points: np.ndarray, truth: YarnParams, ply: int) -> np.ndarray:
    """Ply-local radius / b of each vertex of a fiber of ``ply`` (docs/model.md step 6 undone)."""
    z = points[:, 2]
    turn = -2.0 * np.pi * z / truth.ply_pitch
    x = points[:, 0] * np.cos(turn) - points[:, 1] * np.sin(turn)
    y = points[:, 0] * np.sin(turn) + points[:, 1] * np.cos(turn)
    phi = 2.0 * np.pi * ply / truth.plies
    x, y = x - 0.5 * truth.ply_radius * np.cos(phi), y - 0.5 * truth.ply_radius * np.sin(phi)
    radial = x * np.cos(phi) + y * np.sin(phi)
    tangent = -x * np.sin(phi) + y * np.cos(phi)
    return np.hypot(radial / truth.ellipse_y, tangent / truth.ellipse_x)


def _base_radius(z: np.ndarray, r: np.ndarray, truth: YarnParams) -> float:
    """R of Eq. 3 from one fiber's relative radii: least squares over the migration phase, the
    vertices a loop lifts (r above the fitted profile) left out until none is."""
    lo, hi = truth.migration_min, truth.migration_max
    theta = 2.0 * np.pi * z / truth.fiber_pitch
    m = lo + (hi - lo) * 0.5 * (np.cos(truth.migration_frequency * theta[None, :] + _PHASES[:, None]) + 1.0)
    keep = np.ones_like(r, bool)
    for _ in range(20):
        R = (m[:, keep] @ r[keep]) / np.einsum("ij,ij->i", m[:, keep], m[:, keep])
        err = ((r[keep] - R[:, None] * m[:, keep]) ** 2).sum(axis=1)
        best = int(np.argmin(err))
        lifted = r > R[best] * m[best] * (1.0 + 1e-3)
        if not (lifted & keep).any() or (~lifted).sum() < 5:
            break
        keep = ~lifted
    return float(R[best])


def file_radii(fibers: Curves, truth: YarnParams) -> np.ndarray:
    """Exact base radii of the regular fibers of an authors' file (ply 0's regular fibers, its
    hairs, ply 1's, ...): regular fibers all have the sample's vertex count, the commonest one
    (hairs are fewer than fibers on all nine files, and most are cut short by the sample)."""
    if fibers.kind is not None and fibers.ply is not None:
        regular, ply = fibers.kind == REGULAR, fibers.ply
    else:
        regular = fibers.counts == np.bincount(fibers.counts).argmax()
        ply = np.cumsum(np.concatenate([[False], regular[1:] & ~regular[:-1]]))
    return np.array([_base_radius(c[:, 2], _relative_radius(c, truth, int(p)), truth)
                     for c, p, is_fiber in zip(fibers, ply, regular) if is_fiber])


def floor_of(radii: np.ndarray, truth: YarnParams) -> float:
    """Kolmogorov distance from the truth at which the density stage puts ``radii``."""
    fit = fit_density(radii)
    return kolmogorov_distance((fit.epsilon, fit.beta), (truth.density_epsilon, truth.density_beta))


@cache
def _drawn_floor(truth_json: str, seed: int) -> float:
    truth = YarnParams.model_validate_json(truth_json)
    return floor_of(drawn_radii(truth, seed), truth)


def drawn_floor(truth: YarnParams, seed: int) -> float:
    """:func:`floor_of` the radii our generator drew for ``truth`` with ``seed``."""
    return _drawn_floor(truth.model_dump_json(), int(seed))
