"""The study output folder and the HTML report built from it."""

from __future__ import annotations

import hashlib
import html
import json
import os
import re

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from studykit.pipeline import report
from studykit.errors import ReportError

ENV = {  # a fixed environment, so the test does not depend on the machine
    "studykit": "0.1.0", "python": "3.11.0", "implementation": "CPython", "platform": "Linux-test",
    "machine": "x86_64", "cpu_count": 2, "git": {"commit": "abc123", "branch": "main", "dirty": False},
    "key_packages": {"numpy": "2.0"}, "packages": {"numpy": "2.0", "pandas": "2.2"},
}


def _figure():
    fig = Figure(figsize=(3, 2))
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [1, 0, 1])
    ax.set_title("tiny")
    return fig


def _study(root):
    out = report.StudyOutput(root, "03-planning", "Planning")
    out.table(pd.DataFrame({"method": ["ours", "ang"], "framing_err_deg": [0.5, 7.25]}), "metrics", "Metrics per method")
    out.figure(_figure(), "fig6", "Fig. 6 comparison", caption="frame strips")
    out.note("All 8 plans solved <b>ok</b>.")
    clip = out.path("clips", "a.mp4")
    clip.write_bytes(b"\x00\x00\x00\x18ftypmp42")
    out.media(clip, "clip-a", "Clip A")
    report.StudyOutput(root, "06-analysis", "Analysis").table(pd.DataFrame({"n": range(100)}), "big", "Big table")
    report.write_json(root / "run.json", {"simulated": True, "parameters": {"SMALL": True, "seed": 3},
                                          "notebooks": [{"name": "03_planning", "status": "ok", "seconds": 1.5, "parameters": {"N": 30}}]})
    return out


def test_report_shows_every_item_parameters_and_environment(tmp_path):
    root = tmp_path / "study"
    _study(root)
    page = report.build_report(root, tmp_path / "reports" / "index.html", env=ENV).read_text()
    assert "<b>Metrics per method</b> (2 rows, 2 columns)" in page and "7.25" in page
    assert page.count("data:image/png;base64,") == 1, "the figure is embedded once"
    assert html.escape("All 8 plans solved <b>ok</b>.") in page, "notes are escaped"
    assert 'src="index_files/clips/a.mp4"' in page, "media are copied next to the report and linked relatively"
    assert (tmp_path / "reports" / "index_files" / "clips" / "a.mp4").read_bytes() == (root / "clips" / "a.mp4").read_bytes()
    assert 'href="index_files/tables/03-planning/metrics.csv"' in page, "CSVs travel with the report"
    assert "(first 25 of 100 rows, 1 columns)" in page
    assert "SIMULATED DATA" in page and "abc123" in page and "numpy==2.0" in page
    assert "&quot;SMALL&quot;: true" in page and "03_planning" in page
    assert page.index("Planning") < page.index("Analysis") < page.index("id='environment'")


def test_rewriting_a_section_replaces_its_items(tmp_path):
    root = tmp_path / "s"
    out = report.StudyOutput(root, "01-x", "X")
    out.table(pd.DataFrame({"a": [1]}), "t", "T")
    out.table(pd.DataFrame({"a": [2]}), "t", "T again")
    manifest = json.loads(out.manifest_path.read_text())
    assert [i["title"] for i in manifest["items"]] == ["T again"]
    report.StudyOutput(root, "01-x", "X")  # a re-run of the notebook starts the section afresh
    assert json.loads(out.manifest_path.read_text())["items"] == []


def test_tables_and_figures_are_byte_reproducible(tmp_path):
    rng = np.random.default_rng(0)
    frame = pd.DataFrame({"x": rng.normal(size=20), "m": ["ours"] * 20})
    digests = []
    for run in ("a", "b"):
        out = report.StudyOutput(tmp_path / run, "01-x", "X")
        t = out.table(frame, "t", "T")
        f = out.figure(_figure(), "f", "F")
        digests.append([hashlib.sha256(p.read_bytes()).hexdigest() for p in (t, f, f.with_suffix(".svg"))])
    assert digests[0] == digests[1]


def test_environment_lists_packages_and_git():
    env = report.environment()
    assert env["packages"]["numpy"] == np.__version__
    assert env["key_packages"]["pandas"] == pd.__version__
    assert env["git"]["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", env["git"]["commit"])


def test_bad_inputs(tmp_path):
    out = report.StudyOutput(tmp_path, "01-x", "X")
    with pytest.raises(ReportError, match="plain file name"):
        out.table(pd.DataFrame(), "../evil", "T")
    with pytest.raises(ReportError, match="DataFrame"):
        out.table([1, 2], "t", "T")
    with pytest.raises(ReportError, match="Figure"):
        out.figure("not a figure", "f", "F")
    with pytest.raises(ReportError, match="inside the study folder"):
        outside = tmp_path.parent / "outside.mp4"
        outside.write_bytes(b"x")
        out.media(outside, "m", "M")
    with pytest.raises(ReportError, match="does not exist"):
        report.build_report(tmp_path / "nope", tmp_path / "r.html", env=ENV)
    (tmp_path / "sections" / "02-y.json").write_text("{not json")
    with pytest.raises(ReportError, match=r"02-y.json: section manifest is not valid JSON \(line 1"):
        report.build_report(tmp_path, tmp_path / "r.html", env=ENV)


def test_missing_file_is_flagged_not_hidden(tmp_path):
    out = report.StudyOutput(tmp_path / "s", "01-x", "X")
    t = out.table(pd.DataFrame({"a": [1]}), "t", "T")
    t.unlink()
    page = report.build_report(tmp_path / "s", tmp_path / "r.html", env=ENV).read_text()
    assert "class=\"missing\"" in page and "is missing" in page


def test_key_results_come_first_with_sensible_digits_and_wide_tables_fold(tmp_path):
    root = tmp_path / "study"
    _study(root)
    out = report.StudyOutput(root, "06-analysis", "Analysis")
    summary = pd.DataFrame({"comparison": ["ANG vs OURS"], "n": [259], "V": [21000.5], "z": [7.808123],
                            "p": [7.808e-08], "p_holm": [0.0123456], "r": [0.4851], "ci95_t_low": [0.3012]})
    out.table(summary, "summary", "Summary of the tests", key=True)
    out.table(pd.DataFrame({f"c{i}": [i * 1.5] for i in range(report.WIDE_COLUMNS + 2)}), "wide", "Every column")
    out.table(pd.DataFrame({"shot_id": ["S1"], "reason": ["IPOPT: Infeasible_Problem_Detected after 3000 iterations "
                                                           "(the gimbal pitch limit at stage 12)"]}), "failed", "Failed")
    page = report.build_report(root, tmp_path / "r" / "index.html", env=ENV).read_text()
    assert page.index("id='key'") < page.index("<nav>") < page.index("id='06-analysis'")
    assert page.count("<b>Summary of the tests</b>") == 2  # in the key results and in its section
    for shown in ("<td>7.8e-08</td>", "<td>0.012</td>", "<td>7.81</td>", "<td>0.485</td>", "<td>259</td>",
                  "<td>21000.5</td>", "<td>0.301</td>"):
        assert shown in page, shown
    assert "7.808e-08" not in page.split("id='key'")[1].split("</section>")[0]
    wide = page[page.index("<b>Every column</b>") - 200:page.index("<b>Every column</b>")]
    assert "<details><summary>" in wide, "a wide table is folded behind its title and CSV link"
    assert "the gimbal pitch limit at stage 12)</td>" in page, "long texts are shown in full"


@pytest.mark.slow
def test_copied_report_loads_every_image_and_video_in_chromium(tmp_path):
    """The report's folder alone, copied elsewhere, shows every image and plays every video
    (headless Chromium through Playwright)."""
    import shutil
    import subprocess

    pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not os.path.exists("/usr/bin/chromium"):
        pytest.skip("no Chromium at /usr/bin/chromium")
    import imageio_ffmpeg

    root = tmp_path / "study"
    out = _study(root)
    clip = out.path("clips", "real.mp4")  # a real, playable H.264 clip
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-f", "lavfi", "-i",
                    "testsrc=size=160x90:rate=10", "-t", "1", "-pix_fmt", "yuv420p", "-c:v", "libx264", "-y", str(clip)],
                   check=True)
    out.media(clip, "clip-real", "Real clip")
    (root / "clips" / "a.mp4").write_bytes(clip.read_bytes())
    built = report.build_report(root, tmp_path / "reports" / "index.html", env=ENV)
    moved = tmp_path / "elsewhere" / "reports"
    shutil.copytree(built.parent, moved)
    shutil.rmtree(root)  # nothing may come from the study folder any more
    result = report.check_in_browser(moved / "index.html")
    assert result["images"] and all(result["images"]), result
    assert len(result["videos"]) == 2 and all(v >= 1 for v in result["videos"]), result
    assert result["page_width"] <= 1400, "nothing wider than the window"
