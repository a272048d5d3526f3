"""``studykit batch plan|render|cache`` end to end on one tiny shot."""

from __future__ import annotations

import pytest

from studykit import cli
from studykit import scene as scene_mod
from studykit.datasets.example_study import with_true_targets  # noqa: E402
from studykit.pipeline import workflow
from studykit.pipeline.demo import locate


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    table = workflow.load_study(locate("data/example-study"), 1)
    scene = scene_mod.example(table["scene"][0])
    table["shot"] = [with_true_targets(s, scene) for s in table["shot"]]
    folder = tmp_path_factory.mktemp("sessions")
    workflow.save_sessions(table, folder)
    return folder, table["shot_id"][0]


def test_plan_then_render_then_cache(sessions, tmp_path, capsys):
    folder, shot_id = sessions
    args = ["batch", "plan", str(folder), "-o", str(tmp_path / "plans"), "--methods", "ours", "ang", "--N", "30",
            "--workers", "1", "--cache", str(tmp_path / "cache"), "--metrics", str(tmp_path / "m.csv"), "--quiet"]
    assert cli.main(args) == 0
    assert "2 of 2 plans written" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "plans" / shot_id).iterdir()) == ["ang.csv", "ang.json", "ours.csv", "ours.json"]
    assert (tmp_path / "m.csv").read_text().count("\n") == 3  # header + 2 plans
    assert cli.main(args) == 0
    assert "(2 from the cache" in capsys.readouterr().out

    assert cli.main(["batch", "render", str(tmp_path / "plans"), "-o", str(tmp_path / "clips"), "--methods", "ang",
                     "--resolution", "64x36", "--fps", "2", "--workers", "1", "--no-cache", "--quiet"]) == 0
    assert (tmp_path / "clips" / shot_id / "ang.mp4").stat().st_size > 0

    assert cli.main(["batch", "cache", "--cache", str(tmp_path / "cache")]) == 0
    assert "entries" in capsys.readouterr().out
    assert cli.main(["batch", "cache", "--cache", str(tmp_path / "cache"), "--clear"]) == 0
    assert "deleted 4 entries" in capsys.readouterr().out  # 2 plans + 2 metrics


def test_failed_job_is_named_and_others_written(tmp_path, capsys):
    table = workflow.load_study(locate("data/example-study"), 1)  # no targets
    workflow.save_sessions(table, tmp_path / "s")
    code = cli.main(["batch", "plan", str(tmp_path / "s"), "-o", str(tmp_path / "plans"), "--methods", "ours", "ang",
                     "--N", "30", "--workers", "1", "--no-cache", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1
    assert f"{table['shot_id'][0]}/ours" in err and "needs a target" in err
    assert (tmp_path / "plans" / table["shot_id"][0] / "ang.csv").is_file()


def test_bad_arguments(tmp_path, capsys):
    assert cli.main(["batch", "plan", str(tmp_path / "missing"), "-o", str(tmp_path / "o"), "--quiet"]) == 1
    assert "no such file or folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["batch", "render", str(tmp_path), "-o", str(tmp_path / "c"), "--resolution", "big"])
    assert "expected WIDTHxHEIGHT" in capsys.readouterr().err
