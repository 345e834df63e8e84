"""Flyaway fibers (Section 4.3, Algorithm 1 steps 4-5): loops and hairs (Eq. 11).

Both are planned whole before any vertex is produced (they are few and small):

* **loops** pull out existing regular fibers. Per ply, ``round(rho_loop L)``
  of the candidates are picked uniformly without replacement; the candidates
  are every interior discrete local maximum of the unperturbed radius
  (Eq. 3) of every fiber of the ply. They are found analytically: the radius
  peaks where ``s theta_k + theta_i0 = 2 pi j``, and the discrete maximum is
  the nearest vertex. A loop at vertex k spans ``k0 = k - 10 .. k1 = k + 10``
  (clamped to the fiber), each side widened while the radius keeps falling,
  down to the neighbouring local minimum. Its peak radius is
  ``r1 = mu + std N(0, 1)``, redrawn until ``r1 > 1.05 r_k``; vertex t of the
  span has its x, y scaled by ``1 + (r1 / r_k - 1) sin(pi/2 (t - k0) / (k - k0))``
  on (k0, k], mirrored on (k, k1). Overlapping loops multiply.
* **hairs** are new curves, ``round(rho_hair L)`` per ply. Each draws
  ``z0 ~ U(sample)``, ``phi0 ~ U[0, 2 pi)`` and ``r0, re, ze, pe`` from
  R_hair_min, R_hair_span, z_hair_span, theta_hair_span, and is the straight
  line in (r, z, phi) of Eq. 11 extended back to the ply centre: 101 vertices
  from ``(0, z0 - ze r0/re, phi0 - pe r0/re)`` to ``(r0 + re, z0 + ze, phi0 + pe)``,
  its r optionally perturbed (:mod:`core.generate.perturb`, computed over all
  its vertices). It stops before its first vertex outside the sample's z range;
  a hair left with fewer than 2 vertices is redrawn.

  A yarn bent onto a textile's centre curve (:mod:`core.textile`) asks for
  hairs sampled at its vertex spacing instead (``hair_spacing``): the line gets
  ``ceil(A / spacing)`` steps, ``A`` a bound on its length in yarn space
  (:func:`hair_steps`), so no step is longer than the spacing, as for a regular
  fiber; 101 vertices over a long line would be chords that cut across the
  curve once bent. A line longer than the sample is redrawn then (the line's
  length has a heavy tail, ``r0 / re`` being a ratio of normals, and such a hair
  would be a fiber running the whole yarn).

These draws use numpy generators seeded with ``(seed, ply, 0)`` (loops) and
``(seed, ply, 1)`` (hairs).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba import njit

from core.errors import ParameterError
from core.generate.fibers import TWO_PI, relative_radius_at, z_at
from core.generate.perturb import HAIR_AMPLITUDE, HAIR_EVENT, perturbation
from core.generate.plying import roll
from core.generate.random import STREAM_HAIR_PERTURB, stream_key

__all__ = ["LoopPlan", "HairPlan", "plan_loops", "plan_hairs", "apply_loops", "hair_points", "hair_steps",
           "flyaway_count", "flyaway_counts", "HAIR_VERTICES", "LOOP_HALF_SPAN", "LOOP_MIN_GAIN"]

HAIR_VERTICES = 101
LOOP_HALF_SPAN = 10
LOOP_MIN_GAIN = 1.05
MAX_REDRAW_ROUNDS = 1000
MIN_ACCEPTANCE = 1e-7  # a loop radius accepted less often than this is refused up front


def flyaway_count(density: float, length: float) -> int:
    """round(rho L), rounding halves away from zero as the authors' generator does
    (:func:`flyaway_counts` of one length).

    Parameters
    ----------
    density : float
        rho_loop or rho_hair, per unit length per ply.
    length : float
        The sample's length L.

    Returns
    -------
    int
        Flyaways per ply.
    """
    return int(flyaway_counts(density, length))


def flyaway_counts(density: float, length) -> np.ndarray:
    """round(rho L) of each length L, rounding halves away from zero: ``floor(rho L + 0.5)``.

    Parameters
    ----------
    density : float
        rho_loop or rho_hair, per unit length per ply.
    length : float or ndarray
        The samples' lengths.

    Returns
    -------
    ndarray of int64
        Flyaways per ply of each length (0-d for a number).
    """
    return np.floor(density * np.asarray(length, np.float64) + 0.5).astype(np.int64)


# -- loops ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoopPlan:
    """Every loop of the yarn, sorted by (global fiber, k0).

    ``offsets[g] .. offsets[g + 1]`` are the loops of global fiber ``g``;
    ``k0``, ``peak``, ``k1`` are vertex indices, ``gain = r1 / r_k - 1``,
    ``r_peak`` is the relative radius r_k / b at the peak (unperturbed);
    ``max_span[g]`` is the longest ``k1 - k0`` of fiber ``g``.
    """

    offsets: np.ndarray
    k0: np.ndarray
    peak: np.ndarray
    k1: np.ndarray
    gain: np.ndarray
    r_peak: np.ndarray
    max_span: np.ndarray

    @property
    def count(self) -> int:
        return len(self.k0)


@njit(cache=True)
def _candidate_vertex(j, psi0, dpsi):
    return math.floor((TWO_PI * j - psi0) / dpsi + 0.5)


@njit(cache=True)
def _count_candidates(phases, n, spacing, fiber_pitch, frequency):
    """Per fiber, the first maximum index j and the number of interior discrete maxima.

    The phase of Eq. 3 is psi_k = s theta_k + theta_i0 = psi_0 + k dpsi; dpsi is
    reduced to (-pi, pi] (cos is 2 pi periodic), the maxima are psi = 2 pi j and
    the discrete maximum is the nearest vertex, kept when 1 <= k <= n - 2.
    """
    m = len(phases)
    first = np.zeros(m, np.int64)
    count = np.zeros(m, np.int64)
    dpsi = frequency * TWO_PI * spacing / fiber_pitch
    dpsi -= TWO_PI * math.floor(dpsi / TWO_PI + 0.5)
    if dpsi == 0.0 or n < 3:
        return first, count, dpsi
    for f in range(m):
        psi0 = frequency * TWO_PI * z_at(0, n, spacing) / fiber_pitch + phases[f]
        ja = (psi0 + 0.5 * dpsi) / TWO_PI
        jb = (psi0 + (n - 1.5) * dpsi) / TWO_PI
        lo = math.floor(min(ja, jb)) - 1
        hi = math.ceil(max(ja, jb)) + 1
        while lo <= hi and not 1 <= _candidate_vertex(lo, psi0, dpsi) <= n - 2:
            lo += 1
        while hi >= lo and not 1 <= _candidate_vertex(hi, psi0, dpsi) <= n - 2:
            hi -= 1
        first[f] = lo
        count[f] = max(hi - lo + 1, 0)
    return first, count, dpsi


@njit(cache=True)
def _loop_spans(fibers, js, phases, radii, cos_ph, sin_ph, n, spacing, fiber_pitch, frequency,
                r_min, r_max, dpsi):
    """Peak vertex, span k0 .. k1 and relative peak radius r_k of each chosen loop."""
    c = len(fibers)
    peak = np.empty(c, np.int64)
    k0 = np.empty(c, np.int64)
    k1 = np.empty(c, np.int64)
    r_peak = np.empty(c)
    for i in range(c):
        f = fibers[i]
        psi0 = frequency * TWO_PI * z_at(0, n, spacing) / fiber_pitch + phases[f]
        k = _candidate_vertex(js[i], psi0, dpsi)
        args = (n, spacing, fiber_pitch, frequency, radii[f], r_min, r_max, cos_ph[f], sin_ph[f])
        a = max(k - LOOP_HALF_SPAN, 0)
        r = relative_radius_at(a, *args)
        while a > 0:
            r_next = relative_radius_at(a - 1, *args)
            if not r_next < r:
                break
            a, r = a - 1, r_next
        b = min(k + LOOP_HALF_SPAN, n - 1)
        r = relative_radius_at(b, *args)
        while b < n - 1:
            r_next = relative_radius_at(b + 1, *args)
            if not r_next < r:
                break
            b, r = b + 1, r_next
        peak[i] = k
        k0[i] = a
        k1[i] = b
        r_peak[i] = relative_radius_at(k, *args)
    return peak, k0, k1, r_peak


def _acceptance(mean: float, std: float, threshold: float) -> float:
    """P(mean + std N > threshold)."""
    if std == 0.0:
        return 1.0 if mean > threshold else 0.0
    return 0.5 * math.erfc((threshold - mean) / (std * math.sqrt(2.0)))


def _draw_until(rng: np.random.Generator, mean: float, std: float, accept, size: int,
                what: Callable[[], str]):
    """Normal draws ``mean + std N`` redrawn where ``accept`` fails.

    Rejected entries are redrawn in vectorised rounds of up to 4096 tries
    each (the first accepted try is kept), so an acceptance rate of 1e-6 still
    succeeds; an impossible request raises :class:`ParameterError`, its message ``what()``
    (made only then).
    """
    out = mean + std * rng.standard_normal(size)
    bad = ~accept(out, np.arange(size))
    for r in range(MAX_REDRAW_ROUNDS):
        if not bad.any():
            return out
        idx = np.flatnonzero(bad)
        tries = min(4096, 1 << r)
        cand = mean + std * rng.standard_normal((len(idx), tries))
        ok = accept(cand, idx[:, None])
        first = ok.argmax(axis=1)
        out[idx] = cand[np.arange(len(idx)), first]
        bad[idx] = ~ok.any(axis=1)
    raise ParameterError(what())


def plan_loops(params, sample, fibers, seed: int, stop: Callable[[], None] | None = None) -> LoopPlan:
    """Choose the loops of every ply and their spans and gains (Algorithm 1 step 4).

    Parameters
    ----------
    params : YarnParams
        The yarn.
    sample : Sample
        The sample generated.
    fibers : FiberBase
        The regular fibers' draws (:func:`core.generate.fibers.draw_fibers`).
    seed : int
        The yarn's seed.
    stop : callable, optional
        Called before each ply; what it raises ends the planning.

    Returns
    -------
    LoopPlan
        Every loop, sorted by (global fiber, k0).

    Raises
    ------
    ParameterError
        When loop peaks above 1.05 times the fibers' radius are (almost) never drawn.
    """
    n, m, b = sample.steps, params.fibers_per_ply, params.balanced_radius
    want = flyaway_count(params.loop_density, sample.length)
    per_fiber, k0s, peaks, k1s, gains, r_peaks = [], [], [], [], [], []
    lm = params.loop_max_radius
    for ply in range(params.plies):
        if stop is not None:
            stop()
        sl = slice(ply * m, (ply + 1) * m)
        first, count, dpsi = _count_candidates(fibers.phase[sl], n, sample.spacing,
                                               params.fiber_pitch, params.migration_frequency)
        if params.migration_max == params.migration_min:
            count[:] = 0
        total = int(count.sum())
        k = min(want, total)
        rng = np.random.default_rng([seed, ply, 0])
        chosen = np.sort(rng.choice(total, size=k, replace=False)) if k else np.zeros(0, np.int64)
        starts = np.concatenate([[0], np.cumsum(count)])
        f = np.searchsorted(starts, chosen, side="right") - 1
        js = first[f] + (chosen - starts[f])
        peak, k0, k1, r_rel = _loop_spans(f, js, fibers.phase[sl], fibers.radius[sl],
                                          fibers.cos_phase[sl], fibers.sin_phase[sl], n,
                                          sample.spacing, params.fiber_pitch,
                                          params.migration_frequency, params.migration_min,
                                          params.migration_max, dpsi)
        r_k = b * r_rel
        need = LOOP_MIN_GAIN * r_k
        top = float(need.max()) if k else 0.0

        def what(top=top) -> str:
            return (f"loop_max_radius (mean {lm.mean}, std {lm.std}) almost never exceeds "
                    f"{LOOP_MIN_GAIN} x the radius of the fibers it must pull out (up to {top:.4g} cm)")

        if k and _acceptance(lm.mean, lm.std, top) < MIN_ACCEPTANCE:
            raise ParameterError(what())
        r1 = _draw_until(rng, lm.mean, lm.std, lambda v, i, need=need: v > need[i], k, what)
        per_fiber.append(f + ply * m)
        k0s.append(k0)
        peaks.append(peak)
        k1s.append(k1)
        gains.append(r1 / r_k - 1.0)
        r_peaks.append(r_rel)
    g = np.concatenate(per_fiber).astype(np.int64)
    k0, peak, k1, gain, r_peak = (np.concatenate(a) for a in (k0s, peaks, k1s, gains, r_peaks))
    order = np.lexsort((k0, g))
    g, k0, peak, k1, gain, r_peak = (a[order] for a in (g, k0, peak, k1, gain, r_peak))
    n_fibers = params.plies * m
    offsets = np.concatenate([[0], np.cumsum(np.bincount(g, minlength=n_fibers))]).astype(np.int64)
    max_span = np.zeros(n_fibers, np.int64)
    np.maximum.at(max_span, g, k1 - k0)
    return LoopPlan(offsets, k0.astype(np.int64), peak.astype(np.int64), k1.astype(np.int64),
                    gain.astype(np.float64), r_peak.astype(np.float64), max_span)


@njit(cache=True)
def apply_loops(g, lo, hi, offsets, k0s, peaks, k1s, gains, r_peaks, max_span, rel, scale):
    """Multiply ``scale[0 : hi - lo]`` (vertices lo .. hi-1 of fiber g) by its loops' sine ramps.

    Each loop pulls a vertex out by ``1 + gain sin(...)``; overlapping loops
    multiply, as in the authors' generator, but a vertex is never pulled
    beyond the largest peak radius r1 of the loops covering it. Where a span
    reaches past the hump of its peak (a migration period shorter than the
    span, or a coarse vertex spacing) this cap keeps fibers from being thrown
    far out; within the hump ``r_t <= r_k`` and a single loop never reaches
    the cap, so the authors' ramp is unchanged there.

    Parameters
    ----------
    g : int
        The global fiber.
    lo, hi : int
        The vertex range.
    offsets, k0s, peaks, k1s, gains, r_peaks, max_span : ndarray
        The fields of a :class:`LoopPlan`.
    rel : ndarray
        The unperturbed relative radii of the vertices.
    scale : ndarray
        Multiplied in place.
    """
    a, b = offsets[g], offsets[g + 1]
    if a == b:
        return
    cnt = hi - lo
    factor = np.ones(cnt)
    top = np.zeros(cnt)
    # the first loop that can reach vertex lo: k0 >= lo - max_span[g], by bisection (not
    # np.searchsorted, whose implementation would load numba.np.arraymath with the cached kernel)
    i, j, first_k0 = a, b, lo - max_span[g]
    while i < j:
        mid = (i + j) // 2
        if k0s[mid] < first_k0:
            i = mid + 1
        else:
            j = mid
    while i < b and k0s[i] < hi:
        k0, k, k1, gain = k0s[i], peaks[i], k1s[i], gains[i]
        r1 = (1.0 + gain) * r_peaks[i]
        for t in range(max(k0 + 1, lo), min(k1, hi)):
            if t <= k:
                s = math.sin(0.5 * math.pi * (t - k0) / (k - k0))
            else:
                s = math.sin(0.5 * math.pi * (k1 - t) / (k1 - k))
            factor[t - lo] *= 1.0 + gain * s
            top[t - lo] = max(top[t - lo], r1)
        i += 1
    for j in range(cnt):
        if factor[j] != 1.0:
            f = factor[j]
            if rel[j] * f > top[j]:
                f = top[j] / rel[j]
            scale[j] *= f


# -- hairs ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class HairPlan:
    """Every hair of the yarn, ply after ply (``ply_offsets``), as the line of Eq. 11.

    Per hair: ``z_start``, ``z_end``, ``phi_start``, ``phi_end``, ``r_end``
    (= r0 + re, the radius of the line's last vertex before perturbation),
    ``steps`` (the line's vertices less one: 100, or by the spacing) and
    ``count``, the vertices kept.
    """

    ply_offsets: np.ndarray
    z_start: np.ndarray
    z_end: np.ndarray
    phi_start: np.ndarray
    phi_end: np.ndarray
    r_end: np.ndarray
    steps: np.ndarray
    count: np.ndarray

    @property
    def total(self) -> int:
        return len(self.count)


@njit(cache=True)
def hair_z(z_start, z_end, i, steps):
    """z of vertex i of a hair of ``steps`` steps: linear from z_start (i = 0) to z_end (i = steps)."""
    return z_start + (i / steps) * (z_end - z_start)


@njit(cache=True)
def _kept_vertices(z_start, z_end, steps, z_lo, z_hi):
    """Vertices before the first one outside [z_lo, z_hi], for each hair.

    z is monotonic in the vertex index (each rounding step of :func:`hair_z` is), so a hair
    whose first and last vertices are inside keeps all of them.
    """
    out = np.empty(len(z_start), np.int64)
    for h in range(len(z_start)):
        last = steps[h]
        if (z_lo <= hair_z(z_start[h], z_end[h], 0, last) <= z_hi
                and z_lo <= hair_z(z_start[h], z_end[h], last, last) <= z_hi):
            out[h] = last + 1
            continue
        i = 0
        while i <= last and z_lo <= hair_z(z_start[h], z_end[h], i, last) <= z_hi:
            i += 1
        out[h] = i
    return out


def hair_steps(params, z_start, z_end, phi_start, phi_end, r_end, spacing: float) -> np.ndarray:
    """Steps that sample each hair's line at most ``spacing`` apart: ``ceil(A / spacing)``, at least 1.

    ``A`` bounds the line's length in yarn space: with the ply rotation
    ``omega = 2 pi z / alpha_ply``, a step moves z by ``dz`` and (X, Y) by at most
    ``|d omega| (R_ply / 2 + g |r|) + g (|dr| + |r| |d phi|)``, ``g = max(e_X, e_Y) / b``
    the ply's largest stretch (:func:`core.generate.plying.ply_frames`), ``|r| <= |r_end|``.

    Parameters
    ----------
    params : YarnParams
        The yarn.
    z_start, z_end, phi_start, phi_end, r_end : ndarray
        The hairs' lines (:class:`HairPlan`).
    spacing : float
        The largest step.

    Returns
    -------
    steps : ndarray of int64
        Per hair; 0 where the line is not finite.
    length : ndarray of float
        The bound ``A``.
    """
    g = max(params.ellipse_x, params.ellipse_y) / params.balanced_radius
    dz = z_end - z_start
    r = np.abs(r_end)
    with np.errstate(invalid="ignore", over="ignore"):
        lateral = (np.abs(2.0 * math.pi * dz / params.ply_pitch) * (0.5 * params.ply_radius + g * r)
                   + g * r * (1.0 + np.abs(phi_end - phi_start)))
        length = np.hypot(dz, lateral)
    ok = np.isfinite(length) & (length < spacing * 2.0 ** 40)
    steps = np.zeros(len(length), np.int64)
    steps[ok] = np.maximum(np.ceil(length[ok] / spacing), 1).astype(np.int64)
    return steps, np.where(ok, length, np.inf)


def plan_hairs(params, sample, seed: int, hair_spacing: float | None = None,
               stop: Callable[[], None] | None = None) -> HairPlan:
    """Draw every hair of every ply (Algorithm 1 step 5, Eq. 11), redrawing hairs left too short.

    Parameters
    ----------
    params : YarnParams
        The yarn.
    sample : Sample
        The sample generated.
    seed : int
        The yarn's seed.
    hair_spacing : float, optional
        Sample each hair's line at most this far apart (see the module notes; lines longer
        than the sample are redrawn); default: 101 vertices, as the authors' generator.
    stop : callable, optional
        Called before each ply; what it raises ends the planning.

    Returns
    -------
    HairPlan
        Every hair as the line of Eq. 11.

    Raises
    ------
    ParameterError
        When almost every hair is redrawn (the sample is too short for the hair shape).
    """
    z_lo, z_hi = sample.z_range
    want = flyaway_count(params.hair_density, sample.length)
    names = ("hair_min_radius", "hair_span_radius", "hair_span_z", "hair_span_theta")
    dists = [getattr(params, nm) for nm in names]
    cols = {k: [] for k in ("zs", "ze", "ps", "pe", "re", "st", "n")}
    for ply in range(params.plies):
        if stop is not None:
            stop()
        rng = np.random.default_rng([seed, ply, 1])
        zs = np.empty(want)
        zend = np.empty(want)
        ps = np.empty(want)
        pend = np.empty(want)
        rend = np.empty(want)
        steps = np.full(want, HAIR_VERTICES - 1, np.int64)
        count = np.zeros(want, np.int64)
        todo = np.arange(want)
        for _ in range(MAX_REDRAW_ROUNDS):
            if not len(todo):
                break
            k = len(todo)
            z0 = rng.uniform(z_lo, z_hi, k)
            phi0 = rng.uniform(0.0, 2.0 * math.pi, k)
            r0, re, ze, pe = (d.mean + d.std * rng.standard_normal(k) for d in dists)
            with np.errstate(divide="ignore", invalid="ignore"):
                lead = r0 / re
                zs[todo] = z0 - ze * lead
                ps[todo] = phi0 - pe * lead
            zend[todo] = z0 + ze
            pend[todo] = phi0 + pe
            rend[todo] = r0 + re
            ok = np.isfinite(zs[todo]) & np.isfinite(ps[todo])
            if hair_spacing is not None:
                st, length = hair_steps(params, zs[todo], zend[todo], ps[todo], pend[todo], rend[todo],
                                        hair_spacing)
                steps[todo] = st
                ok &= length <= sample.length
            kept = np.zeros(k, np.int64)
            kept[ok] = _kept_vertices(zs[todo][ok], zend[todo][ok], steps[todo][ok], z_lo, z_hi)
            count[todo] = kept
            todo = todo[kept < 2]
        else:
            raise ParameterError(
                "almost every hair is redrawn: its first two vertices must lie inside the sample "
                f"(length {sample.length}) and hair_span_radius must not be 0; the sample is too "
                "short for hair_span_z and hair_min_radius / hair_span_radius")
        for key, arr in zip(cols, (zs, zend, ps, pend, rend, steps, count)):
            cols[key].append(arr)
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}
    return HairPlan(np.arange(params.plies + 1, dtype=np.int64) * want, cat["zs"], cat["ze"],
                    cat["ps"], cat["pe"], cat["re"], cat["st"].astype(np.int64), cat["n"].astype(np.int64))


@njit(cache=True)
def hair_points(seed, ply, h, lo, hi, z_start, z_end, phi_start, phi_end, r_end, steps, perturb, frame,
                ply_pitch, out, row):
    """Yarn-space points of vertices lo .. hi-1 of hair h of ply ``ply`` (Eq. 11), into out[row:].

    r and z are linear in the vertex index; the angle phi and the ply rotation
    2 pi z / alpha_ply advance by a constant step, applied as a rotation from
    the hair's first vertex (so a hair is always computed from vertex 0 and
    any range of it gives the same numbers).

    Parameters
    ----------
    seed : int
        The yarn's seed.
    ply, h : int
        The ply and the hair's index in it.
    lo, hi : int
        The vertex range.
    z_start, z_end, phi_start, phi_end, r_end : float
        The hair's line (:class:`HairPlan`).
    steps : int
        The line's steps (its vertices less one).
    perturb : bool
        Perturb its radius (:mod:`core.generate.perturb`).
    frame : ndarray, shape (6,)
        The ply's frame (:func:`core.generate.plying.ply_frames`).
    ply_pitch : float
        alpha_ply.
    out : ndarray, shape (N, 3)
        Written in place.
    row : int
        The first row of ``out`` written.
    """
    ratio = np.ones(hi - lo)
    if perturb:
        key = stream_key(seed, STREAM_HAIR_PERTURB, ply, h)
        perturbation(key, lo, hi, steps + 1, HAIR_EVENT, HAIR_AMPLITUDE, ratio)
    d_phi = (phi_end - phi_start) / steps
    om0 = 2.0 * math.pi * z_start / ply_pitch
    d_om = 2.0 * math.pi * (z_end - z_start) / steps / ply_pitch
    cp, sp = math.cos(phi_start), math.sin(phi_start)
    co, so = math.cos(om0), math.sin(om0)
    cdp, sdp = math.cos(d_phi), math.sin(d_phi)
    cdo, sdo = math.cos(d_om), math.sin(d_om)
    for i in range(hi):
        if i >= lo:
            r = (i / steps) * r_end * ratio[i - lo]
            px, py = roll(frame, r * cp, r * sp, co, so)
            out[row, 0] = px
            out[row, 1] = py
            out[row, 2] = hair_z(z_start, z_end, i, steps)
            row += 1
        cp, sp = cp * cdp - sp * sdp, sp * cdp + cp * sdp
        co, so = co * cdo - so * sdo, so * cdo + co * sdo
