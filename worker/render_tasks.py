"""The preview render task: one cache key in, one PNG in the blob store (or a recorded failure) out.

The ``previews`` row (:class:`store.models.Preview`) is the ledger of a render,
as ``fit_jobs`` is for a fit; the message carries the cache key only and may be
lost or repeated:

* :func:`claim` moves the row to ``rendering`` with a lease in one conditional
  ``UPDATE`` (``state='queued'``, or ``'rendering'`` whose lease expired), so of
  two workers holding the same key exactly one renders;
* while :func:`core.render.render_preview` runs, a thread renews the lease;
* the PNG goes to the blob store and the row becomes ``ready`` in an ``UPDATE``
  guarded by the lease owner (a worker that lost its lease deletes its blob);
* :class:`core.errors.YarnfitError` (e.g. a yarn too large for a preview) fails
  the row for good with the error's message; anything else (the time limit, an
  I/O error, a defect) fails it as ``retryable``, and the API queues it again
  on the next request.

Lost messages need no sweep: when a client asks again, the API re-enqueues a
row that stayed ``queued`` too long or whose ``rendering`` lease expired (see
:mod:`api.routes.previews`).
"""

from __future__ import annotations

import logging
import threading
import time
from datetime import timedelta

from billiard.exceptions import SoftTimeLimitExceeded
from pydantic import ValidationError
from sqlalchemy import Engine, and_, or_, select, update
from sqlalchemy.orm import Session

from core.errors import YarnfitError
from store.blobs import BlobStore
from store.db import get_engine
from store.models import Preview, utcnow
from store.settings import Settings, get_settings
from worker.app import app
from worker.broker import RENDER_QUEUE, RENDER_TASK
from worker.ledger import new_lease_owner

__all__ = ["render_preview_task", "run_render", "claim", "enqueue_render", "RENDER_TIME_LIMIT_S"]

log = logging.getLogger(__name__)

#: Seconds a render may take (the soft limit; the pool kills it 30 s later).
RENDER_TIME_LIMIT_S = 600


def claim(engine: Engine, cache_key: str, owner: str, lease_seconds: float) -> bool:
    """Take the render of ``cache_key`` for ``owner``; False when it is not available
    (already rendered, failed, or rendering under a live lease)."""
    now = utcnow()
    with Session(engine) as session:
        done = session.execute(
            update(Preview)
            .where(Preview.cache_key == cache_key,
                   or_(Preview.state == "queued",
                       and_(Preview.state == "rendering", Preview.lease_expires_at < now)))
            .values(state="rendering", lease_owner=owner, attempts=Preview.attempts + 1, updated_at=now,
                    lease_expires_at=now + timedelta(seconds=lease_seconds))
            .execution_options(synchronize_session=False)
        )
        session.commit()
    return done.rowcount == 1


def _finish(engine: Engine, cache_key: str, owner: str, **values) -> bool:
    """Record the end of the render held by ``owner``; False when it lost the lease."""
    with Session(engine) as session:
        done = session.execute(
            update(Preview)
            .where(Preview.cache_key == cache_key, Preview.state == "rendering", Preview.lease_owner == owner)
            .values(lease_owner=None, lease_expires_at=None, updated_at=utcnow(), **values)
            .execution_options(synchronize_session=False)
        )
        session.commit()
    return done.rowcount == 1


class _LeaseKeeper(threading.Thread):
    """Renews the lease every third of it while the render runs."""

    def __init__(self, engine: Engine, cache_key: str, owner: str, lease_seconds: float):
        super().__init__(daemon=True, name=f"lease-{cache_key[:8]}")
        self.engine, self.cache_key, self.owner, self.lease_seconds = engine, cache_key, owner, lease_seconds
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.lease_seconds / 3):
            try:
                with Session(self.engine) as session:
                    session.execute(
                        update(Preview)
                        .where(Preview.cache_key == self.cache_key, Preview.lease_owner == self.owner)
                        .values(lease_expires_at=utcnow() + timedelta(seconds=self.lease_seconds))
                        .execution_options(synchronize_session=False)
                    )
                    session.commit()
            except Exception as exc:  # a missed renewal only risks a second render
                log.warning("preview %s: lease renewal failed: %s", self.cache_key, exc)

    def __enter__(self) -> _LeaseKeeper:
        self.start()
        return self

    def __exit__(self, *_exc) -> None:
        self.stopped.set()
        self.join(5)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:2000] or type(exc).__name__


def run_render(cache_key: str, settings: Settings | None = None) -> str:
    """Render the preview ``cache_key`` names and record the outcome in its row.

    Returns ``ready``, ``failed`` or ``skipped`` (nothing to do, or another worker holds it).
    """
    from core.model import YarnParams
    from core.render import render_preview

    settings = settings or get_settings()
    engine = get_engine(settings.database_url)
    owner = new_lease_owner()
    if not claim(engine, cache_key, owner, settings.lease_seconds):
        return "skipped"
    with Session(engine) as session:
        params, options = session.execute(
            select(Preview.params, Preview.options).where(Preview.cache_key == cache_key)).one()
    blobs = BlobStore(settings.blob_dir)
    started = time.monotonic()
    try:
        with _LeaseKeeper(engine, cache_key, owner, settings.lease_seconds):
            png = render_preview(YarnParams.model_validate(params), **options)
        blob_key, size, _sha = blobs.put([png])
    except (YarnfitError, ValidationError) as exc:
        _finish(engine, cache_key, owner, state="failed", error=_one_line(exc), retryable=False)
        log.info("preview %s failed: %s", cache_key, exc)
        return "failed"
    except SoftTimeLimitExceeded:
        _finish(engine, cache_key, owner, state="failed", retryable=True,
                error=f"the render took longer than the limit of {RENDER_TIME_LIMIT_S} s")
        return "failed"
    except Exception as exc:
        log.exception("preview %s: render failed", cache_key)
        _finish(engine, cache_key, owner, state="failed", retryable=True,
                error=f"internal error while rendering: {type(exc).__name__}: {_one_line(exc)}")
        return "failed"
    seconds = time.monotonic() - started
    if not _finish(engine, cache_key, owner, state="ready", blob_key=blob_key, size=size, error=None,
                   retryable=False, render_seconds=seconds):
        blobs.delete(blob_key)
        return "skipped"
    log.info("rendered preview %s (%d bytes, %.2f s)", cache_key, size, seconds)
    return "ready"


def enqueue_render(cache_key: str, celery=None) -> bool:
    """Put the render of ``cache_key`` on the render queue; False (logged) when the broker
    is unreachable (the row stays queued and a later request enqueues it again)."""
    celery = celery or app
    try:
        celery.send_task(RENDER_TASK, args=[cache_key], queue=RENDER_QUEUE, retry=True,
                         retry_policy={"max_retries": 2, "interval_start": 0.2, "interval_step": 0.5,
                                       "interval_max": 1.0})
    except Exception as exc:  # any broker failure: the next request tries again
        log.warning("could not enqueue preview %s: %s", cache_key, exc)
        return False
    return True


@app.task(name=RENDER_TASK, soft_time_limit=RENDER_TIME_LIMIT_S, time_limit=RENDER_TIME_LIMIT_S + 30)
def render_preview_task(cache_key: str) -> str:
    """Render preview ``cache_key`` (see :func:`run_render`)."""
    return run_render(cache_key)
