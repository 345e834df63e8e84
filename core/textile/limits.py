"""How big a textile is before it is made: its fiber vertices counted from below, the bytes of its file,
and the refusal of one over a vertex or byte limit.

:func:`upload_estimate` counts from the curves as stored (no spline evaluated), cheap
enough to refuse an upload; :func:`textile_bound` counts from the evaluated curves,
before planning; both are lower bounds of the planned count, so a textile whose
estimate is over a limit is over it once planned too (:func:`check_limits`).
"""

from __future__ import annotations

import numpy as np

from core.curves import Curves
from core.errors import LimitExceeded
from core.generate import vertex_bounds
from core.model import MAX_SAMPLE_LENGTH, YarnParams
from core.textile.curves import length_lower_bounds
from core.textile.populate import Textile

__all__ = ["BYTES_PER_VERTEX", "JOB_FORMATS", "check_limits", "textile_bound", "upload_estimate"]

#: Most bytes a vertex takes in each format (with its share of curve headers), for refusing
#: an output over the byte limit before planning; the text formats print at most 16 characters
#: a coordinate (``%.9g``). USD: the file's 12 and its units' float32 rows' 12, with the labels'
#: share; the rows are kept until the merge unit has written the file.
BYTES_PER_VERTEX = {"bcc": 16, "ply": 20, "txt": 52, "obj": 72, "mitsuba": 70, "usd": 28}
#: The formats a textile is written in by work units (:data:`BYTES_PER_VERTEX`'s).
JOB_FORMATS = tuple(BYTES_PER_VERTEX)


def check_limits(vertices: int, fmt: str, *, max_vertices: int, max_bytes: int,
                 how: str = "at least") -> None:
    """Refuse a textile of ``vertices`` fiber vertices when they, or the bytes of ``fmt`` at that
    count, exceed the limits.

    Parameters
    ----------
    vertices : int
        The count from below (:func:`textile_bound`, before planning; :func:`upload_estimate`, at
        upload) or the exact count, once planned.
    fmt : str
        The file's format (a key of :data:`BYTES_PER_VERTEX`).
    max_vertices, max_bytes : int
        The limits (the service's ``max_textile_vertices`` and ``max_textile_bytes``).
    how : str
        What ``vertices`` is, in the message: ``at least`` (from below) or ``exactly``.

    Raises
    ------
    LimitExceeded
        Naming the count and the limit.
    """
    if vertices > max_vertices:
        raise LimitExceeded(f"the textile would have {how} {vertices} fiber vertices, more than the limit of "
                            f"{max_vertices}; coarsen the spacing or send fewer curves")
    if vertices * BYTES_PER_VERTEX[fmt] > max_bytes:
        raise LimitExceeded(f"the {fmt} file of {how} {vertices} vertices could exceed the limit of "
                            f"{max_bytes} bytes; coarsen the spacing, send fewer curves or choose bcc")


def textile_bound(textiles: list[Textile]) -> int:
    """The fiber vertices of the run textiles counted from below, before planning.

    Every regular fiber's and 2 a hair (:meth:`core.textile.populate.Textile.vertex_bounds` with
    ``hair_vertices=2``; a textile's hairs are sampled by the spacing, so their count is
    known only once drawn).

    Parameters
    ----------
    textiles : list of Textile
        The textile of each run of curves.

    Returns
    -------
    int
        The bound.
    """
    return sum(sum(t.vertex_bounds(hair_vertices=2).tolist()) for t in textiles)


def upload_estimate(control: Curves, curve_type: str, runs: list[tuple[int, int]], spacing: float,
                    params: list[YarnParams]) -> int:
    """A lower bound on :func:`textile_bound` of the textile that these curves as stored make, cheap
    enough for an upload: no spline is evaluated.

    The generator's bound grows with a curve's length, and each length is taken from below
    (:func:`core.textile.curves.length_lower_bounds`); so an upload whose estimate is over a
    limit is one the planner refuses too.

    Parameters
    ----------
    control : Curves
        The curves as stored (:func:`core.textile.curves.read_control_curves`).
    curve_type : str
        Their type: ``PL``, ``C0`` or ``BS``.
    runs : list of (int, int)
        The runs of curves, ``(start, stop)``.
    spacing : float
        The vertex spacing.
    params : list of YarnParams
        The yarn of each run.

    Returns
    -------
    int
        The estimate.
    """
    # a curve longer than a sample fails its job at planning: clipped, it is still counted from below
    lengths = np.clip(length_lower_bounds(control, curve_type), np.finfo(float).tiny, MAX_SAMPLE_LENGTH)
    # the curves of each distinct yarn (the same object for every run of a yarn id) counted at once
    yarn = np.full(len(lengths), -1, np.int64)
    distinct: dict[int, tuple[int, YarnParams]] = {}
    for (start, stop), p in zip(runs, params):
        yarn[start:stop] = distinct.setdefault(id(p), (len(distinct), p))[0]
    return sum(sum(vertex_bounds(p, lengths[yarn == i], spacing, hair_vertices=2).tolist())
               for i, p in distinct.values())
