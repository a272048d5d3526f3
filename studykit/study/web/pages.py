"""The participant's HTML pages: consent → demographics → items → thank-you.

Plain HTML forms that work without JavaScript (``survey.js`` only adds a button that plays
both clips together). Every POST answers with a 303 to the next step, so reloading a page
never resubmits. Pages are rendered with Jinja2 autoescaping and sent with
``Cache-Control: no-store``; clips and stills are static files (:mod:`.media`).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, RedirectResponse

from studykit.errors import SurveyRequestError

from .context import WebContext, base_of, web
from .models import (
    EXPERIENCE,
    GENDERS,
    MAX_AGE,
    AnswerForm,
    DemographicsForm,
    StartForm,
    parse_form,
    read_form,
    validate,
)

__all__ = ["router"]

router = APIRouter()
_SIDES = ("left", "right")


def _form_body(model) -> dict[str, Any]:
    """OpenAPI description of a urlencoded form body (the handlers read it themselves)."""
    schema = model.model_json_schema()
    return {"requestBody": {"required": True, "content": {"application/x-www-form-urlencoded": {"schema": schema}}}}


def _redirect(request: Request, path: str) -> RedirectResponse:
    return RedirectResponse(base_of(request) + path, status_code=303)


@router.get("/", response_class=HTMLResponse)
async def consent(request: Request, q: str | None = None):
    ctx = web(request)
    ids = ctx.definition.questionnaire_ids
    if q is not None and q not in ids:
        raise SurveyRequestError(404, f"unknown questionnaire {q[:40]!r}; this study has {ids}")
    return ctx.page(request, "consent.html", questionnaire=q)


@router.post("/start", openapi_extra=_form_body(StartForm))
async def start(request: Request):
    ctx = web(request)
    try:
        form = read_form(await request.body(), request.headers.get("content-type", ""), StartForm)
    except SurveyRequestError as exc:
        exc.back = ""
        raise
    p = await ctx.survey.anew_participant(form.q or None)
    return _redirect(request, f"/p/{p.token}/demographics")


@router.get("/p/{token}")
async def resume(request: Request, token: str):
    ctx = web(request)
    return _redirect(request, ctx.step_path(ctx.survey.participant(token)))


def _demographics_page(ctx: WebContext, request: Request, p, values: dict[str, Any], error: str | None = None,
                       status: int = 200):
    return ctx.page(request, "demographics.html", status=status, p=p, genders=GENDERS, experience=EXPERIENCE,
                    min_age=ctx.definition.min_age, max_age=MAX_AGE, error=error, values=values)


@router.get("/p/{token}/demographics", response_class=HTMLResponse)
async def demographics_form(request: Request, token: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    if ctx.store.answers_of(p.token):
        return _redirect(request, ctx.step_path(p))  # final once an item is answered
    self_described = p.gender is not None and p.gender not in GENDERS
    values = {"age": "" if p.age is None else p.age, "experience": p.experience or "",
              "gender": "self" if self_described else (p.gender or ""),
              "gender_text": p.gender if self_described else ""}
    return _demographics_page(ctx, request, p, values)


@router.post("/p/{token}/demographics", openapi_extra=_form_body(DemographicsForm))
async def demographics_submit(request: Request, token: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    raw = parse_form(await request.body(), request.headers.get("content-type", ""), DemographicsForm)
    try:
        values = validate(DemographicsForm, raw, {"min_age": ctx.definition.min_age}).values(ctx.definition.min_age)
    except SurveyRequestError as exc:
        # Shown again as typed (escaped), so the participant only fixes what was wrong.
        values = {k: raw.get(k, "") for k in ("age", "gender", "gender_text", "experience")}
        return _demographics_page(ctx, request, p, values, error=exc.message, status=exc.status)
    await ctx.survey.aset_demographics(p, values)
    return _redirect(request, ctx.step_path(ctx.survey.participant(token)))


def _item_context(ctx: WebContext, p, item) -> dict[str, Any]:
    q = ctx.definition.questionnaire(p.questionnaire)
    order = [it.id for it in ctx.survey.items(p)]
    done, total = ctx.survey.progress(p)
    left, right = ctx.clip_paths(p, item)
    return {"p": p, "q": q, "item": item, "position": order.index(item.id) + 1, "done": done, "total": total,
            "clips": {"left": left, "right": right}, "targets": [ctx.media_path(t) for t in item.targets],
            "action": ctx.item_path(p, item), "first": done == 0}


@router.get("/p/{token}/item/{item_id}", response_class=HTMLResponse)
async def item_page(request: Request, token: str, item_id: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    if not p.has_demographics:
        return _redirect(request, f"/p/{p.token}/demographics")
    item = ctx.survey.item(p, item_id)
    if item.id in ctx.store.answers_of(p.token):
        return _redirect(request, ctx.step_path(p))
    await ctx.store.arecord_view(p.token, item.id)
    return ctx.page(request, "item.html", **_item_context(ctx, p, item))


@router.post("/p/{token}/item/{item_id}", openapi_extra=_form_body(AnswerForm))
async def item_submit(request: Request, token: str, item_id: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    item = ctx.survey.item(p, item_id)
    try:
        form = read_form(await request.body(), request.headers.get("content-type", ""), AnswerForm)
    except SurveyRequestError as exc:
        exc.back = ctx.item_path(p, item)
        raise
    if not p.has_demographics:
        raise SurveyRequestError(409, "please fill in the questions about yourself first",
                                 back=f"/p/{p.token}/demographics")
    try:
        await ctx.survey.aanswer(p, item, int(form.answer))
    except SurveyRequestError as exc:
        exc.back = f"/p/{p.token}"
        raise
    return _redirect(request, ctx.step_path(p))


@router.get("/p/{token}/done", response_class=HTMLResponse)
async def done(request: Request, token: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    kind, _ = ctx.survey.next_step(p)
    if kind != "done":
        return _redirect(request, ctx.step_path(p))
    answered, total = ctx.survey.progress(p)
    return ctx.page(request, "done.html", p=p, answered=answered, total=total, experience=EXPERIENCE)


# Stable per-participant links to the media, for front ends of their own (the pages link
# the static files directly): a redirect to /media/<name>, resolved from the placement.


@router.get("/p/{token}/clip/{item_id}/{side}")
async def clip(request: Request, token: str, item_id: str, side: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    item = ctx.survey.item(p, item_id)
    if side not in _SIDES:
        raise SurveyRequestError(404, f"side must be one of {list(_SIDES)}")
    return RedirectResponse(base_of(request) + ctx.clip_paths(p, item)[_SIDES.index(side)], status_code=307,
                            headers={"cache-control": "no-store"})


@router.get("/p/{token}/target/{item_id}/{index}")
async def target(request: Request, token: str, item_id: str, index: str):
    ctx = web(request)
    p = ctx.survey.participant(token)
    item = ctx.survey.item(p, item_id)
    # ASCII digits only: str.isdigit() accepts "²", which int() refuses (that was a 500).
    n = int(index) if index.isascii() and index.isdigit() and len(index) <= 4 else -1
    if not 0 <= n < len(item.targets):
        raise SurveyRequestError(404, f"target index must be 0..{len(item.targets) - 1}")
    return RedirectResponse(base_of(request) + ctx.media_path(item.targets[n]), status_code=307,
                            headers={"cache-control": "no-store"})
