"""The Celery app of this process, configured from :mod:`store.settings` (see :mod:`worker.broker`)."""

from __future__ import annotations

from celery import Celery

from store.settings import Settings
from worker.broker import make_celery

__all__ = ["app", "app_for"]

app = make_celery()

_apps: dict[str, Celery] = {}


def app_for(settings: Settings | None = None) -> Celery:
    """The app of this process (``settings`` None or on its broker), else one per broker URL."""
    if settings is None or settings.broker_url == app.conf.broker_url:
        return app
    if settings.broker_url not in _apps:
        _apps[settings.broker_url] = make_celery(settings)
    return _apps[settings.broker_url]

