"""Wavefront OBJ polylines: ``v x y z`` vertex lines and one ``l i j k ...`` line per curve.

Written as a comment line, every vertex in curve order, then the ``l`` lines
with consecutive 1-based indices; a closed loop repeats its first index at
the end of its ``l`` line. Reading accepts any OBJ: ``v`` lines (an optional
fourth weight is ignored) and ``l`` lines (plain or negative, relative,
indices) make the curves; every other statement (``f``, ``vn``, ``o``,
comments ...) is skipped. An ``l`` line whose last index equals its first is
read as a closed loop. A file with vertices but no ``l`` line is refused.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from core.curves import Curves
from core.errors import FormatError
from core.formats import _text
from core.formats._io import Pieces

__all__ = ["parse_obj", "ObjEncoder"]

_INDICES_PER_BLOCK = 1 << 16


def _keyword_lines(data: bytes, line_tok: np.ndarray, starts: np.ndarray, word: bytes) -> np.ndarray:
    """Lines whose first token is exactly ``word`` (one byte)."""
    buf = np.frombuffer(data + b" ", np.uint8)
    n_tok = np.diff(line_tok)
    has = np.flatnonzero(n_tok > 0)
    first = starts[line_tok[has]]
    hit = (buf[first] == word[0]) & np.isin(buf[first + 1], np.frombuffer(b" \t\r\n", np.uint8))
    return has[hit]


def parse_obj(data: bytes, name: str = "OBJ file") -> Curves:
    """Parse the ``v`` and ``l`` statements of an OBJ file into curves.

    Parameters
    ----------
    data : bytes
        The file's contents.
    name : str
        What the file is called in error messages.

    Returns
    -------
    Curves
        One curve per ``l`` statement.
    """
    line_tok, vals, kinds, starts = _text.scan(data)
    n_tok = np.diff(line_tok)
    v_lines = _keyword_lines(data, line_tok, starts, b"v")
    l_lines = _keyword_lines(data, line_tok, starts, b"l")
    bad = v_lines[(n_tok[v_lines] != 4) & (n_tok[v_lines] != 5)]
    if len(bad):
        raise FormatError(f"{name}: line {bad[0] + 1}: a 'v' line needs three coordinates")
    t = line_tok[v_lines][:, None] + np.arange(1, 4)
    if len(v_lines) and (kinds[t] == _text.BAD).any():
        i = int(np.argmax((kinds[t] == _text.BAD).any(axis=1)))
        q = int(t[i][np.argmax(kinds[t[i]] == _text.BAD)])
        tok = _text.token_text(data, starts, q)
        raise FormatError(f"{name}: line {v_lines[i] + 1}: not a number: {tok!r}")
    verts = vals[t].reshape(-1, 3)
    bad = ~np.isfinite(verts).all(axis=1)
    if bad.any():
        raise FormatError(f"{name}: line {v_lines[np.argmax(bad)] + 1}: non-finite coordinate")
    if len(l_lines) == 0:
        if len(v_lines):
            raise FormatError(f"{name}: {len(v_lines)} vertices but no polyline ('l') statement")
        return Curves(np.empty((0, 3)), np.zeros(1, np.int64))
    counts = n_tok[l_lines] - 1
    short = np.flatnonzero(counts < 1)
    if len(short):
        raise FormatError(f"{name}: line {l_lines[short[0]] + 1}: an 'l' line needs vertex indices")
    tok = np.repeat(line_tok[l_lines] + 1 - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts) \
        + np.arange(int(counts.sum()))
    if (kinds[tok] != _text.INT).any():
        q = int(tok[np.argmax(kinds[tok] != _text.INT)])
        line = int(np.searchsorted(line_tok, q, side="right") - 1)
        raise FormatError(f"{name}: line {line + 1}: vertex index {_text.token_text(data, starts, q)!r} "
                          "is not an integer")
    idx = vals[tok].astype(np.int64)
    # negative indices count back from the vertices defined before the line
    seen = np.searchsorted(v_lines, l_lines)
    rel = np.repeat(seen, counts)
    idx = np.where(idx < 0, rel + idx, idx - 1)
    out = (idx < 0) | (idx >= np.repeat(seen, counts))
    if out.any():
        q = int(tok[np.argmax(out)])
        line = int(np.searchsorted(line_tok, q, side="right") - 1)
        raise FormatError(f"{name}: line {line + 1}: vertex index {_text.token_text(data, starts, q)} "
                          "refers to no vertex defined before it")
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    closed = (counts >= 3) & (idx[offsets[:-1]] == idx[np.maximum(offsets[1:] - 1, 0)])
    if closed.any():
        keep = np.ones(len(idx), bool)
        keep[offsets[1:][closed] - 1] = False
        idx = idx[keep]
        offsets = np.concatenate([[0], np.cumsum(counts - closed)]).astype(np.int64)
    return Curves(verts[idx], offsets, closed=closed if closed.any() else None)


class ObjEncoder:
    """Writes OBJ polylines piece by piece: vertices while they stream, ``l`` lines at the end."""

    def __init__(self, counts: np.ndarray, closed: np.ndarray | None = None):
        empty = np.flatnonzero(np.asarray(counts) == 0)
        if len(empty):
            raise FormatError(f"OBJ cannot store an empty polyline (curve {empty[0]} has no points)")
        self.pieces = Pieces(counts, closed)
        self.closed = np.zeros(len(counts), bool) if closed is None else np.asarray(closed, bool)

    def size(self) -> None:
        """The file's byte length: not fixed for OBJ, whose numbers are text.

        Returns
        -------
        None
        """
        return None

    def header(self) -> bytes:
        """The bytes before the first vertex's.

        Returns
        -------
        bytes
            The OBJ header (empty when it has none).
        """
        return b"# %d polylines, %d vertices\n" % (len(self.pieces.counts), self.pieces.total)

    def body(self, points: np.ndarray) -> bytes:
        """The bytes of the next consecutive piece of the point array.

        Parameters
        ----------
        points : ndarray, shape (k, 3)
            The piece; pieces may split curves anywhere.

        Returns
        -------
        bytes
            The piece's part of the file body.
        """
        pts, _, _ = self.pieces.split(points)
        return _text.format_rows(pts, prefix=b"v ")

    def footer(self) -> Iterator[bytes]:
        """The bytes after the last piece, run once all points were given.

        Yields
        ------
        bytes
            The rest of the file: the ``l`` statements.
        """
        self.pieces.split(np.empty((0, 3)), final=True)
        counts = self.pieces.counts
        first = self.pieces.offsets[:-1] + 1
        # blocks of whole curves holding about _INDICES_PER_BLOCK indices (one long curve is one block)
        marks = np.arange(1, self.pieces.total // _INDICES_PER_BLOCK + 1) * _INDICES_PER_BLOCK
        cuts = np.searchsorted(self.pieces.offsets[1:], marks, side="left") + 1
        bounds = np.unique(np.concatenate([[0], np.minimum(cuts, len(counts)), [len(counts)]]))
        for a, b in zip(bounds[:-1], bounds[1:]):
            yield _text.format_index_lines(counts[a:b], self.closed[a:b], int(first[a]), b"l ")
