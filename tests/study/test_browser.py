"""A participant completes the questionnaire in real headless Chromium (Playwright)."""

from __future__ import annotations

import csv
import io
import os
import shutil
from pathlib import Path

import httpx
import pytest

from benchmarks.survey import ServerProcess, free_port
from studykit.study import item_url_id, load_definition, participant_seed, placement
from studykit.study.placeholder import placeholder_study

from .conftest import ADMIN

CHROMIUM = "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
PHONE = {"viewport": {"width": 390, "height": 844}, "device_scale_factor": 2, "is_mobile": True, "has_touch": True}
DESKTOP = {"viewport": {"width": 1366, "height": 900}}
# Screenshots land here so that a person can look at the layout after a run.
SHOTS = Path(os.environ.get("STUDYKIT_SCREENSHOTS", "/tmp/studykit-survey-screenshots"))

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(not (os.path.exists(CHROMIUM) or shutil.which("chromium")),
                       reason="Debian's chromium is not installed (apt-get install chromium); `make test` installs it"),
]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("browser")
    placeholder_study(folder, per_baseline=2)
    srv = ServerProcess(folder / "study.json", folder / "responses.sqlite", free_port(),
                        env={"STUDYKIT_ADMIN_TOKEN": ADMIN}).start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (python) is not installed")
    with sync_api.sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM if os.path.exists(CHROMIUM) else shutil.which("chromium"),
                               args=ARGS, headless=True)
        yield b
        b.close()


def _boxes(page):
    left = page.locator("video[data-side=left]").bounding_box()
    right = page.locator("video[data-side=right]").bounding_box()
    return left, right


@pytest.mark.timeout(60)
def test_phone_participant_completes_and_export_has_the_right_sides(server, browser):
    definition = load_definition(server.definition)
    SHOTS.mkdir(parents=True, exist_ok=True)
    context = browser.new_context(**PHONE)
    page = context.new_page()
    page.set_default_timeout(10_000)
    page.goto(server.url + "/?q=INTENT")
    page.get_by_role("checkbox").check()
    page.get_by_role("button", name="Start").click()
    page.wait_for_url("**/demographics")
    token = page.url.split("/p/")[1].split("/")[0]
    page.get_by_label("Age (years)").fill("23")
    page.get_by_role("radio", name="I describe myself as:").check()
    page.get_by_label("Gender in your own words").fill("<b>agender</b>")
    page.get_by_role("radio", name="I take photos or videos as a hobby").check()
    page.get_by_role("button", name="Continue").click()

    seed = participant_seed(definition.study_seed, token)
    questionnaire = definition.questionnaire("INTENT")
    chosen, served_left = {}, {}
    for n in range(1, len(questionnaire.items) + 1):
        page.wait_for_url("**/item/**")
        assert page.locator(".progress span").inner_text() == f"Video pair {n} of {len(questionnaire.items)}"
        item_id = page.url.rsplit("/", 1)[1]
        left, right = _boxes(page)
        # Narrow screen: stacked, left shot on top, both full width.
        assert left["y"] + left["height"] <= right["y"] and abs(left["x"] - right["x"]) < 1
        assert left["width"] > 300
        if n == 1:
            page.screenshot(path=str(SHOTS / "phone-item.png"), full_page=True)
        # What the page plays on the left is the clip of the method the export will call left.
        src = page.locator("video[data-side=left]").get_attribute("src")
        served_left[item_id] = page.request.get(server.url + src).body()
        answer = (n % 5) + 1
        chosen[item_id] = answer
        page.locator(f"input[name=answer][value='{answer}']").check()
        page.get_by_role("button", name="Finish" if n == len(questionnaire.items) else "Next").click()
    page.wait_for_url("**/done")
    assert "Thank you!" in page.content()
    assert page.locator(".summary dd").nth(1).inner_text() == "<b>agender</b>"  # shown as text, not markup
    page.screenshot(path=str(SHOTS / "phone-done.png"), full_page=True)
    context.close()

    r = httpx.get(server.url + "/admin/export.csv", headers={"authorization": f"Bearer {ADMIN}"})
    rows = [row for row in csv.DictReader(io.StringIO(r.text)) if row["participant"] == token]
    # the export names the real item ids; the pages only the opaque ones
    assert {item_url_id(definition.study_seed, row["item"]): int(row["answer"]) for row in rows} == chosen
    for row in rows:
        item = questionnaire.item(row["item"])
        assert int(row["placement_seed"]) == seed
        assert (row["left_method"], row["right_method"]) == placement(seed, item.id, "ours", item.baseline)
        served = served_left[item_url_id(definition.study_seed, item.id)]
        assert served == definition.media_file(item.clips[row["left_method"]]).read_bytes()
        assert (row["age"], row["gender"], row["experience"]) == ("23", "<b>agender</b>", "hobby")


@pytest.mark.timeout(60)
def test_desktop_layout_puts_the_videos_side_by_side(server, browser):
    context = browser.new_context(**DESKTOP)
    page = context.new_page()
    page.set_default_timeout(10_000)
    page.goto(server.url + "/")
    page.get_by_role("checkbox").check()
    page.get_by_role("button", name="Start").click()
    page.get_by_label("Age (years)").fill("31")
    page.get_by_role("radio", name="female").check()
    page.get_by_role("radio", name="I have no experience in photography or videography").check()
    page.get_by_role("button", name="Continue").click()
    page.wait_for_url("**/item/**")
    left, right = _boxes(page)
    assert abs(left["y"] - right["y"]) < 1 and left["x"] + left["width"] <= right["x"]
    assert page.locator(".stack-hint").first.is_hidden()
    assert page.locator("#play-both").is_visible()  # survey.js added it
    # the clip really plays in this browser (H.264 decodes): its duration becomes known
    page.wait_for_function("document.querySelector('video[data-side=left]').readyState >= 1")
    page.screenshot(path=str(SHOTS / "desktop-item.png"), full_page=True)
    context.close()


@pytest.mark.timeout(60)
def test_without_javascript_the_flow_works_and_no_dead_button_shows(server, browser):
    """Progressive enhancement: the forms work without JavaScript, and the "Play both"
    button (which needs it) is not on the page at all."""
    context = browser.new_context(java_script_enabled=False, **DESKTOP)
    page = context.new_page()
    page.set_default_timeout(10_000)
    page.goto(server.url + "/")
    page.get_by_role("checkbox").check()
    page.get_by_role("button", name="Start").click()
    page.get_by_label("Age (years)").fill("44")
    page.get_by_role("radio", name="male", exact=True).check()
    page.get_by_role("radio", name="I take photos or videos as a hobby").check()
    page.get_by_role("button", name="Continue").click()
    page.wait_for_url("**/item/**")
    assert page.get_by_role("button", name="Play both from the start").count() == 0
    assert page.locator("video[data-side=left]").is_visible()
    page.locator("input[name=answer][value='3']").check()
    page.get_by_role("button", name="Next").click()
    page.wait_for_url("**/item/**")
    assert "Video pair 2 of" in page.content()
    context.close()
