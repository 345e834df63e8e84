"""A textile's file written by several processes: its work units computed in parallel, written in order.

The units of :func:`~core.textile.units.split_plan` are contiguous vertex
ranges, and a :class:`~core.export.GeometryFile`'s ``part`` of a range is
computed on its own; ``header + parts in order + footer`` is the file, so
the output is byte for byte that of one process. Worker processes are
forked from the caller and inherit the file to make (nothing is pickled but
a unit's range and its bytes); at most ``jobs + 1`` units are in flight, so
memory stays bounded by a few units' bytes whatever the textile's size
(:func:`unit_vertices`: units of fewer vertices for the wider text formats).
"""

from __future__ import annotations

import multiprocessing
import os
from collections import deque
from collections.abc import Callable, Sequence

from core.errors import ParameterError
from core.export import GeometryFile
from core.formats import _write_parts
from core.textile.units import Unit

__all__ = ["write_units", "unit_vertices", "default_jobs", "check_count", "BINARY_UNIT", "TEXT_UNIT"]

BINARY_UNIT = 8_000_000   # vertices per unit where a vertex takes 12 bytes (BCC, PLY): 96 MB
TEXT_UNIT = 2_000_000     # where it takes 30-40 (text formats): 60-80 MB; a yarn's plan is ~5 % of it

_FILE: GeometryFile | None = None   # the file the forked workers make parts of


def default_jobs() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def check_count(value, name: str = "jobs") -> int:
    """``value`` as an int, refused (:class:`~core.errors.ParameterError`) unless a positive integer."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ParameterError(f"{name} must be a positive integer, got {value!r}")
    return value


def unit_vertices(file: GeometryFile) -> int:
    """The default vertices per work unit for ``file``'s format."""
    return BINARY_UNIT if file.size is not None else TEXT_UNIT


def _part(bounds: tuple[int, int]) -> bytes:
    return b"".join(_FILE.part(*bounds))


def write_units(dest, file: GeometryFile, units: Sequence[Unit], jobs: int,
                progress: Callable[[int], None] | None = None) -> int:
    """Write ``file`` to ``dest`` (a path or a binary file) with its units made by ``jobs`` processes.

    ``units`` must cover the file's vertices in order (as :func:`~core.textile.units.split_plan`
    makes them). Returns the bytes written; ``progress(k)`` is called with each unit's vertex count.
    """
    global _FILE

    jobs = check_count(jobs)
    ranges = [(u.start, u.stop) for u in units]
    if [a for a, _ in ranges[1:]] != [b for _, b in ranges[:-1]] or \
            (ranges and (ranges[0][0], ranges[-1][1]) != (0, file.n_points)):
        raise ParameterError("the work units do not cover the file's vertices in order")
    if jobs == 1 or len(ranges) < 2 or file.is_usd:
        return file.write(dest, progress)

    def parts():
        yield file.header()
        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            pending: deque = deque()
            todo = iter(ranges)
            for bounds in todo:
                pending.append((bounds, pool.apply_async(_part, (bounds,))))
                if len(pending) > jobs:
                    break
            while pending:
                (a, b), result = pending.popleft()
                yield result.get()
                if progress is not None:
                    progress(b - a)
                nxt = next(todo, None)
                if nxt is not None:
                    pending.append((nxt, pool.apply_async(_part, (nxt,))))
        yield file.footer()

    _FILE = file
    try:
        return _write_parts(dest, parts())
    finally:
        _FILE = None
