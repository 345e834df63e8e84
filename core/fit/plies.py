"""Stage "plies": the ply twist (Eq. 5), from tracked ply centres or from the fibers alone.

Everything here works in the axis frame (:mod:`core.fit.axis`): the yarn runs
along z. The ``K`` ply centres are the helix family of Eq. 4,

    S_i(z) = rho (cos(k z + theta_1 + 2 pi i / K), sin(k z + theta_1 + 2 pi i / K)),

with wavenumber ``k = 2 pi / alpha_ply`` (its sign is the twist direction)
and ``rho = R_ply / 2`` (the generator's convention, docs/model.md).

Without tracked centres the plies are found from the fibers: in the frame
turning with a trial wavenumber ``k`` the ``K`` plies stand still, so the
``K``-th angular harmonic of the fiber points, ``|sum_j r_j exp(iK(phi_j - k z_j))|``,
peaks at the true ``k``. That periodogram, scanned over ``k`` for each
trial ``K``, gives both the ply count and the twist; each fiber is then
given to the ply whose centre its mean lies nearest in the turning frame,
and per-slab centroids of every ply serve as "tracked" centres for Eq. 5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from core.curves import Curves
from core.errors import FitError
from core.fit import kernels

__all__ = ["PlyHelix", "fit_ply_helix", "estimate_ply_count", "estimate_ply_centers",
           "assign_plies", "turning_frame", "check_helix"]


@dataclass(frozen=True)
class PlyHelix:
    """The fitted ply-centre helix family of Eq. 4/5, about the yarn's axis.

    ``radius`` is rho, the distance of a ply centre from the axis (R_ply = 2 rho);
    ``wavenumber`` is ``k = 2 pi / alpha_ply`` in radians per unit length;
    ``phase`` is theta_1; ``residual`` the RMS distance between the fitted and
    the tracked centres (Eq. 5's error, as a length). ``axis`` is
    ``(x0, y0, dx, dy, bx, by)``: the yarn axis passes through ``(x0 + dx z +
    bx z^2, y0 + dy z + by z^2)`` in the frame of :mod:`core.fit.axis`, whose
    own line (through slab centroids of every curve) is off by what hairs,
    loops and the random positions of a few hundred fibers pull it, and which
    a bent yarn leaves by its bow (:mod:`core.fit.orbits`); a shift of a tenth
    of a ply radius would move every fiber's base radius by as much.
    """

    plies: int
    radius: float
    wavenumber: float
    phase: float
    residual: float = 0.0
    axis: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def ply_radius(self) -> float:
        return 2.0 * self.radius

    @property
    def pitch(self) -> float:
        """alpha_ply, signed; infinite for an untwisted yarn."""
        return 2.0 * np.pi / self.wavenumber if self.wavenumber != 0.0 else np.inf

    def angle(self, z: np.ndarray, ply: np.ndarray | int) -> np.ndarray:
        """The angle of ply ``ply``'s centre at heights ``z``: k z + theta_1 + 2 pi i / K (Eq. 4).

        Parameters
        ----------
        z : ndarray
            Heights along the axis.
        ply : ndarray of int or int
            Ply indices, broadcast against ``z``.

        Returns
        -------
        ndarray
            Angles, radians.
        """
        return self.wavenumber * np.asarray(z) + self.phase + 2.0 * np.pi * np.asarray(ply) / self.plies

    def axis_at(self, z: np.ndarray) -> np.ndarray:
        """(x, y) of the yarn axis at heights ``z``.

        Parameters
        ----------
        z : ndarray
            Heights along the axis frame's z.

        Returns
        -------
        ndarray, shape ``z.shape + (2,)``
            The fitted axis' points.
        """
        x0, y0, dx, dy, bx, by = self.axis
        z = np.asarray(z, dtype=np.float64)
        return np.stack([x0 + (dx + bx * z) * z, y0 + (dy + by * z) * z], axis=-1)

    def centered(self, points: np.ndarray) -> np.ndarray:
        """Axis-frame ``points`` with (x, y) measured from the fitted axis.

        Parameters
        ----------
        points : ndarray, shape (n, 3)
            Points in the axis frame.

        Returns
        -------
        ndarray, shape (n, 3)
            A copy with the axis' (x, y) at each z subtracted.
        """
        out = np.array(points, dtype=np.float64)
        out[:, :2] -= self.axis_at(out[:, 2])
        return out

    def centers(self, z: np.ndarray, ply: np.ndarray | int) -> np.ndarray:
        """(x, y) of ply ``ply``'s centre at heights ``z`` (Eq. 4 about the fitted axis).

        Parameters
        ----------
        z : ndarray
            Heights along the axis.
        ply : ndarray of int or int
            Ply indices, broadcast against ``z``.

        Returns
        -------
        ndarray, shape ``z.shape + (2,)``
            The ply-centre points.
        """
        a = self.angle(z, ply)
        return self.axis_at(z) + self.radius * np.stack([np.cos(a), np.sin(a)], axis=-1)


def turning_frame(points: np.ndarray, wavenumber: float, phase: float = 0.0) -> np.ndarray:
    """(x, y) of axis-frame points in the frame turning with the plies (angle k z + phase).

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        Points in the axis frame.
    wavenumber : float
        k, radians per unit length.
    phase : float
        The frame's angle at z = 0.

    Returns
    -------
    ndarray, shape (n, 2)
        The points' (x, y) turned back by k z + phase.
    """
    a = -(wavenumber * points[:, 2] + phase)
    c, s = np.cos(a), np.sin(a)
    return np.stack([c * points[:, 0] - s * points[:, 1], s * points[:, 0] + c * points[:, 1]], axis=1)


# -- the periodogram ------------------------------------------------------------------------
@dataclass(frozen=True)
class _Slabs:
    z: np.ndarray
    radius_weight: float
    sums: dict


def _slab_sums(points: np.ndarray, length: float, harmonics: range, kmax: float) -> _Slabs:
    z = points[:, 2]
    r = np.hypot(points[:, 0], points[:, 1])
    phi = np.arctan2(points[:, 1], points[:, 0])
    n = int(np.clip(np.ceil(0.4 * length * kmax * max(harmonics) / 0.3) + 1, 64, 20000))
    lo = z.min()
    width = (z.max() - lo) / n or 1.0
    idx = np.clip(((z - lo) / width).astype(np.int64), 0, n - 1)
    zc = lo + (np.arange(n) + 0.5) * width
    sums = {}
    for K in harmonics:
        sums[K] = (np.bincount(idx, r * np.cos(K * phi), n) + 1j * np.bincount(idx, r * np.sin(K * phi), n))
    return _Slabs(z=zc, radius_weight=float(r.sum()), sums=sums)


def _czt(x: np.ndarray, m: int, w: complex, a: complex) -> np.ndarray:
    """The chirp z-transform ``X_k = sum_n x_n a^-n w^(n k)``, ``k < m``, by Bluestein's algorithm.

    The same computation as ``scipy.signal.czt`` (``n k = (n^2 + k^2 - (k - n)^2) / 2`` makes
    the sum a convolution, done with FFTs), without loading scipy.signal and scipy.stats.
    """
    n = len(x)
    k = np.arange(max(m, n), dtype=np.float64)
    wk2 = w ** (k ** 2 / 2.0)
    nfft = 1 << (n + m - 2).bit_length()  # a power of two >= n + m - 1
    chirp = np.fft.fft(1.0 / np.concatenate((wk2[n - 1:0:-1], wk2[:m])), nfft)
    y = np.fft.ifft(chirp * np.fft.fft(x * a ** -k[:n] * wk2[:n], nfft))[n - 1:n + m - 1]
    return y * wk2[:m]


def _periodogram(slabs: _Slabs, K: int, ks: np.ndarray) -> np.ndarray:
    """``sum_i s_i e^{-i K k z_i}`` over the slabs at the evenly spaced wavenumbers ``ks``.

    Slabs and wavenumbers both evenly spaced make it a chirp z-transform, so
    it costs O((slabs + ks) log) instead of slabs times ks (which grew with
    the square of the sample's length).
    """
    z0, h = slabs.z[0], slabs.z[1] - slabs.z[0]
    k0, dk = ks[0], (ks[1] - ks[0]) if len(ks) > 1 else 0.0
    out = _czt(slabs.sums[K], len(ks), w=np.exp(-1j * K * dk * h), a=np.exp(1j * K * k0 * h))
    return out * np.exp(-1j * K * ks * z0) / slabs.radius_weight


def _k_step(length: float, K: int) -> float:
    """The wavenumber step of K's search: an eighth of the K-fold pattern's peak width over ``length``."""
    return np.pi / (8.0 * K * length)


def _k_grid(length: float, K: int, kmax: float) -> np.ndarray:
    dk = _k_step(length, K)
    n = int(np.ceil(kmax / dk))
    return np.arange(-n, n + 1) * dk


def _moments(points: np.ndarray, seg: np.ndarray, n_curves: int, ks: np.ndarray, run: int = 1) -> tuple:
    """(mean, slope, vertex counts) of every curve in the frame turning with each of ``ks``
    (:func:`core.fit.kernels.turned_moments`, one pass over the vertices; ``run`` > 1: ``ks`` come
    in runs of that many evenly spaced ones, stepped through by products instead of a sine and
    cosine each)."""
    offsets = np.searchsorted(seg, np.arange(n_curves + 1))
    mean, slope = kernels.turned_moments(offsets, np.ascontiguousarray(points, np.float64),
                                         np.ascontiguousarray(ks, np.float64), run)
    return mean, slope, np.diff(offsets).astype(np.float64)


def _curve_scores(moments: tuple, K: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """(strength, theta_1) of the K-fold pattern of the curves' orbit centres, turning with each k.

    In the frame turning with the true wavenumber every fiber circles a fixed
    ply centre ``c`` at the fiber twist's rate ``q`` (Eq. 2): ``w(z) = c + A e^{iqz}``.
    A curve's mean lies on that centre only when it spans whole turns; a CT
    piece shorter than a turn lies off it by its part of the orbit, up to the
    ply's semi-axis, and where plies overlap that hides the K-fold pattern.
    The curve's slope in z, ``w' = i q (w - c)`` on the orbit, points the way
    back: its orbit centre is ``c = mean + i u slope`` with ``u = 1 / q``. On a
    circular orbit of radius r, a piece spanning the angle 2 D of it has its
    mean r sin(D) / D off the centre, and ``c`` about r D^2 / 15. The fiber
    twist is not known yet, so every k takes the best of ``_ORBIT_RATES``
    (u = 0, the mean itself, among them).

    Each curve then votes for the angle ``K arg c`` with its vertex count
    times its mean's distance from the axis (at a wrong k the means of
    whole fibers collapse towards the axis, which the angles alone would not
    show): ``|sum_f n_f |mean_f| e^{iK arg c_f}| / (scale sum_f n_f)``, with
    ``scale`` the median vertex radius. At u = 0 it is the K-fold pattern of
    the curve means. ``moments`` are :func:`_moments` at the wavenumbers
    scored; the votes take one pass over the curves per rate
    (:func:`core.fit.kernels.centre_votes`).
    """
    mean, slope, n = moments
    strength, theta, _ = kernels.centre_votes(mean, slope, n, K, _ORBIT_RATES * scale)
    return strength / scale, theta


def _harmonics(K: int) -> range:
    """The harmonics whose periodograms propose the wavenumbers a search up to K plies scores."""
    return range(2, max(K, _HARMONICS) + 1)


def _candidates(points: np.ndarray, length: float, harmonics: range, per_harmonic: int = 12) -> np.ndarray:
    """Wavenumbers worth scoring: the highest local peaks of each of ``harmonics``' point periodograms.

    The ply wavenumber is one, whichever K-fold pattern shows it, and a yarn
    whose plies overlap at the axis can show it far more clearly at a
    multiple of K than at K itself (docs/fitting.md, plies). So every trial K
    scores the peaks of all the harmonics, nearly equal ones (within a
    quarter of the finest grid step) taken once.
    """
    kmax = _kmax(points)
    slabs = _slab_sums(points, length, harmonics, kmax)
    found = []
    for K in harmonics:
        ks = _k_grid(length, K, kmax)
        h = np.abs(_periodogram(slabs, K, ks))
        peaks = np.flatnonzero((h >= np.roll(h, 1)) & (h >= np.roll(h, -1)))
        found.append(ks[peaks[np.argsort(h[peaks])[::-1][:per_harmonic]]])
    k = np.sort(np.concatenate(found))
    fine = _k_step(length, max(harmonics))
    return k[np.concatenate([[True], np.diff(k) > 0.25 * fine])]


def _best_k(points: np.ndarray, seg: np.ndarray, n_curves: int, K: int, candidates: np.ndarray,
            length: float, keep: int = 4, moments: tuple | None = None) -> tuple[float, float, float]:
    """(k, theta_1, strength) of the strongest K-fold pattern turning with wavenumber k.

    The orbit-centre score of :func:`_curve_scores` ranks the ``candidates``
    (:func:`_candidates`; ``moments``, their :func:`_moments`, when computed
    once for every trial K), and refines the best ``keep`` of them on K's own
    grid step and then a quarter of it.
    """
    scale = float(np.median(np.hypot(points[:, 0], points[:, 1])))
    dk = _k_step(length, K)
    if moments is None:
        moments = _moments(points, seg, n_curves, candidates)
    first = _curve_scores(moments, K, scale)[0]
    tops = candidates[np.argsort(first)[::-1][:keep]]
    near = (tops[:, None] + dk * np.linspace(-1.0, 1.0, 9)).ravel()
    best = _strongest(points, seg, n_curves, K, near, scale, run=9)
    finer = _strongest(points, seg, n_curves, K, best[0] + dk * np.linspace(-0.25, 0.25, 11), scale, run=11)
    return finer if finer[2] > best[2] else best


def _strongest(points: np.ndarray, seg: np.ndarray, n_curves: int, K: int, ks: np.ndarray,
               scale: float, run: int = 1) -> tuple[float, float, float]:
    """(k, theta_1, strength) at the first of ``ks`` with the strongest score (``run``: see
    :func:`_moments`)."""
    strength, theta = _curve_scores(_moments(points, seg, n_curves, ks, run), K, scale)
    i = int(np.argmax(strength))
    return float(ks[i]), float(theta[i]), float(strength[i])


# trial orbit rates u = 1 / q of _curve_scores, in units of the median vertex radius: fiber pitches
# 2 pi |u| of 4-38 radii either way (Table 2's: 12-28) in steps of 17 %, and u = 0 (a curve's mean)
_ORBIT_RATES = np.concatenate([-np.geomspace(0.6, 6.0, 16)[::-1], [0.0], np.geomspace(0.6, 6.0, 16)])
_HARMONICS = 6  # candidates come from harmonics 2 to this one, or to the largest K tried (_harmonics)
_SEARCH_WINDOW = 1.5  # cm of yarn the (K, k) search looks at; Eq. 5 then uses all of it
_SEARCH_VERTICES = 200_000  # most vertices the search scores (a dense 2 cm scan has a third of it)


def _central(fibers: Curves, length: float) -> tuple[Curves, float]:
    """The fibers cut to the middle ``_SEARCH_WINDOW`` of the yarn (all of it when shorter),
    then thinned to whole curves drawn at random (seed 0) up to ``_SEARCH_VERTICES`` vertices.

    The search's cost grows with the square of the length (finer k grid,
    more slabs), while a window of a few ply turns already pins k to a
    fraction of a percent for the least-squares fit of Eq. 5 to refine. It
    also grows with the vertices (each of some 300 scores of a (K, k) visits
    every vertex); the score is a vertex-weighted mean over curves, which a
    random share of the curves estimates as well.
    """
    if length > _SEARCH_WINDOW:
        keep = np.abs(fibers.points[:, 2]) <= 0.5 * _SEARCH_WINDOW
        counts = np.bincount(fibers.segment_ids()[keep], minlength=len(fibers))
        fibers = Curves(fibers.points[keep], np.concatenate([[0], np.cumsum(counts)]))
        length = _SEARCH_WINDOW
    if fibers.n_points > _SEARCH_VERTICES:
        order = np.random.default_rng(0).permutation(np.flatnonzero(fibers.counts > 0))
        fits = np.cumsum(fibers.counts[order]) <= _SEARCH_VERTICES
        fits[0] = True
        fibers = fibers.select(np.sort(order[fits]))
    return fibers, length


def _kmax(points: np.ndarray) -> float:
    r_med = float(np.median(np.hypot(points[:, 0], points[:, 1])))
    return 2.0 * np.pi / (4.0 * max(r_med, 1e-9))


def estimate_ply_count(fibers: Curves, length: float, max_plies: int = 6) -> tuple[int, dict]:
    """K from the fibers alone: the trial K whose turning K-fold pattern is strongest.

    A K-ply yarn also shows its pattern at multiples of K (weaker, as the ply
    cross-sections smear high harmonics), so when a divisor ``d`` of the best
    trial reaches 60 % of its strength, ``d`` is taken.

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    length : float
        The sample's length along z.
    max_plies : int
        The largest K tried.

    Returns
    -------
    K : int
        The ply count.
    scores : dict of int to float
        The normalised peak strength of each trial K.
    """
    fibers, length = _central(fibers, length)
    pts = fibers.points
    trials = range(2, max_plies + 1)
    candidates = _candidates(pts, length, _harmonics(max_plies))
    seg = fibers.segment_ids()
    moments = _moments(pts, seg, len(fibers), candidates)
    scores = {K: _best_k(pts, seg, len(fibers), K, candidates, length, moments=moments)[2] for K in trials}
    best = max(scores, key=scores.get)
    for d in trials:
        if d < best and best % d == 0 and scores[d] >= 0.6 * scores[best]:
            best = d
            break
    if scores[best] < 0.05:
        raise FitError("no yarn found: the fibers show no ply structure around the axis")
    return best, scores


def _curve_means(xy: np.ndarray, curves: Curves) -> np.ndarray:
    seg = curves.segment_ids()
    n = np.maximum(curves.counts, 1)
    return np.stack([np.bincount(seg, xy[:, i], len(curves)) / n for i in range(2)], axis=1)


def assign_plies(fibers: Curves, helix: PlyHelix) -> np.ndarray:
    """The ply of each curve: the ply centre its vertices lie nearest, on average (Sec. 4.2).

    Fibers stay in one ply, so whole curves are assigned; the mean squared
    distance to a ply's centre line is least for the ply a fiber winds around.

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    helix : PlyHelix
        The ply-centre helix.

    Returns
    -------
    ndarray of int
        Each curve's ply.
    """
    K = helix.plies
    xy = turning_frame(helix.centered(fibers.points), helix.wavenumber, helix.phase)
    means = _curve_means(xy, fibers)
    ang = np.arctan2(means[:, 1], means[:, 0])
    return (np.round(ang / (2.0 * np.pi / K)).astype(np.int64) % K).astype(np.int16)


def _centroid_slabs(helix: PlyHelix, length: float) -> int:
    return int(np.clip(round(length / (min(abs(helix.pitch), 10 * length) / 12.0)), 8, 400))


def _centroid_curves(fibers: Curves, ply: np.ndarray, K: int, length: float, slabs: int) -> Curves:
    seg = fibers.segment_ids()
    pts = fibers.points
    z = pts[:, 2]
    idx = np.clip(((z + 0.5 * length) / length * slabs).astype(np.int64), 0, slabs - 1)
    curves = []
    for i in range(K):
        sel = ply[seg] == i
        key = idx[sel]
        cnt = np.bincount(key, minlength=slabs)
        ok = cnt >= 3
        c = np.stack([np.bincount(key, pts[sel, d], slabs)[ok] / cnt[ok] for d in range(3)], axis=1)
        curves.append(c)
    if any(len(c) < 2 for c in curves):
        raise FitError("no yarn found: a ply has too few fibers to follow")
    return Curves.from_list(curves, ply=np.arange(K))


def estimate_ply_centers(fibers: Curves, length: float, plies: int) -> tuple[Curves, np.ndarray, PlyHelix]:
    """Ply-centre polylines estimated from axis-frame fibers, with the ply of every fiber.

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    length : float
        The sample's length along z.
    plies : int
        K.

    Returns
    -------
    centres : Curves
        Per-slab centroids of each ply's fibers, one curve per ply, usable like
        tracked centres.
    ply_of_curve : ndarray of int
        The ply index of every input curve.
    helix : PlyHelix
        The helix fitted to those centres (Eq. 5).
    """
    window, wlen = _central(fibers, length)
    pts = window.points
    candidates = _candidates(pts, wlen, _harmonics(plies))
    k, phase, strength = _best_k(pts, window.segment_ids(), len(window), plies, candidates, wlen)
    if strength < 0.05:
        raise FitError(f"no yarn found: the fibers show no {plies}-ply structure around the axis")
    helix = PlyHelix(plies, float(np.median(np.hypot(pts[:, 0], pts[:, 1]))), k, phase)
    n_slabs = _centroid_slabs(helix, length)
    for _ in range(3):
        ply = assign_plies(fibers, helix)
        centres = _centroid_curves(fibers, ply, plies, length, n_slabs)
        helix = fit_ply_helix(centres, plies, wavenumber_guess=helix.wavenumber,
                              phase_guess=helix.phase)
    return centres, assign_plies(fibers, helix), helix


def check_helix(fibers: Curves, length: float, hint: PlyHelix) -> PlyHelix | None:
    """A helix fitted to tracked ply centres, checked against the fibers: its phase theirs.

    A tracker that follows ply centres through a damaged cloud reports them
    too close to the axis and behind or ahead in their turn; the radius the
    orbit fit (:mod:`core.fit.orbits`) sets again from the fibers, but a phase
    off by half the angle between two plies gives every fiber to the wrong
    ply or splits plies between two, and no later fit recovers. In the frame
    turning with the tracked wavenumber the fibers' orbit centres show their
    own K-fold pattern (:func:`_curve_scores`); where its phase (of the K
    equivalent ones, the one nearest the tracker's) is more than a quarter
    of the angle between two plies from the tracker's, it replaces the
    tracker's.

    Parameters
    ----------
    fibers : Curves
        Curves in the axis frame.
    length : float
        The sample's length along z.
    hint : PlyHelix
        The helix fitted to the tracked centres (:func:`fit_ply_helix`).

    Returns
    -------
    PlyHelix or None
        The helix, with the fibers' phase where the tracker's is off; None when
        the fibers show no K-fold
        pattern turning with the tracked wavenumber (the tracker's twist is
        not the fibers': estimate the plies from the fibers alone).
    """
    window, wlen = _central(fibers, length)
    pts = window.points
    scale = float(np.median(np.hypot(pts[:, 0], pts[:, 1])))
    K = hint.plies
    ks = hint.wavenumber + _k_step(wlen, K) * np.linspace(-0.5, 0.5, 5)
    k, theta, strength = _strongest(pts, window.segment_ids(), len(window), K, ks, scale, run=5)
    if strength < 0.05:
        return None
    step = 2.0 * np.pi / K
    phase = theta + step * np.round((hint.phase - theta) / step)
    if abs(np.angle(np.exp(1j * (phase - hint.phase)))) <= 0.25 * step:
        return hint   # close enough for every fiber to go to its own ply: the orbit fit refines it
    return PlyHelix(K, hint.radius, hint.wavenumber, float(np.angle(np.exp(1j * phase))), hint.residual,
                    hint.axis)


# -- Eq. 5 ----------------------------------------------------------------------------------
def _unwrapped_angle(c: np.ndarray) -> np.ndarray:
    return np.unwrap(np.arctan2(c[:, 1], c[:, 0]))


def _z_weights(z: np.ndarray) -> np.ndarray:
    """Trapezoid weights of the vertices of one polyline for an integral over z (Eq. 5)."""
    if len(z) < 2:
        return np.ones_like(z)
    d = np.abs(np.diff(z))
    w = np.zeros_like(z)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w + 1e-12


def fit_ply_helix(centers: Curves, plies: int, wavenumber_guess: float | None = None,
                  phase_guess: float | None = None) -> PlyHelix:
    """Least-squares fit of Eq. 5 to ``plies`` ply-centre polylines (axis frame).

    The curves may be in any order and direction and shorter than the yarn;
    each is matched to the ply index its phase in the turning frame implies.
    The integral over z is a trapezoid sum over each curve's vertices. The
    helix turns about a straight axis line fitted with it (the orbit fit,
    :mod:`core.fit.orbits`, adds a bent yarn's bow where it is clear).

    Parameters
    ----------
    centers : Curves
        The ply-centre polylines, in the axis frame.
    plies : int
        K.
    wavenumber_guess : float, optional
        A starting k; by default the length-weighted median of the curves' own
        angular slopes.
    phase_guess : float, optional
        The phase the curves' ply indices are counted from; by default the
        first curve's.

    Returns
    -------
    PlyHelix
        rho, k, theta_1, the axis and the RMS distance between fitted and given centres.

    Raises
    ------
    FitError
        When the number of curves is not ``plies`` or they do not extend along z.
    """
    curves = [c for c in centers if len(c) >= 2]
    if len(curves) != plies:
        raise FitError(f"{len(centers)} ply-centre curves were given but the yarn has {plies} plies")
    if wavenumber_guess is None:
        slopes, weights = [], []
        for c in curves:
            z, a = c[:, 2], _unwrapped_angle(c)
            if np.ptp(z) > 0:
                slopes.append(np.polyfit(z, a, 1)[0])
                weights.append(np.ptp(z))
        if not slopes:
            raise FitError("the ply-centre curves do not extend along the yarn axis")
        order = np.argsort(slopes)
        cw = np.cumsum(np.asarray(weights)[order])
        wavenumber_guess = float(np.asarray(slopes)[order][np.searchsorted(cw, 0.5 * cw[-1])])
    k0 = wavenumber_guess
    psi = np.array([np.angle(np.mean(np.exp(1j * (np.arctan2(c[:, 1], c[:, 0]) - k0 * c[:, 2]))))
                    for c in curves])
    ref = psi[0] if phase_guess is None else phase_guess
    step = 2.0 * np.pi / plies
    idx = np.round(np.angle(np.exp(1j * (psi - ref))) / step).astype(int) % plies
    if len(set(idx.tolist())) != plies:
        idx = np.argsort(np.argsort(np.mod(psi - ref, 2 * np.pi)))
    z = np.concatenate([c[:, 2] for c in curves])
    xy = np.concatenate([c[:, :2] for c in curves])
    w = np.sqrt(np.concatenate([_z_weights(c[:, 2]) for c in curves]))
    offs = np.concatenate([np.full(len(c), step * i) for c, i in zip(curves, idx)])
    rho0 = float(np.median(np.hypot(xy[:, 0], xy[:, 1])))

    def residual(p: np.ndarray) -> np.ndarray:
        rho, k, th, x0, y0, dx, dy = p
        a = k * z + th + offs
        return np.concatenate([w * (x0 + dx * z + rho * np.cos(a) - xy[:, 0]),
                               w * (y0 + dy * z + rho * np.sin(a) - xy[:, 1])])

    sol = least_squares(residual, np.array([rho0, k0, ref, 0.0, 0.0, 0.0, 0.0]), method="lm")
    rho, k, th = sol.x[:3]
    if rho < 0:
        rho, th = -rho, th + np.pi
    if not np.all(np.isfinite(sol.x)):
        raise FitError("the ply-centre fit (Eq. 5) did not converge")
    rms = float(np.sqrt(np.sum(sol.fun ** 2) / np.sum(w ** 2)))
    return PlyHelix(plies, float(rho), float(k), float(np.angle(np.exp(1j * th))), rms,
                    (*(float(v) for v in sol.x[3:]), 0.0, 0.0))
