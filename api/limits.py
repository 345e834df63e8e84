"""Request limits applied before any route runs (a pure ASGI middleware):

* URLs with NUL characters are refused (422): no database stores them;
* a rate limit per verified API key, else per client address (429 + Retry-After): a key
  value counts as a key only when the database knows it (a valid key is remembered for
  30 s), so made-up keys share their address's allowance; the count is shared through
  Redis when the service runs on it;
* the upload size: a body announced larger than ``max_upload_bytes`` (plus room for the
  multipart framing) is refused with 413 before it is read, and a body sent without a
  length is cut off with 413 as soon as it passes that size.
"""

from __future__ import annotations

import threading
import time

from anyio import to_thread
from sqlalchemy import Engine, select
from starlette.exceptions import HTTPException

from api.errors import error_response
from api.keys import hash_secret
from api.ratelimit import RateLimiter, make_limiter
from store.models import ApiKey
from store.settings import Settings

__all__ = ["LimitsMiddleware"]

_FRAMING_ALLOWANCE = 1 << 20  # multipart boundaries and form fields around the files
_EXEMPT = ("/health",)


class KnownKeys:
    """Which API key hashes are valid keys (id by hash), remembered for ``ttl_s`` seconds."""

    def __init__(self, engine: Engine, ttl_s: float = 30.0, max_entries: int = 100_000):
        self.engine, self.ttl_s, self.max_entries = engine, ttl_s, max_entries
        self._known: dict[str, tuple[str, float]] = {}
        self._lock = threading.Lock()

    def get(self, digest: str) -> str | None:
        """The key id of ``digest`` if it was verified recently (no database access)."""
        hit = self._known.get(digest)
        return hit[0] if hit is not None and hit[1] > time.monotonic() else None

    def verify(self, digest: str) -> str | None:
        """Look ``digest`` up in the database; a valid, unrevoked key is remembered."""
        with self.engine.connect() as conn:
            key_id = conn.scalar(select(ApiKey.id).where(ApiKey.key_hash == digest,
                                                         ApiKey.revoked_at.is_(None)))
        if key_id is not None:
            with self._lock:
                if len(self._known) >= self.max_entries:
                    self._known.clear()
                self._known[digest] = (key_id, time.monotonic() + self.ttl_s)
        return key_id


class LimitsMiddleware:
    def __init__(self, app, settings: Settings, engine: Engine):
        self.app = app
        self.settings = settings
        self.limiter = make_limiter(settings.rate_limit_per_minute, 60.0, settings, "rl")
        self.keys = KnownKeys(engine)
        self.max_body = settings.max_upload_bytes + _FRAMING_ALLOWANCE

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        if "\x00" in scope["path"] or b"%00" in scope.get("query_string", b""):
            resp = error_response(422, "invalid", "the URL must not contain NUL characters")
            return await resp(scope, receive, send)
        headers = dict(scope.get("headers") or ())
        if scope["path"] not in _EXEMPT and self.limiter.capacity > 0:
            secret = headers.get(b"x-api-key")
            digest = hash_secret(secret.decode("latin-1")) if secret else None
            key_id = self.keys.get(digest) if digest else None
            if digest and key_id is None:  # one indexed lookup, as the route's own key check
                key_id = await to_thread.run_sync(self.keys.verify, digest)
            caller = f"key:{key_id}" if key_id else "ip:" + str((scope.get("client") or ("?",))[0])
            wait = await to_thread.run_sync(self.limiter.acquire, caller)
            if wait > 0:
                resp = error_response(
                    429, "rate_limited",
                    f"too many requests: at most {self.settings.rate_limit_per_minute} per minute",
                    headers={"Retry-After": RateLimiter.retry_after(wait)})
                return await resp(scope, receive, send)
        length = headers.get(b"content-length")
        if length is not None:
            try:
                n = int(length)
            except ValueError:
                n = -1
            if n < 0:
                resp = error_response(400, "bad_request", "Content-Length is not a byte count")
                return await resp(scope, receive, send)
            if n > self.max_body:
                resp = error_response(
                    413, "too_large",
                    f"request body of {n} bytes exceeds the upload limit of "
                    f"{self.settings.max_upload_bytes} bytes")
                return await resp(scope, receive, send)
        return await self.app(scope, self._counting(receive), send)

    def _counting(self, receive):
        """``receive`` that stops a body once it passes the limit (413 through the app's
        HTTP error handler, so the answer has the usual error shape)."""
        seen = 0

        async def counted():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_body:
                    raise HTTPException(413, f"request body exceeds the upload limit of "
                                             f"{self.settings.max_upload_bytes} bytes")
            return message

        return counted
