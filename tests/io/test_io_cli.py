"""The ``studykit io`` subcommands (registered through studykit.io.cli.register)."""

from __future__ import annotations

import argparse

import pytest

from studykit.io import cli, load_shot, save_trajectory


def run(argv):
    parser = argparse.ArgumentParser(prog="studykit")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_formats(capsys):
    assert run(["io", "formats"]) == 0
    out = capsys.readouterr().out
    assert "litchi" in out and "load+export" in out and ".waypoints" in out


def test_show(capsys, real_file):
    with pytest.warns(Warning):
        assert run(["io", "show", str(real_file("drone_missions/copter_mission.txt"))]) == 0
    out = capsys.readouterr().out
    assert "7 keyframes" in out and "up    20.00" in out


def test_export(tmp_path, capsys, trajectory):
    csv_path, _ = save_trajectory(trajectory, tmp_path / "plan")
    assert run(["io", "export", str(csv_path), str(tmp_path / "m.plan"), "--position-tolerance", "0.2"]) == 0
    assert "qgc-plan" in capsys.readouterr().out
    assert len(load_shot(tmp_path / "m.plan", origin=trajectory.shot.origin).keyframes) >= 2
