"""The yarn plan (every global decision of Algorithm 1) and the vertex kernel that streams it.

:func:`plan_yarn` makes the cheap global decisions: per-fiber draws, which
fibers carry loops where, every hair's line, and so every curve's vertex
count. :meth:`YarnPlan.stream` then produces the points in curve order (ply 0
regular fibers, ply 0 hairs, ply 1 regular fibers, ...) in chunks of at most
``max_points``; a long fiber is cut into z-ranges. Every vertex is a pure
function of (seed, ply, fiber, vertex index), so the output is identical
whatever the chunk size, and :func:`generate` is the stream collected.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numba import njit

from core.curves import HAIR, LOOP, REGULAR, Curves, CurveStream
from core.errors import ParameterError
from core.generate.fibers import FiberBase, draw_fibers, fill_z_table, relative_radius
from core.generate.flyaways import (
    HAIR_VERTICES,
    HairPlan,
    LoopPlan,
    apply_loops,
    flyaway_count,
    flyaway_counts,
    hair_points,
    plan_hairs,
    plan_loops,
)
from core.generate.perturb import FIBER_AMPLITUDE, FIBER_EVENT, perturbation
from core.generate.plying import ply_frames, roll
from core.generate.random import STREAM_PERTURB, check_seed, stream_key
from core.model import Sample, YarnParams, sample_steps

__all__ = ["YarnPlan", "plan_yarn", "generate", "fiber_kinds", "DEFAULT_MAX_VERTICES", "DEFAULT_CHUNK"]

DEFAULT_MAX_VERTICES = 4_000_000_000  # ~100 GB of text: a request beyond this is a mistake
IN_MEMORY_MAX_VERTICES = 200_000_000  # generate() holds every point: 4.8 GB
DEFAULT_CHUNK = 1 << 20
NO_FRAMES = np.empty((0, 9))  # piece_points' regular fibers left straight


@njit(cache=True)
def _fill_segments(out, seg_curve, seg_lo, seg_hi, curve_kind, curve_ply, curve_index, seed, n,
                   spacing, fiber_pitch, frequency, ply_pitch, r_min, r_max, b, frames, f_radius,
                   f_cos_theta, f_sin_theta, f_cos_phase, f_sin_phase, m, l_offsets, l_k0, l_peak,
                   l_k1, l_gain, l_r_peak, l_max_span, h_offsets, h_z0, h_z1, h_p0, h_p1, h_r1, h_steps,
                   perturb, rows, j0, k_scale):
    """Write the points of every segment (curve, vertices lo .. hi-1) one after another.

    With ``rows`` (not empty), vertex j of a regular fiber, (x, y, z), is written mapped onto
    its frame instead: ``rows[j - j0, 0:3] + k_scale (x rows[j - j0, 3:6] + y rows[j - j0, 6:9])``
    (see :meth:`YarnPlan.piece_points`).
    """
    bending = len(rows) > 0
    table = np.empty((7, 0))
    t_lo, t_hi = -1, -1
    row = 0
    for s in range(len(seg_curve)):
        c, lo, hi = seg_curve[s], seg_lo[s], seg_hi[s]
        ply = curve_ply[c]
        frame = frames[ply]
        cnt = hi - lo
        if curve_kind[c] == REGULAR:
            if lo != t_lo or hi != t_hi:
                table = np.empty((7, cnt))
                fill_z_table(lo, hi, n, spacing, fiber_pitch, frequency, ply_pitch, table)
                t_lo, t_hi = lo, hi
            f = curve_index[c]
            g = ply * m + f
            base, ct, st = f_radius[g], f_cos_theta[g], f_sin_theta[g]
            cp, sp = f_cos_phase[g], f_sin_phase[g]
            rel = np.empty(cnt)
            for j in range(cnt):
                rel[j] = relative_radius(base, r_min, r_max, table[3, j], table[4, j], cp, sp)
            scale = np.ones(cnt)
            if perturb:
                perturbation(stream_key(seed, STREAM_PERTURB, ply, f), lo, hi, n, FIBER_EVENT,
                             FIBER_AMPLITUDE, scale)
            apply_loops(g, lo, hi, l_offsets, l_k0, l_peak, l_k1, l_gain, l_r_peak, l_max_span, rel,
                        scale)
            for j in range(cnt):
                rr = b * rel[j] * scale[j]
                x = rr * (table[1, j] * ct - table[2, j] * st)
                y = rr * (table[2, j] * ct + table[1, j] * st)
                px, py = roll(frame, x, y, table[5, j], table[6, j])
                if bending:
                    r = rows[lo + j - j0]
                    px, py = px * k_scale, py * k_scale
                    out[row + j, 0] = r[0] + px * r[3] + py * r[6]
                    out[row + j, 1] = r[1] + px * r[4] + py * r[7]
                    out[row + j, 2] = r[2] + px * r[5] + py * r[8]
                else:
                    out[row + j, 0] = px
                    out[row + j, 1] = py
                    out[row + j, 2] = table[0, j]
        else:
            h = curve_index[c]
            gh = h_offsets[ply] + h
            hair_points(seed, ply, h, lo, hi, h_z0[gh], h_z1[gh], h_p0[gh], h_p1[gh], h_r1[gh], h_steps[gh],
                        perturb, frame, ply_pitch, out, row)
        row += cnt


@dataclass(frozen=True, eq=False)
class YarnPlan:
    """Everything decided before the first vertex: per-curve counts, plies, kinds and draws.

    ``counts``, ``ply`` and ``kind`` have one entry per curve in output order;
    ``offsets`` is their running sum. ``stream()`` produces the points.
    """

    params: YarnParams
    sample: Sample
    seed: int
    perturb: bool
    counts: np.ndarray
    offsets: np.ndarray
    ply: np.ndarray
    kind: np.ndarray
    index: np.ndarray
    fibers: FiberBase
    loops: LoopPlan
    hairs: HairPlan
    frames: np.ndarray

    @property
    def n_points(self) -> int:
        return int(self.offsets[-1])

    @property
    def n_loops(self) -> int:
        return self.loops.count

    def segments(self, p0: int, p1: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The pieces of curves that points p0 .. p1-1 (output order, ``p0 < p1``) are made of.

        Parameters
        ----------
        p0, p1 : int
            The point range.

        Returns
        -------
        curves, lo, hi : ndarray of int64
            Per piece, in output order: the curve and its vertex range.
        """
        off = self.offsets
        c0 = int(np.searchsorted(off, p0, side="right")) - 1
        c1 = int(np.searchsorted(off, p1, side="left"))
        curves = np.arange(c0, c1, dtype=np.int64)
        lo = np.maximum(p0 - off[c0:c1], 0)
        hi = np.minimum(p1 - off[c0:c1], self.counts[c0:c1])
        keep = hi > lo
        return curves[keep], lo[keep].astype(np.int64), hi[keep].astype(np.int64)

    def points(self, p0: int, p1: int) -> np.ndarray:
        """Points number p0 .. p1-1 of the yarn (in output order).

        Parameters
        ----------
        p0, p1 : int
            The point range.

        Returns
        -------
        ndarray, shape (p1 - p0, 3)
            The points.
        """
        if p1 <= p0:
            return np.empty((max(p1 - p0, 0), 3))
        return self.piece_points(*self.segments(p0, p1))

    def piece_points(self, curves: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                     frames: tuple[np.ndarray, int, float] | None = None) -> np.ndarray:
        """Vertices ``lo[i] .. hi[i]-1`` of curve ``curves[i]`` for every ``i``, concatenated.

        The pieces need not be in output order nor cover whole curves (a
        renderer asks for the pieces in view only).

        Parameters
        ----------
        curves, lo, hi : ndarray of int
            Per piece: the curve and its vertex range, ``0 <= lo <= hi <= counts[curve]``.
        frames : (rows, j0, scale), optional
            Where the regular fibers' vertices go (a textile's bend, as it is made, saving a
            pass over them): vertex ``j`` of every regular fiber, ``(x, y, z)``, is written as
            ``rows[j - j0, 0:3] + scale (x rows[j - j0, 3:6] + y rows[j - j0, 6:9])``, ``rows``
            (float64, 9 columns) covering every regular piece's range; hairs are left straight.

        Returns
        -------
        ndarray, shape (sum(hi - lo), 3)
            The points.
        """
        curves, lo, hi = (np.asarray(a, np.int64) for a in (curves, lo, hi))
        if len(curves) and ((lo < 0) | (hi < lo) | (hi > self.counts[curves])).any():
            raise ValueError("a piece's vertex range is outside its curve")
        out = np.empty((int((hi - lo).sum()), 3))
        if not len(out):
            return out
        p, s, f, lp, h = self.params, self.sample, self.fibers, self.loops, self.hairs
        _fill_segments(out, curves, lo, hi, self.kind, self.ply.astype(np.int64),
                       self.index, np.uint64(self.seed), s.steps, s.spacing, p.fiber_pitch,
                       p.migration_frequency, p.ply_pitch, p.migration_min, p.migration_max,
                       p.balanced_radius, self.frames, f.radius, f.cos_theta, f.sin_theta,
                       f.cos_phase, f.sin_phase, p.fibers_per_ply, lp.offsets, lp.k0, lp.peak,
                       lp.k1, lp.gain, lp.r_peak, lp.max_span, h.ply_offsets, h.z_start, h.z_end,
                       h.phi_start, h.phi_end, h.r_end, h.steps, self.perturb,
                       *(frames if frames is not None else (NO_FRAMES, 0, 1.0)))
        return out

    def stream(self, max_points: int = DEFAULT_CHUNK) -> CurveStream:
        """The yarn as a :class:`~core.curves.CurveStream` of chunks of at most ``max_points``.

        Parameters
        ----------
        max_points : int
            The largest chunk.

        Returns
        -------
        CurveStream
            The yarn, replayable.

        Raises
        ------
        ParameterError
            When ``max_points`` is not a positive integer.
        """
        if not isinstance(max_points, (int, np.integer)) or max_points < 1:
            raise ParameterError(f"max_points must be a positive integer, got {max_points!r}")
        total, step = self.n_points, int(max_points)

        def chunks() -> Iterator[np.ndarray]:
            for p0 in range(0, total, step):
                yield self.points(p0, min(p0 + step, total))

        return CurveStream(self.counts, chunks)

    def collect(self) -> Curves:
        """The whole yarn in memory, with ``ply`` and ``kind`` per curve.

        Returns
        -------
        Curves
            Every curve of the yarn.
        """
        return Curves(self.points(0, self.n_points), self.offsets, ply=self.ply, kind=self.kind)


def vertex_bound(params: YarnParams, sample: Sample, hair_vertices: int = HAIR_VERTICES) -> int:
    """Most vertices a straight yarn of ``params`` on ``sample`` can have, known before planning
    (:func:`vertex_bounds` of its length).

    K (m n + hairs x 101): every regular fiber has n vertices, every hair at most
    101 (it is clipped at the sample's ends); loops bend regular fibers and add none.
    Hairs sampled by the spacing (``hair_spacing`` of :func:`plan_yarn`) have no such bound
    before they are drawn; ``hair_vertices=2`` (every hair keeps at least 2) makes the count
    a bound from below, the refusal of a yarn certain to be too large.

    Parameters
    ----------
    params : YarnParams
        The yarn.
    sample : Sample
        Its length and spacing.
    hair_vertices : int
        The vertices counted per hair.

    Returns
    -------
    int
        The count.
    """
    return int(vertex_bounds(params, sample.length, sample.spacing, hair_vertices))


def vertex_bounds(params: YarnParams, length, spacing: float,
                  hair_vertices: int = HAIR_VERTICES) -> np.ndarray:
    """:func:`vertex_bound` of straight yarns of ``params`` of each length at ``spacing``:
    ``K (m n + hairs x hair_vertices)``, n of :func:`core.model.sample_steps` and hairs of
    :func:`core.generate.flyaways.flyaway_counts`.

    The lengths are not checked: each is a valid :class:`~core.model.Sample`'s with ``spacing``.

    Parameters
    ----------
    params : YarnParams
        The yarn.
    length : float or ndarray
        The samples' lengths.
    spacing : float
        Their vertex spacing.
    hair_vertices : int
        The vertices counted per hair.

    Returns
    -------
    ndarray of int64
        The count of each length (0-d for a number); at most about 10^15 each, so their sum is
        taken in Python integers.
    """
    hairs = flyaway_counts(params.hair_density, length)
    return params.plies * (params.fibers_per_ply * sample_steps(length, spacing) + hairs * hair_vertices)


def _check_request(params: YarnParams, sample: Sample, max_vertices: int, hair_vertices: int) -> None:
    if not isinstance(params, YarnParams):
        raise ParameterError(f"params must be a YarnParams, got {type(params).__name__}")
    if not isinstance(sample, Sample):
        raise ParameterError(f"sample must be a Sample, got {type(sample).__name__}")
    hairs = flyaway_count(params.hair_density, sample.length)
    expected = vertex_bound(params, sample, hair_vertices)
    if expected > max_vertices:
        raise ParameterError(
            f"this yarn would have up to {expected:.3g} vertices ({params.plies} plies x "
            f"({params.fibers_per_ply} fibers x {sample.steps} vertices + {hairs} hairs)), more "
            f"than the limit of {max_vertices:.3g}; shorten the sample or coarsen the spacing")


def plan_yarn(params: YarnParams, sample: Sample, seed: int = 0,
              max_vertices: int = DEFAULT_MAX_VERTICES, perturb: bool = False,
              hair_spacing: float | None = None, stop: Callable[[], None] | None = None) -> YarnPlan:
    """Plan a straight yarn of ``params`` on ``sample`` (Algorithm 1): counts first, points later.

    ``perturb`` switches on the random radial perturbation of fibers and hairs
    (:mod:`core.generate.perturb`). It is off by default because the yarns the
    authors' generator wrote (``tests/data/*_seed1.txt.gz``) carry none: their
    regular fibers follow Eq. 3 exactly and their hairs are exact lines.

    Parameters
    ----------
    params : YarnParams
        The yarn.
    sample : Sample
        Its length and vertex spacing.
    seed : int
        The seed of every draw.
    max_vertices : int
        The largest yarn planned.
    perturb : bool
        Apply the random radial perturbation.
    hair_spacing : float, optional
        Sample hairs at most this far apart (:func:`core.generate.flyaways.plan_hairs`; what a
        textile asks for); default 101 vertices a hair, as the authors' generator.
    stop : callable, optional
        Called before each ply's loops and hairs are drawn (a kilometre of yarn takes seconds a
        ply); what it raises ends the planning.

    Returns
    -------
    YarnPlan
        Every curve's vertex count; points on demand.

    Raises
    ------
    ParameterError
        For a bad seed or a yarn of more than ``max_vertices`` vertices.
    """
    seed = check_seed(seed)
    _check_request(params, sample, max_vertices, 2 if hair_spacing is not None else HAIR_VERTICES)
    n, m, k = sample.steps, params.fibers_per_ply, params.plies
    fibers = draw_fibers(params, seed)
    loops = plan_loops(params, sample, fibers, seed, stop)
    hairs = plan_hairs(params, sample, seed, hair_spacing, stop)
    per_ply = hairs.ply_offsets[1] - hairs.ply_offsets[0] if k else 0
    counts, ply, kind, index = [], [], [], []
    for i in range(k):
        h = hairs.count[hairs.ply_offsets[i]:hairs.ply_offsets[i + 1]]
        counts += [np.full(m, n, np.int64), h]
        ply.append(np.full(m + per_ply, i, np.int16))
        kind += [np.full(m, REGULAR, np.uint8), np.full(per_ply, HAIR, np.uint8)]
        index += [np.arange(m, dtype=np.int64), np.arange(per_ply, dtype=np.int64)]
    counts = np.concatenate(counts)
    if counts.sum() > max_vertices:
        raise ParameterError(f"this yarn has {int(counts.sum())} vertices, more than the limit of "
                             f"{max_vertices:.3g}; shorten the sample or coarsen the spacing")
    return YarnPlan(params, sample, seed, bool(perturb), counts, np.concatenate([[0], np.cumsum(counts)]),
                    np.concatenate(ply), np.concatenate(kind), np.concatenate(index), fibers,
                    loops, hairs, ply_frames(params))


def generate(params: YarnParams, sample: Sample, seed: int = 0,
             max_vertices: int = IN_MEMORY_MAX_VERTICES, perturb: bool = False,
             hair_spacing: float | None = None) -> Curves:
    """The whole yarn in memory (Algorithm 1), with ``ply`` and ``kind`` per curve.

    Equal, point for point, to ``plan_yarn(params, sample, seed).stream(c).collect()``
    for any chunk size ``c``.

    Parameters
    ----------
    params : YarnParams
        The yarn.
    sample : Sample
        Its length and vertex spacing.
    seed : int
        The seed of every draw.
    max_vertices : int
        The largest yarn generated in memory.
    perturb : bool
        Apply the random radial perturbation.
    hair_spacing : float, optional
        As for :func:`plan_yarn`.

    Returns
    -------
    Curves
        Every curve of the yarn.
    """
    return plan_yarn(params, sample, seed, max_vertices, perturb, hair_spacing).collect()


def fiber_kinds(plan: YarnPlan) -> np.ndarray:
    """Per curve of a straight yarn's plan: REGULAR, HAIR or LOOP, as :mod:`core.curves` codes them.

    Parameters
    ----------
    plan : YarnPlan
        The plan.

    Returns
    -------
    ndarray of uint8
        One code per curve; LOOP is a regular fiber with at least one loop flyaway.
    """
    kinds = np.asarray(plan.kind, np.uint8).copy()
    regular = np.flatnonzero(kinds == REGULAR)
    fiber = plan.ply[regular].astype(np.int64) * plan.params.fibers_per_ply + plan.index[regular]
    off = plan.loops.offsets
    kinds[regular[off[fiber + 1] > off[fiber]]] = LOOP
    return kinds
