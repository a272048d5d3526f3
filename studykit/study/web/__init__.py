"""The survey web app, one module per concern.

- :mod:`.app`: :func:`create_app` / :func:`app_from_files` assemble the FastAPI app;
- :mod:`.models`: pydantic request bodies (``extra="forbid"``) and how bodies are read;
- :mod:`.survey`: the participant logic independent of HTTP (:class:`Survey`) and the
  sign-up limit;
- :mod:`.pages`: the HTML pages; :mod:`.api`: the JSON API; :mod:`.admin`: health and the
  response export; :mod:`.media`: clips and stills as static files;
- :mod:`.middleware`: body limit, security headers, the last-resort 500;
  :mod:`.context`: what the routes share.

``survey/README.md`` documents the routes, running behind a reverse proxy and the limits.
"""

from __future__ import annotations

from .admin import ADMIN_TOKEN_ENV, MIN_ADMIN_TOKEN, check_admin_token
from .app import (
    ASSETS_ENV,
    DEFAULT_MAX_PARTICIPANTS,
    DEFAULT_SIGNUP_LIMIT,
    app_from_files,
    assets_dir,
    create_app,
)
from .models import EXPERIENCE, GENDERS, MAX_AGE
from .survey import SignupLimit, Survey

__all__ = [
    "ADMIN_TOKEN_ENV",
    "ASSETS_ENV",
    "DEFAULT_MAX_PARTICIPANTS",
    "DEFAULT_SIGNUP_LIMIT",
    "EXPERIENCE",
    "GENDERS",
    "MAX_AGE",
    "MIN_ADMIN_TOKEN",
    "SignupLimit",
    "Survey",
    "app_from_files",
    "assets_dir",
    "check_admin_token",
    "create_app",
]
