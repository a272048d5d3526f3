"""The survey web app (FastAPI): :func:`create_app` assembles pages, API, admin and media.

Participants get an opaque token (``secrets.token_urlsafe``) in their URL, so a participant
who closes the page can continue from the same link, also after a server restart.

Blinding: a participant never sees method names or item ids (which name the baseline):
items are addressed by opaque URL ids, clips by opaque static file names, and the page
decides from the participant's recorded placement seed which clip is left
(:mod:`studykit.study.placement`).

Bad input never gets a 5xx: unknown tokens, items, questionnaires or media are 404;
malformed bodies 400; wrong content types 415; bodies over ``max_body_bytes`` 413; values
of the wrong type or out of range, and unknown fields, 422; a different answer to an item
already answered, or demographics after the first answer, 409 (the first is kept); too
many sign-ups 429 (rate) or 403 (``max_participants``). Every message says what was
expected. Every query is parameterised (:mod:`studykit.study.storage`).

Start-up imports nothing of NumPy, pandas or SciPy, so that a restart after a crash takes
well under a second (measured by ``benchmarks/survey.py``).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from studykit.errors import SurveyError, SurveyRequestError

from ..definition import StudyDefinition, load_definition
from ..storage import ResponseStore
from .admin import ADMIN_TOKEN_ENV, check_admin_token
from .media import MediaFiles, media_names
from .survey import SignupLimit, Survey

__all__ = ["ASSETS_ENV", "DEFAULT_SIGNUP_LIMIT", "DEFAULT_MAX_PARTICIPANTS", "assets_dir", "templates_env",
           "create_app", "app_from_files"]

ASSETS_ENV = "STUDYKIT_SURVEY_ASSETS"
#: (sign-ups per second on average, sign-ups at once): 18,000 an hour, far above any real
#: study (the paper had 279 participants), and a burst as large as a class starting together.
DEFAULT_SIGNUP_LIMIT = (5.0, 500)
#: Participants a database takes before sign-ups are refused (bounds its size, ~300 B each).
DEFAULT_MAX_PARTICIPANTS = 20_000


def assets_dir() -> Path:
    """The folder with ``templates/`` and ``static/`` of the survey (``survey/`` of the
    repository, or ``$STUDYKIT_SURVEY_ASSETS``)."""
    env = os.environ.get(ASSETS_ENV)
    folder = Path(env) if env else Path(__file__).resolve().parents[3] / "survey"
    if not (folder / "templates").is_dir() or not (folder / "static").is_dir():
        raise SurveyError(
            f"survey assets not found in {folder} (need templates/ and static/); run from a "
            f"studykit checkout or set {ASSETS_ENV} to the survey/ folder"
        )
    return folder


def templates_env(assets: str | os.PathLike[str] | None = None, compile_all: bool = False):
    """The Jinja2 environment of the survey pages (autoescaping on for every template);
    ``compile_all`` compiles every template now instead of on first use."""
    from jinja2 import Environment, FileSystemLoader, select_autoescape

    folder = Path(assets) if assets is not None else assets_dir()
    env = Environment(
        loader=FileSystemLoader(folder / "templates"),
        autoescape=select_autoescape(enabled_extensions=("html",), default_for_string=True, default=True),
    )
    if compile_all:
        for name in env.list_templates(extensions=["html"]):
            env.get_template(name)
    return env


def create_app(
    definition: StudyDefinition,
    db_path: str | os.PathLike[str],
    *,
    admin_token: str | None = None,
    assets: str | os.PathLike[str] | None = None,
    max_body_bytes: int = 16 * 1024,
    synchronous: str = "FULL",
    signup_limit: tuple[float, int] | None = DEFAULT_SIGNUP_LIMIT,
    max_participants: int | None = DEFAULT_MAX_PARTICIPANTS,
    templates=None,
):
    """The ASGI app serving ``definition`` with answers in the SQLite file ``db_path``.

    ``admin_token`` defaults to ``$STUDYKIT_ADMIN_TOKEN``; None or empty disables the export
    endpoint, a short or blank one is refused (:func:`check_admin_token`). ``assets`` is the
    folder with ``templates/`` and ``static/`` (:func:`assets_dir` by default).
    ``synchronous`` is SQLite's durability level. ``signup_limit`` is ``(rate per s,
    burst)`` of new participants over all clients (None: unlimited; simulations that
    create thousands of participants in-process pass None), ``max_participants`` the
    most a database takes (None: no cap). ``templates`` is a prepared Jinja2 environment
    (:func:`templates_env`; the server's supervisor prepares one for all its workers).
    """
    from fastapi import FastAPI, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.staticfiles import StaticFiles
    from starlette.exceptions import HTTPException as StarletteHTTPException

    from . import admin, api, pages
    from .context import WebContext
    from .middleware import Harden

    if admin_token is None:
        admin_token = os.environ.get(ADMIN_TOKEN_ENV)
    admin_token = check_admin_token(admin_token)
    folder = Path(assets) if assets is not None else assets_dir()
    names = media_names(definition)
    limiter = SignupLimit(*signup_limit) if signup_limit is not None else None
    store = ResponseStore(db_path, definition.digest, synchronous=synchronous)
    survey = Survey(definition, store, max_participants=max_participants, signup_limit=limiter)
    env = templates if templates is not None else templates_env(folder)
    ctx = WebContext(definition=definition, store=store, survey=survey, templates=env,
                     media_url={path: f"/media/{name}" for name, path in names.items()}, admin_token=admin_token)

    @contextlib.asynccontextmanager
    async def lifespan(_app):
        yield
        store.close()

    # The OpenAPI document is not served (no need to publish the API's shape to everyone);
    # app.openapi() builds it for the tests' fuzzing.
    app = FastAPI(title=definition.title, docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan)
    app.state.web = ctx
    # Kept for callers of the earlier single-module app (tests, notebooks).
    app.state.survey = survey
    app.state.store = store
    app.include_router(pages.router)
    app.include_router(api.router)
    app.include_router(admin.router)
    app.mount("/static", StaticFiles(directory=folder / "static"), name="static")
    app.mount("/media", MediaFiles(names), name="media")

    @app.exception_handler(SurveyRequestError)
    async def _refused(request: Request, exc: SurveyRequestError):
        headers = None
        if exc.status == 429:
            headers = {"retry-after": "".join(ch for ch in exc.message if ch.isdigit()) or "1"}
        return ctx.error(request, exc.status, exc.message, exc.back, headers=headers)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        message = {404: "no such page", 405: "method not allowed here"}.get(exc.status_code, str(exc.detail))
        return ctx.error(request, exc.status_code, message, headers=getattr(exc, "headers", None))

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        return ctx.error(request, 422, "the request is not valid: " + "; ".join(
            f"{'.'.join(map(str, e.get('loc', ())))}: {e.get('msg')}" for e in exc.errors()[:3]))

    app.add_middleware(Harden, max_bytes=max_body_bytes, render_error=ctx.error_body)
    return app


def app_from_files(definition_path: str | os.PathLike[str], db_path: str | os.PathLike[str] | None = None, **kwargs):
    """:func:`create_app` for a definition file; ``db_path`` defaults to
    ``<definition>.sqlite`` beside it."""
    definition = load_definition(definition_path)
    if db_path is None:
        db_path = Path(definition_path).with_suffix(".sqlite")
    return create_app(definition, db_path, **kwargs)
