"""The Celery application of the service, configured from :mod:`store.settings`.

The queue carries job ids only; the ``fit_jobs`` row is the ledger (see
:mod:`worker.ledger`), so no result backend is configured. Messages are
acknowledged after the task ran (``task_acks_late``) and handed back when
the worker process dies (``task_reject_on_worker_lost``); each worker
process reserves one message at a time (``worker_prefetch_multiplier=1``).

Brokers:

* ``REDIS_URL`` (or ``BROKER_URL``) set: Redis (production, several machines).
* nothing set: kombu's SQLAlchemy transport on ``$YARNFIT_HOME/broker.sqlite3``
  (:func:`store.settings.embedded_broker_url`), a transactional queue in a
  file, so one machine runs the service without a broker server. That
  transport cannot broadcast (no fanout exchange), so remote control,
  gossip and mingle are off there and :mod:`worker.liveness` keeps a
  heartbeat file per worker for the health check instead.

Each worker process runs :class:`worker.ledger.Sweeper` (started on
``worker_ready``), which puts back jobs whose worker died or whose message
the broker lost.

Fits and preview renders travel on two queues (:data:`FIT_QUEUE`,
:data:`RENDER_QUEUE`), so a waiting fit does not hold up a render or the
other way round; a worker started without ``-Q`` consumes both. Start a
worker with::

    celery -A worker.celery_app worker --concurrency 1

or one for renders only with ``-Q yarnfit.renders``.
"""

from __future__ import annotations

import time

from celery import Celery
from celery.signals import worker_init, worker_process_init, worker_ready, worker_shutdown
from kombu import Exchange, Queue

from store.settings import Settings, get_settings

__all__ = ["app", "app_for", "make_celery", "is_embedded_broker", "prune_embedded_broker",
           "prepare_embedded_broker", "FIT_QUEUE", "RENDER_QUEUE", "RENDER_TASK",
           "TEXTILE_QUEUE", "TEXTILE_TASK", "QUEUES"]

#: The queue the fit tasks go through.
FIT_QUEUE = "yarnfit.fits"

#: The queue the preview renders go through, and the registered name of the render task
#: (:func:`worker.render_tasks.render_preview_task`).
RENDER_QUEUE = "yarnfit.renders"
RENDER_TASK = "yarnfit.render_preview"

#: The queue of textile work units, and the registered name of the unit task
#: (:func:`worker.textile_tasks.textile_unit_task`).
TEXTILE_QUEUE = "yarnfit.textiles"
TEXTILE_TASK = "yarnfit.textile_unit"
QUEUES = (FIT_QUEUE, RENDER_QUEUE, TEXTILE_QUEUE)

#: Seconds beyond the soft time limit before the pool kills a task's process.
_HARD_LIMIT_MARGIN_S = 60


def is_embedded_broker(broker_url: str) -> bool:
    """True for the embedded broker (kombu's SQLAlchemy transport)."""
    return broker_url.startswith(("sqla+", "sqlalchemy+"))


def _transport_options(settings: Settings) -> dict:
    if is_embedded_broker(settings.broker_url):
        # These go to sqlalchemy.create_engine: wait for the file lock instead of failing.
        return {"connect_args": {"timeout": 30}}
    # Redis hands an unacknowledged message to another worker after this long; it must
    # outlast the longest fit, or a running fit would be delivered twice (harmless, as
    # the ledger makes the copy a no-op, but wasted work).
    return {
        "visibility_timeout": settings.job_time_limit_s + 2 * _HARD_LIMIT_MARGIN_S,
        "socket_connect_timeout": 5,
        "socket_timeout": 30,
    }


def make_celery(settings: Settings | None = None) -> Celery:
    """A Celery app for ``settings`` (default: the process settings)."""
    settings = settings or get_settings()
    embedded = is_embedded_broker(settings.broker_url)
    celery = Celery("yarnfit", broker=settings.broker_url, include=["worker.tasks", "worker.render_tasks",
                                                                 "worker.textile_tasks"])
    celery.conf.update(
        broker_transport_options=_transport_options(settings),
        broker_connection_retry_on_startup=True,
        task_default_queue=FIT_QUEUE,
        task_queues=tuple(Queue(q, Exchange(q), routing_key=q) for q in QUEUES),
        task_routes={RENDER_TASK: {"queue": RENDER_QUEUE}, TEXTILE_TASK: {"queue": TEXTILE_QUEUE}},
        task_serializer="json",
        accept_content=["json"],
        task_ignore_result=True,
        result_backend=None,
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_soft_time_limit=settings.job_time_limit_s,
        task_time_limit=settings.job_time_limit_s + _HARD_LIMIT_MARGIN_S,
        worker_enable_remote_control=not embedded,
        worker_send_task_events=False,
        worker_hijack_root_logger=False,
    )
    return celery


app = make_celery()

_apps: dict[str, Celery] = {}


def app_for(settings: Settings | None = None) -> Celery:
    """The app of this process (``settings`` None or on its broker), else one per broker URL."""
    if settings is None or settings.broker_url == app.conf.broker_url:
        return app
    if settings.broker_url not in _apps:
        _apps[settings.broker_url] = make_celery(settings)
    return _apps[settings.broker_url]


_sweeper = None


def prepare_embedded_broker(celery: Celery, attempts: int = 10) -> None:
    """Create the embedded broker's tables and the two queues, safely from several processes.

    kombu creates them lazily and does not expect a second process to do the same
    at the same instant (a unique-constraint error then ends the worker), so each
    process that uses the embedded broker calls this first and retries on a clash.
    """
    import sqlalchemy.exc

    for attempt in range(attempts):
        try:
            with celery.connection_for_write() as conn:
                for queue in QUEUES:
                    conn.default_channel.queue_declare(queue=queue, durable=True, auto_delete=False)
            return
        except sqlalchemy.exc.DBAPIError:
            if attempt == attempts - 1:
                raise
            time.sleep(0.1 * (attempt + 1))


@worker_process_init.connect
def _fresh_database_connections(**_kwargs) -> None:
    """In a pool process just forked: drop the database connections inherited from the parent
    (the sweep's), without closing them, so parent and child never share a socket."""
    from store.db import get_engine

    get_engine(get_settings().database_url).dispose(close=False)


@worker_init.connect
def _prepare_broker(**_kwargs) -> None:
    if is_embedded_broker(app.conf.broker_url):
        prepare_embedded_broker(app)


@worker_init.connect
def _warm_up_readers(**_kwargs) -> None:
    """Load (or compile, on a cold numba cache) the curve readers' kernels in the parent.

    Pool processes are forked from it and start hot, so a job's time limit
    measures its work, not the loading of compiled code.
    """
    from core.formats import read_curves

    read_curves(b"1\n2\n0 0 0\n0 0 1\n", "txt")
_broker_engines: dict = {}


def prune_embedded_broker(broker_url: str) -> int:
    """Delete the messages the embedded broker has delivered; returns how many.

    kombu's SQLAlchemy transport keeps a delivered message as a hidden row and
    never hands it out again, so without this the broker file would only grow.
    """
    from sqlalchemy import create_engine, text

    if broker_url not in _broker_engines:
        _broker_engines[broker_url] = create_engine(broker_url.split("+", 1)[1],
                                                    connect_args={"timeout": 30})
    with _broker_engines[broker_url].begin() as conn:
        return conn.execute(text("DELETE FROM kombu_message WHERE visible = 0")).rowcount


@worker_ready.connect
def _start_sweeper(sender=None, **_kwargs) -> None:
    """Every worker sweeps the ledger for lost and abandoned jobs (see :func:`worker.ledger.sweep`)."""
    global _sweeper
    from store.db import get_engine
    from worker.ledger import Sweeper
    from worker.liveness import record_beat

    settings = get_settings()
    name = getattr(sender, "hostname", None) or "worker"

    def beat() -> None:
        record_beat(settings, name)
        if is_embedded_broker(settings.broker_url):
            prune_embedded_broker(settings.broker_url)

    _sweeper = Sweeper(get_engine(settings.database_url), app, settings.sweep_interval_s, on_beat=beat)
    _sweeper.start()


@worker_shutdown.connect
def _stop_sweeper(**_kwargs) -> None:
    if _sweeper is not None:
        _sweeper.stop()
