"""Pages of an API key's jobs: the one query behind ``GET /fits`` and ``GET /textiles``."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import func, select
from sqlalchemy.orm import Session

__all__ = ["JobsPage", "key_jobs"]


@dataclass(frozen=True)
class JobsPage:
    """One page of jobs and how many there are in all."""

    rows: list
    total: int


def key_jobs(session: Session, model: type, owner_id: str, *, state: str | None = None, limit: int,
             offset: int) -> JobsPage:
    """The jobs of API key ``owner_id`` in a job table, newest first, one page of them.

    Parameters
    ----------
    session : Session
        The request's session.
    model : type
        The job table's ORM class (:class:`~store.models.FitJob`, :class:`~store.models.TextileJob`):
        it has ``owner_id``, ``state``, ``created_at`` and ``id`` columns.
    owner_id : str
        The API key.
    state : str or None
        Only the jobs in this state; None for all.
    limit, offset : int
        The page: at most ``limit`` jobs after the first ``offset`` (jobs made at the same
        moment in the order of their ids).

    Returns
    -------
    JobsPage
        The page's rows and the number of the key's jobs in ``state``.
    """
    q = select(model).where(model.owner_id == owner_id)
    if state is not None:
        q = q.where(model.state == state)
    total = session.scalar(select(func.count()).select_from(q.subquery()))
    rows = session.scalars(q.order_by(model.created_at.desc(), model.id).limit(limit).offset(offset)).all()
    return JobsPage(list(rows), total)
