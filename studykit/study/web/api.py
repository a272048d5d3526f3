"""The JSON API: the participant's steps for clients of their own (and the load benchmark).

``POST /api/participants`` (consent, optionally the questionnaire and the demographics, in
one transaction) → ``POST /api/p/<token>/demographics`` (if not sent at sign-up) →
``POST /api/p/<token>/answers/<item>`` for each item of ``GET /api/p/<token>``. Item ids
are the opaque URL ids; a participant's clips are ``GET /p/<token>/clip/<item>/left`` and
``.../right`` (redirects to the static files). Errors are ``{"detail": message}``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from studykit.errors import SurveyRequestError

from ..storage import Participant
from .context import WebContext, web
from .models import Answer, Demographics, NewParticipant, read_json

__all__ = ["router", "participant_json"]

router = APIRouter(prefix="/api")


def _json_body(model) -> dict[str, Any]:
    """OpenAPI description of a JSON body (the handlers read it themselves, see models)."""
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": model.model_json_schema()}}}}


def participant_json(ctx: WebContext, p: Participant) -> dict[str, Any]:
    """The participant's state: token, questionnaire, items (URL id, answer or null), next step."""
    answered = ctx.store.answers_of(p.token)
    kind, nxt = ctx.survey.next_step(p)
    return {
        "token": p.token,
        "questionnaire": p.questionnaire,
        "has_demographics": p.has_demographics,
        "items": [{"id": ctx.survey.url_id(it), "answer": answered.get(it.id)} for it in ctx.survey.items(p)],
        "next": ctx.survey.url_id(nxt) if nxt is not None else kind,
    }


def _context(ctx: WebContext) -> dict[str, Any]:
    return {"min_age": ctx.definition.min_age}


@router.post("/participants", status_code=201, openapi_extra=_json_body(NewParticipant))
async def new_participant(request: Request):
    ctx = web(request)
    body = read_json(await request.body(), request.headers.get("content-type", ""), NewParticipant, _context(ctx))
    p = await ctx.survey.anew_participant(body.questionnaire, body.demographics())
    return JSONResponse(participant_json(ctx, p), status_code=201)


@router.get("/p/{token}")
async def participant(request: Request, token: str):
    ctx = web(request)
    return participant_json(ctx, ctx.survey.participant(token))


@router.post("/p/{token}/demographics", openapi_extra=_json_body(Demographics))
async def demographics(request: Request, token: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    body = read_json(await request.body(), request.headers.get("content-type", ""), Demographics, _context(ctx))
    await ctx.survey.aset_demographics(p, body.values())
    return participant_json(ctx, ctx.survey.participant(token))


@router.post("/p/{token}/answers/{item_id}", openapi_extra=_json_body(Answer))
async def answer(request: Request, token: str, item_id: str):
    # The hot path under load: indexed reads run on the loop (tens of µs), the write is
    # awaited from the group-committing writer thread; no thread-pool hop.
    ctx = web(request)
    p = ctx.survey.participant(token)
    item = ctx.survey.item(p, item_id)
    body = read_json(await request.body(), request.headers.get("content-type", ""), Answer)
    if not p.has_demographics:
        raise SurveyRequestError(409, "send the demographics first (POST /api/p/<token>/demographics)")
    result, done_n, total = await ctx.survey.aanswer(p, item, body.answer)
    return JSONResponse({"status": result.status, "item": ctx.survey.url_id(item), "answer": result.answer,
                         "answered_at": result.answered_at, "answered": done_n, "total": total})
