"""Populate yarn centre curves with fibers: a straight generated yarn bent onto each curve.

Each yarn centre curve ``c`` of length ``L_c`` gets its own straight yarn
(Algorithm 1, :func:`core.generate.plan_yarn`) of sample length ``L_c``, its
hairs sampled at the vertex spacing (not the authors' 101 vertices, see
:mod:`core.generate.flyaways`), and its own seed (:func:`yarn_seed`, from the
base seed and the curve's own points, :func:`curve_keys`: the same curve gets
the same yarn in any file and at any place in it, and two files populated with
one seed do not repeat each other's fibers curve by curve). A vertex
``(x, y, z)`` of that yarn lands at

    P = C(s) + k_c (x N(s) + y B(s)),   s = z + L_c / 2,

with ``C`` the centre curve at arc length ``s``, ``(T, N, B)`` its
rotation-minimising frame (:mod:`core.textile.frames`) interpolated at ``s``
and ``k_c`` the curve's cross-section scale (1 by default; it scales the
cross-section only, so twist pitches and vertex spacing stay as generated).
On a straight line along z from ``z = -L/2`` this is the generated yarn
itself. The curve is resampled at uniform arc length (step at most
``frame_spacing``) and the frame computed there; ``C`` is interpolated
linearly and ``T``, ``N`` linearly then re-orthonormalised.

Closed curves: a straight yarn does not close (its plies and fibers have
turned by ``2 pi L / alpha`` at the far end, not a whole number of turns),
so every fiber stays an open curve that starts and ends at the seam
``s = 0``: arc lengths are taken modulo ``L_c`` and the first vertex of a
regular fiber (at ``s`` a little below 0) lies just before the seam. The
frame itself closes (its holonomy is spread along the loop). Open curves:
the few vertices beyond an end (``s < 0``) continue along the end's chord
with the end's frame.

The output is fiber curves in yarn-curve order, each yarn's fibers in the
generator's order (ply 0 regular fibers, ply 0 hairs, ply 1, ...); every
vertex is a pure function of (seed, curve, ply, fiber, vertex index), so
the output is the same whatever the chunk size or split into work units
(:mod:`core.textile.units`).

Hairs: the straight yarn's hairs are lines of up to several centimetres (Eq.
11 extended back to the ply centre, ``z`` spanning ``z_e (1 + r_0 / r_e)``);
with 101 vertices their steps reach millimetres, which stay straight in the
straight yarn but, bent onto a curve of a few millimetres' radius, become
chords cutting across the loops. Sampled at the spacing, a hair's step stays
about the spacing however its curve bends.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import pickle
import select
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from pydantic import ValidationError

from core.curves import REGULAR, Curves, CurveStream
from core.errors import FormatError, ParameterError
from core.generate import YarnPlan, plan_yarn, vertex_bounds
from core.generate.fibers import z_at
from core.generate.random import MAX_SEED, check_seed, stream_key
from core.generate.stream import DEFAULT_CHUNK, DEFAULT_MAX_VERTICES, IN_MEMORY_MAX_VERTICES, fiber_kinds
from core.model import Sample, YarnParams
from core.textile.curves import (
    CentreCurves,
    centre_curves,
    check_for_yarn,
    check_spacing,
    ease_bends,
    resample,
)
from core.textile.frames import rotation_minimising_frames

__all__ = ["Textile", "TextilePlan", "Carrier", "make_textile", "plan_textile", "plan_made_textiles",
           "check_chunk", "populate_stream", "populate", "yarn_seed", "yarn_radius",
           "curve_keys", "carrier", "DEFAULT_SPACING", "STREAM_TEXTILE"]

DEFAULT_SPACING = 0.01  # cm, as the authors' generator
STREAM_TEXTILE = 16  # stream id of the per-curve seeds (apart from core.generate.random's 1..4)
FRAME_ROWS = 1 << 17  # regular-fiber vertices whose frames are kept at a time (9.4 MB)
STOP_POLL_S = 0.5  # how often a plan made in several processes calls its ``stop`` while they plan


def yarn_radius(params: YarnParams) -> float:
    """The outer radius of a yarn's plies (cm): ``R_ply + max(e_X, e_Y)`` (hairs not counted).

    Parameters
    ----------
    params : YarnParams
        The yarn.

    Returns
    -------
    float
        The radius.
    """
    return params.ply_radius + max(params.ellipse_x, params.ellipse_y)


def yarn_seed(seed: int, curve_key: int) -> int:
    """The seed of the yarn on a curve: a splitmix64 hash of (seed, the curve's key), in [0, 2^63).

    Parameters
    ----------
    seed : int
        The textile's seed.
    curve_key : int
        The curve's key (:func:`curve_keys`), a 64-bit digest of its points.

    Returns
    -------
    int
        The yarn's seed.
    """
    key = stream_key(np.uint64(check_seed(seed)), np.uint64(STREAM_TEXTILE), np.uint64(curve_key),
                     np.uint64(0))
    return int(key) & MAX_SEED


def curve_keys(centre: CentreCurves) -> np.ndarray:
    """Per centre curve, a 64-bit digest of its points (as float32) and closedness: what seeds its yarn.

    The points are rounded to float32 first, so a curve read again, or computed by another
    build of numpy, keeps its key unless a coordinate moves by more than a float32's rounding.

    Parameters
    ----------
    centre : CentreCurves
        The curves.

    Returns
    -------
    ndarray of uint64
        One key per curve.
    """
    pts = np.ascontiguousarray(centre.curves.points, np.float32)
    off = centre.curves.offsets
    out = np.empty(len(centre), np.uint64)
    for c in range(len(centre)):
        h = hashlib.blake2b(pts[off[c]:off[c + 1]].tobytes(), digest_size=8)
        h.update(b"closed" if centre.closed[c] else b"open")
        out[c] = np.frombuffer(h.digest(), np.uint64)[0]
    return out


@dataclass(frozen=True, eq=False)
class Carrier:
    """A centre curve resampled at uniform arc length with its frames: what a yarn is bent onto.

    ``points``, ``tangent``, ``normal`` are ``(M + 1, 3)`` at arc lengths
    ``j * step``; for a loop row ``M`` repeats row 0 (the frame closes).
    """

    points: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    step: float
    length: float
    closed: bool
    closure: float


def carrier(centre: CentreCurves, c: int, frame_spacing: float, min_radius: float = 0.0) -> Carrier:
    """Resample centre curve ``c`` (step at most ``frame_spacing``), ease its kinks and frame it.

    Parameters
    ----------
    centre : CentreCurves
        The centre curves.
    c : int
        The curve.
    frame_spacing : float
        The largest step.
    min_radius : float
        Bends tighter than this radius are smoothed (:func:`core.textile.curves.ease_bends`):
        the yarn's outer radius, so that no fiber is stretched more than about twice.

    Returns
    -------
    Carrier
        The resampled curve and its rotation-minimising frames.

    Raises
    ------
    FormatError
        When the curve cannot be framed.
    """
    pts, cum, length, closed = centre.curve(c)
    table = resample(pts, cum, length, closed, frame_spacing)
    step = length / (len(table) - 1)
    if closed:
        body = ease_bends(table[:-1], True, step, min_radius)
        table = np.concatenate([body, body[:1]])
    else:
        table = body = ease_bends(table, False, step, min_radius)
    try:
        fr = rotation_minimising_frames(body, closed)
    except ValueError as exc:
        raise FormatError(f"curve {c}: {exc}") from None
    tangent, normal = fr.tangent, fr.normal
    if closed:
        tangent = np.concatenate([tangent, tangent[:1]])
        normal = np.concatenate([normal, normal[:1]])
    return Carrier(table, tangent, normal, step, length, closed, fr.closure)


@njit(cache=True, error_model="numpy")
def _frame_at(s, length, inv_step, closed, cp, ct, cn):
    """C(s), N(s), B(s) (9 floats) of a carrier at arc length s (the module docstring)."""
    m = len(cp) - 1
    if closed:
        s -= math.floor(s / length) * length
    u = s * inv_step
    i = min(max(int(math.floor(u)), 0), m - 1)
    f = u - i
    g = min(max(f, 0.0), 1.0)
    t0 = ct[i, 0] + g * (ct[i + 1, 0] - ct[i, 0])
    t1 = ct[i, 1] + g * (ct[i + 1, 1] - ct[i, 1])
    t2 = ct[i, 2] + g * (ct[i + 1, 2] - ct[i, 2])
    w = 1.0 / math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    t0 *= w
    t1 *= w
    t2 *= w
    n0 = cn[i, 0] + g * (cn[i + 1, 0] - cn[i, 0])
    n1 = cn[i, 1] + g * (cn[i + 1, 1] - cn[i, 1])
    n2 = cn[i, 2] + g * (cn[i + 1, 2] - cn[i, 2])
    d = n0 * t0 + n1 * t1 + n2 * t2
    n0 -= d * t0
    n1 -= d * t1
    n2 -= d * t2
    w = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0 *= w
    n1 *= w
    n2 *= w
    return (cp[i, 0] + f * (cp[i + 1, 0] - cp[i, 0]), cp[i, 1] + f * (cp[i + 1, 1] - cp[i, 1]),
            cp[i, 2] + f * (cp[i + 1, 2] - cp[i, 2]), n0, n1, n2,
            t1 * n2 - t2 * n1, t2 * n0 - t0 * n2, t0 * n1 - t1 * n0)


@njit(cache=True, error_model="numpy")
def _regular_frames(j0, n, spacing, half, length, step, closed, cp, ct, cn, rows):
    """rows[j - j0] = C(s), N(s), B(s) at vertex j of every regular fiber of n vertices (s = z_j +
    half): the regular fibers of a yarn share their z at each vertex, so their frames are
    interpolated once."""
    inv_step = 1.0 / step
    for j in range(len(rows)):
        rows[j, :] = _frame_at(z_at(j0 + j, n, spacing) + half, length, inv_step, closed, cp, ct, cn)


@njit(cache=True, error_model="numpy")
def _bend(pts, seg_curve, seg_lo, seg_hi, curve_kind, half, length, step, closed, cp, ct, cn, scale):
    """pts[k] = C(s) + scale (x N(s) + y B(s)) in place, for pts[k] = (x, y, z), s = z + half, of the
    hairs' pieces; ``pts`` holds the pieces (curve, vertices lo .. hi-1) one after another (the
    regular fibers' were bent as they were made, on the frames of :func:`_regular_frames`)."""
    inv_step = 1.0 / step
    k = 0
    for q in range(len(seg_curve)):
        cnt = seg_hi[q] - seg_lo[q]
        if curve_kind[seg_curve[q]] == REGULAR:
            k += cnt
            continue
        for _ in range(cnt):
            x, y = pts[k, 0] * scale, pts[k, 1] * scale
            p0, p1, p2, n0, n1, n2, b0, b1, b2 = _frame_at(pts[k, 2] + half, length, inv_step, closed,
                                                           cp, ct, cn)
            pts[k, 0] = p0 + x * n0 + y * b0
            pts[k, 1] = p1 + x * n1 + y * b1
            pts[k, 2] = p2 + x * n2 + y * b2
            k += 1


@functools.lru_cache(maxsize=256)
def _params_json(params: YarnParams) -> str:
    """``json.dumps`` of a yarn's parameters (:attr:`Textile.key`'s; the same for equal ones)."""
    return json.dumps(params.model_dump(mode="json"))


@dataclass(frozen=True, eq=False)
class Textile:
    """Yarn centre curves with everything that decides their fibers (checked; nothing generated yet).

    Cheap to build: a work unit's worker builds one and bends only its own
    curves' yarns (:func:`core.textile.units.unit_chunks`). ``key`` is a
    fingerprint of all of it, so a unit planned for another textile is refused.
    """

    centre: CentreCurves
    params: YarnParams
    spacing: float
    frame_spacing: float
    seed: int
    scale: np.ndarray
    perturb: bool
    keys: np.ndarray
    _last: dict = field(default_factory=dict, repr=False)

    def __len__(self) -> int:
        return len(self.centre)

    def __getstate__(self) -> dict:
        """Pickled without the yarn last generated (a worker process makes its own)."""
        return {**self.__dict__, "_last": {}}

    @property
    def key(self) -> str:
        """A hex fingerprint of the curves' lengths and closedness, the settings and the generator."""
        if "key" not in self._last:
            from core.generate import GENERATOR_VERSION

            h = hashlib.sha256()
            for arr in (self.centre.lengths, self.centre.closed, self.scale, self.centre.curves.counts,
                        self.keys):
                h.update(np.ascontiguousarray(arr).tobytes())
            # json.dumps([params, spacing, ...]): the params' text made once per distinct params
            rest = json.dumps([self.spacing, self.frame_spacing, self.seed, self.perturb, GENERATOR_VERSION])
            h.update(f"[{_params_json(self.params)}, {rest[1:]}".encode())
            self._last["key"] = h.hexdigest()[:32]
        return self._last["key"]

    def sample(self, c: int) -> Sample:
        """The straight sample of the yarn on curve ``c``: its length, the spacing.

        Parameters
        ----------
        c : int
            The curve.

        Returns
        -------
        Sample
            The sample.

        Raises
        ------
        ParameterError
            When the curve is too long for one sample.
        """
        return _sample(float(self.centre.lengths[c]), self.spacing, c)

    def vertex_bounds(self, hair_vertices: int = 2) -> np.ndarray:
        """Per curve, :func:`core.generate.vertex_bound` of its yarn (of :meth:`sample`), every
        curve's sample checked.

        Parameters
        ----------
        hair_vertices : int
            The vertices counted per hair (2: the bound from below of a textile's yarns).

        Returns
        -------
        ndarray of int64
            The counts.

        Raises
        ------
        ParameterError
            As :meth:`sample`, for the first curve whose sample it refuses.
        """
        lengths = self.centre.lengths
        if len(lengths):
            # a sample's length is refused outside an interval: if the shortest and the longest
            # curves' samples are valid, every curve's is
            try:
                self.sample(int(np.argmin(lengths)))
                self.sample(int(np.argmax(lengths)))
            except ParameterError:
                for c in range(len(self)):
                    self.sample(c)
        return vertex_bounds(self.params, lengths, self.spacing, hair_vertices)

    def yarn_plan(self, c: int, stop: Callable[[], None] | None = None) -> YarnPlan:
        """The straight yarn (Algorithm 1) that is bent onto curve ``c``.

        Parameters
        ----------
        c : int
            The curve.
        stop : callable, optional
            Called as its loops and hairs are planned (:func:`core.generate.plan_yarn`).

        Returns
        -------
        YarnPlan
            The yarn's plan.
        """
        return plan_yarn(self.params, self.sample(c), yarn_seed(self.seed, int(self.keys[c])),
                         perturb=self.perturb, hair_spacing=self.spacing, stop=stop)

    def yarn(self, c: int) -> tuple[YarnPlan, Carrier]:
        """The yarn plan and carrier of curve ``c`` (the last one asked for is kept).

        Parameters
        ----------
        c : int
            The curve.

        Returns
        -------
        plan : YarnPlan
            The straight yarn.
        carrier : Carrier
            What it is bent onto.
        """
        if self._last.get("curve") != c:
            self._last.update(curve=c, plan=self.yarn_plan(c), rows=np.empty((0, 9)), rows_from=0,
                              carrier=carrier(self.centre, c, self.frame_spacing,
                                              float(self.scale[c]) * yarn_radius(self.params)))
        return self._last["plan"], self._last["carrier"]

    def curve_points(self, c: int, lo: int, hi: int) -> np.ndarray:
        """Vertices ``lo .. hi-1`` of the yarn on curve ``c`` (that yarn's own numbering).

        Parameters
        ----------
        c : int
            The curve.
        lo, hi : int
            The vertex range.

        Returns
        -------
        ndarray, shape (hi - lo, 3)
            The bent vertices.
        """
        plan, car = self.yarn(c)
        if not 0 <= lo <= hi <= plan.n_points:
            raise ParameterError(f"curve {c}: vertices {lo}..{hi} are outside its yarn's {plan.n_points}")
        if hi <= lo:
            return np.empty((0, 3))
        return self._bent(c, *plan.segments(lo, hi))

    def piece_points(self, c: int, fibers: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Vertices ``lo[i] .. hi[i]-1`` of fiber ``fibers[i]`` of curve ``c``'s yarn, bent, concatenated.

        Parameters
        ----------
        c : int
            The curve.
        fibers, lo, hi : ndarray of int
            Per piece: the fiber (that yarn's numbering) and its vertex range.

        Returns
        -------
        ndarray, shape (sum(hi - lo), 3)
            The bent vertices.
        """
        return self._bent(c, *(np.asarray(a, np.int64) for a in (fibers, lo, hi)))

    def _bent(self, c: int, fibers: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """:meth:`piece_points` of int64 arrays: generated, then bent in place."""
        plan, car = self.yarn(c)
        scale = float(self.scale[c])
        j0, rows = self._regular_rows(plan, car, fibers, lo, hi)
        pts = plan.piece_points(fibers, lo, hi, (rows, j0, scale))
        _bend(pts, fibers, lo, hi, plan.kind, 0.5 * car.length, car.length, car.step, car.closed,
              car.points, car.tangent, car.normal, scale)
        return pts

    def _regular_rows(self, plan: YarnPlan, car: Carrier, fibers, lo, hi) -> tuple[int, np.ndarray]:
        """The first vertex and the frames (:func:`_regular_frames`) of a range of regular-fiber
        vertices that covers the pieces' (kept for the next pieces of the same yarn; at most
        :data:`FRAME_ROWS` rows beyond the pieces' own)."""
        regular = plan.kind[fibers] == REGULAR
        if not regular.any():
            return 0, self._last["rows"]
        a, b = int(lo[regular].min()), int(hi[regular].max())
        j0, rows = self._last["rows_from"], self._last["rows"]
        if a < j0 or b > j0 + len(rows):
            n = plan.sample.steps
            j0, rows = a, np.empty((max(b, min(n, a + FRAME_ROWS)) - a, 9))
            _regular_frames(j0, n, plan.sample.spacing, 0.5 * car.length, car.length, car.step, car.closed,
                            car.points, car.tangent, car.normal, rows)
            self._last.update(rows_from=j0, rows=rows)
        return j0, rows


@dataclass(frozen=True, eq=False)
class TextilePlan:
    """Every fiber curve of a populated textile, counted before the first vertex.

    Attributes
    ----------
    textile : Textile
        The centre curves and settings.
    counts, ply, kind, fiber_kind, yarn : (F,) arrays
        Per fiber curve, in output order: vertex count, ply, kind
        (:data:`~core.curves.REGULAR` / :data:`~core.curves.HAIR`), the
        same with the regular fibers that carry a loop marked
        :data:`core.curves.LOOP`, and the centre curve it follows.
    yarn_offsets : (n + 1,) int64
        The first output vertex of each centre curve's yarn (running sum).
    fiber_offsets : (n + 1,) int64
        The first fiber curve of each centre curve's yarn.
    """

    textile: Textile
    counts: np.ndarray
    ply: np.ndarray
    kind: np.ndarray
    fiber_kind: np.ndarray
    yarn: np.ndarray
    yarn_offsets: np.ndarray
    fiber_offsets: np.ndarray

    @property
    def centre(self) -> CentreCurves:
        return self.textile.centre

    @property
    def n_points(self) -> int:
        return int(self.yarn_offsets[-1])

    def __len__(self) -> int:
        return len(self.counts)

    def points(self, p0: int, p1: int) -> np.ndarray:
        """Output vertices ``p0 .. p1-1``.

        Parameters
        ----------
        p0, p1 : int
            The vertex range, in output order.

        Returns
        -------
        ndarray, shape (p1 - p0, 3)
            The vertices.
        """
        p0, p1 = max(0, int(p0)), min(int(p1), self.n_points)
        if p1 <= p0:
            return np.empty((0, 3))
        off = self.yarn_offsets
        c = int(np.searchsorted(off, p0, side="right")) - 1
        parts = []
        while c < len(self.textile) and off[c] < p1:
            lo, hi = max(p0, off[c]) - off[c], min(p1, off[c + 1]) - off[c]
            if hi > lo:
                parts.append(self.textile.curve_points(c, int(lo), int(hi)))
            c += 1
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def stream(self, max_points: int = DEFAULT_CHUNK) -> CurveStream:
        """All fibers as a :class:`~core.curves.CurveStream` of chunks of at most ``max_points``.

        Parameters
        ----------
        max_points : int
            The largest chunk.

        Returns
        -------
        CurveStream
            The fibers, replayable.
        """
        step, total = check_chunk(max_points), self.n_points

        def chunks() -> Iterator[np.ndarray]:
            for p0 in range(0, total, step):
                yield self.points(p0, min(p0 + step, total))

        return CurveStream(self.counts, chunks)

    def collect(self) -> Curves:
        """All fibers in memory, with ``ply`` and ``kind`` per curve.

        Returns
        -------
        Curves
            Every fiber.
        """
        offsets = np.concatenate([[0], np.cumsum(self.counts)]).astype(np.int64)
        return Curves(self.points(0, self.n_points), offsets, ply=self.ply, kind=self.kind)


def check_chunk(max_points) -> int:
    """``max_points`` as an int, refused unless a positive integer.

    Parameters
    ----------
    max_points : int
        The value.

    Returns
    -------
    int
        The value.

    Raises
    ------
    ParameterError
        When it is not a positive integer.
    """
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 1:
        raise ParameterError(f"max_points must be a positive integer, got {max_points!r}")
    return int(max_points)


def _sample(length: float, spacing: float, c: int) -> Sample:
    try:
        return Sample(length=length, spacing=spacing)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise ParameterError(f"curve {c}: sample {err['loc'][0]} {err['msg']} "
                             f"(length {length:.6g}, spacing {spacing:.6g})") from None


def _scales(scale, n: int) -> np.ndarray:
    if scale is None:
        return np.ones(n)
    try:
        arr = np.broadcast_to(np.asarray(scale, np.float64), (n,)).copy()
    except (ValueError, TypeError):
        raise ParameterError(f"scale must be a number or one number per curve ({n})") from None
    bad = ~(np.isfinite(arr) & (arr > 0))
    if bad.any():
        raise ParameterError(f"scale of curve {int(np.argmax(bad))} must be positive and finite, "
                             f"got {arr[bad][0]}")
    return arr


def _too_many(n: int, length: float, spacing: float, how: str, max_vertices: int):
    raise ParameterError(
        f"populating {n} curves ({length:.6g} cm of yarn) at spacing {spacing:g} would make {how} "
        f"vertices, more than the limit of {max_vertices:.3g}; coarsen the spacing or populate fewer curves")


def _yarn_tables(items: list[tuple[Textile, int]], stop: Callable[[], None] | None = None) -> list[tuple]:
    """Per ``(textile, curve)``: the fiber counts, ply, kind, fiber kind and vertex total of its yarn
    (Algorithm 1); ``stop()`` called before each curve and as each one's loops and hairs are planned."""
    out = []
    for textile, c in items:
        if stop is not None:
            stop()
        plan = textile.yarn_plan(c, stop)
        out.append((plan.counts, plan.ply, plan.kind, fiber_kinds(plan), plan.n_points))
    return out


def _all_tables(items: list[tuple[Textile, int]], jobs: int,
                stop: Callable[[], None] | None = None) -> list[tuple]:
    """:func:`_yarn_tables` of every ``(textile, curve)``, item ``i`` in the ``i % jobs``-th of ``jobs``
    processes forked from this one (they inherit the textiles; their tables come back pickled
    through a pipe). Plain ``fork``: this may run in a daemonic pool process, which
    :mod:`multiprocessing` refuses to give children. ``stop()`` is called before each curve, or
    with several processes before they start and every :data:`STOP_POLL_S` while they plan; what
    it raises ends the planning, the processes killed."""
    n = len(items)
    if jobs < 2 or n < 2:
        return _yarn_tables(items, stop)
    if stop is not None:
        stop()
    jobs = min(jobs, n)
    children = []
    for j in range(jobs):
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: plan its curves, send them, exit without cleanup
            os.close(read)
            try:
                try:
                    answer = (True, _yarn_tables(items[j::jobs]))
                except BaseException as exc:
                    answer = (False, exc)
                with os.fdopen(write, "wb") as out:
                    pickle.dump(answer, out, protocol=pickle.HIGHEST_PROTOCOL)
            finally:
                os._exit(0)
        os.close(write)
        children.append((pid, os.fdopen(read, "rb")))
    parts, failure = [], None
    try:
        for pid, fh in children:
            # a child writes its tables once all are made: until its pipe is readable, it plans
            while stop is not None and not select.select([fh], [], [], STOP_POLL_S)[0]:
                stop()
            try:
                ok, value = pickle.load(fh)
            except EOFError:
                ok, value = False, RuntimeError(f"a planning process (pid {pid}) died")
            os.waitpid(pid, 0)
            parts.append(value)
            failure = failure or (None if ok else value)
    finally:
        for k, (pid, fh) in enumerate(children):
            fh.close()
            if k >= len(parts):   # stopped (or failed) before its tables came: not wanted any more
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
    if failure is not None:
        raise failure
    return [parts[c % jobs][c // jobs] for c in range(n)]


def plan_textile(curves: Curves | CentreCurves, params: YarnParams, *, spacing: float = DEFAULT_SPACING,
                 seed: int = 0, closed=None, scale=None, perturb: bool = False,
                 frame_spacing: float | None = None, max_vertices: int = DEFAULT_MAX_VERTICES,
                 jobs: int = 1, stop: Callable[[], None] | None = None) -> TextilePlan:
    """Plan the fibers of every yarn centre curve: counts first, points later.

    Parameters
    ----------
    curves : Curves or CentreCurves
        Yarn centre polylines (evaluate spline control points first, see
        :func:`core.textile.curves.load_centre_curves`).
    params : YarnParams
        The yarn model (Table 1).
    spacing : float
        Vertex spacing along each fiber (cm).
    seed : int
        Base seed; curve ``c``'s yarn uses :func:`yarn_seed` ``(seed, key_c)``, ``key_c`` the digest
        of its points (:func:`curve_keys`).
    closed : bool or (n,) bool, optional
        Which curves are loops; default ``curves.closed``.
    scale : float or (n,) float, optional
        Cross-section scale per curve (default 1).
    perturb : bool
        The generator's radial perturbation (see :func:`core.generate.plan_yarn`).
    frame_spacing : float, optional
        Largest step of the frame table; default ``min(spacing, R_ply / 2)``.
    max_vertices : int
        Refuse a textile of more vertices than this.
    jobs : int
        Processes that plan the yarns (forked from this one; the plan is the same whatever it is).
    stop : callable, optional
        Called before each curve is planned and before each of its plies' loops and hairs (with
        several processes, before they start and every :data:`STOP_POLL_S` seconds while they
        plan): whatever it raises ends the planning and is raised here (a job cancelled
        meanwhile, say).

    Returns
    -------
    TextilePlan
        Every fiber's vertex count; points on demand.

    Raises
    ------
    FormatError
        Degenerate curves (zero length, repeated points, non-finite coordinates).
    ParameterError
        Bad spacing, seed or scale, a curve too long for one sample, or too many vertices.
    """
    textile = make_textile(curves, params, spacing=spacing, seed=seed, closed=closed, scale=scale,
                           perturb=perturb, frame_spacing=frame_spacing)
    return plan_made_textiles([textile], max_vertices=max_vertices, jobs=jobs, stop=stop)[0]


def plan_made_textiles(textiles: list[Textile], *, max_vertices: int = DEFAULT_MAX_VERTICES, jobs: int = 1,
                       stop: Callable[[], None] | None = None) -> list[TextilePlan]:
    """The plan of each textile already checked (:func:`make_textile`; the runs of a textile's yarns,
    say), the yarns of all their curves planned together: ``jobs`` processes share them however
    few curves each textile has.

    Each plan is the one :func:`plan_textile` makes of its curves alone; every textile's
    bound from below is checked before any yarn is planned.

    Parameters
    ----------
    textiles : list of Textile
        The curves and settings of each.
    max_vertices : int
        Refuse a textile (each one) of more vertices than this.
    jobs, stop
        As for :func:`plan_textile`.

    Returns
    -------
    list of TextilePlan
        The plan of each textile, in order.

    Raises
    ------
    ParameterError
        A curve too long for one sample, or a textile of too many vertices.
    """
    for textile in textiles:
        least = sum(textile.vertex_bounds(hair_vertices=2).tolist())
        if least > max_vertices:
            _too_many(len(textile), textile.centre.total_length, textile.spacing, f"at least {least:.3g}",
                      max_vertices)
    tables = _all_tables([(t, c) for t in textiles for c in range(len(t))], jobs, stop)
    plans, first = [], 0
    for textile in textiles:
        n = len(textile)
        plans.append(_textile_plan(textile, tables[first:first + n], max_vertices))
        first += n
    return plans


def _textile_plan(textile: Textile, tables: list[tuple], max_vertices: int) -> TextilePlan:
    """The plan of ``textile`` from its curves' :func:`_yarn_tables`, refused over ``max_vertices``."""
    n = len(textile)
    counts, ply, kind, fiber_kind, totals = zip(*tables)
    yarn_totals = np.array(totals, np.int64)
    if yarn_totals.sum() > max_vertices:
        _too_many(n, textile.centre.total_length, textile.spacing, f"{int(yarn_totals.sum()):.3g}",
                  max_vertices)
    per_yarn = np.array([len(x) for x in counts], np.int64)
    return TextilePlan(
        textile, np.concatenate(counts), np.concatenate(ply), np.concatenate(kind),
        np.concatenate(fiber_kind),
        np.repeat(np.arange(n, dtype=np.int32), per_yarn),
        np.concatenate([[0], np.cumsum(yarn_totals)]).astype(np.int64),
        np.concatenate([[0], np.cumsum(per_yarn)]).astype(np.int64))


def make_textile(curves: Curves | CentreCurves, params: YarnParams, *, spacing: float = DEFAULT_SPACING,
                 seed: int = 0, closed=None, scale=None, perturb: bool = False,
                 frame_spacing: float | None = None) -> Textile:
    """Check the centre curves and settings (see :func:`plan_textile`); generate nothing.

    Parameters
    ----------
    curves : Curves or CentreCurves
        Yarn centre polylines.
    params : YarnParams
        The yarn model.
    spacing, seed, closed, scale, perturb, frame_spacing
        As for :func:`plan_textile`.

    Returns
    -------
    Textile
        The checked curves and settings.
    """
    if not isinstance(params, YarnParams):
        raise ParameterError(f"params must be a YarnParams, got {type(params).__name__}")
    spacing = check_spacing(spacing, "spacing")
    seed = check_seed(seed)
    centre = curves if isinstance(curves, CentreCurves) else centre_curves(curves, closed)
    scales = _scales(scale, len(centre))
    # a textile may be one run of a larger one's yarns: its size is checked by whoever has the whole
    check_for_yarn(centre.curves, centre.closed, scales * yarn_radius(params), kinks=False, whole=False)
    fs = (min(spacing, 0.5 * params.ply_radius) if frame_spacing is None
          else check_spacing(frame_spacing, "frame_spacing"))
    return Textile(centre, params, spacing, fs, seed, scales, bool(perturb), curve_keys(centre))


def populate_stream(curves: Curves | CentreCurves, params: YarnParams, *, spacing: float = DEFAULT_SPACING,
                    seed: int = 0, closed=None, scale=None, perturb: bool = False,
                    frame_spacing: float | None = None, max_points: int = DEFAULT_CHUNK,
                    max_vertices: int = DEFAULT_MAX_VERTICES) -> CurveStream:
    """Every fiber of every yarn curve as a stream (bounded memory; counts known first).

    Parameters
    ----------
    curves : Curves or CentreCurves
        Yarn centre polylines.
    params : YarnParams
        The yarn model.
    spacing, seed, closed, scale, perturb, frame_spacing, max_vertices
        As for :func:`plan_textile`.
    max_points : int
        The largest chunk.

    Returns
    -------
    CurveStream
        Every fiber.
    """
    plan = plan_textile(curves, params, spacing=spacing, seed=seed, closed=closed, scale=scale,
                        perturb=perturb, frame_spacing=frame_spacing, max_vertices=max_vertices)
    return plan.stream(max_points)


def populate(curves: Curves | CentreCurves, params: YarnParams, *, spacing: float = DEFAULT_SPACING,
             seed: int = 0, closed=None, scale=None, perturb: bool = False,
             frame_spacing: float | None = None, max_vertices: int = IN_MEMORY_MAX_VERTICES) -> Curves:
    """Every fiber of every yarn curve in memory, with ``ply`` and ``kind`` (small textiles).

    Equal, point for point, to :func:`populate_stream` collected.

    Parameters
    ----------
    curves : Curves or CentreCurves
        Yarn centre polylines.
    params : YarnParams
        The yarn model.
    spacing, seed, closed, scale, perturb, frame_spacing, max_vertices
        As for :func:`plan_textile`.

    Returns
    -------
    Curves
        Every fiber.
    """
    return plan_textile(curves, params, spacing=spacing, seed=seed, closed=closed, scale=scale,
                        perturb=perturb, frame_spacing=frame_spacing, max_vertices=max_vertices).collect()
