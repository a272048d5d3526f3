"""No request gets a 5xx: every route of the app is fuzzed, not only the answer endpoint.

Two fuzzers:

- our own (hypothesis): the routes are read from the app itself (so a route added later is
  fuzzed without editing this file); each gets random methods, path parameters (valid
  tokens, item ids and media names as well as hostile text), query strings, content types
  and bodies;
- schemathesis (if installed; it is not a dependency of the project): cases generated from
  the app's OpenAPI document, valid and invalid, sent once as generated and once with a
  real participant's token and item id so they get past the 404 of an unknown token.
"""

from __future__ import annotations

import json
import re
import sqlite3
import urllib.parse

import pytest
from fastapi.routing import APIRoute
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.errors import Unsatisfiable
from starlette.routing import Mount

from .test_app import api_participant, start

_hostile_text = st.one_of(
    st.text(max_size=40),
    st.sampled_from(["²", "٣", "１", "..", "%2e%2e", "%00", "'; DROP TABLE answers;--", "<script>", " " * 20,
                     "A" * 24, "0", "-1", "99999999999999999999", "left", "right", "ang-01", "lookat-02"]),
)
_json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8,
)
_field_names = st.sampled_from(["answer", "consent", "q", "age", "gender", "gender_text", "experience",
                                "questionnaire", "x", ""])
_bodies = st.one_of(
    st.just(b""),
    st.binary(max_size=120),
    st.dictionaries(_field_names, _json_values, max_size=5).map(lambda d: json.dumps(d).encode()),
    _json_values.map(lambda v: json.dumps(v).encode()),
    st.lists(st.tuples(_field_names, st.text(max_size=12)), max_size=5).map(
        lambda pairs: urllib.parse.urlencode(pairs).encode()),
)
_content_types = st.sampled_from(["application/json", "application/x-www-form-urlencoded", "text/plain",
                                  "multipart/form-data; boundary=x", "application/json; charset=latin-1", ""])
_methods = st.sampled_from(["GET", "HEAD", "POST", "PUT", "DELETE", "PATCH", "OPTIONS"])


def _templates(app) -> list[tuple[str, set[str]]]:
    """(path template, methods) of every route and mount of ``app``."""
    out = []

    def walk(routes, prefix: str):
        for route in routes:
            if isinstance(route, APIRoute):
                out.append((prefix + route.path, set(route.methods)))
            elif isinstance(route, Mount):
                out.append((prefix + route.path + "/{path}", {"GET", "HEAD"}))
            elif hasattr(route, "original_router"):  # FastAPI >= 0.16x keeps included routers whole
                walk(route.original_router.routes, prefix + route.include_context.prefix)
            else:
                raise AssertionError(f"route of an unknown kind, not fuzzed: {route!r}")

    walk(app.routes, "")
    return out


@pytest.fixture()
def fixtures(client):
    """Valid values for each path parameter: a participant with demographics, one without."""
    ready = api_participant(client)
    fresh = start(client)
    items = [it["id"] for it in ready["items"]]
    page = client.get(f"/p/{ready['token']}/item/{items[0]}").text
    media = [m.split("/")[-1] for m in re.findall(r'"(/media/[^"]+)"', page)]
    return {"token": [ready["token"], fresh], "item_id": items, "side": ["left", "right"], "index": ["0", "1"],
            "path": media + ["style.css", "survey.js"]}


@pytest.mark.parametrize("examples_per_route", [
    pytest.param(6, id="quick"),
    pytest.param(60, id="thorough", marks=pytest.mark.slow),
])
def test_every_route_is_fuzzed_without_a_5xx(client, fixtures, examples_per_route):
    templates = _templates(client.app)
    assert len(templates) >= 14, templates  # pages, API, admin, static and media mounts
    for template, methods in templates:
        names = re.findall(r"{(\w+)(?::\w+)?}", template)

        @settings(max_examples=examples_per_route, deadline=None, database=None,
                  suppress_health_check=list(HealthCheck))
        @given(
            values=st.fixed_dictionaries({
                n: st.one_of(st.sampled_from(fixtures.get(n, ["x"])), _hostile_text) for n in names}),
            method=st.one_of(st.sampled_from(sorted(methods)), _methods),
            query=st.dictionaries(st.sampled_from(["q", "x", "answer"]), st.text(max_size=10), max_size=2),
            body=_bodies,
            content_type=_content_types,
            auth=st.sampled_from([None, "Bearer " + "x" * 30, "Basic abc", "Bearer "]),
        )
        def run(values, method, query, body, content_type, auth):
            path = template
            for name, value in values.items():
                path = re.sub(r"{%s(?::\w+)?}" % name, urllib.parse.quote(value, safe=""), path)
            headers = {"content-type": content_type} if content_type else {}
            if auth:
                headers["authorization"] = auth
            r = client.request(method, path, params=query, content=body if method not in ("GET", "HEAD") else None,
                               headers=headers, follow_redirects=False)
            assert r.status_code < 500, (template, method, path, body[:80], r.text[:300])
            assert r.headers["x-content-type-options"] == "nosniff", (template, path)

        run()
    con = sqlite3.connect(client.db_path)
    try:
        bad = con.execute("SELECT count(*) FROM answers WHERE answer NOT IN (1, 2, 3, 4, 5) "
                          "OR typeof(answer) != 'integer'").fetchone()[0]
        ages = con.execute("SELECT count(*) FROM participants WHERE age IS NOT NULL AND "
                           "(age < 18 OR age > 120 OR typeof(age) != 'integer')").fetchone()[0]
    finally:
        con.close()
    assert bad == 0 and ages == 0


@pytest.mark.slow
def test_schemathesis_finds_no_5xx_on_the_openapi_routes(client, fixtures):
    schemathesis = pytest.importorskip("schemathesis", reason="schemathesis is not installed (not a dependency)")
    from schemathesis.generation import GenerationMode

    raw = client.app.openapi()
    assert {"/api/participants", "/p/{token}/item/{item_id}", "/admin/export.csv"} <= set(raw["paths"])
    schema = schemathesis.openapi.from_dict(raw)
    real = {"token": fixtures["token"][0], "item_id": fixtures["item_id"][0]}
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 12

    def send(case):
        kwargs = case.as_transport_kwargs(base_url="http://testserver")
        kwargs.pop("base_url", None)
        url = kwargs.pop("url")
        kwargs.pop("cookies", None)
        return client.request(kwargs.pop("method"), url.replace("http://testserver", ""), follow_redirects=False,
                              **{k: v for k, v in kwargs.items() if k in ("headers", "params", "json", "data",
                                                                           "content")})

    negative_impossible: list[str] = []
    for operation in operations:
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):

            @settings(max_examples=15, deadline=None, database=None, suppress_health_check=list(HealthCheck))
            @given(case=operation.as_strategy(generation_mode=mode))
            def run(case):
                r = send(case)
                assert r.status_code < 500, (case.path, case.method, r.text[:300])
                if case.path_parameters:
                    for name, value in real.items():
                        if name in case.path_parameters:
                            case.path_parameters[name] = value
                    r = send(case)
                    assert r.status_code < 500, (case.path, case.method, case.path_parameters, r.text[:300])

            try:
                run()
            except Unsatisfiable:
                # nothing to make invalid (e.g. GET /healthz has no parameters and no body)
                assert mode is GenerationMode.NEGATIVE, operation.label
                negative_impossible.append(operation.label)
    assert len(negative_impossible) < len(operations)
