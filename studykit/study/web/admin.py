"""Operator routes: ``GET|HEAD /healthz`` and the response export ``GET /admin/export.csv``.

The export needs ``Authorization: Bearer <token>`` with the admin token of
:func:`check_admin_token` (``$STUDYKIT_ADMIN_TOKEN`` by default); without a token the
endpoint is disabled (403). Its CSV has exactly the columns of
:data:`studykit.study.export.EXPORT_COLUMNS`, with the real item ids of the definition.
"""

from __future__ import annotations

import hmac
import string

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response
from starlette.concurrency import run_in_threadpool

from studykit.errors import SurveyError, SurveyRequestError

from .context import web

__all__ = ["ADMIN_TOKEN_ENV", "MIN_ADMIN_TOKEN", "check_admin_token", "router"]

ADMIN_TOKEN_ENV = "STUDYKIT_ADMIN_TOKEN"
MIN_ADMIN_TOKEN = 16
_TOKEN_CHARS = set(string.ascii_letters + string.digits + string.punctuation)

router = APIRouter()


def check_admin_token(token: str | None) -> str | None:
    """The admin token as given, or None (export disabled) for None or "".

    Refused at start-up (:class:`SurveyError`): fewer than 16 characters, or any character
    that is not printable ASCII other than a space. A token with spaces could never match
    (the ``Authorization`` header's credential is taken without surrounding blanks), so a
    16-space token used to be accepted and made the export unreachable.
    """
    if token is None or token == "":
        return None
    hint = "generate one with python -c 'import secrets; print(secrets.token_urlsafe(32))'"
    bad = sorted({repr(ch) for ch in token if ch not in _TOKEN_CHARS})
    if bad:
        raise SurveyError(f"{ADMIN_TOKEN_ENV}: only printable ASCII without spaces is allowed, found {bad[:5]}; {hint}")
    if len(token) < MIN_ADMIN_TOKEN:
        raise SurveyError(f"{ADMIN_TOKEN_ENV} must be at least {MIN_ADMIN_TOKEN} characters, got {len(token)}; {hint}")
    return token


@router.api_route("/healthz", methods=["GET", "HEAD"])
async def healthz(request: Request):
    return {"status": "ok", "study": web(request).definition.title}


@router.get("/admin/export.csv")
async def export_csv(request: Request):
    ctx = web(request)
    if ctx.admin_token is None:
        raise SurveyRequestError(403, f"the admin export is disabled; start the server with {ADMIN_TOKEN_ENV} set")
    scheme, _, credential = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(credential.strip().encode("utf-8", "replace"),
                                                             ctx.admin_token.encode()):
        return JSONResponse({"detail": "admin token required: send Authorization: Bearer <token>"},
                            status_code=401, headers={"www-authenticate": "Bearer"})
    from ..export import responses_csv

    text, n = await run_in_threadpool(responses_csv, ctx.store.path)
    return Response(text, media_type="text/csv; charset=utf-8",
                    headers={"content-disposition": 'attachment; filename="responses.csv"',
                             "x-answers": str(n), "cache-control": "no-store"})
