"""Every study notebook runs on the small parameter set (papermill, as ``make demo`` runs
them), the report builds from their output, and a second run gives identical tables and plan
files."""

from __future__ import annotations

import hashlib
import html
import json
import re

import nbformat
import pytest

from studykit.pipeline import demo

pytest.importorskip("papermill")
for _area in ("studykit.planner", "studykit.scene", "studykit.render", "studykit.identify", "studykit.io",
              "studykit.study", "studykit.analysis"):
    pytest.importorskip(_area, reason=f"{_area} is not importable yet")

NOTEBOOKS = demo.notebooks()
# Tables whose numbers are wall-clock times or come from a real-time simulated flight, and the
# survey's export (the app issues random tokens and stamps real answer times): different on
# every run by nature. The analysis computed from the export is compared.
WALL_CLOCK_TABLES = {"timings.csv", "tracking.csv", "responses.csv"}
# Columns of other tables that hold how long something took on this run (the editor's plan
# time, a plan's solve time): left out of the comparison, every other column must be equal.
WALL_CLOCK_COLUMNS = {"plan_s", "solve_time_s"}


def _digests(root, patterns):
    import io

    import pandas as pd

    out = {}
    for pattern in patterns:
        for path in sorted(root.glob(pattern)):
            if not path.is_file() or path.name in WALL_CLOCK_TABLES:
                continue
            data = path.read_bytes()
            if path.suffix == ".csv" and path.relative_to(root).parts[0] == "tables":
                table = pd.read_csv(io.BytesIO(data))
                timed = sorted(WALL_CLOCK_COLUMNS & set(table.columns))
                if timed:
                    data = table.drop(columns=timed).to_csv(index=False).encode()
            out[path.relative_to(root).as_posix()] = hashlib.sha256(data).hexdigest()
    return out


def _has_png(cell):
    return any("image/png" in o.get("data", {}) for o in cell.outputs)


def _code_version():
    from studykit import batch

    batch.forget_code_versions()
    return batch.code_version(batch.PLANNER_CODE + batch.RENDER_CODE + ("studykit.identify", "studykit.study"))


# Everything below executes the notebooks (about two minutes on two cores).
slow = pytest.mark.slow


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("study")
    before = _code_version()
    record = demo.run(root, small=True, report=root / "report" / "index.html", progress=False)
    record["code_version"] = before
    return root, record


def _cells(nb):
    return [(c.cell_type, c.source, sorted(c.metadata.get("tags", []))) for c in nb.cells]


def test_notebooks_are_paired_scripts_committed_clean_with_one_parameters_cell():
    import jupytext

    folder = demo.repo_root() / "notebooks"
    scripts = sorted(folder.glob("[0-9][0-9]_*.py"))
    assert [p.suffix for p in NOTEBOOKS] == [".py"] * len(NOTEBOOKS)  # the scripts are the source
    assert sorted(p.stem for p in folder.glob("[0-9][0-9]_*.ipynb")) == [p.stem for p in scripts]
    for script in scripts:
        source = jupytext.read(script)
        assert source.metadata.get("jupytext", {}).get("formats") == "ipynb,py:percent", f"{script.name} is not paired"
        committed = nbformat.read(script.with_suffix(".ipynb"), as_version=4)
        code = [c for c in committed.cells if c.cell_type == "code"]
        assert all(not c.outputs and c.execution_count is None for c in code), f"{script.name}: .ipynb has outputs"
        assert _cells(committed) == _cells(source), (
            f"{script.with_suffix('.ipynb').name} differs from {script.name}: run jupytext --sync notebooks/{script.name}")
        tagged = [c for c in code if "parameters" in c.metadata.get("tags", [])]
        assert len(tagged) == 1 and "SMALL = False" in tagged[0].source, script.name
        text = script.read_text(encoding="utf-8")
        assert "../shared" not in text, f"{script.name} points outside the repository"


@slow
def test_every_notebook_runs_on_the_small_set(small_run):
    root, record = small_run
    assert [nb["name"] for nb in record["notebooks"]] == [p.stem for p in NOTEBOOKS]
    assert all(nb["status"] == "ok" for nb in record["notebooks"]), record["notebooks"]
    for path in NOTEBOOKS:
        executed = nbformat.read(root / "notebooks" / f"{path.stem}.ipynb", as_version=4)  # the source may be a .py script
        errors = [o for c in executed.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
        assert not errors, f"{path.name}: {errors[0]['ename']}: {errors[0]['evalue']}"
        assert executed.metadata["papermill"]["parameters"]["SMALL"] is True
        for cell in executed.cells:
            if cell.cell_type != "code":
                continue
            text = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")
            text += "".join(o.get("data", {}).get("text/plain", "") for o in cell.outputs if "data" in o)
            assert "WebVisualizer" not in text, f"{path.name}: open3d banner in the saved outputs"
            assert not re.search(r"<Figure size [^>]*>", text) or _has_png(cell), f"{path.name}: figure not drawn"
            if "out.figure(" in cell.source:  # every cell that saves a figure also shows it
                assert _has_png(cell), f"{path.name}: no image/png output in the cell\n{cell.source[:200]}"
            widgets = [o for o in cell.outputs if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
            bars = [o for o in widgets if "%" in o.get("data", {}).get("text/plain", "")]
            assert not bars, f"{path.name}: a progress bar was saved in the outputs"
            for o in cell.outputs:
                for src in re.findall(r'<video[^>]* src="([^"]+)"', o.get("data", {}).get("text/html", "")):
                    assert not src.startswith("/"), f"{path.name}: video path {src} is absolute"
                    assert (root / "notebooks" / src).is_file(), f"{path.name}: video {src} not next to the notebook"
    # the study's outputs, where the later notebooks and the survey app look for them
    assert len(list((root / "identified").glob("*.session.json"))) == 1  # 2 shots of one participant and scene
    assert len(list((root / "plans").glob("*/*.csv"))) == 2 * 4  # 2 shots x 4 methods
    assert json.loads((root / "survey" / "study.json").read_text())["questionnaires"]
    assert (root / "survey" / "responses.csv").is_file() and (root / "survey" / "respondents.json").is_file()
    assert len(list((root / "clips").glob("*/*.mp4"))) >= 3
    assert (root / "flight" / "flight.parquet").is_file() and (root / "flight" / "planned-vs-flown.mp4").is_file()


@slow
def test_report_has_every_table_and_figure(small_run):
    root, _ = small_run
    page = (root / "report" / "index.html").read_text(encoding="utf-8")
    sections = [json.loads(p.read_text()) for p in sorted((root / "sections").glob("*.json"))]
    assert [s["section"][:2] for s in sections] == [p.name[:2] for p in NOTEBOOKS]
    items = [i for s in sections for i in s["items"]]
    for item in items:
        if item["kind"] in ("table", "figure", "media"):
            assert f"<b>{html.escape(item['title'])}</b>" in page, item["title"]
    n_figures = sum(i["kind"] == "figure" for i in items)
    n_key = sum(i["kind"] == "figure" and i.get("key") is not None for i in items)  # shown twice: key results + section
    assert n_figures >= 10 and page.count("data:image/png;base64,") == n_figures + n_key
    assert "SIMULATED DATA" in page and "id='environment'" in page
    assert re.search(r"at commit <code>[0-9a-f]{40}</code>", page)
    assert "&quot;SMALL&quot;: true" in page


@slow
def test_second_run_gives_identical_tables_and_plan_files(small_run, tmp_path):
    first, record = small_run
    # Notebook 04 only renders clips and figures (no tables, no plan files) and 07's only
    # table is measured on a real-time simulated flight: both are left out to keep the test
    # fast. Everything else runs again from scratch, with an empty cache.
    again = [p.name[:2] for p in NOTEBOOKS if not p.name.startswith(("04", "07"))]
    demo.run(tmp_path, small=True, only=again, report=None, progress=False)
    patterns = ["tables/**/*.csv", "plans/*/*.csv", "plans/*/*.json", "identified/*.json", "survey/study.json",
                "survey/*.csv"]
    a, b = _digests(first, patterns), _digests(tmp_path, patterns)
    not_rerun = [k for k in a if k.startswith(("tables/04", "tables/07"))]
    assert not not_rerun, f"notebooks 04/07 now write tables to compare: run them again here too ({not_rerun})"
    assert a.keys() == b.keys()
    assert len([k for k in a if k.startswith("plans/")]) == 16 and len([k for k in a if k.startswith("tables/")]) >= 12
    different = [k for k in a if a[k] != b[k]]
    changed = [m for m, h in _code_version().items() if record["code_version"].get(m) != h]
    assert not different, f"differ between two runs: {different}" + (
        f" (the sources of {changed} changed between the two runs)" if changed else "")


@slow
def test_a_notebook_runs_from_the_repo_root(tmp_path):
    import papermill

    from studykit import study

    study.placeholder_study(tmp_path / "survey", per_baseline=2)  # what notebook 05 would have built
    source = next(p for p in NOTEBOOKS if p.name.startswith("06"))
    nb = tmp_path / f"{source.stem}.ipynb"  # papermill executes notebook files: the jupytext source as one
    nbformat.write(demo.read_notebook(source), nb)
    papermill.execute_notebook(str(nb), str(nb), parameters={"SMALL": True, "OUT_DIR": str(tmp_path)},
                               cwd=str(demo.repo_root()), progress_bar=False, kernel_name="python3")
    assert (tmp_path / "tables" / "06-analysis" / "results.csv").is_file()


@slow
def test_failing_notebook_is_named(tmp_path):
    broken = tmp_path / "nbs"
    broken.mkdir()
    nb = nbformat.v4.new_notebook()
    params = nbformat.v4.new_code_cell("OUT_DIR = 'x'\nSMALL = False")
    params.metadata["tags"] = ["parameters"]
    nb.cells = [params, nbformat.v4.new_code_cell("raise ValueError('scene file missing')")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, broken / "01_broken.ipynb")
    with pytest.raises(demo.DemoError, match=r"01_broken.ipynb in cell \[\d\]: ValueError: scene file missing"):
        demo.run(tmp_path / "out", notebook_dir=broken, report=None, progress=False)
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["notebooks"][0]["status"] == "failed"


@slow
def test_the_report_travels_and_shows_the_key_results_first(small_run, tmp_path):
    """The report's folder copied alone elsewhere: every image decodes and every video plays
    in headless Chromium, and the summary of the tests sits on the first screen at 1400 px."""
    import shutil

    pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not shutil.which("chromium") and not __import__("os").path.exists("/usr/bin/chromium"):
        pytest.skip("no Chromium at /usr/bin/chromium")
    from studykit.pipeline import report

    root, _ = small_run
    moved = tmp_path / "copy" / "report"
    shutil.copytree(root / "report", moved)
    page = (moved / "index.html").read_text(encoding="utf-8")
    assert "../" not in "".join(re.findall(r'(?:src|href)="([^"]+)"', page)), "links leave the report folder"
    assert "/shared/" not in page
    result = report.check_in_browser(moved / "index.html", screenshot=tmp_path / "first-screen.png")
    assert result["images"] and all(result["images"]), result["images"]
    assert result["videos"] and all(v >= 1 for v in result["videos"]), result["videos"]
    box = result["key_table"]
    assert box is not None and box["x"] + box["width"] <= 1400 and box["y"] + box["height"] <= 900, box
    assert result["page_width"] <= 1400
    key = page[page.index("id='key'"):page.index("<nav>")]
    assert "SIMULATED" in key and "Preference for ours" in key and "simulated respondents" in key.lower()
