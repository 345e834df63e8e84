"""A textile's file written by several processes: its work units computed in parallel.

The units of :func:`~core.textile.units.split_plan` are contiguous vertex
ranges, and a :class:`~core.export.GeometryFile`'s ``part`` of a range is
computed on its own; ``header + parts in order + footer`` is the file, so
the output is byte for byte that of one process. Worker processes are
forked from the caller and inherit the file to make (nothing is pickled but
a unit's range).

Where every part's byte length is known first (BCC, binary PLY) and the
destination is a plain file, the file is sized up front and every worker
writes its part in place (``pwrite`` at the part's offset): no byte passes
through another process. Otherwise (text formats, gzip, a pipe) each worker
writes its part to a scratch file (one temporary directory, removed after)
and the caller copies them in order, at most ``jobs + 1`` units in flight,
so memory and scratch space stay bounded by a few units whatever the
textile's size (:func:`unit_vertices`: units of fewer vertices for the wider
text formats). Handing parts back through a pipe instead costs the caller
about 6 ns of CPU a byte (pickling and copies).
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from core.errors import ParameterError
from core.export import GeometryFile
from core.formats import _write_parts
from core.textile.units import Unit

__all__ = ["write_units", "unit_vertices", "default_jobs", "check_count", "BINARY_UNIT", "TEXT_UNIT"]

BINARY_UNIT = 8_000_000   # vertices per unit where a vertex takes 12 bytes (BCC, PLY): 96 MB
TEXT_UNIT = 2_000_000     # where it takes 30-40 (text formats): 60-80 MB; a yarn's plan is ~5 % of it

COPY_BLOCK = 1 << 20       # bytes read at a time from a worker's part file
_FILE: GeometryFile | None = None   # the file the forked workers make parts of


def default_jobs() -> int:
    """The cores this process may run on.

    Returns
    -------
    int
        At least 1.
    """
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def check_count(value, name: str = "jobs") -> int:
    """``value`` as an int, refused unless a positive integer.

    Parameters
    ----------
    value : int
        The value.
    name : str
        How the error names it.

    Returns
    -------
    int
        The value.

    Raises
    ------
    ParameterError
        When it is not a positive integer.
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ParameterError(f"{name} must be a positive integer, got {value!r}")
    return value


def unit_vertices(file: GeometryFile) -> int:
    """The default vertices per work unit for ``file``'s format.

    Parameters
    ----------
    file : GeometryFile
        The file to write.

    Returns
    -------
    int
        BINARY_UNIT where the format fixes the file size, else TEXT_UNIT.
    """
    return BINARY_UNIT if file.size is not None else TEXT_UNIT


def _part_to_file(job: tuple[int, int, str]) -> str:
    """Write the part of vertices ``start .. stop-1`` to a new file in ``directory``; return its path."""
    start, stop, directory = job
    fd, path = tempfile.mkstemp(dir=directory, prefix="part-")
    with os.fdopen(fd, "wb") as fh:
        for piece in _FILE.part(start, stop):
            fh.write(piece)
    return path


def _pwrite_all(fd: int, data: bytes, at: int) -> None:
    view = memoryview(data)
    while view:
        n = os.pwrite(fd, view, at)
        view, at = view[n:], at + n


def _write_part(job: tuple[str, int, int, int]) -> int:
    """Write the part of vertices ``start .. stop-1`` into ``path`` at byte ``at``; return its vertices."""
    path, start, stop, at = job
    fd = os.open(path, os.O_WRONLY)
    try:
        for piece in _FILE.part(start, stop):
            _pwrite_all(fd, piece, at)
            at += len(piece)
    finally:
        os.close(fd)
    return stop - start


def _pool(jobs: int) -> ProcessPoolExecutor:
    """``jobs`` workers forked from this process (a worker that dies fails the write, never hangs it)."""
    return ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("fork"))


def _in_place(dest, file: GeometryFile) -> bool:
    """Whether ``dest`` is a plain file path that the workers can write their parts into."""
    if not isinstance(dest, (str, Path)) or str(dest).endswith(".gz") or file.size is None:
        return False
    return not os.path.exists(dest) or os.path.isfile(dest)


def _ordered(pool, ranges, jobs: int, directory: str) -> Iterator[tuple[tuple[int, int], str]]:
    """Each range's part as a file, in order, with at most ``jobs + 1`` computed ahead."""
    pending: deque = deque()
    todo = iter(ranges)
    for bounds in todo:
        pending.append((bounds, pool.submit(_part_to_file, (*bounds, directory))))
        if len(pending) > jobs:
            break
    while pending:
        bounds, result = pending.popleft()
        yield bounds, result.result()
        nxt = next(todo, None)
        if nxt is not None:
            pending.append((nxt, pool.submit(_part_to_file, (*nxt, directory))))


def write_units(dest, file: GeometryFile, units: Sequence[Unit], jobs: int,
                progress: Callable[[int], None] | None = None) -> int:
    """Write ``file`` to ``dest`` with its units made by ``jobs`` processes.

    Parameters
    ----------
    dest : str, Path or binary file
        Where to write.
    file : GeometryFile
        The file (:func:`core.export.export` of a textile plan).
    units : sequence of Unit
        Covering the file's vertices in order (as :func:`~core.textile.units.split_plan`
        makes them).
    jobs : int
        Processes.
    progress : callable(int), optional
        Called with each unit's vertex count once it is written.

    Returns
    -------
    int
        The bytes written.

    Raises
    ------
    ParameterError
        When the units do not cover the file's vertices in order.
    """
    global _FILE

    jobs = check_count(jobs)
    ranges = [(u.start, u.stop) for u in units]
    if [a for a, _ in ranges[1:]] != [b for _, b in ranges[:-1]] or \
            (ranges and (ranges[0][0], ranges[-1][1]) != (0, file.n_points)):
        raise ParameterError("the work units do not cover the file's vertices in order")
    if jobs == 1 or len(ranges) < 2 or file.is_usd:
        return file.write(dest, progress)
    _FILE = file
    for _ in file.part(0, min(1, file.n_points)):
        pass   # every kernel loaded here is inherited compiled by the workers
    try:
        if _in_place(dest, file):
            return _write_in_place(str(dest), file, ranges, jobs, progress)

        def parts():
            yield file.header()
            with tempfile.TemporaryDirectory(prefix="yarnfit-parts-") as tmp, _pool(jobs) as pool:
                for (a, b), path in _ordered(pool, ranges, jobs, tmp):
                    with open(path, "rb") as fh:
                        while block := fh.read(COPY_BLOCK):
                            yield block
                    os.unlink(path)
                    if progress is not None:
                        progress(b - a)
            yield file.footer()

        return _write_parts(dest, parts())
    finally:
        _FILE = None


def _write_in_place(path: str, file: GeometryFile, ranges, jobs: int, progress) -> int:
    header, footer, size = file.header(), file.footer(), file.size
    with open(path, "wb") as fh:
        fh.write(header)
        fh.truncate(size - len(footer))
        fh.seek(size - len(footer))
        fh.write(footer)
    at = len(header)
    jobs_list = []
    for a, b in ranges:
        jobs_list.append((path, a, b, at))
        at += file.part_size(a, b)
    if at != size - len(footer):
        raise ValueError(f"the parts add up to {at - len(header)} bytes, the file's body has "
                         f"{size - len(footer) - len(header)}")
    with _pool(jobs) as pool:
        for done in as_completed([pool.submit(_write_part, job) for job in jobs_list]):
            n = done.result()   # raises what the worker raised, or BrokenProcessPool if it died
            if progress is not None:
                progress(n)
    return size
