"""Error responses of the API: RFC 9457 problem bodies, and the request-body size limit."""

from __future__ import annotations

from fastapi.responses import JSONResponse

PROBLEM = "application/problem+json"


def problem(status: int, title: str, detail: str, errors: list[dict] | None = None
            ) -> JSONResponse:
    """An RFC 9457 problem response."""
    body = {"type": "about:blank", "title": title, "status": status, "detail": detail}
    if errors:
        body["errors"] = errors
    return JSONResponse(body, status_code=status, media_type=PROBLEM)


class _BodyTooLarge(Exception):
    """Raised into the application when the request body passes the limit."""


class BodyLimit:
    """ASGI middleware: a request body over ``max_bytes`` gets a 413 problem response.

    A declared Content-Length over the limit is refused before the application
    runs; otherwise the bytes read through ``receive`` are counted (chunked
    uploads have no Content-Length), and once they pass the limit the
    application's own reply is dropped and the same 413 is sent instead.
    """

    def __init__(self, app, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    def too_large(self) -> JSONResponse:
        """The 413 problem response."""
        return problem(413, "Content Too Large", f"the body exceeds {self.max_bytes} bytes")

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope["headers"]).get(b"content-length", b"")
        if length.isdigit() and int(length) > self.max_bytes:
            return await self.too_large()(scope, receive, send)
        total = 0
        exceeded = started = False

        async def counted_receive():
            nonlocal total, exceeded
            message = await receive()
            if message["type"] == "http.request":
                total += len(message.get("body", b""))
                if total > self.max_bytes:
                    exceeded = True
                    raise _BodyTooLarge
            return message

        async def guarded_send(message) -> None:
            nonlocal started
            if exceeded and not started:
                return
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, counted_receive, guarded_send)
        except _BodyTooLarge:
            if started:
                raise
        if exceeded and not started:
            await self.too_large()(scope, receive, send)
