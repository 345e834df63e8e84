"""Split a textile into independent work units whose outputs concatenate to the whole.

A unit is a contiguous range ``[start, stop)`` of the textile's output
vertices (:class:`~core.textile.populate.TextilePlan` order): either a run
of whole yarn curves, or a piece of one curve's yarn when that yarn alone
exceeds the target. Pieces of a yarn are cut at fiber boundaries (so a
piece holds whole fibers) unless a single fiber is longer than the piece,
which is then cut along z (mid-fiber, as a stream chunk may be). Because
every vertex is a pure function of (seed, curve, ply, fiber, vertex index),
a worker that computes a unit alone (:func:`unit_chunks`) produces exactly
the vertices the single-process stream has there; concatenating the units in
order gives the single-process output, and the per-curve counts of the
whole (for file headers) come from :func:`~core.textile.populate.plan_textile`.

A unit is described by a small JSON object (:meth:`Unit.to_json`) that a
queue can carry: its place, its vertex range and the textile's fingerprint
(:attr:`~core.textile.populate.Textile.key`), so that a unit planned for
other curves or settings is refused rather than silently computed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from core.curves import Curves
from core.errors import ParameterError
from core.generate.stream import DEFAULT_CHUNK
from core.model import YarnParams
from core.textile.curves import CentreCurves
from core.textile.populate import DEFAULT_SPACING, Textile, TextilePlan, check_chunk, plan_textile

__all__ = ["Unit", "plan_units", "split_plan", "unit_chunks", "UNIT_VERSION"]

UNIT_VERSION = 1


@dataclass(frozen=True)
class Unit:
    """One independent piece of a textile's output.

    Attributes
    ----------
    index, count : int
        This unit's place among ``count`` units.
    curve_start, curve_stop : int
        Yarn curves ``curve_start .. curve_stop-1`` take part.
    first : int
        The first vertex of curve ``curve_start``'s yarn in this unit (that yarn's numbering).
    last : int
        One past the last vertex of curve ``curve_stop - 1``'s yarn in this unit.
    start, stop : int
        The unit's output vertices ``start .. stop-1`` (the whole textile's numbering).
    key : str
        The fingerprint of the textile it was planned for.
    """

    index: int
    count: int
    curve_start: int
    curve_stop: int
    first: int
    last: int
    start: int
    stop: int
    key: str

    @property
    def n_points(self) -> int:
        return self.stop - self.start

    def to_json(self) -> dict:
        """A JSON-able description (``Unit.from_json`` reads it back).

        Returns
        -------
        dict
            The unit's fields.
        """
        return {"version": UNIT_VERSION, **vars(self)}   # the fields are ints and a str: nothing to copy

    @classmethod
    def from_json(cls, data: dict) -> Unit:
        """The unit a :meth:`to_json` object describes; refuses anything else.

        Parameters
        ----------
        data : dict
            The object.

        Returns
        -------
        Unit
            The unit.

        Raises
        ------
        ParameterError
            When ``data`` does not describe a unit.
        """
        if not isinstance(data, dict) or data.get("version") != UNIT_VERSION:
            raise ParameterError(f"not a version-{UNIT_VERSION} work unit description")
        names = [f for f in cls.__dataclass_fields__]
        missing = [n for n in names if n not in data]
        if missing:
            raise ParameterError(f"work unit description lacks {', '.join(missing)}")
        ints = names[:-1]
        if any(isinstance(data[n], bool) or not isinstance(data[n], int) for n in ints) \
                or not isinstance(data["key"], str):
            raise ParameterError("work unit description: fields must be integers and a string key")
        unit = cls(**{n: data[n] for n in names})
        if not (0 <= unit.index < unit.count and 0 <= unit.curve_start < unit.curve_stop
                and 0 <= unit.start < unit.stop and unit.first >= 0 and unit.last > 0):
            raise ParameterError(f"work unit description has inconsistent ranges: {data}")
        return unit


def _yarn_cuts(plan: TextilePlan, c: int, target: int) -> list[int]:
    """Cut points (yarn c's numbering, 0 and n included) into pieces of about ``target`` vertices."""
    n = int(plan.yarn_offsets[c + 1] - plan.yarn_offsets[c])
    k = math.ceil(n / target)
    fiber_starts = np.concatenate([[0], np.cumsum(
        plan.counts[plan.fiber_offsets[c]:plan.fiber_offsets[c + 1]])[:-1]])
    cuts = [0]
    for j in range(1, k):
        ideal = (j * n) // k
        snapped = int(fiber_starts[np.searchsorted(fiber_starts, ideal, side="right") - 1])
        cuts.append(snapped if snapped > cuts[-1] else ideal)
    cuts.append(n)
    return cuts


def split_plan(plan: TextilePlan, target_vertices: int) -> list[Unit]:
    """Units of about ``target_vertices`` vertices each (see the module docstring).

    Whole yarns are grouped while their sum stays within the target; a yarn
    above the target is cut into ``ceil(n / target)`` pieces at fiber starts,
    each within the target plus one fiber.

    Parameters
    ----------
    plan : TextilePlan
        The textile.
    target_vertices : int
        Vertices per unit wanted.

    Returns
    -------
    list of Unit
        Covering the plan's vertices in order.
    """
    target = check_chunk(target_vertices)
    off = plan.yarn_offsets
    ranges: list[tuple[int, int, int, int]] = []   # (curve_start, curve_stop, first, last)
    group = None
    for c in range(len(plan.textile)):
        n = int(off[c + 1] - off[c])
        if n > target:
            if group is not None:
                ranges.append(group)
                group = None
            cuts = _yarn_cuts(plan, c, target)
            ranges += [(c, c + 1, a, b) for a, b in zip(cuts[:-1], cuts[1:])]
        elif group is not None and off[c + 1] - off[group[0]] <= target:
            group = (group[0], c + 1, 0, n)
        else:
            if group is not None:
                ranges.append(group)
            group = (c, c + 1, 0, n)
    if group is not None:
        ranges.append(group)
    key = plan.textile.key
    return [Unit(i, len(ranges), c0, c1, a, b, int(off[c0] + a), int(off[c1 - 1] + b), key)
            for i, (c0, c1, a, b) in enumerate(ranges)]


def plan_units(curves: Curves | CentreCurves, params: YarnParams, spacing: float = DEFAULT_SPACING,
               target_vertices: int = 50_000_000, **options) -> list[Unit]:
    """Split the population of ``curves`` into independent units of about ``target_vertices``.

    Parameters
    ----------
    curves : Curves or CentreCurves
        Yarn centre polylines.
    params : YarnParams
        The yarn model.
    spacing : float
        Vertex spacing along each fiber (cm).
    target_vertices : int
        Vertices per unit wanted.
    **options
        Those of :func:`~core.textile.populate.plan_textile` (``seed``,
        ``closed``, ``scale``, ``perturb``, ``frame_spacing``,
        ``max_vertices``); a worker must compute each unit with the same ones.

    Returns
    -------
    list of Unit
        The units.
    """
    return split_plan(plan_textile(curves, params, spacing=spacing, **options), target_vertices)


def unit_chunks(textile: Textile, unit: Unit, max_points: int = DEFAULT_CHUNK) -> Iterator[np.ndarray]:
    """The unit's vertices in ``(k, 3)`` blocks of at most ``max_points``, computed alone.

    Only the unit's own yarns are generated.

    Parameters
    ----------
    textile : Textile
        :func:`~core.textile.populate.make_textile` of the same curves and
        settings the unit was planned with.
    unit : Unit
        The unit.
    max_points : int
        The largest block.

    Yields
    ------
    ndarray, shape (k, 3)
        The unit's vertices, in order.

    Raises
    ------
    ParameterError
        The unit was planned for another textile (fingerprint mismatch) or
        its ranges do not fit this one.
    """
    step = check_chunk(max_points)
    if unit.key != textile.key:
        raise ParameterError("this work unit was planned for other curves or settings "
                             f"(fingerprint {unit.key}, this textile's is {textile.key})")
    if unit.curve_stop > len(textile):
        raise ParameterError(f"work unit needs curve {unit.curve_stop - 1}; the textile has {len(textile)}")
    made = 0
    for c in range(unit.curve_start, unit.curve_stop):
        lo = unit.first if c == unit.curve_start else 0
        hi = unit.last if c == unit.curve_stop - 1 else textile.yarn(c)[0].n_points
        for a in range(lo, hi, step):
            block = textile.curve_points(c, a, min(a + step, hi))
            made += len(block)
            yield block
    if made != unit.n_points:
        raise ParameterError(f"work unit {unit.index} covers {unit.n_points} vertices; its curves "
                             f"gave {made}")
