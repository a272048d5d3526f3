"""The survey defects of the hardening audit (issue 14), one test each; every test fails on
the code before the fix (the audit's 500s, messages, writable demographics, skewed
balancing, unlimited sign-ups, blank admin token, HEAD, dead button, leaked item ids,
heavy start-up, media served through a route)."""

from __future__ import annotations

import logging
import re
import sqlite3
import subprocess
import sys

import pytest
from fastapi.testclient import TestClient

from studykit.errors import SurveyError
from studykit.study import ResponseStore, create_app, participant_seed
from studykit.study.web import SignupLimit, Survey

from .conftest import ADMIN
from .test_app import api_participant, demographics, start

AUTH = {"authorization": f"Bearer {ADMIN}"}


@pytest.mark.parametrize("bad", [["hobby"], {"hobby": 1}, [], {}])
def test_experience_of_any_json_type_is_a_422(client, bad):
    # was a 500: `value in EXPERIENCE` with an unhashable list or dict raised TypeError
    r = client.post("/api/participants", json={"consent": True, "age": 30, "gender": "male", "experience": bad})
    assert r.status_code == 422 and "experience must be one of" in r.json()["detail"]
    token = start(client)
    r = client.post(f"/api/p/{token}/demographics", json={"age": 30, "gender": "male", "experience": bad})
    assert r.status_code == 422 and "experience must be one of" in r.json()["detail"]


@pytest.mark.parametrize("index", ["²", "٣", "１", "0x1", "-0", "99999999999999999999"])
def test_target_index_of_non_ascii_digits_is_a_404(client, index):
    # was a 500: "²".isdigit() is True but int("²") raises
    p = api_participant(client)
    r = client.get(f"/p/{p['token']}/target/{p['items'][0]['id']}/{index}", follow_redirects=False)
    assert r.status_code == 404 and "target index must be" in r.text


def _broken_client(definition, tmp_path, monkeypatch, method: str):
    app = create_app(definition, tmp_path / "broken.sqlite", admin_token=ADMIN)
    survey = app.state.survey

    def boom(*_args, **_kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(survey, method, boom)
    return TestClient(app, raise_server_exceptions=False)


def test_a_500_on_a_page_does_not_claim_an_answer_and_logs_no_token(definition, tmp_path, monkeypatch, caplog):
    with _broken_client(definition, tmp_path, monkeypatch, "progress") as c:
        token = start(c)
        demographics(c, token)
        item = c.get(f"/api/p/{token}").json()["items"][0]["id"]
        with caplog.at_level(logging.ERROR, logger="studykit.survey"):
            page = c.get(f"/p/{token}/item/{item}")
    assert page.status_code == 500 and "text/html" in page.headers["content-type"]
    assert "please try again" in page.text and "answer was not stored" not in page.text
    assert "nosniff" == page.headers["x-content-type-options"]
    logged = "\n".join(r.getMessage() for r in caplog.records)
    assert "RuntimeError" in logged and "/p/<token>/item/" in logged
    assert token not in caplog.text


def test_a_500_on_an_answer_says_it_was_not_stored(definition, tmp_path, monkeypatch, caplog):
    with _broken_client(definition, tmp_path, monkeypatch, "aanswer") as c:
        p = api_participant(c)
        with caplog.at_level(logging.ERROR, logger="studykit.survey"):
            r = c.post(f"/api/p/{p['token']}/answers/{p['items'][0]['id']}", json={"answer": 3})
    assert r.status_code == 500 and "answer was not stored" in r.json()["detail"]
    assert p["token"] not in caplog.text and "/api/p/<token>/answers/" in caplog.text


def test_demographics_are_final_after_the_first_answer(client):
    token = start(client)
    assert demographics(client, token, age="25").status_code == 303
    # before any answer they can still be corrected
    assert demographics(client, token, age="26").status_code == 303
    item = client.get(f"/api/p/{token}").json()["items"][0]["id"]
    assert client.post(f"/p/{token}/item/{item}", data={"answer": "2"}, follow_redirects=False).status_code == 303
    html = demographics(client, token, age="99", gender="male", experience="professional")
    api = client.post(f"/api/p/{token}/demographics", json={"age": 99, "gender": "male", "experience": "none"})
    assert html.status_code == 409 and "final" in html.text
    assert api.status_code == 409 and "final" in api.json()["detail"]
    form = client.get(f"/p/{token}/demographics", follow_redirects=False)
    assert form.status_code == 303 and "/item/" in form.headers["location"]
    con = sqlite3.connect(client.db_path)
    row = con.execute("SELECT age, gender, experience FROM participants WHERE token = ?", (token,)).fetchone()
    assert row == (26, "female", "hobby")


def test_sign_ups_that_never_answered_stop_counting_for_the_balance(definition, tmp_path):
    """A kill during sign-up (or a closed tab) leaves a participant without answers: after
    the balance window it no longer steers new participants to the other questionnaire."""
    store = ResponseStore(tmp_path / "b.sqlite", definition.digest)
    survey = Survey(definition, store)
    seed = lambda t: participant_seed(definition.study_seed, t)  # noqa: E731
    try:
        for i in range(3):  # orphans of two hours ago, all on INTENT
            store.create_participant(f"orphan-token-{i:04d}", "INTENT", seed, now="2020-01-01T10:00:00.000000Z")
        answered = survey.new_participant("AESTHETICS", demographics=(30, "male", "none"))
        survey.answer(answered, survey.items(answered)[0], 3)
        assert store.participant_counts() == {"INTENT": 3, "AESTHETICS": 1}
        assert store.balance_counts() == {"AESTHETICS": 1}
        assert survey.new_participant(None).questionnaire == "INTENT"
        # a fresh sign-up counts although it has no answer yet (it may be reading the consent page)
        assert store.balance_counts() == {"AESTHETICS": 1, "INTENT": 1}
    finally:
        store.close()


def test_sign_ups_are_rate_limited_with_retry_after(definition, tmp_path):
    app = create_app(definition, tmp_path / "l.sqlite", admin_token=ADMIN, signup_limit=(0.5, 3))
    with TestClient(app) as c:
        for _ in range(3):
            start(c)
        r = c.post("/start", data={"consent": "yes"}, follow_redirects=False)
        assert r.status_code == 429 and "too many new participants" in r.text
        assert 1 <= int(r.headers["retry-after"]) <= 2
        api = c.post("/api/participants", json={"consent": True})
        assert api.status_code == 429 and "try again in" in api.json()["detail"]
    con = sqlite3.connect(tmp_path / "l.sqlite")
    assert con.execute("SELECT count(*) FROM participants").fetchone()[0] == 3


def test_signup_bucket_refills_at_its_rate():
    now = [0.0]
    limit = SignupLimit(2.0, 2, clock=lambda: now[0])
    limit.take()
    limit.take()
    with pytest.raises(SurveyError, match="try again in 1 s"):
        limit.take()
    now[0] = 0.5  # 0.5 s x 2/s = one sign-up back
    limit.take()
    with pytest.raises(SurveyError):
        limit.take()


def test_the_study_stops_taking_participants_at_its_cap(definition, tmp_path):
    app = create_app(definition, tmp_path / "cap.sqlite", admin_token=ADMIN, max_participants=2)
    with TestClient(app) as c:
        start(c)
        api_participant(c)
        r = c.post("/start", data={"consent": "yes"}, follow_redirects=False)
        assert r.status_code == 403 and "not taking new participants" in r.text


@pytest.mark.parametrize("token", [" " * 16, " " * 40, "\t" * 20, "abcdefghijklmnop qrstuvw", "é" * 20])
def test_a_blank_or_unmatchable_admin_token_is_refused_at_start_up(definition, tmp_path, token):
    with pytest.raises(SurveyError, match="printable ASCII without spaces"):
        create_app(definition, tmp_path / "t.sqlite", admin_token=token)


def test_head_on_healthz(client):
    r = client.head("/healthz")
    assert r.status_code == 200 and r.content == b""
    assert client.get("/healthz").json()["status"] == "ok"


def test_the_item_page_has_no_button_that_needs_javascript(client):
    """Progressive enhancement: without JavaScript nothing offers "Play both" (survey.js adds
    the button); the browser test checks both cases in Chromium."""
    token = start(client)
    r = demographics(client, token)
    page = client.get(r.headers["location"]).text
    assert "<button" in page  # the form's submit button
    assert "play-both" not in page and "Play both" not in page
    assert 'id="play-row"' in page
    js = client.get("/static/survey.js").text
    assert "Play both from the start" in js and "createElement" in js


def test_no_url_names_a_baseline_or_an_item_id(client, definition):
    item_ids = {it.id for q in definition.questionnaires for it in q.items}
    baselines = {it.baseline for q in definition.questionnaires for it in q.items}
    token = start(client, "INTENT")
    location = demographics(client, token).headers["location"]
    seen_urls = [location]
    while "/item/" in location:
        page = client.get(location).text
        seen_urls += re.findall(r'(?:src|href|action)="([^"]+)"', page)
        (action,) = re.findall(r'<form method="post" action="([^"]+)"', page)
        location = client.post(action, data={"answer": "4"}, follow_redirects=False).headers["location"]
        seen_urls.append(location)
    state = client.get(f"/api/p/{token}").json()
    seen_urls += [it["id"] for it in state["items"]] + [state["next"]]
    assert len(state["items"]) == 4 and all(it["answer"] == 4 for it in state["items"])
    for url in seen_urls:
        url = url.replace(token, "<token>")  # a random token may hold any three letters
        for name in item_ids | baselines | {definition.reference_method}:
            assert name not in url, (name, url)
    exported = {row.split(",")[2] for row in client.get("/admin/export.csv", headers=AUTH).text.splitlines()[1:]}
    assert exported == item_ids  # the export keeps the real ids


def test_media_are_static_files_with_cache_validators(client, definition):
    p = api_participant(client)
    url = client.get(f"/p/{p['token']}/clip/{p['items'][0]['id']}/left", follow_redirects=False).headers["location"]
    first = client.get(url)
    assert first.status_code == 200 and first.headers["cache-control"] == "public, max-age=31536000, immutable"
    assert first.headers["etag"] and first.headers["accept-ranges"] == "bytes"
    again = client.get(url, headers={"if-none-match": first.headers["etag"]})
    assert again.status_code == 304 and again.content == b""
    head = client.head(url)
    assert head.status_code == 200 and int(head.headers["content-length"]) == len(first.content)
    for bad in ("/media/", "/media/x.mp4", "/media/../study.json", "/media/%2e%2e/study.json"):
        assert client.get(bad).status_code == 404, bad
    assert client.post(url).status_code == 405


def test_server_start_up_imports_neither_pandas_nor_scipy(study_path):
    """The app factory, the CLI module and uvicorn, as ``survey serve`` loads them."""
    code = (
        "import sys\n"
        "import uvicorn\n"
        "from studykit.study.cli import main\n"
        "from studykit.study.web import app_from_files\n"
        f"app = app_from_files({str(study_path)!r}, {str(study_path.with_suffix('.startup.sqlite'))!r})\n"
        "heavy = sorted(m for m in ('pandas', 'scipy', 'numpy', 'matplotlib', 'rfc3987_syntax') if m in sys.modules)\n"
        "print(','.join(heavy) or 'none')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "none", f"imported at start-up: {out.stdout.strip()}"
