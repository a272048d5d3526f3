"""What every route of the survey needs: the study, its store, the templates, media URLs.

One :class:`WebContext` per app (``request.app.state.web``); the routers of
:mod:`.pages`, :mod:`.api` and :mod:`.admin` read it with :func:`web`.
"""

from __future__ import annotations

import dataclasses
import urllib.parse
from pathlib import Path
from typing import Any

from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response

from ..definition import Item, StudyDefinition
from ..storage import Participant, ResponseStore
from .survey import Survey

__all__ = ["WebContext", "web", "base_of", "is_api"]


def base_of(request_or_scope) -> str:
    """The proxy's URL prefix (``--root-path``), without a trailing slash."""
    scope = request_or_scope.scope if isinstance(request_or_scope, Request) else request_or_scope
    return scope.get("root_path", "").rstrip("/")


def is_api(scope) -> bool:
    """Whether a request is for the JSON API (errors as JSON) rather than a page (errors as HTML)."""
    # uvicorn puts the root path into the path, other servers may not.
    path, root = scope.get("path", ""), base_of(scope)
    if root and path.startswith(root + "/"):
        path = path[len(root):]
    return path.startswith(("/api/", "/admin/", "/healthz", "/media/"))


@dataclasses.dataclass
class WebContext:
    definition: StudyDefinition
    store: ResponseStore
    survey: Survey
    templates: Any  # jinja2.Environment
    media_url: dict[Path, str]  # absolute media path -> app-relative URL
    admin_token: str | None

    # ------------------------------------------------------------------ responses

    def page(self, request_or_scope, name: str, status: int = 200, **context) -> HTMLResponse:
        html = self.render(request_or_scope, name, **context)
        return HTMLResponse(html, status_code=status, headers={"cache-control": "no-store"})

    def render(self, request_or_scope, name: str, **context) -> str:
        return self.templates.get_template(name).render(base=base_of(request_or_scope), study=self.definition,
                                                       **context)

    def error(self, request: Request, status: int, message: str, back: str | None = None,
              headers: dict[str, str] | None = None) -> Response:
        if is_api(request.scope):
            return JSONResponse({"detail": message}, status_code=status, headers=headers)
        response = self.page(request, "error.html", status=status, status_code=status, message=message, back=back)
        response.headers.update(headers or {})
        return response

    def error_body(self, scope, status: int, message: str) -> tuple[bytes, bytes]:
        """``(content type, body)`` of an error for the middleware's last-resort 500."""
        if is_api(scope):
            import json

            return b"application/json", json.dumps({"detail": message}).encode()
        html = self.render(scope, "error.html", status_code=status, message=message, back=None)
        return b"text/html; charset=utf-8", html.encode("utf-8")

    # ------------------------------------------------------------------ URLs

    def item_path(self, p: Participant, item: Item) -> str:
        """App-relative URL of the page of ``item`` for ``p``."""
        return f"/p/{p.token}/item/{urllib.parse.quote(self.survey.url_id(item))}"

    def step_path(self, p: Participant) -> str:
        """App-relative URL of the participant's next step."""
        kind, item = self.survey.next_step(p)
        if kind == "item":
            return self.item_path(p, item)
        return f"/p/{p.token}/{kind}"

    def media_path(self, relative: str) -> str:
        """App-relative URL of a media file of the definition (``/media/<opaque name>``)."""
        return self.media_url[self.definition.media_file(relative)]

    def clip_paths(self, p: Participant, item: Item) -> tuple[str, str]:
        """URLs of the clips shown left and right to ``p``."""
        left, right = self.survey.sides(p, item)
        return self.media_path(item.clips[left]), self.media_path(item.clips[right])


def web(request: Request) -> WebContext:
    return request.app.state.web
