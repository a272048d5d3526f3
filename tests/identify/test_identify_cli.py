import math

import numpy as np
import pytest

from benchmarks.identify import frame_landmark
from studykit import io
from studykit.identify.cli import main
from studykit.scene import city
from studykit.shot import Shot


@pytest.mark.slow
def test_cli_writes_targets_and_report(tmp_path, capsys):
    scene = city(0)
    rng = np.random.default_rng(11)
    lm = scene.object_by_name("water_tower").id
    got = [frame_landmark(scene, lm, rng, (160, 90)) for _ in range(2)]
    kfs = tuple(kf.replace(target_box=box) for kf, box in got)
    shot = Shot(keyframes=kfs, fov_y=math.radians(50), resolution=(160, 90), shot_id="s1")
    src = tmp_path / "in.session.json"
    io.save_session(io.Session(participant="P1", expertise="none", scene="city:0", shots=(shot,)), src)
    out, rep = tmp_path / "out.session.json", tmp_path / "report.csv"
    assert main(["identify", str(src), "--scene", "city:0", "-o", str(out), "--report", str(rep)]) == 0
    assert "2/2 keyframes" in capsys.readouterr().out
    loaded = io.load_session(out)
    assert [kf.target.object_id for kf in loaded.shots[0].keyframes] == [lm, lm]
    import pandas as pd

    table = pd.read_csv(rep)
    assert list(table["shot_id"]) == ["s1", "s1"] and list(table["object_id"]) == [lm, lm]


def test_cli_names_a_bad_scene(tmp_path, capsys):
    scene = city(0)
    rng = np.random.default_rng(12)
    lm = scene.object_by_name("church").id
    got = [frame_landmark(scene, lm, rng, (160, 90)) for _ in range(2)]
    shot = Shot(keyframes=tuple(kf for kf, _ in got), resolution=(160, 90), shot_id="s1")
    src = tmp_path / "in.session.json"
    io.save_session(io.Session(participant="P1", expertise="none", scene="x", shots=(shot,)), src)
    assert main(["identify", str(src), "--scene", "nowhere", "-o", str(tmp_path / "o.json")]) == 1
    assert "--scene 'nowhere'" in capsys.readouterr().err
    # keyframes without boxes: the error names the keyframe
    assert main(["identify", str(src), "--scene", "city:0", "-o", str(tmp_path / "o.json")]) == 1
    assert "keyframe 0 has no target_box" in capsys.readouterr().err
