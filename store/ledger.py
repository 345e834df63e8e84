"""The ledger of the service's work: fit jobs, preview renders, textile plans and work units.

The queue's messages carry a row's key only and may be lost or repeated;
correctness rests on the row, which only these conditional ``UPDATE`` s
change. Each table's :class:`Ledger` names its key, the spelling of the four
states (:class:`store.models.JobState`: queued, running, succeeded, failed),
its lease columns and its attempt limit, and offers one vocabulary:

* :meth:`Ledger.claim`: a row that is queued, or running under an expired
  lease (its worker died), becomes running with a lease for one owner and
  one more attempt. Of two claimers exactly one wins, on SQLite (one writer
  at a time) and PostgreSQL (the row lock re-checks the condition) alike.
* :meth:`Ledger.heartbeat`: the holder extends its lease (and records its
  progress); False once another worker has taken the row over.
  :class:`Heartbeat` does it from a thread while the work runs.
* :meth:`Ledger.complete` / :meth:`Ledger.fail`: the holder ends the work;
  a worker that lost its lease changes nothing.
* :meth:`Ledger.retry`: the holder's attempt failed: the row is queued again, or
  fails once it has used all its attempts.
* :meth:`Ledger.give_up`: a takeable row that has used all its attempts fails.
* :meth:`Ledger.requeue`: back to queued, lease cleared, when a condition
  holds (``updated_at`` is then when its message was sent).
* :meth:`Ledger.sweep`: requeue the rows whose lease expired and the queued
  rows whose message the broker lost, and send them again.

Every change takes a :class:`~sqlalchemy.orm.Session` (it joins the
caller's transaction, which commits it) or an :class:`~sqlalchemy.Engine`
(it commits on its own); the sweep takes the engine. Times are the workers' and the API's
clocks (UTC); machines sharing a database must keep them in sync (NTP),
well within a lease.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import Engine, and_, false, literal, or_, select, true, update
from sqlalchemy.orm import Session

from store.db import change_one
from store.models import (
    FitJob,
    JobState,
    Preview,
    PreviewState,
    TextileJob,
    TextileState,
    TextileUnit,
    UnitState,
    UtcDateTime,
    utcnow,
)

__all__ = ["Ledger", "Heartbeat", "SweepResult", "FIT_JOBS", "PREVIEWS", "TEXTILE_PLANS", "TEXTILE_UNITS",
           "MAX_PLAN_ATTEMPTS", "MAX_UNIT_ATTEMPTS",
           "at", "new_lease_owner"]

log = logging.getLogger(__name__)

#: A textile unit is tried at most this often (a worker crash or an internal error each cost one).
MAX_UNIT_ATTEMPTS = 4

#: A textile job is planned at most this often (each worker crash or internal error costs one).
MAX_PLAN_ATTEMPTS = 4

#: A queued row is sent again whatever the queue holds once it has waited this long.
STALE_QUEUED_S = 600.0


def new_lease_owner() -> str:
    """A lease token unique to one attempt: ``host:pid:random``."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:12]}"


def at(value: datetime):
    """``value`` as a bound timestamp of the models' UTC type (for SQL functions)."""
    return literal(value, UtcDateTime())


@dataclass
class SweepResult:
    """What one :meth:`Ledger.sweep` did, by key: requeued after an expired lease, sent again
    after a lost message, failed out of attempts."""

    expired: list = field(default_factory=list)
    lost: list = field(default_factory=list)
    given_up: list = field(default_factory=list)


@dataclass(frozen=True)
class Ledger:
    """The lease protocol over one table (see the module docstring).

    Parameters
    ----------
    model : type
        The ORM class; it has ``state`` and ``updated_at`` columns and the
        three lease columns named below.
    key : tuple of str
        The primary key's columns; a key is a scalar for one column, else a tuple.
    queued, running, succeeded, failed : str
        The table's spelling of the four states.
    max_attempts : int, str or None
        The attempt limit: a number, the name of a column holding it, or None (no limit).
    name : str
        What a row is called in the log.
    owner_column, expires_column, attempts_column : str
        The lease holder, the lease's end and the attempts so far (default
        ``lease_owner``, ``lease_expires_at``, ``attempts``).
    """

    model: type
    key: tuple[str, ...]
    queued: str = JobState.QUEUED
    running: str = JobState.RUNNING
    succeeded: str = JobState.SUCCEEDED
    failed: str = JobState.FAILED
    max_attempts: int | str | None = None
    name: str = "row"
    owner_column: str = "lease_owner"
    expires_column: str = "lease_expires_at"
    attempts_column: str = "attempts"

    @property
    def _owner(self):
        return getattr(self.model, self.owner_column)

    @property
    def _expires(self):
        return getattr(self.model, self.expires_column)

    @property
    def _attempts(self):
        return getattr(self.model, self.attempts_column)

    # -- conditions ---------------------------------------------------------------------

    def is_key(self, key: Hashable) -> list:
        """The conditions selecting the row of ``key``."""
        values = key if len(self.key) > 1 else (key,)
        return [getattr(self.model, c) == v for c, v in zip(self.key, values, strict=True)]

    def takeable(self, now: datetime, previous_owner: str | None = None):
        """Queued, or running under an expired lease or under ``previous_owner``."""
        m = self.model
        return or_(m.state == self.queued,
                   and_(m.state == self.running,
                        or_(self._expires < now,
                            self._owner == previous_owner if previous_owner else false())))

    def held_by(self, owner: str):
        """Running under ``owner``'s lease."""
        return and_(self.model.state == self.running, self._owner == owner)

    def _limit(self):
        if isinstance(self.max_attempts, str):
            return getattr(self.model, self.max_attempts)
        return self.max_attempts

    def attempts_left(self):
        limit = self._limit()
        return true() if limit is None else self._attempts < limit

    # -- changes ------------------------------------------------------------------------

    def _change(self, bind: Session | Engine, key: Hashable, where, values: dict) -> bool:
        return change_one(bind, update(self.model).where(*self.is_key(key), *where).values(**values)
                          .execution_options(synchronize_session=False))

    def claim(self, bind: Session | Engine, key: Hashable, owner: str, lease_seconds: float, *,
              now: datetime | None = None, previous_owner: str | None = None, where=(), **values) -> bool:
        """Take the row for ``owner`` with a lease of ``lease_seconds`` (see :meth:`takeable`)
        when it has attempts left and ``where`` holds, setting ``values`` besides; True when taken."""
        now = now or utcnow()
        return self._change(bind, key, (self.attempts_left(), self.takeable(now, previous_owner), *where), {
            "state": self.running, self.owner_column: owner, self.attempts_column: self._attempts + 1,
            self.expires_column: now + timedelta(seconds=lease_seconds), "updated_at": now, **values})

    def heartbeat(self, bind: Session | Engine, key: Hashable, owner: str, lease_seconds: float,
                  **values) -> bool:
        """Extend ``owner``'s lease to ``lease_seconds`` from now, setting ``values``; False when
        the lease is lost."""
        return self._change(bind, key, (self.held_by(owner),),
                            {self.expires_column: utcnow() + timedelta(seconds=lease_seconds), **values})

    def complete(self, bind: Session | Engine, key: Hashable, owner: str, **values) -> bool:
        """Mark ``owner``'s row succeeded with ``values``; False when the lease is lost."""
        return self._finish(bind, key, owner, self.succeeded, values)

    def fail(self, bind: Session | Engine, key: Hashable, owner: str, **values) -> bool:
        """Mark ``owner``'s row failed with ``values``; False when the lease is lost."""
        return self._finish(bind, key, owner, self.failed, values)

    def _finish(self, bind, key, owner: str, state: str, values: dict) -> bool:
        return self._change(bind, key, (self.held_by(owner),),
                            {"state": state, self.expires_column: None, "updated_at": utcnow(), **values})

    def retry(self, bind: Session | Engine, key: Hashable, owner: str, *, now: datetime | None = None,
              **failed) -> str | None:
        """After ``owner``'s attempt failed in a way another attempt may not: back to queued (lease
        cleared) when the row has attempts left, else failed with ``failed`` values, in one
        transaction.

        Returns the row's new state (:attr:`queued`: the caller sends it again; :attr:`failed`:
        out of attempts), or None when ``owner`` lost the lease (nothing changed).
        """
        if not isinstance(bind, Session):
            with Session(bind) as session:
                state = self.retry(session, key, owner, now=now, **failed)
                session.commit()
            return state
        if self.requeue(bind, key, self.held_by(owner), self.attempts_left(), now=now):
            return self.queued
        if self._finish(bind, key, owner, self.failed, failed):
            return self.failed
        return None

    def exhausted(self, now: datetime):
        """Takeable but out of attempts."""
        limit = self._limit()
        return and_(false() if limit is None else self._attempts >= limit, self.takeable(now))

    def give_up(self, bind: Session | Engine, key: Hashable, now: datetime | None = None, **values) -> bool:
        """Fail the row, with ``values``, if it is takeable but has used all its attempts."""
        now = now or utcnow()
        return self._change(bind, key, (self.exhausted(now),),
                            {"state": self.failed, self.expires_column: None, "updated_at": now, **values})

    def requeue(self, bind: Session | Engine, key: Hashable, *where, now: datetime | None = None,
                **values) -> bool:
        """Put the row back to queued (lease cleared, sent at ``now``) when ``where`` holds."""
        return self._change(bind, key, where, {"state": self.queued, self.owner_column: None,
                                               self.expires_column: None, "updated_at": now or utcnow(),
                                               **values})

    def mark_sent(self, bind: Session | Engine, key: Hashable, now: datetime | None = None) -> bool:
        """Record that the queued row's message was sent now (the sweep's clock)."""
        return self.requeue(bind, key, self.model.state == self.queued, now=now)

    # -- the sweep ----------------------------------------------------------------------

    def sweep(self, engine: Engine, send: Callable[[Hashable], bool], queue_empty: Callable[[], bool],
              give_up: Callable[[Hashable, int], bool], *, grace_s: float, now: datetime | None = None,
              where=(), **requeued) -> SweepResult:
        """Put back rows whose worker died and rows whose queue message was lost.

        * running with an expired lease: back to queued (with ``requeued`` values) and
          sent again, or handed to ``give_up(key, attempts)`` when out of attempts;
        * queued and last sent more than ``grace_s`` ago while ``queue_empty()`` (every
          message a worker holds belongs to a running row, so an empty queue and an
          unclaimed row mean its message is gone), or more than 10 minutes ago whatever
          the queue holds: sent again.

        Only rows where ``where`` holds are swept. Each change is conditional and only
        the sweeper whose change matched calls ``send(key)``, so several sweep at once
        safely (a duplicate message would be harmless anyway: a claim refuses a taken row).
        """
        m, now = self.model, now or utcnow()
        keys = [getattr(m, c) for c in self.key]
        limit = self._limit()
        result = SweepResult()
        with Session(engine) as session:
            expired = session.execute(
                select(*keys, self._attempts, limit if limit is not None else literal(None))
                .where(m.state == self.running, self._expires < now, *where)).all()
            waiting = session.execute(
                select(*keys, m.updated_at)
                .where(m.state == self.queued, m.updated_at < now - timedelta(seconds=grace_s), *where)).all()
        for *key, attempts, most in expired:
            key = self._key(key)
            if most is not None and attempts >= most:
                if give_up(key, attempts):
                    result.given_up.append(key)
                continue
            if self.requeue(engine, key, m.state == self.running, self._expires < now, now=now,
                            **requeued):
                log.warning("%s %s: lease expired (worker lost), queued again", self.name, key)
                if send(key):
                    result.expired.append(key)
        if not waiting:
            return result
        empty = queue_empty()
        stale = now - timedelta(seconds=STALE_QUEUED_S)
        for *key, updated_at in waiting:
            key = self._key(key)
            if (empty or updated_at < stale) and self.requeue(engine, key, m.state == self.queued,
                                                              m.updated_at == updated_at, now=now):
                log.warning("%s %s: queued but not on the queue, sent again", self.name, key)
                if send(key):
                    result.lost.append(key)
        return result

    def _key(self, values: list) -> Hashable:
        return tuple(values) if len(self.key) > 1 else values[0]


class Heartbeat:
    """Renews a claim's lease from a daemon thread while the work runs.

    It writes at most once per ``tick`` seconds when :meth:`update` gave new
    values, and at least every quarter of the lease, so a renewal may be late
    by three quarters of the lease before the lease runs out. :attr:`lost` is
    set once another worker has taken the row over.

    Parameters
    ----------
    engine : Engine
        The database.
    ledger : Ledger
        The table.
    key : hashable
        The row.
    owner : str
        The lease holder.
    lease_seconds : float
        The lease each renewal grants.
    tick : float
        The shortest time between two writes, seconds (at most an eighth of the lease).
    """

    def __init__(self, engine: Engine, ledger: Ledger, key: Hashable, owner: str, lease_seconds: float,
                 tick: float = 1.0):
        self.engine, self.ledger, self.key, self.owner = engine, ledger, key, owner
        self.lease_seconds = lease_seconds
        self.tick = min(tick, lease_seconds / 8)
        self.lost = threading.Event()
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._values: dict[str, Any] = {}
        self._thread = threading.Thread(target=self._run, name=f"lease-{str(key)[:8]}", daemon=True)

    def update(self, **values) -> None:
        """Values to write with the next renewal."""
        with self._lock:
            self._values.update(values)

    def _run(self) -> None:
        last_renewal = time.monotonic()
        while not self._stop.wait(self.tick):
            with self._lock:
                values, self._values = self._values, {}
            if not values and time.monotonic() - last_renewal < self.lease_seconds / 4:
                continue
            try:
                held = self.ledger.heartbeat(self.engine, self.key, self.owner, self.lease_seconds, **values)
            except Exception as exc:  # a database hiccup: the lease still has time left
                log.warning("%s %s: could not renew the lease: %s", self.ledger.name, self.key, exc)
                continue
            last_renewal = time.monotonic()
            if not held:
                log.warning("%s %s: lease lost to another worker", self.ledger.name, self.key)
                self.lost.set()
                return

    def __enter__(self) -> Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *_exc) -> None:
        self._stop.set()
        self._thread.join()


#: Fit jobs (:mod:`worker.ledger`); the attempt limit is the row's ``max_attempts``.
FIT_JOBS = Ledger(FitJob, ("id",), max_attempts="max_attempts", name="fit job")

#: Preview renders (:mod:`worker.render_tasks`, :mod:`store.previews`): no attempt limit.
PREVIEWS = Ledger(Preview, ("cache_key",), queued=PreviewState.QUEUED, running=PreviewState.RENDERING,
                  succeeded=PreviewState.READY, failed=PreviewState.FAILED, name="preview")

#: Textile work units (:mod:`worker.textile_tasks`), keyed by ``(job id, index)``.
TEXTILE_UNITS = Ledger(TextileUnit, ("job_id", "index"), queued=UnitState.QUEUED, running=UnitState.RUNNING,
                       succeeded=UnitState.DONE, failed=UnitState.FAILED, max_attempts=MAX_UNIT_ATTEMPTS,
                       name="textile unit")

#: The planning of textile jobs (:mod:`worker.textile_plan`): planned succeeds as ``running``
#: (its units then run), under the job's ``plan_*`` lease columns.
TEXTILE_PLANS = Ledger(TextileJob, ("id",), queued=TextileState.QUEUED, running=TextileState.PLANNING,
                       succeeded=TextileState.RUNNING, failed=TextileState.FAILED,
                       max_attempts=MAX_PLAN_ATTEMPTS, name="textile job plan", owner_column="plan_owner",
                       expires_column="plan_expires_at", attempts_column="plan_attempts")
