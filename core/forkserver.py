"""The fork server that a textile's unit worker processes come from.

A fresh interpreter, started once per calling process, that imports the
worker (:mod:`core.textile.unit_worker`) and what a file's parts are made
with and loads their kernels (:mod:`core.textile.warm`), then forks a
worker whenever one is asked for: workers start warm and
inherit nothing of the caller (its broker clients, threads, after-fork
handlers). This module imports nothing heavy, so that a command can start
the server first and let its imports overlap the command's own work.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver
import os

__all__ = ["start_server", "default_jobs", "PRELOAD"]

#: What the server imports once for all workers.
PRELOAD = ["core.textile.unit_worker", "core.textile.warm", "core.formats.bcc", "core.formats.ply",
           "core.formats.fiber_txt", "core.formats.obj", "core.formats.mitsuba"]


def default_jobs() -> int:
    """The cores this process may run on.

    Returns
    -------
    int
        At least 1.
    """
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def start_server() -> None:
    """Start the fork server if it is not running (a no-op after the first call)."""
    multiprocessing.get_context("forkserver").set_forkserver_preload(PRELOAD)
    multiprocessing.forkserver.ensure_running()
