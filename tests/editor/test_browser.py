"""The editor in a real browser: JupyterLab on loopback (started here, with its own token),
the notebook ``00_design_a_shot`` opened in headless Chromium and run, a keyframe dragged
with the mouse; the path and the preview change, an arrow key nudges, and the saved session
reloads into the shot the editor shows."""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from studykit.io.session import SESSION_TOLERANCE
from studykit.render import projected_target_box
from studykit.shot import Target

from benchmarks.editor import CHROMIUM, LabServer, drag_keyframe, launch_chromium, open_editor_notebook, wait_replanned

SHOTS = Path(os.environ.get("STUDYKIT_SCREENSHOTS", "/tmp/studykit-editor-screenshots"))

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(not (os.path.exists(CHROMIUM) or shutil.which("chromium")),
                       reason="Debian's chromium is not installed (apt-get install chromium)"),
]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    pytest.importorskip("anywidget", reason="the widget needs the editor extra (anywidget)")
    pytest.importorskip("jupyterlab", reason="JupyterLab is not installed")
    root = tmp_path_factory.mktemp("lab")
    with LabServer(root, {"SMALL": True, "OUT_DIR": str(root / "study-output")}) as server:
        yield server


@pytest.mark.timeout(900)
def test_drag_in_jupyterlab_replans_updates_the_preview_and_saves(lab, tmp_path):
    from playwright.sync_api import sync_playwright

    from studykit import io

    SHOTS.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as pw:
        ctx = launch_chromium(pw, tmp_path / "profile")
        page = ctx.new_page()
        page.set_default_timeout(60_000)
        editor = open_editor_notebook(page, lab)
        page.screenshot(path=str(SHOTS / "editor-opened.png"))

        # select keyframe 1 (a click on its marker) and wait for its preview
        editor.locator(".sk-kf[data-index='1'] .sk-dot").click()
        page.wait_for_function("(el) => el.dataset.previewKeyframe === '1' && el.dataset.selected === '1'",
                               arg=editor.element_handle())
        before = editor.evaluate("(el) => ({...el.dataset})")
        map_box = editor.locator(".sk-map").bounding_box()

        drag_keyframe(page, editor, 1, 40, 25)
        after = wait_replanned(page, editor, int(before["stateVersion"]))
        page.wait_for_function("(el) => el.dataset.previewVersion === el.dataset.stateVersion"
                               " && el.dataset.previewKeyframe === '1'", arg=editor.element_handle())
        after = editor.evaluate("(el) => ({...el.dataset})")
        editor.screenshot(path=str(SHOTS / "editor-after-drag.png"))

        # the keyframe moved by the drag: 40 px east, 25 px south on a map of known scale
        k0, k1 = json.loads(before["keyframes"]), json.loads(after["keyframes"])
        e0, e1, _, _ = json.loads(after["mapExtent"])
        m_per_px = (e1 - e0) / map_box["width"]  # the map's extent over the SVG's on-screen width
        d_north, d_east = k1[1][0] - k0[1][0], k1[1][1] - k0[1][1]
        assert d_east == pytest.approx(40 * m_per_px, abs=2 * m_per_px)
        assert d_north == pytest.approx(-25 * m_per_px, abs=2 * m_per_px)
        assert k1[0] == k0[0] and k1[2] == k0[2]
        # ... the optimised path was re-planned and redrawn, and the preview re-rendered
        assert after["oursPath"] and after["oursPath"] != before["oursPath"]
        assert after["previewHash"] != before["previewHash"]
        latency = json.loads(after["latencies"])[-1]
        assert latency["status"] == "ok" and latency["ms"] > 0
        print(f"drag end -> path drawn: {latency['ms']:.0f} ms")

        # an arrow key nudges the selected keyframe north by one step (1 m)
        editor.focus()
        version = int(after["stateVersion"])
        page.keyboard.press("ArrowUp")
        nudged = wait_replanned(page, editor, version)
        k2 = json.loads(nudged["keyframes"])
        assert k2[1][0] == pytest.approx(k1[1][0] + 1.0) and k2[1][1] == pytest.approx(k1[1][1])

        # a box drawn on keyframe 1's preview runs target identification for keyframe 1
        page.wait_for_function("(el) => el.dataset.previewVersion === el.dataset.stateVersion"
                               " && el.dataset.previewKeyframe === '1'", arg=editor.element_handle())
        kf = json.loads(nudged["shot"])[1]
        t = kf["target"]
        target = Target(center=[t["north"], t["up"], t["east"]], radius=t["radius"], height=t["height"])
        u0, v0, u1, v1 = projected_target_box(target, [kf["north"], kf["up"], kf["east"]], math.radians(kf["yaw_deg"]),
                                              math.radians(kf["pitch_deg"]), math.radians(50.0), 16 / 9)
        ov = editor.locator(".sk-preview-overlay").bounding_box()
        px = lambda u: ov["x"] + (u + 1) / 2 * ov["width"]  # noqa: E731
        py = lambda v: ov["y"] + (1 - v) / 2 * ov["height"]  # noqa: E731
        version = int(nudged["stateVersion"])
        page.mouse.move(px(u0) - 2, py(v1) - 2)
        page.mouse.down()
        page.mouse.move(px(u1) + 2, py(v0) + 2, steps=6)
        page.mouse.up()
        page.wait_for_function("(el) => (el.dataset.status || '').startsWith('keyframe 1: target')",
                               arg=editor.element_handle(), timeout=120_000)
        boxed = wait_replanned(page, editor, version)
        assert json.loads(boxed["shot"])[1]["box"] is not None

        # scrub the plan: the preview shows the planned camera; add a keyframe there
        editor.locator(".sk-scrub").evaluate(
            "(e) => { e.value = Number(e.max) * 0.6; e.dispatchEvent(new Event('input', {bubbles: true})); }")
        page.wait_for_function("(el) => el.dataset.previewKeyframe === ''"
                               " && el.querySelector('.sk-preview-label').textContent.includes('at t =')",
                               arg=editor.element_handle())
        editor.locator("button[data-act='add_from_preview']").click()
        added = wait_replanned(page, editor, int(boxed["stateVersion"]))
        assert len(json.loads(added["keyframes"])) == 4

        # save through the widget; the file loads back into the shot the editor shows
        target = tmp_path / "from-browser.session.json"
        editor.locator("input[title='session file to write']").fill(str(target))
        editor.locator("button[data-act='Save']").click()
        page.wait_for_function("(el) => (el.dataset.status || '').startsWith('saved')", arg=editor.element_handle())
        shown = json.loads(editor.evaluate("(el) => el.dataset.shot"))
        page.screenshot(path=str(SHOTS / "editor-saved.png"), full_page=True)
        ctx.close()

    # the same shot, to the digits a session file keeps (metres to 1 µm, degrees to 1e-7°)
    tol = SESSION_TOLERANCE
    loaded = io.load_session(target).shots[0]
    assert len(loaded.keyframes) == len(shown)
    for kf, s in zip(loaded.keyframes, shown):
        np.testing.assert_allclose(kf.position, [s["north"], s["up"], s["east"]], rtol=0, atol=tol["m"])
        assert kf.yaw_deg == pytest.approx(s["yaw_deg"], abs=tol["deg"])
        assert kf.pitch_deg == pytest.approx(s["pitch_deg"], abs=tol["deg"])
        assert kf.target is not None and kf.target.center[0] == pytest.approx(s["target"]["north"], abs=tol["m"])

