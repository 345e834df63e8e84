"""``HEAD`` on every ``GET`` route (RFC 9110 9.3.2): the request runs as ``GET`` and the
answer keeps its status and headers (``Content-Length`` included) but no body. Once the
headers are out, a further body write fails as if the client had gone, so a streamed body
(geometry) stops being generated instead of being made and thrown away."""

from __future__ import annotations

from starlette.requests import ClientDisconnect

__all__ = ["HeadAsGet"]


class HeadAsGet:
    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] != "HEAD":
            return await self.app(scope, receive, send)
        ended = False

        async def head_send(message):
            nonlocal ended
            if message["type"] == "http.response.start":
                return await send(message)
            if ended:
                raise OSError("HEAD: no body is sent")
            ended = True
            await send({"type": "http.response.body", "body": b"", "more_body": False})
            if message.get("more_body", False):
                raise OSError("HEAD: no body is sent")

        # ASGI 2.4: a response learns of a gone client from a failing send
        inner = {**scope, "method": "GET", "asgi": {**scope.get("asgi", {}), "spec_version": "2.4"}}
        try:
            await self.app(inner, receive, head_send)
        except (ClientDisconnect, OSError):
            if not ended:
                raise
