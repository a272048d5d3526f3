"""ASGI middleware of the survey: body limit, security headers, and the last-resort 500.

:class:`Harden` buffers request bodies up to ``max_bytes`` (413 beyond, 400 for a bad
``Content-Length``), adds security headers to every response, and turns an exception that
no route handled into a 500 whose message fits the route (only an answer route says the
answer was not stored). The log line names the route with participant tokens replaced by
``<token>``: URLs carry the token, which is the participant's only credential.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Awaitable, Callable

__all__ = ["SECURITY_HEADERS", "redact_path", "is_answer_route", "Harden"]

log = logging.getLogger("studykit.survey")

SECURITY_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"x-frame-options", b"DENY"),
    (
        b"content-security-policy",
        b"default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; "
        b"media-src 'self'; form-action 'self'; base-uri 'none'; frame-ancestors 'none'",
    ),
]

_TOKEN_SEGMENT = re.compile(r"(/p/)[^/]*")
_ANSWER_ROUTE = re.compile(r"^(/api)?/p/[^/]+/(answers|item)/[^/]+/?$")

#: ``render(scope, status, message) -> (content type, body)`` of an error response.
ErrorRenderer = Callable[[dict, int, str], tuple[bytes, bytes]]


def _route_path(scope) -> str:
    path, root = scope.get("path", ""), scope.get("root_path", "").rstrip("/")
    if root and path.startswith(root + "/"):
        path = path[len(root):]
    return path


def redact_path(path: str) -> str:
    """``path`` with the participant token of ``/p/<token>`` and ``/api/p/<token>`` removed."""
    return _TOKEN_SEGMENT.sub(r"\1<token>", path)


def is_answer_route(method: str, path: str) -> bool:
    """Whether ``method path`` (app-relative) stores an answer."""
    return method == "POST" and bool(_ANSWER_ROUTE.match(path))


def _json_error(_scope, _status: int, message: str) -> tuple[bytes, bytes]:
    return b"application/json", json.dumps({"detail": message}).encode()


class Harden:
    """See the module docstring. ``render_error`` draws the 500 page (JSON by default)."""

    def __init__(self, app, max_bytes: int, render_error: ErrorRenderer | None = None):
        self.app = app
        self.max_bytes = max_bytes
        self.render_error = render_error or _json_error

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def hardened_send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message = dict(message)
                message["headers"] = list(message.get("headers", [])) + SECURITY_HEADERS
            await send(message)

        length = dict(scope.get("headers", [])).get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > self.max_bytes):
            if length.isdigit():
                await self._refuse(hardened_send, 413, f"request body larger than {self.max_bytes} bytes")
            else:
                await self._refuse(hardened_send, 400, "bad Content-Length header")
            return
        body = b""
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body += message.get("body", b"")
            if len(body) > self.max_bytes:
                await self._refuse(hardened_send, 413, f"request body larger than {self.max_bytes} bytes")
                return
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay():
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        try:
            await self.app(scope, replay, hardened_send)
        except Exception as exc:  # the last resort: every other error has its own 4xx
            method, path = scope.get("method", "?"), _route_path(scope)
            log.error("survey: unexpected %s on %s %s", type(exc).__name__, method, redact_path(path),
                      exc_info=(type(exc), exc, exc.__traceback__))
            if started:
                return  # the response is half sent; the connection closes
            if is_answer_route(method, path):
                message = "internal error; the answer was not stored, please send it again"
            else:
                message = "internal error; please try again"
            content_type, payload = self.render_error(scope, 500, message)
            await self._send(hardened_send, 500, content_type, payload)

    @staticmethod
    async def _send(send: Callable[[dict], Awaitable[None]], status: int, content_type: bytes, payload: bytes,
                    close: bool = False) -> None:
        headers = [(b"content-type", content_type), (b"content-length", str(len(payload)).encode()),
                   (b"cache-control", b"no-store")]
        if close:
            headers.append((b"connection", b"close"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": payload})

    async def _refuse(self, send, status: int, message: str) -> None:
        await self._send(send, status, b"application/json", json.dumps({"detail": message}).encode(), close=True)
