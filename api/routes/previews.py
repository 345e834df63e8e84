"""Mitsuba 3 preview renders of a yarn, rendered once by a worker and cached by content.

``GET /yarns/{id}/preview.png`` names the picture with
:func:`core.render.preview_cache_key` (parameters + options + generator,
renderer and Mitsuba versions). A ``ready`` row answers the PNG from the blob
store, with the cache key as its ETag; otherwise the row is created (or put
back) as ``queued``, the key goes to the render queue
(:func:`worker.render_tasks.enqueue_render`), and the answer is 202 with a
``Retry-After``. Previews outlive the yarn that first asked for them: they are
keyed by content, and another yarn with the same parameters shares them.

A request without an API key renders on a budget: smaller images, fewer samples
and a shorter yarn (``anon_preview_max_*``), at most ``anon_renders_per_hour``
new renders per client address, and none while ``max_queued_renders`` renders
wait; a cached picture is always answered.
"""

from __future__ import annotations

from datetime import timedelta
from typing import Annotated, Literal

from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from sqlalchemy import and_, func, select, update
from sqlalchemy.exc import IntegrityError

from api.deps import BlobsDep, OptionalKey, SessionDep
from api.errors import ERROR_RESPONSES, ApiError
from api.ratelimit import RateLimiter
from api.schemas import stored_params
from core.errors import ParameterError
from core.render import preview_cache_key
from store.models import Preview, Yarn, utcnow

__all__ = ["router", "PreviewPending"]

router = APIRouter(tags=["previews"], responses=ERROR_RESPONSES)

#: Seconds a client is asked to wait before asking again.
RETRY_AFTER_S = {"queued": 2, "rendering": 1}
CACHE_CONTROL = "public, max-age=86400"
#: A row still ``queued`` this long after it was last enqueued has lost its message
#: (the broker restarted, say) and is enqueued again.
REENQUEUE_AFTER_S = 30.0


class PreviewPending(BaseModel):
    """The preview is not rendered yet: ask again after ``retry_after`` seconds."""

    state: Literal["queued", "rendering"]
    retry_after: int


def _etag_matches(etag: str, if_none_match: str | None) -> bool:
    if not if_none_match:
        return False
    tags = [t.strip().removeprefix("W/") for t in if_none_match.split(",")]
    return "*" in tags or etag in tags


def _pending(state: str) -> JSONResponse:
    wait = RETRY_AFTER_S[state]
    return JSONResponse({"state": state, "retry_after": wait}, status_code=202,
                        headers={"Retry-After": str(wait), "Cache-Control": "no-store"})


def _requeue(session, cache_key: str, condition) -> bool:
    """Move the row back to ``queued`` when ``condition`` holds; True for the one request that did."""
    done = session.execute(
        update(Preview).where(Preview.cache_key == cache_key, condition)
        .values(state="queued", lease_owner=None, lease_expires_at=None, updated_at=utcnow())
        .execution_options(synchronize_session=False)
    )
    session.commit()
    return done.rowcount == 1


def _create(session, row: Preview) -> bool:
    """Insert the queued row; False when a concurrent request inserted it first."""
    session.add(row)
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        return False
    return True


def _check_budget(request: Request, options: dict) -> None:
    """Refuse what a caller without a key may not render (the budget in the module docstring)."""
    settings = request.app.state.settings
    if options["width"] * options["height"] > settings.anon_preview_max_pixels:
        raise ApiError(403, "needs_key", f"width x height: without an API key a preview has at most "
                       f"{settings.anon_preview_max_pixels} pixels", "width")
    if options["spp"] > settings.anon_preview_max_spp:
        raise ApiError(403, "needs_key", f"spp: without an API key a preview has at most "
                       f"{settings.anon_preview_max_spp} samples per pixel", "spp")
    if options["length"] > settings.anon_preview_max_length:
        raise ApiError(403, "needs_key", f"length: without an API key a preview shows at most "
                       f"{settings.anon_preview_max_length} cm", "length")


def _take_render(request: Request, session, anonymous: bool, options: dict) -> None:
    """Refuse a new render an anonymous caller may not have (size, queue cap, quota), else
    count it against the caller's quota."""
    if not anonymous:
        return
    _check_budget(request, options)
    settings = request.app.state.settings
    waiting = session.scalar(select(func.count()).select_from(Preview)
                             .where(Preview.state.in_(("queued", "rendering"))))
    if waiting >= settings.max_queued_renders:
        raise ApiError(429, "queue_full", f"{waiting} renders are waiting (the limit "
                       "max_queued_renders); ask again later, or with an API key",
                       headers={"Retry-After": "30"})
    wait = request.app.state.render_quota.acquire(
        "ip:" + str(request.client.host if request.client else "?"))
    if wait > 0:
        raise ApiError(429, "rate_limited", f"at most {settings.anon_renders_per_hour} new preview "
                       "renders per hour without an API key",
                       headers={"Retry-After": RateLimiter.retry_after(wait)})


def _enqueue(request: Request, cache_key: str) -> None:
    from worker.app import app_for
    from worker.render_tasks import enqueue_render

    enqueue_render(cache_key, app_for(request.app.state.settings))


@router.get(
    "/yarns/{yarn_id}/preview.png", summary="A Mitsuba 3 preview render of the yarn (cached)",
    response_class=Response,
    responses={200: {"content": {"image/png": {}}, "description": "The PNG; ETag = its cache key"},
               202: {"model": PreviewPending, "description": "Rendering; ask again after Retry-After s"},
               304: {"description": "Not modified (If-None-Match matched the ETag)"}},
)
def get_preview(
    yarn_id: str,
    request: Request,
    session: SessionDep,
    blobs: BlobsDep,
    key: OptionalKey,
    width: Annotated[int, Query(ge=16, le=1024, description="image width, pixels")] = 512,
    height: Annotated[int, Query(ge=16, le=1024, description="image height, pixels")] = 256,
    spp: Annotated[int, Query(ge=1, le=256, description="samples per pixel")] = 32,
    length: Annotated[float, Query(gt=0, le=5.0, description="length of yarn shown, cm")] = 1.0,
    seed: Annotated[int, Query(ge=0, le=2**32 - 1, description="generator and sampler seed")] = 0,
    if_none_match: Annotated[str | None, Header()] = None,
) -> Response:
    yarn = session.get(Yarn, yarn_id) if len(yarn_id) <= 64 else None
    if yarn is None:
        raise ApiError(404, "not_found", f"no yarn with id {yarn_id!r}", "yarn_id")
    options = {"width": width, "height": height, "spp": spp, "length": length, "seed": seed}
    anonymous = key is None
    try:
        cache_key = preview_cache_key(stored_params(yarn.params), **options)
    except ParameterError as exc:
        raise ApiError(422, "invalid", str(exc)) from None
    etag = f'"{cache_key}"'
    headers = {"ETag": etag, "Cache-Control": CACHE_CONTROL}
    # The key names the picture's content: a client holding it holds the picture.
    if _etag_matches(etag, if_none_match):
        return Response(status_code=304, headers=headers)

    row = session.get(Preview, cache_key)
    if row is None:
        _take_render(request, session, anonymous, options)
        created = _create(session, Preview(cache_key=cache_key, yarn_id=yarn.id, params=yarn.params,
                                           options=options, width=width, height=height, spp=spp))
        if created:
            _enqueue(request, cache_key)
            return _pending("queued")
        row = session.get(Preview, cache_key)

    if row.state == "ready":
        try:
            png = blobs.read_bytes(row.blob_key)
        except (FileNotFoundError, KeyError):  # the blob went missing: render it again
            if _requeue(session, cache_key, Preview.state == "ready"):
                _enqueue(request, cache_key)
            return _pending("queued")
        return Response(png, media_type="image/png", headers=headers)
    if row.state == "failed":
        if not row.retryable:
            raise ApiError(422, "render_failed", f"the preview cannot be rendered: {row.error}")
        _take_render(request, session, anonymous, options)
        if _requeue(session, cache_key, and_(Preview.state == "failed", Preview.retryable.is_(True))):
            _enqueue(request, cache_key)
        return _pending("queued")

    now = utcnow()
    if row.state == "rendering":
        if row.lease_expires_at is not None and row.lease_expires_at < now and _requeue(
                session, cache_key, and_(Preview.state == "rendering", Preview.lease_expires_at < now)):
            _enqueue(request, cache_key)  # its worker died
            return _pending("queued")
        return _pending("rendering")
    # queued: a message that has waited long is taken as lost and sent again (a copy is harmless)
    stale = now - timedelta(seconds=REENQUEUE_AFTER_S)
    if row.updated_at < stale and _requeue(
            session, cache_key, and_(Preview.state == "queued", Preview.updated_at < stale)):
        _enqueue(request, cache_key)
    return _pending("queued")
