"""Yarn rows: the one place a yarn is written to the library."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy.orm import Session

from store.models import YARN_SOURCES, Yarn, new_id, utcnow

__all__ = ["add_yarn"]


def add_yarn(session: Session, *, name: str, source: str, params: dict[str, Any], owner_id: str | None,
             material: str | None = None, notes: str = "", parent_id: str | None = None,
             fit_job_id: str | None = None, yarn_id: str | None = None,
             created_at: datetime | None = None) -> Yarn:
    """Add a yarn to ``session`` (flushed, not committed) and return it.

    Parameters
    ----------
    session : Session
        The caller's transaction.
    name, material, notes : str
        What the library shows.
    source : str
        One of :data:`store.models.YARN_SOURCES`.
    params : dict
        ``YarnParams.model_dump()``, validated by the caller.
    owner_id : str or None
        The owning API key; None for a preset.
    parent_id, fit_job_id : str or None
        The yarn it was derived from, the fit job that made it.
    yarn_id : str or None
        A given id (the presets' stable ones); default a fresh one.
    created_at : datetime or None
        Default now.

    Returns
    -------
    Yarn
        The new row.
    """
    if source not in YARN_SOURCES:
        raise ValueError(f"unknown yarn source {source!r}")
    yarn = Yarn(id=yarn_id or new_id(), name=name, material=material, notes=notes, owner_id=owner_id,
                parent_id=parent_id, source=source, params=params, fit_job_id=fit_job_id,
                created_at=created_at or utcnow())
    session.add(yarn)
    session.flush()
    return yarn
