"""The ``studykit`` command line: lazy commands, plain help with defaults, flag names in
errors, and ``studykit plan`` on the bundled example sessions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from studykit import cli

ROOT = Path(__file__).resolve().parents[2]
SESSION = ROOT / "data" / "sessions-example" / "P01.json"  # targets given, scene oldtown


def _run(*args: str, cwd: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "studykit.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **(env or {})}, timeout=600)


def test_top_level_help_lists_every_command_without_importing_them():
    code = ("import sys; from studykit import cli\n"
            "try:\n    cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.endswith('.cli') and m != 'studykit.cli'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    for name in cli.COMMANDS:
        assert f"    {name} " in out.stdout
    assert out.stdout.strip().splitlines()[-1] == "[]"  # no area's cli module was imported


def test_help_is_plain_text_with_defaults(capsys):
    with pytest.raises(SystemExit):
        cli.main(["plan", "--help"])
    text = capsys.readouterr().out
    assert "``" not in text and ":func:" not in text and ":class:" not in text
    assert "(default: 100)" in text and "(default: ours)" in text
    assert "OUT/<shot_id>/<method>.csv" in text


def test_plain_removes_rst_roles_and_literals():
    assert cli.plain("see :func:`studykit.io.export` and ``--out``") == "see studykit.io.export and --out"
    assert cli.plain(":class:`~studykit.shot.Shot`") == "Shot"


def test_library_argument_names_become_flags():
    msg = "unknown method 'orbit'; expected method='ang' or method=\"ours\"; pass origin= or format=litchi"
    out = cli.cli_message(msg, "plan")
    assert "--method ang" in out and "--method ours" in out and "--origin" in out and "--format litchi" in out
    assert "method=" not in out and "origin=" not in out
    assert cli.cli_message("Geofence(radius_m=150.0) is too small", "flight") == "Geofence(--fence-radius 150.0) is too small"
    assert cli.cli_message("nothing to change", "plan") == "nothing to change"
    # whole phrases of advice from studykit.io and studykit.flight
    assert cli.cli_message("pass origin=GeoOrigin(lat_deg, lon_deg, alt_m)", "io") == "pass --origin LAT_DEG,LON_DEG[,ALT_M]"
    assert cli.cli_message("pass pitch='clamp' to clamp it", "io") == "pass --clamp-pitch to clamp it"


def test_a_missing_optional_dependency_names_the_install_line(monkeypatch, tmp_path, capsys):
    (tmp_path / "needs_missing_dep.py").write_text("import studykit_no_such_dependency\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.COMMANDS, "flight", cli.Command("needs_missing_dep", "flight", "fly"))
    assert cli.main(["flight", "sim"]) == 1
    err = capsys.readouterr().err
    assert "studykit_no_such_dependency" in err and "pip install 'studykit[flight]'" in err
    # the other commands still work
    with pytest.raises(SystemExit) as exc:
        cli.main(["io", "--help"])
    assert exc.value.code == 0


def test_a_broken_studykit_module_is_not_hidden(monkeypatch, tmp_path):
    (tmp_path / "broken_area.py").write_text("import studykit.no_such_module\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(cli.COMMANDS, "flight", cli.Command("broken_area", "flight", "fly"))
    with pytest.raises(ModuleNotFoundError):
        cli.main(["flight", "sim"])


def test_unknown_scene_lists_the_known_ones(tmp_path, capsys):
    assert cli.main(["plan", str(SESSION), "--method", "ang", "--scene", "atlantis", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert "--scene 'atlantis'" in err and "riverside" in err and "oldtown" in err and "Traceback" not in err


def test_plan_without_targets_plans_what_it_can_and_says_how_to_identify(tmp_path, capsys):
    """P02 has neither targets nor boxes; in a scene nobody names, ANG and LOOK-AT are still
    planned and the message says how to get targets for the others."""
    session = json.loads((ROOT / "data" / "sessions-example" / "P02.json").read_text())
    session["scene"] = "an-unknown-place"
    src = tmp_path / "P02.json"
    src.write_text(json.dumps(session))
    code = cli.main(["plan", str(src), "--method", "all", "--stages", "20", "--out", str(tmp_path / "plans"), "--quiet"])
    captured = capsys.readouterr()
    assert code == 1  # some methods were skipped
    assert "skipping ours, ours-cf" in captured.err and "studykit identify" in captured.err and "--scene" in captured.err
    written = sorted(p.relative_to(tmp_path / "plans").as_posix() for p in (tmp_path / "plans").glob("*/*.csv"))
    assert written == sorted(f"{s['shot_id']}/{m}.csv" for s in session["shots"] for m in ("ang", "lookat"))
    mode = (tmp_path / "plans" / written[0]).stat().st_mode & 0o777
    assert mode == 0o666 & ~_umask()


@pytest.mark.slow
def test_plan_identifies_targets_from_boxes_in_the_sessions_scene(tmp_path):
    session = ROOT / "data" / "example-study" / "SIM-P01_oldtown.session.json"
    out = _run("plan", str(session), "--method", "all", "--stages", "30", "--out", str(tmp_path / "plans"), "--quiet")
    assert out.returncode == 0, out.stderr
    assert "planning in the file's scene 'oldtown'" in out.stdout and "identifying the targets" in out.stdout
    assert "planning in oldtown, 4 m clear of it" in out.stdout
    assert len(list((tmp_path / "plans").glob("*/*.csv"))) == 2 * 4
    # in the file's scene the plans keep the clearance (the flight pre-flight check reads these)
    for meta in (tmp_path / "plans").glob("*/*.json"):
        stats = json.loads(meta.read_text())["stats"]
        assert stats["scene_name"] == "oldtown" and stats["scene_min_clearance_m"] >= stats["scene_clearance_m"] - 0.05, meta


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_plan_refuses_a_keyframe_inside_the_clearance_or_pushes_it_out_with_a_terminal_warning(tmp_path, capsys):
    """P01's follow-car starts 3 m above the ground of its example scene (clearance 4 m): the
    shot is refused with the flag that fixes it; with that flag it is planned and the move is
    a one-line warning in flag terms, not a Python source line."""
    session = ROOT / "data" / "sessions-example" / "P01.json"
    code = cli.main(["plan", str(session), "--method", "ang", "--stages", "20", "--out", str(tmp_path / "a"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and "follow-car/ang  failed: ShotError" in err and "3.00 m from scene object 'ground'" in err
    assert "plan with --push-out-keyframes" in err and "PlannerOptions(" not in err
    code = cli.main(["plan", str(session), "--method", "ang", "--stages", "20", "--push-out-keyframes",
                     "--out", str(tmp_path / "b"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "studykit plan: warning: shot 'follow-car': keyframe 0 was 3.00 m from 'ground'" in err
    assert "(--push-out-keyframes)" in err and ".py:" not in err
    assert (tmp_path / "b" / "follow-car" / "ang.csv").is_file()
