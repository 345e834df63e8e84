"""A set of polylines in one flat array: fibers of a yarn, or yarn centre curves.

``points`` is ``(N, 3)`` float64, ``offsets`` is ``(n + 1,)`` int64 with
``offsets[0] == 0`` and ``offsets[-1] == N``; curve ``i`` is
``points[offsets[i]:offsets[i + 1]]``. Optional per-curve arrays: ``closed``
(bool; a closed loop, as BCC's negative counts), ``ply`` (int16, -1 when
unknown) and ``kind`` (uint8, :data:`REGULAR` or :data:`HAIR`). Formats read
and write these buffers directly, never a Python list per vertex.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Curves", "CurveStream", "stream_of", "REGULAR", "HAIR", "LOOP", "UNKNOWN"]

#: Fiber kind codes of a curve: a regular fiber, a hair flyaway, a regular fiber that carries
#: at least one loop flyaway (as geometry files label it), and unknown (as PLY stores it).
REGULAR = 0
HAIR = 1
LOOP = 2
UNKNOWN = 255


@dataclass(frozen=True, eq=False)
class Curves:
    points: np.ndarray
    offsets: np.ndarray
    closed: np.ndarray | None = None
    ply: np.ndarray | None = None
    kind: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.ascontiguousarray(self.points, dtype=np.float64).reshape(-1, 3)
        off = np.ascontiguousarray(self.offsets, dtype=np.int64)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "offsets", off)
        if off.ndim != 1 or off.size < 1 or off[0] != 0 or off[-1] != len(pts):
            raise ValueError("offsets must start at 0 and end at the number of points")
        if np.any(np.diff(off) < 0):
            raise ValueError("offsets must be non-decreasing")
        for name, dtype in (("closed", bool), ("ply", np.int16), ("kind", np.uint8)):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.ascontiguousarray(arr, dtype=dtype)
                if arr.shape != (len(off) - 1,):
                    raise ValueError(f"{name} needs one entry per curve")
                object.__setattr__(self, name, arr)

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_list(cls, curves: Iterable[np.ndarray], **per_curve) -> Curves:
        """Curves from one ``(k, 3)`` array per curve.

        Parameters
        ----------
        curves : iterable of ndarray
            The polylines, each reshaped to ``(k, 3)``.
        **per_curve : ndarray
            Per-curve arrays (``closed``, ``ply``, ``kind``).

        Returns
        -------
        Curves
            The curves in one flat buffer.
        """
        arrays = [np.asarray(c, dtype=np.float64).reshape(-1, 3) for c in curves]
        counts = np.array([len(a) for a in arrays], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(counts)])
        points = np.concatenate(arrays) if arrays else np.empty((0, 3))
        return cls(points, offsets, **per_curve)

    @classmethod
    def concat(cls, parts: Sequence[Curves]) -> Curves:
        """The curves of several sets, one after the other.

        Parameters
        ----------
        parts : sequence of Curves
            The sets; a per-curve array is kept only when every part has it.

        Returns
        -------
        Curves
            All their curves, in order.
        """
        parts = list(parts)
        if not parts:
            return cls(np.empty((0, 3)), np.zeros(1, np.int64))
        points = np.concatenate([p.points for p in parts])
        shifts = np.cumsum([0] + [len(p.points) for p in parts[:-1]])
        offsets = np.concatenate([[0]] + [p.offsets[1:] + s for p, s in zip(parts, shifts)])
        extra = {}
        for name in ("closed", "ply", "kind"):
            if all(getattr(p, name) is not None for p in parts):
                extra[name] = np.concatenate([getattr(p, name) for p in parts])
        return cls(points, offsets, **extra)

    # -- access -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.offsets) - 1

    def __getitem__(self, i: int) -> np.ndarray:
        return self.points[self.offsets[i]:self.offsets[i + 1]]

    def __iter__(self) -> Iterator[np.ndarray]:
        for a, b in zip(self.offsets[:-1], self.offsets[1:]):
            yield self.points[a:b]

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def n_points(self) -> int:
        return len(self.points)

    def is_closed(self) -> np.ndarray:
        """Which curves are closed loops.

        Returns
        -------
        ndarray of bool
            One per curve; all False when ``closed`` is not set.
        """
        return self.closed if self.closed is not None else np.zeros(len(self), bool)

    def select(self, mask_or_index: np.ndarray) -> Curves:
        """The curves picked by a boolean mask or an index array, in that order.

        Parameters
        ----------
        mask_or_index : ndarray
            A boolean mask over the curves or an array of curve indices.

        Returns
        -------
        Curves
            The picked curves with their per-curve arrays.
        """
        idx = np.arange(len(self))[mask_or_index]
        counts = self.counts[idx]
        offsets = np.concatenate([[0], np.cumsum(counts)])
        take = np.repeat(self.offsets[idx] - offsets[:-1], counts) + np.arange(offsets[-1])
        extra = {n: getattr(self, n)[idx] for n in ("closed", "ply", "kind")
                 if getattr(self, n) is not None}
        return Curves(self.points[take], offsets, **extra)

    def segment_ids(self) -> np.ndarray:
        """For each point, the index of the curve it belongs to.

        Returns
        -------
        ndarray of int
            One curve index per point.
        """
        return np.repeat(np.arange(len(self)), self.counts)


@dataclass(frozen=True, eq=False)
class CurveStream:
    """Curves whose vertex counts are known up front and whose points arrive in chunks.

    This is how large geometry travels from the generator to the writers
    without ever being held whole: ``counts`` (int64, one per curve, in file
    order) is known first, so headers and exact byte sizes can be written
    before any vertex; ``chunks`` yields ``(k, 3)`` float64 blocks whose
    concatenation is every point of every curve, in order. A chunk may end in
    the middle of a curve. ``chunks`` is a zero-argument callable returning a
    fresh iterator, so a stream can be replayed (for ETags, retries).
    """

    counts: np.ndarray
    chunks: Callable[[], Iterator[np.ndarray]]
    closed: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return int(np.sum(self.counts))

    def __len__(self) -> int:
        return len(self.counts)

    def collect(self) -> Curves:
        """All of it in memory (for tests and small yarns).

        Returns
        -------
        Curves
            Every curve of the stream.
        """
        blocks = list(self.chunks())
        pts = np.concatenate(blocks) if blocks else np.empty((0, 3))
        return Curves(pts, np.concatenate([[0], np.cumsum(self.counts)]), closed=self.closed)


def stream_of(curves: Curves, max_points: int = 1 << 18) -> CurveStream:
    """A :class:`CurveStream` over curves already in memory.

    Parameters
    ----------
    curves : Curves
        The curves.
    max_points : int
        The largest chunk, in points.

    Returns
    -------
    CurveStream
        A replayable stream of the curves' points.
    """

    def chunks() -> Iterator[np.ndarray]:
        for a in range(0, curves.n_points, max_points):
            yield curves.points[a:a + max_points]

    return CurveStream(curves.counts, chunks, curves.closed)
