"""The survey web app through FastAPI's TestClient: flow, idempotency, bad input, export."""

from __future__ import annotations

import csv
import io
import re
import sqlite3

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from studykit.errors import SurveyError
from studykit.study import EXPORT_COLUMNS, ResponseStore, create_app, placement

from .conftest import ADMIN

AUTH = {"authorization": f"Bearer {ADMIN}"}


def start(client, q: str | None = None) -> str:
    data = {"consent": "yes", **({"q": q} if q else {})}
    r = client.post("/start", data=data, follow_redirects=False)
    assert r.status_code == 303, r.text
    token = re.fullmatch(r"/p/([A-Za-z0-9_-]+)/demographics", r.headers["location"]).group(1)
    return token


def demographics(client, token, age="25", gender="female", experience="hobby", gender_text=None):
    data = {"age": age, "gender": gender, "experience": experience}
    if gender_text is not None:
        data["gender_text"] = gender_text
    return client.post(f"/p/{token}/demographics", data=data, follow_redirects=False)


def api_participant(client, **extra):
    body = {"consent": True, "age": 30, "gender": "male", "experience": "none", **extra}
    r = client.post("/api/participants", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def real_id(client, url_id: str) -> str:
    """The definition's item id of an item's opaque URL id."""
    return client.app.state.survey.url_ids()[url_id]


def export(client) -> list[dict[str, str]]:
    r = client.get("/admin/export.csv", headers=AUTH)
    assert r.status_code == 200, r.text
    lines = r.text.splitlines()
    assert lines[0].split(",") == list(EXPORT_COLUMNS)
    return list(csv.DictReader(io.StringIO(r.text)))


def test_full_html_flow_records_the_sides_shown(client, definition):
    token = start(client, "INTENT")
    assert client.get(f"/p/{token}/demographics").status_code == 200
    r = demographics(client, token)
    assert r.status_code == 303
    given_answers = {}
    location = r.headers["location"]
    for n in range(1, 5):
        page = client.get(location)
        assert page.status_code == 200
        assert f"Video pair {n} of 4" in page.text
        for label in definition.questionnaires[0].answer_labels:
            assert label in page.text
        # blinded: no method, no baseline, no item id (it names the baseline) in the page
        assert not re.search(r"ours|lookat|\bang\b|ang-0", page.text), page.text
        item = location.rsplit("/", 1)[1]
        given_answers[real_id(client, item)] = n
        r = client.post(location, data={"answer": str(n)}, follow_redirects=False)
        assert r.status_code == 303
        location = r.headers["location"]
    assert location == f"/p/{token}/done"
    done = client.get(location)
    assert "Thank you" in done.text and "All 4 answers are saved" in done.text

    rows = export(client)
    assert len(rows) == 4
    seed = int(rows[0]["placement_seed"])
    for row in rows:
        item = definition.questionnaire("INTENT").item(row["item"])
        assert (row["left_method"], row["right_method"]) == placement(seed, row["item"], "ours", item.baseline)
        assert int(row["answer"]) == given_answers[row["item"]]
        assert row["questionnaire"] == "INTENT" and row["shot_id"] == item.shot_id
        assert (row["age"], row["gender"], row["experience"]) == ("25", "female", "hobby")
        assert row["started_at"] <= row["answered_at"] and row["answered_at"].endswith("Z")


def test_clips_are_served_per_side_without_naming_the_method(client, definition):
    p = api_participant(client, questionnaire="AESTHETICS")
    token, item_id = p["token"], p["items"][0]["id"]
    row = client.post(f"/api/p/{token}/answers/{item_id}", json={"answer": 1}).json()
    assert row["status"] == "recorded"
    rows = export(client)
    left_method = rows[0]["left_method"]
    item = definition.questionnaire("AESTHETICS").item(rows[0]["item"])
    assert rows[0]["item"] == real_id(client, item_id)  # the export keeps the real item id
    redirect = client.get(f"/p/{token}/clip/{item_id}/left", follow_redirects=False)
    assert redirect.status_code == 307 and re.fullmatch(r"/media/[0-9a-f]{24}\.mp4", redirect.headers["location"])
    left = client.get(f"/p/{token}/clip/{item_id}/left")
    assert left.status_code == 200 and left.headers["content-type"] == "video/mp4"
    assert left.content == definition.media_file(item.clips[left_method]).read_bytes()
    partial = client.get(f"/p/{token}/clip/{item_id}/right", headers={"range": "bytes=0-9"})
    assert partial.status_code == 206 and len(partial.content) == 10
    assert client.get(f"/p/{token}/clip/{item_id}/middle").status_code == 404
    assert client.get(f"/p/{token}/target/{item_id}/0").status_code == 200
    assert client.get(f"/p/{token}/target/{item_id}/1").status_code == 404


def test_resubmission_is_idempotent_and_first_answer_wins(client):
    p = api_participant(client)
    token, item = p["token"], p["items"][0]["id"]
    first = client.post(f"/api/p/{token}/answers/{item}", json={"answer": 2})
    again = client.post(f"/api/p/{token}/answers/{item}", json={"answer": 2})
    assert (first.json()["status"], again.json()["status"]) == ("recorded", "unchanged")
    changed = client.post(f"/api/p/{token}/answers/{item}", json={"answer": 5})
    assert changed.status_code == 409 and "first answer is kept" in changed.json()["detail"]
    html = client.post(f"/p/{token}/item/{item}", data={"answer": "2"}, follow_redirects=False)
    assert html.status_code == 303
    rows = export(client)
    assert [(r["item"], r["answer"]) for r in rows] == [(real_id(client, item), "2")]


def test_questionnaires_are_balanced(client):
    qs = [api_participant(client)["questionnaire"] for _ in range(4)]
    assert sorted(qs) == ["AESTHETICS", "AESTHETICS", "INTENT", "INTENT"]


@pytest.mark.parametrize(
    "body, status, message",
    [
        ({"answer": 0}, 422, "between 1 and 5"),
        ({"answer": 6}, 422, "between 1 and 5"),
        ({"answer": "3"}, 422, "not a string"),
        ({"answer": 3.0}, 422, "integer"),
        ({"answer": True}, 422, "integer"),
        ({"answer": None}, 422, "integer"),
        ({"answer": 3, "left": "ours"}, 422, "unexpected field"),
        ({}, 422, "missing field"),
    ],
)
def test_bad_answers_are_4xx_with_a_message(client, body, status, message):
    p = api_participant(client)
    r = client.post(f"/api/p/{p['token']}/answers/{p['items'][0]['id']}", json=body)
    assert r.status_code == status and message in r.json()["detail"]


def test_bad_requests_are_4xx_with_a_message(client):
    p = api_participant(client)
    token, item = p["token"], p["items"][0]["id"]
    url = f"/api/p/{token}/answers/{item}"
    cases = [
        (client.post(url, content=b"{answer: 3", headers={"content-type": "application/json"}), 400, "not valid"),
        (client.post(url, content=b"[3]", headers={"content-type": "application/json"}), 422, "JSON object"),
        (client.post(url, content=b'{"answer": NaN}', headers={"content-type": "application/json"}), 400, "not valid"),
        (client.post(url, content=b"\xff\xfe", headers={"content-type": "application/json"}), 400, "UTF-8"),
        (client.post(url, data={"answer": "3"}), 415, "JSON"),
        (client.post(url, content=b"[" * 5000, headers={"content-type": "application/json"}), 400, "not valid"),
        (client.post(url, content=b'{"answer": 3, "x": "' + b"a" * 20000 + b'"}',
                     headers={"content-type": "application/json"}), 413, "larger than"),
        (client.post(f"/api/p/{'A' * 24}/answers/{item}", json={"answer": 3}), 404, "unknown participant"),
        (client.post(f"/api/p/x'; DROP TABLE answers;--/answers/{item}", json={"answer": 3}), 404, "unknown participant"),
        (client.post(f"/api/p/{token}/answers/nope", json={"answer": 3}), 404, "unknown item"),
        (client.post(f"/api/p/{token}/answers/{item}'--", json={"answer": 3}), 404, "unknown item"),
        (client.get(f"/p/{token}/item/nope"), 404, "unknown item"),
        (client.get("/p/not-a-token"), 404, "unknown participant"),
        (client.post("/api/participants", json={"consent": False}), 422, "consent"),
        (client.post("/api/participants", json={"consent": True, "questionnaire": "X"}), 404, "unknown questionnaire"),
        (client.post("/api/participants", json={"consent": True, "age": 30}), 422, "all of age"),
        (client.post("/api/participants", json={"consent": True, "age": 12, "gender": "male", "experience": "none"}),
         422, "age must be between"),
        (client.post("/api/participants", json={"consent": True, "age": 30, "gender": "x", "experience": "guru"}),
         422, "experience must be one of"),
        (client.post("/start", data={"q": "INTENT"}), 422, "consent box"),
        (client.get("/?q=<script>"), 404, "unknown questionnaire"),
        (client.put(url, json={"answer": 3}), 405, "not allowed"),
    ]
    for response, status, message in cases:
        assert response.status_code == status, (response.request.url, response.text[:300])
        assert message in response.text, (response.request.url, response.text[:300])


def test_huge_chunked_body_is_413(client):
    p = api_participant(client)

    def chunks():
        for _ in range(40):
            yield b"x" * 1024

    r = client.post(f"/api/p/{p['token']}/answers/{p['items'][0]['id']}", content=chunks(),
                    headers={"content-type": "application/json"})
    assert r.status_code == 413


def test_answers_need_demographics_first(client):
    token = start(client)
    item = client.get(f"/api/p/{token}").json()["items"][0]["id"]
    r = client.post(f"/api/p/{token}/answers/{item}", json={"answer": 3})
    assert r.status_code == 409 and "demographics first" in r.json()["detail"]
    page = client.get(f"/p/{token}/item/{item}", follow_redirects=False)
    assert page.status_code == 303 and page.headers["location"].endswith("/demographics")


def test_demographics_form_rejects_bad_values_with_a_message(client):
    token = start(client)
    for data, message in [
        ({"age": "abc", "gender": "male", "experience": "none"}, "whole number"),
        ({"age": "200", "gender": "male", "experience": "none"}, "between 18 and 120"),
        ({"age": "30", "gender": "robot", "experience": "none"}, "gender must be one of"),
        ({"age": "30", "gender": "self", "gender_text": "=HYPERLINK(1)", "experience": "none"}, "may not start"),
        ({"age": "30", "gender": "self", "gender_text": "a\x00b", "experience": "none"}, "control"),
        ({"age": "30", "gender": "self", "gender_text": "x" * 65, "experience": "none"}, "at most 64"),
        ({"age": "30", "gender": "male", "experience": "expert"}, "experience must be one of"),
    ]:
        r = client.post(f"/p/{token}/demographics", data=data)
        assert r.status_code == 422 and message in r.text, (data, r.text[-500:])
    r = client.post(f"/p/{token}/demographics", data={"age": "30", "weight": "80"})
    assert r.status_code == 422 and "unexpected form field" in r.text
    con = sqlite3.connect(client.db_path)
    assert con.execute("SELECT age, gender FROM participants WHERE token = ?", (token,)).fetchone() == (None, None)


SCRIPT = '<script>alert("x")</script> & \' "'


def test_script_tags_are_escaped_on_every_page_that_shows_them(client):
    token = start(client, "AESTHETICS")
    r = demographics(client, token, gender="self", gender_text=SCRIPT)
    assert r.status_code == 303
    con = sqlite3.connect(client.db_path)
    assert con.execute("SELECT gender FROM participants WHERE token = ?", (token,)).fetchone()[0] == SCRIPT
    form = client.get(f"/p/{token}/demographics").text
    for item in client.get(f"/api/p/{token}").json()["items"]:
        client.post(f"/p/{token}/item/{item['id']}", data={"answer": "3"})
    done = client.get(f"/p/{token}/done").text
    for html in (form, done):
        assert "<script>alert" not in html
        assert "&lt;script&gt;alert(&#34;x&#34;)&lt;/script&gt; &amp; &#39;" in html
    assert export(client)[0]["gender"] == SCRIPT


def test_sql_meta_characters_are_just_text(client):
    nasty = "x'); DROP TABLE answers; --"
    p = api_participant(client, gender=nasty)
    for item in p["items"]:
        assert client.post(f"/api/p/{p['token']}/answers/{item['id']}", json={"answer": 4}).status_code == 200
    rows = export(client)
    assert len(rows) == 4 and {r["gender"] for r in rows} == {nasty}


def test_security_headers(client):
    r = client.get("/")
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["referrer-policy"] == "no-referrer"
    assert "default-src 'none'" in r.headers["content-security-policy"]


def test_export_refuses_without_the_admin_token(client):
    assert client.get("/admin/export.csv").status_code == 401
    assert client.get("/admin/export.csv", headers={"authorization": "Bearer wrong"}).status_code == 401
    assert client.get("/admin/export.csv", headers={"authorization": ADMIN}).status_code == 401
    assert client.get("/admin/export.csv", headers=AUTH).status_code == 200


def test_export_is_disabled_without_the_environment_variable(definition, tmp_path, no_admin_env, monkeypatch):
    from fastapi.testclient import TestClient

    with TestClient(create_app(definition, tmp_path / "a.sqlite")) as c:
        r = c.get("/admin/export.csv", headers=AUTH)
        assert r.status_code == 403 and "STUDYKIT_ADMIN_TOKEN" in r.json()["detail"]
    monkeypatch.setenv("STUDYKIT_ADMIN_TOKEN", ADMIN)
    with TestClient(create_app(definition, tmp_path / "b.sqlite")) as c:
        assert c.get("/admin/export.csv", headers=AUTH).status_code == 200
        assert c.get("/admin/export.csv").status_code == 401
    monkeypatch.setenv("STUDYKIT_ADMIN_TOKEN", "short")
    with pytest.raises(SurveyError, match="at least 16 characters"):
        create_app(definition, tmp_path / "c.sqlite")


def test_a_database_of_another_definition_is_refused(client, definition):
    with pytest.raises(SurveyError, match="different study definition"):
        ResponseStore(client.db_path, "0" * 64)


def test_cli_export_reads_back_with_the_analysis(client, tmp_path, definition):
    from studykit.study.cli import main

    for _ in range(2):
        p = api_participant(client)
        for item in p["items"]:
            client.post(f"/api/p/{p['token']}/answers/{item['id']}", json={"answer": 1})
    out = tmp_path / "responses.csv"
    assert main(["survey", "export", "--db", str(client.db_path), "--out", str(out)]) == 0
    assert out.read_text().splitlines()[0] == ",".join(EXPORT_COLUMNS)
    from studykit.analysis import responses
    frame = responses.load_responses(out)
    assert len(frame) == 8 and set(frame["answer"]) == {1.0}
    assert main(["survey", "export", "--db", str(tmp_path / "missing.sqlite"), "--out", str(out)]) == 1


# ---------------------------------------------------------------------- fuzzing

_json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
_bodies = st.one_of(
    st.binary(max_size=200),
    _json_values.map(lambda v: __import__("json").dumps(v).encode()),
    st.dictionaries(st.sampled_from(["answer", "x", ""]), _json_values, max_size=3).map(
        lambda v: __import__("json").dumps(v).encode()),
)


# 60 here: test_fuzz_routes.py fuzzes every route, this one only the two answer routes.
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    body=_bodies,
    content_type=st.sampled_from(["application/json", "text/plain", "application/x-www-form-urlencoded", ""]),
    item=st.one_of(st.sampled_from(["ang-01", "lookat-02", "first"]), st.text(min_size=1, max_size=30)),
    own_token=st.booleans(),
    html=st.booleans(),
)
def test_fuzz_answer_endpoint_never_5xx(client, body, content_type, item, own_token, html):
    if not hasattr(client, "fuzz_token"):
        client.fuzz_token = api_participant(client)["token"]
    token = client.fuzz_token if own_token else "Z" * 24
    if item == "first":
        item = client.get(f"/api/p/{client.fuzz_token}").json()["items"][0]["id"]
    from urllib.parse import quote

    path = f"/p/{token}/item/{quote(item, safe='')}" if html else f"/api/p/{token}/answers/{quote(item, safe='')}"
    headers = {"content-type": content_type} if content_type else {}
    r = client.post(path, content=body, headers=headers, follow_redirects=False)
    assert r.status_code < 500, (path, body, r.text[:300])
    con = sqlite3.connect(client.db_path)
    try:
        bad = con.execute(
            "SELECT count(*) FROM answers WHERE answer NOT IN (1, 2, 3, 4, 5) OR typeof(answer) != 'integer' "
            "OR item NOT IN ('ang-01', 'ang-02', 'lookat-01', 'lookat-02')"
        ).fetchone()[0]
    finally:
        con.close()
    assert bad == 0


def test_links_carry_the_proxy_root_path(definition, tmp_path):
    """Behind a reverse proxy that strips /study (``survey serve --root-path /study``)."""
    from fastapi.testclient import TestClient

    with TestClient(create_app(definition, tmp_path / "r.sqlite", admin_token=ADMIN), root_path="/study") as c:
        page = c.get("/")
        assert page.status_code == 200
        assert 'href="/study/static/style.css"' in page.text and 'action="/study/start"' in page.text
        r = c.post("/start", data={"consent": "yes"}, follow_redirects=False)
        assert r.headers["location"].startswith("/study/p/")
        assert c.get("/api/p/" + "A" * 24).headers["content-type"] == "application/json"


def test_writes_after_close_fail_with_a_message(definition, tmp_path):
    store = ResponseStore(tmp_path / "x.sqlite", definition.digest)
    store.close()
    with pytest.raises(SurveyError, match="writer has stopped"):
        store.set_demographics("t" * 20, 30, "male", "none")


def test_group_commit_keeps_every_concurrent_answer(definition, tmp_path):
    """Answers from many threads at once: each committed, none lost or merged."""
    import concurrent.futures

    from studykit.study.web import Survey

    store = ResponseStore(tmp_path / "g.sqlite", definition.digest)
    survey = Survey(definition, store)
    try:
        people = [survey.new_participant(None, demographics=(30, "male", "none")) for _ in range(20)]
        jobs = [(p, item, (i + j) % 5 + 1) for i, p in enumerate(people) for j, item in enumerate(survey.items(p))]
        with concurrent.futures.ThreadPoolExecutor(16) as pool:
            results = list(pool.map(lambda job: survey.answer(*job)[0].status, jobs))
        assert results == ["recorded"] * len(jobs)
        stored = {(r["participant"], r["item"]): r["answer"] for r in store.export_rows()}
        assert stored == {(p.token, item.id): a for p, item, a in jobs}
        assert all(store.participant(p.token).finished_at is not None for p in people)
    finally:
        store.close()


def test_a_rejected_demographics_form_keeps_what_was_typed_escaped(client):
    token = start(client)
    r = client.post(f"/p/{token}/demographics",
                    data={"age": "12", "gender": "self", "gender_text": SCRIPT, "experience": "hobby"})
    assert r.status_code == 422 and "between 18 and 120" in r.text
    assert 'value="12"' in r.text and re.search(r'value="hobby"[^>]*checked', r.text)
    assert re.search(r'value="self"[^>]*checked', r.text) and not re.search(r'value="none"[^>]*checked', r.text)
    assert "<script>alert" not in r.text and "&lt;script&gt;alert" in r.text
