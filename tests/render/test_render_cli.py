"""The ``render`` subcommands."""

from __future__ import annotations

import argparse

from PIL import Image

from studykit.render.cli import main, register


def test_render_frame_command_writes_a_png(tmp_path):
    out = tmp_path / "f.png"
    rc = main(["frame", "oldtown", "--position", "-200", "80", "-200", "--yaw-deg", "45", "--pitch-deg", "-20",
               "--resolution", "160x90", "--out", str(out)])
    assert rc == 0
    with Image.open(out) as im:
        assert im.size == (160, 90)


def test_bad_scene_is_a_clear_error(tmp_path, capsys):
    rc = main(["frame", str(tmp_path / "nothing.obj"), "--position", "0", "10", "0", "--out", str(tmp_path / "x.png")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "nothing.obj" in err and "no such file" in err  # the one scene-reference grammar's message


def test_frame_command_takes_adaptive_antialiasing_and_city_seeds(tmp_path):
    out = tmp_path / "a.png"
    rc = main(["frame", "city:3", "--position", "-200", "80", "-200", "--yaw-deg", "45", "--resolution", "64x36",
               "--antialias", "adaptive", "--out", str(out)])
    assert rc == 0 and out.is_file()


def test_register_adds_render_subcommands():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["render", "figures", "--scene", "oldtown", "-n", "3"])
    assert args.scene == "oldtown" and args.n == 3 and callable(args.func)
