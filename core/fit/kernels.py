"""Compiled inner loops of the fit, run on every core: the migration stage (Eqs. 7-8), the orbit
fit, the ply search's turning frames and the density stage's likelihood grid (Eqs. 9-10).

Every kernel works fiber by fiber (numba ``prange``; the likelihood grid
pair by pair): every fiber's sums and its best phase are independent of the
others', so the work splits over the cores without any reduction between
threads, and no array larger than one value per (grid point, fiber), or a
few per vertex, is built. The orbit fit's elimination of its per-fiber
blocks (:func:`orbit_schur`, :func:`orbit_errors`), a few dozen operations
per fiber after a pass over the vertices, runs on one thread. They compute
what the formulations in :mod:`core.fit.migration`, :mod:`core.fit.orbits`,
:mod:`core.fit.plies` and :mod:`core.fit.density` describe, summing over a
fiber's vertices in vertex order (as ``np.bincount`` does). Compiled code is cached next to this file
(``cache=True``), so only the first fit after an install compiles.

The project's programs run them on numba's ``workqueue`` threading layer
(:mod:`core.threads` says why). The workqueue does not take launches from
two threads at once, so launches are serialised by a lock.
"""

from __future__ import annotations

import threading

import numpy as np
from numba import njit, prange

_LAUNCH = threading.Lock()


def grid_errors(offsets, w, r, theta, s, r_mins, phases):
    """Per (R_min, fiber) the error, phase index and R_i of the best phase (:func:`_grid_errors`).

    Parameters
    ----------
    offsets : ndarray of int
        The curves' vertex offsets (:attr:`Curves.offsets`).
    w : ndarray
        Every vertex's weight.
    r : ndarray
        Every vertex's normalised radius.
    theta : ndarray
        Every vertex's fiber angle ``|k| z``.
    s : float
        The migration frequency.
    r_mins : ndarray
        The R_min of the grid.
    phases : ndarray
        The phases theta_i0 of the grid.

    Returns
    -------
    error, phase, radius : ndarray, each (len(r_mins), fibers)
        The least error, the index of its phase and the R_i there.
    """
    with _LAUNCH:
        return _grid_errors(offsets, w, r, theta, float(s), r_mins, phases)


def humps_fit(fiber, hump, allowed, rr, first, c0, c1, min_gain, separable, iterations):
    """Every (phase, fiber)'s R_i, error and hump gains of the loop model at one R_min (:func:`_humps_fit`).

    Parameters
    ----------
    fiber : ndarray, shape (5, phases, fibers)
        The per-fiber sums of :func:`hump_sums`.
    hump : ndarray, shape (8, humps)
        The per-hump sums of :func:`hump_sums`.
    allowed : ndarray of bool
        The humps that may carry a loop.
    rr : ndarray
        Every fiber's weighted sum of ``r^2``.
    first : ndarray of int, shape (phases, fibers)
        Each (phase, fiber)'s first hump slot; its humps run to the next one's.
    c0, c1 : float
        Eq. 3's ``(1 + R_min) / 2`` and ``(1 - R_min) / 2``.
    min_gain : float
        Humps below ``min_gain R_i`` are dropped and R_i solved again.
    separable : float
        A fiber whose R_i keeps less than this share of its weight loses all its humps.
    iterations : int
        Newton iterations.

    Returns
    -------
    error, R : ndarray, shape (phases, fibers)
        The squared error and R_i of every (phase, fiber).
    gain : ndarray
        Every hump's gain ``c_j / R_i``.
    """
    with _LAUNCH:
        return _humps_fit(fiber, hump, allowed, rr, np.ascontiguousarray(first.ravel()), float(c0), float(c1),
                          float(min_gain), float(separable), int(iterations))

__all__ = ["grid_errors", "humps_fit", "hump_sums", "orbit_sums", "orbit_schur", "orbit_errors",
           "orbit_residual", "turned_moments", "centre_votes", "grid_log_likelihood"]


@njit(cache=True, parallel=True)
def _grid_errors(offsets, w, r, theta, s, r_mins, phases):
    """Eq. 8 on a (R_min, phase) grid at one ``s``: per (R_min, fiber) the best phase's error.

    A fiber's radius model at ``(R_min, theta_i0)`` is ``R_i (c0 + c1 cos(s theta + theta_i0))``
    with ``c0, c1 = (1 +- R_min) / 2``; with ``psi = s theta`` it is linear in the
    fiber's ten weighted sums of ``1, cos psi, sin psi`` and their products with
    ``r``, and the best ``R_i >= 0`` is a ratio of two of their quadratic forms.
    Returns ``(error, phase index, R_i)``, each ``(len(r_mins), fibers)``, at the
    phase of least error (the first of equal ones).
    """
    n = len(offsets) - 1
    nr, npk = len(r_mins), len(phases)
    err = np.empty((nr, n))
    arg = np.empty((nr, n), np.int64)
    rad = np.empty((nr, n))
    cp = np.cos(phases)
    sp = np.sin(phases)
    for f in prange(n):
        u = np.empty(npk)
        vv = np.empty(npk)
        ww = np.empty(npk)
        ev = np.empty(npk)
        rq = np.empty(npk)
        g00 = g01 = g02 = g11 = g12 = g22 = 0.0
        h0 = h1 = h2 = rr = 0.0
        for v in range(offsets[f], offsets[f + 1]):
            e = _cis(s * theta[v])
            c = e.real
            si = e.imag
            wv = w[v]
            rv = r[v]
            g00 += wv
            g01 += wv * c
            g02 += wv * si
            g11 += wv * (c * c)
            g12 += wv * (c * si)
            g22 += wv * (si * si)
            h0 += wv * rv
            h1 += wv * (rv * c)
            h2 += wv * (rv * si)
            rr += wv * (rv * rv)
        # per phase, the quadratic forms' parts that do not depend on R_min: with
        # a = (c0, c1 cos, -c1 sin), num = c0 h0 + c1 u and den = c0^2 g00 + c1^2 vv + 2 c0 c1 ww
        for q in range(npk):
            u[q] = cp[q] * h1 - sp[q] * h2
            vv[q] = cp[q] * cp[q] * g11 + sp[q] * sp[q] * g22 - 2.0 * cp[q] * sp[q] * g12
            ww[q] = cp[q] * g01 - sp[q] * g02
        for i in range(nr):
            c0 = 0.5 * (1.0 + r_mins[i])
            c1 = 0.5 * (1.0 - r_mins[i])
            n0 = c0 * h0
            d0 = c0 * c0 * g00
            d1 = c1 * c1
            d2 = 2.0 * c0 * c1
            # every phase's error first (a loop without branches, which the compiler vectorises),
            # then the first of the least
            for q in range(npk):
                num = n0 + c1 * u[q]
                den = max(d0 + d1 * vv[q] + d2 * ww[q], 1e-300)
                radius = max(num / den, 0.0)
                ev[q] = max(rr - 2.0 * radius * num + radius * radius * den, 0.0)
                rq[q] = radius
            bq = 0
            for q in range(1, npk):
                if ev[q] < ev[bq]:
                    bq = q
            err[i, f] = ev[bq]
            arg[i, f] = bq
            rad[i, f] = rq[bq]
    return err, arg, rad


@njit(cache=True, parallel=True)
def _humps_fit(fiber, hump, allowed, rr, first, c0, c1, min_gain, separable, iterations):
    """The loop model's non-negative least squares at one R_min, one (phase, fiber) per task.

    With ``m = c0 + c1 cos psi`` the task's normal equations are ``A R + sum_j B_j c_j = a``
    and ``B_j R + C_j c_j = b_j`` per hump ``j`` (``C_j`` zero where a hump may not carry a
    loop), their coefficients quadratic forms in (c0, c1) of the sums. The method is that of
    :func:`core.fit.migration._solve_humps` (Newton's method on the slope of the error in R_i
    with the active humps eliminated; then the humps below ``min_gain R_i``, or all of a
    fiber's when its R_i keeps less than ``separable`` of its weight, are dropped and R_i
    solved again); then the task's squared error and every hump's gain ``c_j / R_i``.
    """
    P, n = fiber.shape[1], fiber.shape[2]
    N = P * n
    H = hump.shape[1]
    err = np.empty(N)
    R = np.zeros(N)
    gain = np.zeros(H)
    # per-hump scratch, each task on its own humps' slots
    B = np.empty(H)
    C = np.empty(H)
    b = np.empty(H)
    BC = np.zeros(H)
    bC = np.zeros(H)
    free = np.zeros(H)
    ok = np.zeros(H, np.bool_)
    active = np.zeros(H, np.bool_)
    cc = c0 * c0
    cs = 2 * c0 * c1
    ss = c1 * c1
    for t in prange(N):
        q = t // n
        f = t - q * n
        lo = first[t]
        hi = first[t + 1] if t + 1 < N else H
        At = cc * fiber[0, q, f] + cs * fiber[1, q, f] + ss * fiber[2, q, f]
        at = c0 * fiber[3, q, f] + c1 * fiber[4, q, f]
        for j in range(lo, hi):
            B[j] = cc * hump[0, j] + cs * hump[1, j] + ss * hump[2, j]
            C[j] = (cc * hump[3, j] + cs * hump[4, j] + ss * hump[5, j]) * allowed[j]
            b[j] = c0 * hump[6, j] + c1 * hump[7, j]
            ok[j] = C[j] > 0
            if ok[j]:
                BC[j] = B[j] / C[j]
                bC[j] = b[j] / C[j]
        Ap = At if At > 0 else 1.0
        Rt = 0.0
        for _ in range(iterations):
            for j in range(lo, hi):
                active[j] = ok[j]
            S = At
            for _k in range(iterations):
                sbb = 0.0
                sbb2 = 0.0
                for j in range(lo, hi):
                    if active[j]:
                        sbb += BC[j] * B[j]
                        sbb2 += BC[j] * b[j]
                S = At - sbb
                Rt = max((at - sbb2) / (S if S > 0 else 1.0), 0.0)
                same = True
                for j in range(lo, hi):
                    free[j] = bC[j] - Rt * BC[j]
                    now = ok[j] and free[j] > 0
                    if now != active[j]:
                        same = False
                    active[j] = now
                if same:
                    break
            drop = False
            weak = S <= separable * Ap
            for j in range(lo, hi):
                if active[j] and (free[j] < min_gain * Rt or weak):
                    ok[j] = False
                    drop = True
            if not drop:
                break
        R[t] = Rt
        cb = cB = ccC = 0.0
        for j in range(lo, hi):
            c = max(free[j], 0.0) if active[j] else 0.0
            cb += c * b[j]
            cB += c * B[j]
            ccC += c * c * C[j]
            gain[j] = c / max(Rt, 1e-12)
        err[t] = rr[f] - 2 * (Rt * at + cb) + Rt * Rt * At + 2 * Rt * cB + ccC
    return err.reshape(P, n), R.reshape(P, n), gain


def hump_sums(offsets, w, r, theta, lo, hi, s, phases, first, low, humps):
    """The per-fiber and per-hump sums of the loop model at every phase (:func:`_hump_sums`).

    Parameters
    ----------
    offsets : ndarray of int
        The curves' vertex offsets.
    w, r, theta : ndarray
        Every vertex's weight, normalised radius and fiber angle ``|k| z``.
    lo, hi : ndarray
        Every fiber's ``theta`` where its loops' ramps end.
    s : float
        The migration frequency.
    phases : ndarray
        The phases of the grid.
    first, low : ndarray of int
        Per (phase, fiber), its first hump slot and its lowest hump index.
    humps : int
        The number of hump slots.

    Returns
    -------
    fiber : ndarray, shape (5, phases, fibers)
        Per-fiber sums.
    hump : ndarray, shape (8, humps)
        Per-hump sums.
    peak : ndarray
        Each hump's largest ``r``.
    whole : ndarray of bool
        Whether the fiber has vertices on both sides of each hump's centre.
    """
    with _LAUNCH:
        return _hump_sums(offsets, w, r, theta, lo, hi, float(s), phases, first, low, int(humps))


@njit(cache=True, parallel=True)
def _hump_sums(offsets, w, r, theta, lo, hi, s, phases, first, low, humps):
    """Sums of :class:`core.fit.migration.HumpSums`, one (phase, fiber) per task.

    At phase ``phases[q]`` a vertex of fiber ``f`` lies on hump ``j`` (the one
    centred on ``psi = s theta + phases[q] = 2 pi j``); its slot is
    ``first[q, f] + j - low[q, f]``, of ``humps`` in all. ``lo``, ``hi`` are every fiber's ``theta``
    where its loops' ramps end. Returns ``fiber`` (5, phases, fibers): the sums
    of ``w``, ``w cos``, ``w cos^2``, ``w r``, ``w r cos``; ``hump`` (8, humps):
    those of ``w h``, ``w h cos``, ``w h cos^2``, ``w h^2``, ``w h^2 cos``,
    ``w h^2 cos^2``, ``w h r``, ``w h r cos`` (``h`` the ramp of
    :func:`core.fit.migration._loop_ramp`); each hump's largest ``r`` and
    whether the fiber has vertices on both sides of its centre.

    ``cos psi`` and, on a whole hump (``h = cos(d / 2) = |cos(psi / 2)|``), the
    ramp come from every vertex's ``s theta`` and ``s theta / 2`` by the angle
    sum, so a phase costs no sine or cosine but at a ramp cut short by the
    fiber's end.
    """
    n = len(offsets) - 1
    P = len(phases)
    H = humps
    V = len(theta)
    fiber = np.zeros((5, P, n))
    hump = np.zeros((8, H))
    peak = np.full(H, -np.inf)
    below = np.zeros(H, np.bool_)
    above = np.zeros(H, np.bool_)
    two_pi = 2.0 * np.pi
    cos1 = np.empty(V)
    sin1 = np.empty(V)
    cos2 = np.empty(V)
    sin2 = np.empty(V)
    for v in prange(V):
        a = s * theta[v]
        e1 = _cis(a)
        e2 = _cis(0.5 * a)
        cos1[v] = e1.real
        sin1[v] = e1.imag
        cos2[v] = e2.real
        sin2[v] = e2.imag
    for t in prange(P * n):
        q = t // n
        f = t - q * n
        ph = phases[q]
        cp1 = np.cos(ph)
        sp1 = np.sin(ph)
        cp2 = np.cos(0.5 * ph)
        sp2 = np.sin(0.5 * ph)
        base = first[q, f] - low[q, f]
        s1 = sc = scc = sr = src = 0.0
        for v in range(offsets[f], offsets[f + 1]):
            psi = s * theta[v] + ph
            j = np.floor(psi / two_pi + 0.5)
            d = psi - two_pi * j
            to_lo = s * (theta[v] - lo[f])
            to_hi = s * (hi[f] - theta[v])
            width = to_lo - d if d <= 0 else to_hi + d
            if width >= np.pi:
                h = abs(cos2[v] * cp2 - sin2[v] * sp2)
            else:
                h = np.cos(0.5 * np.pi * min(abs(d) / max(width, 1e-12), 1.0))
            k = base + np.int64(j)
            cs = cos1[v] * cp1 - sin1[v] * sp1
            wv = w[v]
            rv = r[v]
            s1 += wv
            sc += wv * cs
            scc += wv * cs * cs
            sr += wv * rv
            src += wv * rv * cs
            wh = wv * h
            whh = wh * h
            hump[0, k] += wh
            hump[1, k] += wh * cs
            hump[2, k] += wh * cs * cs
            hump[3, k] += whh
            hump[4, k] += whh * cs
            hump[5, k] += whh * cs * cs
            hump[6, k] += wh * rv
            hump[7, k] += wh * rv * cs
            if rv > peak[k]:
                peak[k] = rv
            if psi <= two_pi * j:
                below[k] = True
            else:
                above[k] = True
        fiber[0, q, f] = s1
        fiber[1, q, f] = sc
        fiber[2, q, f] = scc
        fiber[3, q, f] = sr
        fiber[4, q, f] = src
    return fiber, hump, peak, below & above


def orbit_sums(offsets, z, w, turn, vertex, k, q):
    """Per-fiber sums of the orbit model at ``(k, q)`` (:func:`_orbit_sums`).

    Parameters
    ----------
    offsets : ndarray of int
        The curves' vertex offsets.
    z : ndarray
        Every vertex's height.
    w : ndarray of complex
        Every vertex's x + i y.
    turn : ndarray of complex
        Every vertex's ply turn ``e^{2 pi i j / K}``.
    vertex : ndarray
        Every vertex's weight.
    k, q : float
        The ply and fiber wavenumbers.

    Returns
    -------
    ndarray of complex, shape (fibers, 32)
        The sums of :meth:`core.fit.orbits._Orbits.solve`.
    """
    with _LAUNCH:
        return _orbit_sums(offsets, z, w, turn, vertex, float(k), float(q))


def orbit_residual(offsets, z, w, turn, vertex, k, q, x, beta):
    """Every vertex's residual and every fiber's weighted squared residual (:func:`_orbit_residual`).

    Parameters
    ----------
    offsets : ndarray of int
        The curves' vertex offsets.
    z, w, turn, vertex : ndarray
        As for :func:`orbit_sums`.
    k, q : float
        The ply and fiber wavenumbers.
    x : ndarray of complex
        The global unknowns (the axis' offset, slope and bow, and the helix).
    beta : ndarray of complex, shape (fibers, 2)
        Every fiber's orbit terms.

    Returns
    -------
    residual : ndarray
        ``|w - model|`` at every vertex.
    per_fiber : ndarray
        The weighted sum of squared residuals of every fiber.
    """
    with _LAUNCH:
        return _orbit_residual(offsets, z, w, turn, vertex, float(k), float(q), x, beta)


def orbit_schur(sums, weight):
    """The orbit fit's per-fiber 2 x 2 blocks eliminated: the global system of the orbit fit.

    Parameters
    ----------
    sums : ndarray of complex, shape (fibers, 32)
        :func:`orbit_sums`.
    weight : ndarray
        Every fiber's weight in the fit.

    Returns
    -------
    inv : ndarray of complex, shape (fibers, 2, 2)
        The inverse of every fiber's orbit Gram block (regularised by 1e-9 of its vertices).
    inv_gd : ndarray of complex, shape (fibers, 2, 4)
        That inverse times the fiber's orbit-global block.
    inv_gw : ndarray of complex, shape (fibers, 2)
        That inverse times the fiber's orbit-data sums.
    system : ndarray of complex, shape (5, 5)
        The Schur complement of the global unknowns with the orbit-mean constraint's row and
        column (its diagonal entry without the slack).
    rhs : ndarray of complex, shape (5,)
        Its right-hand side.

    See :mod:`core.fit.orbits` for the model and its constraint.
    """
    return _orbit_schur(sums, np.ascontiguousarray(weight, np.float64))


def orbit_errors(sums, inv, inv_gd, inv_gw, x, nu):
    """Every fiber's orbit terms and squared error, given the global unknowns (:func:`_orbit_errors`).

    Parameters
    ----------
    sums : ndarray of complex, shape (fibers, 32)
        :func:`orbit_sums`.
    inv, inv_gd, inv_gw : ndarray of complex
        As returned by :func:`orbit_schur`.
    x : ndarray of complex, shape (4,)
        The global unknowns (the axis' offset, slope and bow, and the helix).
    nu : complex
        The orbit-mean constraint's multiplier.

    Returns
    -------
    beta : ndarray of complex, shape (fibers, 2)
        Every fiber's orbit terms.
    per_fiber : ndarray
        Every fiber's squared residual, from its Gram sums.
    """
    return _orbit_errors(sums, inv, inv_gd, inv_gw, np.ascontiguousarray(x, np.complex128), complex(nu))


# the orbit fit's per-fiber sums (:func:`_orbit_sums`): with the orbit columns g (2) and the
# global columns d (_NG: 1, z, z^2, e^{ikz} turn), conj(g0) g1, conj(g_a) d_b (a-major),
# conj(g_a) w, conj(d_a) d_b (a-major), conj(d_a) w, |w|^2
_NG = 4
_GD = 1
_GW = _GD + 2 * _NG
_DD = _GW + 2
_DW = _DD + _NG * _NG
_WW = _DW + _NG
_SUMS = _WW + 1


@njit(cache=True)
def _orbit_schur(sums, weight):
    """Per fiber: the 2 x 2 orbit block's inverse and its products; summed over the fibers (weights
    ``weight``): ``D^H D - D^H G (G^H G)^-1 G^H D`` and its right-hand side, with the row and column
    of the constraint ``sum_f n_f A_f = 0`` (docs: :mod:`core.fit.orbits`)."""
    F = sums.shape[0]
    inv = np.empty((F, 2, 2), np.complex128)
    inv_gd = np.empty((F, 2, _NG), np.complex128)
    inv_gw = np.empty((F, 2), np.complex128)
    dd = np.zeros((_NG, _NG), np.complex128)
    red = np.zeros((_NG, _NG), np.complex128)
    dw = np.zeros(_NG, np.complex128)
    red_w = np.zeros(_NG, np.complex128)
    v = np.zeros(_NG, np.complex128)
    c = 0.0
    gval = 0j
    for f in range(F):
        o = sums[f]
        n = o[_DD].real
        ridge = 1e-9 * max(n, 1.0)
        a00 = n + ridge
        a01 = o[0]
        a10 = np.conj(o[0])
        det = a00 * a00 - a01 * a10
        i00 = a00 / det
        i01 = -a01 / det
        i10 = -a10 / det
        i11 = a00 / det
        inv[f, 0, 0] = i00
        inv[f, 0, 1] = i01
        inv[f, 1, 0] = i10
        inv[f, 1, 1] = i11
        for b in range(_NG):
            inv_gd[f, 0, b] = i00 * o[_GD + b] + i01 * o[_GD + _NG + b]
            inv_gd[f, 1, b] = i10 * o[_GD + b] + i11 * o[_GD + _NG + b]
        inv_gw[f, 0] = i00 * o[_GW] + i01 * o[_GW + 1]
        inv_gw[f, 1] = i10 * o[_GW] + i11 * o[_GW + 1]
        wf = weight[f]
        for a in range(_NG):
            ga0 = np.conj(o[_GD + a])
            ga1 = np.conj(o[_GD + _NG + a])
            dw[a] += wf * o[_DW + a]
            red_w[a] += wf * (ga0 * inv_gw[f, 0] + ga1 * inv_gw[f, 1])
            v[a] += wf * n * inv_gd[f, 0, a]
            for b in range(_NG):
                dd[a, b] += wf * o[_DD + _NG * a + b]
                red[a, b] += wf * (ga0 * inv_gd[f, 0, b] + ga1 * inv_gd[f, 1, b])
        c += wf * n * n * i00.real
        gval += wf * n * inv_gw[f, 0]
    system = np.zeros((_NG + 1, _NG + 1), np.complex128)
    rhs = np.zeros(_NG + 1, np.complex128)
    for a in range(_NG):
        for b in range(_NG):
            system[a, b] = dd[a, b] - red[a, b]
        system[a, _NG] = -np.conj(v[a])
        system[_NG, a] = v[a]
        rhs[a] = dw[a] - red_w[a]
    system[_NG, _NG] = c
    rhs[_NG] = gval
    return inv, inv_gd, inv_gw, system, rhs


@njit(cache=True)
def _orbit_errors(sums, inv, inv_gd, inv_gw, x, nu):
    """Per fiber ``beta = inv_gw - inv_gd x - inv[:, 0] n nu`` and ``|w - G beta - D x|^2`` expanded
    over the Gram sums (``G^H G`` without its ridge)."""
    F = sums.shape[0]
    beta = np.empty((F, 2), np.complex128)
    per = np.empty(F)
    for f in range(F):
        o = sums[f]
        n = o[_DD].real
        for a in range(2):
            gdx = 0j
            for b in range(_NG):
                gdx += inv_gd[f, a, b] * x[b]
            beta[f, a] = inv_gw[f, a] - gdx - inv[f, a, 0] * (n * nu)
        b0 = beta[f, 0]
        b1 = beta[f, 1]
        e = o[_WW].real
        bw = np.conj(b0) * o[_GW] + np.conj(b1) * o[_GW + 1]
        xw = 0j
        gx0 = 0j
        gx1 = 0j
        xdx = 0j
        for a in range(_NG):
            xw += o[_DW + a] * np.conj(x[a])
            gx0 += o[_GD + a] * x[a]
            gx1 += o[_GD + _NG + a] * x[a]
            for b in range(_NG):
                xdx += np.conj(x[a]) * o[_DD + _NG * a + b] * x[b]
        e -= 2.0 * (bw + xw).real
        e += (np.conj(b0) * (n * b0 + o[0] * b1) + np.conj(b1) * (np.conj(o[0]) * b0 + n * b1)).real
        e += 2.0 * (np.conj(b0) * gx0 + np.conj(b1) * gx1).real
        e += xdx.real
        per[f] = e
    return beta, per


@njit(cache=True, inline="always")
def _cis(t):
    """``e^{it}`` of a real ``t``: :func:`_cis_reduced` up to ``|t| = 1e6``, libm's beyond."""
    if abs(t) > 1e6:
        return complex(np.cos(t), np.sin(t))
    return _cis_reduced(t)


@njit(cache=True, inline="always")
def _cis_reduced(t):
    """``e^{it}`` of a real ``|t| <= 1e6``, its sine and cosine from one range reduction (within about 1 ulp).

    ``t = n pi/2 + r`` with ``|r| <= pi/4`` (pi/2 in three parts, Cody and Waite: ``n`` times the
    leading ones is exact for ``|n| < 2^20``), then the minimax polynomials of fdlibm's
    ``__kernel_sin`` and ``__kernel_cos`` on ``r`` and the quadrant ``n mod 4`` by selection, no
    branches, so that a loop of it is vectorised: half the time of libm's separate sine and
    cosine, a fifth in such a loop.
    """
    n = np.floor(t * 0.6366197723675814 + 0.5)
    r = (t - n * 1.57079632673412561417e+00) - n * 6.07710050630396597660e-11
    r = r - n * 2.02226624879595063154e-21
    z = r * r
    s = r + r * z * (-1.66666666666666324348e-01 + z * (8.33333333332248946124e-03 + z * (
        -1.98412698298579493134e-04 + z * (2.75573137070700676789e-06 + z * (
            -2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))))
    c = 1.0 - 0.5 * z + z * z * (4.16666666666666019037e-02 + z * (-1.38888888888741095749e-03 + z * (
        2.48015872894767294178e-05 + z * (-2.75573143513906633035e-07 + z * (
            2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)))))
    m = int(n) & 3
    odd = m & 1
    re = s if odd else c
    im = c if odd else s
    re = -re if (m == 1 or m == 2) else re
    im = -im if m >= 2 else im
    return complex(re, im)


@njit(cache=True, parallel=True)
def _orbit_sums(offsets, z, w, turn, vertex, k, q):
    """The sums of :meth:`core.fit.orbits._Orbits.solve`, one fiber per task.

    With ``g = (e^{i(k+q)z}, e^{i(k-q)z})`` the orbit columns and ``d = (1, z,
    z^2, e^{ikz} turn)`` the global ones, each fiber's vertex-weighted sums
    (weights ``vertex``), laid out as the ``_GD`` ... ``_WW`` offsets say:
    ``conj(g0) g1``, ``conj(g_a) d_b`` (a-major), ``conj(g_a) w``, ``conj(d_a)
    d_b``, ``conj(d_a) w``, ``|w|^2``. Every product is formed from ``e^{ikz}``
    and ``e^{iqz}``, two sines and cosines per vertex, taken first for all
    vertices in one vectorised loop (:func:`_cis_reduced`; :func:`_cis` if an
    angle may exceed its range).
    """
    n = len(offsets) - 1
    out = np.zeros((n, _SUMS), np.complex128)
    V = len(z)
    eks = np.empty(V, np.complex128)
    eqs = np.empty(V, np.complex128)
    top = 0.0
    for v in range(V):
        top = max(top, abs(z[v]))
    if max(abs(k), abs(q)) * top <= 1e6:
        for v in prange(V):
            eks[v] = _cis_reduced(k * z[v])
            eqs[v] = _cis_reduced(q * z[v])
    else:
        for v in prange(V):
            eks[v] = _cis(k * z[v])
            eqs[v] = _cis(q * z[v])
    for f in prange(n):
        s_gg = s_g0 = s_g0z = s_g0zz = s_g0d = s_g1 = s_g1z = s_g1zz = s_g1d = s_g0w = s_g1w = 0j
        s_d = s_zd = s_zzd = s_dw = s_w = s_zw = s_zzw = 0j
        s_m = s_z = s_zz = s_z3 = s_z4 = s_tt = s_ww = 0.0
        for v in range(offsets[f], offsets[f + 1]):
            zv = z[v]
            zz = zv * zv
            m = vertex[v]
            ek = eks[v]
            eq = eqs[v]
            t = turn[v]
            wv = w[v]
            c0 = np.conj(ek * eq) * m  # conj(g0)
            c1 = np.conj(ek) * eq * m  # conj(g1)
            d3 = ek * t
            s_gg += np.conj(eq * eq) * m
            s_g0 += c0
            s_g0z += c0 * zv
            s_g0zz += c0 * zz
            s_g0d += c0 * d3
            s_g1 += c1
            s_g1z += c1 * zv
            s_g1zz += c1 * zz
            s_g1d += c1 * d3
            s_g0w += c0 * wv
            s_g1w += c1 * wv
            md3 = m * d3
            s_d += md3
            s_zd += md3 * zv
            s_zzd += md3 * zz
            s_dw += np.conj(md3) * wv
            s_w += m * wv
            s_zw += (m * zv) * wv
            s_zzw += (m * zz) * wv
            s_m += m
            s_z += m * zv
            s_zz += m * zz
            s_z3 += m * zz * zv
            s_z4 += m * zz * zz
            s_tt += m * (t.real * t.real + t.imag * t.imag)
            s_ww += m * (wv.real * wv.real + wv.imag * wv.imag)
        o = out[f]
        o[0] = s_gg
        o[_GD] = s_g0
        o[_GD + 1] = s_g0z
        o[_GD + 2] = s_g0zz
        o[_GD + 3] = s_g0d
        o[_GD + _NG] = s_g1
        o[_GD + _NG + 1] = s_g1z
        o[_GD + _NG + 2] = s_g1zz
        o[_GD + _NG + 3] = s_g1d
        o[_GW] = s_g0w
        o[_GW + 1] = s_g1w
        # conj(d_a) d_b: the real moments of 1, z, z^2 and their products with d3
        moments = (s_m, s_z, s_zz, s_z3, s_z4)
        with_d3 = (s_d, s_zd, s_zzd)
        for a in range(3):
            for b in range(3):
                o[_DD + _NG * a + b] = moments[a + b]
            o[_DD + _NG * a + 3] = with_d3[a]
            o[_DD + _NG * 3 + a] = np.conj(with_d3[a])
        o[_DD + _NG * 3 + 3] = s_tt
        o[_DW] = s_w
        o[_DW + 1] = s_zw
        o[_DW + 2] = s_zzw
        o[_DW + 3] = s_dw
        o[_WW] = s_ww
    return out


@njit(cache=True, parallel=True)
def _orbit_residual(offsets, z, w, turn, vertex, k, q, x, beta):
    """``|w - model|`` at every vertex and its ``vertex``-weighted sum of squares per fiber.

    The model is ``x0 + x1 z + x2 z^2 + x3 e^{ikz} turn + beta_f0 e^{i(k+q)z} + beta_f1 e^{i(k-q)z}``.
    """
    n = len(offsets) - 1
    res = np.empty(len(z))
    per = np.zeros(n)
    for f in prange(n):
        acc = 0.0
        for v in range(offsets[f], offsets[f + 1]):
            zv = z[v]
            model = (x[0] + x[1] * zv + x[2] * (zv * zv) + x[3] * (_cis(k * zv) * turn[v])
                     + beta[f, 0] * _cis((k + q) * zv) + beta[f, 1] * _cis((k - q) * zv))
            e = abs(w[v] - model)
            res[v] = e
            acc += vertex[v] * e * e
        per[f] = acc
    return res, per


def turned_moments(offsets, points, ks, run=1):
    """Every curve's mean and z slope of ``(x + i y) e^{-ikz}`` at each k of ``ks`` (:func:`_turned_moments`).

    Parameters
    ----------
    offsets : ndarray of int
        The curves' vertex offsets.
    points : ndarray, shape (n, 3)
        The vertices.
    ks : ndarray
        The wavenumbers of the turning frames, in consecutive runs of ``run``
        evenly spaced ones.
    run : int
        The length of those runs (``len(ks)`` a multiple of it); within a run
        ``e^{-i k z}`` steps by the run's spacing instead of being computed anew.

    Returns
    -------
    mean, slope : ndarray of complex, each (len(ks), curves)
        Every curve's mean position in each frame, and the slope of its least-squares line
        in z there (0 for a curve at one height).
    """
    if run < 1 or len(ks) % run:
        raise ValueError(f"{len(ks)} wavenumbers do not form runs of {run}")
    with _LAUNCH:
        return _turned_moments(offsets, points, ks, int(run))


@njit(cache=True, parallel=True)
def _turned_moments(offsets, points, ks, run):
    """Every curve's mean position and z slope in the frame turning with each wavenumber of ``ks``
    (complex x + i y): ``sum w / n`` and ``sum (z - zbar) w / sum (z - zbar)^2``, each
    ``(len(ks), curves)``. ``ks`` holds runs of ``run`` evenly spaced wavenumbers: per vertex
    and run one ``e^{-i k z}`` and one ``e^{-i dk z}``, and the run's other frames by products."""
    n = len(offsets) - 1
    mean = np.zeros((len(ks), n), np.complex128)
    slope = np.zeros((len(ks), n), np.complex128)
    for f in prange(n):
        lo, hi = offsets[f], offsets[f + 1]
        count = max(hi - lo, 1)
        zbar = 0.0
        for v in range(lo, hi):
            zbar += points[v, 2]
        zbar /= count
        szz = 0.0
        for v in range(lo, hi):
            szz += (points[v, 2] - zbar) ** 2
        acc = np.zeros(run, np.complex128)
        acc_z = np.zeros(run, np.complex128)
        for g in range(len(ks) // run):
            k0 = ks[g * run]
            dk = ks[g * run + 1] - k0 if run > 1 else 0.0
            acc[:] = 0j
            acc_z[:] = 0j
            for v in range(lo, hi):
                z = points[v, 2]
                e = complex(points[v, 0], points[v, 1]) * _cis(-k0 * z)
                step = _cis(-dk * z)
                for j in range(run):
                    acc[j] += e
                    acc_z[j] += (z - zbar) * e
                    e *= step
            for j in range(run):
                mean[g * run + j, f] = acc[j] / count
                if szz > 0.0:
                    slope[g * run + j, f] = acc_z[j] / szz
    return mean, slope


def centre_votes(mean, slope, counts, plies, rates):
    """Per wavenumber, the strongest K-fold vote of the curves' orbit centres (:func:`_centre_votes`).

    Parameters
    ----------
    mean, slope : ndarray of complex, each (wavenumbers, curves)
        :func:`turned_moments`.
    counts : ndarray
        Every curve's vertex count.
    plies : int
        K.
    rates : ndarray
        The trial values of ``u = 1 / q``; a curve's centre is ``c = mean + i u slope``.

    Returns
    -------
    strength, phase : ndarray, each (wavenumbers,)
        The largest ``|sum_f n_f |mean_f| (c_f / |c_f|)^K| / sum_f n_f`` over ``rates``, and
        the angle of that sum over K.
    rate : ndarray of int
        The index into ``rates`` where it is reached. Every other rate is tried, then the two
        next to the best of those.
    """
    with _LAUNCH:
        return _centre_votes(mean, slope, np.asarray(counts, np.float64), int(plies),
                             np.asarray(rates, np.float64))


@njit(cache=True)
def _vote_strength(mx, my, sx, sy, weight, plies, u, total):
    """``|sum_f weight_f (c_f / |c_f|)^K| / total`` of the centres ``c_f = mean + i u slope``, and
    its angle over K."""
    ax = 0.0
    ay = 0.0
    for f in range(len(mx)):
        x = mx[f] - u * sy[f]
        y = my[f] + u * sx[f]
        r = np.sqrt(x * x + y * y)
        if r == 0.0:
            continue
        ex, ey = x / r, y / r
        px, py = ex, ey
        for _ in range(plies - 1):
            px, py = px * ex - py * ey, px * ey + py * ex
        ax += weight[f] * px
        ay += weight[f] * py
    return np.sqrt(ax * ax + ay * ay) / total, np.arctan2(ay, ax) / plies


@njit(cache=True, parallel=True)
def _centre_votes(mean, slope, counts, plies, rates):
    """Per wavenumber (row), the best over ``rates`` of the curves' K-fold centre vote, each curve
    weighing its vertex count times its mean's distance from the axis: every other rate first,
    then the two next to the best of those."""
    nk = mean.shape[0]
    nr = len(rates)
    total = max(counts.sum(), 1e-300)
    strength = np.zeros(nk)
    phase = np.zeros(nk)
    best = np.zeros(nk, np.int64)
    for j in prange(nk):
        mx, my = mean[j].real.copy(), mean[j].imag.copy()
        sx, sy = slope[j].real.copy(), slope[j].imag.copy()
        weight = counts * np.sqrt(mx * mx + my * my)
        for a in range(0, nr, 2):
            s, ph = _vote_strength(mx, my, sx, sy, weight, plies, rates[a], total)
            if s > strength[j]:
                strength[j], phase[j], best[j] = s, ph, a
        top = best[j]
        for a in (top - 1, top + 1):  # the two rates next to the best of every other one
            if 0 <= a < nr:
                s, ph = _vote_strength(mx, my, sx, sy, weight, plies, rates[a], total)
                if s > strength[j]:
                    strength[j], phase[j], best[j] = s, ph, a
    return strength, phase, best



def grid_log_likelihood(table, index, frac, W, scales, outliers, top):
    """Per (scale, pair) the log-likelihood of the density stage's grid (:func:`_grid_log_likelihood`).

    Parameters
    ----------
    table : ndarray of float32, shape (pairs, nodes)
        Every (eps, beta) pair's density on an even grid of ``log x``.
    index, frac : ndarray, shape (scales, radii)
        Every radius's grid node at each scale and its share of the way to the next.
    W : ndarray
        Every radius's weight.
    scales : ndarray
        The scales lambda.
    outliers, top : float
        The uniform share mixed in and the top of its range.

    Returns
    -------
    ndarray, shape (scales, pairs)
        The weighted log-likelihoods.
    """
    with _LAUNCH:
        return _grid_log_likelihood(table, index, frac, W, scales, float(outliers), float(top))


@njit(cache=True, parallel=True)
def _grid_log_likelihood(table, index, frac, W, scales, outliers, top):
    """``sum_v W_v log((1 - outliers) d_p(x_av) / scales_a + outliers / top)``, one pair per task.

    ``table[p]`` holds pair ``p``'s density on an even grid of ``log x``;
    radius ``v`` at scale ``a`` lies between its points ``index[a, v]`` and
    the next, a share ``frac[a, v]`` of the way (linear interpolation), as in
    :func:`core.fit.density._grid_log_likelihood`.
    """
    P = table.shape[0]
    S, N = index.shape
    out = np.empty((S, P))
    floor = outliers / top
    for p in prange(P):
        row = table[p]
        for a in range(S):
            g = (1.0 - outliers) / scales[a]
            acc = 0.0
            for v in range(N):
                i = index[a, v]
                f = frac[a, v]
                val = (1.0 - f) * row[i] + f * row[i + 1]
                acc += W[v] * np.log(max(g * val + floor, 1e-300))
            out[a, p] = acc
    return out
