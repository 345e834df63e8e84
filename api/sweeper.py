"""Orphaned files of the blob store, swept on start and periodically.

An upload is staged, checked and moved in before its row is written, and a
render stores its PNG before its row says so; a process that dies between the
two leaves a file nothing refers to. :func:`sweep_orphans` removes staged files
and blobs that no blob column of any table names (``info=store.models.BLOB``), once they are older
than ``orphan_grace_s`` (so a file on its way to its row is never taken).
"""

from __future__ import annotations

import logging
import threading

from sqlalchemy import Engine, select, union

from store.blobs import BlobStore
from store.models import Base

__all__ = ["sweep_orphans", "Sweeper"]

log = logging.getLogger("yarnfit.api")


def referenced_keys(engine: Engine) -> set[str]:
    """Every blob key a row of the database holds."""
    columns = [c for t in Base.metadata.sorted_tables for c in t.columns if c.info.get("blob")]
    with engine.connect() as conn:
        return {k for (k,) in conn.execute(union(*(select(c) for c in columns))) if k}


def sweep_orphans(engine: Engine, blobs: BlobStore, grace_s: float) -> int:
    """Remove the orphans older than ``grace_s`` seconds; returns how many."""
    removed = blobs.sweep(lambda: referenced_keys(engine), grace_s)
    if removed:
        log.info("swept %d orphaned blob files", removed)
    return removed


class Sweeper:
    """A daemon thread sweeping every ``interval_s`` seconds until :meth:`stop`."""

    def __init__(self, engine: Engine, blobs: BlobStore, grace_s: float, interval_s: float):
        self._args = (engine, blobs, grace_s)
        self._interval = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="blob-sweeper", daemon=True)

    def start(self) -> Sweeper:
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self._interval):
            try:
                sweep_orphans(*self._args)
            except Exception:  # the database may be away for a while; try again next time
                log.exception("blob sweep failed")

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
