"""The study output folder and the HTML report built from it."""

from __future__ import annotations

import hashlib
import html
import json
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
    assert "<b>Metrics per method</b> (2 rows)" in page and "7.25" in page
    assert page.count("data:image/png;base64,") == 1, "the figure is embedded once"
    assert html.escape("All 8 plans solved <b>ok</b>.") in page, "notes are escaped"
    assert 'src="../study/clips/a.mp4"' in page, "media are linked relative to the report"
    assert "(first 25 of 100 rows)" in page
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
