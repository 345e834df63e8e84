"""A unit worker process: the parts of one textile file, one work unit at a time.

:mod:`core.textile.parallel` starts these processes from multiprocessing's
fork server, a fresh interpreter that has imported this module (and what a
file's parts are made with) and nothing of the caller: no broker clients, no
after-fork handlers, no threads. A worker maps the file to make
(:func:`load_file`: a pickle whose arrays lie in a shared scratch file, mapped,
not copied), then answers tasks from its pipe until told to stop:

``(index, start, stop, ("at", path, offset))``
    write the part of vertices ``start .. stop-1`` into the file ``path`` at
    byte ``offset``; answer its vertex count;
``(index, start, stop, ("dir", directory))``
    write the part to a new file in ``directory``; answer that file's path;
``(index, start, stop, ("rows", path))``
    write the vertices as float32 rows ``start .. stop-1`` of the array file
    ``path`` (what a USD file is made from); answer their count.

The answer is ``("done", index, value)``, or ``("error", index, exception)``
when making the part raised.
"""

from __future__ import annotations

import mmap
import os
import pickle
import signal
import tempfile

import numpy as np

import core.textile.populate  # noqa: F401  (imported once by the fork server: a textile's points come from it)
from core.export import BLOCK_POINTS

__all__ = ["serve", "dump_file", "load_file"]

ALIGN = 64   # bytes: where each array's data starts in the shared file


def dump_file(obj, directory: str) -> tuple[str, bytes, list[tuple[int, int]]]:
    """Pickle ``obj`` with its arrays out of band in a new file of ``directory``.

    Parameters
    ----------
    obj : object
        What to pickle (protocol 5; its numpy arrays go to the file).
    directory : str
        Where the file is made.

    Returns
    -------
    tuple of (str, bytes, list of (int, int))
        The file's path, the pickle (without the arrays' data) and each
        array's ``(offset, length)`` in the file: what :func:`load_file` takes.
    """
    buffers: list[pickle.PickleBuffer] = []
    head = pickle.dumps(obj, protocol=5, buffer_callback=buffers.append)
    fd, path = tempfile.mkstemp(dir=directory, prefix="file-")
    places, at = [], 0
    with os.fdopen(fd, "wb") as fh:
        for buf in buffers:
            raw = buf.raw()
            at += -at % ALIGN
            fh.seek(at)
            fh.write(raw)
            places.append((at, raw.nbytes))
            at += raw.nbytes
    return path, head, places


def load_file(path: str, head: bytes, places: list[tuple[int, int]]):
    """The object :func:`dump_file` wrote.

    Parameters
    ----------
    path, head, places
        What :func:`dump_file` returned.

    Returns
    -------
    object
        The object, its arrays mapping the file copy-on-write (pages stay shared).
    """
    if not places:
        return pickle.loads(head)
    with open(path, "rb") as fh:
        view = memoryview(mmap.mmap(fh.fileno(), 0, flags=mmap.MAP_PRIVATE))
    return pickle.loads(head, buffers=[view[a:a + n] for a, n in places])


def _pwrite_all(fd: int, data, at: int) -> None:
    view = memoryview(data)
    while view:
        n = os.pwrite(fd, view, at)
        view, at = view[n:], at + n


def _in_place(file, start: int, stop: int, path: str, at: int) -> int:
    fd = os.open(path, os.O_WRONLY)
    try:
        for piece in file.part(start, stop):
            _pwrite_all(fd, piece, at)
            at += len(piece)
    finally:
        os.close(fd)
    return stop - start


def _to_file(file, start: int, stop: int, directory: str) -> str:
    fd, path = tempfile.mkstemp(dir=directory, prefix="part-")
    with os.fdopen(fd, "wb") as fh:
        for piece in file.part(start, stop):
            fh.write(piece)
    return path


def _rows(file, start: int, stop: int, path: str) -> int:
    fd = os.open(path, os.O_WRONLY)
    try:
        for a in range(start, stop, BLOCK_POINTS):
            pts = file.geometry.points(a, min(a + BLOCK_POINTS, stop)).astype(np.float32)
            _pwrite_all(fd, pts.data.cast("B"), 12 * a)
    finally:
        os.close(fd)
    return stop - start


_TASKS = {"at": _in_place, "dir": _to_file, "rows": _rows}


def serve(conn, path: str, head: bytes, places: list[tuple[int, int]]) -> None:
    """Make parts of the file :func:`dump_file` wrote at ``path``, as ``conn`` asks (module docstring).

    Parameters
    ----------
    conn : multiprocessing.connection.Connection
        This worker's end of its pipe to the caller.
    path, head, places
        What :func:`dump_file` returned for the :class:`~core.export.GeometryFile`.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the caller's to handle
    file = load_file(path, head, places)
    while (task := conn.recv()) is not None:
        index, start, stop, (how, *where) = task
        try:
            value = _TASKS[how](file, start, stop, *where)
        except Exception as exc:
            try:
                conn.send(("error", index, exc))
            except Exception:   # an exception that does not pickle
                conn.send(("error", index, RuntimeError(f"{type(exc).__name__}: {exc}")))
        else:
            conn.send(("done", index, value))
