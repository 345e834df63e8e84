"""Eq. 5 refined from the fibers' own orbits: where each ply's centre and the yarn axis really are.

Per-slab centroids of a ply's fibers (or a tracker's noisy centre curves)
place a ply centre only as well as a few dozen fibers average out: the
fibers of a ply turn together (Eq. 2), so their random positions form one
rigid pattern whose centroid sits off the centre by a tenth of a ply
radius and turns with the fiber twist, and where the fiber twist undoes the
ply twist (alpha close to -alpha_ply, as in most plied yarns) it stands
still and reads as a shifted axis. Every base radius R_i of Eq. 8 is then
off by that much.

Each fiber, though, circles its own ply centre. In complex notation
``w = x + i y`` (axis frame), a fiber of ply ``j`` without migration is

    w(z) = a0 + a1 z + a2 z^2 + H e^{i(k z + 2 pi j / K)} + e^{i k z} (A e^{i q z} + B e^{-i q z}),

the yarn's axis ``a0 + a1 z + a2 z^2``, the helix of Eq. 4 (``H = rho e^{i theta_1}``,
``k = 2 pi / alpha_ply``) and the fiber's elliptical orbit turning with the
fiber twist ``q = 2 pi / alpha`` inside its ply (``A``, ``B`` per fiber:
the sum of a co- and a counter-rotating circle is any ellipse, Eq. 2 with
the e_X, e_Y roll). For fixed ``(k, q)`` this is linear; the per-fiber
``A, B`` are eliminated fiber by fiber (a 2 x 2 block each) and the
remaining four global unknowns solved from the Schur complement, so one
evaluation costs one pass over the vertices (:func:`core.fit.kernels.orbit_sums`,
fiber by fiber on every core: the squared error too follows from the Gram
sums); ``(k, q)`` is found by
Nelder-Mead on the remaining squared error. Migration (Eq. 3) adds terms
at ``k + (1 +- s) q`` the model leaves in the residual; they average out
over fibers with random migration phases.

The axis' bow ``a2`` is a bent yarn's (a gentle arc of radius ``R`` has
``|a2| = 1 / 2R``): the centreline straightens only bows that stand clear
of the slab centroids' scatter (:mod:`core.fit.centreline`), and a smaller
one, left out of the model, is not small in its effect. Where the fiber
twist undoes the ply twist (``k + q`` small) every fiber's co-rotating term
``A e^{i(k+q)z}`` curves by ``-(k+q)^2 z^2 A / 2``, and the fit bends the
orbits of all fibers alike to follow the bow, moving ``a0`` by ``-A`` to
make up for it: a 1 cm four-ply yarn bent to a 12.5 cm radius (a bow of
0.01 cm, a quarter of e_X) had its axis put 0.11 cm off, 2.7 times the
distance of a ply centre from the axis, and its ellipse came out 3.7 times
too large; bent to 25 cm, 2.2 times. With the bow in the model its
curvature is the bow's, and the mean orbit term goes back to the soft
constraint below. That constraint then places ``a0`` alone where ``k + q``
is small, a little less surely than the curvature did, so the bow is kept
only on a sample of a ply turn or more and where it stands clear of its
own error (:func:`_bow_stands_clear`, tried once the first round, with a
straight axis, has left the strays out); otherwise the axis stays a line.

When ``k + q`` is small the co-rotating orbit term of every fiber is
nearly constant, and the axis offset ``a0`` can hardly be told from it.
The fibers' positions are random about their centre, so the orbit terms
average to zero over the fibers up to ``sigma_A / sqrt(F)`` (``sigma_A``
their spread, ``F`` the fibers): that is added as a soft constraint on their
vertex-weighted mean, weighted against the residual per vertex
``sigma_n^2`` (a Gaussian prior), so it settles ``a0`` where the data
cannot and gives way where they can (a third of a turn of ``k + q`` over
the sample already pins the axis to a hundredth of a ply radius).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize

from core.curves import Curves
from core.fit import kernels
from core.fit.migration import fit_twist
from core.fit.plies import PlyHelix
from core.fit.untie import untie, z_extent

__all__ = ["fit_orbits"]

_CLEAR = 4.0   # the bow is kept where it stands this many standard errors clear of zero
_SPLITS = 4    # random halves of the fibers the bow's standard error is measured on
_BOW = 2       # the bow a2's place among the global unknowns (a0, a1, a2, H)


class _Orbits:
    """The vertices of the fibers used, with the per-fiber sums that do not depend on (k, q)."""

    def __init__(self, curves: Curves, ply: np.ndarray, plies: int) -> None:
        self.seg = curves.segment_ids()
        self.offsets = curves.offsets
        self.n = len(curves)
        self.z = np.ascontiguousarray(curves.points[:, 2])
        self.w = curves.points[:, 0] + 1j * curves.points[:, 1]
        self.turn = np.exp(2j * np.pi * np.asarray(ply, np.float64)[self.seg] / plies)
        self.vertex = np.ones(len(self.z))

    def kept(self) -> np.ndarray:
        """Per fiber, the number of its vertices still in the fit."""
        return np.bincount(self.seg, self.vertex, self.n)

    def solve(self, k: float, q: float, weight: np.ndarray, slack: float,
              residual: bool = False, bow: bool = True) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(squared error, global unknowns (a0, a1, a2, H), per-fiber squared error, per-fiber A) at (k, q).

        ``slack`` softens the constraint on the mean orbit term (module notes):
        0 enforces it, larger values trust the data more. The errors come from
        the fibers' Gram sums (one pass over the vertices); with ``residual``
        every vertex's residual is computed too (``self.residual``, a second
        pass) and the per-fiber errors are summed from it.
        """
        sums = kernels.orbit_sums(self.offsets, self.z, self.w, self.turn, self.vertex, k, q)
        # the per-fiber 2 x 2 blocks eliminated; the constraint sum_f n_f A_f = 0 (A_f the first
        # per-fiber unknown) by a Lagrange multiplier, in the last row and column
        inv, inv_gd, inv_gw, system, rhs = kernels.orbit_schur(sums, weight)
        system[-1, -1] += slack
        if bow:
            sol = np.linalg.solve(system, rhs)
        else:  # the axis a straight line: the bow's row and column left out
            keep = np.flatnonzero(np.arange(len(rhs)) != _BOW)
            sol = np.zeros(len(rhs), complex)
            sol[keep] = np.linalg.solve(system[np.ix_(keep, keep)], rhs[keep])
        x, nu = sol[:-1], sol[-1]
        beta, per_fiber = kernels.orbit_errors(sums, inv, inv_gd, inv_gw, x, nu)
        if residual:
            self.residual, per_fiber = kernels.orbit_residual(
                self.offsets, self.z, self.w, self.turn, self.vertex, k, q, x, beta)
        return float(np.sum(weight * per_fiber)), x, per_fiber, beta[:, 0]


def fit_orbits(fibers: Curves, ply: np.ndarray, helix: PlyHelix, rounds: int = 2,
               outlier: float = 3.0) -> PlyHelix:
    """``helix`` (any first estimate of Eq. 5) refitted to the orbits of the fibers (module notes).

    Only curves spanning a quarter of a ply turn take part; after each round
    the curves whose mean squared residual exceeds ``outlier`` squared times
    the median (hairs, strays) and the vertices whose residual exceeds
    ``outlier`` times the median (the lifted stretches of loops) are left
    out of the next.

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    ply : ndarray of int
        Each curve's ply.
    helix : PlyHelix
        The first estimate.
    rounds : int
        Fits, each leaving out the outliers of the one before.
    outlier : float
        The outlier factor (see above).

    Returns
    -------
    PlyHelix
        The refitted helix, with its axis. Where the fibers cannot carry
        the fit (too few, untwisted, a singular system, or a result that moves
        rho by half or turns the twist round) ``helix`` as it came.
    """
    try:
        refined = _refit(fibers, ply, helix, rounds, outlier)
    except np.linalg.LinAlgError:
        return helix
    if refined is None or not np.all(np.isfinite([refined.radius, refined.wavenumber, *refined.axis])):
        return helix
    if abs(refined.radius - helix.radius) > 0.5 * helix.radius or refined.wavenumber * helix.wavenumber <= 0:
        return helix
    return refined


@dataclass
class _Round:
    """The state the orbit fit's rounds carry: (k, q), the fibers' weights, the orbit terms'
    mean squared amplitude, the residual per vertex, the axis model and the last solution."""

    kq: np.ndarray
    weight: np.ndarray
    amplitude: float
    noise: float = 0.0
    bow: bool = False
    x: np.ndarray | None = None

    def slack(self, orbits: _Orbits) -> float:
        """The soft constraint's slack (module notes): the prior against the residual per vertex."""
        fibers_used = max(float(self.weight.sum()), 1.0)
        vertices = float(np.sum(self.weight * orbits.kept()))
        return self.amplitude * vertices ** 2 / (self.noise * fibers_used)

    def run(self, orbits: _Orbits, outlier: float, plies: int) -> bool:
        """One round: (k, q) by Nelder-Mead, then the strays left out; False when too few fibers
        remain for another."""
        kq, weight, bow = self.kq, self.weight, self.bow
        slack = self.slack(orbits)
        scale = np.abs(kq) * 0.02 + 1e-6
        res = minimize(lambda p: orbits.solve(p[0], p[1], weight, slack, bow=bow)[0], kq,
                       method="Nelder-Mead",
                       options={"initial_simplex": [kq, kq + [scale[0], 0.0], kq + [0.0, scale[1]]],
                                "xatol": 1e-4 * abs(kq[0]), "fatol": 1e-10, "maxiter": 200})
        self.kq = res.x
        _, self.x, per_fiber, orbit = orbits.solve(res.x[0], res.x[1], weight, slack, residual=True, bow=bow)
        mse = per_fiber / np.maximum(orbits.kept(), 1)
        on = weight > 0
        vertices = float(np.sum(weight * orbits.kept()))
        self.noise = max(float(np.sum(per_fiber[on]) / vertices), 1e-12 * self.amplitude)
        self.amplitude = float(np.mean(np.abs(orbit[on]) ** 2))
        self.weight = weight * (mse <= outlier ** 2 * np.median(mse[on]))
        used = self.weight[orbits.seg] > 0
        orbits.vertex = (orbits.residual <= outlier * np.median(orbits.residual[used])).astype(np.float64)
        return self.weight.sum() >= 3 * plies


def _bow_stands_clear(orbits: _Orbits, kq: np.ndarray, weight: np.ndarray, slack: float) -> bool:
    """Whether the bow fitted at ``kq`` stands :data:`_CLEAR` standard errors clear of zero, on a
    sample a ply turn long or longer.

    Over less than a turn the helix term ``H e^{ikz}`` is itself nearly a polynomial in z, whose
    ``-k^2 z^2 H / 2`` the bow can take: on two straight views of 0.16 and 0.45 cm (0.4 and 0.9
    of a ply turn) a bow of a 13 cm radius stood clear, and e_Y came out +14 %, rho_hair -40 %.

    The standard error is measured, not modelled: the residuals of a fiber
    are correlated along it (migration, a tracker's wander), so the bow is
    fitted on :data:`_SPLITS` pairs of random halves of the fibers, and half
    the RMS difference of each pair's two bows is the error of the whole
    fibers' bow. On 1 cm samples, after the first round, the bows of six
    straight random yarns stood 0.7-1.5 errors clear (external case 2:
    2.1-2.2), those of three yarns bent to a 50 cm radius (a bow of 0.0025
    cm at the ends, 0.06-0.08 b) 3.9-6.7, to 25 cm 7.7-13.
    """
    if abs(kq[0]) * float(np.ptp(orbits.z)) < 2.0 * np.pi:
        return False
    rng = np.random.default_rng(0)
    diffs = []
    for _ in range(_SPLITS):
        half = rng.random(orbits.n) < 0.5
        a, b = (orbits.solve(kq[0], kq[1], weight * part, 0.5 * slack)[1][_BOW] for part in (half, ~half))
        diffs.append(abs(a - b))
    error = 0.5 * float(np.sqrt(np.mean(np.square(diffs))))
    return abs(orbits.solve(kq[0], kq[1], weight, slack)[1][_BOW]) > _CLEAR * error


def _refit(fibers: Curves, ply: np.ndarray, helix: PlyHelix, rounds: int, outlier: float) -> PlyHelix | None:
    ply = np.asarray(ply)
    turn = abs(2.0 * np.pi / helix.wavenumber) if helix.wavenumber else np.inf
    use = (z_extent(fibers) >= 0.25 * min(turn, np.ptp(fibers.points[:, 2]))) & (fibers.counts >= 4)
    if use.sum() < 3 * helix.plies:
        return None
    curves = fibers.select(use)
    local = untie(curves, helix, ply[use], 0.0).curves.points
    q0, _, twisting = fit_twist(curves, local[:, 0], local[:, 1])
    if q0 == 0.0:
        return None
    orbits = _Orbits(curves, ply[use], helix.plies)
    first = twisting.astype(np.float64)
    amplitude = float(np.median(np.sum(local[:, :2] ** 2, axis=1)))
    fit = _Round(np.array([helix.wavenumber, q0]), first, amplitude, noise=0.01 * amplitude)
    ok, more = fit.run(orbits, outlier, helix.plies), rounds - 1
    if ok and more and _bow_stands_clear(orbits, fit.kq, fit.weight, fit.slack(orbits)):
        # a bent yarn: its strays are those of the bowed axis, so the rounds start again with it
        fit = _Round(fit.kq, first, fit.amplitude, fit.noise, bow=True)
        orbits.vertex = np.ones(len(orbits.z))
        more = rounds
    while ok and more:
        ok, more = fit.run(orbits, outlier, helix.plies), more - 1
    a0, a1, a2, H = fit.x
    axis = (a0.real, a0.imag, a1.real, a1.imag, a2.real, a2.imag)
    return replace(helix, radius=float(abs(H)), wavenumber=float(fit.kq[0]), phase=float(np.angle(H)),
                   axis=tuple(float(v) for v in axis))
