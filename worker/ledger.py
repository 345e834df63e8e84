"""The ``fit_jobs`` row as the ledger of a fit.

The broker only carries job ids and may lose or repeat them; correctness
rests on the row:

* :func:`claim` takes a job with a lease in one conditional ``UPDATE``
  (``state='queued'``, or ``'running'`` with an expired lease), so of two
  workers holding the same message exactly one wins, on SQLite (one writer
  at a time) and PostgreSQL (the row lock re-checks the condition) alike.
* :class:`Heartbeat` renews the lease while the fit runs and records its
  stage and progress; a worker that lost its lease learns it here.
* :func:`complete` creates the yarn and marks the job succeeded in one
  transaction guarded by ``lease_owner``; ``yarns.fit_job_id`` is unique
  besides, so a job yields exactly one yarn however often it ran.
* :func:`sweep` (run periodically by every worker, :class:`Sweeper`) puts
  back jobs whose worker died (lease expired) and queued jobs whose message
  the broker lost (Redis restarted without persistence).

Times are the workers' and the API's clocks (UTC); machines sharing a
database must keep them in sync (NTP), well within a lease.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import Engine, and_, false, func, literal, or_, select, update
from sqlalchemy.orm import Session

from store.models import FitJob, UtcDateTime, Yarn, new_id, utcnow

__all__ = [
    "Claim", "Heartbeat", "LeaseLost", "Sweeper",
    "new_lease_owner", "claim", "renew", "complete", "fail", "hold_for_retry",
    "give_up_if_exhausted", "enqueue", "sweep", "queue_size", "FIT_TASK",
]

log = logging.getLogger(__name__)

#: Registered name of the fit task (:func:`worker.tasks.fit_job`).
FIT_TASK = "yarnfit.fit_job"

#: A queued job is put back on the queue regardless of the queue's length
#: once it has waited this long since it was last enqueued.
_STALE_QUEUED_S = 600.0


class LeaseLost(Exception):
    """This worker no longer holds the job's lease (another one took it over)."""


@dataclass(frozen=True)
class Claim:
    """A lease on one job: who holds it and which attempt this is."""

    job_id: str
    owner: str
    attempt: int
    max_attempts: int


def new_lease_owner() -> str:
    """A lease token unique to one attempt: ``host:pid:random``."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:12]}"


def _at(value: datetime):
    """``value`` as a bound timestamp of the models' UTC type (for SQL functions)."""
    return literal(value, UtcDateTime())


def claim(engine: Engine, job_id: str, owner: str, lease_seconds: float,
          previous_owner: str | None = None, now: datetime | None = None) -> Claim | None:
    """Take job ``job_id`` for ``owner`` with a lease of ``lease_seconds``.

    The job is taken when it is queued, or running under an expired lease (its
    worker died), or running under ``previous_owner`` (the same job, retried
    after a transient error by the task that held it), and it has attempts left.
    Returns the claim, or None when the job is finished, held by a live
    worker, out of attempts, or unknown.
    """
    now = now or utcnow()
    takeable = or_(
        FitJob.state == "queued",
        and_(FitJob.state == "running",
             or_(FitJob.lease_expires_at < now,
                 FitJob.lease_owner == previous_owner if previous_owner else false())),
    )
    with Session(engine) as session:
        result = session.execute(
            update(FitJob)
            .where(FitJob.id == job_id, FitJob.attempts < FitJob.max_attempts, takeable)
            .values(state="running", lease_owner=owner,
                    lease_expires_at=now + timedelta(seconds=lease_seconds),
                    attempts=FitJob.attempts + 1, stage="claimed", progress=0.0,
                    started_at=func.coalesce(FitJob.started_at, _at(now)))
            .execution_options(synchronize_session=False)
        )
        if result.rowcount != 1:
            session.rollback()
            return None
        attempt, max_attempts = session.execute(
            select(FitJob.attempts, FitJob.max_attempts).where(FitJob.id == job_id)
        ).one()
        session.commit()
    return Claim(job_id, owner, attempt, max_attempts)


def renew(engine: Engine, job_id: str, owner: str, lease_seconds: float,
          stage: str | None = None, progress: float | None = None) -> bool:
    """Extend ``owner``'s lease (and record stage/progress); False when the lease is lost."""
    values: dict[str, Any] = {"lease_expires_at": utcnow() + timedelta(seconds=lease_seconds)}
    if stage is not None:
        values["stage"] = stage[:64]
    if progress is not None:
        values["progress"] = float(min(max(progress, 0.0), 1.0))
    with Session(engine) as session:
        result = session.execute(
            update(FitJob)
            .where(FitJob.id == job_id, FitJob.state == "running", FitJob.lease_owner == owner)
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        session.commit()
    return result.rowcount == 1


def complete(engine: Engine, job_id: str, owner: str, params: dict[str, Any],
             report: dict[str, Any] | None, timings: dict[str, Any] | None) -> str | None:
    """Create the fitted yarn and mark the job succeeded, in one transaction.

    Only the holder of the lease (``owner``, job still running) completes the job;
    returns the new yarn's id, or None when ``owner`` lost the lease (nothing is
    written then). The yarn takes name, material and notes from the job's options.
    """
    now = utcnow()
    with Session(engine) as session:
        done = session.execute(
            update(FitJob)
            .where(FitJob.id == job_id, FitJob.state == "running", FitJob.lease_owner == owner)
            .values(state="succeeded", stage="done", progress=1.0, finished_at=now,
                    lease_expires_at=None, report=report, timings=timings, reason=None)
            .execution_options(synchronize_session=False)
        )
        if done.rowcount != 1:
            session.rollback()
            return None
        owner_id, options = session.execute(
            select(FitJob.owner_id, FitJob.options).where(FitJob.id == job_id)
        ).one()
        options = options or {}
        yarn = Yarn(id=new_id(), name=str(options.get("name") or f"fit {job_id[:8]}"),
                    material=options.get("material"), notes=str(options.get("notes") or ""),
                    owner_id=owner_id, source="fit", params=params, fit_job_id=job_id,
                    created_at=now)
        session.add(yarn)
        session.flush()
        session.execute(
            update(FitJob).where(FitJob.id == job_id).values(yarn_id=yarn.id)
            .execution_options(synchronize_session=False)
        )
        session.commit()
        return yarn.id


def fail(engine: Engine, job_id: str, owner: str, reason: str) -> bool:
    """Mark ``owner``'s job failed with a readable ``reason``; False when the lease is lost."""
    with Session(engine) as session:
        result = session.execute(
            update(FitJob)
            .where(FitJob.id == job_id, FitJob.state == "running", FitJob.lease_owner == owner)
            .values(state="failed", reason=reason, finished_at=utcnow(), lease_expires_at=None)
            .execution_options(synchronize_session=False)
        )
        session.commit()
    return result.rowcount == 1


def hold_for_retry(engine: Engine, job_id: str, owner: str, delay_s: float, reason: str) -> bool:
    """Keep ``owner``'s lease through a retry ``delay_s`` away and note why.

    The retried task claims the job back as ``previous_owner``; should that
    message be lost, the lease expires and :func:`sweep` puts the job back.
    """
    with Session(engine) as session:
        result = session.execute(
            update(FitJob)
            .where(FitJob.id == job_id, FitJob.state == "running", FitJob.lease_owner == owner)
            .values(stage="waiting to retry", reason=reason,
                    lease_expires_at=utcnow() + timedelta(seconds=delay_s + 30))
            .execution_options(synchronize_session=False)
        )
        session.commit()
    return result.rowcount == 1


def give_up_if_exhausted(engine: Engine, job_id: str, now: datetime | None = None) -> bool:
    """Fail a job that is takeable but has used all its attempts; True when it did."""
    now = now or utcnow()
    with Session(engine) as session:
        row = session.execute(
            select(FitJob.attempts, FitJob.stage, FitJob.reason).where(
                FitJob.id == job_id, FitJob.attempts >= FitJob.max_attempts,
                or_(FitJob.state == "queued",
                    and_(FitJob.state == "running", FitJob.lease_expires_at < now)))
        ).first()
        if row is None:
            return False
        attempts, stage, last = row
        reason = (f"gave up after {attempts} attempts: the worker running the fit stopped "
                  f"(last stage: {stage or 'none'})")
        if last:
            reason += f"; last error: {last}"
        result = session.execute(
            update(FitJob)
            .where(FitJob.id == job_id, FitJob.attempts >= FitJob.max_attempts,
                   or_(FitJob.state == "queued",
                       and_(FitJob.state == "running", FitJob.lease_expires_at < now)))
            .values(state="failed", reason=reason, finished_at=now, lease_expires_at=None)
            .execution_options(synchronize_session=False)
        )
        session.commit()
    return result.rowcount == 1


def _default_app(settings=None):
    from worker.celery_app import app_for

    return app_for(settings)


def enqueue(job_id: str, *, settings=None, app=None, engine: Engine | None = None,
            countdown: float | None = None, connection=None) -> bool:
    """Put job ``job_id`` on the queue (the message carries the id only).

    ``settings`` (default: the process settings) names the database and the broker;
    ``app``/``engine`` override them. Marks the row's ``updated_at`` as the time it
    was enqueued (the sweep's clock for lost messages). Returns False, after
    logging, when the broker is unreachable: the job stays queued in the ledger and
    a worker's sweep enqueues it again once the broker is back, so callers need not
    fail their request.
    """
    if engine is None:
        from store.db import get_engine
        from store.settings import get_settings

        engine = get_engine((settings or get_settings()).database_url)
    app = app or _default_app(settings)
    with Session(engine) as session:
        session.execute(
            update(FitJob).where(FitJob.id == job_id, FitJob.state == "queued")
            .values(updated_at=utcnow()).execution_options(synchronize_session=False)
        )
        session.commit()
    try:
        app.send_task(FIT_TASK, args=[job_id], countdown=countdown, connection=connection,
                      retry=True, retry_policy={"max_retries": 2, "interval_start": 0.2,
                                                "interval_step": 0.5, "interval_max": 1.0})
    except Exception as exc:  # any broker failure: the sweep recovers the job
        log.warning("could not enqueue fit job %s: %s", job_id, exc)
        return False
    return True


def queue_size(app=None, connection=None, queue: str | None = None) -> int:
    """Messages waiting in ``queue`` (default: the fit queue), not counting those a worker holds."""
    from kombu.exceptions import ChannelError

    from worker.celery_app import FIT_QUEUE

    app = app or _default_app()

    def count(conn) -> int:
        try:
            return conn.default_channel.queue_declare(queue=queue or FIT_QUEUE, passive=True).message_count
        except ChannelError:  # Redis drops the key of an empty list
            return 0

    if connection is not None:
        return count(connection)
    with app.connection_for_write() as conn:
        return count(conn)


@dataclass
class SweepResult:
    """What one :func:`sweep` did, by job id."""

    expired: list[str]
    lost: list[str]
    given_up: list[str]


def sweep(engine: Engine, app=None, grace_s: float = 15.0, now: datetime | None = None) -> SweepResult:
    """Put back jobs whose worker died and jobs whose queue message was lost.

    * ``running`` with an expired lease: back to ``queued`` and enqueued again
      (or failed when it used all its attempts).
    * ``queued`` and last enqueued more than ``grace_s`` ago while the queue is
      empty (every message a worker holds belongs to a running job, so an empty
      queue and an unclaimed job mean its message is gone), or more than
      10 minutes ago whatever the queue holds: enqueued again.

    Several workers sweep at once safely: each change is a conditional UPDATE
    and only the worker whose UPDATE matched publishes. A duplicate message
    would be harmless anyway (:func:`claim` refuses a taken or finished job).
    """
    app = app or _default_app()
    now = now or utcnow()
    result = SweepResult([], [], [])
    with Session(engine) as session:
        expired = session.execute(
            select(FitJob.id, FitJob.attempts, FitJob.max_attempts)
            .where(FitJob.state == "running", FitJob.lease_expires_at < now)
        ).all()
    for job_id, attempts, max_attempts in expired:
        if attempts >= max_attempts:
            if give_up_if_exhausted(engine, job_id, now=now):
                result.given_up.append(job_id)
            continue
        with Session(engine) as session:
            moved = session.execute(
                update(FitJob)
                .where(FitJob.id == job_id, FitJob.state == "running", FitJob.lease_expires_at < now)
                .values(state="queued", lease_owner=None, lease_expires_at=None,
                        stage="requeued: worker lost", updated_at=now)
                .execution_options(synchronize_session=False)
            ).rowcount
            session.commit()
        if moved:
            log.warning("fit job %s: lease expired (worker lost), queued again", job_id)
            if enqueue(job_id, app=app, engine=engine):
                result.expired.append(job_id)

    with Session(engine) as session:
        waiting = session.execute(
            select(FitJob.id, FitJob.updated_at)
            .where(FitJob.state == "queued", FitJob.updated_at < now - timedelta(seconds=grace_s))
        ).all()
    if not waiting:
        return result
    empty = queue_size(app) == 0
    stale = now - timedelta(seconds=_STALE_QUEUED_S)
    for job_id, updated_at in waiting:
        if not (empty or updated_at < stale):
            continue
        with Session(engine) as session:
            touched = session.execute(
                update(FitJob)
                .where(FitJob.id == job_id, FitJob.state == "queued", FitJob.updated_at == updated_at)
                .values(updated_at=now)
                .execution_options(synchronize_session=False)
            ).rowcount
            session.commit()
        if touched:
            log.warning("fit job %s: queued but not on the queue, enqueued again", job_id)
            if enqueue(job_id, app=app, engine=engine):
                result.lost.append(job_id)
    return result


class Heartbeat:
    """Renews a claim's lease and records the fit's stage and progress.

    A daemon thread writes at most once per ``tick`` seconds (when the stage or
    progress changed) and at least every quarter of the lease, so a renewal may
    be late by three quarters of the lease before the lease runs out. :meth:`report` is
    the fit's progress callback; it raises :class:`LeaseLost` once another
    worker has taken the job over, which ends the fit early.
    """

    def __init__(self, engine: Engine, claim: Claim, lease_seconds: float, tick: float = 1.0):
        self.engine = engine
        self.claim = claim
        self.lease_seconds = lease_seconds
        self.tick = min(tick, lease_seconds / 8)
        self.lost = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._state: tuple[str | None, float | None] = (None, None)
        self._dirty = False
        self._thread = threading.Thread(target=self._run, name=f"lease-{claim.job_id[:8]}", daemon=True)

    def report(self, stage: str, progress: float | None = None) -> None:
        """Record ``stage`` and ``progress`` (0..1); raise :class:`LeaseLost` if the lease is gone."""
        if self.lost.is_set():
            raise LeaseLost(self.claim.job_id)
        with self._lock:
            self._state = (str(stage), None if progress is None else float(progress))
            self._dirty = True

    @property
    def stage(self) -> str | None:
        """The stage last reported."""
        with self._lock:
            return self._state[0]

    def _run(self) -> None:
        last_renewal = time.monotonic()
        while not self._stop.wait(self.tick):
            with self._lock:
                dirty, (stage, progress) = self._dirty, self._state
                self._dirty = False
            if not dirty and time.monotonic() - last_renewal < self.lease_seconds / 4:
                continue
            try:
                held = renew(self.engine, self.claim.job_id, self.claim.owner, self.lease_seconds,
                             stage, progress)
            except Exception as exc:  # a database hiccup: the lease still has time left
                log.warning("fit job %s: could not renew the lease: %s", self.claim.job_id, exc)
                continue
            last_renewal = time.monotonic()
            if not held:
                log.warning("fit job %s: lease lost to another worker", self.claim.job_id)
                self.lost.set()
                return

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *_exc) -> None:
        self._stop.set()
        self._thread.join()


class Sweeper:
    """Runs :func:`sweep` (or ``sweep_fn``, of the same signature) every ``interval`` seconds
    in a daemon thread of a worker.

    ``on_beat`` (optional) is called after each round, e.g. to record liveness.
    """

    def __init__(self, engine: Engine, app, interval: float, on_beat=None, sweep_fn=None):
        self.engine = engine
        self.app = app
        self.interval = interval
        self.on_beat = on_beat
        self.sweep_fn = sweep_fn or sweep
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ledger-sweep", daemon=True)

    def _run(self) -> None:
        while True:
            try:
                self.sweep_fn(self.engine, self.app, grace_s=self.interval)
            except Exception as exc:  # database or broker down: try again next round
                log.warning("ledger sweep failed: %s", exc)
            if self.on_beat is not None:
                try:
                    self.on_beat()
                except Exception as exc:  # bookkeeping only: the next round tries again
                    log.warning("worker bookkeeping failed: %s", exc)
            if self._stop.wait(self.interval):
                return

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=self.interval + 5)
